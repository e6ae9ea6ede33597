// SPDX-License-Identifier: MIT OR Apache-2.0
//! The real `visphere` binary, run in a temporary directory.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use visphere::io::vector_map::read_vector_map;
use visphere::lens::{Lens, load_lens};

struct Run {
    output: Output,
}

impl Run {
    fn code(&self) -> i32 {
        self.output.status.code().unwrap_or(-1)
    }
    fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.stdout).into_owned()
    }
    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).into_owned()
    }
    #[track_caller]
    fn success(self) -> Self {
        assert_eq!(
            self.code(),
            0,
            "stdout:\n{}\nstderr:\n{}",
            self.stdout(),
            self.stderr()
        );
        self
    }
}

fn visphere(dir: &Path, args: &[&str]) -> Run {
    visphere_with_env(dir, args, &[])
}

fn visphere_with_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Run {
    let mut command = Command::new(env!("CARGO_BIN_EXE_visphere"));
    command
        .current_dir(dir)
        .args(args)
        .env("XDG_RUNTIME_DIR", dir);
    for (key, value) in env {
        command.env(key, value);
    }
    Run {
        output: command.output().expect("run visphere"),
    }
}

/// Environment that hides every Vulkan driver from the loader.
const NO_VULKAN: &[(&str, &str)] = &[
    ("VK_ICD_FILENAMES", "/nonexistent/icd.json"),
    ("VK_DRIVER_FILES", "/nonexistent/icd.json"),
];

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const FISHEYE: &str =
    "model = \"universal\"\nk = 0.0\nwidth = 320\nheight = 240\nfov_deg = 200.0\n";

#[test]
fn bake_writes_exr_and_png_that_read_back_as_the_lens() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    let lens = load_lens(&d.join("fisheye.toml")).unwrap();
    let Lens::Universal(universal) = lens else {
        unreachable!()
    };
    let expected = visphere::cpu::bake::bake(&lens).unwrap();
    for (device, output) in [("cpu", "map.exr"), ("auto", "map.png"), ("cpu", "half.exr")] {
        let mut args = vec![
            "--device",
            device,
            "bake",
            "--lens",
            "fisheye.toml",
            "--output",
            output,
        ];
        if output == "half.exr" {
            args.push("--half");
        }
        let run = visphere(d, &args).success();
        assert!(run.stdout().contains(output), "{}", run.stdout());
        let map = read_vector_map(&d.join(output)).unwrap();
        assert_eq!((map.width, map.height), (universal.width, universal.height));
        let worst = map
            .texels
            .iter()
            .zip(&expected.texels)
            .filter(|(a, _)| a.w > 0.5)
            .map(|(a, b)| common::angle_between(a.truncate().as_dvec3(), b.truncate().as_dvec3()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "{output}: {worst}");
    }
}

#[test]
fn bad_lens_files_are_refused_in_one_line_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            "unknown-model.toml",
            "model = \"kannala\"\nk = 0.0\nwidth = 10\nheight = 10\nfov_deg = 90.0\n",
            "model",
        ),
        (
            "k.toml",
            "k = 1.5\nwidth = 10\nheight = 10\nfov_deg = 90.0\n",
            "`k`",
        ),
        (
            "rectilinear-180.toml",
            "k = 1.0\nwidth = 10\nheight = 10\nfov_deg = 180.0\n",
            "`fov_deg`",
        ),
        (
            "no-width.toml",
            "k = 0.0\nheight = 10\nfov_deg = 90.0\n",
            "`width`",
        ),
        (
            "focal.toml",
            "k = 0.0\nwidth = 10\nheight = 10\nfocal_px = -5.0\n",
            "`focal_px`",
        ),
        (
            "both.toml",
            "k = 0.0\nwidth = 10\nheight = 10\nfocal_px = 5.0\nfov_deg = 90.0\n",
            "either fov_deg or focal_px",
        ),
        (
            "typo.toml",
            "k = 0.0\nwidht = 10\nheight = 10\nfov_deg = 90.0\n",
            "widht",
        ),
        ("syntax.toml", "k = = 0.0\n", "line 1"),
        (
            "vector-map.toml",
            "model = \"vector-map\"\npath = \"missing.exr\"\n",
            "missing.exr",
        ),
    ];
    for (name, text, needle) in cases {
        write(d, name, text);
        let run = visphere(
            d,
            &[
                "--device", "cpu", "bake", "--lens", name, "--output", "out.exr",
            ],
        );
        assert_eq!(run.code(), 1, "{name}: {}", run.stderr());
        let stderr = run.stderr();
        assert_eq!(
            stderr.trim_end().lines().count(),
            1,
            "{name}: not one line:\n{stderr}"
        );
        assert!(
            stderr.contains(name) && stderr.contains(needle),
            "{name}: {stderr}"
        );
        assert!(!d.join("out.exr").exists(), "{name}: output written");
    }
}

#[test]
fn outputs_are_not_overwritten_without_permission_and_inputs_never() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    write(d, "taken.png", "keep me");
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "bake",
            "--lens",
            "fisheye.toml",
            "--output",
            "taken.png",
        ],
    );
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("--overwrite"), "{}", run.stderr());
    assert_eq!(
        std::fs::read_to_string(d.join("taken.png")).unwrap(),
        "keep me"
    );
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "bake",
            "--lens",
            "fisheye.toml",
            "--output",
            "taken.png",
            "--overwrite",
        ],
    )
    .success();
    assert!(read_vector_map(&d.join("taken.png")).is_ok());
    // A map converted onto itself is refused even with --overwrite.
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "bake",
            "--lens",
            "taken.png",
            "--output",
            "./taken.png",
            "--overwrite",
        ],
    );
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("also an input"), "{}", run.stderr());
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn missing_gpu_fails_with_gpu_and_falls_back_with_auto() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    let run = visphere_with_env(
        d,
        &[
            "--device",
            "gpu",
            "bake",
            "--lens",
            "fisheye.toml",
            "--output",
            "a.exr",
        ],
        NO_VULKAN,
    );
    assert_eq!(run.code(), 1);
    assert!(
        run.stderr().contains("apt-get install mesa-vulkan-drivers"),
        "{}",
        run.stderr()
    );
    assert_eq!(
        run.stderr().trim_end().lines().count(),
        1,
        "{}",
        run.stderr()
    );
    let run = visphere_with_env(
        d,
        &["bake", "--lens", "fisheye.toml", "--output", "b.exr"],
        NO_VULKAN,
    )
    .success();
    let notices: Vec<_> = run
        .stderr()
        .lines()
        .filter(|l| l.contains("notice"))
        .map(str::to_owned)
        .collect();
    assert_eq!(notices.len(), 1, "{}", run.stderr());
    assert!(notices[0].contains("CPU"), "{}", notices[0]);
    assert!(d.join("b.exr").exists());
}

#[test]
fn demo_writes_its_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = visphere(d, &["demo"]).success();
    for name in [
        "fisheye-200.toml",
        "fisheye-200-map.exr",
        "fisheye-200-map.png",
        "fisheye-200-preview.png",
        "fisheye-200-corners.json",
        "fisheye-200-poses.png",
        "poster-photo.png",
        "poster-corners.json",
        "poster-rectified.png",
        "room-fisheye-200.png",
        "view-rectilinear.toml",
        "room-view-rectilinear.png",
        "view-equirectangular.toml",
        "room-view-equirectangular.png",
    ] {
        assert!(
            d.join("demo-out").join(name).exists(),
            "{name} missing; stdout:\n{}",
            run.stdout()
        );
        assert!(run.stdout().contains(name));
    }
    // The lens file it writes is a valid lens, and the map it wrote reads back.
    assert!(load_lens(&d.join("demo-out/fisheye-200.toml")).is_ok());
    assert_eq!(
        read_vector_map(&d.join("demo-out/fisheye-200-map.exr"))
            .unwrap()
            .width,
        1024
    );
    // Every demo marker is solved, the one 95 degrees off-axis included.
    assert_eq!(
        run.stdout().matches("rotation off by").count(),
        3,
        "{}",
        run.stdout()
    );
    // Running it again replaces its own outputs.
    visphere(d, &["demo"]).success();
}

#[test]
fn info_names_the_adapter_or_says_there_is_none() {
    let dir = tempfile::tempdir().unwrap();
    let run = visphere(dir.path(), &["info"]).success();
    assert!(run.stdout().contains("adapter:"), "{}", run.stdout());
    if common::gpu().is_some() {
        assert!(run.stdout().contains("Vulkan"), "{}", run.stdout());
    }
    let run = visphere(dir.path(), &["--device", "cpu", "info"]).success();
    assert!(run.stdout().contains("cpu"));
}

/// Corners of a 0.2 x 0.1 marker 1 m away, 100 degrees off the axis of a 280-degree fisheye
/// (so two of its corners are behind the camera's plane), and of one straight ahead.
fn fisheye_markers() -> (String, Vec<[[f64; 2]; 4]>, Vec<visphere::pose::Pose>) {
    use glam::{DMat3, DVec3};
    let toml = "k = 0.0\nwidth = 1000\nheight = 1000\nfov_deg = 280.0\n".to_string();
    let lens = Lens::Universal(
        visphere::lens::UniversalLens::from_fov(
            0.0,
            280.0,
            visphere::lens::FovAxis::Horizontal,
            1000,
            1000,
        )
        .unwrap(),
    );
    let size = visphere::pose::MarkerSize {
        width: 0.2,
        height: 0.1,
    };
    let side = 100f64.to_radians();
    let sideways = DVec3::new(side.sin(), 0.0, side.cos());
    let poses = [
        visphere::pose::Pose {
            rotation: DMat3::from_rotation_y(side) * DMat3::from_rotation_x(std::f64::consts::PI),
            translation: sideways,
        },
        visphere::pose::Pose {
            rotation: DMat3::from_rotation_x(std::f64::consts::PI - 0.4),
            translation: DVec3::new(0.05, -0.02, 0.8),
        },
    ];
    let behind = size
        .object_points()
        .iter()
        .filter(|p| (poses[0].rotation * **p + poses[0].translation).z < 0.0)
        .count();
    assert!(
        behind >= 2,
        "the side marker should have corners behind the camera's plane"
    );
    let corners = poses
        .iter()
        .map(|pose| {
            size.object_points().map(|p| {
                lens.direction_to_pixel(pose.rotation * p + pose.translation)
                    .unwrap()
                    .to_array()
            })
        })
        .collect();
    (toml, corners, poses.to_vec())
}

fn rotation_of(entry: &serde_json::Value) -> glam::DMat3 {
    let rows: Vec<Vec<f64>> = serde_json::from_value(entry["rotation"].clone()).unwrap();
    glam::DMat3::from_cols_array_2d(&[
        [rows[0][0], rows[1][0], rows[2][0]],
        [rows[0][1], rows[1][1], rows[2][1]],
        [rows[0][2], rows[1][2], rows[2][2]],
    ])
}

#[test]
fn pose_solves_markers_beyond_90_degrees_and_reports_bad_quads_per_quad() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (toml, corners, poses) = fisheye_markers();
    write(d, "fisheye.toml", &toml);
    let quads = serde_json::json!({"quads": [
        {"id": "side", "corners": corners[0]},
        {"id": "front", "corners": corners[1]},
        {"id": "bowtie", "corners": [corners[1][0], corners[1][2], corners[1][1], corners[1][3]]},
        {"id": "three", "corners": [corners[1][0], corners[1][1], corners[1][2]]},
        {"id": "nan", "corners": [[null, 1.0], corners[1][1], corners[1][2], corners[1][3]]},
        {"id": "mirrored", "corners": [corners[1][3], corners[1][2], corners[1][1], corners[1][0]]},
    ]});
    write(d, "corners.json", &quads.to_string());
    for device in ["cpu", "gpu"] {
        if device == "gpu" && common::gpu().is_none() {
            continue;
        }
        let run = visphere(
            d,
            &[
                "--device",
                device,
                "pose",
                "--lens",
                "fisheye.toml",
                "--corners",
                "corners.json",
                "--marker-size",
                "0.2x0.1",
            ],
        );
        assert_eq!(run.code(), 3, "{device}: {}", run.stderr());
        let out: serde_json::Value = serde_json::from_str(&run.stdout()).unwrap();
        let entries = out["quads"].as_array().unwrap();
        assert_eq!(entries.len(), 6);
        let ids: Vec<&str> = entries.iter().map(|e| e["id"].as_str().unwrap()).collect();
        assert_eq!(ids, ["side", "front", "bowtie", "three", "nan", "mirrored"]);
        for (entry, truth) in entries.iter().zip(&poses) {
            assert_eq!(entry["status"], "ok", "{device}: {entry}");
            let rotation = rotation_of(entry);
            let estimate = visphere::pose::Pose {
                rotation,
                translation: glam::DVec3::ZERO,
            };
            let tolerance = if device == "cpu" { 1e-6 } else { 0.01 };
            assert!(
                estimate.rotation_angle_to(truth) < tolerance,
                "{device}: {entry}"
            );
            let t: Vec<f64> = serde_json::from_value(entry["tvec"].clone()).unwrap();
            assert!(
                (glam::DVec3::from_slice(&t) - truth.translation).length() < 1e-4,
                "{device}"
            );
            for key in [
                "rvec",
                "camera_position",
                "corners_camera",
                "reprojection_rms_px",
                "ambiguous",
                "vanishing_angle_deg",
            ] {
                assert!(!entry[key].is_null(), "{device}: no {key} in {entry}");
            }
        }
        assert!(
            entries[2]["status"]
                .as_str()
                .unwrap()
                .contains("self-intersecting"),
            "{}",
            entries[2]
        );
        assert!(
            entries[3]["status"]
                .as_str()
                .unwrap()
                .contains("expected 4 corners"),
            "{}",
            entries[3]
        );
        assert!(
            entries[4]["status"]
                .as_str()
                .unwrap()
                .contains("not an [x, y] pair"),
            "{}",
            entries[4]
        );
        assert!(
            entries[5]["status"].as_str().unwrap().contains("mirrored"),
            "{}",
            entries[5]
        );
        assert!(
            run.stderr().contains("4 of 6 quads failed"),
            "{}",
            run.stderr()
        );
    }
}

#[test]
fn pose_reads_bare_arrays_writes_files_and_draws() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (toml, corners, _) = fisheye_markers();
    write(d, "fisheye.toml", &toml);
    write(d, "corners.json", &serde_json::to_string(&corners).unwrap());
    image::RgbaImage::from_pixel(1000, 1000, image::Rgba([30, 30, 30, 255]))
        .save(d.join("picture.png"))
        .unwrap();
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "fisheye.toml",
            "--corners",
            "corners.json",
            "--marker-size",
            "0.2x0.1",
            "--method",
            "closed-form",
            "-o",
            "poses.json",
            "--draw",
            "picture.png",
            "--draw-output",
            "drawn.png",
        ],
    )
    .success();
    assert!(run.stdout().is_empty());
    let out: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("poses.json")).unwrap()).unwrap();
    assert_eq!(out["method"], "closed-form");
    assert_eq!(out["quads"][0]["id"], "0");
    assert!(out["quads"][0]["pose_matrix"].is_array());
    let drawn = image::open(d.join("drawn.png")).unwrap().into_rgba8();
    let coloured = drawn.pixels().filter(|p| p[0] != 30 || p[1] != 30).count();
    assert!(coloured > 500, "only {coloured} pixels drawn");
    // Outputs are not overwritten, and bad inputs are refused in one line.
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "fisheye.toml",
            "--corners",
            "corners.json",
            "--marker-size",
            "0.2",
            "-o",
            "poses.json",
        ],
    );
    assert_eq!(run.code(), 1);
    write(d, "broken.json", "{\"quads\": [");
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "fisheye.toml",
            "--corners",
            "broken.json",
            "--marker-size",
            "0.2",
        ],
    );
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("broken.json"), "{}", run.stderr());
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "fisheye.toml",
            "--corners",
            "corners.json",
            "--marker-size",
            "0x1",
        ],
    );
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("--marker-size"), "{}", run.stderr());
}

#[test]
fn rectify_quad_and_focal_work_on_the_demo_poster() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    visphere(d, &["demo"]).success();
    let photo = "demo-out/poster-photo.png";
    let corners = "demo-out/poster-corners.json";
    for device in ["cpu", "auto"] {
        let out = format!("rect-{device}.png");
        let run = visphere(
            d,
            &[
                "--device",
                device,
                "rectify-quad",
                photo,
                "--corners",
                corners,
                "-o",
                &out,
                "--width",
                "420",
            ],
        )
        .success();
        assert!(run.stdout().contains("recovered"), "{}", run.stdout());
        let image = image::open(d.join(&out)).unwrap();
        assert_eq!(image.width(), 420);
        // The recovered aspect (about 1.41) sets the height.
        assert!(
            (image.height() as i32 - 297).abs() <= 3,
            "height {}",
            image.height()
        );
    }
    // A given aspect, JPEG output, the whole frame kept.
    visphere(
        d,
        &[
            "rectify-quad",
            photo,
            "--corners",
            corners,
            "-o",
            "a.jpg",
            "--aspect",
            "4:3",
            "--height",
            "300",
            "--interpolation",
            "lanczos3",
            "--keep-frame",
            "--background",
            "#336699",
        ],
    )
    .success();
    let kept = image::open(d.join("a.jpg")).unwrap();
    assert!(kept.width() > 400 && kept.height() > 300);
    // A physical size and a resolution set the output size.
    visphere(
        d,
        &[
            "rectify-quad",
            photo,
            "--corners",
            corners,
            "-o",
            "a3.png",
            "--size",
            "0.42x0.297",
            "--pixels-per-unit",
            "1000",
        ],
    )
    .success();
    let a3 = image::open(d.join("a3.png")).unwrap();
    assert_eq!((a3.width(), a3.height()), (420, 297));
    // focal: JSON with the focal length near the true 1150 px, its field of view, the aspect.
    let run = visphere(
        d,
        &["focal", "--corners", corners, "--image-size", "1600x1200"],
    )
    .success();
    let out: serde_json::Value = serde_json::from_str(&run.stdout()).unwrap();
    let quad = &out["quads"][0];
    let f = quad["focal_px"].as_f64().unwrap();
    assert!((f - 1150.0).abs() < 20.0, "{f}");
    assert!(quad["fov_deg"]["horizontal"].as_f64().unwrap() > 60.0);
    assert!((quad["aspect"].as_f64().unwrap() - 1.414).abs() < 0.02);
    assert!(quad["vanishing_x"].is_array());
}

#[test]
fn rectify_quad_refuses_bad_quads_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    image::RgbaImage::from_pixel(400, 300, image::Rgba([100, 100, 100, 255]))
        .save(d.join("p.png"))
        .unwrap();
    let cases = [
        (
            "collinear",
            "[[[10,10],[100,10],[200,10],[10,200]]]",
            "collinear",
        ),
        (
            "bowtie",
            "[[[10,10],[300,250],[300,10],[10,250]]]",
            "self-intersecting",
        ),
        (
            "outside",
            "[[[-50,10],[300,10],[300,250],[10,250]]]",
            "outside",
        ),
        (
            "mirrored",
            "[[[10,250],[300,250],[300,10],[10,10]]]",
            "counter-clockwise",
        ),
        ("square", "[[[50,50],[250,50],[250,250],[50,250]]]", ""),
        (
            "trapezoid",
            "[[[80,50],[220,50],[250,250],[50,250]]]",
            "parallel",
        ),
    ];
    for (name, quads, needle) in cases {
        write(d, &format!("{name}.json"), quads);
        let run = visphere(
            d,
            &[
                "--device",
                "cpu",
                "rectify-quad",
                "p.png",
                "--corners",
                &format!("{name}.json"),
                "-o",
                &format!("{name}.png"),
            ],
        );
        if name == "square" {
            // No perspective: the aspect comes straight from the picture.
            assert_eq!(run.code(), 0, "{}", run.stderr());
            continue;
        }
        assert_eq!(run.code(), 1, "{name}: {}", run.stderr());
        assert!(run.stderr().contains(needle), "{name}: {}", run.stderr());
        assert_eq!(
            run.stderr().trim_end().lines().count(),
            1,
            "{name}: {}",
            run.stderr()
        );
        assert!(!d.join(format!("{name}.png")).exists());
    }
    // focal reports the undefined case with its reason and a non-zero exit.
    let run = visphere(
        d,
        &[
            "focal",
            "--corners",
            "trapezoid.json",
            "--image-size",
            "400x300",
        ],
    );
    assert_eq!(run.code(), 3);
    let out: serde_json::Value = serde_json::from_str(&run.stdout()).unwrap();
    assert!(out["quads"][0]["focal_px"].is_null());
    assert!(
        out["quads"][0]["focal_undefined"]
            .as_str()
            .unwrap()
            .contains("parallel")
    );
}

#[test]
fn rectify_batches_skip_bad_inputs_resume_and_shard() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 320\nheight = 240\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 160\nheight = 120\nfov_deg = 100.0\nyaw_deg = 15.0\n",
    );
    write(
        d,
        "equirect.toml",
        "projection = \"equirectangular\"\nwidth = 256\nheight = 128\n",
    );
    std::fs::create_dir(d.join("in")).unwrap();
    for i in 0..5 {
        image::RgbaImage::from_fn(320, 240, |x, y| {
            image::Rgba([(x + i * 10) as u8, y as u8, 128, 255])
        })
        .save(d.join(format!("in/f{i}.png")))
        .unwrap();
    }
    write(d, "in/corrupt.jpg", "not a jpeg");
    image::RgbaImage::new(100, 100)
        .save(d.join("in/small.png"))
        .unwrap();
    for device in ["cpu", "auto"] {
        let out = format!("out-{device}");
        let run = visphere(
            d,
            &[
                "--device",
                device,
                "rectify",
                "--lens",
                "fisheye.toml",
                "--view",
                "view.toml",
                "in",
                "--output-dir",
                &out,
            ],
        );
        assert_eq!(run.code(), 3, "{}", run.stderr());
        assert!(
            run.stderr().contains("5 written, 0 skipped, 2 failed"),
            "{}",
            run.stderr()
        );
        assert!(
            run.stderr().contains("corrupt.jpg") && run.stderr().contains("small.png"),
            "{}",
            run.stderr()
        );
        for i in 0..5 {
            let picture = image::open(d.join(format!("{out}/f{i}.png"))).unwrap();
            assert_eq!((picture.width(), picture.height()), (160, 120));
        }
        assert!(!d.join(format!("{out}/corrupt.png")).exists());
    }
    // GPU and CPU outputs agree within 1 LSB.
    let a = image::open(d.join("out-cpu/f3.png")).unwrap().into_rgba8();
    let b = image::open(d.join("out-auto/f3.png")).unwrap().into_rgba8();
    assert!(
        a.as_raw()
            .iter()
            .zip(b.as_raw())
            .all(|(x, y)| x.abs_diff(*y) <= 1)
    );
    // Existing outputs: refused without --overwrite, kept with --skip-existing.
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "rectify",
            "--lens",
            "fisheye.toml",
            "--view",
            "view.toml",
            "in/f*.png",
            "--output-dir",
            "out-cpu",
        ],
    );
    assert_eq!(run.code(), 3);
    assert!(run.stderr().contains("--overwrite"), "{}", run.stderr());
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "rectify",
            "--lens",
            "fisheye.toml",
            "--view",
            "view.toml",
            "in/f*.png",
            "--output-dir",
            "out-cpu",
            "--skip-existing",
        ],
    )
    .success();
    assert!(
        run.stderr().contains("0 written, 5 skipped, 0 failed"),
        "{}",
        run.stderr()
    );
    // Shards split the sorted list deterministically: item i goes to shard i mod N.
    for shard in 0..2 {
        let run = visphere(
            d,
            &[
                "--device",
                "cpu",
                "rectify",
                "--lens",
                "fisheye.toml",
                "--view",
                "equirect.toml",
                "in/f*.png",
                "--output-dir",
                "sharded",
                "--shard",
                &format!("{shard}/2"),
                "--format",
                "jpg",
            ],
        )
        .success();
        let expected = if shard == 0 { 3 } else { 2 };
        assert!(
            run.stderr().contains(&format!("{expected} written")),
            "{}",
            run.stderr()
        );
    }
    let slurm = visphere_with_env(
        d,
        &[
            "--device",
            "cpu",
            "rectify",
            "--lens",
            "fisheye.toml",
            "--view",
            "equirect.toml",
            "in/f*.png",
            "--output-dir",
            "slurm",
            "--shard",
            "slurm",
        ],
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "5"),
        ],
    )
    .success();
    assert!(slurm.stderr().contains("1 written"), "{}", slurm.stderr());
    assert!(d.join("slurm/f1.png").exists());
    // Exported maps for other tools.
    for (output, files) in [
        ("st.exr", vec!["st.exr"]),
        ("cv.npy", vec!["cv.npy"]),
        ("ff.pgm", vec!["ff_x.pgm", "ff_y.pgm"]),
    ] {
        visphere(
            d,
            &[
                "bake",
                "--lens",
                "fisheye.toml",
                "--view",
                "view.toml",
                "--output",
                output,
            ],
        )
        .success();
        for file in files {
            assert!(d.join(file).exists(), "{file}");
        }
    }
}

#[test]
fn rectify_keeps_16_bit_and_float_depth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 160\nheight = 120\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 80\nheight = 60\nfov_deg = 90.0\n",
    );
    let deep = image::ImageBuffer::<image::Rgba<u16>, Vec<u16>>::from_fn(160, 120, |x, y| {
        image::Rgba([(x * 400) as u16, (y * 500) as u16, 1234, 65535])
    });
    deep.save(d.join("deep.png")).unwrap();
    let hdr = visphere::cpu::sampling::FloatImage {
        width: 160,
        height: 120,
        pixels: (0..160 * 120)
            .map(|i| [(i % 160) as f32 / 20.0, 0.5, 2.5, 1.0])
            .collect(),
        unit_range: false,
    };
    visphere::io::picture::write_picture_at_depth(
        &d.join("hdr.exr"),
        &visphere::io::picture::Picture::Float(hdr),
    )
    .unwrap();
    for device in ["cpu", "auto"] {
        let out = format!("out-{device}");
        visphere(
            d,
            &[
                "--device",
                device,
                "rectify",
                "--lens",
                "fisheye.toml",
                "--view",
                "view.toml",
                "deep.png",
                "hdr.exr",
                "--output-dir",
                &out,
            ],
        )
        .success();
        match visphere::io::picture::read_picture(&d.join(format!("{out}/deep.png"))).unwrap() {
            visphere::io::picture::Picture::Rgba16(f) => {
                let levels: std::collections::BTreeSet<u32> =
                    f.pixels.iter().map(|p| p[0].to_bits()).collect();
                assert!(
                    levels.len() > 256,
                    "only {} levels: not 16-bit",
                    levels.len()
                );
            }
            other => panic!("{device}: deep.png came back {}", other.depth_name()),
        }
        match visphere::io::picture::read_picture(&d.join(format!("{out}/hdr.exr"))).unwrap() {
            visphere::io::picture::Picture::Float(f) => assert!(
                f.pixels
                    .iter()
                    .any(|p| p[0] > 5.0 && (p[2] - 2.5).abs() < 1e-5)
            ),
            other => panic!("{device}: hdr.exr came back {}", other.depth_name()),
        }
    }
}

/// A picture wider than the GPU's largest texture (16384 px on lavapipe) is still reprojected:
/// on the CPU path, with the same result a smaller picture would get.
#[test]
fn rectify_handles_pictures_beyond_the_gpu_texture_limit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "wide.toml",
        "k = 0.0\nwidth = 17000\nheight = 8\nfov_deg = 300.0\n",
    );
    // An odd height puts a row of pixel centres on the equator, inside the thin picture.
    write(
        d,
        "view.toml",
        "projection = \"equirectangular\"\nwidth = 64\nheight = 33\n",
    );
    image::RgbaImage::from_fn(17000, 8, |x, _| {
        image::Rgba([(x % 256) as u8, 100, 50, 255])
    })
    .save(d.join("wide.png"))
    .unwrap();
    let run = visphere(
        d,
        &[
            "rectify",
            "--lens",
            "wide.toml",
            "--view",
            "view.toml",
            "wide.png",
            "--output-dir",
            "out",
        ],
    )
    .success();
    assert!(run.stderr().contains("1 written"), "{}", run.stderr());
    let gpu_out = image::open(d.join("out/wide.png")).unwrap().into_rgba8();
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "rectify",
            "--lens",
            "wide.toml",
            "--view",
            "view.toml",
            "wide.png",
            "--output-dir",
            "cpu",
        ],
    )
    .success();
    let cpu_out = image::open(d.join("cpu/wide.png")).unwrap().into_rgba8();
    assert_eq!(gpu_out, cpu_out);
    assert!(gpu_out.pixels().any(|p| p[3] == 255), "nothing was sampled");
}
