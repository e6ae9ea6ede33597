// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.MarkerDetector`: ArUco and AprilTag markers found in pictures of one lens over its
//! whole field, the detection views' maps made once ([`visphere::markers`]).

use std::sync::Mutex;

use numpy::PyArray2;
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use visphere::engine::Engine;
use visphere::markers::{
    DetectOptions, Dictionary, GreyPicture, GreyValues, MarkerDetector as CoreDetector, Search,
};
use visphere::picture::Picture;

use crate::devices::{detached, engine};
use crate::errors::{invalid, picture_size};
use crate::lens::Lens;
use crate::picture::{Depth, PictureIn, inspect, with_picture};

/// Finds square markers (ArUco, AprilTag) in pictures taken through ``lens``, over its whole
/// field: each candidate (a dark region with a light hole) seen through its own rectilinear
/// view, or (``search="exhaustive"``) the picture through views that cover it; markers found in
/// each view, their corners mapped back and refined in the picture as great circles on the
/// visual sphere. ``markers``: a family name or a list of them (``"aruco:4x4_50"`` ...
/// ``"aruco:7x7_1000"``, ``"aruco:original"``, ``"apriltag:36h11"``, ``"apriltag:25h9"``,
/// ``"apriltag:16h5"``).
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct MarkerDetector {
    detector: Mutex<CoreDetector<'static>>,
    size: (u32, u32),
    views: usize,
    search: &'static str,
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
    #[pyo3(signature = (lens, markers, refine = true, device = "auto", search = "candidates"))]
    fn new(
        py: Python<'_>,
        lens: &Lens,
        markers: &Bound<'_, PyAny>,
        refine: bool,
        device: &str,
        search: &str,
    ) -> PyResult<Self> {
        let search = match search {
            "candidates" => Search::Candidates,
            "exhaustive" => Search::Exhaustive,
            other => {
                return Err(invalid(
                    "search",
                    format!("{other:?}, expected \"candidates\" or \"exhaustive\""),
                ));
            }
        };
        let options = DetectOptions {
            refine,
            search,
            ..DetectOptions::new(dictionaries(markers)?)
        };
        let engine: &'static Engine = engine(py, device)?;
        let core_lens = &lens.lens;
        let detector = detached(py, || CoreDetector::new(engine, core_lens, options))?;
        Ok(MarkerDetector {
            views: detector.views().len(),
            search: match search {
                Search::Candidates => "candidates",
                Search::Exhaustive => "exhaustive",
            },
            size: (core_lens.width(), core_lens.height()),
            detector: Mutex::new(detector),
        })
    }

    /// The markers in ``image`` (the lens's size: (H, W), (H, W, 3) or (H, W, 4) of uint8,
    /// uint16, float32 or float64): a list of dicts, one a marker, in order of family and id, each with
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
            return Err(picture_size(
                "image",
                (shape.width, shape.height),
                self.size,
            ));
        }
        let detector = &self.detector;
        let lock = || {
            detector
                .lock()
                .map_err(|_| visphere::Error::Internal("a detector's lock is poisoned".into()))
        };
        // A contiguous 8-bit grey array is the grey picture the detector works on: taken as it
        // is (one copy), not expanded to RGBA and its luminance taken again.
        if let (Depth::U8, 1) = (inspected.0, shape.channels)
            && let Ok(array) = image.cast::<PyArrayDyn<u8>>()
            && let Ok(readonly) = array.try_readonly()
            && let Some(levels) = crate::picture::row_major(&readonly)
        {
            let grey = GreyPicture {
                width: shape.width,
                height: shape.height,
                values: GreyValues::Levels(levels.to_vec()),
            };
            drop(readonly);
            let found = detached(py, || lock()?.detect_grey(&grey))?;
            return detections_list(py, &found);
        }
        let found = with_picture(image, "image", inspected, |picture| {
            detached(py, || {
                let owned = match picture {
                    PictureIn::Float(float) => float,
                    PictureIn::Packed(packed) => Picture::Rgba8(packed),
                    PictureIn::Borrowed(packed) => Picture::Rgba8(packed.to_owned_image()),
                };
                lock()?.detect(&owned)
            })
        })?;
        detections_list(py, &found)
    }

    /// How many rectilinear views the detector looks through everywhere (the exhaustive
    /// search's; 0 for the candidates', whose views are made per picture).
    #[getter]
    fn view_count(&self) -> usize {
        self.views
    }

    /// Where it looks: ``"candidates"`` or ``"exhaustive"``.
    #[getter]
    fn search(&self) -> &'static str {
        self.search
    }

    fn __repr__(&self) -> String {
        format!(
            "MarkerDetector({}x{} picture, search {}, {} views)",
            self.size.0, self.size.1, self.search, self.views
        )
    }
}

/// Detections as the list of dicts ``detect`` returns.
fn detections_list<'py>(
    py: Python<'py>,
    found: &[visphere::markers::MarkerDetection],
) -> PyResult<Bound<'py, PyList>> {
    {
        let list = PyList::empty(py);
        for d in found {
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
}
