// SPDX-License-Identifier: MIT OR Apache-2.0
// Warps a picture by a homography: output pixel (x, y) samples the source at H (x, y, 1),
// perspective-divided; pixels whose source lies beyond the horizon or off the source picture get
// the background colour.
//
// CPU twin: src/cpu/warp.rs. Host side: src/gpu/warp.rs.

#import sampling

// This struct must be kept in sync with `WarpParamsGpu` in src/gpu/uniforms.rs.
struct WarpParams {
    // Rows of H (output pixel -> source pixel); w components unused.
    row0: vec4<f32>,
    row1: vec4<f32>,
    row2: vec4<f32>,
    source_size: vec2<u32>,
    output_size: vec2<u32>,
    background: vec4<f32>,
}

// FILTER_* of shaders/shared/sampling.wgsl, fixed per pipeline so each filter compiles alone.
override filter_kind: u32 = FILTER_BILINEAR;

@group(0) @binding(0) var<uniform> params: WarpParams;
@group(0) @binding(2) var<storage, read_write> output_pixels: array<u32>;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= params.output_size.x || id.y >= params.output_size.y {
        return;
    }
    let out = vec3<f32>(vec2<f32>(id.xy), 1.0);
    let q = vec3<f32>(dot(params.row0.xyz, out), dot(params.row1.xyz, out), dot(params.row2.xyz, out));
    var colour = params.background;
    if q.z > 0.0 {
        let p = q.xy / q.z;
        let limit = vec2<f32>(params.source_size) - vec2<f32>(0.5);
        if all(p >= vec2<f32>(-0.5)) && all(p <= limit) {
            colour = sample_source(params.source_size, p, filter_kind);
        }
    }
    output_pixels[id.y * params.output_size.x + id.x] = pack4x8unorm(colour);
}
