// SPDX-License-Identifier: MIT OR Apache-2.0
//! Output views for reprojection: a projection (any universal-model lens, or equirectangular)
//! and an orientation relative to the input camera.
//!
//! # Frames
//!
//! Rays are in the OpenCV frame (x right, y down, z forward). A view's rotation R takes a ray of
//! the view's own frame to the input camera's: d_input = R·d_view. From yaw, pitch and roll in
//! degrees, R = R_y(yaw)·R_x(pitch)·R_z(roll): positive yaw looks right (+x), positive pitch
//! looks up (−y), positive roll turns the view clockwise about its forward axis.
//!
//! Equirectangular pixel (x, y) of a W x H view has longitude λ = ((x + 0.5)/W·2 − 1)·π and
//! latitude φ = (0.5 − (y + 0.5)/H)·π, and ray (cos φ sin λ, −sin φ, cos φ cos λ): the centre of
//! the picture looks forward, its top up.

use glam::{DMat3, DVec2, DVec3};

use crate::lens::UniversalLens;

/// How a view maps its pixels to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A universal-model lens (k = 1 rectilinear, and every fisheye).
    Universal(UniversalLens),
    /// Longitude across, latitude down, the whole sphere.
    Equirectangular {
        /// Width in pixels (360° of longitude).
        width: u32,
        /// Height in pixels (180° of latitude).
        height: u32,
    },
}

/// An output view: a projection and its orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// The projection.
    pub projection: Projection,
    /// Takes view rays to input-camera rays.
    pub rotation: DMat3,
}

impl View {
    /// A view turned by yaw, pitch and roll in degrees (see the module docs).
    #[must_use]
    pub fn from_yaw_pitch_roll(
        projection: Projection,
        yaw_deg: f64,
        pitch_deg: f64,
        roll_deg: f64,
    ) -> View {
        let rotation = DMat3::from_rotation_y(yaw_deg.to_radians())
            * DMat3::from_rotation_x(pitch_deg.to_radians())
            * DMat3::from_rotation_z(roll_deg.to_radians());
        View {
            projection,
            rotation,
        }
    }

    /// Output width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        match self.projection {
            Projection::Universal(lens) => lens.width,
            Projection::Equirectangular { width, .. } => width,
        }
    }

    /// Output height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        match self.projection {
            Projection::Universal(lens) => lens.height,
            Projection::Equirectangular { height, .. } => height,
        }
    }

    /// The input-camera ray of output pixel `pixel`, or `None` outside the view's domain.
    #[must_use]
    pub fn input_ray(&self, pixel: DVec2) -> Option<DVec3> {
        let ray = match self.projection {
            Projection::Universal(lens) => lens.pixel_to_direction(pixel)?,
            Projection::Equirectangular { width, height } => {
                equirectangular_ray(pixel, width, height)
            }
        };
        Some(self.rotation * ray)
    }
}

/// The ray of equirectangular pixel `pixel` of a `width` x `height` picture (module docs).
#[must_use]
pub fn equirectangular_ray(pixel: DVec2, width: u32, height: u32) -> DVec3 {
    let lon = ((pixel.x + 0.5) / f64::from(width) * 2.0 - 1.0) * std::f64::consts::PI;
    let lat = (0.5 - (pixel.y + 0.5) / f64::from(height)) * std::f64::consts::PI;
    DVec3::new(lat.cos() * lon.sin(), -lat.sin(), lat.cos() * lon.cos())
}

/// Map entry of an output pixel with no source (`REPROJECT_INVALID` in the WGSL kernels).
pub const REPROJECT_INVALID: f32 = -1.0e30;

/// For every pixel of an output view, the source pixel position its ray lands on, or
/// [`REPROJECT_INVALID`]: the lens-to-view mapping, computed once per batch and exportable for
/// other tools.
#[derive(Clone, Debug, PartialEq)]
pub struct ReprojectionMap {
    /// Output width.
    pub width: u32,
    /// Output height.
    pub height: u32,
    /// Source width the positions refer to.
    pub source_width: u32,
    /// Source height.
    pub source_height: u32,
    /// Row-major source positions (OpenCV pixels), one per output pixel.
    pub coords: Vec<[f32; 2]>,
}

impl ReprojectionMap {
    /// Whether entry `i` has a source.
    #[must_use]
    pub fn is_valid(&self, i: usize) -> bool {
        self.coords[i][0] > REPROJECT_INVALID * 0.5
    }
}

/// The fields of a view file: a lens file's fields (see [`crate::lens::LensFile`]) or
/// `projection = "equirectangular"` with a size, plus an orientation.
///
/// ```toml
/// projection = "universal"   # or "equirectangular" (then only width and height)
/// k = 1.0
/// width = 1920
/// height = 1080
/// fov_deg = 100.0
/// yaw_deg = 30.0             # look right; pitch_deg looks up, roll_deg turns clockwise
/// # or instead of yaw/pitch/roll: rotation = [[...], [...], [...]]  (rows; view ray -> input ray)
/// # or: face_marker = { poses = "poses.json", id = "m7" }   (a `visphere pose` result)
/// ```
#[derive(Clone, Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewFile {
    /// "universal" (default) or "equirectangular".
    pub projection: Option<String>,
    /// Universal model parameter.
    pub k: Option<f64>,
    /// Width in pixels.
    pub width: Option<u32>,
    /// Height in pixels.
    pub height: Option<u32>,
    /// Field of view in degrees.
    pub fov_deg: Option<f64>,
    /// Where `fov_deg` is measured.
    pub fov_axis: Option<crate::lens::FovAxis>,
    /// Focal length in pixels, instead of `fov_deg`.
    pub focal_px: Option<f64>,
    /// Principal point x.
    pub cx: Option<f64>,
    /// Principal point y.
    pub cy: Option<f64>,
    /// Yaw, degrees (positive looks right).
    pub yaw_deg: Option<f64>,
    /// Pitch, degrees (positive looks up).
    pub pitch_deg: Option<f64>,
    /// Roll, degrees (positive turns the view clockwise).
    pub roll_deg: Option<f64>,
    /// Rotation rows (view ray → input-camera ray), instead of yaw, pitch and roll.
    pub rotation: Option<[[f64; 3]; 3]>,
    /// Face a marker solved by `visphere pose`: `{ poses = "poses.json", id = "m7" }` (path
    /// relative to the view file). The view looks at the marker's centre with the marker upright.
    pub face_marker: Option<FaceMarker>,
}

/// A marker of a `visphere pose` output to face.
#[derive(Clone, Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceMarker {
    /// The pose command's JSON output.
    pub poses: std::path::PathBuf,
    /// The quad's id in it.
    pub id: String,
}

/// The view rotation that looks at a marker at `translation` (input-camera frame) with its x axis
/// `marker_x` to the right: view z towards the centre, view x the marker's x made perpendicular.
#[must_use]
pub fn facing_rotation(translation: DVec3, marker_x: DVec3) -> Option<DMat3> {
    let z = translation.try_normalize()?;
    let x = (marker_x - z * marker_x.dot(z))
        .try_normalize()
        .unwrap_or_else(|| z.any_orthonormal_vector());
    Some(DMat3::from_cols(x, z.cross(x), z))
}

fn face_marker_rotation(view_path: &std::path::Path, face: &FaceMarker) -> crate::Result<DMat3> {
    use crate::error::Error;
    let path = view_path
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(&face.poses);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| Error::format(&path, format!("not JSON: {e}")))?;
    let quad = json["quads"]
        .as_array()
        .and_then(|quads| {
            quads
                .iter()
                .find(|q| q["id"].as_str() == Some(face.id.as_str()))
        })
        .ok_or_else(|| Error::format(&path, format!("no quad with id \"{}\"", face.id)))?;
    if quad["status"].as_str() != Some("ok") {
        return Err(Error::format(
            &path,
            format!("quad \"{}\" has no pose: {}", face.id, quad["status"]),
        ));
    }
    let number = |v: &serde_json::Value| {
        v.as_f64()
            .ok_or_else(|| Error::format(&path, "a pose entry is not a number"))
    };
    let t = DVec3::new(
        number(&quad["translation"][0])?,
        number(&quad["translation"][1])?,
        number(&quad["translation"][2])?,
    );
    // The rotation's first column is the marker's x axis in the camera frame.
    let x = DVec3::new(
        number(&quad["rotation"][0][0])?,
        number(&quad["rotation"][1][0])?,
        number(&quad["rotation"][2][0])?,
    );
    facing_rotation(t, x).ok_or_else(|| {
        Error::format(
            &path,
            format!("quad \"{}\" is at the camera's centre", face.id),
        )
    })
}

/// Reads a view file (see [`ViewFile`]).
pub fn load_view(path: &std::path::Path) -> crate::Result<View> {
    use crate::error::Error;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let file: ViewFile = toml::from_str(&text).map_err(|e| Error::LensFileSyntax {
        path: path.to_path_buf(),
        reason: e.to_string().trim_end().replace('\n', " | "),
    })?;
    let invalid = |field: &'static str, reason: String| Error::InvalidLens {
        source_name: path.display().to_string(),
        field,
        reason,
    };
    let projection = match file.projection.as_deref().unwrap_or("universal") {
        "universal" => {
            let lens = crate::lens::LensFile {
                model: None,
                k: file.k,
                width: file.width,
                height: file.height,
                fov_deg: file.fov_deg,
                fov_axis: file.fov_axis,
                focal_px: file.focal_px,
                cx: file.cx,
                cy: file.cy,
                path: None,
            }
            .resolve(path)?;
            match lens {
                crate::lens::Lens::Universal(l) => Projection::Universal(l),
                crate::lens::Lens::VectorMap(_) => {
                    return Err(invalid(
                        "projection",
                        "a view needs a parametric lens".into(),
                    ));
                }
            }
        }
        "equirectangular" => {
            for (field, present) in [
                ("k", file.k.is_some()),
                ("fov_deg", file.fov_deg.is_some()),
                ("focal_px", file.focal_px.is_some()),
            ] {
                if present {
                    return Err(invalid(
                        field,
                        "does not apply to an equirectangular view".into(),
                    ));
                }
            }
            let width = file
                .width
                .filter(|w| *w > 0)
                .ok_or_else(|| invalid("width", "missing".into()))?;
            let height = file
                .height
                .filter(|h| *h > 0)
                .ok_or_else(|| invalid("height", "missing".into()))?;
            Projection::Equirectangular { width, height }
        }
        other => {
            return Err(invalid(
                "projection",
                format!(
                    "unknown projection \"{other}\"; known: \"universal\", \"equirectangular\""
                ),
            ));
        }
    };
    let angles = [file.yaw_deg, file.pitch_deg, file.roll_deg];
    if let Some(face) = &file.face_marker {
        if file.rotation.is_some() || angles.iter().any(Option::is_some) {
            return Err(invalid(
                "face_marker",
                "give one orientation: face_marker, rotation or yaw/pitch/roll".into(),
            ));
        }
        return Ok(View {
            projection,
            rotation: face_marker_rotation(path, face)?,
        });
    }
    match (file.rotation, angles.iter().any(Option::is_some)) {
        (Some(_), true) => Err(invalid(
            "rotation",
            "give either rotation or yaw/pitch/roll, not both".into(),
        )),
        (Some(rows), false) => {
            let m = DMat3::from_cols_array_2d(&rows).transpose();
            let orthogonal = (m.transpose() * m - DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|v| v.abs() < 1e-6)
                && m.determinant() > 0.0;
            if !orthogonal {
                return Err(invalid(
                    "rotation",
                    "is not a rotation matrix (orthonormal, determinant +1)".into(),
                ));
            }
            Ok(View {
                projection,
                rotation: m,
            })
        }
        (None, _) => Ok(View::from_yaw_pitch_roll(
            projection,
            file.yaw_deg.unwrap_or(0.0),
            file.pitch_deg.unwrap_or(0.0),
            file.roll_deg.unwrap_or(0.0),
        )),
    }
}
