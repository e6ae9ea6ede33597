// SPDX-License-Identifier: MIT OR Apache-2.0
// OpenCV's pinhole model: (x, y) = (X, Y)/Z for Z > 0, then Brown-Conrady distortion.
//
// Mirror of CameraModel::OpenCv in src/lens/models/mod.rs; if changing one, also change the
// other.

#import brown_conrady

fn opencv_project(bc: BrownConrady, d: vec3<f32>) -> LensPixel {
    if d.z <= 0.0 {
        return no_pixel();
    }
    return brown_conrady_forward(bc, d.xy / d.z);
}

fn opencv_unproject(bc: BrownConrady, m: vec2<f32>) -> LensRay {
    let p = brown_conrady_inverse(bc, m);
    if !p.valid {
        return no_ray();
    }
    return LensRay(normalize(vec3<f32>(p.pixel, 1.0)), true);
}
