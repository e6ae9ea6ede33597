// SPDX-License-Identifier: MIT OR Apache-2.0
//! Batch inputs: expanding files, folders and globs into a deterministic list, and the shard of
//! it this process takes (`--shard I/N`, or from Slurm array jobs and Kubernetes indexed jobs).

use std::collections::hash_map::Entry;
use std::collections::{HashMap, HashSet};
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

use anyhow::Context;

/// File extensions read as pictures.
const PICTURE_EXTENSIONS: [&str; 6] = ["jpg", "jpeg", "png", "tif", "tiff", "exr"];

fn is_picture(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| PICTURE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The notices of a batch's pictures that carry an EXIF orientation
/// ([`visphere::io::picture::orientation_notice`]): each picture's header is read as the batch
/// reaches it (a phone's pictures differ, so the first is no sample of the rest; a header read
/// is a fraction of a decode); the notice is printed for the first picture of each
/// orientation, and [`OrientationNotices::finish`] counts them all.
#[derive(Default)]
pub(crate) struct OrientationNotices {
    /// The orientations noticed, and how many pictures carried one.
    seen: std::sync::Mutex<(HashSet<u8>, usize)>,
}

impl OrientationNotices {
    /// Reads the EXIF orientation of the picture at `path`; prints its notice where it is the
    /// batch's first picture of that orientation.
    pub(crate) fn check(&self, path: &Path) {
        let Some(orientation) = visphere::io::picture::exif_orientation(path) else {
            return;
        };
        let mut seen = self
            .seen
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        seen.1 += 1;
        if seen.0.insert(orientation) {
            errln!(
                "visphere: notice: {}",
                visphere::io::picture::orientation_notice_for(path, orientation)
            );
        }
    }

    /// Where more than one of the batch's `total` pictures carried an orientation, how many.
    pub(crate) fn finish(&self, total: usize) {
        let seen = self
            .seen
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if seen.1 > 1 {
            errln!(
                "visphere: notice: {} of {} carry an EXIF orientation other than 1 (the first of \
                 each orientation is named above)",
                seen.1,
                super::counted(total, "picture")
            );
        }
    }
}

/// The most failed quads listed on stderr, one a line; the rest are counted (each quad's status
/// is in the output: a corner file of a million bad quads printed a million lines).
pub(crate) const LISTED_FAILURES: usize = 20;

/// Prints the first [`LISTED_FAILURES`] of `count` `failures` on stderr, one a line, and how
/// many more there are.
pub(crate) fn list_failures(count: usize, failures: impl Iterator<Item = String>) {
    for line in failures.take(LISTED_FAILURES) {
        errln!("  {line}");
    }
    if count > LISTED_FAILURES {
        errln!(
            "  ... and {} more (each quad's status is in the output)",
            count - LISTED_FAILURES
        );
    }
}

/// Files, folders (their pictures, not recursive) and glob patterns, expanded, sorted and
/// without repeats; a folder with no picture, or a pattern that matches no file, is an error
/// (a mistyped name, not an empty batch). A named file is kept whatever its extension (it is
/// reported if unreadable); a name that exists is taken as it is, glob characters and all
/// (`shot [1].png`); names need not be UTF-8 (a glob pattern must be).
pub(crate) fn expand_inputs(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for path in inputs {
        let shown = path.display();
        if path.is_dir() {
            let before = out.len();
            for entry in std::fs::read_dir(path).with_context(|| format!("reading {shown}"))? {
                let file = entry.with_context(|| format!("reading {shown}"))?.path();
                if file.is_file() && is_picture(&file) {
                    out.push(file);
                }
            }
            anyhow::ensure!(
                out.len() > before,
                "folder {shown} holds no pictures (.{})",
                PICTURE_EXTENSIONS.join(", .")
            );
        } else if let Some(pattern) = path
            .to_str()
            .filter(|p| p.contains(['*', '?', '[']) && !path.exists())
        {
            let matches = glob::glob(pattern).with_context(|| format!("pattern {pattern}"))?;
            let before = out.len();
            out.extend(matches.filter_map(Result::ok).filter(|p| p.is_file()));
            anyhow::ensure!(out.len() > before, "pattern {pattern} matches no file");
        } else {
            out.push(path.clone());
        }
    }
    out.sort();
    // One file named twice (`x.png ./x.png`, a folder and a file in it, a link to it) is one
    // input, kept under its first name in sorted order: it was two, and the second was reported
    // as another input of the same output name.
    let mut seen = HashSet::new();
    out.retain(|path| seen.insert(path.canonicalize().unwrap_or_else(|_| path.clone())));
    Ok(out)
}

/// The output in `dir` of each of `inputs`: its file stem (its bytes as they are, UTF-8 or not)
/// followed by `suffix_of(input)` (as ".png" or ".corners.json"). Two inputs of one stem
/// (`a/x.png` and `b/x.png`, or `x.png` and `x.jpg`) would write one file, the second replacing
/// the first under `--overwrite`: every input after the first of an output gets the reason
/// instead, so the batch reports it and goes on. Made from the whole list, before it is
/// sharded, so every shard gives the same answer.
pub(crate) fn outputs_in(
    dir: &Path,
    inputs: &[PathBuf],
    suffix_of: impl Fn(&Path) -> String,
) -> Vec<Result<PathBuf, String>> {
    let mut first_of: HashMap<PathBuf, &Path> = HashMap::new();
    inputs
        .iter()
        .map(|input| {
            let mut name = input
                .file_stem()
                .map_or_else(|| OsString::from("picture"), OsStr::to_os_string);
            name.push(suffix_of(input));
            let output = dir.join(name);
            match first_of.entry(output.clone()) {
                Entry::Occupied(first) => Err(format!(
                    "its output {} is also {}'s (inputs of one name in different folders or \
                     formats: write them to different folders)",
                    output.display(),
                    first.get().display()
                )),
                Entry::Vacant(slot) => {
                    slot.insert(input);
                    Ok(output)
                }
            }
        })
        .collect()
}

/// Where each of `inputs` writes: into the folder `output` when there are `several` pictures
/// ([`outputs_in`], each stem followed by `suffix`), else to `output` itself (a file, or stdout
/// where there is none). `what` names the files for the error where several have no folder.
pub(crate) fn outputs_of(
    output: Option<&Path>,
    several: bool,
    inputs: &[PathBuf],
    suffix: &str,
    what: &str,
) -> anyhow::Result<Vec<Result<Option<PathBuf>, String>>> {
    match (output, several) {
        // `-o poses.json` for several pictures made a folder named `poses.json`.
        (Some(dir), true)
            if !dir.is_dir()
                && dir
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("json")) =>
        {
            anyhow::bail!(
                "{}: several pictures write one file each into a folder; name a folder for their \
                 {what}, not a .json file",
                dir.display()
            )
        }
        (Some(dir), true) => Ok(outputs_in(dir, inputs, |_| suffix.to_string())
            .into_iter()
            .map(|output| output.map(Some))
            .collect()),
        (None, true) => anyhow::bail!("several pictures: give -o a folder for their {what}"),
        (output, false) => Ok(vec![Ok(output.map(Path::to_path_buf)); inputs.len()]),
    }
}

/// The flags of a batch command's outputs: `--overwrite`, `--skip-existing` and `--shard`.
#[derive(clap::Args, Debug)]
pub(crate) struct BatchOutputs {
    /// Replace existing outputs.
    #[arg(long)]
    pub(crate) overwrite: bool,
    /// Leave existing outputs alone and count them as done (to resume an interrupted run).
    #[arg(long, conflicts_with = "overwrite")]
    pub(crate) skip_existing: bool,
    /// Process only a slice of the inputs: I/N (0-based), "slurm", or "k8s/N".
    #[arg(long)]
    pub(crate) shard: Option<String>,
}

impl BatchOutputs {
    /// This process's slice of `planned` (all of it without `--shard`).
    pub(crate) fn take_shard<T>(&self, planned: Vec<T>) -> anyhow::Result<Vec<T>> {
        match &self.shard {
            Some(shard) => Ok(Shard::parse(shard)?.take(planned)),
            None => Ok(planned),
        }
    }

    /// Whether `error`, writing an output, says another process wrote it meanwhile
    /// ([`written_meanwhile`]).
    pub(crate) fn written_meanwhile(&self, error: &anyhow::Error) -> bool {
        written_meanwhile(error, self.skip_existing)
    }
}

/// Whether `error`, writing an output under `--skip-existing` (`skip_existing`), says another
/// process wrote that output while this one worked on it (a worker beside it on the same list):
/// the output then counts as skipped, as it would have been a moment later, not as failed.
fn written_meanwhile(error: &anyhow::Error, skip_existing: bool) -> bool {
    skip_existing
        && matches!(
            error.downcast_ref::<visphere::Error>(),
            Some(visphere::Error::OutputAppeared { .. })
        )
}

/// Which slice of the input list this process takes: item i goes to shard i mod N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shard {
    pub(crate) index: usize,
    pub(crate) count: usize,
}

/// The shard of a Slurm array task: task `id` of an array of `count` tasks from `min` in steps
/// of `step` (`sbatch --array=MIN-MAX:STEP`, whose tasks are MIN, MIN + STEP, …) is shard
/// (id − min)/step. An id off the steps (an array given as a list, `--array=1,4,9`) has no
/// place among them: an error, where reading it as id − min made shards past the count and
/// left others to no task.
fn slurm_shard(id: usize, min: usize, step: usize, count: usize) -> anyhow::Result<Shard> {
    let offset = id
        .checked_sub(min)
        .context("SLURM_ARRAY_TASK_ID is below SLURM_ARRAY_TASK_MIN")?;
    anyhow::ensure!(
        step > 0 && offset % step == 0,
        "--shard slurm: task {id} is not on the array's steps ({min}, {min} + {step}, ...); \
         give the array as a range (--array=0-{}), or use --shard I/N",
        count.saturating_sub(1)
    );
    Ok(Shard {
        index: offset / step,
        count,
    })
}

impl Shard {
    /// Parses "I/N" (0-based), "slurm" (SLURM_ARRAY_TASK_ID's place among the array's tasks,
    /// [`slurm_shard`], of SLURM_ARRAY_TASK_COUNT) or "k8s/N" (Kubernetes indexed jobs'
    /// JOB_COMPLETION_INDEX, of N).
    pub(crate) fn parse(text: &str) -> anyhow::Result<Shard> {
        let env = |name: &str| -> anyhow::Result<usize> {
            let value = std::env::var(name)
                .with_context(|| format!("--shard {text}: {name} is not set"))?;
            value
                .trim()
                .parse()
                .with_context(|| format!("--shard {text}: {name}={value:?} is not a number"))
        };
        let shard = if text == "slurm" {
            let optional = |name: &str| {
                std::env::var(name)
                    .ok()
                    .and_then(|v| v.trim().parse::<usize>().ok())
            };
            slurm_shard(
                env("SLURM_ARRAY_TASK_ID")?,
                optional("SLURM_ARRAY_TASK_MIN").unwrap_or(0),
                optional("SLURM_ARRAY_TASK_STEP").unwrap_or(1),
                env("SLURM_ARRAY_TASK_COUNT")?,
            )?
        } else if let Some(count) = text.strip_prefix("k8s/") {
            Shard {
                index: env("JOB_COMPLETION_INDEX")?,
                count: count
                    .parse()
                    .with_context(|| format!("--shard {text}: N is not a number"))?,
            }
        } else {
            let expected = || format!("--shard {text}: expected I/N, slurm or k8s/N");
            let (i, n) = text.split_once('/').with_context(expected)?;
            Shard {
                index: i.parse().with_context(expected)?,
                count: n.parse().with_context(expected)?,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every task of a Slurm array, from 0 or 1, in steps of 1 or 3, gets its own shard and
    /// together they are all the shards; a task off the steps is refused.
    #[test]
    fn slurm_array_tasks_cover_every_shard_once() {
        for (min, step, count) in [(0, 1, 4), (1, 1, 10), (0, 3, 5), (2, 4, 3)] {
            let mut indices: Vec<usize> = (0..count)
                .map(|k| slurm_shard(min + k * step, min, step, count).unwrap())
                .map(|shard| {
                    assert_eq!(shard.count, count);
                    shard.index
                })
                .collect();
            indices.sort_unstable();
            assert_eq!(
                indices,
                (0..count).collect::<Vec<_>>(),
                "{min} {step} {count}"
            );
        }
        let off = slurm_shard(4, 0, 3, 5).unwrap_err().to_string();
        assert!(off.contains("task 4 is not on the array's steps"), "{off}");
        assert!(slurm_shard(0, 1, 1, 3).is_err());
    }
}
