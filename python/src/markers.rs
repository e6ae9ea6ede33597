// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.MarkerDetector`: ArUco and AprilTag markers found in pictures of one lens over its
//! whole field, the detection views' maps made once ([`visphere::markers`]).

use std::sync::Mutex;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use visphere::engine::Engine;
use visphere::markers::{DetectOptions, Dictionary, MarkerDetector as CoreDetector};
use visphere::picture::Picture;

use crate::devices::{detached, engine};
use crate::errors::invalid;
use crate::lens::Lens;
use crate::picture::{PictureIn, inspect, with_picture};

/// Finds square markers (ArUco, AprilTag) in pictures taken through ``lens``, over its whole
/// field: the picture seen through rectilinear views that cover it, markers found in each, their
/// corners mapped back and refined in the picture as great circles on the visual sphere.
/// ``markers``: a family name or a list of them (``"aruco:4x4_50"`` ... ``"aruco:7x7_1000"``,
/// ``"aruco:original"``, ``"apriltag:36h11"``, ``"apriltag:25h9"``, ``"apriltag:16h5"``).
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct MarkerDetector {
    detector: Mutex<CoreDetector<'static>>,
    size: (u32, u32),
    views: usize,
}

/// The dictionaries of `markers`: one name or a sequence of names.
fn dictionaries(markers: &Bound<'_, PyAny>) -> PyResult<Vec<Dictionary>> {
    let names: Vec<String> = match markers.extract::<String>() {
        Ok(one) => one.split(',').map(str::to_string).collect(),
        Err(_) => markers
            .extract::<Vec<String>>()
            .map_err(|_| invalid("markers", "a family name or a list of them"))?,
    };
    let parsed = names
        .iter()
        .filter(|n| !n.trim().is_empty())
        .map(|n| n.parse::<Dictionary>().map_err(|e| invalid("markers", e)))
        .collect::<PyResult<Vec<_>>>()?;
    if parsed.is_empty() {
        return Err(invalid("markers", "name at least one family"));
    }
    Ok(parsed)
}

#[pymethods]
impl MarkerDetector {
    #[new]
    #[pyo3(signature = (lens, markers, refine = true, device = "auto"))]
    fn new(
        py: Python<'_>,
        lens: &Lens,
        markers: &Bound<'_, PyAny>,
        refine: bool,
        device: &str,
    ) -> PyResult<Self> {
        let options = DetectOptions {
            refine,
            ..DetectOptions::new(dictionaries(markers)?)
        };
        let engine: &'static Engine = engine(py, device)?;
        let core_lens = &lens.lens;
        let detector = detached(py, || CoreDetector::new(engine, core_lens, options))?;
        Ok(MarkerDetector {
            views: detector.views().len(),
            size: (core_lens.width(), core_lens.height()),
            detector: Mutex::new(detector),
        })
    }

    /// The markers in ``image`` (the lens's size: (H, W), (H, W, 3) or (H, W, 4) of uint8,
    /// uint16 or float32): a list of dicts, one a marker, in order of family and id, each with
    /// ``dictionary``, ``id``, ``corners`` ((4, 2) float64: A top-left, B, C, D of the marker as
    /// printed, the order ``solve_poses`` takes), ``corrected_bits``, ``decision_margin`` and
    /// ``view`` (the detection view it was found in).
    fn detect<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyList>> {
        let inspected = inspect(image, "image")?;
        let (_, shape) = inspected;
        if (shape.width, shape.height) != self.size {
            return Err(invalid(
                "image",
                format!(
                    "{}x{} pixels, but the lens is {}x{}",
                    shape.width, shape.height, self.size.0, self.size.1
                ),
            ));
        }
        let detector = &self.detector;
        let found = with_picture(image, "image", inspected, |picture| {
            detached(py, || {
                let owned = match picture {
                    PictureIn::Float(float) => float,
                    PictureIn::Packed(packed) => Picture::Rgba8(packed),
                    PictureIn::Borrowed(packed) => Picture::Rgba8(packed.to_owned_image()),
                };
                let detector = detector.lock().map_err(|_| {
                    visphere::Error::Internal("a detector's lock is poisoned".into())
                })?;
                detector.detect(&owned)
            })
        })?;
        let list = PyList::empty(py);
        for d in &found {
            let entry = PyDict::new(py);
            entry.set_item("dictionary", d.dictionary.to_string())?;
            entry.set_item("id", d.id)?;
            let corners: Vec<Vec<f64>> = d.corners_px.iter().map(|c| vec![c.x, c.y]).collect();
            entry.set_item("corners", PyArray2::from_vec2(py, &corners)?)?;
            entry.set_item("corrected_bits", d.corrected_bits)?;
            entry.set_item("decision_margin", d.decision_margin)?;
            entry.set_item("view", d.view)?;
            list.append(entry)?;
        }
        Ok(list)
    }

    /// How many rectilinear views the detector looks through.
    #[getter]
    fn view_count(&self) -> usize {
        self.views
    }

    fn __repr__(&self) -> String {
        format!(
            "MarkerDetector({}x{} picture, {} views)",
            self.size.0, self.size.1, self.views
        )
    }
}
