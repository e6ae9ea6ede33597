// SPDX-License-Identifier: MIT OR Apache-2.0
// Kannala-Brandt: theta = atan2(rho, Z), theta_d = theta (1 + k1 t2 + k2 t4 + k3 t6 + k4 t8),
// m = theta_d (X, Y) / rho; valid for theta <= theta_max (the polynomial's turning point, found
// on the host). Inverse: safeguarded Newton for theta on [0, theta_max].
//
// Mirror of src/lens/models/kb4.rs; if changing one, also change the other.

#import precise_math
#import lens_types

fn kb4_distorted_angle(k: vec4<f32>, theta: f32) -> f32 {
    let t2 = theta * theta;
    return theta * (1.0 + t2 * (k.x + t2 * (k.y + t2 * (k.z + t2 * k.w))));
}

fn kb4_slope(k: vec4<f32>, theta: f32) -> f32 {
    let t2 = theta * theta;
    return 1.0 + t2 * (3.0 * k.x + t2 * (5.0 * k.y + t2 * (7.0 * k.z + t2 * 9.0 * k.w)));
}

fn kb4_project(k: vec4<f32>, theta_max: f32, d: vec3<f32>) -> LensPixel {
    let rho = length(d.xy);
    if rho == 0.0 {
        return LensPixel(vec2<f32>(0.0), d.z > 0.0);
    }
    let theta = precise_atan2(rho, d.z);
    if theta > theta_max {
        return no_pixel();
    }
    return LensPixel(d.xy * (kb4_distorted_angle(k, theta) / rho), true);
}

fn kb4_unproject(k: vec4<f32>, theta_max: f32, m: vec2<f32>) -> LensRay {
    let theta_d = length(m);
    if theta_d > kb4_distorted_angle(k, theta_max) {
        return no_ray();
    }
    if theta_d == 0.0 {
        return LensRay(vec3<f32>(0.0, 0.0, 1.0), true);
    }
    var lo = 0.0;
    var hi = theta_max;
    var theta = min(theta_d, hi);
    for (var i = 0; i < 24; i++) {
        let f = kb4_distorted_angle(k, theta) - theta_d;
        if abs(f) <= 1.0e-7 * max(theta_d, 1.0) {
            break;
        }
        if f > 0.0 {
            hi = theta;
        } else {
            lo = theta;
        }
        let next = theta - f / kb4_slope(k, theta);
        if next >= lo && next <= hi {
            theta = next;
        } else {
            theta = 0.5 * (lo + hi);
        }
    }
    return LensRay(vec3<f32>(m * (sin(theta) / theta_d), cos(theta)), true);
}
