// SPDX-License-Identifier: MIT OR Apache-2.0
//! The `visphere` command line: a thin `main` over [`cli::run`].

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    quiet_wayland_probe();
    match cli::run() {
        Ok(code) => code.into(),
        Err(error) => {
            eprintln!("visphere: error: {error:#}");
            cli::Exit::Failure.into()
        }
    }
}

/// Mesa's Vulkan drivers (lavapipe among them) load libwayland-client, which prints
/// "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice each time a Vulkan
/// instance is made without that variable: on every run on a headless server or in a container.
/// Without it, and without `WAYLAND_DISPLAY` or `WAYLAND_SOCKET`, no Wayland session can be
/// reached, so the display libwayland would look for is named as an absolute path that cannot
/// exist (nothing can be made under `/proc`): it tries that, fails, and says nothing.
fn quiet_wayland_probe() {
    let unset = |name: &str| std::env::var_os(name).is_none_or(|value| value.is_empty());
    if cfg!(target_os = "linux")
        && unset("XDG_RUNTIME_DIR")
        && unset("WAYLAND_DISPLAY")
        && unset("WAYLAND_SOCKET")
    {
        // SAFETY: the first thing `main` does, before any thread is started: nothing else
        // reads or writes the environment while it changes.
        unsafe { std::env::set_var("WAYLAND_DISPLAY", "/proc/visphere-headless/no-wayland") };
    }
}
