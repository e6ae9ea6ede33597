// SPDX-License-Identifier: MIT OR Apache-2.0
//! Shared test helpers: the process's one GPU context, and its skip/require policy.
#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::sync::OnceLock;

use visphere::gpu::GpuContext;

/// The process's GPU context, or `None` (with a printed notice) where no adapter exists.
/// With `VISPHERE_REQUIRE_GPU=1` (as in CI) a missing adapter fails the test instead.
pub(crate) fn gpu() -> Option<&'static GpuContext> {
    static CONTEXT: OnceLock<Option<GpuContext>> = OnceLock::new();
    let context = CONTEXT.get_or_init(|| match GpuContext::new() {
        Ok(context) => Some(context),
        Err(error) => {
            if std::env::var("VISPHERE_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("VISPHERE_REQUIRE_GPU=1 but no GPU: {error}");
            }
            eprintln!("notice: skipping GPU test: {error}");
            None
        }
    });
    context.as_ref()
}

/// Angle in radians between two directions, accurate at small angles.
pub(crate) fn angle_between(a: glam::DVec3, b: glam::DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}
