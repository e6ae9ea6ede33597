// SPDX-License-Identifier: MIT OR Apache-2.0
// Samples a picture through a coordinate map: output pixel i takes the source at map[i] (source
// pixel position, from `reproject.wgsl` or any exported map), or the background where the entry
// is REPROJECT_INVALID (any negative coordinate below -0.5 counts as outside). 8-bit, 16-bit and
// float pictures, by pipeline (`output_words`, `sampling_unit_range`).
//
// CPU twin: src/cpu/remap.rs. Host side: src/gpu/remap.rs.

#import sampling

// This struct must be kept in sync with `RemapParamsGpu` in src/gpu/uniforms.rs.
struct RemapParams {
    source_size: vec2<u32>,
    output_size: vec2<u32>,
    background: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: RemapParams;
@group(0) @binding(2) var<storage, read_write> output_pixels: array<u32>;
@group(0) @binding(3) var<storage, read> map: array<vec2<f32>>;

// FILTER_* of shaders/shared/sampling.wgsl, fixed per pipeline.
override filter_kind: u32 = FILTER_BILINEAR;
// Output words per pixel, fixed per pipeline: 1 packed RGBA8, 2 RGBA16 unorm (pack2x16unorm of
// RG then BA), 4 RGBA f32 bits.
override output_words: u32 = 1u;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= params.output_size.x || id.y >= params.output_size.y {
        return;
    }
    let index = id.y * params.output_size.x + id.x;
    let p = map[index];
    let limit = vec2<f32>(params.source_size) - vec2<f32>(0.5);
    var colour = params.background;
    if all(p >= vec2<f32>(-0.5)) && all(p <= limit) {
        colour = sample_source(params.source_size, p, filter_kind);
    }
    let base = index * output_words;
    if output_words == 1u {
        output_pixels[base] = pack4x8unorm(colour);
    } else if output_words == 2u {
        output_pixels[base] = pack2x16unorm(colour.xy);
        output_pixels[base + 1u] = pack2x16unorm(colour.zw);
    } else {
        output_pixels[base] = bitcast<u32>(colour.x);
        output_pixels[base + 1u] = bitcast<u32>(colour.y);
        output_pixels[base + 2u] = bitcast<u32>(colour.z);
        output_pixels[base + 3u] = bitcast<u32>(colour.w);
    }
}
