// SPDX-License-Identifier: MIT OR Apache-2.0
// Fober's universal perspective model (paper convention: k = +1 rectilinear), pixel -> direction.
//
// Mirror of src/lens/universal.rs (the f64 oracle); if changing one, also change the other.
// Frames: OpenCV pixels (centre of the top-left pixel is (0, 0)), OpenCV camera (x right,
// y down, z forward). Radii and focal length in pixels.
//
//   k > 0: theta = atan(k r / f) / k
//   k = 0: theta = r / f
//   k < 0: theta = asin(|k| r / f) / |k|     (invalid where |k| r / f > 1)
//   v = (sin(theta) d / r, cos(theta)), d = pixel - c, r = |d|; v = (0, 0, 1) at r = 0.
// atan and asin come from precise_math (WGSL's built-ins are too loose for 1e-6 rad).

#import precise_math

// This struct must be kept in sync with `UniversalLensGpu` in src/gpu/uniforms.rs.
struct UniversalLens {
    k: f32,
    focal_px: f32,
    cx: f32,
    cy: f32,
    // Domain bound min(pi / (2 |k|), pi); inclusive != 0 when theta_max itself is valid.
    theta_max: f32,
    theta_max_inclusive: u32,
    width: u32,
    height: u32,
}

struct LensAngle {
    theta: f32,
    valid: bool,
}

struct LensRay {
    direction: vec3<f32>,
    valid: bool,
}

fn universal_admits_theta(lens: UniversalLens, theta: f32) -> bool {
    if theta < 0.0 {
        return false;
    }
    if lens.theta_max_inclusive != 0u {
        return theta <= lens.theta_max;
    }
    return theta < lens.theta_max;
}

fn universal_theta_of_radius(lens: UniversalLens, radius_px: f32) -> LensAngle {
    let r = radius_px / lens.focal_px;
    var theta = r;
    if lens.k > 0.0 {
        theta = precise_atan(lens.k * r) / lens.k;
    } else if lens.k < 0.0 {
        let s = -lens.k * r;
        if s > 1.0 {
            return LensAngle(0.0, false);
        }
        theta = precise_asin(s) / -lens.k;
    }
    return LensAngle(theta, universal_admits_theta(lens, theta));
}

fn universal_pixel_to_direction(lens: UniversalLens, pixel: vec2<f32>) -> LensRay {
    let offset = pixel - vec2<f32>(lens.cx, lens.cy);
    let radius = length(offset);
    let angle = universal_theta_of_radius(lens, radius);
    if !angle.valid {
        return LensRay(vec3<f32>(0.0), false);
    }
    if radius == 0.0 {
        return LensRay(vec3<f32>(0.0, 0.0, 1.0), true);
    }
    let lateral = offset * (sin(angle.theta) / radius);
    return LensRay(vec3<f32>(lateral, cos(angle.theta)), true);
}
