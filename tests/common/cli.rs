// SPDX-License-Identifier: MIT OR Apache-2.0
//! Running the real `visphere` binary in a temporary directory, for the CLI test files.
#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub(crate) struct Run {
    pub(crate) output: Output,
}

impl Run {
    pub(crate) fn code(&self) -> i32 {
        self.output.status.code().unwrap_or(-1)
    }
    pub(crate) fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.stdout).into_owned()
    }
    pub(crate) fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).into_owned()
    }
    #[track_caller]
    pub(crate) fn success(self) -> Self {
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

pub(crate) fn visphere(dir: &Path, args: &[&str]) -> Run {
    visphere_with_env(dir, args, &[])
}

pub(crate) fn visphere_with_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Run {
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

/// `visphere` run with `input` on its standard input (for the inputs named `-`).
pub(crate) fn visphere_with_stdin(dir: &Path, args: &[&str], input: &[u8]) -> Run {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_visphere"))
        .current_dir(dir)
        .args(args)
        .env("XDG_RUNTIME_DIR", dir)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run visphere");
    let mut stdin = child.stdin.take().expect("its stdin");
    // Written from a thread: a child that fills its stdout before it reads all of its input
    // would otherwise wait on this process, and this one on it.
    let input = input.to_vec();
    let writer = std::thread::spawn(move || stdin.write_all(&input));
    let output = child.wait_with_output().expect("wait for visphere");
    // The child may end before it reads everything (an error on its first line): fine.
    let _ = writer.join();
    Run { output }
}

/// Waits for `child` to end, at most `limit`: its output (stdout and stderr where they are
/// pipes, read on threads, so that a child that fills one never blocks), or `None` if it ran
/// past `limit`, then killed. For the runs a fault could leave running for good (a closed
/// stderr, a hostile input, a signal).
pub(crate) fn wait_with_deadline(
    mut child: std::process::Child,
    limit: std::time::Duration,
) -> Option<Output> {
    fn drain(
        pipe: Option<impl std::io::Read + Send + 'static>,
    ) -> std::thread::JoinHandle<Vec<u8>> {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut pipe) = pipe {
                let _ = pipe.read_to_end(&mut bytes);
            }
            bytes
        })
    }
    let stdout = drain(child.stdout.take());
    let stderr = drain(child.stderr.take());
    let started = std::time::Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for visphere") {
            break status;
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    };
    Some(Output {
        status,
        stdout: stdout.join().expect("the stdout reader"),
        stderr: stderr.join().expect("the stderr reader"),
    })
}

/// Environment that hides every Vulkan driver from the loader.
pub(crate) const NO_VULKAN: &[(&str, &str)] = &[
    ("VK_ICD_FILENAMES", "/nonexistent/icd.json"),
    ("VK_DRIVER_FILES", "/nonexistent/icd.json"),
];

pub(crate) fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `--device cpu pose --lens fisheye.toml --corners CORNERS --marker-size SIZE`, then `extra`.
pub(crate) fn pose_args<'a>(corners: &'a str, size: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "--device",
        "cpu",
        "pose",
        "--lens",
        "fisheye.toml",
        "--corners",
        corners,
        "--marker-size",
        size,
    ];
    args.extend_from_slice(extra);
    args
}

/// `--device cpu rectify --lens LENS --view VIEW`, then `extra`.
pub(crate) fn rectify_args<'a>(lens: &'a str, view: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["--device", "cpu", "rectify", "--lens", lens, "--view", view];
    args.extend_from_slice(extra);
    args
}
