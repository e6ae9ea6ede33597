// SPDX-License-Identifier: MIT OR Apache-2.0
// The FOV model: r_d = atan2(2 tan(w/2) rho, Z)/w, m = r_d (X, Y)/rho; every ray but the back
// pole. Inverse, valid where r_d w < pi: ray = normalize(m sin(r_d w)/(2 tan(w/2) r_d), cos(r_d w)).
//
// Mirror of src/lens/models/fov.rs; if changing one, also change the other.

#import precise_math
#import lens_types

fn fov_project(w: f32, d: vec3<f32>) -> LensPixel {
    let rho = length(d.xy);
    if rho == 0.0 {
        return LensPixel(vec2<f32>(0.0), d.z > 0.0);
    }
    let r_d = precise_atan2(2.0 * tan(0.5 * w) * rho, d.z) / w;
    return LensPixel(d.xy * (r_d / rho), true);
}

fn fov_unproject(w: f32, m: vec2<f32>) -> LensRay {
    let r_d = length(m);
    if r_d * w >= 3.14159265 {
        return no_ray();
    }
    if r_d == 0.0 {
        return LensRay(vec3<f32>(0.0, 0.0, 1.0), true);
    }
    let lateral = m * (sin(r_d * w) / (r_d * 2.0 * tan(0.5 * w)));
    return LensRay(normalize(vec3<f32>(lateral, cos(r_d * w))), true);
}
