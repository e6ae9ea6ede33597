// SPDX-License-Identifier: MIT OR Apache-2.0
//! Square fiducial markers through any lens: their dictionaries ([`dictionary`]) and their
//! detection on the visual sphere ([`detect`]).

pub mod dictionary;

pub use dictionary::{AprilTagFamily, Dictionary, UnknownDictionary};
pub mod candidate_views;
pub mod candidates;
pub mod detect;
pub mod refine;
pub mod views;

pub use detect::{DetectOptions, MarkerDetection, MarkerDetector, Search};
pub use refine::{GreyPicture, GreyValues};
