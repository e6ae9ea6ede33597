// SPDX-License-Identifier: MIT OR Apache-2.0
//! Batch inputs: expanding files, folders and globs into a deterministic list, and the shard of
//! it this process takes (`--shard I/N`, or from Slurm array jobs and Kubernetes indexed jobs).

use std::path::{Path, PathBuf};

use anyhow::Context;

/// File extensions read as pictures.
const PICTURE_EXTENSIONS: [&str; 6] = ["jpg", "jpeg", "png", "tif", "tiff", "exr"];

fn is_picture(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| PICTURE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// Files, folders (their pictures, not recursive) and glob patterns, expanded, sorted and
/// without repeats. A named file is kept whatever its extension (it is reported if unreadable).
pub(crate) fn expand_inputs(inputs: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for input in inputs {
        let path = Path::new(input);
        if path.is_dir() {
            for entry in std::fs::read_dir(path).with_context(|| format!("reading {input}"))? {
                let file = entry.with_context(|| format!("reading {input}"))?.path();
                if file.is_file() && is_picture(&file) {
                    out.push(file);
                }
            }
        } else if input.contains(['*', '?', '[']) {
            let matches = glob::glob(input).with_context(|| format!("pattern {input}"))?;
            let before = out.len();
            out.extend(matches.filter_map(Result::ok).filter(|p| p.is_file()));
            anyhow::ensure!(out.len() > before, "pattern {input} matches no file");
        } else {
            out.push(path.to_path_buf());
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// Which slice of the input list this process takes: item i goes to shard i mod N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shard {
    pub(crate) index: usize,
    pub(crate) count: usize,
}

impl Shard {
    /// Parses "I/N" (0-based), "slurm" (SLURM_ARRAY_TASK_ID minus SLURM_ARRAY_TASK_MIN, of
    /// SLURM_ARRAY_TASK_COUNT) or "k8s/N" (Kubernetes indexed jobs' JOB_COMPLETION_INDEX, of N).
    pub(crate) fn parse(text: &str) -> anyhow::Result<Shard> {
        let env = |name: &str| -> anyhow::Result<usize> {
            std::env::var(name)
                .with_context(|| format!("--shard {text}: {name} is not set"))?
                .trim()
                .parse()
                .with_context(|| format!("{name} is not a number"))
        };
        let shard = if text == "slurm" {
            let min = std::env::var("SLURM_ARRAY_TASK_MIN")
                .ok()
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or(0);
            Shard {
                index: env("SLURM_ARRAY_TASK_ID")?
                    .checked_sub(min)
                    .context("SLURM_ARRAY_TASK_ID is below SLURM_ARRAY_TASK_MIN")?,
                count: env("SLURM_ARRAY_TASK_COUNT")?,
            }
        } else if let Some(count) = text.strip_prefix("k8s/") {
            Shard {
                index: env("JOB_COMPLETION_INDEX")?,
                count: count
                    .parse()
                    .with_context(|| format!("--shard {text}: N is not a number"))?,
            }
        } else {
            let (i, n) = text
                .split_once('/')
                .with_context(|| format!("--shard {text}: expected I/N, slurm or k8s/N"))?;
            Shard {
                index: i.parse().context("--shard: I is not a number")?,
                count: n.parse().context("--shard: N is not a number")?,
            }
        };
        anyhow::ensure!(
            shard.count > 0 && shard.index < shard.count,
            "--shard {text}: needs 0 <= I < N, got {}/{}",
            shard.index,
            shard.count
        );
        Ok(shard)
    }

    /// This shard's items of `items`, in order.
    pub(crate) fn take<T>(&self, items: Vec<T>) -> Vec<T> {
        items
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % self.count == self.index)
            .map(|(_, t)| t)
            .collect()
    }
}
