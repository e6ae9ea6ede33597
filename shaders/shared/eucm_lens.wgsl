// SPDX-License-Identifier: MIT OR Apache-2.0
// The extended unified camera model: d = sqrt(beta (X^2 + Y^2) + Z^2),
// m = (X, Y)/(alpha d + (1 - alpha) Z), valid where Z > -w d. Inverse (closed form):
// mz = (1 - beta alpha^2 r2)/(alpha sqrt(1 - (2 alpha - 1) beta r2) + 1 - alpha),
// ray = normalize(mx, my, mz), valid where r2 < 1/(beta (2 alpha - 1)) for alpha > 1/2.
//
// Mirror of src/lens/models/eucm.rs; if changing one, also change the other.

#import ucm_lens

fn eucm_project(alpha: f32, beta: f32, d: vec3<f32>) -> LensPixel {
    let rho = sqrt(beta * dot(d.xy, d.xy) + d.z * d.z);
    let den = alpha * rho + (1.0 - alpha) * d.z;
    if !(d.z > -unified_fold(alpha) * rho && den > 0.0) {
        return no_pixel();
    }
    return LensPixel(d.xy / den, true);
}

fn eucm_unproject(alpha: f32, beta: f32, m: vec2<f32>) -> LensRay {
    let r2 = dot(m, m);
    if alpha > 0.5 && r2 >= 1.0 / (beta * (2.0 * alpha - 1.0)) {
        return no_ray();
    }
    let root = sqrt(max(1.0 - (2.0 * alpha - 1.0) * beta * r2, 0.0));
    let mz = (1.0 - beta * alpha * alpha * r2) / (alpha * root + 1.0 - alpha);
    let ray = normalize(vec3<f32>(m, mz));
    let valid = ray.z > -unified_fold(alpha) * sqrt(beta * dot(ray.xy, ray.xy) + ray.z * ray.z);
    return LensRay(select(vec3<f32>(0.0), ray, valid), valid);
}
