// SPDX-License-Identifier: MIT OR Apache-2.0
// Inverse trigonometry accurate to f32 rounding on any conforming device.
//
// WGSL allows atan 4096 ULP and asin/acos about 7e-5 absolute (toolchain-notes §14); lavapipe's
// atan is off by about 3e-6 rad and its asin by up to 4e-4 rad near 1. sin and cos are far
// better, so each result here takes the built-in atan2 as a start and applies one Newton step
// on the angle phi of the point (x, y):
//   phi' = phi - (sin(phi) x - cos(phi) y) / (cos(phi) x + sin(phi) y)
// The numerator is |p| sin(phi - phi*), the denominator |p| cos(phi - phi*), so the step is
// tan(error) and stays well conditioned for every direction, including asin near 1.
// The CPU twins use f64 libm, which needs no refinement.

fn precise_atan2(y: f32, x: f32) -> f32 {
    let phi = atan2(y, x);
    let s = sin(phi);
    let c = cos(phi);
    return phi - (s * x - c * y) / (c * x + s * y);
}

fn precise_atan(t: f32) -> f32 {
    return precise_atan2(t, 1.0);
}

// asin(s) for s in [0, 1], as atan2(s, sqrt((1 - s)(1 + s))): the factored form keeps the
// cosine accurate near s = 1.
fn precise_asin(s: f32) -> f32 {
    return precise_atan2(s, sqrt((1.0 - s) * (1.0 + s)));
}
