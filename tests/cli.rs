// SPDX-License-Identifier: MIT OR Apache-2.0
//! The real `visphere` binary, run in a temporary directory: lens files, bake, devices, demo.

mod common;

use common::cli::{
    NO_VULKAN, pose_args, rectify_args, visphere, visphere_with_env, wait_with_deadline, write,
};
use visphere::io::lens_file::load_lens;
use visphere::io::vector_map::read_vector_map;
use visphere::lens::Lens;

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
            "zero-width.toml",
            "k = 0.0\nwidth = 0\nheight = 10\nfov_deg = 200.0\n",
            "`width`: must be at least 1 pixel",
        ),
        (
            "huge.toml",
            "k = 0.0\nwidth = 1000000\nheight = 1000000\nfov_deg = 200.0\n",
            "above visphere's limit",
        ),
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
    // The output's mode is any new file's (0666 less the umask, as `write` made the lens file):
    // temporary files are made 0600, which outputs once kept.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = |name: &str| d.join(name).metadata().unwrap().permissions().mode() & 0o777;
        assert_eq!(mode("taken.png"), mode("fisheye.toml"));
        assert_ne!(mode("taken.png"), 0o600);
    }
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
        "markers-fisheye-200.png",
        "markers-fisheye-200.corners.json",
        "markers-fisheye-200-poses.png",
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
    let stdout = run.stdout();
    assert!(stdout.contains("device: cpu"), "{stdout}");
    // The CPU path's sampling code and the JPEG codec's SIMD, asked of libjpeg-turbo itself;
    // where the build had nasm (.ci/run installs it) it must have SIMD.
    let sampling = stdout
        .lines()
        .find_map(|l| l.strip_prefix("cpu sampling: "));
    assert!(
        matches!(sampling, Some("AVX-512F" | "AVX2 and FMA" | "scalar")),
        "{stdout}"
    );
    let jpeg = stdout
        .lines()
        .find_map(|l| l.strip_prefix("jpeg codec: "))
        .unwrap_or_else(|| panic!("no jpeg codec line in\n{stdout}"));
    assert!(jpeg.starts_with("libjpeg-turbo with"), "{stdout}");
    if std::env::var_os("VISPHERE_REQUIRE_JPEG_SIMD").is_some_and(|v| v == "1") {
        assert_eq!(jpeg, "libjpeg-turbo with SIMD", "{stdout}");
    }
}

/// `visphere ... | head -1`: a stdout whose reader is gone. Each command runs with a pipe whose
/// read end is closed before it starts, so its every write to stdout fails (EPIPE): no panic (it
/// was one, exit 101 with a backtrace), the job still done, and the exit code the command's own.
/// A stdout that fails otherwise (`> /dev/full`) is an error naming stdout.
#[test]
fn a_closed_stdout_ends_nothing_and_keeps_the_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    let rectangle =
        r#"{"quads": [{"id": "far", "corners": [[10, 10], [50, 12], [52, 40], [8, 38]]}]}"#;
    write(d, "quad.json", rectangle);
    let run_into = |stdout: std::process::Stdio, args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_visphere"))
            .current_dir(d)
            .args(args)
            .env("XDG_RUNTIME_DIR", d)
            .stdout(stdout)
            .stderr(std::process::Stdio::piped())
            .output()
            .expect("run visphere")
    };
    let closed_pipe = || {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        std::process::Stdio::from(writer)
    };
    let cases: [(&[&str], i32, &str); 5] = [
        (&["--device", "cpu", "info"], 0, ""),
        (&["lens", "info", "fisheye.toml"], 0, ""),
        (&["shader", "--model", "kb4", "--lang", "glsl"], 0, ""),
        (
            &[
                "--device",
                "cpu",
                "bake",
                "--lens",
                "fisheye.toml",
                "-o",
                "map.png",
            ],
            0,
            "",
        ),
        // Its principal point far off: the quad fits no focal length, exit 3, said on stderr.
        (
            &[
                "focal",
                "--corners",
                "quad.json",
                "--image-size",
                "99999999x99999999",
            ],
            3,
            "1 quad has no focal length",
        ),
    ];
    for (args, code, says) in cases {
        let output = run_into(closed_pipe(), args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(code), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    let map =
        read_vector_map(&d.join("map.png")).expect("the map, written though stdout was closed");
    assert_eq!((map.width, map.height), (320, 240));
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let output = run_into(full.into(), &["lens", "info", "fisheye.toml"]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains("writing to stdout") && !stderr.contains("panicked"),
            "{stderr}"
        );
    }
}

/// `visphere ... 2>&1 | head -1`: a stderr whose reader is gone. An error is still exit 1 (the
/// message could not be printed: it had been a panic, exit 101), a batch with a failing quad
/// still exit 3, and a batch of pictures still writes every output and ends: its encoder
/// threads had panicked on their progress line and left the batch waiting for them forever.
#[test]
fn a_closed_stderr_ends_nothing_and_keeps_the_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    write(
        d,
        "quads.json",
        r#"{"quads": [{"id": "ok", "corners": [[140, 100], [180, 100], [180, 140], [140, 140]]},
                      {"id": "short", "corners": [[1, 2], [3, 4]]}]}"#,
    );
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "render",
            "--view",
            "fisheye.toml",
            "-o",
            "room.png",
        ],
    )
    .success();
    std::fs::create_dir(d.join("pictures")).unwrap();
    for i in 0..6 {
        std::fs::copy(d.join("room.png"), d.join(format!("pictures/p{i}.png"))).unwrap();
    }
    let closed_pipe = || {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        std::process::Stdio::from(writer)
    };
    let pose_quads = pose_args("quads.json", "0.1", &["-o", "poses.json"]);
    let cases: [(&[&str], i32); 3] = [
        (&["lens", "info", "no-such-lens.toml"], 1),
        (&pose_quads, 3),
        (
            &rectify_args(
                "fisheye.toml",
                "fisheye.toml",
                &["pictures", "--output-dir", "out"],
            ),
            0,
        ),
    ];
    for (args, code) in cases {
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_visphere"))
            .current_dir(d)
            .args(args)
            .env("XDG_RUNTIME_DIR", d)
            .stdout(std::process::Stdio::null())
            .stderr(closed_pipe())
            .spawn()
            .expect("run visphere");
        let output = wait_with_deadline(child, std::time::Duration::from_secs(120))
            .unwrap_or_else(|| panic!("{args:?} still running after 120 s with its stderr closed"));
        assert_eq!(output.status.code(), Some(code), "{args:?}");
    }
    for i in 0..6 {
        assert!(d.join(format!("out/p{i}.png")).is_file(), "out/p{i}.png");
    }
    assert!(d.join("poses.json").is_file());
}

/// The command line prints only through `src/cli/output.rs`'s writers (`outln!`, `out!`,
/// `errln!`): Rust's `print!` family panics where the reader is gone, and does not escape the
/// control characters an input's text may hold. Outside comments, no file of the command line
/// names one.
#[test]
fn the_command_line_prints_only_through_its_writers() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("src/main.rs")];
    for entry in std::fs::read_dir(root.join("src/cli")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        }
    }
    assert!(files.len() > 10, "{files:?}");
    let mut found = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        for (number, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            let words = code.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == '!'));
            if words
                .into_iter()
                .any(|w| matches!(w, "print!" | "println!" | "eprint!" | "eprintln!"))
            {
                found.push(format!(
                    "{}:{}: {}",
                    file.display(),
                    number + 1,
                    line.trim()
                ));
            }
        }
    }
    assert!(
        found.is_empty(),
        "printing around the writers:\n{}",
        found.join("\n")
    );
}

/// Messages echo what inputs hold: a TOML key, a quad's id. A control character there (an
/// escape sequence that retitles or clears the terminal, a newline) is printed as its escape:
/// an error stays one line and the terminal is left alone.
#[test]
fn control_characters_from_inputs_are_escaped_in_messages() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    write(d, "hostile.toml", "\"a\\nb\\u001b]0;TITLE\\u0007\" = 1\n");
    let run = visphere(d, &["lens", "info", "hostile.toml"]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let stderr = run.stderr();
    assert_eq!(stderr.lines().count(), 1, "{stderr:?}");
    assert!(
        !stderr.contains('\u{1b}') && !stderr.contains('\u{7}'),
        "{stderr:?}"
    );
    assert!(
        // (The TOML reader's own message has the newline as a space already.)
        stderr.contains("unknown field `a b\\u{1b}]0;TITLE\\u{7}`"),
        "{stderr:?}"
    );
    write(
        d,
        "quads.json",
        r#"{"quads": [{"id": "x\ny\u001b[2J", "corners": [[1, 2], [3, 4]]}]}"#,
    );
    let run = visphere(d, &pose_args("quads.json", "0.1", &["-o", "poses.json"]));
    assert_eq!(run.code(), 3, "{}", run.stderr());
    let stderr = run.stderr();
    assert!(!stderr.contains('\u{1b}'), "{stderr:?}");
    assert!(
        stderr.contains("  x\\ny\\u{1b}[2J: expected 4 corners, got 2"),
        "{stderr:?}"
    );
}

/// Without `XDG_RUNTIME_DIR` (a headless server, a container), Mesa's libwayland-client printed
/// "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice on every command
/// that opened Vulkan; now nothing but visphere's own lines.
#[test]
fn no_xdg_runtime_dir_prints_no_error_from_libwayland() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "fisheye.toml", FISHEYE);
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_visphere"))
        .current_dir(d)
        .args(["bake", "--lens", "fisheye.toml", "-o", "map.png"])
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .expect("run visphere");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
}
