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
//! ```
//!
//! A `.exr` or `.png` path given where a lens file is expected is read as a vector-map lens.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::vector_map::read_vector_map;
use crate::lens::{FovAxis, Lens, UniversalLens, VectorMapLens};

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
}

/// The models a lens file may name.
const KNOWN_MODELS: &str = "\"universal\", \"vector-map\"";

/// Reads a lens: a TOML lens file, or a vector map (`.exr`, `.png`) used directly.
pub fn load_lens(path: &Path) -> Result<Lens> {
    if is_vector_map_path(path) {
        return Ok(Lens::VectorMap(VectorMapLens::new(read_vector_map(path)?)?));
    }
    let file: LensFile = parse_toml(path, &read_text(path)?)?;
    file.resolve(path)
}

/// The largest text file (lens, view, corner, pose, truth) visphere reads, bytes: 256 MiB, about
/// 3 million quads of corners. Larger files are refused before they are read.
pub const MAX_TEXT_FILE_BYTES: u64 = 256 << 20;

/// The text of a lens, view, corner or pose file, refused above [`MAX_TEXT_FILE_BYTES`].
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let size = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if size > MAX_TEXT_FILE_BYTES {
        return Err(Error::format(
            path,
            format!(
                "{size} bytes, above visphere's limit of {MAX_TEXT_FILE_BYTES} for a text file"
            ),
        ));
    }
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// `text` (of the file at `path`) parsed as `T`, a syntax error in one line naming the file.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| Error::LensFileSyntax {
        path: path.to_path_buf(),
        reason: e.to_string().trim_end().replace('\n', " | "),
    })
}

fn is_vector_map_path(path: &Path) -> bool {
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
        let name = origin.display().to_string();
        let invalid = |field: &'static str, reason: String| Error::InvalidLens {
            source_name: name.clone(),
            field,
            reason,
        };
        match self.model.as_deref().unwrap_or("universal") {
            "universal" => {}
            "vector-map" => {
                let relative = self
                    .path
                    .as_ref()
                    .ok_or_else(|| invalid("path", "a vector-map lens needs `path`".into()))?;
                for (field, present) in [
                    ("k", self.k.is_some()),
                    ("fov_deg", self.fov_deg.is_some()),
                    ("focal_px", self.focal_px.is_some()),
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
        let k = self.k.ok_or_else(|| invalid("k", "missing".into()))?;
        let width = self
            .width
            .ok_or_else(|| invalid("width", "missing".into()))?;
        let height = self
            .height
            .ok_or_else(|| invalid("height", "missing".into()))?;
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
