// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere._visphere`: the native half of the Python package (`python/visphere/` is the other).
//!
//! Every job goes through [`visphere::engine::Engine`], so Python and the CLI share one device
//! rule; the engines are opened once per process and device choice (`devices`). Arrays come in
//! as numpy arrays (C-contiguous float64 and RGBA8 inputs are read in place, anything else is
//! converted once, `arrays`) and go out as new numpy arrays that own their Rust buffers. The
//! GIL is released for the work itself. Errors become the `visphere.Error` hierarchy defined in
//! `visphere/_errors.py` (`errors`).
//!
//! # Keep in sync
//!
//! A name added here gets its docstring (the `///` comment), an entry in `visphere/_visphere.pyi`
//! and `visphere/__init__.py`'s `__all__`, and tests in `python/tests/`.

mod arrays;
mod compare;
mod devices;
mod errors;
mod lens;
mod markers;
mod picture;
mod pose;
mod quad;
mod reproject;
mod view;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _visphere(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    module.add_class::<lens::Lens>()?;
    module.add_class::<view::View>()?;
    module.add_class::<pose::Poses>()?;
    module.add_class::<pose::Solutions>()?;
    module.add_class::<pose::MarkerPose>()?;
    module.add_class::<reproject::Reprojector>()?;
    module.add_class::<markers::MarkerDetector>()?;
    module.add_function(wrap_pyfunction!(pose::solve_poses, module)?)?;
    module.add_function(wrap_pyfunction!(quad::rectify_quad, module)?)?;
    module.add_function(wrap_pyfunction!(quad::focal, module)?)?;
    module.add_function(wrap_pyfunction!(compare::compare, module)?)?;
    module.add_function(wrap_pyfunction!(compare::difference, module)?)?;
    module.add_function(wrap_pyfunction!(devices::device_info, module)?)?;
    Ok(())
}
