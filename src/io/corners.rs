// SPDX-License-Identifier: MIT OR Apache-2.0
//! Corner files, read by `pose`, `rectify-quad` and `focal` and written by the demo and by
//! `visphere detect`: quads in OpenCV pixel coordinates, corners A top-left, B top-right,
//! C bottom-right, D bottom-left.
//!
//! ```json
//! {"quads": [{"id": "m7", "corners": [[x, y], [x, y], [x, y], [x, y]], "fifth": [x, y]}]}
//! ```
//!
//! `id` and `fifth` are optional (a quad without an id is named by its index; a numeric id is
//! read as its text); a bare array of quads, each an object as above or an array of four
//! points, is read too. A quad that is not four points gets an error of its own and the others
//! are still read. The JSON Schema of [`CornerFile`] is `schemas/corners.schema.json`
//! (`tests/schemas.rs` checks it against these types).

use std::path::Path;

use glam::DVec2;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result};

/// A corner file as written.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CornerFile {
    /// The quads, in order.
    pub quads: Vec<CornerQuad>,
}

/// One quad of a corner file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CornerQuad {
    /// The quad's name (its index when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// Corners A, B, C, D in OpenCV pixels (x right, y down, the first pixel's centre at 0, 0).
    pub corners: [[f64; 2]; 4],
    /// A fifth point on the marker's side A-B, to put the corners in order (P5P).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fifth: Option<[f64; 2]>,
    /// The dictionary of a detected marker (`aruco:4x4_50`, `apriltag:36h11`, ...; `visphere
    /// detect`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dictionary: Option<String>,
    /// Bits of a detected marker's code that were corrected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrected_bits: Option<u8>,
    /// The detection view a marker was found in (its index in the detector's layout).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<usize>,
}

impl CornerQuad {
    /// A quad named `id` with `corners`.
    #[must_use]
    pub fn new(id: impl Into<String>, corners: &[DVec2; 4]) -> CornerQuad {
        CornerQuad {
            id: Some(id.into()),
            corners: corners.map(|c| [c.x, c.y]),
            fifth: None,
            dictionary: None,
            corrected_bits: None,
            view: None,
        }
    }
}

/// One quad as read: its name, and its corners or why they cannot be read.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadQuad {
    /// The quad's id, or its index in the file.
    pub id: String,
    /// Its four corners, or what is wrong with them.
    pub corners: std::result::Result<[DVec2; 4], String>,
    /// The fifth point, if given.
    pub fifth: Option<DVec2>,
}

/// Reads a corner file (see the module docs); a quad that is not four points gets an error of
/// its own.
pub fn read_corner_file(path: &Path) -> Result<Vec<ReadQuad>> {
    let text = crate::io::lens_file::read_text(path)?;
    parse_corners(&text).map_err(|reason| Error::format(path, reason))
}

/// Writes `file` atomically, as pretty JSON.
pub fn write_corner_file(
    path: &Path,
    file: &CornerFile,
    overwrite: crate::io::atomic::Overwrite,
) -> Result<()> {
    let text = serde_json::to_string_pretty(file)
        .map_err(|e| Error::Internal(format!("corner file to JSON: {e}")))?;
    crate::io::atomic::write_text(path, &(text + "\n"), overwrite)
}

/// The quads of a corner file's text.
///
/// Each quad is parsed by itself, from its own span of the text (`serde_json`'s `RawValue`):
/// the whole file as one `serde_json::Value` took about 19 times the text's size (1.8 GB for
/// the 2 million quads of a 95 MB file). Where that reading fails (not JSON, another shape, a
/// key given twice) the whole-file reading gives the answer, its words and its choices.
pub fn parse_corners(text: &str) -> std::result::Result<Vec<ReadQuad>, String> {
    #[derive(serde::Deserialize)]
    struct Listed<'a> {
        #[serde(borrow)]
        quads: Vec<&'a serde_json::value::RawValue>,
    }
    let spans = match text.trim_start().as_bytes().first() {
        Some(b'[') => serde_json::from_str::<Vec<&serde_json::value::RawValue>>(text).ok(),
        Some(b'{') => serde_json::from_str::<Listed<'_>>(text)
            .ok()
            .map(|l| l.quads),
        _ => None,
    };
    if let Some(spans) = spans {
        let entries: Option<Vec<ReadQuad>> = spans
            .iter()
            .enumerate()
            .map(|(index, span)| {
                serde_json::from_str::<Value>(span.get())
                    .ok()
                    .map(|entry| read_entry(index, entry))
            })
            .collect();
        if let Some(entries) = entries {
            return Ok(entries);
        }
    }
    parse_corners_whole(text)
}

/// [`parse_corners`] through one `serde_json::Value` of the whole text.
fn parse_corners_whole(text: &str) -> std::result::Result<Vec<ReadQuad>, String> {
    const SHAPE: &str = "expected {\"quads\": [...]} or an array of quads";
    let value: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
    let entries = match value {
        Value::Array(items) => items,
        Value::Object(mut map) => match map.remove("quads") {
            Some(Value::Array(items)) => items,
            _ => return Err(SHAPE.into()),
        },
        _ => return Err(SHAPE.into()),
    };
    Ok(entries
        .into_iter()
        .enumerate()
        .map(|(index, entry)| read_entry(index, entry))
        .collect())
}

fn read_entry(index: usize, entry: Value) -> ReadQuad {
    let (id, corners, fifth) = match entry {
        Value::Object(mut map) => (
            match map.remove("id") {
                Some(Value::String(s)) => s,
                Some(other) => other.to_string(),
                None => index.to_string(),
            },
            map.remove("corners").unwrap_or(Value::Null),
            map.remove("fifth"),
        ),
        other => (index.to_string(), other, None),
    };
    ReadQuad {
        id,
        corners: four_points(&corners),
        fifth: fifth.as_ref().and_then(point),
    }
}

fn point(value: &Value) -> Option<DVec2> {
    match value.as_array()?.as_slice() {
        [x, y] => Some(DVec2::new(x.as_f64()?, y.as_f64()?)),
        _ => None,
    }
}

fn four_points(value: &Value) -> std::result::Result<[DVec2; 4], String> {
    let items = value
        .as_array()
        .ok_or("`corners` must be an array of four [x, y] points")?;
    if items.len() != 4 {
        return Err(format!("expected 4 corners, got {}", items.len()));
    }
    let mut out = [DVec2::ZERO; 4];
    for (slot, item) in out.iter_mut().zip(items) {
        // JSON has no NaN; null or a non-number stands for a missing coordinate.
        *slot = point(item).ok_or("a corner is not an [x, y] pair of numbers")?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quad by quad, the file reads as the whole-file reading reads it, whatever its shape,
    /// and the answers of a file it cannot read are the whole-file reading's.
    #[test]
    fn quads_read_one_by_one_read_as_the_whole_file_does() {
        for text in [
            "[[[1,2],[3,4],[5,6],[7,8]]]",
            "  [[[1,2],[3,4],[5,6],[7,8]], [[1,2]], {\"id\": 7, \"corners\": [[1,2],[3,4],[5,6],[7,8]], \"fifth\": [0.5, 1e300]}, null, \"x\"]",
            "{\"quads\": [{\"id\": \"a\", \"corners\": [[1,2],[3,4],[5,6],[7.5,8]]}], \"lens\": \"any\"}",
            "{\"quads\": [[[1,2],[3,4],[5,6],[7,8]]], \"quads\": [{\"id\": \"later\"}]}",
            "{\"quads\": 3}",
            "{\"other\": []}",
            "[]",
            "[[[1,2],[3,4],[5,6],[7,8]]] trailing",
            "[[[1,2],[3,4],[5,6],[7,8]],]",
            "[{\"id\": \"\\u00e9\", \"corners\": [[1,2],[3,4],[5,6],[7,8]], \"id\": \"twice\"}]",
            "",
            "7",
        ] {
            assert_eq!(parse_corners(text), parse_corners_whole(text), "{text}");
        }
    }

    #[test]
    fn what_is_written_reads_back_and_bad_quads_fail_alone() {
        let file = CornerFile {
            quads: vec![
                CornerQuad::new("m7", &[DVec2::new(1.0, 2.0); 4]),
                CornerQuad {
                    id: None,
                    corners: [[0.5, 0.25], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]],
                    fifth: Some([1.5, 0.0]),
                    dictionary: None,
                    corrected_bits: None,
                    view: None,
                },
            ],
        };
        let read = parse_corners(&serde_json::to_string(&file).unwrap()).unwrap();
        assert_eq!(read[0].id, "m7");
        assert_eq!(read[0].corners, Ok([DVec2::new(1.0, 2.0); 4]));
        assert_eq!(read[1].id, "1");
        assert_eq!(read[1].fifth, Some(DVec2::new(1.5, 0.0)));
        let mixed = r#"[[[0,0],[1,0],[1,1],[0,1]], {"id": 5, "corners": [[0,0]]}, {"corners": [[0,0],[1,"x"],[1,1],[0,1]]}]"#;
        let read = parse_corners(mixed).unwrap();
        assert!(read[0].corners.is_ok());
        assert_eq!(read[1].id, "5");
        assert!(
            read[1]
                .corners
                .as_ref()
                .unwrap_err()
                .contains("expected 4 corners, got 1")
        );
        assert!(
            read[2]
                .corners
                .as_ref()
                .unwrap_err()
                .contains("not an [x, y] pair")
        );
        assert!(
            parse_corners("{\"quad\": []}")
                .unwrap_err()
                .contains("expected")
        );
    }
}
