// SPDX-License-Identifier: MIT OR Apache-2.0
// Mei's unified model: s = P/|P|, (x, y) = (sx, sy)/(sz + xi), then Brown-Conrady (k1 k2 p1 p2).
// Valid where sz + xi > 0 and, for xi > 1, 1 + xi sz > 0. Inverse: undistort, then lift,
// s = ((xi + sqrt(1 + (1 - xi^2) r2)) / (1 + r2)) (x, y, 1) - (0, 0, xi).
//
// Mirror of src/lens/models/mei.rs; if changing one, also change the other.

#import brown_conrady

fn mei_admits(xi: f32, s: vec3<f32>) -> bool {
    return s.z + xi > 0.0 && (xi <= 1.0 || 1.0 + xi * s.z > 0.0);
}

fn mei_project(xi: f32, bc: BrownConrady, d: vec3<f32>) -> LensPixel {
    let s = normalize(d);
    if !mei_admits(xi, s) {
        return no_pixel();
    }
    return brown_conrady_forward(bc, s.xy / (s.z + xi));
}

fn mei_unproject(xi: f32, bc: BrownConrady, m: vec2<f32>) -> LensRay {
    let p = brown_conrady_inverse(bc, m);
    if !p.valid {
        return no_ray();
    }
    let r2 = dot(p.pixel, p.pixel);
    let disc = 1.0 + (1.0 - xi * xi) * r2;
    if disc < 0.0 {
        return no_ray();
    }
    let factor = (xi + sqrt(disc)) / (1.0 + r2);
    let s = normalize(vec3<f32>(factor * p.pixel, factor - xi));
    if !mei_admits(xi, s) {
        return no_ray();
    }
    return LensRay(s, true);
}
