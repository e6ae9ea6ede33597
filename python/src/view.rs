// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.View`: an output view for reprojection (a rectilinear or any parametric lens, or
//! equirectangular) and its orientation.

use std::path::{Path, PathBuf};

use glam::DMat3;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use visphere::io::lens_file::parse_lens;
use visphere::io::view_file::load_view;
use visphere::lens::{FovAxis, Lens as CoreLens, UniversalLens};
use visphere::view::{Projection, View as CoreView};

use crate::arrays::{f64_out, fixed, pixels};
use crate::devices::detached;
use crate::errors::{OrRaise, invalid};
use crate::lens::{Lens, lens_file_text};

/// The kinds of [`View::__reduce__`]'s state: a lens's projection, or the whole sphere's.
const LENS_STATE: &str = "lens-file";
const EQUIRECTANGULAR_STATE: &str = "equirectangular";

/// An output view: how its pixels map to rays, and its rotation ``R``, which takes a ray of the
/// view's own frame to the input camera's (``d_input = R @ d_view``). From yaw, pitch and roll
/// in degrees, ``R = R_y(yaw) R_x(pitch) R_z(roll)``: positive yaw looks right, positive pitch
/// looks up, positive roll turns the view clockwise.
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct View {
    pub(crate) view: CoreView,
}

/// A view of `projection` turned by yaw, pitch and roll in degrees, each finite (an infinite
/// angle made a rotation of NaN, and every ray of the view NaN), as a view file's are.
fn turned(projection: Projection, [yaw, pitch, roll]: [f64; 3]) -> PyResult<View> {
    for (name, angle) in [("yaw_deg", yaw), ("pitch_deg", pitch), ("roll_deg", roll)] {
        if !angle.is_finite() {
            return Err(invalid(
                name,
                format!("{angle}: angles must be finite numbers"),
            ));
        }
    }
    Ok(View {
        view: CoreView::from_yaw_pitch_roll(projection, yaw, pitch, roll),
    })
}

fn rotation_of(value: Option<&Bound<'_, PyAny>>) -> PyResult<DMat3> {
    let Some(value) = value else {
        return Ok(DMat3::IDENTITY);
    };
    let r = fixed::<9>(value, "rotation")?;
    let m = DMat3::from_cols_array(&r).transpose();
    let orthonormal = (m.transpose() * m - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|v| v.abs() < 1e-6);
    if !orthonormal || (m.determinant() - 1.0).abs() > 1e-6 {
        return Err(invalid(
            "rotation",
            "not a rotation matrix (orthonormal, determinant 1)",
        ));
    }
    Ok(m)
}

#[pymethods]
impl View {
    /// The view of a view file (TOML, as ``visphere rectify --view`` reads).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<View> {
        detached(py, || load_view(&path)).map(|view| View { view })
    }

    /// A rectilinear (pinhole) view ``width`` x ``height`` with a horizontal field of view of
    /// ``fov_deg``, turned by yaw, pitch and roll in degrees.
    #[staticmethod]
    #[pyo3(signature = (width, height, fov_deg, yaw_deg = 0.0, pitch_deg = 0.0, roll_deg = 0.0))]
    fn rectilinear(
        width: i64,
        height: i64,
        fov_deg: f64,
        yaw_deg: f64,
        pitch_deg: f64,
        roll_deg: f64,
    ) -> PyResult<View> {
        let (width, height) = (pixels(width, "width")?, pixels(height, "height")?);
        let lens =
            UniversalLens::from_fov(1.0, fov_deg, FovAxis::Horizontal, width, height).or_raise()?;
        turned(Projection::Universal(lens), [yaw_deg, pitch_deg, roll_deg])
    }

    /// A view through a parametric ``lens`` (its pictures' look: re-distortion, or a fisheye
    /// output), turned by ``rotation`` (3x3, view rays to input rays; none by default).
    #[staticmethod]
    #[pyo3(signature = (lens, rotation = None))]
    fn of_lens(lens: &Lens, rotation: Option<&Bound<'_, PyAny>>) -> PyResult<View> {
        let projection = match &*lens.lens {
            CoreLens::Universal(l) => Projection::Universal(*l),
            CoreLens::Calibrated(l) => Projection::Calibrated(*l),
            CoreLens::VectorMap(_) => {
                return Err(invalid(
                    "lens",
                    "a vector-map lens cannot be an output view; use a parametric lens",
                ));
            }
        };
        Ok(View {
            view: CoreView {
                projection,
                rotation: rotation_of(rotation)?,
            },
        })
    }

    /// An equirectangular view of the whole sphere, ``width`` x ``height`` (2:1 for square
    /// pixels): longitude across, latitude down, the centre looking forward, turned by yaw,
    /// pitch and roll in degrees.
    #[staticmethod]
    #[pyo3(signature = (width, height, yaw_deg = 0.0, pitch_deg = 0.0, roll_deg = 0.0))]
    fn equirectangular(
        width: i64,
        height: i64,
        yaw_deg: f64,
        pitch_deg: f64,
        roll_deg: f64,
    ) -> PyResult<View> {
        let (width, height) = (pixels(width, "width")?, pixels(height, "height")?);
        turned(
            Projection::equirectangular(width, height).or_raise()?,
            [yaw_deg, pitch_deg, roll_deg],
        )
    }

    /// Output width, pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.view.width()
    }

    /// Output height, pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.view.height()
    }

    /// The rotation (3x3 float64), view rays to input-camera rays.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let rows = self.view.rotation.transpose().to_cols_array().to_vec();
        f64_out(py, rows, &[3, 3])
    }

    /// Pickling, as ``Lens``'s: the projection as its lens file (or the equirectangular size)
    /// and the rotation's nine numbers, exactly.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.get_type::<View>().getattr("_from_state")?;
        let rotation = self.view.rotation.to_cols_array().to_vec();
        // A lens's projection as its lens file; the whole sphere (equirectangular) as its size.
        let state = match self.view.projection.lens() {
            Some(lens) => (LENS_STATE, lens_file_text(&lens)?, rotation)
                .into_pyobject(py)?
                .into_any(),
            None => (
                EQUIRECTANGULAR_STATE,
                (self.view.width(), self.view.height()),
                rotation,
            )
                .into_pyobject(py)?
                .into_any(),
        };
        Ok((restore, PyTuple::new(py, [state])?))
    }

    /// The view a pickle holds ([`View::__reduce__`]'s state).
    #[staticmethod]
    fn _from_state(state: &Bound<'_, PyAny>) -> PyResult<View> {
        let not_a_view = || invalid("state", "not a pickled visphere.View");
        let (kind, projection, rotation) = state
            .extract::<(String, Bound<'_, PyAny>, [f64; 9])>()
            .map_err(|_| not_a_view())?;
        let projection = match kind.as_str() {
            EQUIRECTANGULAR_STATE => {
                let (width, height) = projection
                    .extract::<(u32, u32)>()
                    .map_err(|_| not_a_view())?;
                Projection::equirectangular(width, height).or_raise()?
            }
            LENS_STATE => {
                let text = projection.extract::<String>().map_err(|_| not_a_view())?;
                match parse_lens(&text, Path::new("pickled view")).or_raise()? {
                    CoreLens::Universal(lens) => Projection::Universal(lens),
                    CoreLens::Calibrated(lens) => Projection::Calibrated(lens),
                    CoreLens::VectorMap(_) => return Err(not_a_view()),
                }
            }
            _ => return Err(not_a_view()),
        };
        Ok(View {
            view: CoreView {
                projection,
                rotation: DMat3::from_cols_array(&rotation),
            },
        })
    }

    fn __repr__(&self) -> String {
        let kind = match &self.view.projection {
            Projection::Universal(l) => format!("universal k={} focal_px={}", l.k, l.focal_px),
            Projection::Calibrated(l) => l.describe(),
            Projection::Equirectangular { .. } => "equirectangular".into(),
        };
        format!(
            "visphere.View({kind}, {}x{})",
            self.view.width(),
            self.view.height()
        )
    }
}
