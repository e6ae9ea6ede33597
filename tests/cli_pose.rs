// SPDX-License-Identifier: MIT OR Apache-2.0
//! The real `visphere pose` command, run in a temporary directory.

mod common;

use common::cli::{pose_args, visphere, visphere_with_stdin, write};
use visphere::lens::Lens;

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

/// Of many failed quads the first 20 are listed, the rest counted (each quad's status is in the
/// pose file), for `pose` and `focal`: a corner file of a million bad quads printed a million
/// lines.
#[test]
fn many_failed_quads_are_listed_twenty_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "lens.toml",
        "k = 0.0\nwidth = 64\nheight = 48\nfov_deg = 200.0\n",
    );
    let bad = "[[30,30],[30,30],[34,34],[30,34]]";
    write(d, "bad.json", &format!("[{}]", vec![bad; 25].join(",")));
    for args in [
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "lens.toml",
            "--corners",
            "bad.json",
            "--marker-size",
            "0.1",
            "-o",
            "p.json",
        ][..],
        &["focal", "--corners", "bad.json", "--image-size", "64x48"][..],
    ] {
        let run = visphere(d, args);
        assert_eq!(run.code(), 3, "{}", run.stderr());
        let listed = run
            .stderr()
            .lines()
            .filter(|l| l.starts_with("  ") && l.contains(": "))
            .count();
        assert_eq!(listed, 20, "{}", run.stderr());
        assert!(
            run.stderr()
                .contains("... and 5 more (each quad's status is in the output)"),
            "{}",
            run.stderr()
        );
    }
    let poses: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("p.json")).unwrap()).unwrap();
    assert_eq!(poses["quads"].as_array().unwrap().len(), 25);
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
        &pose_args(
            "corners.json",
            "0.2x0.1",
            &[
                "--method",
                "closed-form",
                "-o",
                "poses.json",
                "--draw",
                "picture.png",
                "--draw-output",
                "drawn.png",
            ],
        ),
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
    // On a float picture, read as the detector reads pictures (an EXR failed with "The image
    // format OpenExr is not supported" once): drawn on at 8 bits, 0.5 becoming 128.
    let grey = visphere::picture::FloatImage {
        width: 1000,
        height: 1000,
        pixels: vec![[0.5, 0.5, 0.5, 1.0]; 1000 * 1000],
        unit_range: false,
    };
    visphere::io::picture::write_picture_at_depth(
        &d.join("picture.exr"),
        &visphere::picture::Picture::Float(grey),
        Default::default(),
    )
    .unwrap();
    let args = pose_args(
        "corners.json",
        "0.2x0.1",
        &[
            "-o",
            "poses-exr.json",
            "--draw",
            "picture.exr",
            "--draw-output",
            "drawn-exr.png",
        ],
    );
    visphere(d, &args).success();
    let drawn = image::open(d.join("drawn-exr.png")).unwrap().into_rgba8();
    assert_eq!(drawn.get_pixel(0, 0).0, [128, 128, 128, 255]);
    let coloured = drawn
        .pixels()
        .filter(|p| p[0] != 128 || p[1] != 128)
        .count();
    assert!(coloured > 500, "only {coloured} pixels drawn on the EXR");
    // `--corners -` reads the standard input (`visphere detect ... | visphere pose --corners -`)
    // and gives what the file gives.
    let from_file = visphere(d, &pose_args("corners.json", "0.2x0.1", &[])).success();
    let corners_text = std::fs::read(d.join("corners.json")).unwrap();
    let from_stdin =
        visphere_with_stdin(d, &pose_args("-", "0.2x0.1", &[]), &corners_text).success();
    assert_eq!(from_stdin.stdout(), from_file.stdout());
    // The AprilTag library's order (bottom-left, bottom-right, top-right, top-left), read with
    // --corner-order apriltag, solves as the file in OpenCV's order; without it, each quad is
    // mirrored, and the message says which option reads it.
    // (This file is a bare array of quads.)
    let mut reversed: serde_json::Value = serde_json::from_slice(&corners_text).unwrap();
    for quad in reversed.as_array_mut().unwrap() {
        quad.as_array_mut().unwrap().reverse();
    }
    write(d, "apriltag.json", &reversed.to_string());
    let by_apriltag = visphere(
        d,
        &pose_args("apriltag.json", "0.2x0.1", &["--corner-order", "apriltag"]),
    )
    .success();
    assert_eq!(by_apriltag.stdout(), from_file.stdout());
    let unordered = visphere(d, &pose_args("apriltag.json", "0.2x0.1", &[]));
    assert_eq!(unordered.code(), 3, "{}", unordered.stderr());
    assert!(
        unordered.stdout().contains("the quad is mirrored")
            && unordered.stdout().contains("--corner-order apriltag"),
        "{}",
        unordered.stdout()
    );
    // `-o -` is the standard output too (it wrote a file `-`).
    let dash = visphere(d, &pose_args("corners.json", "0.2x0.1", &["-o", "-"])).success();
    assert_eq!(dash.stdout(), from_file.stdout());
    assert!(!d.join("-").exists(), "`-o -` wrote a file `-`");
    // One standard input for one input: the second `-` is refused by name (it read the first's
    // end and said "-: not valid JSON: EOF while parsing").
    let lens_text = std::fs::read(d.join("fisheye.toml")).unwrap();
    let twice = visphere_with_stdin(
        d,
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "-",
            "--corners",
            "-",
            "--marker-size",
            "0.2",
        ],
        &lens_text,
    );
    assert_eq!(twice.code(), 1, "{}", twice.stderr());
    assert!(
        twice.stderr().contains(
            "-: the standard input was already read for another input of this run; at most one \
             input can be `-`"
        ),
        "{}",
        twice.stderr()
    );
    let broken = visphere_with_stdin(d, &pose_args("-", "0.2", &[]), b"{");
    assert_eq!(broken.code(), 1);
    assert!(
        broken.stderr().contains("-: not valid JSON"),
        "{}",
        broken.stderr()
    );
    // Outputs are not overwritten, and bad inputs are refused in one line.
    let run = visphere(d, &pose_args("corners.json", "0.2", &["-o", "poses.json"]));
    assert_eq!(run.code(), 1);
    write(d, "broken.json", "{\"quads\": [");
    let run = visphere(d, &pose_args("broken.json", "0.2", &[]));
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("broken.json"), "{}", run.stderr());
    let run = visphere(d, &pose_args("corners.json", "0x1", &[]));
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("--marker-size"), "{}", run.stderr());
}
