// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.Reprojector`: pictures of one lens reprojected into one view, the map computed once
//! (on the GPU or the CPU path, by the engine's rule) and every picture sampled through it.

use std::sync::Mutex;

use numpy::PyArrayMethods;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use visphere::engine::{Engine, RemapOptions, Remapper};
use visphere::io::remap_maps::OPENCV_INVALID;
use visphere::picture::Picture;
use visphere::sampling::{Background, Filter};

use crate::devices::{detached, engine};
use crate::errors::{invalid, picture_size, raise};
use crate::lens::Lens;
use crate::picture::{PictureIn, float_out, inspect, is_2d, packed_out, with_picture};
use crate::view::View;

/// The interpolation named `text`.
pub(crate) fn filter(text: &str) -> PyResult<Filter> {
    text.parse::<Filter>()
        .map_err(|e| invalid("interpolation", e))
}

/// The background of `value`: None (transparent), a name ("transparent", "black", "white"), a
/// "#rrggbb" or "#rrggbbaa" colour, or 3 or 4 numbers from 0 to 1.
pub(crate) fn background(value: Option<&Bound<'_, PyAny>>) -> PyResult<Background> {
    let Some(value) = value else {
        return Ok(Background::default());
    };
    if let Ok(text) = value.extract::<String>() {
        return text
            .parse::<Background>()
            .map_err(|e| invalid("background", e));
    }
    let numbers: Vec<f32> = value.extract().map_err(|_| {
        invalid(
            "background",
            "a colour name, \"#rrggbb[aa]\" or 3 or 4 numbers in [0, 1]",
        )
    })?;
    let in_range = numbers.iter().all(|v| (0.0..=1.0).contains(v));
    match numbers.as_slice() {
        [r, g, b] if in_range => Ok(Background([*r, *g, *b, 1.0])),
        [r, g, b, a] if in_range => Ok(Background([*r, *g, *b, *a])),
        _ => Err(invalid(
            "background",
            format!("{numbers:?}: expected 3 or 4 numbers in [0, 1]"),
        )),
    }
}

/// Pictures taken through ``lens`` reprojected into ``view``: ``rp(image)`` for each picture,
/// ``rp.maps()`` for OpenCV. The map is computed once, here. ``interpolation`` "nearest",
/// "bilinear", "bicubic" or "lanczos3"; ``background`` where a view pixel has no source
/// (None: transparent; a name, "#rrggbb" or "#rrggbbaa", or 3 or 4 numbers from 0 to 1);
/// ``supersample`` N x N samples a pixel.
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct Reprojector {
    remapper: Mutex<Remapper<'static>>,
    source: (u32, u32),
    output: (u32, u32),
    map_device: &'static str,
}

#[pymethods]
impl Reprojector {
    #[new]
    #[pyo3(signature = (lens, view, interpolation = "bilinear", background = None, supersample = 1, device = "auto"))]
    fn new(
        py: Python<'_>,
        lens: &Lens,
        view: &View,
        interpolation: &str,
        background: Option<&Bound<'_, PyAny>>,
        supersample: i64,
        device: &str,
    ) -> PyResult<Reprojector> {
        let supersample = match u32::try_from(supersample) {
            Ok(factor @ 1..=8) => factor,
            _ => {
                return Err(invalid(
                    "supersample",
                    format!("{supersample}, expected 1 to 8"),
                ));
            }
        };
        let options = RemapOptions {
            filter: filter(interpolation)?,
            background: self::background(background)?,
            supersample,
        };
        let engine: &'static Engine = engine(py, device)?;
        let core_lens = &lens.lens;
        let core_view = view.view;
        let remapper = detached(py, || engine.remapper(core_lens, &core_view, options))?;
        let map = remapper.map();
        Ok(Reprojector {
            source: (map.source_width, map.source_height),
            output: (map.width, map.height),
            map_device: remapper.map_ran_on().device_name(),
            remapper: Mutex::new(remapper),
        })
    }

    /// ``image`` (the lens's size: (H, W), (H, W, 3) or (H, W, 4) of uint8, uint16, float32 or
    /// float64, which is sampled as float32; channels are sampled alike, so BGR stays BGR) reprojected into the view: the same dtype
    /// and channels back, the view's size.
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inspected = inspect(image, "image")?;
        let (depth, shape) = inspected;
        if (shape.width, shape.height) != self.source {
            return Err(picture_size(
                "image",
                (shape.width, shape.height),
                self.source,
            ));
        }
        let gray_2d = is_2d(image);
        let remapper = &self.remapper;
        with_picture(image, "image", inspected, |picture| {
            let done = detached(py, || {
                let remapper = remapper.lock().map_err(|_| {
                    visphere::Error::Internal("a reprojector's lock is poisoned".into())
                })?;
                match &picture {
                    PictureIn::Float(float) => remapper.remap(float).map(|ran| ran.value),
                    packed => match packed.packed() {
                        Some(p) => remapper.remap_rgba8(p).map(|ran| Picture::Rgba8(ran.value)),
                        None => Err(visphere::Error::Internal("no picture".into())),
                    },
                }
            })?;
            match done {
                Picture::Rgba8(image) => packed_out(py, image, shape.channels, gray_2d),
                Picture::Rgba16(image) | Picture::Float(image) => {
                    float_out(py, image, depth, shape.channels, gray_2d)
                }
            }
        })
    }

    /// The map as OpenCV's ``cv2.remap`` takes it: ``(map_x, map_y)``, each (view height, view
    /// width) float32, source pixel positions, -10 where a view pixel has no source (outside
    /// every picture, so ``BORDER_CONSTANT`` gives the border value there).
    fn maps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        // Without the GIL: a picture being sampled in another thread holds the lock and may
        // need the GIL for a notice.
        let (xs, ys, w, h) = py
            .detach(|| {
                let remapper = self.remapper.lock().ok()?;
                let map = remapper.map();
                let (w, h) = (map.width as usize, map.height as usize);
                let mut xs = Vec::with_capacity(w * h);
                let mut ys = Vec::with_capacity(w * h);
                for (i, c) in map.coords.iter().enumerate() {
                    let [x, y] = if map.is_valid(i) {
                        *c
                    } else {
                        [OPENCV_INVALID; 2]
                    };
                    xs.push(x);
                    ys.push(y);
                }
                Some((xs, ys, w, h))
            })
            .ok_or_else(|| raise("InternalError", "a reprojector's lock is poisoned"))?;
        let xs = numpy::IntoPyArray::into_pyarray(xs, py).reshape([h, w])?;
        let ys = numpy::IntoPyArray::into_pyarray(ys, py).reshape([h, w])?;
        PyTuple::new(py, [xs.into_any(), ys.into_any()])
    }

    /// The size of the pictures it takes, (width, height).
    #[getter]
    fn source_size(&self) -> (u32, u32) {
        self.source
    }

    /// The size of the pictures it makes, (width, height).
    #[getter]
    fn output_size(&self) -> (u32, u32) {
        self.output
    }

    /// Where the map was computed: "gpu" or "cpu".
    #[getter]
    fn map_device(&self) -> &'static str {
        self.map_device
    }

    fn __repr__(&self) -> String {
        format!(
            "visphere.Reprojector({}x{} -> {}x{}, map on the {})",
            self.source.0, self.source.1, self.output.0, self.output.1, self.map_device
        )
    }
}
