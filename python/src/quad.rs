// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.rectify_quad` and `visphere.focal`: a rectangle seen in a rectilinear picture,
//! warped upright, and the focal length it implies (pose paper §4-5), planned by the library's
//! rules as `visphere rectify-quad` and `visphere focal` plan them.

use glam::DVec2;
use pyo3::prelude::*;
use visphere::quad::{OutputSize, RectifyRequest, focal_report, plan_rectification};

use crate::arrays::{fixed, float64, items, numbers, pixels};
use crate::devices::{detached, engine};
use crate::errors::{invalid, raise};
use crate::picture::{Depth, inspect, is_2d, packed_out, with_picture};
use crate::reproject::{background, filter};

/// The four corners A, B, C, D of `value`, (4, 2) pixels.
fn quad_corners(value: &Bound<'_, PyAny>) -> PyResult<[DVec2; 4]> {
    let array = float64(value, "corners")?;
    if items(&array, &[4, 2], "corners", "(4, 2)")? != 1 {
        return Err(invalid("corners", "one quad, shape (4, 2)"));
    }
    let c = numbers(&array, "corners")?;
    Ok(std::array::from_fn(|i| DVec2::new(c[2 * i], c[2 * i + 1])))
}

fn point(value: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<DVec2>> {
    value
        .map(|v| fixed::<2>(v, name).map(DVec2::from_array))
        .transpose()
}

/// The 8-bit ``image`` ((H, W), (H, W, 3) or (H, W, 4) uint8) warped so that the quad
/// ``corners`` ((4, 2): A top-left, B top-right, C bottom-right, D bottom-left) becomes an upright
/// rectangle, as ``visphere rectify-quad``: ``aspect`` "auto" (recovered from the focal length
/// the quad implies, or ``focal_px`` where given) or width / height; ``size`` (width, height) in
/// any unit sets the aspect and, with ``pixels_per_unit``, the output size; else ``width`` and/or
/// ``height`` in pixels (by default as wide as the quad). ``keep_frame`` keeps the whole picture
/// around the rectangle. Returns the picture, same dtype and channels.
#[pyfunction]
#[pyo3(signature = (image, corners, aspect = None, width = None, height = None, size = None, pixels_per_unit = None, keep_frame = false, interpolation = "bilinear", background = None, principal_point = None, focal_px = None, device = "auto"))]
#[expect(clippy::too_many_arguments, reason = "the Python signature")]
pub(crate) fn rectify_quad<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    corners: &Bound<'py, PyAny>,
    aspect: Option<&Bound<'py, PyAny>>,
    width: Option<i64>,
    height: Option<i64>,
    size: Option<(f64, f64)>,
    pixels_per_unit: Option<f64>,
    keep_frame: bool,
    interpolation: &str,
    background: Option<&Bound<'py, PyAny>>,
    principal_point: Option<&Bound<'py, PyAny>>,
    focal_px: Option<f64>,
    device: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let inspected = inspect(image, "image")?;
    let (depth, shape) = inspected;
    if depth != Depth::U8 {
        return Err(invalid(
            "image",
            "rectify_quad warps 8-bit pictures (uint8); convert with (image / 257).astype(np.uint8) for 16-bit",
        ));
    }
    let corners = quad_corners(corners)?;
    let width = width.map(|w| pixels(w, "width")).transpose()?;
    let height = height.map(|h| pixels(h, "height")).transpose()?;
    let given_aspect = match aspect {
        None => None,
        Some(a) if a.extract::<String>().is_ok_and(|s| s == "auto") => None,
        Some(a) => Some(
            a.extract::<f64>()
                .map_err(|_| invalid("aspect", "\"auto\" or a number (width / height)"))?,
        ),
    };
    let (given_aspect, output) = match (size, pixels_per_unit, width, height) {
        (Some(_), _, _, _) if given_aspect.is_some() => {
            return Err(invalid("size", "give either aspect or size, not both"));
        }
        (Some(_), Some(_), Some(_), _) | (Some(_), Some(_), _, Some(_)) => {
            return Err(invalid(
                "pixels_per_unit",
                "sets the output size: give it or width/height, not both",
            ));
        }
        (None, Some(_), _, _) => {
            return Err(invalid("pixels_per_unit", "needs size (width, height)"));
        }
        (Some((w, h)), Some(n), _, _) => (
            Some(w / h),
            OutputSize::PerUnit {
                width: w,
                height: h,
                pixels_per_unit: n,
            },
        ),
        (physical, None, w, h) => (
            physical.map(|(w, h)| w / h).or(given_aspect),
            match (w, h) {
                (Some(w), Some(h)) => OutputSize::Exact(w, h),
                (Some(w), None) => OutputSize::Width(w),
                (None, Some(h)) => OutputSize::Height(h),
                (None, None) => OutputSize::FitQuad,
            },
        ),
    };
    let request = RectifyRequest {
        aspect: given_aspect,
        principal_point: point(principal_point, "principal_point")?,
        focal_px,
        output,
        keep_frame,
    };
    let plan = plan_rectification(&corners, (shape.width, shape.height), &request)
        .map_err(|e| raise("QuadError", e.to_string()))?;
    let filter = filter(interpolation)?;
    let background = self::background(background)?;
    let engine = engine(py, device)?;
    let gray_2d = is_2d(image);
    with_picture(image, "image", inspected, |picture| {
        let Some(source) = picture.packed() else {
            return Err(raise("InternalError", "an 8-bit picture was not packed"));
        };
        let warped = detached(py, || {
            engine.warp(
                source,
                &plan.output_to_source,
                (plan.width, plan.height),
                filter,
                background,
            )
        })?;
        packed_out(py, warped.value, shape.channels, gray_2d)
    })
}

/// The focal length (pixels) a rectangle's corners ``corners`` ((4, 2), A B C D) imply for a
/// rectilinear ``width`` x ``height`` picture with ``principal_point`` (its centre by default),
/// as ``visphere focal``: ``focal_px`` (None where undefined, ``focal_undefined`` says why),
/// ``fov_deg`` (horizontal, vertical, diagonal), the rectangle's ``aspect``, the vanishing points
/// ``vanishing_x`` and ``vanishing_y`` and the ``principal_point``, as a dict.
#[pyfunction]
#[pyo3(signature = (corners, width, height, principal_point = None))]
pub(crate) fn focal<'py>(
    py: Python<'py>,
    corners: &Bound<'py, PyAny>,
    width: i64,
    height: i64,
    principal_point: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (width, height) = (pixels(width, "width")?, pixels(height, "height")?);
    if width == 0 || height == 0 {
        return Err(invalid("width", "the picture must be at least 1x1 pixel"));
    }
    let corners = quad_corners(corners)?;
    let principal = point(principal_point, "principal_point")?;
    let report = focal_report(&corners, (width, height), principal)
        .map_err(|e| raise("QuadError", e.to_string()))?;
    let text = detached(py, || {
        serde_json::to_string(&report).map_err(|e| visphere::Error::Internal(e.to_string()))
    })?;
    py.import("json")?.getattr("loads")?.call1((text,))
}
