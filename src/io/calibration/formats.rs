// SPDX-License-Identifier: MIT OR Apache-2.0
//! One reader per calibration format: the keys each tool writes, to a visphere model
//! (`camera-models.md` lists the formats; the README has a section for each).

use super::CalibratedCamera;
use super::tree::Node;
use crate::error::Result;
use crate::lens::CalibratedLens;
use crate::lens::Intrinsics;
use crate::lens::models::{CameraModel, DoubleSphere, Eucm, Fov, Kb4, Mei, Ucm};

/// The lens of `model` and `intrinsics`, its errors naming `at`.
fn lens(
    at: &Node<'_>,
    model: std::result::Result<CameraModel, String>,
    intrinsics: Intrinsics,
) -> Result<CalibratedLens> {
    let model = model.map_err(|reason| at.error(reason))?;
    let lens = CalibratedLens::new(model, intrinsics).map_err(|e| at.error(e))?;
    intrinsics.check_given().map_err(|e| at.error(e))?;
    Ok(lens)
}

fn opencv(coefficients: &[f64]) -> std::result::Result<CameraModel, String> {
    CameraModel::opencv(coefficients)
}

fn kb4(k: &[f64]) -> std::result::Result<CameraModel, String> {
    Kb4::new([k[0], k[1], k[2], k[3]]).map(CameraModel::Kb4)
}

fn mei(xi: f64, d: &[f64]) -> std::result::Result<CameraModel, String> {
    Mei::new(xi, [d[0], d[1], d[2], d[3]])
        .map(CameraModel::Mei)
        .map_err(|(field, reason)| format!("{field}: {reason}"))
}

/// (fx, fy, cx, cy, skew) of a 3x3 camera matrix, row-major.
fn camera_matrix(at: &Node<'_>) -> Result<(f64, f64, f64, f64, f64)> {
    let k = at.numbers_of(&[9])?;
    let k: [f64; 9] = std::array::from_fn(|i| k[i]);
    let i = Intrinsics::from_camera_matrix(&k, 1, 1).map_err(|reason| at.error(reason))?;
    Ok((i.fx, i.fy, i.cx, i.cy, i.skew))
}

fn intrinsics(
    (fx, fy, cx, cy, skew): (f64, f64, f64, f64, f64),
    width: u32,
    height: u32,
) -> Intrinsics {
    Intrinsics {
        fx,
        fy,
        cx,
        cy,
        skew,
        width,
        height,
    }
}

/// A Gyroflow lens profile: `calib_dimension {w, h}`, `fisheye_params {camera_matrix,
/// distortion_coeffs}` (OpenCV fisheye, the default) or, with `use_opencv_standard`,
/// `calib_params` (OpenCV pinhole).
pub(crate) fn gyroflow(root: &Node<'_>) -> Result<Vec<CalibratedCamera>> {
    let dimension = root.need("calib_dimension")?;
    let (width, height) = (
        dimension.need("w")?.pixels()?,
        dimension.need("h")?.pixels()?,
    );
    if let Some(superview) = root.get("is_superview")
        && superview.value.as_bool() == Some(true)
    {
        return Err(superview
            .error("SuperView profiles (a non-linear stretch after the lens) are not supported"));
    }
    for key in ["input_horizontal_stretch", "input_vertical_stretch"] {
        if let Some(stretch) = root.get(key)
            && (stretch.f64()? - 1.0).abs() > 1e-9
        {
            return Err(stretch.error(format!(
                "{} (an anamorphic stretch) is not supported yet; only 1",
                stretch.f64()?
            )));
        }
    }
    let standard = root
        .get("use_opencv_standard")
        .and_then(|v| v.value.as_bool())
        == Some(true);
    let model = match root.get("distortion_model") {
        Some(node) => node.str()?.to_string(),
        None => match root.get("distortion_model_id") {
            Some(id) if id.value.as_u64() != Some(0) => {
                return Err(id.error(format!(
                    "distortion model id {} is not supported (only 0, OpenCV fisheye)",
                    id.value
                )));
            }
            _ if standard => "opencv_standard".into(),
            _ => "opencv_fisheye".into(),
        },
    };
    let lens = match model.as_str() {
        "opencv_fisheye" => {
            let params = root.need("fisheye_params")?;
            let k = camera_matrix(&params.need("camera_matrix")?)?;
            let d = params.need("distortion_coeffs")?;
            lens(&d, kb4(&d.numbers_of(&[4])?), intrinsics(k, width, height))?
        }
        "opencv_standard" => {
            let params = root.need("calib_params")?;
            let k = camera_matrix(&params.need("camera_matrix")?)?;
            let d = params.need("distortion_coeffs")?;
            lens(
                &d,
                opencv(&d.numbers_of(&[4, 5, 8, 12, 14])?),
                intrinsics(k, width, height),
            )?
        }
        other => {
            return Err(root.need("distortion_model")?.error(format!(
                "distortion model \"{other}\" is not supported (supported: opencv_fisheye, opencv_standard)"
            )));
        }
    };
    let name = root
        .get("name")
        .and_then(|n| n.value.as_str().map(str::to_string))
        .unwrap_or_else(|| "camera".into());
    Ok(vec![CalibratedCamera { name, lens }])
}

/// An OpenCV FileStorage calibration (YAML or JSON): a camera matrix, distortion coefficients,
/// `xi` for `cv2.omnidir`, and the picture size; the model from `model_hint`, a model key, `xi`,
/// or the coefficient count.
pub(crate) fn opencv_storage(
    root: &Node<'_>,
    model_hint: Option<&str>,
    size: Option<(u32, u32)>,
) -> Result<Vec<CalibratedCamera>> {
    let k_node = root.need_any(&[
        "camera_matrix",
        "cameraMatrix",
        "K",
        "intrinsic_matrix",
        "camera_intrinsics",
        "M",
    ])?;
    let k = camera_matrix(&k_node)?;
    let d_node = root.need_any(&[
        "distortion_coefficients",
        "dist_coeffs",
        "distCoeffs",
        "D",
        "distortion",
        "dist",
    ])?;
    let d = d_node.numbers()?;
    let (width, height) = match (root.get_any(&["image_width", "width"]), root.get_any(&["image_height", "height"])) {
        (Some(w), Some(h)) => (w.pixels()?, h.pixels()?),
        _ => match root.get_any(&["image_size", "imageSize", "resolution"]) {
            Some(s) => {
                let wh = s.numbers_of(&[2])?;
                let at = |v: f64| u32::try_from(v as i64).ok().filter(|p| *p > 0 && v.fract() == 0.0);
                match (at(wh[0]), at(wh[1])) {
                    (Some(w), Some(h)) => (w, h),
                    _ => return Err(s.error("not a size in pixels")),
                }
            }
            None => size.ok_or_else(|| {
                root.error("no picture size (image_width and image_height, or image_size); give the size the calibration was made at (`--size WxH`; `size=(W, H)` in Python)")
            })?,
        },
    };
    let xi = root.get("xi");
    let written = root
        .get_any(&["model", "camera_model", "distortion_model", "model_type"])
        .and_then(|n| n.value.as_str().map(str::to_ascii_lowercase));
    let model = match (model_hint, written.as_deref(), &xi) {
        (Some(hint), _, _) => hint.to_string(),
        (None, _, Some(_)) => "mei".into(),
        (None, Some("fisheye" | "kb4" | "equidistant" | "kannala_brandt"), _) => "kb4".into(),
        (None, Some("pinhole" | "plumb_bob" | "radtan" | "rational_polynomial" | "opencv"), _) => {
            "opencv".into()
        }
        (None, Some("omnidir" | "omni" | "mei"), _) => "mei".into(),
        (None, _, None) if [5, 8, 12, 14].contains(&d.len()) => "opencv".into(),
        (None, _, None) if d.len() == 4 => {
            return Err(d_node.error(
                "4 coefficients: a pinhole (k1 k2 p1 p2) or a fisheye (k1 k2 k3 k4) calibration? give the model (`--model opencv` or `kb4`; `model=` in Python)",
            ));
        }
        (None, _, None) => {
            return Err(d_node.error(format!(
                "{} coefficients, expected 4, 5, 8, 12 or 14",
                d.len()
            )));
        }
    };
    let k_intrinsics = intrinsics(k, width, height);
    let lens = match model.as_str() {
        "opencv" => lens(
            &d_node,
            opencv(&d_node.numbers_of(&[4, 5, 8, 12, 14])?),
            k_intrinsics,
        )?,
        "kb4" => lens(&d_node, kb4(&d_node.numbers_of(&[4])?), k_intrinsics)?,
        "mei" => {
            let xi = root.need("xi")?;
            let xi_value = xi.numbers_of(&[1])?[0];
            lens(&xi, mei(xi_value, &d_node.numbers_of(&[4])?), k_intrinsics)?
        }
        other => {
            return Err(root.error(format!(
                "model `{other}` is not one an OpenCV calibration writes (opencv, kb4, mei)"
            )));
        }
    };
    Ok(vec![CalibratedCamera {
        name: "camera".into(),
        lens,
    }])
}

/// A Kalibr `camchain.yaml`: per `camN`, `camera_model`, `intrinsics`, `distortion_model`,
/// `distortion_coeffs`, `resolution`.
pub(crate) fn kalibr(root: &Node<'_>) -> Result<Vec<CalibratedCamera>> {
    let serde_json::Value::Object(map) = root.value else {
        return Err(root.error("not a mapping of cameras"));
    };
    let mut cameras = Vec::new();
    for name in map.keys() {
        let Some(camera) = root.get(name.as_str()) else {
            continue;
        };
        if camera.get("camera_model").is_none() {
            continue;
        }
        let projection = camera.need("camera_model")?;
        let intrinsics_node = camera.need("intrinsics")?;
        let resolution = camera.need("resolution")?.numbers_of(&[2])?;
        let size = camera.need("resolution")?;
        let pixel = |v: f64| {
            u32::try_from(v as i64)
                .ok()
                .filter(|p| *p > 0 && v.fract() == 0.0)
        };
        let (Some(width), Some(height)) = (pixel(resolution[0]), pixel(resolution[1])) else {
            return Err(size.error("not a size in pixels"));
        };
        let distortion = camera
            .get("distortion_model")
            .map(|n| n.str())
            .transpose()?
            .unwrap_or("none");
        let coefficients = match camera.get("distortion_coeffs") {
            Some(node) => node.numbers()?,
            None => Vec::new(),
        };
        let coefficients_node = camera.get("distortion_coeffs").unwrap_or(camera);
        let check = |count: usize| -> Result<()> {
            if coefficients.len() == count {
                Ok(())
            } else {
                Err(coefficients_node.error(format!(
                    "{} coefficients for `{distortion}`, expected {count}",
                    coefficients.len()
                )))
            }
        };
        let (model, focal): (std::result::Result<CameraModel, String>, Vec<f64>) = match (
            projection.str()?,
            distortion,
        ) {
            ("pinhole", "radtan") => {
                check(4)?;
                (opencv(&coefficients), intrinsics_node.numbers_of(&[4])?)
            }
            ("pinhole", "none") => (opencv(&[0.0; 4]), intrinsics_node.numbers_of(&[4])?),
            ("pinhole", "equidistant") => {
                check(4)?;
                (kb4(&coefficients), intrinsics_node.numbers_of(&[4])?)
            }
            ("pinhole", "fov") => {
                check(1)?;
                (
                    Fov::new(coefficients[0]).map(CameraModel::Fov),
                    intrinsics_node.numbers_of(&[4])?,
                )
            }
            ("omni", "radtan" | "none") => {
                let i = intrinsics_node.numbers_of(&[5])?;
                let d = if distortion == "none" {
                    vec![0.0; 4]
                } else {
                    check(4)?;
                    coefficients.clone()
                };
                (mei(i[0], &d), i[1..].to_vec())
            }
            ("ds", "none") => {
                let i = intrinsics_node.numbers_of(&[6])?;
                (
                    DoubleSphere::new(i[0], i[1])
                        .map(CameraModel::DoubleSphere)
                        .map_err(|(f, r)| format!("{f}: {r}")),
                    i[2..].to_vec(),
                )
            }
            ("eucm", "none") => {
                let i = intrinsics_node.numbers_of(&[6])?;
                (
                    Eucm::new(i[0], i[1])
                        .map(CameraModel::Eucm)
                        .map_err(|(f, r)| format!("{f}: {r}")),
                    i[2..].to_vec(),
                )
            }
            (p, d) => {
                return Err(projection.error(format!(
                    "camera_model `{p}` with distortion_model `{d}` is not supported (pinhole with radtan, equidistant, fov or none; omni with radtan or none; ds; eucm)"
                )));
            }
        };
        let lens = lens(
            &intrinsics_node,
            model,
            intrinsics((focal[0], focal[1], focal[2], focal[3], 0.0), width, height),
        )?;
        cameras.push(CalibratedCamera {
            name: name.clone(),
            lens,
        });
    }
    Ok(cameras)
}

/// A Basalt `calibration.json`: `value0.intrinsics[i] = {camera_type, intrinsics {...}}`,
/// `value0.resolution[i] = [w, h]`.
pub(crate) fn basalt(root: &Node<'_>) -> Result<Vec<CalibratedCamera>> {
    let value0 = root.need("value0")?;
    let list = value0.need("intrinsics")?;
    let resolutions = value0.need("resolution")?;
    let count = list.value.as_array().map_or(0, Vec::len);
    let mut cameras = Vec::new();
    for i in 0..count {
        let Some(camera) = list.index(i, "[i]") else {
            break;
        };
        let resolution = resolutions
            .index(i, "[i]")
            .ok_or_else(|| resolutions.error(format!("no resolution for camera {i}")))?;
        let wh = resolution.numbers_of(&[2])?;
        let pixel = |v: f64| {
            u32::try_from(v as i64)
                .ok()
                .filter(|p| *p > 0 && v.fract() == 0.0)
        };
        let (Some(width), Some(height)) = (pixel(wh[0]), pixel(wh[1])) else {
            return Err(resolution.error("not a size in pixels"));
        };
        let kind = camera.need("camera_type")?;
        let p = camera.need("intrinsics")?;
        let value = |key: &'static str| -> Result<f64> { p.need(key)?.f64() };
        let focal = (value("fx")?, value("fy")?, value("cx")?, value("cy")?, 0.0);
        let model = match kind.str()? {
            "kb4" => kb4(&[value("k1")?, value("k2")?, value("k3")?, value("k4")?]),
            "ds" => DoubleSphere::new(value("xi")?, value("alpha")?)
                .map(CameraModel::DoubleSphere)
                .map_err(|(f, r)| format!("{f}: {r}")),
            "eucm" => Eucm::new(value("alpha")?, value("beta")?)
                .map(CameraModel::Eucm)
                .map_err(|(f, r)| format!("{f}: {r}")),
            "ucm" => Ucm::new(value("alpha")?).map(CameraModel::Ucm),
            "fov" => Fov::new(value("w")?).map(CameraModel::Fov),
            "pinhole" => opencv(&[0.0; 4]),
            other => {
                return Err(kind.error(format!(
                    "camera_type `{other}` is not supported (kb4, ds, eucm, ucm, fov, pinhole)"
                )));
            }
        };
        cameras.push(CalibratedCamera {
            name: format!("cam{i}"),
            lens: lens(&p, model, intrinsics(focal, width, height))?,
        });
    }
    Ok(cameras)
}

/// A ROS `camera_info` YAML: `image_width`, `image_height`, `camera_name`, `distortion_model`
/// (plumb_bob, rational_polynomial, equidistant), `camera_matrix`, `distortion_coefficients`.
pub(crate) fn ros(root: &Node<'_>) -> Result<Vec<CalibratedCamera>> {
    let (width, height) = (
        root.need("image_width")?.pixels()?,
        root.need("image_height")?.pixels()?,
    );
    let k = camera_matrix(&root.need("camera_matrix")?)?;
    let model_node = root.need("distortion_model")?;
    let d = root.need("distortion_coefficients")?;
    let model = match model_node.str()? {
        "plumb_bob" => opencv(&d.numbers_of(&[5])?),
        "rational_polynomial" => opencv(&d.numbers_of(&[8, 12, 14])?),
        "equidistant" | "fisheye" => kb4(&d.numbers_of(&[4])?),
        other => {
            return Err(model_node.error(format!(
                "distortion_model `{other}` is not supported (plumb_bob, rational_polynomial, equidistant)"
            )));
        }
    };
    let name = root
        .get("camera_name")
        .and_then(|n| n.value.as_str().map(str::to_string))
        .unwrap_or_else(|| "camera".into());
    Ok(vec![CalibratedCamera {
        name,
        lens: lens(&d, model, intrinsics(k, width, height))?,
    }])
}

/// A camodocal YAML (OpenCV FileStorage): `model_type` PINHOLE, KANNALA_BRANDT or MEI, with
/// `projection_parameters`, `distortion_parameters` and `mirror_parameters`.
pub(crate) fn camodocal(root: &Node<'_>) -> Result<Vec<CalibratedCamera>> {
    let (width, height) = (
        root.need("image_width")?.pixels()?,
        root.need("image_height")?.pixels()?,
    );
    let kind = root.need("model_type")?;
    let projection = root.need("projection_parameters")?;
    let number = |node: &Node<'_>, key: &'static str| -> Result<f64> { node.need(key)?.f64() };
    let (model, focal) = match kind.str()? {
        "PINHOLE" => {
            let d = root.need("distortion_parameters")?;
            (
                opencv(&[
                    number(&d, "k1")?,
                    number(&d, "k2")?,
                    number(&d, "p1")?,
                    number(&d, "p2")?,
                ]),
                (
                    number(&projection, "fx")?,
                    number(&projection, "fy")?,
                    number(&projection, "cx")?,
                    number(&projection, "cy")?,
                ),
            )
        }
        "KANNALA_BRANDT" => {
            // camodocal's EquidistantCamera writes k2..k5 (θ + k2 θ³ + ... + k5 θ⁹) with mu, mv,
            // u0, v0 in `projection_parameters`; some files put k2..k5 in
            // `distortion_parameters`.
            let coefficients_at = if projection.get("k2").is_some() {
                projection
            } else {
                root.need("distortion_parameters")?
            };
            (
                kb4(&[
                    number(&coefficients_at, "k2")?,
                    number(&coefficients_at, "k3")?,
                    number(&coefficients_at, "k4")?,
                    number(&coefficients_at, "k5")?,
                ]),
                (
                    number(&projection, "mu")?,
                    number(&projection, "mv")?,
                    number(&projection, "u0")?,
                    number(&projection, "v0")?,
                ),
            )
        }
        "MEI" => {
            let d = root.need("distortion_parameters")?;
            let mirror = root.need("mirror_parameters")?;
            (
                mei(
                    number(&mirror, "xi")?,
                    &[
                        number(&d, "k1")?,
                        number(&d, "k2")?,
                        number(&d, "p1")?,
                        number(&d, "p2")?,
                    ],
                ),
                (
                    number(&projection, "gamma1")?,
                    number(&projection, "gamma2")?,
                    number(&projection, "u0")?,
                    number(&projection, "v0")?,
                ),
            )
        }
        other => {
            return Err(kind.error(format!(
                "model_type `{other}` is not supported (PINHOLE, KANNALA_BRANDT, MEI)"
            )));
        }
    };
    let name = root
        .get("camera_name")
        .and_then(|n| n.value.as_str().map(str::to_string))
        .unwrap_or_else(|| "camera".into());
    let (fx, fy, cx, cy) = focal;
    Ok(vec![CalibratedCamera {
        name,
        lens: lens(
            &projection,
            model,
            intrinsics((fx, fy, cx, cy, 0.0), width, height),
        )?,
    }])
}
