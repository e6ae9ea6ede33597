// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere.View`: an output view for reprojection (a rectilinear or any parametric lens, or
//! equirectangular) and its orientation.

use std::path::PathBuf;

use glam::DMat3;
use pyo3::prelude::*;
use visphere::io::view_file::load_view;
use visphere::lens::{FovAxis, Lens as CoreLens, UniversalLens};
use visphere::view::{Projection, View as CoreView};

use crate::arrays::{f64_out, fixed, pixels};
use crate::devices::detached;
use crate::errors::{OrRaise, invalid};
use crate::lens::Lens;

/// An output view: how its pixels map to rays, and its rotation ``R``, which takes a ray of the
/// view's own frame to the input camera's (``d_input = R @ d_view``). From yaw, pitch and roll
/// in degrees, ``R = R_y(yaw) R_x(pitch) R_z(roll)``: positive yaw looks right, positive pitch
/// looks up, positive roll turns the view clockwise.
#[pyclass(frozen, module = "visphere._visphere")]
pub(crate) struct View {
    pub(crate) view: CoreView,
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
        Ok(View {
            view: CoreView::from_yaw_pitch_roll(
                Projection::Universal(lens),
                yaw_deg,
                pitch_deg,
                roll_deg,
            ),
        })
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
        Ok(View {
            view: CoreView::from_yaw_pitch_roll(
                Projection::equirectangular(width, height).or_raise()?,
                yaw_deg,
                pitch_deg,
                roll_deg,
            ),
        })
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
