// SPDX-License-Identifier: MIT OR Apache-2.0
//! Corner files, shared by `pose`, `rectify-quad` and `focal`.
//!
//! `{"quads": [{"id": "m7", "corners": [[x, y], ...], "fifth": [x, y]}]}` in OpenCV pixel
//! coordinates, with `id` and `fifth` optional, or a bare array of 4-point arrays. A quad that is
//! not four points gets an error of its own; the others are still read.

use std::path::Path;

use anyhow::Context;
use glam::DVec2;
use serde_json::Value;

/// One quad as read from the corner file.
pub(crate) struct InputQuad {
    pub(crate) id: String,
    pub(crate) corners: Result<[DVec2; 4], String>,
    pub(crate) fifth: Option<DVec2>,
}

/// Reads a corner file; a quad that is not four points gets an error of its own.
pub(crate) fn read_quads(path: &Path) -> anyhow::Result<Vec<InputQuad>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let value: Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", path.display()))?;
    let entries = match &value {
        Value::Array(items) => items.clone(),
        Value::Object(map) => match map.get("quads") {
            Some(Value::Array(items)) => items.clone(),
            _ => anyhow::bail!(
                "{}: expected {{\"quads\": [...]}} or an array of quads",
                path.display()
            ),
        },
        _ => anyhow::bail!(
            "{}: expected {{\"quads\": [...]}} or an array of quads",
            path.display()
        ),
    };
    Ok(entries
        .iter()
        .enumerate()
        .map(|(index, entry)| {
            let (id, corners, fifth) = match entry {
                Value::Object(map) => (
                    match map.get("id") {
                        Some(Value::String(s)) => s.clone(),
                        Some(other) => other.to_string(),
                        None => index.to_string(),
                    },
                    map.get("corners").cloned().unwrap_or(Value::Null),
                    map.get("fifth").cloned(),
                ),
                other => (index.to_string(), other.clone(), None),
            };
            let fifth = fifth.and_then(|v| point(&v));
            InputQuad {
                id,
                corners: four_points(&corners),
                fifth,
            }
        })
        .collect())
}

fn point(value: &Value) -> Option<DVec2> {
    match value.as_array()?.as_slice() {
        [x, y] => Some(DVec2::new(x.as_f64()?, y.as_f64()?)),
        _ => None,
    }
}

fn four_points(value: &Value) -> Result<[DVec2; 4], String> {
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
