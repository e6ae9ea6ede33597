// SPDX-License-Identifier: MIT OR Apache-2.0
//! The parsed calibration file as one tree (JSON and YAML alike), read through [`Node`], whose
//! every error names the file and the key's path (`cam1.intrinsics`).

use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result};

/// A value in a calibration file, with where it is.
#[derive(Clone, Copy)]
pub(crate) struct Node<'a> {
    pub(crate) value: &'a Value,
    key: &'a str,
    parent: Option<&'a Node<'a>>,
    file: &'a Path,
}

impl<'a> Node<'a> {
    /// The root of `file`'s tree.
    pub(crate) fn root(value: &'a Value, file: &'a Path) -> Node<'a> {
        Node {
            value,
            key: "",
            parent: None,
            file,
        }
    }

    /// `a.b.c` from the root to this node.
    pub(crate) fn path(&self) -> String {
        let mut keys = vec![self.key];
        let mut at = self.parent;
        while let Some(node) = at {
            keys.push(node.key);
            at = node.parent;
        }
        keys.retain(|k| !k.is_empty());
        keys.reverse();
        keys.join(".")
    }

    /// An error naming the file and this key.
    pub(crate) fn error(&self, reason: impl std::fmt::Display) -> Error {
        let path = self.path();
        if path.is_empty() {
            Error::format(self.file, reason.to_string())
        } else {
            Error::format(self.file, format!("key `{path}`: {reason}"))
        }
    }

    /// Child `key`, if this is a mapping that has it (and it is not null).
    pub(crate) fn get(&'a self, key: &'a str) -> Option<Node<'a>> {
        self.value
            .get(key)
            .filter(|v| !v.is_null())
            .map(|value| Node {
                value,
                key,
                parent: Some(self),
                file: self.file,
            })
    }

    /// The first of `keys` present.
    pub(crate) fn get_any(&'a self, keys: &[&'a str]) -> Option<Node<'a>> {
        keys.iter().find_map(|k| self.get(k))
    }

    /// Child `key`, or an error naming it as missing.
    pub(crate) fn need(&'a self, key: &'a str) -> Result<Node<'a>> {
        self.get(key).ok_or_else(|| {
            let path = self.path();
            let full = if path.is_empty() {
                key.to_string()
            } else {
                format!("{path}.{key}")
            };
            Error::format(self.file, format!("key `{full}` is missing"))
        })
    }

    /// The first of `keys`, or an error listing them.
    pub(crate) fn need_any(&'a self, keys: &[&'a str]) -> Result<Node<'a>> {
        self.get_any(keys).ok_or_else(|| {
            let at = self.path();
            let names: Vec<String> = keys
                .iter()
                .map(|k| {
                    if at.is_empty() {
                        format!("`{k}`")
                    } else {
                        format!("`{at}.{k}`")
                    }
                })
                .collect();
            Error::format(
                self.file,
                format!("none of the keys {} is present", names.join(", ")),
            )
        })
    }

    /// Element `index` of an array.
    pub(crate) fn index(&'a self, index: usize, name: &'a str) -> Option<Node<'a>> {
        self.value.get(index).map(|value| Node {
            value,
            key: name,
            parent: Some(self),
            file: self.file,
        })
    }

    /// A finite number.
    pub(crate) fn f64(&self) -> Result<f64> {
        self.value
            .as_f64()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.error(format!("`{}` is not a finite number", short(self.value))))
    }

    /// A whole number of pixels, at least 1.
    pub(crate) fn pixels(&self) -> Result<u32> {
        self.value
            .as_u64()
            .or_else(|| {
                self.value
                    .as_f64()
                    .filter(|v| v.fract() == 0.0 && *v >= 0.0)
                    .map(|v| v as u64)
            })
            .and_then(|v| u32::try_from(v).ok())
            .filter(|v| *v > 0)
            .ok_or_else(|| self.error(format!("`{}` is not a size in pixels", short(self.value))))
    }

    /// A string.
    pub(crate) fn str(&self) -> Result<&'a str> {
        self.value
            .as_str()
            .ok_or_else(|| self.error(format!("`{}` is not a string", short(self.value))))
    }

    /// A list of numbers: a flat array, nested arrays (rows), or a matrix mapping
    /// (`{rows, cols, data}`, as OpenCV's `!!opencv-matrix` and ROS write).
    pub(crate) fn numbers(&self) -> Result<Vec<f64>> {
        let flat: Vec<&Value> = match self.value {
            Value::Array(items) => {
                let mut out = Vec::new();
                for item in items {
                    match item {
                        Value::Array(row) => out.extend(row.iter()),
                        other => out.push(other),
                    }
                }
                out
            }
            Value::Object(_) => {
                let data = self.need("data")?;
                return data.numbers().and_then(|numbers| {
                    if let (Some(rows), Some(cols)) = (self.get("rows"), self.get("cols")) {
                        let (rows, cols) = (rows.pixels()?, cols.pixels()?);
                        if (rows as usize) * (cols as usize) != numbers.len() {
                            return Err(self.error(format!(
                                "{rows}x{cols} but {} numbers in `data`",
                                numbers.len()
                            )));
                        }
                    }
                    Ok(numbers)
                });
            }
            Value::Number(_) => vec![self.value],
            other => return Err(self.error(format!("`{}` is not a list of numbers", short(other)))),
        };
        flat.iter()
            .map(|v| {
                v.as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| self.error(format!("`{}` is not a finite number", short(v))))
            })
            .collect()
    }

    /// Exactly `count` numbers (or one of `counts`).
    pub(crate) fn numbers_of(&self, counts: &[usize]) -> Result<Vec<f64>> {
        let numbers = self.numbers()?;
        if counts.contains(&numbers.len()) {
            Ok(numbers)
        } else {
            let list: Vec<String> = counts.iter().map(ToString::to_string).collect();
            Err(self.error(format!(
                "{} numbers, expected {}",
                numbers.len(),
                list.join(" or ")
            )))
        }
    }
}

/// A value shortened for a message.
fn short(value: &Value) -> String {
    let text = value.to_string();
    if text.chars().count() > 40 {
        format!("{}…", text.chars().take(40).collect::<String>())
    } else {
        text
    }
}

/// YAML as the same tree JSON gives: a leading `%YAML` directive is dropped (OpenCV ≤ 4's
/// FileStorage writes `%YAML:1.0`, which is not valid YAML; OpenCV 5 writes `%YAML 1.2`), and
/// tags (`!!opencv-matrix`) are ignored.
pub(crate) fn yaml_tree(path: &Path, text: &str) -> Result<Value> {
    let body = if text.starts_with("%YAML") {
        text.split_once('\n').map_or("", |(_, rest)| rest)
    } else {
        text
    };
    let yaml: serde_yaml::Value = serde_yaml::from_str(body).map_err(|e| {
        Error::format(
            path,
            format!("not YAML: {}", e.to_string().replace('\n', " ")),
        )
    })?;
    Ok(to_json(yaml))
}

fn to_json(value: serde_yaml::Value) -> Value {
    match value {
        serde_yaml::Value::Null => Value::Null,
        serde_yaml::Value::Bool(b) => Value::Bool(b),
        serde_yaml::Value::Number(n) => n
            .as_i64()
            .map(Value::from)
            .or_else(|| n.as_u64().map(Value::from))
            .or_else(|| {
                n.as_f64()
                    .and_then(serde_json::Number::from_f64)
                    .map(Value::Number)
            })
            .unwrap_or(Value::Null),
        serde_yaml::Value::String(s) => Value::String(s),
        serde_yaml::Value::Sequence(items) => {
            Value::Array(items.into_iter().map(to_json).collect())
        }
        serde_yaml::Value::Mapping(map) => Value::Object(
            map.into_iter()
                .map(|(k, v)| {
                    let key = match k {
                        serde_yaml::Value::String(s) => s,
                        other => serde_yaml::to_string(&other)
                            .unwrap_or_default()
                            .trim()
                            .to_string(),
                    };
                    (key, to_json(v))
                })
                .collect(),
        ),
        serde_yaml::Value::Tagged(tagged) => to_json(tagged.value),
    }
}
