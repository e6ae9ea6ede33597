// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lens files: the TOML a user writes by hand and passes as `--lens FILE` (or, verbatim, as a
//! view: [`crate::io::view_file`]).
//!
//! ```toml
//! model = "universal"      # or "vector-map" with path = "map.exr"
//! k = 0.0                  # [-1, 1]: 1 rectilinear ... -1 orthographic
//! width = 2048
//! height = 2048
//! fov_deg = 200.0          # with fov_axis = "horizontal" | "vertical" | "diagonal"
//! # or instead of fov_deg: focal_px = 586.7, and optionally cx = 1023.5, cy = 1023.5
//! # or fx = 586.7, fy = 600.1 (non-square pixels, anamorphic lenses)
//! ```
//!
//! A calibrated model (the table in [`crate::lens::models`]) gives its intrinsics and its own
//! parameters:
//!
//! ```toml
//! model = "kb4"            # opencv | kb4 | mei | ucm | eucm | double-sphere | fov
//! width = 1920
//! height = 1080
//! fx = 905.2               # pixels; fy defaults to fx
//! fy = 904.8
//! cx = 959.5               # default (W - 1)/2, and likewise cy
//! cy = 539.5
//! skew = 0.0               # K[0][1] in pixels (OpenCV fisheye's alpha times fx)
//! distortion = [0.05, -0.01, 0.002, -0.0003]   # kb4: k1 k2 k3 k4
//! # opencv: distortion = k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]] (4, 5, 8, 12, 14)
//! # mei: xi, distortion = k1 k2 p1 p2; ucm: alpha; eucm: alpha, beta;
//! # double-sphere: xi, alpha; fov: w (radians)
//!
//! [source]                 # written by `visphere lens import`: where the lens came from
//! format = "gyroflow"
//! file = "GoPro_HERO8.json"
//! scale = 1.0
//! ```
//!
//! A `.exr` or `.png` path given where a lens file is expected is read as a vector-map lens.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::vector_map::read_vector_map;
use crate::lens::models::{
    BrownConrady, CameraModel, DoubleSphere, Eucm, Fov, Kb4, MODEL_NAMES, Mei, Ucm,
};
use crate::lens::{CalibratedLens, FovAxis, Intrinsics, Lens, UniversalLens, VectorMapLens};

/// The fields of a lens file, as written; [`LensFile::resolve`] checks them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LensFile {
    /// "universal" (default) or "vector-map".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Universal model parameter.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    /// Picture width in pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    /// Picture height in pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    /// Field of view in degrees along `fov_axis`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f64>,
    /// Where `fov_deg` is measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fov_axis: Option<FovAxis>,
    /// Focal length in pixels, instead of `fov_deg`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub focal_px: Option<f64>,
    /// Principal point x (with `focal_px`; default (W − 1)/2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    /// Principal point y (with `focal_px`; default (H − 1)/2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    /// Vector-map file, relative to the lens file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// Focal length along x, pixels (calibrated models; universal with non-square pixels).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fx: Option<f64>,
    /// Focal length along y, pixels (default `fx`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fy: Option<f64>,
    /// K\[0\]\[1\] in pixels (default 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skew: Option<f64>,
    /// The model's distortion coefficients (opencv, kb4, mei).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distortion: Option<Vec<f64>>,
    /// Mirror parameter ξ (mei, double-sphere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xi: Option<f64>,
    /// α (ucm, eucm, double-sphere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    /// β (eucm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    /// w in radians (fov).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w: Option<f64>,
    /// Where the lens came from (`visphere lens import`); informative only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<LensSource>,
}

/// Where an imported lens came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LensSource {
    /// The calibration format (gyroflow, opencv, kalibr, basalt, ros, camodocal).
    pub format: String,
    /// The calibration file, as given to the importer.
    pub file: String,
    /// The rig's camera it was taken from, where the file holds several.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<String>,
    /// The scale applied to the calibration (1 where none).
    pub scale: f64,
    /// The calibration's own picture size, `[width, height]`.
    pub calibration_size: [u32; 2],
}

/// The models a lens file may name.
const KNOWN_MODELS: &str = "\"universal\", \"opencv\", \"kb4\", \"mei\", \"ucm\", \"eucm\", \"double-sphere\", \"fov\", \"vector-map\"";

/// The parameter fields of calibrated models, each with the models it applies to.
const MODEL_FIELDS: [(&str, &[&str]); 5] = [
    ("distortion", &["opencv", "kb4", "mei"]),
    ("xi", &["mei", "double-sphere"]),
    ("alpha", &["ucm", "eucm", "double-sphere"]),
    ("beta", &["eucm"]),
    ("w", &["fov"]),
];

/// Reads a lens: a TOML lens file, or a vector map (`.exr`, `.png`) used directly.
pub fn load_lens(path: &Path) -> Result<Lens> {
    if is_vector_map_path(path) {
        return Ok(Lens::VectorMap(VectorMapLens::new(read_vector_map(path)?)?));
    }
    parse_lens(&read_text(path)?, path)
}

/// The lens of a lens file's `text` (what [`LensFile::to_toml`] writes), `origin` naming it in
/// errors and anchoring a relative vector-map path: the Python package's pickles carry a
/// parametric lens so, exactly.
pub fn parse_lens(text: &str, origin: &Path) -> Result<Lens> {
    let file: LensFile = parse_toml(origin, text)?;
    file.resolve(origin)
}

/// The largest text file (lens, view, corner, pose, truth) visphere reads, bytes: 256 MiB, about
/// 3 million quads of corners. Larger files are refused before they are read.
pub const MAX_TEXT_FILE_BYTES: u64 = 256 << 20;

/// The text of a lens, view, corner or pose file, refused above [`MAX_TEXT_FILE_BYTES`] (also
/// where the file is a pipe or a device, whose size is known only once read:
/// [`crate::io::bounded`]).
pub(crate) fn read_text(path: &Path) -> Result<String> {
    crate::io::bounded::read_bounded_text(path, MAX_TEXT_FILE_BYTES, "a text file")
}

/// `text` (of the file at `path`) parsed as `T`, a syntax error in one short line naming the file,
/// the line and the column ("line 3, column 4: expected `.`, `=`"): the parser's own rendering
/// quotes the source line, which may be any length (a 100,000-character line came back whole).
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| {
        let message = e.message().trim_end().replace('\n', " ");
        let reason = match e.span() {
            Some(span) => {
                let before = text.get(..span.start).unwrap_or(text);
                let line = before.matches('\n').count() + 1;
                let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
                format!("line {line}, column {column}: {message}")
            }
            None => message,
        };
        Error::LensFileSyntax {
            path: path.to_path_buf(),
            reason,
        }
    })
}

/// Whether `path` names a vector map (`.exr`, `.png`), which [`load_lens`] reads as one.
pub(crate) fn is_vector_map_path(path: &Path) -> bool {
    matches!(
        path.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("exr" | "png")
    )
}

impl LensFile {
    /// The file of a universal lens in its focal-length form (every parameter explicit).
    #[must_use]
    pub fn of_universal(lens: &UniversalLens) -> LensFile {
        LensFile {
            model: Some("universal".into()),
            k: Some(lens.k),
            width: Some(lens.width),
            height: Some(lens.height),
            focal_px: Some(lens.focal_px),
            cx: Some(lens.cx),
            cy: Some(lens.cy),
            ..LensFile::default()
        }
    }

    /// The file of any parametric lens, every parameter explicit.
    #[must_use]
    pub fn of_lens(lens: &Lens) -> Option<LensFile> {
        match lens {
            Lens::Universal(universal) => Some(LensFile::of_universal(universal)),
            Lens::Calibrated(calibrated) => Some(LensFile::of_calibrated(calibrated)),
            Lens::VectorMap(_) => None,
        }
    }

    /// The file of a calibrated lens, every parameter explicit.
    #[must_use]
    pub fn of_calibrated(lens: &CalibratedLens) -> LensFile {
        let i = &lens.intrinsics;
        let mut file = LensFile {
            model: Some(lens.model.name().into()),
            width: Some(i.width),
            height: Some(i.height),
            fx: Some(i.fx),
            fy: Some(i.fy),
            cx: Some(i.cx),
            cy: Some(i.cy),
            skew: Some(i.skew),
            ..LensFile::default()
        };
        match &lens.model {
            CameraModel::Universal { k } => file.k = Some(*k),
            CameraModel::OpenCv(d) => {
                let used = d
                    .coefficients
                    .iter()
                    .rposition(|c| *c != 0.0)
                    .map_or(0, |i| i + 1);
                let count = [4, 5, 8, 12].into_iter().find(|n| *n >= used).unwrap_or(12);
                file.distortion = Some(d.coefficients[..count].to_vec());
            }
            CameraModel::Kb4(m) => file.distortion = Some(m.k.to_vec()),
            CameraModel::Mei(m) => {
                file.xi = Some(m.xi);
                file.distortion = Some(m.distortion.coefficients[..4].to_vec());
            }
            CameraModel::Ucm(m) => file.alpha = Some(m.alpha),
            CameraModel::Eucm(m) => {
                file.alpha = Some(m.alpha);
                file.beta = Some(m.beta);
            }
            CameraModel::DoubleSphere(m) => {
                file.xi = Some(m.xi);
                file.alpha = Some(m.alpha);
            }
            CameraModel::Fov(m) => file.w = Some(m.w),
        }
        file
    }

    /// The file's TOML text, after `comment` (one `# ` line each, none if empty).
    pub fn to_toml(&self, comment: &str) -> Result<String> {
        let body = toml::to_string(self)
            .map_err(|e| Error::Internal(format!("lens file to TOML: {e}")))?;
        let header: String = comment.lines().map(|l| format!("# {l}\n")).collect();
        Ok(header + &body)
    }

    /// Writes the file atomically (see [`LensFile::to_toml`]).
    pub fn write(
        &self,
        path: &Path,
        comment: &str,
        overwrite: crate::io::atomic::Overwrite,
    ) -> Result<()> {
        crate::io::atomic::write_text(path, &self.to_toml(comment)?, overwrite)
    }

    /// Checks the fields and builds the lens; `origin` names the file in errors and anchors a
    /// relative vector-map path.
    pub fn resolve(&self, origin: &Path) -> Result<Lens> {
        let lens = self.resolve_fields(origin)?;
        if let Some(centre) = lens.principal_point() {
            crate::lens::check_principal_point(centre.x, centre.y, lens.width(), lens.height())
                .and_then(|()| crate::lens::check_focal_lengths(&lens.focal_lengths()))
                .map_err(|error| match error {
                    Error::InvalidLens { field, reason, .. } => {
                        let (field, reason) = self.as_written(field, reason);
                        Error::InvalidLens {
                            source_name: origin.display().to_string(),
                            field,
                            reason,
                        }
                    }
                    other => other,
                })?;
        }
        Ok(lens)
    }

    /// A lens's check of its focal length, about the field this file gave it by: a universal
    /// lens's `focal_px` may come from `fov_deg` or from `fx` (and `fy`).
    fn as_written(&self, field: &'static str, reason: String) -> (&'static str, String) {
        if field != "focal_px" || self.focal_px.is_some() {
            (field, reason)
        } else if self.fov_deg.is_some() {
            let reason = reason.replacen(" px is above", " px, above", 1);
            (
                "fov_deg",
                format!("gives a focal length of {reason}: widen it"),
            )
        } else {
            ("fx", reason)
        }
    }

    /// [`LensFile::resolve`] but the principal point's distance from the picture.
    fn resolve_fields(&self, origin: &Path) -> Result<Lens> {
        let name = origin.display().to_string();
        let invalid = |field: &'static str, reason: String| Error::InvalidLens {
            source_name: name.clone(),
            field,
            reason,
        };
        let model = self.model.as_deref().unwrap_or("universal");
        for (field, models) in MODEL_FIELDS {
            let present = match field {
                "distortion" => self.distortion.is_some(),
                "xi" => self.xi.is_some(),
                "alpha" => self.alpha.is_some(),
                "beta" => self.beta.is_some(),
                _ => self.w.is_some(),
            };
            if present && !models.contains(&model) {
                return Err(invalid(
                    field,
                    format!(
                        "does not apply to a {model} lens (only to {})",
                        models.join(", ")
                    ),
                ));
            }
        }
        match model {
            "universal" if self.fx.is_some() || self.fy.is_some() => {
                return self.resolve_calibrated(model, &invalid);
            }
            "universal" => {}
            m if m != "vector-map" && MODEL_NAMES.contains(&m) => {
                return self.resolve_calibrated(model, &invalid);
            }
            "vector-map" => {
                let relative = self
                    .path
                    .as_ref()
                    .ok_or_else(|| invalid("path", "a vector-map lens needs `path`".into()))?;
                for (field, present) in [
                    ("k", self.k.is_some()),
                    ("fov_deg", self.fov_deg.is_some()),
                    ("focal_px", self.focal_px.is_some()),
                    ("fx", self.fx.is_some()),
                    ("fy", self.fy.is_some()),
                    ("skew", self.skew.is_some()),
                ] {
                    if present {
                        return Err(invalid(field, "does not apply to a vector-map lens".into()));
                    }
                }
                let map_path = origin.parent().unwrap_or(Path::new(".")).join(relative);
                let map = read_vector_map(&map_path).map_err(|e| invalid("path", e.to_string()))?;
                for (field, wanted, actual) in [
                    ("width", self.width, map.width),
                    ("height", self.height, map.height),
                ] {
                    if let Some(wanted) = wanted.filter(|w| *w != actual) {
                        return Err(invalid(
                            field,
                            format!("{wanted} does not match the map's {actual}"),
                        ));
                    }
                }
                return VectorMapLens::new(map).map(Lens::VectorMap);
            }
            other => {
                return Err(invalid(
                    "model",
                    format!("unknown model \"{other}\"; known: {KNOWN_MODELS}"),
                ));
            }
        }
        if self.path.is_some() {
            return Err(invalid("path", "only a vector-map lens has a path".into()));
        }
        if self.skew.is_some() {
            return Err(invalid(
                "skew",
                "applies with fx and fy (a calibrated form)".into(),
            ));
        }
        let k = self.k.ok_or_else(|| invalid("k", "missing".into()))?;
        let (width, height) = self.size(&invalid)?;
        let rename = |error: Error| match error {
            Error::InvalidLens { field, reason, .. } => invalid(field, reason),
            other => other,
        };
        let lens = match (self.fov_deg, self.focal_px) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "focal_px",
                    "give either fov_deg or focal_px, not both".into(),
                ));
            }
            (None, None) => return Err(invalid("fov_deg", "missing (or give focal_px)".into())),
            (Some(fov), None) => {
                if self.cx.is_some() || self.cy.is_some() {
                    return Err(invalid(
                        "cx",
                        "a lens given by fov_deg is centred; give focal_px to set cx, cy".into(),
                    ));
                }
                UniversalLens::from_fov(k, fov, self.fov_axis.unwrap_or_default(), width, height)
            }
            (None, Some(focal)) => {
                if self.fov_axis.is_some() {
                    return Err(invalid("fov_axis", "only applies with fov_deg".into()));
                }
                let cx = self.cx.unwrap_or((f64::from(width) - 1.0) / 2.0);
                let cy = self.cy.unwrap_or((f64::from(height) - 1.0) / 2.0);
                UniversalLens::new(k, focal, cx, cy, width, height)
            }
        }
        .map_err(rename)?;
        Ok(Lens::Universal(lens))
    }

    /// `width` and `height`, each an error naming it where missing.
    fn size(&self, invalid: &dyn Fn(&'static str, String) -> Error) -> Result<(u32, u32)> {
        let width = self
            .width
            .ok_or_else(|| invalid("width", "missing".into()))?;
        let height = self
            .height
            .ok_or_else(|| invalid("height", "missing".into()))?;
        Ok((width, height))
    }

    /// A calibrated model's lens (or the universal model given by fx, fy).
    fn resolve_calibrated(
        &self,
        model: &str,
        invalid: &dyn Fn(&'static str, String) -> Error,
    ) -> Result<Lens> {
        if self.path.is_some() {
            return Err(invalid("path", "only a vector-map lens has a path".into()));
        }
        for (field, present) in [
            ("fov_deg", self.fov_deg.is_some()),
            ("fov_axis", self.fov_axis.is_some()),
            ("focal_px", self.focal_px.is_some()),
        ] {
            if present {
                return Err(invalid(
                    field,
                    format!("does not apply to a {model} lens given by fx and fy"),
                ));
            }
        }
        if model != "universal" && self.k.is_some() {
            return Err(invalid(
                "k",
                format!("does not apply to a {model} lens (the universal model's)"),
            ));
        }
        let (width, height) = self.size(invalid)?;
        let fx = self.fx.ok_or_else(|| invalid("fx", "missing".into()))?;
        let intrinsics = Intrinsics {
            fx,
            fy: self.fy.unwrap_or(fx),
            cx: self.cx.unwrap_or((f64::from(width) - 1.0) / 2.0),
            cy: self.cy.unwrap_or((f64::from(height) - 1.0) / 2.0),
            skew: self.skew.unwrap_or(0.0),
            width,
            height,
        };
        let need = |field: &'static str, value: Option<f64>| {
            value.ok_or_else(|| invalid(field, format!("missing (a {model} lens needs it)")))
        };
        let coefficients = |counts: &[usize]| -> Result<&[f64]> {
            let given = self.distortion.as_deref().ok_or_else(|| {
                invalid("distortion", format!("missing (a {model} lens needs it)"))
            })?;
            if counts.contains(&given.len()) {
                Ok(given)
            } else {
                let list: Vec<String> = counts.iter().map(ToString::to_string).collect();
                Err(invalid(
                    "distortion",
                    format!(
                        "{} coefficients; a {model} lens takes {}",
                        given.len(),
                        list.join(" or ")
                    ),
                ))
            }
        };
        let model = match model {
            "universal" => CameraModel::Universal {
                k: need("k", self.k)?,
            },
            "opencv" => {
                let given = coefficients(&[4, 5, 8, 12, 14])?;
                if given.len() == 14 && (given[12] != 0.0 || given[13] != 0.0) {
                    return Err(invalid(
                        "distortion",
                        format!(
                            "the tilted-sensor terms tx = {}, ty = {} are not supported (only zero)",
                            crate::Compact(given[12]),
                            crate::Compact(given[13])
                        ),
                    ));
                }
                CameraModel::OpenCv(
                    BrownConrady::new(&given[..given.len().min(12)])
                        .map_err(|e| invalid("distortion", e))?,
                )
            }
            "kb4" => {
                let given = coefficients(&[4])?;
                CameraModel::Kb4(
                    Kb4::new([given[0], given[1], given[2], given[3]])
                        .map_err(|e| invalid("distortion", e))?,
                )
            }
            "mei" => {
                let given = coefficients(&[4])?;
                CameraModel::Mei(
                    Mei::new(
                        need("xi", self.xi)?,
                        [given[0], given[1], given[2], given[3]],
                    )
                    .map_err(|(field, e)| invalid(field, e))?,
                )
            }
            "ucm" => CameraModel::Ucm(
                Ucm::new(need("alpha", self.alpha)?).map_err(|e| invalid("alpha", e))?,
            ),
            "eucm" => CameraModel::Eucm(
                Eucm::new(need("alpha", self.alpha)?, need("beta", self.beta)?)
                    .map_err(|(field, e)| invalid(field, e))?,
            ),
            "double-sphere" => CameraModel::DoubleSphere(
                DoubleSphere::new(need("xi", self.xi)?, need("alpha", self.alpha)?)
                    .map_err(|(field, e)| invalid(field, e))?,
            ),
            _ => CameraModel::Fov(Fov::new(need("w", self.w)?).map_err(|e| invalid("w", e))?),
        };
        let lens = CalibratedLens::new(model, intrinsics).map_err(|error| match error {
            Error::InvalidLens { field, reason, .. } => invalid(field, reason),
            other => other,
        })?;
        // The universal model with square pixels and no skew is the paper's lens itself.
        if let CameraModel::Universal { k } = lens.model
            && intrinsics.fx == intrinsics.fy
            && intrinsics.skew == 0.0
        {
            return UniversalLens::new(k, fx, intrinsics.cx, intrinsics.cy, width, height)
                .map(Lens::Universal)
                .map_err(|error| match error {
                    Error::InvalidLens { field, reason, .. } => invalid(field, reason),
                    other => other,
                });
        }
        Ok(Lens::Calibrated(lens))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A syntax error is one short line, "line L, column C: message", however long the line at
    /// fault (the parser's own rendering quoted it whole: 100,000 brackets came back in the
    /// message), columns counted in characters.
    #[test]
    fn syntax_errors_name_line_and_column_in_one_short_line() {
        let path = Path::new("in.toml");
        let cases = [
            (
                "k = 0.0\nwidth = 64\nhei".to_string(),
                "line 3, column 4: expected `.`, `=`",
            ),
            (format!("a = {}", "[".repeat(100_000)), "line 1, column "),
            ("k = \"zéro\"\nü = é".to_string(), "line 2, column 1: "),
        ];
        for (text, says) in cases {
            let error = parse_toml::<LensFile>(path, &text).unwrap_err().to_string();
            assert!(error.contains(says), "{error}");
            assert!(error.len() < 300 && !error.contains('\n'), "{error}");
        }
    }

    #[test]
    fn a_written_lens_file_reads_back_as_the_lens() {
        let lens = UniversalLens::from_fov(-0.25, 230.0, FovAxis::Diagonal, 641, 479).unwrap();
        let text = LensFile::of_universal(&lens)
            .to_toml("a test lens")
            .unwrap();
        assert!(text.starts_with("# a test lens\n"), "{text}");
        let back: LensFile = parse_toml(Path::new("t.toml"), &text).unwrap();
        let Lens::Universal(read) = back.resolve(Path::new("t.toml")).unwrap() else {
            panic!("a universal lens reads back as one");
        };
        assert_eq!(read, lens);
    }
}
