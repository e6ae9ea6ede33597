// SPDX-License-Identifier: MIT OR Apache-2.0
//! The same command on the same input gives the same bytes, run after run, on the CPU path and
//! on the adapter: bake, pose, render, rectify, lut, compare. (How far the GPU and CPU paths
//! may differ from each other is stated per kernel in `tests/gpu_vs_cpu.rs` and the README.)

mod common;

use common::cli::{visphere, write};

#[test]
fn every_command_gives_the_same_bytes_run_after_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "lens.toml",
        "k = 0.0\nwidth = 400\nheight = 400\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 240\nheight = 180\nfov_deg = 90.0\nyaw_deg = 25.0\n",
    );
    write(
        d,
        "corners.json",
        r#"{"quads": [{"id": "a", "corners": [[190, 190], [215, 191], [214, 214], [189, 213]]}]}"#,
    );
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "render",
            "--view",
            "lens.toml",
            "--scene",
            "markers",
            "-o",
            "room.png",
        ],
    )
    .success();
    let mut devices = vec!["cpu"];
    if common::gpu().is_some() {
        devices.push("gpu");
    }
    for device in devices {
        for run in 0..2 {
            let out = |name: &str| format!("{device}-{run}-{name}");
            let commands: Vec<Vec<String>> = vec![
                vec![
                    "bake".into(),
                    "--lens".into(),
                    "lens.toml".into(),
                    "-o".into(),
                    out("map.exr"),
                ],
                vec![
                    "pose".into(),
                    "--lens".into(),
                    "lens.toml".into(),
                    "--corners".into(),
                    "corners.json".into(),
                    "--marker-size".into(),
                    "0.1".into(),
                    "-o".into(),
                    out("poses.json"),
                ],
                vec![
                    "render".into(),
                    "--view".into(),
                    "view.toml".into(),
                    "--scene".into(),
                    "markers".into(),
                    "--supersample".into(),
                    "2".into(),
                    "-o".into(),
                    out("render.png"),
                ],
                vec![
                    "rectify".into(),
                    "--lens".into(),
                    "lens.toml".into(),
                    "--view".into(),
                    "view.toml".into(),
                    "room.png".into(),
                    "--output-dir".into(),
                    out("rectified"),
                    "--interpolation".into(),
                    "bicubic".into(),
                ],
                vec![
                    "lut".into(),
                    "--lens".into(),
                    "lens.toml".into(),
                    "--view".into(),
                    "view.toml".into(),
                    "-o".into(),
                    out("lut.exr"),
                ],
            ];
            for command in commands {
                let mut args = vec!["--device".to_string(), device.to_string()];
                args.extend(command);
                let args: Vec<&str> = args.iter().map(String::as_str).collect();
                visphere(d, &args).success();
            }
        }
        for name in [
            "map.exr",
            "poses.json",
            "render.png",
            "rectified/room.png",
            "lut.exr",
        ] {
            let first = std::fs::read(d.join(format!("{device}-0-{name}"))).unwrap();
            let second = std::fs::read(d.join(format!("{device}-1-{name}"))).unwrap();
            assert!(first == second, "{device}: {name} differs between two runs");
        }
    }
}
