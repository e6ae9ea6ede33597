// SPDX-License-Identifier: MIT OR Apache-2.0
// Any parametric lens: one struct for every model, joined to pixels by shared intrinsics,
//   u = fx mx + skew my + cx,   v = fy my + cy,
// where m is the model's normalised point (src/lens/models/mod.rs has the table of models).
//
// This struct must be kept in sync with `LensGpu` in src/gpu/uniforms.rs, which also documents
// each model's parameter slots. Each model's own module is the mirror of its Rust module.

#import universal_lens
#import opencv_lens
#import kb4_lens
#import mei_lens
#import ucm_lens
#import eucm_lens
#import double_sphere_lens
#import fov_lens

const MODEL_UNIVERSAL: u32 = 0u;
const MODEL_OPENCV: u32 = 1u;
const MODEL_KB4: u32 = 2u;
const MODEL_MEI: u32 = 3u;
const MODEL_UCM: u32 = 4u;
const MODEL_EUCM: u32 = 5u;
const MODEL_DOUBLE_SPHERE: u32 = 6u;
const MODEL_FOV: u32 = 7u;

struct Lens {
    model: u32,
    width: u32,
    height: u32,
    pad0: u32,
    // fx, fy, cx, cy in pixels.
    focal_centre: vec4<f32>,
    // (skew, p1, p2, p3), then model coefficients: see LensGpu.
    head: vec4<f32>,
    coefficients: array<vec4<f32>, 3>,
}

// The universal model in normalised units (focal length 1, centre 0).
fn lens_universal(lens: Lens) -> UniversalLens {
    return UniversalLens(lens.head.y, 1.0, 0.0, 0.0, lens.head.z, u32(lens.head.w), lens.width, lens.height);
}

fn lens_brown_conrady(lens: Lens, radius_limit: f32) -> BrownConrady {
    return BrownConrady(lens.coefficients[0], lens.coefficients[1], lens.coefficients[2], radius_limit);
}

fn lens_normalised(lens: Lens, pixel: vec2<f32>) -> vec2<f32> {
    let my = (pixel.y - lens.focal_centre.w) / lens.focal_centre.y;
    return vec2<f32>((pixel.x - lens.focal_centre.z - lens.head.x * my) / lens.focal_centre.x, my);
}

fn lens_pixel_of(lens: Lens, m: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(lens.focal_centre.x * m.x + lens.head.x * m.y + lens.focal_centre.z, lens.focal_centre.y * m.y + lens.focal_centre.w);
}

// The model's normalised point of direction d.
fn lens_project_normalised(lens: Lens, d: vec3<f32>) -> LensPixel {
    switch lens.model {
        case MODEL_OPENCV: {
            return opencv_project(lens_brown_conrady(lens, lens.head.y), d);
        }
        case MODEL_KB4: {
            return kb4_project(lens.coefficients[0], lens.head.y, d);
        }
        case MODEL_MEI: {
            return mei_project(lens.head.y, lens_brown_conrady(lens, lens.head.z), d);
        }
        case MODEL_UCM: {
            return ucm_project(lens.head.y, d);
        }
        case MODEL_EUCM: {
            return eucm_project(lens.head.y, lens.head.z, d);
        }
        case MODEL_DOUBLE_SPHERE: {
            return double_sphere_project(lens.head.y, lens.head.z, d);
        }
        case MODEL_FOV: {
            return fov_project(lens.head.y, d);
        }
        default: {
            return universal_direction_to_pixel(lens_universal(lens), d);
        }
    }
}

// The unit ray of pixel `pixel`, valid inside the model's domain.
fn lens_pixel_to_direction(lens: Lens, pixel: vec2<f32>) -> LensRay {
    let m = lens_normalised(lens, pixel);
    switch lens.model {
        case MODEL_OPENCV: {
            return opencv_unproject(lens_brown_conrady(lens, lens.head.y), m);
        }
        case MODEL_KB4: {
            return kb4_unproject(lens.coefficients[0], lens.head.y, m);
        }
        case MODEL_MEI: {
            return mei_unproject(lens.head.y, lens_brown_conrady(lens, lens.head.z), m);
        }
        case MODEL_UCM: {
            return ucm_unproject(lens.head.y, m);
        }
        case MODEL_EUCM: {
            return eucm_unproject(lens.head.y, lens.head.z, m);
        }
        case MODEL_DOUBLE_SPHERE: {
            return double_sphere_unproject(lens.head.y, lens.head.z, m);
        }
        case MODEL_FOV: {
            return fov_unproject(lens.head.y, m);
        }
        default: {
            return universal_pixel_to_direction(lens_universal(lens), m);
        }
    }
}

// The pixel of direction d (any length), valid inside the model's domain.
fn lens_direction_to_pixel(lens: Lens, d: vec3<f32>) -> LensPixel {
    let m = lens_project_normalised(lens, d);
    if !m.valid {
        return no_pixel();
    }
    return LensPixel(lens_pixel_of(lens, m.pixel), true);
}

// The pixel of d with d(pixel)/d(direction): analytic for the universal model, central
// differences of the normalised point (step 2e-3 |d|, about 3e-5 relative in f32) for the others,
// which is all a Gauss-Newton step needs: the residuals themselves stay exact.
fn lens_direction_to_pixel_with_jacobian(lens: Lens, d: vec3<f32>) -> LensProjection {
    var jm_x = vec3<f32>(0.0);
    var jm_y = vec3<f32>(0.0);
    var m = vec2<f32>(0.0);
    if lens.model == MODEL_UNIVERSAL {
        let p = universal_direction_to_pixel_with_jacobian(lens_universal(lens), d);
        if !p.valid {
            return LensProjection(vec2<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), false);
        }
        m = p.pixel;
        jm_x = p.jx;
        jm_y = p.jy;
    } else {
        let centre = lens_project_normalised(lens, d);
        if !centre.valid {
            return LensProjection(vec2<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), false);
        }
        m = centre.pixel;
        let h = 2.0e-3 * length(d);
        for (var axis = 0u; axis < 3u; axis++) {
            var offset = vec3<f32>(0.0);
            offset[axis] = h;
            let plus = lens_project_normalised(lens, d + offset);
            let minus = lens_project_normalised(lens, d - offset);
            if !(plus.valid && minus.valid) {
                return LensProjection(vec2<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), false);
            }
            let column = (plus.pixel - minus.pixel) / (2.0 * h);
            jm_x[axis] = column.x;
            jm_y[axis] = column.y;
        }
    }
    let fc = lens.focal_centre;
    let jx = fc.x * jm_x + lens.head.x * jm_y;
    let jy = fc.y * jm_y;
    return LensProjection(lens_pixel_of(lens, m), jx, jy, true);
}
