// SPDX-License-Identifier: MIT OR Apache-2.0
//! Every on-disk format, typed both ways, and atomic output. A new format gets a module here.
//!
//! | module | files |
//! |---|---|
//! | [`lens_file`] | lens TOML (`--lens`) |
//! | [`view_file`] | view TOML (`--view`): a lens file plus an orientation |
//! | [`corners`] | corner JSON (`pose`, `rectify-quad`, `focal`), schema `schemas/corners.schema.json` |
//! | [`poses`] | pose JSON (`pose` output, `face_marker`), schema `schemas/poses.schema.json` |
//! | [`marker_file`] | markers placed in the room scenes (`render --markers`, TOML) |
//! | [`scene_truth`] | ground-truth sidecars of `visphere render` (JSON) |
//! | [`vector_map`] | perspective vector maps (EXR, 16-bit PNG) |
//! | [`remap_maps`] | lens-to-view maps for other tools (ST map EXR, OpenCV .npy, ffmpeg PGM) |
//! | [`lut`] | LUT textures for engines (forward and inverse, EXR f32/f16, 16-bit PNG) |
//! | [`picture`], [`jpeg`], `tiff` | pictures at their own depth (`tiff`: TIFFs the `image` crate refuses) |
//! | [`exr`] | what every EXR file shares: encodings, the RGBA reader, exr's threads |
//! | [`atomic`] | the one way every output is written |
//! | `bounded` | whole files read with a bound on their size, pipes and devices too |

pub mod atomic;
pub(crate) mod bounded;
pub mod calibration;
pub mod corners;
pub mod exr;
pub mod jpeg;
pub mod lens_file;
pub mod lut;
pub mod marker_file;
pub mod picture;
pub mod poses;
pub mod remap_maps;
pub mod scene_truth;
pub(crate) mod tiff;
pub mod vector_map;
pub mod view_file;
