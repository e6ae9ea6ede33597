// SPDX-License-Identifier: MIT OR Apache-2.0
//! Calibration files of other tools, read as visphere lenses (`visphere lens import`): Gyroflow
//! lens profiles, OpenCV FileStorage (YAML or JSON: pinhole, fisheye, omnidir), Kalibr
//! `camchain.yaml`, Basalt `calibration.json`, ROS `camera_info` and camodocal YAML.
//!
//! The format is recognised from the content, not the name: JSON with `value0` is Basalt, with
//! `calib_dimension` Gyroflow, otherwise OpenCV's JSON FileStorage; YAML with `model_type` is
//! camodocal, with cameras holding `camera_model` Kalibr, with `distortion_model` and
//! `image_width` ROS, otherwise OpenCV's FileStorage. Every error names the file and the key.

mod formats;
mod tree;

use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result};
use crate::io::lens_file::{LensFile, LensSource, read_text};
use crate::lens::CalibratedLens;

pub(crate) use tree::Node;

/// The formats `visphere lens import` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationFormat {
    /// A Gyroflow lens profile (`.json`).
    Gyroflow,
    /// OpenCV FileStorage, YAML or JSON.
    OpenCv,
    /// Kalibr `camchain.yaml`.
    Kalibr,
    /// Basalt `calibration.json`.
    Basalt,
    /// ROS `camera_info` YAML.
    Ros,
    /// camodocal YAML.
    Camodocal,
}

impl CalibrationFormat {
    /// The name written in a lens file's `[source]`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            CalibrationFormat::Gyroflow => "gyroflow",
            CalibrationFormat::OpenCv => "opencv",
            CalibrationFormat::Kalibr => "kalibr",
            CalibrationFormat::Basalt => "basalt",
            CalibrationFormat::Ros => "ros",
            CalibrationFormat::Camodocal => "camodocal",
        }
    }
}

/// One camera of a calibration file.
#[derive(Clone, Debug)]
pub struct CalibratedCamera {
    /// Its name in the file (`cam0`, the profile's name, `camera_name`), or `camera`.
    pub name: String,
    /// Its lens, at the calibration's own picture size.
    pub lens: CalibratedLens,
}

/// A calibration file: its format and cameras.
#[derive(Clone, Debug)]
pub struct Calibration {
    /// The format it was read as.
    pub format: CalibrationFormat,
    /// Its cameras, in file order.
    pub cameras: Vec<CalibratedCamera>,
}

/// Reads the calibration file at `path`. `model` settles what a file does not say (OpenCV
/// FileStorage with four coefficients: `opencv` or `kb4`); `size` is the picture size of a file
/// that does not record it.
pub fn read_calibration(
    path: &Path,
    model: Option<&str>,
    size: Option<(u32, u32)>,
) -> Result<Calibration> {
    parse_calibration(path, &read_text(path)?, model, size)
}

/// [`read_calibration`] of `text`, the content of the file at `path` (named in errors).
pub fn parse_calibration(
    path: &Path,
    text: &str,
    model: Option<&str>,
    size: Option<(u32, u32)>,
) -> Result<Calibration> {
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    let (tree, json) = if trimmed.starts_with('{') {
        let tree: Value = serde_json::from_str(trimmed)
            .map_err(|e| Error::format(path, format!("not JSON: {e}")))?;
        (tree, true)
    } else {
        (tree::yaml_tree(path, trimmed)?, false)
    };
    let root = Node::root(&tree, path);
    let has = |key: &str| tree.get(key).is_some_and(|v| !v.is_null());
    let format = if json && has("value0") {
        CalibrationFormat::Basalt
    } else if json && (has("calib_dimension") || has("fisheye_params")) {
        CalibrationFormat::Gyroflow
    } else if json {
        CalibrationFormat::OpenCv
    } else if has("model_type") {
        CalibrationFormat::Camodocal
    } else if tree
        .as_object()
        .is_some_and(|m| m.values().any(|v| v.get("camera_model").is_some()))
    {
        CalibrationFormat::Kalibr
    } else if has("distortion_model") && has("image_width") && !has("xi") {
        CalibrationFormat::Ros
    } else if tree.is_object() {
        CalibrationFormat::OpenCv
    } else {
        return Err(Error::format(
            path,
            "not a calibration file (no mapping of keys)",
        ));
    };
    let cameras = match format {
        CalibrationFormat::Gyroflow => formats::gyroflow(&root)?,
        CalibrationFormat::OpenCv => formats::opencv_storage(&root, model, size)?,
        CalibrationFormat::Kalibr => formats::kalibr(&root)?,
        CalibrationFormat::Basalt => formats::basalt(&root)?,
        CalibrationFormat::Ros => formats::ros(&root)?,
        CalibrationFormat::Camodocal => formats::camodocal(&root)?,
    };
    if cameras.is_empty() {
        return Err(Error::format(
            path,
            format!("no camera in this {} file", format.name()),
        ));
    }
    if let Some(model) = model
        && !matches!(format, CalibrationFormat::OpenCv)
        && let Some(other) = cameras.iter().find(|c| c.lens.model.name() != model)
    {
        return Err(Error::format(
            path,
            format!(
                "camera `{}` is a {} lens in this {} file, not {model}",
                other.name,
                other.lens.model.name(),
                format.name()
            ),
        ));
    }
    Ok(Calibration { format, cameras })
}

/// The lens file of one camera of `calibration` (read from `path`): `camera` by name or index
/// (needed where the file holds several), scaled to `size` where given and different.
pub fn lens_file_of(
    path: &Path,
    calibration: &Calibration,
    camera: Option<&str>,
    size: Option<(u32, u32)>,
) -> Result<(LensFile, CalibratedCamera)> {
    let names = || {
        calibration
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{i}: {}", c.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let chosen = match camera {
        Some(wanted) => calibration
            .cameras
            .iter()
            .find(|c| c.name == wanted)
            .or_else(|| {
                wanted
                    .parse::<usize>()
                    .ok()
                    .and_then(|i| calibration.cameras.get(i))
            })
            .ok_or_else(|| {
                Error::format(
                    path,
                    format!("no camera `{wanted}` in this file; it holds {}", names()),
                )
            })?,
        None if calibration.cameras.len() == 1 => &calibration.cameras[0],
        None => {
            return Err(Error::format(
                path,
                format!(
                    "{} cameras in this file ({}); choose one by name or index (`--camera NAME`; \
                     `camera=` in Python)",
                    calibration.cameras.len(),
                    names()
                ),
            ));
        }
    };
    let calibration_size = [chosen.lens.width(), chosen.lens.height()];
    let (lens, scale) = match size {
        Some((w, h)) if (w, h) != (chosen.lens.width(), chosen.lens.height()) => {
            let (scaled, scale) = chosen
                .lens
                .scaled(w, h)
                .map_err(|e| Error::format(path, e.to_string()))?;
            // The importers checked the camera's intrinsics; scaling keeps the principal
            // point's offset in picture sizes, up to rounding at the limit, and scales the
            // focal lengths.
            scaled
                .intrinsics
                .check_given()
                .map_err(|e| Error::format(path, e.to_string()))?;
            (scaled, scale)
        }
        _ => (chosen.lens, 1.0),
    };
    let mut file = LensFile::of_calibrated(&lens);
    file.source = Some(LensSource {
        format: calibration.format.name().into(),
        file: path.display().to_string(),
        camera: (calibration.cameras.len() > 1 || chosen.name != "camera")
            .then(|| chosen.name.clone()),
        scale,
        calibration_size,
    });
    Ok((
        file,
        CalibratedCamera {
            name: chosen.name.clone(),
            lens,
        },
    ))
}
