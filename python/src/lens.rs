// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.Lens`: any lens visphere knows (universal, calibrated models, vector maps), and its
//! maps between pixels and rays.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DVec2, DVec3};
use numpy::{PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};
use visphere::io::calibration::{lens_file_of, read_calibration};
use visphere::io::lens_file::{LensFile, load_lens, parse_lens};
use visphere::lens::{
    CalibratedLens, CameraModel, FovAxis, Intrinsics, Lens as CoreLens, VectorMap, VectorMapLens,
};

use crate::arrays::{bool_out, f64_out, fixed, flat, float64, items, numbers, pixels, size_pair};
use crate::devices::{detached, engine};
use crate::errors::{OrRaise, invalid, raise};

/// A camera lens: pixels of its pictures to unit rays in the OpenCV camera frame (x right, y
/// down, z forward) and back, in OpenCV pixel coordinates (the top-left pixel's centre is
/// (0, 0)). Build one with a class method: ``Lens.from_file``, ``Lens.universal``,
/// ``Lens.from_opencv``, ``Lens.from_opencv_fisheye`` or ``Lens.import_calibration``.
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct Lens {
    pub(crate) lens: Arc<CoreLens>,
}

impl Lens {
    fn of(lens: CoreLens) -> Lens {
        Lens {
            lens: Arc::new(lens),
        }
    }

    /// The lens of a lens file built in code (every field checked as in a file, errors naming
    /// the field).
    fn of_file(file: &LensFile) -> PyResult<Lens> {
        file.resolve(Path::new("lens")).map(Lens::of).or_raise()
    }

    /// The lens as a calibrated lens of `model`, checked.
    fn calibrated(
        model: Result<CameraModel, String>,
        k: &Bound<'_, PyAny>,
        dist_name: &str,
        width: u32,
        height: u32,
    ) -> PyResult<Lens> {
        let model = model.map_err(|reason| invalid(dist_name, reason))?;
        let k = fixed::<9>(k, "K")?;
        let intrinsics =
            Intrinsics::from_camera_matrix(&k, width, height).map_err(|e| invalid("K", e))?;
        let lens = CalibratedLens::new(model, intrinsics).or_raise()?;
        intrinsics.check_given().or_raise()?;
        Ok(Lens::of(CoreLens::Calibrated(lens)))
    }
}

/// A lens map of `values` (float64 of any leading shape S and IN last, the argument `name`:
/// (N, IN), `cv2`'s (N, 1, IN), one point (IN,)) by `job` on the engine for `device`, without
/// the GIL: ``(outputs (S, OUT), valid (S))``, NaN where there is no output.
fn map_points<'py, In: bytemuck::Pod + Sync, const OUT: usize>(
    py: Python<'py>,
    values: &Bound<'py, PyAny>,
    name: &str,
    device: &str,
    job: impl FnOnce(&visphere::engine::Engine, &[In]) -> visphere::Result<Vec<Option<[f64; OUT]>>>
    + Send,
) -> PyResult<Bound<'py, PyTuple>> {
    let width = std::mem::size_of::<In>() / std::mem::size_of::<f64>();
    let array = float64(values, name)?;
    let expected = format!("(..., {width}): (N, {width}), (N, 1, {width}) or ({width},)");
    items(&array, &[width], name, &expected)?;
    let shape = array.shape();
    let leading = shape[..shape.len() - 1].to_vec();
    let inputs: &[In] = bytemuck::cast_slice(numbers(&array, name)?);
    // The arrays handed back beside the engine's results (which it probes itself): OUT values
    // and a flag a point.
    let handed_back = std::mem::size_of::<[f64; OUT]>() as u64 + 1;
    visphere::memory::ensure_available(
        visphere::memory::bytes_of(inputs.len() as u64, handed_back),
        || format!("{name}: an output buffer of {} points", inputs.len()),
    )
    .map_err(crate::errors::to_py)?;
    let engine = engine(py, device)?;
    let (flat, valid) = detached(py, || {
        let outputs = job(engine, inputs)?;
        let valid: Vec<bool> = outputs.iter().map(Option::is_some).collect();
        let flat: Vec<f64> = outputs
            .iter()
            .flat_map(|o| o.unwrap_or([f64::NAN; OUT]))
            .collect();
        Ok((flat, valid))
    })?;
    let mut out_shape = leading.clone();
    out_shape.push(OUT);
    let valid = bool_out(py, valid).call_method1("reshape", (leading,))?;
    PyTuple::new(py, [f64_out(py, flat, &out_shape)?, valid])
}

#[pymethods]
impl Lens {
    /// The lens of a lens file (TOML, any model) or a vector map (``.exr``, ``.png``).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Lens> {
        detached(py, || load_lens(&path)).map(Lens::of)
    }

    /// Fober's universal lens with parameter ``k`` (1 rectilinear, 0 equidistant fisheye, -1
    /// orthographic) for ``width`` x ``height`` pictures: either ``fov_deg`` (measured along
    /// ``fov_axis``: "horizontal", "vertical" or "diagonal") or ``focal_px``; the principal point
    /// ``(cx, cy)`` is the picture's centre unless given.
    #[staticmethod]
    #[pyo3(signature = (k, width, height, fov_deg = None, fov_axis = "horizontal", focal_px = None, cx = None, cy = None))]
    #[expect(clippy::too_many_arguments, reason = "the Python signature")]
    fn universal(
        k: f64,
        width: i64,
        height: i64,
        fov_deg: Option<f64>,
        fov_axis: &str,
        focal_px: Option<f64>,
        cx: Option<f64>,
        cy: Option<f64>,
    ) -> PyResult<Lens> {
        let fov_axis = match fov_axis {
            "horizontal" => FovAxis::Horizontal,
            "vertical" => FovAxis::Vertical,
            "diagonal" => FovAxis::Diagonal,
            other => {
                return Err(invalid(
                    "fov_axis",
                    format!("`{other}`, expected \"horizontal\", \"vertical\" or \"diagonal\""),
                ));
            }
        };
        if fov_deg.is_some() == focal_px.is_some() {
            return Err(invalid(
                "fov_deg",
                "give exactly one of fov_deg and focal_px",
            ));
        }
        Lens::of_file(&LensFile {
            model: Some("universal".into()),
            k: Some(k),
            width: Some(pixels(width, "width")?),
            height: Some(pixels(height, "height")?),
            fov_deg,
            fov_axis: fov_deg.map(|_| fov_axis),
            focal_px,
            cx,
            cy,
            ..LensFile::default()
        })
    }

    /// OpenCV's pinhole camera (``cv2.calibrateCamera``): camera matrix ``K`` (3x3) and
    /// ``dist`` (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]: 4, 5, 8, 12 or 14 numbers,
    /// any shape; the tilt terms only zero), for ``width`` x ``height`` pictures.
    #[staticmethod]
    #[pyo3(signature = (K, dist, width, height))]
    #[allow(non_snake_case, reason = "OpenCV's name for the camera matrix")]
    fn from_opencv(
        K: &Bound<'_, PyAny>,
        dist: &Bound<'_, PyAny>,
        width: i64,
        height: i64,
    ) -> PyResult<Lens> {
        let model = CameraModel::opencv(&flat(dist, "dist")?);
        Lens::calibrated(
            model,
            K,
            "dist",
            pixels(width, "width")?,
            pixels(height, "height")?,
        )
    }

    /// OpenCV's fisheye camera (``cv2.fisheye.calibrate``, Kannala-Brandt): camera matrix ``K``
    /// (3x3, its skew is OpenCV's alpha times fx) and ``D`` (k1 k2 k3 k4, any shape), for
    /// ``width`` x ``height`` pictures.
    #[staticmethod]
    #[pyo3(signature = (K, D, width, height))]
    #[allow(non_snake_case, reason = "OpenCV's names")]
    fn from_opencv_fisheye(
        K: &Bound<'_, PyAny>,
        D: &Bound<'_, PyAny>,
        width: i64,
        height: i64,
    ) -> PyResult<Lens> {
        let model = CameraModel::opencv_fisheye(&flat(D, "D")?);
        Lens::calibrated(
            model,
            K,
            "D",
            pixels(width, "width")?,
            pixels(height, "height")?,
        )
    }

    /// The lens of a calibration file written by Gyroflow, OpenCV (FileStorage YAML or JSON),
    /// Kalibr, Basalt, ROS or camodocal (as ``visphere lens import``): ``camera`` by name or
    /// index where the file holds several, ``size`` (width, height) to scale it to pictures of
    /// another size of the same aspect, ``model`` where the file does not say ("opencv" or "kb4"
    /// for four OpenCV coefficients).
    #[staticmethod]
    #[pyo3(signature = (path, camera = None, size = None, model = None))]
    fn import_calibration(
        py: Python<'_>,
        path: PathBuf,
        camera: Option<&Bound<'_, PyAny>>,
        size: Option<(i64, i64)>,
        model: Option<String>,
    ) -> PyResult<Lens> {
        let size = size_pair(size, "size")?;
        let camera = match camera {
            None => None,
            Some(c) if c.is_instance_of::<pyo3::types::PyString>() => Some(c.extract::<String>()?),
            Some(c) => Some(
                c.extract::<usize>()
                    .map_err(|_| invalid("camera", "a name (str) or an index (int)"))?
                    .to_string(),
            ),
        };
        detached(py, || {
            let calibration = read_calibration(&path, model.as_deref(), size)?;
            let (file, _) = lens_file_of(&path, &calibration, camera.as_deref(), size)?;
            file.resolve(&path)
        })
        .map(Lens::of)
    }

    /// The unit ray of every pixel: ``pixels`` (..., 2) in (N, 2, ``cv2``'s (N, 1, 2), a grid,
    /// one pixel), ``(rays (..., 3), valid (...))`` out, the leading shape kept, rays NaN where
    /// ``valid`` is False (outside the lens's domain).
    #[pyo3(signature = (pixels, device = "auto"))]
    fn unproject<'py>(
        &self,
        py: Python<'py>,
        pixels: &Bound<'py, PyAny>,
        device: &str,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let lens = &self.lens;
        map_points(py, pixels, "pixels", device, |engine, points: &[DVec2]| {
            Ok(engine
                .unproject(lens, points)?
                .value
                .into_iter()
                .map(|ray| ray.map(|r| r.to_array()))
                .collect())
        })
    }

    /// The pixel of every ray: ``rays`` (..., 3) (any length, not zero) in, ``(pixels (..., 2),
    /// valid (...))`` out, the leading shape kept, pixels NaN where ``valid`` is False (outside
    /// the lens's domain).
    #[pyo3(signature = (rays, device = "auto"))]
    fn project<'py>(
        &self,
        py: Python<'py>,
        rays: &Bound<'py, PyAny>,
        device: &str,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let lens = &self.lens;
        map_points(py, rays, "rays", device, |engine, directions: &[DVec3]| {
            Ok(engine
                .project(lens, directions)?
                .value
                .into_iter()
                .map(|pixel| pixel.map(|p| p.to_array()))
                .collect())
        })
    }

    /// The perspective vector map: (height, width, 4) float32, (x, y, z) the pixel's unit ray
    /// and w 1 where it has one, 0 outside the domain (what ``visphere bake`` writes).
    #[pyo3(signature = (device = "auto"))]
    fn bake<'py>(&self, py: Python<'py>, device: &str) -> PyResult<Bound<'py, PyAny>> {
        let engine = engine(py, device)?;
        let lens = &self.lens;
        let map = detached(py, || engine.bake(lens).map(|ran| ran.value))?;
        let (w, h) = (map.width as usize, map.height as usize);
        let texels: Vec<f32> = bytemuck::cast_slice(&map.texels).to_vec();
        Ok(numpy::IntoPyArray::into_pyarray(texels, py)
            .reshape([h, w, 4])?
            .into_any())
    }

    /// What the lens sees (``visphere lens info``): model, size, principal point, focal
    /// lengths, fields of view, largest incidence angle, valid share of the picture, as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let lens = &self.lens;
        let text = py.detach(|| {
            serde_json::to_string(&visphere::lens::info::lens_info(lens)).map_err(|e| e.to_string())
        });
        let text = text.map_err(|e| raise("InternalError", e))?;
        py.import("json")?.getattr("loads")?.call1((text,))
    }

    /// The lens file (TOML) of a parametric lens, every parameter explicit: ``Lens.from_file``
    /// and the command line read it back exactly.
    fn to_toml(&self) -> PyResult<String> {
        lens_file_text(&self.lens)
    }

    /// The model's name ("universal", "opencv", "kb4", "mei", "ucm", "eucm", "double-sphere",
    /// "fov" or "vector-map").
    #[getter]
    fn model(&self) -> &'static str {
        match &*self.lens {
            CoreLens::Universal(_) => "universal",
            CoreLens::Calibrated(c) => c.model.name(),
            CoreLens::VectorMap(_) => "vector-map",
        }
    }

    /// Picture width, pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.lens.width()
    }

    /// Picture height, pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.lens.height()
    }

    fn __repr__(&self) -> String {
        format!("visphere.Lens({})", self.lens.describe())
    }

    /// Pickling (``multiprocessing``, ``concurrent.futures``, ``joblib``, ``copy.deepcopy``):
    /// a parametric lens travels as its lens file, which reads back exactly; a vector-map lens
    /// as its texels (16 bytes each).
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.get_type::<Lens>().getattr("_from_state")?;
        let state = match &*self.lens {
            CoreLens::VectorMap(lens) => {
                let map = lens.map();
                let texels: &[u8] = bytemuck::cast_slice(&map.texels);
                (
                    VECTOR_MAP_STATE,
                    map.width,
                    map.height,
                    PyBytes::new(py, texels),
                )
                    .into_pyobject(py)?
                    .into_any()
            }
            parametric => (LENS_FILE_STATE, lens_file_text(parametric)?)
                .into_pyobject(py)?
                .into_any(),
        };
        Ok((restore, PyTuple::new(py, [state])?))
    }

    /// The lens a pickle holds ([`Lens::__reduce__`]'s state).
    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Lens> {
        if let Ok((kind, text)) = state.extract::<(String, String)>()
            && kind == LENS_FILE_STATE
        {
            return detached(py, || parse_lens(&text, Path::new("pickled lens"))).map(Lens::of);
        }
        if let Ok((kind, width, height, texels)) =
            state.extract::<(String, u32, u32, Bound<'_, PyBytes>)>()
            && kind == VECTOR_MAP_STATE
        {
            let bytes = texels.as_bytes();
            if bytes.len() % std::mem::size_of::<glam::Vec4>() != 0 {
                return Err(invalid("state", "a vector map's texels are 16 bytes each"));
            }
            let texels: Vec<glam::Vec4> = bytemuck::pod_collect_to_vec(bytes);
            return detached(py, || {
                VectorMap::new(width, height, texels)
                    .and_then(VectorMapLens::new)
                    .map(|lens| Lens::of(CoreLens::VectorMap(lens)))
            });
        }
        Err(invalid("state", "not a pickled visphere.Lens"))
    }
}

/// The kinds of [`Lens::__reduce__`]'s state: a lens file's text, or a vector map's texels.
const LENS_FILE_STATE: &str = "lens-file";
const VECTOR_MAP_STATE: &str = "vector-map";

/// The lens file (TOML) of a parametric lens, every parameter explicit.
pub(crate) fn lens_file_text(lens: &CoreLens) -> PyResult<String> {
    LensFile::of_lens(lens)
        .ok_or_else(|| invalid("lens", "a vector-map lens has no lens file; it is its map"))?
        .to_toml("")
        .or_raise()
}
