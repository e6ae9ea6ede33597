// SPDX-License-Identifier: MIT OR Apache-2.0
// The unified camera model, Basalt's form: m = (X, Y)/(alpha |P| + (1 - alpha) Z), valid where
// Z > -w |P| (w = alpha/(1 - alpha) for alpha <= 1/2, else (1 - alpha)/alpha). Inverse: Mei's
// lift with xi = alpha/(1 - alpha) of (1 - alpha) m, valid where r2 < 1/(2 alpha - 1).
//
// Mirror of src/lens/models/ucm.rs; if changing one, also change the other.

#import lens_types

fn unified_fold(alpha: f32) -> f32 {
    if alpha > 0.5 {
        return (1.0 - alpha) / alpha;
    }
    return alpha / (1.0 - alpha);
}

fn ucm_project(alpha: f32, d: vec3<f32>) -> LensPixel {
    let norm = length(d);
    let den = alpha * norm + (1.0 - alpha) * d.z;
    if !(d.z > -unified_fold(alpha) * norm && den > 0.0) {
        return no_pixel();
    }
    return LensPixel(d.xy / den, true);
}

fn ucm_unproject(alpha: f32, m: vec2<f32>) -> LensRay {
    let xi = alpha / (1.0 - alpha);
    let p = m * (1.0 - alpha);
    let r2 = dot(p, p);
    if alpha > 0.5 && r2 >= 1.0 / (2.0 * alpha - 1.0) {
        return no_ray();
    }
    let disc = 1.0 + (1.0 - xi * xi) * r2;
    if disc < 0.0 {
        return no_ray();
    }
    let factor = (xi + sqrt(disc)) / (1.0 + r2);
    return LensRay(normalize(vec3<f32>(factor * p, factor - xi)), true);
}
