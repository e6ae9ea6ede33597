// SPDX-License-Identifier: MIT OR Apache-2.0
// The reprojection map of an input lens and an output view: for every output pixel, its ray,
// turned by the view's orientation, looked up in the input lens, as a source pixel position, or
// REPROJECT_INVALID where the ray falls outside the lens's domain or picture. Computed once per
// batch; `remap.wgsl` then samples each picture through it. Views are a parametric lens of any model
// (rectilinear included) or equirectangular (longitude across, latitude down). The input lens is
// parametric (any model) or a vector map (`vector_map_lens.wgsl`, its texels and direction index
// at bindings 2 and 3; a parametric lens binds a placeholder there).
//
// CPU twin: src/cpu/reproject.rs. Host side: src/gpu/reproject.rs.

#import lens
#import vector_map_lens

// This struct must be kept in sync with `ReprojectParamsGpu` in src/gpu/uniforms.rs.
struct ReprojectParams {
    input_lens: Lens,
    view_lens: Lens,
    // Rows of R: input-camera ray = R * view ray; w unused.
    row0: vec4<f32>,
    row1: vec4<f32>,
    row2: vec4<f32>,
    output_size: vec2<u32>,
    // VIEW_UNIVERSAL or VIEW_EQUIRECTANGULAR.
    view_kind: u32,
    // INPUT_PARAMETRIC (input_lens) or INPUT_VECTOR_MAP (input_map, with input_lens's size).
    input_kind: u32,
    input_map: VectorMapShape,
}

const VIEW_UNIVERSAL: u32 = 0u;
const VIEW_EQUIRECTANGULAR: u32 = 1u;
const INPUT_PARAMETRIC: u32 = 0u;
const INPUT_VECTOR_MAP: u32 = 1u;
const PI: f32 = 3.14159265358979;
// Map entry of a pixel with no source; `REPROJECT_INVALID` in src/view.rs.
const REPROJECT_INVALID: f32 = -1.0e30;

@group(0) @binding(0) var<uniform> params: ReprojectParams;
@group(0) @binding(1) var<storage, read_write> map: array<vec2<f32>>;

// Equirectangular pixel -> ray (OpenCV frame): longitude lon in [-pi, pi] across the width,
// latitude lat in [pi/2, -pi/2] down the height; ray = (cos lat sin lon, -sin lat, cos lat cos lon).
fn equirectangular_ray(pixel: vec2<f32>, size: vec2<u32>) -> vec3<f32> {
    let lon = ((pixel.x + 0.5) / f32(size.x) * 2.0 - 1.0) * PI;
    let lat = (0.5 - (pixel.y + 0.5) / f32(size.y)) * PI;
    return vec3<f32>(cos(lat) * sin(lon), -sin(lat), cos(lat) * cos(lon));
}

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= params.output_size.x || id.y >= params.output_size.y {
        return;
    }
    let pixel = vec2<f32>(id.xy);
    var entry = vec2<f32>(REPROJECT_INVALID);
    var ray = LensRay(vec3<f32>(0.0), false);
    if params.view_kind == VIEW_EQUIRECTANGULAR {
        ray = LensRay(equirectangular_ray(pixel, params.output_size), true);
    } else {
        ray = lens_pixel_to_direction(params.view_lens, pixel);
    }
    if ray.valid {
        let d = vec3<f32>(dot(params.row0.xyz, ray.direction), dot(params.row1.xyz, ray.direction), dot(params.row2.xyz, ray.direction));
        var source = no_pixel();
        if params.input_kind == INPUT_VECTOR_MAP {
            source = vector_map_direction_to_pixel(params.input_map, d);
        } else {
            source = lens_direction_to_pixel(params.input_lens, d);
        }
        let limit = vec2<f32>(f32(params.input_lens.width), f32(params.input_lens.height)) - vec2<f32>(0.5);
        if source.valid && all(source.pixel >= vec2<f32>(-0.5)) && all(source.pixel <= limit) {
            entry = source.pixel;
        }
    }
    map[id.y * params.output_size.x + id.x] = entry;
}
