// SPDX-License-Identifier: MIT OR Apache-2.0
//! The engines, one per device choice, opened at first use and kept for the process (opening
//! wgpu costs a fraction of a second; a job costs microseconds). Their notices (no adapter, a job
//! moved to the CPU) become Python warnings of the class `visphere.Notice`.

use std::sync::{Arc, OnceLock};

use pyo3::prelude::*;
use pyo3::types::PyDict;
use visphere::engine::{DeviceChoice, Engine};

use crate::errors::{OrRaise, invalid};

/// `"auto"`, `"gpu"` or `"cpu"` as a choice.
pub(crate) fn parse_device(device: &str) -> PyResult<DeviceChoice> {
    match device {
        "auto" => Ok(DeviceChoice::Auto),
        "gpu" => Ok(DeviceChoice::Gpu),
        "cpu" => Ok(DeviceChoice::Cpu),
        other => Err(invalid(
            "device",
            format!("`{other}`, expected \"auto\", \"gpu\" or \"cpu\""),
        )),
    }
}

/// Forwards an engine notice to Python's `warnings.warn(text, visphere.Notice)`, made printable
/// as exceptions are (`errors.rs`).
fn warn(text: &str) {
    Python::attach(|py| {
        let warned = py.import("visphere._errors").and_then(|errors| {
            let category = errors.getattr("Notice")?;
            py.import("warnings")?.getattr("warn")?.call1((
                format!("visphere: {}", visphere::display::printable_message(text)),
                category,
                2,
            ))
        });
        // A warning filter set to "error" makes warn raise; a notice is never a failure.
        drop(warned);
    });
}

/// Runs `open` with `WAYLAND_DISPLAY` naming a display that cannot exist where no Wayland
/// session can be reached ([`visphere::gpu::quiet_wayland_display`]): lavapipe's
/// "error: XDG_RUNTIME_DIR is invalid or not set in the environment.", twice, is not printed.
/// The variable is set and removed through `os.environ`, with the GIL held, as Python code
/// changes the environment; it is set only while the device opens.
fn quietly_on_headless_machines<T>(py: Python<'_>, open: impl FnOnce() -> T) -> T {
    let environ = visphere::gpu::quiet_wayland_display().and_then(|display| {
        let environ = py.import("os").and_then(|os| os.getattr("environ")).ok()?;
        environ.set_item("WAYLAND_DISPLAY", display).ok()?;
        Some(environ)
    });
    let opened = open();
    if let Some(environ) = environ {
        // Failing to remove it leaves a display name that cannot exist: nothing to report.
        drop(environ.del_item("WAYLAND_DISPLAY"));
    }
    opened
}

static AUTO: OnceLock<Result<Engine, String>> = OnceLock::new();
static GPU: OnceLock<Result<Engine, String>> = OnceLock::new();
static CPU: OnceLock<Result<Engine, String>> = OnceLock::new();

/// The process's engine for `device` (opened with the GIL released).
pub(crate) fn engine(py: Python<'_>, device: &str) -> PyResult<&'static Engine> {
    let choice = parse_device(device)?;
    let cell = match choice {
        DeviceChoice::Auto => &AUTO,
        DeviceChoice::Gpu => &GPU,
        DeviceChoice::Cpu => &CPU,
    };
    let opened = match cell.get() {
        Some(opened) => opened,
        None => {
            let made = quietly_on_headless_machines(py, || {
                py.detach(|| {
                    Engine::open_with_notices(choice, Arc::new(warn)).map_err(|e| e.to_string())
                })
            });
            cell.get_or_init(|| made)
        }
    };
    match opened {
        Ok(engine) => Ok(engine),
        Err(message) if choice == DeviceChoice::Gpu => {
            Err(crate::errors::raise("NoAdapterError", message.clone()))
        }
        Err(message) => Err(crate::errors::raise("DeviceError", message.clone())),
    }
}

/// Where work would run: ``{"device": "gpu" | "cpu", "adapter": str | None, "software": bool,
/// "fallback_reason": str | None, "limits": dict | None}`` for ``device`` ("auto" by default).
/// Opens the device if it is not open yet.
#[pyfunction]
#[pyo3(signature = (device = "auto"))]
pub(crate) fn device_info<'py>(py: Python<'py>, device: &str) -> PyResult<Bound<'py, PyDict>> {
    let engine = engine(py, device)?;
    let info = PyDict::new(py);
    let adapter = engine.adapter();
    info.set_item("device", if adapter.is_some() { "gpu" } else { "cpu" })?;
    info.set_item("choice", device)?;
    info.set_item("adapter", adapter.as_ref().map(|a| a.summary.clone()))?;
    info.set_item("software", adapter.as_ref().is_some_and(|a| a.software))?;
    info.set_item("fallback_reason", engine.fallback_reason())?;
    match &adapter {
        Some(a) => {
            let limits = PyDict::new(py);
            limits.set_item("max_texture_dimension_2d", a.max_texture_dimension_2d)?;
            limits.set_item(
                "max_storage_buffer_binding_size",
                a.max_storage_buffer_binding_size,
            )?;
            limits.set_item(
                "max_compute_invocations_per_workgroup",
                a.max_compute_invocations_per_workgroup,
            )?;
            info.set_item("limits", limits)?;
        }
        None => info.set_item("limits", py.None())?,
    }
    Ok(info)
}

/// `visphere::Result` used where the GIL is released.
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> visphere::Result<T> + Send,
) -> PyResult<T> {
    py.detach(work).or_raise()
}
