// SPDX-License-Identifier: MIT OR Apache-2.0
// The double sphere model: d1 = |P|, d2 = |(X, Y, xi d1 + Z)|,
// m = (X, Y)/(alpha d2 + (1 - alpha)(xi d1 + Z)), valid where Z > -w2 d1 and the inverse gives
// the ray back (the set is not one to one for extreme parameters). Inverse (closed
// form), valid where r2 <= 1/(2 alpha - 1) for alpha > 1/2:
// mz = (1 - alpha^2 r2)/(alpha sqrt(1 - (2 alpha - 1) r2) + 1 - alpha),
// ray = ((mz xi + sqrt(mz^2 + (1 - xi^2) r2))/(mz^2 + r2)) (mx, my, mz) - (0, 0, xi).
//
// Mirror of src/lens/models/double_sphere.rs; if changing one, also change the other.

#import ucm_lens

fn double_sphere_w2(xi: f32, alpha: f32) -> f32 {
    let w1 = unified_fold(alpha);
    return (w1 + xi) / sqrt(2.0 * w1 * xi + xi * xi + 1.0);
}

fn double_sphere_project(xi: f32, alpha: f32, d: vec3<f32>) -> LensPixel {
    let d1 = length(d);
    let shifted = xi * d1 + d.z;
    let d2 = sqrt(dot(d.xy, d.xy) + shifted * shifted);
    let den = alpha * d2 + (1.0 - alpha) * shifted;
    if !(d.z > -double_sphere_w2(xi, alpha) * d1 && den > 0.0) {
        return no_pixel();
    }
    let m = d.xy / den;
    // Only the ray the inverse gives back (the valid set is not one to one for extreme
    // parameters); 1e-4 rad allows for f32.
    let back = double_sphere_unproject(xi, alpha, m);
    if !back.valid || length(cross(back.direction, d / d1)) > 1.0e-4 || dot(back.direction, d) <= 0.0 {
        return no_pixel();
    }
    return LensPixel(m, true);
}

fn double_sphere_unproject(xi: f32, alpha: f32, m: vec2<f32>) -> LensRay {
    let r2 = dot(m, m);
    if alpha > 0.5 && r2 > 1.0 / (2.0 * alpha - 1.0) {
        return no_ray();
    }
    let mz = (1.0 - alpha * alpha * r2) / (alpha * sqrt(max(1.0 - (2.0 * alpha - 1.0) * r2, 0.0)) + 1.0 - alpha);
    let disc = mz * mz + (1.0 - xi * xi) * r2;
    if disc < 0.0 {
        return no_ray();
    }
    let scale = (mz * xi + sqrt(disc)) / (mz * mz + r2);
    let ray = normalize(vec3<f32>(m, mz) * scale - vec3<f32>(0.0, 0.0, xi));
    let valid = ray.z > -double_sphere_w2(xi, alpha);
    return LensRay(select(vec3<f32>(0.0), ray, valid), valid);
}
