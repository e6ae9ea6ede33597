// SPDX-License-Identifier: MIT OR Apache-2.0
//! Outputs under faults, the real binary: a batch killed with SIGKILL leaves no partial file under
//! a final name and `--skip-existing` then completes it with the bytes of an uninterrupted run,
//! on the CPU path and on the adapter, and one interrupted (SIGINT, or SIGTERM with its stderr
//! closed) removes the outputs it was writing and exits 130; two processes writing one output: one wins, the other reports it, and
//! the file is whole.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::cli::{rectify_args, write};
use glam::DVec3;
use visphere::io::atomic::Overwrite;
use visphere::io::picture::write_picture_at_depth;
use visphere::lens::{FovAxis, UniversalLens};
use visphere::picture::Picture;
use visphere::scene::SceneKind;
use visphere::view::{Projection, View};

fn visphere_command(dir: &Path, args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_visphere"));
    command
        .current_dir(dir)
        .args(args)
        .env("XDG_RUNTIME_DIR", dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

/// Final-named files of `dir` (temporary files start with a dot), sorted.
fn final_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !n.starts_with('.'))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

fn fixtures(d: &Path, count: usize) {
    write(
        d,
        "lens.toml",
        "k = 0.0\nwidth = 640\nheight = 640\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 480\nheight = 360\nfov_deg = 100.0\nyaw_deg = 20.0\n",
    );
    std::fs::create_dir_all(d.join("in")).unwrap();
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 640, 640).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(fisheye), 0.0, 0.0, 0.0);
    for i in 0..count {
        let camera = DVec3::new(0.05 * i as f64, -0.1, 0.2);
        let picture = visphere::cpu::scene::render(&view, SceneKind::Markers, &[], camera, 1);
        write_picture_at_depth(
            &d.join(format!("in/frame-{i:03}.png")),
            &Picture::Rgba8(picture),
            Overwrite::Refuse,
        )
        .unwrap();
    }
}

#[test]
fn a_killed_batch_leaves_no_partial_output_and_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let count = 16;
    fixtures(d, count);
    let mut devices = vec!["cpu"];
    if common::gpu().is_some() {
        devices.push("gpu");
    }
    for device in devices {
        let (reference, interrupted) = (format!("ref-{device}"), format!("out-{device}"));
        let batch = |output: &str, extra: &[&str]| {
            let mut args = vec![
                "--device",
                device,
                "rectify",
                "--lens",
                "lens.toml",
                "--view",
                "view.toml",
                "in",
                "--output-dir",
                output,
                "--interpolation",
                "lanczos3",
                "--supersample",
                "3",
            ];
            args.extend_from_slice(extra);
            visphere_command(d, &args)
        };
        let status = batch(&reference, &[]).status().unwrap();
        assert!(status.success(), "{device}: the reference batch failed");
        assert_eq!(final_files(&d.join(&reference)).len(), count);

        // Killed (SIGKILL) once its first outputs are in place.
        let mut child = batch(&interrupted, &[]).spawn().unwrap();
        let started = Instant::now();
        while final_files(&d.join(&interrupted)).len() < 3
            && started.elapsed() < Duration::from_secs(60)
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let survivors = final_files(&d.join(&interrupted));
        eprintln!(
            "{device}: {} of {count} outputs written before the kill",
            survivors.len()
        );
        for name in &survivors {
            let (ours, theirs) = (
                std::fs::read(d.join(&interrupted).join(name)).unwrap(),
                std::fs::read(d.join(&reference).join(name)).unwrap(),
            );
            assert!(
                ours == theirs,
                "{device}: {name} under its final name is not whole"
            );
        }

        // Resumed: the rest written, every file the uninterrupted run's bytes.
        let status = batch(&interrupted, &["--skip-existing"]).status().unwrap();
        assert!(status.success(), "{device}: the resumed batch failed");
        let done = final_files(&d.join(&interrupted));
        assert_eq!(done, final_files(&d.join(&reference)), "{device}");
        for name in &done {
            assert!(
                std::fs::read(d.join(&interrupted).join(name)).unwrap()
                    == std::fs::read(d.join(&reference).join(name)).unwrap(),
                "{device}: {name} differs from the uninterrupted run"
            );
        }

        // Interrupted (SIGINT, as Ctrl-C sends it) once its first outputs are in place: exit
        // 130, no temporary file left (the outputs being written are removed), the rest whole.
        // Then SIGTERM (a job scheduler's stop) with stderr a closed pipe (its reader gone): the
        // handler's one line has nowhere to go, and it still removes them and exits 130 (it had
        // panicked on that line and left the batch running until SIGKILL).
        for (signal, stderr_closed) in [("INT", false), ("TERM", true)] {
            let stopped = format!("{signal}-{device}");
            let mut command = batch(&stopped, &[]);
            if stderr_closed {
                let (reader, writer) = std::io::pipe().unwrap();
                drop(reader);
                command.stderr(Stdio::from(writer));
            }
            let child = command.spawn().unwrap();
            let started = Instant::now();
            while final_files(&d.join(&stopped)).len() < 3
                && started.elapsed() < Duration::from_secs(60)
            {
                std::thread::sleep(Duration::from_millis(5));
            }
            let sent = Command::new("kill")
                .args([&format!("-{signal}"), &child.id().to_string()])
                .status()
                .unwrap();
            assert!(sent.success(), "kill -{signal}");
            let output = common::cli::wait_with_deadline(child, Duration::from_secs(60))
                .unwrap_or_else(|| panic!("{device}: still running 60 s after SIG{signal}"));
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(
                output.status.code(),
                Some(130),
                "{device} SIG{signal}: {stderr}"
            );
            if !stderr_closed {
                assert!(stderr.contains("interrupted;"), "{device}: {stderr}");
            }
            let left: Vec<String> = std::fs::read_dir(d.join(&stopped))
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect();
            assert!(
                left.iter().all(|n| !n.starts_with('.')) && left.len() < count,
                "{device} SIG{signal}: {left:?}"
            );
            for name in &left {
                assert!(
                    std::fs::read(d.join(&stopped).join(name)).unwrap()
                        == std::fs::read(d.join(&reference).join(name)).unwrap(),
                    "{device} SIG{signal}: {name} under its final name is not whole"
                );
            }
            eprintln!(
                "{device}: {} of {count} outputs written before SIG{signal}; {}",
                left.len(),
                stderr.trim_end().lines().last().unwrap_or_default()
            );
        }
    }
}

#[test]
fn two_writers_of_one_output_one_wins_and_the_other_reports_it() {
    let mut devices = vec!["cpu"];
    if common::gpu().is_some() {
        devices.push("gpu");
    }
    for device in devices {
        two_writers(device);
    }
}

fn two_writers(device: &str) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "lens.toml",
        "k = 0.0\nwidth = 1600\nheight = 1600\nfov_deg = 200.0\n",
    );
    for round in 0..6 {
        let output = format!("map-{round}.exr");
        let spawn = || {
            visphere_command(
                d,
                &[
                    "--device",
                    device,
                    "bake",
                    "--lens",
                    "lens.toml",
                    "-o",
                    &output,
                ],
            )
            .spawn()
            .unwrap()
        };
        let (first, second) = (spawn(), spawn());
        let results = [
            first.wait_with_output().unwrap(),
            second.wait_with_output().unwrap(),
        ];
        let winners = results.iter().filter(|r| r.status.success()).count();
        assert_eq!(
            winners, 1,
            "{device} round {round}: {winners} writers succeeded"
        );
        let loser = results.iter().find(|r| !r.status.success()).unwrap();
        let message = String::from_utf8_lossy(&loser.stderr);
        assert!(
            message.contains(&output)
                && (message.contains("exists") || message.contains("appeared")),
            "round {round}: {message}"
        );
        let map = visphere::io::vector_map::read_vector_map(&d.join(&output)).unwrap();
        assert_eq!((map.width, map.height), (1600, 1600));
        assert_eq!(
            final_files(d)
                .iter()
                .filter(|n| n.ends_with(".exr"))
                .count(),
            round + 1
        );
    }
    // No temporary file is left by a writer that lost.
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".visphere-tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// Two workers given one list with `--skip-existing` (no shards, as a re-queued cluster task
/// runs beside its first try): every output is written by one of them, whole, and an output the
/// other finds written while it worked on it is skipped, not a failure; both exit 0.
#[test]
fn two_skip_existing_workers_on_one_list_share_it_without_failures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let count = 24;
    fixtures(d, count);
    let worker = || {
        visphere_command(
            d,
            &rectify_args(
                "lens.toml",
                "view.toml",
                &["in", "--output-dir", "out", "--skip-existing"],
            ),
        )
        .spawn()
        .unwrap()
    };
    let (first, second) = (worker(), worker());
    let mut written = 0;
    for run in [
        first.wait_with_output().unwrap(),
        second.wait_with_output().unwrap(),
    ] {
        let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(run.status.success(), "{stderr}");
        let summary = stderr
            .lines()
            .find(|l| l.contains(" written, "))
            .unwrap_or_else(|| panic!("no summary: {stderr}"));
        let numbers: Vec<usize> = summary
            .split(|c: char| !c.is_ascii_digit())
            .filter_map(|n| n.parse().ok())
            .collect();
        let (this_written, skipped, failed) = (numbers[0], numbers[1], numbers[2]);
        assert_eq!((this_written + skipped, failed), (count, 0), "{summary}");
        written += this_written;
    }
    assert_eq!(written, count, "each output written once");
    let outputs = final_files(&d.join("out"));
    assert_eq!(outputs.len(), count);
    for name in outputs {
        let picture = visphere::io::picture::read_picture(&d.join("out").join(&name)).unwrap();
        assert_eq!(picture.size(), (480, 360), "{name}");
    }
}

/// `args` run by the real binary with its address space limited to `limit_bytes` (`ulimit -v`,
/// as a small container or a shared cluster node limits it); its exit code and stderr.
fn run_with_memory_limit(dir: &Path, limit_bytes: u64, args: &[String]) -> (Option<i32>, String) {
    let binary = env!("CARGO_BIN_EXE_visphere");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!(
        "ulimit -v {} && exec '{binary}' {}",
        limit_bytes / 1024,
        quoted.join(" ")
    );
    let output = Command::new("sh")
        .current_dir(dir)
        .args(["-c", &script])
        .env("XDG_RUNTIME_DIR", dir)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("sh runs");
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Buffers within the input limits but beyond what the process may allocate: a one-line error
/// naming the buffer and its size, exit 1, nothing written; never the allocator's abort (exit
/// 134 with a backtrace), whichever buffer is first too big.
#[test]
fn allocations_the_process_cannot_make_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let lens = |side: u32| format!("k = 0.0\nfov_deg = 180.0\nwidth = {side}\nheight = {side}\n");
    write(dir.path(), "big.toml", &lens(16384));
    write(dir.path(), "small.toml", &lens(64));
    let view = "k = 1.0\nfov_deg = 90.0\nwidth = 16384\nheight = 16384\n";
    write(dir.path(), "view.toml", view);
    // A million quads (26 MB of corners): their batch needs 1.7 GB.
    let quad = "[[30,30],[34,30],[34,34],[30,34]]";
    write(
        dir.path(),
        "many.json",
        &format!("[{}]", vec![quad; 1_000_000].join(",")),
    );
    let cpu = |args: &str| -> Vec<String> {
        ["--device", "cpu"]
            .into_iter()
            .chain(args.split(' '))
            .map(String::from)
            .collect()
    };
    let small_render = cpu("render --view small.toml -o small.png");
    let (code, stderr) = run_with_memory_limit(dir.path(), 4 << 30, &small_render);
    assert_eq!(code, Some(0), "a small render fits: {stderr}");
    // 1.5 GB of address space: a 4 GiB vector map, a 2 GiB reprojection map (a batch's, a
    // LUT's); 1 GB: a 1 GiB rendered picture.
    for (limit, args, expected) in [
        (
            1_500_000_000,
            cpu("bake --lens big.toml -o out.exr"),
            "out of memory: the 16384x16384 vector map needs 4.0 GiB",
        ),
        (
            1_500_000_000,
            cpu("rectify --lens small.toml --view view.toml --output-dir rectified small.png"),
            "out of memory: the 16384x16384 reprojection map needs 2.0 GiB",
        ),
        (
            1_500_000_000,
            cpu("lut --lens small.toml --view view.toml -o lut.exr"),
            "out of memory: the 16384x16384 reprojection map needs 2.0 GiB",
        ),
        (
            1_000_000_000,
            cpu("render --view view.toml -o out.png"),
            "out of memory: the 16384x16384 rendered picture needs 1.0 GiB",
        ),
        (
            600_000_000,
            cpu("pose --lens small.toml --corners many.json --marker-size 0.1 -o poses.json"),
            "out of memory: many.json: solving its 1000000 quads needs 572.2 MiB",
        ),
    ] {
        let (code, stderr) = run_with_memory_limit(dir.path(), limit, &args);
        assert_eq!(code, Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("backtrace"), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
    }
    assert_eq!(
        final_files(dir.path()),
        [
            "big.toml",
            "many.json",
            "small.png",
            "small.toml",
            "small.truth.json",
            "view.toml"
        ],
        "nothing written by the failed runs"
    );
}
