// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.compare`: the figures of a rendering test (`visphere compare`) of two numpy
//! pictures, for a test suite in Python.

use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use visphere::picture::{PackedImage, Picture};

use crate::devices::detached;
use crate::errors::invalid;
use crate::picture::{PictureIn, inspect, packed_out, probe_pixels, with_picture};

/// A picture as the comparison takes it (owned: an RGBA8 array read in place is copied once,
/// its memory probed first).
fn owned(picture: PictureIn<'_>, name: &str) -> PyResult<Picture> {
    Ok(match picture {
        PictureIn::Borrowed(packed) => {
            probe(packed.width, packed.height, 4, name)?;
            Picture::Rgba8(packed.to_owned_image())
        }
        PictureIn::Packed(packed) => Picture::Rgba8(packed),
        PictureIn::Float(picture) => picture,
    })
}

/// [`probe_pixels`] for a copy of picture `name`.
fn probe(width: u32, height: u32, bytes_a_pixel: u64, name: &str) -> PyResult<()> {
    probe_pixels(width, height, bytes_a_pixel, || {
        format!("{name}: a copy of its {width}x{height} pixels")
    })
}

/// `mask` ((H, W), true where compared; any dtype, read as numpy's ``astype(bool)``) as a
/// picture whose red channel is white there, the form [`visphere::compare::compare`] takes.
fn mask_picture(mask: &Bound<'_, PyAny>) -> PyResult<Picture> {
    let py = mask.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "bool")?;
    let as_bool = py
        .import("numpy")?
        .getattr("asarray")?
        .call((mask,), Some(&kwargs))
        .map_err(|e| invalid("mask", format!("not an array of truth values ({e})")))?;
    let array: PyReadonlyArray2<'_, bool> = as_bool.extract().map_err(|_| {
        let shape = as_bool
            .getattr("shape")
            .map_or_else(|_| "?".into(), |s| s.to_string());
        invalid("mask", format!("shape {shape}, expected (H, W)"))
    })?;
    let view = array.as_array();
    let (height, width) = view.dim();
    let side = |n: usize| u32::try_from(n).ok().filter(|n| *n > 0);
    let (Some(width), Some(height)) = (side(width), side(height)) else {
        return Err(invalid(
            "mask",
            format!("shape ({height}, {width}): an empty mask"),
        ));
    };
    Ok(Picture::Rgba8(PackedImage {
        width,
        height,
        pixels: view
            .iter()
            .map(|&keep| if keep { u32::MAX } else { 0 })
            .collect(),
    }))
}

/// The figures of a rendering test of picture ``a`` against ``b`` (same size; (H, W), (H, W, 3)
/// or (H, W, 4), uint8, uint16, float32 or float64 (rounded to float32 first), as
/// ``visphere compare`` reads files): PSNR, the
/// largest and mean channel differences and alpha's largest, in LSB of the finer integer depth
/// (1/255 for float), the pixels beyond ``max_lsb`` (``outliers``, ``outlier_share``), the
/// pixels with NaN or infinite values where the other picture holds another (``non_finite``),
/// and SSIM (11 x 11 Gaussian window, σ = 1.5), over the colour channels, as a dict with the
/// command line's keys (``psnr_db`` None for identical pictures, ``ssim`` None below 11 x 11
/// or where no window centre lies inside the mask). ``mask`` ((H, W), true where compared)
/// keeps some pixels; ``pixels`` says how many (0 where it keeps none: the command line fails
/// such a test, whatever its tolerances). The figures do not depend on the channels' order
/// (BGR from OpenCV compares as RGB).
#[pyfunction]
#[pyo3(signature = (a, b, mask = None, max_lsb = 1.0))]
pub(crate) fn compare<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    mask: Option<&Bound<'py, PyAny>>,
    max_lsb: f64,
) -> PyResult<Bound<'py, PyAny>> {
    if !(max_lsb.is_finite() && max_lsb >= 0.0) {
        return Err(invalid(
            "max_lsb",
            format!("{max_lsb}: a tolerance of 0 LSB or more"),
        ));
    }
    let inspected_a = inspect(a, "a")?;
    let inspected_b = inspect(b, "b")?;
    let mask = mask.map(mask_picture).transpose()?;
    let text = with_picture(a, "a", inspected_a, |a| {
        let a = owned(a, "a")?;
        with_picture(b, "b", inspected_b, |b| {
            let b = owned(b, "b")?;
            detached(py, || {
                let figures = visphere::compare::compare(&a, &b, mask.as_ref(), max_lsb)?;
                serde_json::to_string(&figures)
                    .map_err(|e| visphere::Error::Internal(e.to_string()))
            })
        })
    })?;
    py.import("json")?.getattr("loads")?.call1((text,))
}

/// The difference picture of ``a`` against ``b`` (same size; any depth and layout
/// [`compare`] takes), as ``visphere compare --diff`` writes it: each pixel's largest channel
/// difference (colour or alpha) times ``gain``, in units of the full scale (a difference of
/// 1/255 shows as ``gain``), as an (H, W) uint8 array; a value that is a number in one picture
/// only shows at 255.
#[pyfunction]
#[pyo3(signature = (a, b, gain = 16.0))]
pub(crate) fn difference<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    gain: f64,
) -> PyResult<Bound<'py, PyAny>> {
    if !(gain.is_finite() && gain > 0.0) {
        return Err(invalid("gain", format!("{gain}: a gain above 0")));
    }
    let inspected_a = inspect(a, "a")?;
    let inspected_b = inspect(b, "b")?;
    let image = with_picture(a, "a", inspected_a, |a| {
        let a = owned(a, "a")?;
        with_picture(b, "b", inspected_b, |b| {
            let b = owned(b, "b")?;
            if a.size() != b.size() {
                let ((wa, ha), (wb, hb)) = (a.size(), b.size());
                return Err(invalid(
                    "b",
                    format!("the pictures differ in size: {wa}x{ha} and {wb}x{hb}"),
                ));
            }
            detached(py, || visphere::compare::difference_picture(&a, &b, gain))
        })
    })?;
    packed_out(py, image, 1, true)
}
