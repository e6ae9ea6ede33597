// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere lens import|info|fit` on real calibration files of the tools that write them
//! (`tests/fixtures/calibrations/`, licences in its LICENSES.md) and on broken ones.

mod common;

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};
use visphere::io::calibration::{CalibrationFormat, lens_file_of, read_calibration};
use visphere::io::lens_file::load_lens;
use visphere::lens::models::CameraModel;
use visphere::lens::{CalibratedLens, Lens};

use common::cli::{rectify_args, visphere, write};

fn fixture(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/calibrations")
        .join(relative)
}

/// The one camera (or `camera`) of a file, as imported.
fn import(
    relative: &str,
    camera: Option<&str>,
    model: Option<&str>,
    size: Option<(u32, u32)>,
) -> (CalibrationFormat, CalibratedLens) {
    let path = fixture(relative);
    let calibration =
        read_calibration(&path, model, size).unwrap_or_else(|e| panic!("{relative}: {e}"));
    let (_, camera) = lens_file_of(&path, &calibration, camera, None).unwrap();
    (calibration.format, camera.lens)
}

fn assert_intrinsics(lens: &CalibratedLens, [fx, fy, cx, cy, skew]: [f64; 5], (w, h): (u32, u32)) {
    let i = &lens.intrinsics;
    assert_eq!([i.fx, i.fy, i.cx, i.cy, i.skew], [fx, fy, cx, cy, skew]);
    assert_eq!((i.width, i.height), (w, h));
}

#[test]
fn gyroflow_profiles_are_kb4_lenses() {
    let (format, lens) = import(
        "gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json",
        None,
        None,
        None,
    );
    assert_eq!(format, CalibrationFormat::Gyroflow);
    assert_intrinsics(
        &lens,
        [
            1636.6956449043907,
            1642.145390768126,
            1365.9504425747073,
            1001.2907053187243,
            0.0,
        ],
        (2704, 2028),
    );
    let CameraModel::Kb4(kb4) = lens.model else {
        panic!("kb4")
    };
    assert_eq!(
        kb4.k,
        [
            0.01324313542737194,
            0.1699991188761207,
            -0.25673732960838097,
            0.1423480266857696
        ]
    );
    let (_, runcam) = import("gyroflow/RunCam_2_4k_Wide_3840x2160.json", None, None, None);
    assert!(matches!(runcam.model, CameraModel::Kb4(_)));
    assert_eq!((runcam.width(), runcam.height()), (3840, 2160));
}

#[test]
fn opencv_filestorage_pinhole_fisheye_and_omnidir() {
    for file in [
        "opencv/pinhole_calibration.yml",
        "opencv/pinhole_calibration.json",
    ] {
        let (format, lens) = import(file, None, None, None);
        assert_eq!(format, CalibrationFormat::OpenCv, "{file}");
        assert_intrinsics(&lens, [1400.5, 1398.25, 965.3, 541.7, 0.0], (1920, 1080));
        let CameraModel::OpenCv(d) = lens.model else {
            panic!("{file}: opencv")
        };
        assert_eq!(
            &d.coefficients[..5],
            &[-0.28, 0.071, 1.2e-4, -2.3e-4, -0.0081]
        );
    }
    let (_, fisheye) = import("opencv/fisheye_calibration.yml", None, None, None);
    assert!(matches!(fisheye.model, CameraModel::Kb4(_)));
    // No model and no size written: the flags settle both.
    let (_, bare) = import(
        "opencv/fisheye_bare.yml",
        None,
        Some("kb4"),
        Some((2704, 2028)),
    );
    assert_eq!(format!("{bare:?}"), format!("{fisheye:?}"));
    let (_, omni) = import("opencv/omnidir_calibration.yml", None, None, None);
    assert_intrinsics(
        &omni,
        [833.006, 830.345, 373.850, 253.749, 0.25],
        (752, 480),
    );
    let CameraModel::Mei(mei) = omni.model else {
        panic!("mei")
    };
    assert_eq!(mei.xi, 0.80065662);
}

#[test]
fn kalibr_camchains_hold_a_rig() {
    let (format, cam0) = import("kalibr/camchain-wiki.yaml", Some("cam0"), None, None);
    assert_eq!(format, CalibrationFormat::Kalibr);
    assert_intrinsics(&cam0, [461.629, 460.152, 362.680, 246.049, 0.0], (752, 480));
    assert!(matches!(cam0.model, CameraModel::OpenCv(_)));
    let (_, cam1) = import("kalibr/camchain-wiki.yaml", Some("1"), None, None);
    assert_intrinsics(&cam1, [833.006, 830.345, 373.850, 253.749, 0.0], (752, 480));
    let CameraModel::Mei(mei) = cam1.model else {
        panic!("omni is mei")
    };
    assert_eq!(mei.xi, 0.80065662);
    // The same camera through camodocal's writer is the same lens.
    let (_, camodocal) = import("camodocal/mei.yaml", None, None, None);
    assert_eq!(format!("{camodocal:?}"), format!("{cam1:?}"));
    let (_, omni) = import("kalibr/camchain-docs-omni.yaml", Some("cam1"), None, None);
    assert!(matches!(omni.model, CameraModel::Mei(_)));
}

#[test]
fn basalt_calibrations_are_double_sphere_and_eucm() {
    let (format, ds) = import("basalt/euroc_ds_calib.json", Some("cam0"), None, None);
    assert_eq!(format, CalibrationFormat::Basalt);
    assert_intrinsics(
        &ds,
        [
            349.7560023050409,
            348.72454229977037,
            365.89440762590149,
            249.32995565708704,
            0.0,
        ],
        (752, 480),
    );
    let CameraModel::DoubleSphere(model) = ds.model else {
        panic!("ds")
    };
    assert_eq!(
        (model.xi, model.alpha),
        (-0.2409573942178872, 0.566996899163044)
    );
    let (_, eucm) = import("basalt/tumvi_512_eucm_calib.json", Some("cam1"), None, None);
    assert!(matches!(eucm.model, CameraModel::Eucm(_)));
    assert_eq!((eucm.width(), eucm.height()), (512, 512));
}

#[test]
fn ros_camera_info_and_camodocal() {
    let (format, plumb) = import("ros/narrow_stereo.yaml", None, None, None);
    assert_eq!(format, CalibrationFormat::Ros);
    let (_, kalibr_cam0) = import("kalibr/camchain-wiki.yaml", Some("cam0"), None, None);
    // plumb_bob's fifth coefficient is 0: the same lens as Kalibr's radtan.
    let ray = DVec3::new(0.3, -0.2, 1.0);
    assert_eq!(
        plumb.direction_to_pixel(ray),
        kalibr_cam0.direction_to_pixel(ray)
    );
    let (_, ros_fisheye) = import("ros/t265_fisheye.yaml", None, None, None);
    let (format, camodocal_kb) = import("camodocal/kannala_brandt.yaml", None, None, None);
    assert_eq!(format, CalibrationFormat::Camodocal);
    // camodocal's k2..k5 are KB4's k1..k4.
    assert_eq!(format!("{camodocal_kb:?}"), format!("{ros_fisheye:?}"));
    let (_, camodocal_pinhole) = import("camodocal/pinhole.yaml", None, None, None);
    assert_eq!(format!("{camodocal_pinhole:?}"), format!("{kalibr_cam0:?}"));
}

#[test]
fn the_import_command_writes_a_lens_every_command_reads() {
    let dir = tempfile::tempdir().unwrap();
    let gopro = fixture("gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json");
    visphere(
        dir.path(),
        &[
            "lens",
            "import",
            gopro.to_str().unwrap(),
            "--size",
            "1352x1014",
            "-o",
            "gopro.toml",
        ],
    )
    .success();
    let text = std::fs::read_to_string(dir.path().join("gopro.toml")).unwrap();
    assert!(
        text.contains("scale 0.5")
            && text.contains("[source]")
            && text.contains("calibration_size = [2704, 2028]"),
        "{text}"
    );
    // `-o -`: the same lens file on stdout (`lens import CALIB -o - | ...`), no file `-`.
    let to_stdout = visphere(
        dir.path(),
        &[
            "lens",
            "import",
            gopro.to_str().unwrap(),
            "--size",
            "1352x1014",
            "-o",
            "-",
        ],
    )
    .success();
    assert_eq!(to_stdout.stdout(), text);
    assert!(to_stdout.stderr().contains("wrote the lens file to stdout"));
    assert!(!dir.path().join("-").exists());
    let Lens::Calibrated(half) = load_lens(&dir.path().join("gopro.toml")).unwrap() else {
        panic!()
    };
    let (_, full) = import(
        "gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json",
        None,
        None,
        None,
    );
    // Pixel-centre-aware scaling: every ray lands at s (p + 1/2) - 1/2.
    let ray = DVec3::new(0.4, 0.3, 0.8);
    let expected =
        (full.direction_to_pixel(ray).unwrap() + DVec2::splat(0.5)) * 0.5 - DVec2::splat(0.5);
    assert!((half.direction_to_pixel(ray).unwrap() - expected).length() < 1e-9);
    // lens info and bake read it.
    let info: serde_json::Value = serde_json::from_str(
        &visphere(dir.path(), &["lens", "info", "gopro.toml"])
            .success()
            .stdout(),
    )
    .unwrap();
    assert_eq!(info["model"], "kb4");
    assert!(info["fov_diagonal_deg"].as_f64().unwrap() > 100.0);
    assert_eq!(info["valid_share"], 1.0);
    visphere(
        dir.path(),
        &[
            "--device",
            "cpu",
            "bake",
            "--lens",
            "gopro.toml",
            "-o",
            "gopro.exr",
        ],
    )
    .success();
    // A rig without --camera lists its cameras and writes nothing.
    let rig = fixture("kalibr/camchain-wiki.yaml");
    let run = visphere(
        dir.path(),
        &["lens", "import", rig.to_str().unwrap(), "-o", "rig.toml"],
    );
    assert_eq!(run.code(), 1);
    assert!(
        run.stderr().contains("0: cam0, 1: cam1") && run.stderr().contains("--camera"),
        "{}",
        run.stderr()
    );
    assert!(!dir.path().join("rig.toml").exists());
    let run = visphere(
        dir.path(),
        &[
            "lens",
            "import",
            rig.to_str().unwrap(),
            "--camera",
            "cam7",
            "-o",
            "rig.toml",
        ],
    );
    assert!(
        run.stderr().contains("no camera `cam7`"),
        "{}",
        run.stderr()
    );
    assert!(!dir.path().join("rig.toml").exists());
    // The input is never the output.
    let copy = dir.path().join("profile.json");
    std::fs::copy(&gopro, &copy).unwrap();
    let before = std::fs::read(&copy).unwrap();
    let run = visphere(
        dir.path(),
        &[
            "lens",
            "import",
            "profile.json",
            "-o",
            "profile.json",
            "--overwrite",
        ],
    );
    assert_ne!(run.code(), 0);
    assert_eq!(std::fs::read(&copy).unwrap(), before);
    // Another aspect ratio is refused with the numbers.
    let run = visphere(
        dir.path(),
        &[
            "lens",
            "import",
            gopro.to_str().unwrap(),
            "--size",
            "1920x1080",
            "-o",
            "wide.toml",
        ],
    );
    assert!(run.stderr().contains("aspect ratio"), "{}", run.stderr());
}

#[test]
fn broken_calibrations_name_the_file_and_the_key_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let gopro =
        std::fs::read_to_string(fixture("gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json")).unwrap();
    let kalibr = std::fs::read_to_string(fixture("kalibr/camchain-wiki.yaml")).unwrap();
    let basalt = std::fs::read_to_string(fixture("basalt/euroc_ds_calib.json")).unwrap();
    let ros = std::fs::read_to_string(fixture("ros/narrow_stereo.yaml")).unwrap();
    let camodocal = std::fs::read_to_string(fixture("camodocal/mei.yaml")).unwrap();
    let camodocal_kb = std::fs::read_to_string(fixture("camodocal/kannala_brandt.yaml")).unwrap();
    let cases: Vec<(&str, String, &[&str], &[&str])> = vec![
        (
            "no_dimension.json",
            gopro.replace("\"calib_dimension\"", "\"calib_dimensionX\""),
            &[],
            &["calib_dimension", "missing"],
        ),
        (
            "short_d.json",
            gopro.replace(",\n      0.1423480266857696", ""),
            &[],
            &["fisheye_params.distortion_coeffs", "3 numbers, expected 4"],
        ),
        (
            "poly.json",
            gopro.replace("\"name\":", "\"distortion_model\": \"poly5\",\n  \"name\":"),
            &[],
            &["distortion_model", "poly5", "not supported"],
        ),
        (
            "stretch.json",
            gopro.replace(
                "\"input_horizontal_stretch\": 1.0",
                "\"input_horizontal_stretch\": 1.33",
            ),
            &[],
            &["input_horizontal_stretch", "anamorphic"],
        ),
        (
            "unknown_model.yaml",
            kalibr.replacen("camera_model: pinhole", "camera_model: scaramuzza", 1),
            &["--camera", "cam0"],
            &["cam0.camera_model", "scaramuzza", "not supported"],
        ),
        (
            "short_intrinsics.yaml",
            kalibr.replacen(
                "[461.629, 460.152, 362.680, 246.049]",
                "[461.629, 460.152, 362.680]",
                1,
            ),
            &["--camera", "cam0"],
            &["cam0.intrinsics", "3 numbers, expected 4"],
        ),
        (
            "no_xi.json",
            basalt.replacen("\"xi\": -0.2409573942178872,", "", 1),
            &["--camera", "0"],
            &["value0.intrinsics", "xi", "missing"],
        ),
        (
            "bad_alpha.json",
            basalt.replacen("0.566996899163044", "1.566996899163044", 1),
            &["--camera", "0"],
            &["alpha", "outside [0, 1]"],
        ),
        (
            "unknown_ros.yaml",
            ros.replace("plumb_bob", "fisheye_radtan"),
            &[],
            &["distortion_model", "fisheye_radtan"],
        ),
        (
            "ros_count.yaml",
            ros.replace("0.00011556, 0]", "0.00011556]"),
            &[],
            &["distortion_coefficients", "1x5 but 4 numbers"],
        ),
        (
            "camodocal_no_xi.yaml",
            camodocal.replace("   xi:", "   chi:"),
            &[],
            &["mirror_parameters.xi", "missing"],
        ),
        (
            // The calibration fuzz target's finding: imported, then refused when its lens file
            // was read back (every importer now checks the principal point as lens files do).
            "camodocal_far_centre.yaml",
            camodocal_kb.replace("v0: 403.90139770507812", "v0: 403773990.1050781"),
            &[],
            &["projection_parameters", "cy", "more than 64 picture sizes"],
        ),
        (
            "not_yaml.yaml",
            "cam0: [unclosed\n".to_string(),
            &[],
            &["not YAML"],
        ),
        (
            "not_json.json",
            "{\"value0\": ".to_string(),
            &[],
            &["not JSON"],
        ),
        (
            "empty.yaml",
            String::new(),
            &[],
            &["not a calibration file"],
        ),
    ];
    for (name, text, extra, words) in cases {
        write(dir.path(), name, &text);
        let mut args = vec!["lens", "import", name, "-o", "out.toml"];
        args.extend_from_slice(extra);
        let run = visphere(dir.path(), &args);
        let stderr = run.stderr();
        assert_eq!(run.code(), 1, "{name}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{name}: one line\n{stderr}");
        assert!(stderr.contains(name), "{name}: names the file\n{stderr}");
        for word in words {
            assert!(
                stderr.contains(word),
                "{name}: `{word}` missing from\n{stderr}"
            );
        }
        assert!(
            !dir.path().join("out.toml").exists(),
            "{name}: nothing written"
        );
    }
}

#[test]
fn fits_answer_which_k_is_my_gopro_and_convert_between_models() {
    let (_, gopro) = import(
        "gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json",
        None,
        None,
        None,
    );
    let (small, _) = gopro.scaled(676, 507).unwrap();
    let source = Lens::Calibrated(small);
    let universal = visphere::lens::fit::fit_lens(&source, "universal").unwrap();
    eprintln!("universal fit: {:?}", universal.report);
    let Lens::Universal(fitted) = universal.lens else {
        panic!("the universal fit is the paper's lens")
    };
    assert!(fitted.k > 0.0 && fitted.k < 1.0, "{}", fitted.k);
    assert!(universal.report.rms_px < 1.0 && universal.report.max_px > universal.report.rms_px);
    // A model fitted to a lens of its own kind recovers it.
    let again = visphere::lens::fit::fit_lens(&source, "kb4").unwrap();
    assert!(again.report.max_px < 1e-6, "{:?}", again.report);
    let (_, ds) = import("basalt/euroc_ds_calib.json", Some("cam0"), None, None);
    let ds_lens = Lens::Calibrated(ds);
    let to_eucm = visphere::lens::fit::fit_lens(&ds_lens, "eucm").unwrap();
    eprintln!("ds -> eucm: {:?}", to_eucm.report);
    assert!(to_eucm.report.rms_px < 0.5, "{:?}", to_eucm.report);
    let back = visphere::lens::fit::fit_lens(&ds_lens, "double-sphere").unwrap();
    assert!(back.report.max_px < 1e-6, "{:?}", back.report);
    assert!(visphere::lens::fit::fit_lens(&ds_lens, "scaramuzza").is_err());
    // A model that cannot hold the lens's field of view (a pinhole for a 200° fisheye) is
    // written, as asked, and the command says it fell short (exit 3).
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "fisheye.toml",
        "k = 0.0\nwidth = 256\nheight = 256\nfov_deg = 200.0\n",
    );
    let short = visphere(
        dir.path(),
        &[
            "lens",
            "fit",
            "fisheye.toml",
            "--model",
            "opencv",
            "-o",
            "pinhole.toml",
        ],
    );
    assert_eq!(short.code(), 3, "{}", short.stderr());
    assert!(
        short
            .stderr()
            .contains("the fitted opencv lens has no ray for")
            && short
                .stderr()
                .contains("cannot hold the lens's field of view"),
        "{}",
        short.stderr()
    );
    assert!(dir.path().join("pinhole.toml").exists());
    visphere(
        dir.path(),
        &[
            "lens",
            "fit",
            "fisheye.toml",
            "--model",
            "kb4",
            "-o",
            "kb4.toml",
        ],
    )
    .success();
    // `-o -`: the lens file on stdout (as `lens import` writes it), the report on stderr.
    let piped = visphere(
        dir.path(),
        &["lens", "fit", "fisheye.toml", "--model", "kb4", "-o", "-"],
    )
    .success();
    assert_eq!(
        piped.stdout(),
        std::fs::read_to_string(dir.path().join("kb4.toml")).unwrap(),
        "{}",
        piped.stderr()
    );
    assert!(
        piped
            .stderr()
            .contains("wrote the fitted kb4 lens to stdout: RMS"),
        "{}",
        piped.stderr()
    );
    let lens = visphere::io::lens_file::parse_lens(&piped.stdout(), Path::new("-"));
    assert!(lens.is_ok(), "{}", piped.stdout());
}

#[test]
fn lens_info_says_where_a_folding_kb4_loses_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    // A KB4 fit whose polynomial turns over before the corners.
    write(
        dir.path(),
        "folding.toml",
        "model = \"kb4\"\nwidth = 1000\nheight = 1000\nfx = 300.0\ndistortion = [0.05, -0.031, 0.0, 0.0]\n",
    );
    let info: serde_json::Value = serde_json::from_str(
        &visphere(dir.path(), &["lens", "info", "folding.toml"])
            .success()
            .stdout(),
    )
    .unwrap();
    let lost = info["lost_share"].as_f64().unwrap();
    assert!(lost > 0.05 && lost < 0.5, "{info}");
    assert_eq!(
        info["corners_valid"],
        serde_json::json!([false, false, false, false])
    );
    let radius = info["domain_radius_px"].as_f64().unwrap();
    assert!(radius > 300.0 && radius < 500.0, "{info}");
    assert!(info["model_limit_deg"].as_f64().unwrap() < 110.0, "{info}");
}

/// An imported real lens in every command: pose (markers through it), rectify (as the input
/// lens, and as the output view: re-distortion), lut and shader.
#[test]
fn an_imported_lens_works_in_every_command() {
    use rand::SeedableRng;
    use visphere::pose::MarkerSize;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let profile = fixture("gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json");
    visphere(
        d,
        &[
            "lens",
            "import",
            profile.to_str().unwrap(),
            "--size",
            "676x507",
            "-o",
            "gopro.toml",
        ],
    )
    .success();
    let lens = load_lens(&d.join("gopro.toml")).unwrap();
    // Pose: noise-free markers projected through the lens solve to their truth.
    let mut rng = rand::rngs::StdRng::seed_from_u64(4);
    let size = MarkerSize {
        width: 0.1,
        height: 0.1,
    };
    let markers: Vec<_> = (0..20)
        .map(|_| common::random_marker(&mut rng, &lens, size, 0.8))
        .collect();
    let quads: Vec<Vec<[f64; 2]>> = markers
        .iter()
        .map(|m| m.corners.iter().map(|c| c.to_array()).collect())
        .collect();
    write(d, "corners.json", &serde_json::json!({ "quads": quads.iter().map(|q| serde_json::json!({ "corners": q })).collect::<Vec<_>>() }).to_string());
    let out = visphere(
        d,
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "gopro.toml",
            "--corners",
            "corners.json",
            "--marker-size",
            "0.1",
        ],
    )
    .success()
    .stdout();
    let poses: serde_json::Value = serde_json::from_str(&out).unwrap();
    let results = poses["quads"].as_array().unwrap();
    assert_eq!(results.len(), 20);
    for (marker, result) in markers.iter().zip(results) {
        assert_eq!(result["status"], "ok");
        let t = &result["translation"];
        let got = DVec3::new(
            t[0].as_f64().unwrap(),
            t[1].as_f64().unwrap(),
            t[2].as_f64().unwrap(),
        );
        assert!(
            (got - marker.truth.translation).length() < 1e-6,
            "{got} vs {}",
            marker.truth.translation
        );
    }
    // A rectilinear render, re-distorted into the GoPro's look, and back.
    write(
        d,
        "pinhole.toml",
        "k = 1.0\nwidth = 640\nheight = 480\nfov_deg = 120.0\n",
    );
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "render",
            "--view",
            "pinhole.toml",
            "-o",
            "cg.png",
        ],
    )
    .success();
    std::fs::create_dir(d.join("look")).unwrap();
    visphere(
        d,
        &rectify_args(
            "pinhole.toml",
            "gopro.toml",
            &["cg.png", "--output-dir", "look"],
        ),
    )
    .success();
    let look = image::open(d.join("look/cg.png")).unwrap();
    assert_eq!((look.width(), look.height()), (676, 507));
    std::fs::create_dir(d.join("flat")).unwrap();
    write(
        d,
        "flat.toml",
        "k = 1.0\nwidth = 400\nheight = 300\nfov_deg = 80.0\n",
    );
    visphere(
        d,
        &rectify_args(
            "gopro.toml",
            "flat.toml",
            &["look/cg.png", "--output-dir", "flat"],
        ),
    )
    .success();
    let flat = image::open(d.join("flat/cg.png")).unwrap().to_rgba8();
    assert!(flat.pixels().filter(|p| p[3] == 255).count() > 100_000);
    // A picture of another size is refused, naming the fix.
    let run = visphere(
        d,
        &rectify_args(
            "gopro.toml",
            "flat.toml",
            &["cg.png", "--output-dir", "flat2"],
        ),
    );
    assert_eq!(run.code(), 3, "{}", run.stderr());
    assert!(
        run.stderr().contains("but the lens is 676x507") && run.stderr().contains("--size 640x480"),
        "{}",
        run.stderr()
    );
    // LUT and shader.
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "lut",
            "--lens",
            "gopro.toml",
            "--inverse",
            "equirectangular",
            "--size",
            "256x128",
            "-o",
            "inverse.exr",
        ],
    )
    .success();
    let wgsl = visphere(d, &["shader", "--lang", "wgsl", "--lens", "gopro.toml"])
        .success()
        .stdout();
    let dash = visphere(
        d,
        &[
            "shader",
            "--lang",
            "wgsl",
            "--lens",
            "gopro.toml",
            "-o",
            "-",
        ],
    )
    .success();
    assert_eq!(dash.stdout(), wgsl);
    assert!(!d.join("-").exists());
    assert!(
        wgsl.contains("VISPHERE_LENS") && wgsl.contains("kb4"),
        "{}",
        &wgsl[..200]
    );
    let _ = DVec2::ZERO;
}
