// SPDX-License-Identifier: MIT OR Apache-2.0
// A lens's two maps over a batch of points: mode 0 unprojects pixels (input xy) to unit
// directions (output xyz, w = 1 where valid), mode 1 projects directions (input xyz) to pixels
// (output xy, w = 1 where valid). One invocation per point. This is also the entry point of the
// lens shader `visphere shader` exports, so an engine's copy can be run against visphere's.
//
// CPU twin: src/cpu/lens_map.rs. Host side: src/gpu/lens_map.rs.

#import lens

// This struct must be kept in sync with `LensMapParamsGpu` in src/gpu/uniforms.rs.
struct LensMapParams {
    lens: Lens,
    count: u32,
    // 0 unproject (pixel -> direction), 1 project (direction -> pixel).
    mode: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> params: LensMapParams;
@group(0) @binding(1) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> mapped: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.count {
        return;
    }
    let p = points[i];
    if params.mode == 0u {
        let ray = lens_pixel_to_direction(params.lens, p.xy);
        mapped[i] = select(vec4<f32>(0.0), vec4<f32>(ray.direction, 1.0), ray.valid);
    } else {
        let pixel = lens_direction_to_pixel(params.lens, p.xyz);
        mapped[i] = select(vec4<f32>(0.0), vec4<f32>(pixel.pixel, 0.0, 1.0), pixel.valid);
    }
}
