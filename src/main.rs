// SPDX-License-Identifier: MIT OR Apache-2.0
//! The `visphere` command line: a thin `main` over [`cli::run`].

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    quiet_wayland_probe();
    match cli::run() {
        Ok(code) => code.into(),
        Err(error) => {
            // Through the command line's stderr writer: one line, control characters escaped,
            // nothing (not a panic) where stderr is gone.
            cli::output::write_stderr("visphere: error: ", &format!("{error:#}"), "\n");
            cli::Exit::Failure.into()
        }
    }
}

/// Names a Wayland display that cannot exist where none is set
/// ([`visphere::gpu::quiet_wayland_display`]), so that opening Vulkan on a headless machine
/// prints nothing.
fn quiet_wayland_probe() {
    if let Some(display) = visphere::gpu::quiet_wayland_display() {
        // SAFETY: the first thing `main` does, before any thread is started: nothing else
        // reads or writes the environment while it changes.
        unsafe { std::env::set_var("WAYLAND_DISPLAY", display) };
    }
}
