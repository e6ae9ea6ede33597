// SPDX-License-Identifier: MIT OR Apache-2.0
// The results every lens model's WGSL functions return: a ray, a pixel (or normalised point),
// a pixel with its Jacobian, each with its own validity (false outside the model's domain, where
// the other fields are zero, never NaN).

struct LensRay {
    direction: vec3<f32>,
    valid: bool,
}

struct LensPixel {
    pixel: vec2<f32>,
    valid: bool,
}

struct LensProjection {
    pixel: vec2<f32>,
    jx: vec3<f32>,
    jy: vec3<f32>,
    valid: bool,
}

fn no_ray() -> LensRay {
    return LensRay(vec3<f32>(0.0), false);
}

fn no_pixel() -> LensPixel {
    return LensPixel(vec2<f32>(0.0), false);
}
