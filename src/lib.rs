// SPDX-License-Identifier: MIT OR Apache-2.0
//! visphere: camera geometry on the visual sphere.
//!
//! * [`lens`]: Fober's universal perspective model and perspective vector maps, mapping OpenCV
//!   pixels to unit incidence vectors in the OpenCV camera frame (x right, y down, z forward)
//!   and back.
//! * [`gpu`]: the headless wgpu context and the host side of each WGSL kernel in `shaders/`.
//! * [`cpu`]: the CPU twin of each kernel, the reference the GPU is tested against.
//! * [`io`]: vector maps on disk (EXR, 16-bit PNG) and atomic output.
//! * [`pose`]: marker pose from four corners on the visual sphere (the paper's closed form,
//!   refined).
//! * [`markers`]: marker dictionaries (ArUco, AprilTag) and their detection through any lens, over
//!   the whole sphere.
//! * [`draw`]: overlays drawn through a lens (marker outlines and axes).
//! * [`preview`]: pictures that show a vector map to a person.
//! * [`quad`]: 2-D rectification of a quad and the focal length from a rectangle.
//! * [`view`]: output views (any universal lens, equirectangular) for reprojection.

pub mod compare;
pub mod cpu;
pub mod display;
pub mod draw;
pub mod engine;
pub mod error;
pub mod fast;
pub mod gpu;
pub mod io;
pub mod lens;
pub mod markers;
pub mod memory;
pub mod picture;
pub mod pose;
pub mod preview;
pub mod quad;
pub mod sampling;
pub mod scene;
pub mod shader_export;
pub mod view;

pub use display::Compact;
pub use error::{Error, Result};
