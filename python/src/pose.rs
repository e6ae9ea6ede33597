// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.solve_poses`: marker poses from corners through any lens, in the conventions of
//! `visphere pose` (the marker frame of OpenCV's IPPE_SQUARE: rvec and tvec drop into
//! `cv2.drawFrameAxes`). The results stay in Rust until a field is read; each field becomes a
//! read-only numpy array once, on first access.

use std::sync::{Arc, OnceLock};

use glam::DVec2;
use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::PyList;
use rayon::prelude::*;
use visphere::io::poses::{PoseRecord, StreamedPoseFile};
use visphere::pose::batch::BatchResult;
use visphere::pose::{MarkerSize, Pose, PoseMethod};

use crate::arrays::{bool_out, f64_out, float64, items, numbers};
use crate::devices::{detached, engine};
use crate::errors::{OrRaise, invalid, raise};
use crate::lens::Lens;

/// Fields of fewer markers than this are made on the calling thread, with the GIL held (waking
/// the thread pool costs more than they do).
const PARALLEL_MIN_MARKERS: usize = 4096;

/// The numpy array of a field, made at first access and kept (read-only).
#[derive(Default)]
struct Field(OnceLock<Py<PyAny>>);

impl Field {
    fn get<'py>(
        &self,
        py: Python<'py>,
        make: impl FnOnce() -> PyResult<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        if let Some(array) = self.0.get() {
            return Ok(array.bind(py).clone());
        }
        let array = make()?;
        array.call_method1("setflags", (false,))?;
        Ok(self.0.get_or_init(|| array.unbind()).bind(py).clone())
    }
}

/// One solution per marker (the best, or the other planar flip): arrays over the markers, NaN
/// where ``ok`` is False.
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct Solutions {
    results: Arc<Vec<BatchResult>>,
    which: Which,
    size: MarkerSize,
    ok: Field,
    rotation: Field,
    translation: Field,
    rvec: Field,
    reprojection_rms_px: Field,
    corners_camera: Field,
    camera_position: Field,
}

/// Which solution of each marker a [`Solutions`] holds.
#[derive(Clone, Copy)]
enum Which {
    Best,
    Second,
}

impl Solutions {
    fn new(results: Arc<Vec<BatchResult>>, which: Which, size: MarkerSize) -> Solutions {
        Solutions {
            results,
            which,
            size,
            ok: Field::default(),
            rotation: Field::default(),
            translation: Field::default(),
            rvec: Field::default(),
            reprojection_rms_px: Field::default(),
            corners_camera: Field::default(),
            camera_position: Field::default(),
        }
    }

    /// Marker `i`'s solution and its RMS error, where it has this one.
    fn solution(&self, result: &BatchResult) -> Option<(Pose, f64)> {
        let solved = result.as_ref().ok()?;
        match self.which {
            Which::Best => Some((solved.best, solved.best_rms_px)),
            Which::Second => solved.second,
        }
    }

    /// The numbers `values` gives for each solution (`NaN`s where there is none), shaped
    /// (N, *shape).
    fn per_pose<'py, const W: usize>(
        &self,
        py: Python<'py>,
        shape: &[usize],
        values: impl Fn(&Pose, f64) -> [f64; W] + Sync,
    ) -> PyResult<Bound<'py, PyAny>> {
        // Without the GIL, markers in parallel (an rvec is a quaternion and an arccosine).
        let fill = |out: &mut [f64], result: &BatchResult| {
            if let Some((pose, rms)) = self.solution(result) {
                out.copy_from_slice(&values(&pose, rms));
            }
        };
        let mut flat = vec![f64::NAN; self.results.len() * W];
        if self.results.len() < PARALLEL_MIN_MARKERS {
            flat.chunks_mut(W.max(1))
                .zip(self.results.iter())
                .for_each(|(o, r)| fill(o, r));
        } else {
            py.detach(|| {
                flat.par_chunks_mut(W.max(1))
                    .zip(self.results.par_iter())
                    .for_each(|(o, r)| fill(o, r));
            });
        }
        let mut full = vec![self.results.len()];
        full.extend_from_slice(shape);
        f64_out(py, flat, &full)
    }
}

#[pymethods]
impl Solutions {
    /// (N,) bool: whether the marker has this solution.
    #[getter]
    fn ok<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.ok.get(py, || {
            Ok(bool_out(
                py,
                self.results
                    .iter()
                    .map(|r| self.solution(r).is_some())
                    .collect(),
            ))
        })
    }

    /// (N, 3, 3): R, its columns the marker's x, y, z axes in the camera frame
    /// (camera point = R @ marker point + t).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.rotation.get(py, || {
            self.per_pose(py, &[3, 3], |pose, _| rotation_rows(pose))
        })
    }

    /// (N, 3): t, the marker's centre in the camera frame, in the unit of ``marker_size``.
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.translation.get(py, || {
            self.per_pose(py, &[3], |pose, _| pose.translation.to_array())
        })
    }

    /// (N, 3): OpenCV's rvec (Rodrigues: axis times angle) of ``rotation``.
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.rvec.get(py, || {
            self.per_pose(py, &[3], |pose, _| pose.rvec().to_array())
        })
    }

    /// (N, 3): OpenCV's tvec, the same as ``translation``.
    #[getter]
    fn tvec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.translation(py)
    }

    /// (N,): RMS reprojection error of the four corners through the lens, pixels.
    #[getter]
    fn reprojection_rms_px<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.reprojection_rms_px
            .get(py, || self.per_pose(py, &[], |_, rms| [rms]))
    }

    /// (N, 4, 3): the corners A, B, C, D in the camera frame.
    #[getter]
    fn corners_camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.corners_camera.get(py, || {
            self.per_pose(py, &[4, 3], |pose, _| corners_in_camera(pose, self.size))
        })
    }

    /// (N, 3): the camera's position in the marker frame, -R.T @ t.
    #[getter]
    fn camera_position<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.camera_position.get(py, || {
            self.per_pose(py, &[3], |pose, _| pose.camera_position().to_array())
        })
    }

    fn __len__(&self) -> usize {
        self.results.len()
    }
}

/// The poses of a batch of markers, in input order: the best solution's fields directly
/// (``rotation``, ``translation``, ``rvec``, ``tvec``, ``reprojection_rms_px``, ...), the other
/// planar flip in ``second``, and per marker ``ok``, ``status`` ("ok" or why not),
/// ``ambiguous``, ``iterations`` and ``vanishing_angle_deg``.
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct Poses {
    best: Py<Solutions>,
    second: OnceLock<Py<Solutions>>,
    results: Arc<Vec<BatchResult>>,
    /// Each entry's marker index in the batch solved, where these are a selection of it.
    markers: Option<Arc<Vec<usize>>>,
    size: MarkerSize,
    method: PoseMethod,
    lens: Arc<visphere::lens::Lens>,
    device: &'static str,
    ambiguous: Field,
    iterations: Field,
    vanishing_angle_deg: Field,
}

#[pymethods]
impl Poses {
    /// (N,) bool: whether the marker was solved.
    #[getter]
    fn ok<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().ok(py)
    }

    /// Per marker, "ok" or why it has no pose (a new list of str at each access).
    #[getter]
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.results.iter().map(|r| match r {
                Ok(_) => "ok".to_string(),
                Err(reason) => reason.to_string(),
            }),
        )
    }

    /// (N, 3, 3): the best solution's rotation (see ``Solutions.rotation``).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().rotation(py)
    }

    /// (N, 3): the best solution's translation.
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().translation(py)
    }

    /// (N, 3): the best solution's rvec, for ``cv2.drawFrameAxes`` and ``cv2.projectPoints``.
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().rvec(py)
    }

    /// (N, 3): the best solution's tvec.
    #[getter]
    fn tvec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().tvec(py)
    }

    /// (N,): the best solution's RMS reprojection error, pixels.
    #[getter]
    fn reprojection_rms_px<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().reprojection_rms_px(py)
    }

    /// (N, 4, 3): the best solution's corners in the camera frame.
    #[getter]
    fn corners_camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().corners_camera(py)
    }

    /// (N, 3): the camera's position in the marker frame.
    #[getter]
    fn camera_position<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.best.get().camera_position(py)
    }

    /// The other planar solution (the refined flip) of each marker, where it differs from the
    /// best (``second.ok``); none for the closed form.
    #[getter]
    fn second(&self, py: Python<'_>) -> PyResult<Py<Solutions>> {
        if let Some(second) = self.second.get() {
            return Ok(second.clone_ref(py));
        }
        let made = Py::new(
            py,
            Solutions::new(Arc::clone(&self.results), Which::Second, self.size),
        )?;
        Ok(self.second.get_or_init(|| made).clone_ref(py))
    }

    /// (N,) bool: whether the two flips fit too alike to tell apart.
    #[getter]
    fn ambiguous<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.ambiguous.get(py, || {
            Ok(bool_out(
                py,
                self.results
                    .iter()
                    .map(|r| r.as_ref().is_ok_and(|p| p.ambiguous))
                    .collect(),
            ))
        })
    }

    /// (N,): Levenberg-Marquardt iterations of the best solution (0 for the closed form, -1
    /// where unsolved).
    #[getter]
    fn iterations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.iterations.get(py, || {
            let values: Vec<i64> = self
                .results
                .iter()
                .map(|r| r.as_ref().map_or(-1, |p| p.iterations as i64))
                .collect();
            Ok(numpy::IntoPyArray::into_pyarray(values, py).into_any())
        })
    }

    /// (N,): the angle between the two vanishing directions, degrees (90 for a perfect
    /// rectangle seen without noise).
    #[getter]
    fn vanishing_angle_deg<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.vanishing_angle_deg.get(py, || {
            let values: Vec<f64> = self
                .results
                .iter()
                .map(|r| r.as_ref().map_or(f64::NAN, |p| p.vanishing_angle_deg))
                .collect();
            f64_out(py, values, &[self.results.len()])
        })
    }

    /// Where the poses were solved: "gpu" or "cpu".
    #[getter]
    fn device(&self) -> &'static str {
        self.device
    }

    /// The pose file ``visphere pose`` writes for these markers (JSON text; ids are the
    /// markers' indices in the batch solved).
    fn to_json(&self) -> PyResult<String> {
        let file = StreamedPoseFile {
            lens: Some(self.lens.describe()),
            method: Some(method_name(self.method).into()),
            marker_size: Some([self.size.width, self.size.height]),
            count: self.results.len(),
            record: |i: usize| match &self.results[i] {
                Ok(solved) => PoseRecord::solved(self.marker(i).to_string(), solved, self.size),
                Err(reason) => PoseRecord::failed(self.marker(i).to_string(), reason.to_string()),
            },
        };
        let mut bytes = Vec::new();
        file.write_json(&mut bytes)
            .map_err(|e| raise("InternalError", format!("the pose file: {e}")))?;
        String::from_utf8(bytes).map_err(|e| raise("InternalError", format!("the pose file: {e}")))
    }

    fn __len__(&self) -> usize {
        self.results.len()
    }

    /// (N,) int64: each marker's index in the batch solved (0, 1, ... but in a selection).
    #[getter]
    fn indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let values: Vec<i64> = (0..self.results.len())
            .map(|i| self.marker(i) as i64)
            .collect();
        numpy::IntoPyArray::into_pyarray(values, py).into_any()
    }

    /// An integer: that marker's ``Pose`` (negative indices count from the end; the arrays
    /// above hold every marker's at once, this is the per-marker view of them, for loops). A
    /// slice, a boolean mask of N or a sequence of integers: a ``Poses`` of those markers, in
    /// that order (their ``indices`` and ``to_json`` ids the batch's).
    fn __getitem__(&self, py: Python<'_>, index: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let count = self.results.len();
        if let Ok(slice) = index.cast::<pyo3::types::PySlice>() {
            let range = slice.indices(count as isize)?;
            let positions = (0..range.slicelength)
                .map(|k| (range.start + k as isize * range.step) as usize)
                .collect();
            return Ok(self.selection(py, positions)?.into_any());
        }
        if let Ok(one) = index.extract::<isize>() {
            let position = self.position(one)?;
            return Ok(Py::new(py, self.pose(position, Which::Best))?.into_any());
        }
        if let Ok(mask) = index.extract::<Vec<bool>>() {
            if mask.len() != count {
                return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                    "a boolean mask of {} for {count} markers",
                    mask.len()
                )));
            }
            let positions = (0..count).filter(|&i| mask[i]).collect();
            return Ok(self.selection(py, positions)?.into_any());
        }
        if let Ok(many) = index.extract::<Vec<isize>>() {
            let positions = many
                .into_iter()
                .map(|i| self.position(i))
                .collect::<PyResult<Vec<_>>>()?;
            return Ok(self.selection(py, positions)?.into_any());
        }
        Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "Poses indices are integers, slices, boolean masks or sequences of integers, not {}",
            index
                .get_type()
                .name()
                .map_or_else(|_| "this type".to_string(), |n| n.to_string())
        )))
    }

    /// The markers' poses in order, one ``Pose`` each.
    fn __iter__(slf: PyRef<'_, Self>) -> PoseIterator {
        PoseIterator {
            poses: slf.into(),
            next: 0,
        }
    }

    fn __repr__(&self) -> String {
        let solved = self.results.iter().filter(|r| r.is_ok()).count();
        format!(
            "visphere.Poses({solved} of {} solved, {}, on the {})",
            self.results.len(),
            method_name(self.method),
            self.device
        )
    }
}

impl Poses {
    /// The poses of `results`, markers `markers` of the batch solved (`None`: all of it).
    fn new(
        py: Python<'_>,
        results: Arc<Vec<BatchResult>>,
        markers: Option<Arc<Vec<usize>>>,
        (size, method): (MarkerSize, PoseMethod),
        lens: Arc<visphere::lens::Lens>,
        device: &'static str,
    ) -> PyResult<Poses> {
        Ok(Poses {
            best: Py::new(py, Solutions::new(Arc::clone(&results), Which::Best, size))?,
            second: OnceLock::new(),
            results,
            markers,
            size,
            method,
            lens,
            device,
            ambiguous: Field::default(),
            iterations: Field::default(),
            vanishing_angle_deg: Field::default(),
        })
    }

    /// Entry `index`'s marker index in the batch solved.
    fn marker(&self, index: usize) -> usize {
        self.markers
            .as_ref()
            .map_or(index, |markers| markers[index])
    }

    /// The entry of Python index `index` (negative from the end), or an IndexError.
    fn position(&self, index: isize) -> PyResult<usize> {
        let count = self.results.len();
        let position = if index < 0 {
            count.checked_sub(index.unsigned_abs())
        } else {
            Some(index.unsigned_abs()).filter(|i| *i < count)
        };
        position.ok_or_else(|| {
            pyo3::exceptions::PyIndexError::new_err(format!("marker {index} of {count}"))
        })
    }

    /// A new `Poses` of the entries at `positions`, in that order.
    fn selection(&self, py: Python<'_>, positions: Vec<usize>) -> PyResult<Py<Poses>> {
        let results = positions.iter().map(|&i| self.results[i].clone()).collect();
        let markers = positions.iter().map(|&i| self.marker(i)).collect();
        let poses = Poses::new(
            py,
            Arc::new(results),
            Some(Arc::new(markers)),
            (self.size, self.method),
            Arc::clone(&self.lens),
            self.device,
        )?;
        Py::new(py, poses)
    }

    /// Entry `entry`'s solution `which`.
    fn pose(&self, entry: usize, which: Which) -> MarkerPose {
        MarkerPose {
            results: Arc::clone(&self.results),
            entry,
            index: self.marker(entry),
            which,
            size: self.size,
        }
    }
}

/// Iterates over a [`Poses`]'s markers.
#[pyclass(module = "visphere._visphere")]
pub(crate) struct PoseIterator {
    poses: Py<Poses>,
    next: usize,
}

#[pymethods]
impl PoseIterator {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self) -> Option<MarkerPose> {
        let poses = self.poses.get();
        (self.next < poses.results.len()).then(|| {
            self.next += 1;
            poses.pose(self.next - 1, Which::Best)
        })
    }

    fn __len__(&self) -> usize {
        self.poses.get().results.len().saturating_sub(self.next)
    }
}

/// One marker's pose: ``poses[i]``, or each of ``for pose in poses``. The fields of the
/// ``Poses`` arrays for this marker, as numbers and small float64 arrays, ``None`` where the
/// marker has no such solution (``ok`` False; ``second`` where the flips agree, and always on a
/// ``second`` itself).
#[pyclass(frozen, module = "visphere._visphere", name = "Pose")]
pub(crate) struct MarkerPose {
    results: Arc<Vec<BatchResult>>,
    /// Its entry in `results`.
    entry: usize,
    /// Its marker index in the batch solved.
    index: usize,
    which: Which,
    size: MarkerSize,
}

impl MarkerPose {
    fn result(&self) -> &BatchResult {
        &self.results[self.entry]
    }

    /// This solution and its RMS error, where the marker has it.
    fn solution(&self) -> Option<(visphere::pose::Pose, f64)> {
        let solved = self.result().as_ref().ok()?;
        match self.which {
            Which::Best => Some((solved.best, solved.best_rms_px)),
            Which::Second => solved.second,
        }
    }

    /// `values` of this solution as a float64 array of `shape`, `None` without one.
    fn array<'py, const W: usize>(
        &self,
        py: Python<'py>,
        shape: &[usize],
        values: impl Fn(&visphere::pose::Pose) -> [f64; W],
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.solution()
            .map(|(pose, _)| f64_out(py, values(&pose).to_vec(), shape))
            .transpose()
    }
}

#[pymethods]
impl MarkerPose {
    /// The marker's index in the batch solved.
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    /// Whether the marker has this solution.
    #[getter]
    fn ok(&self) -> bool {
        self.solution().is_some()
    }

    /// "ok", or why the marker has no pose.
    #[getter]
    fn status(&self) -> String {
        match self.result() {
            Ok(_) => "ok".into(),
            Err(reason) => reason.to_string(),
        }
    }

    /// (3, 3): R (camera point = R @ marker point + t).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.array(py, &[3, 3], rotation_rows)
    }

    /// (3,): t, the marker's centre in the camera frame.
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.array(py, &[3], |pose| pose.translation.to_array())
    }

    /// (3,): OpenCV's rvec, for ``cv2.drawFrameAxes`` and ``cv2.projectPoints``.
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.array(py, &[3], |pose| pose.rvec().to_array())
    }

    /// (3,): OpenCV's tvec, the same as ``translation``.
    #[getter]
    fn tvec<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.translation(py)
    }

    /// RMS reprojection error of the four corners through the lens, pixels.
    #[getter]
    fn reprojection_rms_px(&self) -> Option<f64> {
        self.solution().map(|(_, rms)| rms)
    }

    /// (4, 3): the corners A, B, C, D in the camera frame.
    #[getter]
    fn corners_camera<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.array(py, &[4, 3], |pose| corners_in_camera(pose, self.size))
    }

    /// (3,): the camera's position in the marker frame, -R.T @ t.
    #[getter]
    fn camera_position<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.array(py, &[3], |pose| pose.camera_position().to_array())
    }

    /// The marker's other planar solution (the refined flip), where it ends in a minimum other
    /// than the best's; ``None`` on a second solution itself.
    #[getter]
    fn second(&self) -> Option<MarkerPose> {
        let has_second = matches!(self.which, Which::Best)
            && self.result().as_ref().is_ok_and(|p| p.second.is_some());
        has_second.then(|| MarkerPose {
            results: Arc::clone(&self.results),
            entry: self.entry,
            index: self.index,
            which: Which::Second,
            size: self.size,
        })
    }

    /// Whether the marker's two flips fit too alike to tell apart (False where unsolved).
    #[getter]
    fn ambiguous(&self) -> bool {
        self.result().as_ref().is_ok_and(|p| p.ambiguous)
    }

    /// Levenberg-Marquardt iterations of the marker's best solution (0 for the closed form),
    /// ``None`` where unsolved.
    #[getter]
    fn iterations(&self) -> Option<usize> {
        self.result().as_ref().ok().map(|p| p.iterations)
    }

    /// The angle between the two vanishing directions, degrees; ``None`` where unsolved.
    #[getter]
    fn vanishing_angle_deg(&self) -> Option<f64> {
        self.result().as_ref().ok().map(|p| p.vanishing_angle_deg)
    }

    fn __repr__(&self) -> String {
        let which = match self.which {
            Which::Best => "",
            Which::Second => ", second",
        };
        match self.solution() {
            Some((pose, rms)) => {
                let t = pose.translation;
                format!(
                    "visphere.Pose(marker {}{which}, t = [{:.4}, {:.4}, {:.4}], {:.3} px rms)",
                    self.index, t.x, t.y, t.z, rms
                )
            }
            None => format!(
                "visphere.Pose(marker {}{which}, none: {})",
                self.index,
                self.status()
            ),
        }
    }
}

/// R's rows, row-major: numpy's (3, 3) of the rotation (glam's columns are R's columns).
fn rotation_rows(pose: &Pose) -> [f64; 9] {
    pose.rotation.transpose().to_cols_array()
}

/// The marker's corners A, B, C, D in the camera frame, row-major (4, 3).
fn corners_in_camera(pose: &Pose, size: MarkerSize) -> [f64; 12] {
    let mut flat = [0.0; 12];
    for (out, p) in flat.chunks_exact_mut(3).zip(size.object_points()) {
        out.copy_from_slice(&(pose.rotation * p + pose.translation).to_array());
    }
    flat
}

fn method_name(method: PoseMethod) -> &'static str {
    match method {
        PoseMethod::Refined => "refined",
        PoseMethod::ClosedForm => "closed-form",
    }
}

/// The marker size: a float (square) or (width, height).
fn marker_size(value: &Bound<'_, PyAny>) -> PyResult<MarkerSize> {
    let size = if let Ok(side) = value.extract::<f64>() {
        MarkerSize::square(side)
    } else if let Ok((width, height)) = value.extract::<(f64, f64)>() {
        MarkerSize { width, height }
    } else {
        return Err(invalid(
            "marker_size",
            "a number (a square's side) or (width, height)",
        ));
    };
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(size.width) && ok(size.height)) {
        return Err(invalid(
            "marker_size",
            format!(
                "must be positive and finite, got {} x {}",
                visphere::Compact(size.width),
                visphere::Compact(size.height)
            ),
        ));
    }
    Ok(size)
}

/// Marker poses from their corners through ``lens``.
///
/// ``corners``: (N, 4, 2) pixels (any leading shape: (4, 2) is one marker, the (N, 1, 4, 2) of
/// ``np.array(cv2.aruco corners)`` is N; the empty ``()`` of a picture without markers is none);
/// ``corner_order`` "opencv" (A top-left, B top-right,
/// C bottom-right, D bottom-left, clockwise on screen: ``cv2.aruco`` and IPPE_SQUARE) or
/// "apriltag" (the AprilTag library's and ``pupil_apriltags``'s: bottom-left, bottom-right,
/// top-right, top-left, counter-clockwise on screen). ``marker_size`` a float (square) or
/// (width, height), in the unit wanted for translations. ``method`` "refined" (the closed form,
/// then Levenberg-Marquardt on the pixel error through the lens, both planar flips) or
/// "closed-form" (the paper's eq. 2-9 as written). A marker that cannot be solved is not an
/// exception: its ``ok`` is False and its ``status`` says why.
#[pyfunction]
#[pyo3(signature = (lens, corners, marker_size, method = "refined", corner_order = "opencv", device = "auto"))]
pub(crate) fn solve_poses(
    py: Python<'_>,
    lens: &Lens,
    corners: &Bound<'_, PyAny>,
    marker_size: &Bound<'_, PyAny>,
    method: &str,
    corner_order: &str,
    device: &str,
) -> PyResult<Poses> {
    let method = match method {
        "refined" => PoseMethod::Refined,
        "closed-form" | "closed_form" => PoseMethod::ClosedForm,
        other => {
            return Err(invalid(
                "method",
                format!("`{other}`, expected \"refined\" or \"closed-form\""),
            ));
        }
    };
    let apriltag = match corner_order {
        "opencv" => false,
        "apriltag" => true,
        other => {
            return Err(invalid(
                "corner_order",
                format!("`{other}`, expected \"opencv\" or \"apriltag\""),
            ));
        }
    };
    let size = self::marker_size(marker_size)?;
    let array = float64(corners, "corners")?;
    // `cv2.aruco`'s `detectMarkers` gives the empty tuple `()` where it finds no marker: no
    // quads, as the (0, 4, 2) array is, not a wrong shape.
    let quads: &[[DVec2; 4]] = if array.shape() == [0] {
        &[]
    } else {
        items(&array, &[4, 2], "corners", "(N, 4, 2)")?;
        bytemuck::cast_slice(numbers(&array, "corners")?)
    };
    let reordered: Vec<[DVec2; 4]>;
    let quads = if apriltag {
        reordered = quads.iter().map(|[d, c, b, a]| [*a, *b, *c, *d]).collect();
        &reordered
    } else {
        quads
    };
    let engine = engine(py, device)?;
    let core_lens = &lens.lens;
    // A few markers (the per-frame case) cost less than releasing and taking back the GIL.
    let solved = if quads.len() < visphere::cpu::pose::PARALLEL_MIN_QUADS {
        engine
            .solve_poses(core_lens, quads, size, method)
            .or_raise()?
    } else {
        detached(py, || engine.solve_poses(core_lens, quads, size, method))?
    };
    let device_name = solved.on.device_name();
    let results: Arc<Vec<BatchResult>> = Arc::new(solved.value);
    if results.len() != quads.len() {
        return Err(raise(
            "InternalError",
            format!("{} poses for {} markers", results.len(), quads.len()),
        ));
    }
    Poses::new(
        py,
        results,
        None,
        (size, method),
        Arc::clone(&lens.lens),
        device_name,
    )
}
