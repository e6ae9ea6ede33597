// SPDX-License-Identifier: MIT OR Apache-2.0
//! numpy arrays in and out. Geometry is float64: a C-contiguous float64 array is read in place;
//! anything else numpy can turn into one (another dtype, a strided view, a list) is converted
//! once with `numpy.ascontiguousarray`. Outputs are new arrays that own the Rust buffer they were
//! computed in (no copy).

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::invalid;

/// `value` as a C-contiguous float64 array (itself where it is one), named `name` in errors.
pub(crate) fn float64<'py>(
    value: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(array) = value.cast::<PyArrayDyn<f64>>()
        && array.is_c_contiguous()
    {
        return array
            .try_readonly()
            .map_err(|e| invalid(name, format!("cannot be read: {e}")));
    }
    let py = value.py();
    let converted = py
        .import("numpy")?
        .getattr("ascontiguousarray")?
        .call1((value, "float64"))
        .map_err(|e| invalid(name, format!("not an array of numbers ({e})")))?;
    let array = converted
        .cast::<PyArrayDyn<f64>>()
        .map_err(|_| invalid(name, "not an array of numbers"))?;
    array
        .try_readonly()
        .map_err(|e| invalid(name, format!("cannot be read: {e}")))
}

/// The number of items of `array` whose shape is (..., *tail) (leading axes flattened: (N, 4, 2)
/// and (N, 1, 4, 2) both give N quads; (4, 2) alone gives one).
pub(crate) fn items(
    array: &PyReadonlyArrayDyn<'_, f64>,
    tail: &[usize],
    name: &str,
    expected: &str,
) -> PyResult<usize> {
    let shape = array.shape();
    if shape.len() < tail.len() || shape[shape.len() - tail.len()..] != *tail {
        return Err(invalid(
            name,
            format!("shape {shape:?}, expected {expected}"),
        ));
    }
    Ok(shape[..shape.len() - tail.len()].iter().product())
}

/// A size in pixels given as a Python int (`name` in errors): 0 to 2^32 − 1 (0 and sizes beyond
/// visphere's limits are refused by the lens or view, naming the field).
pub(crate) fn pixels(value: i64, name: &str) -> PyResult<u32> {
    u32::try_from(value).map_err(|_| {
        let reason = if value < 1 {
            format!("{value}, expected a whole number of pixels, at least 1")
        } else {
            format!(
                "{value} pixels, above visphere's limit of {} for a side",
                u32::MAX
            )
        };
        invalid(name, reason)
    })
}

/// [`pixels`] of an optional (width, height).
pub(crate) fn size_pair(value: Option<(i64, i64)>, name: &str) -> PyResult<Option<(u32, u32)>> {
    value
        .map(|(w, h)| Ok((pixels(w, name)?, pixels(h, name)?)))
        .transpose()
}

/// The float64 array's numbers (C-contiguous by construction).
pub(crate) fn numbers<'a>(
    array: &'a PyReadonlyArrayDyn<'_, f64>,
    name: &str,
) -> PyResult<&'a [f64]> {
    array
        .as_slice()
        .map_err(|e| invalid(name, format!("not contiguous: {e}")))
}

/// Exactly `N` numbers from `value` (any shape with that many elements: (3, 3), (1, 5), (4, 1)).
pub(crate) fn fixed<const N: usize>(value: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let array = float64(value, name)?;
    let values = numbers(&array, name)?;
    <[f64; N]>::try_from(values)
        .map_err(|_| invalid(name, format!("{} numbers, expected {N}", values.len())))
}

/// All the numbers of `value`, flattened (distortion coefficients in any of OpenCV's shapes).
pub(crate) fn flat(value: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let array = float64(value, name)?;
    Ok(numbers(&array, name)?.to_vec())
}

/// `values` as a new float64 array of `shape`.
pub(crate) fn f64_out<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(values.into_pyarray(py).reshape(shape)?.into_any())
}

/// `values` as a new bool array.
pub(crate) fn bool_out<'py>(py: Python<'py>, values: Vec<bool>) -> Bound<'py, PyAny> {
    values.into_pyarray(py).into_any()
}
