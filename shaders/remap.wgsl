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
    // N for N x N supersampling (1: one sample per pixel); then three pads.
    supersample: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> params: RemapParams;
@group(0) @binding(2) var<storage, read_write> output_pixels: array<u32>;
@group(0) @binding(3) var<storage, read> map: array<vec2<f32>>;

// FILTER_* of shaders/shared/sampling.wgsl, fixed per pipeline.
override filter_kind: u32 = FILTER_BILINEAR;
// Output words per pixel, fixed per pipeline: 1 packed RGBA8, 2 RGBA16 unorm (pack2x16unorm of
// RG then BA), 4 RGBA f32 bits.
override output_words: u32 = 1u;

fn inside(p: vec2<f32>) -> bool {
    return all(p >= vec2<f32>(-0.5)) && all(p <= vec2<f32>(params.source_size) - vec2<f32>(0.5));
}

// The average of N x N samples spread over the output pixel, placed through the map's local
// derivative: sub-pixel offset o lands at p + o.x * dx + o.y * dy, with dx and dy the map's
// forward differences (backward at the last row and column). Where a neighbour has no source,
// or N = 1, the single sample at p.
fn supersampled(index: u32, pixel: vec2<u32>, p: vec2<f32>) -> vec4<f32> {
    let n = params.supersample;
    let w = params.output_size.x;
    if n <= 1u {
        return sample_source(params.source_size, p, filter_kind);
    }
    var dx = vec2<f32>(0.0);
    if pixel.x + 1u < w {
        dx = map[index + 1u] - p;
    } else if pixel.x > 0u {
        dx = p - map[index - 1u];
    }
    var dy = vec2<f32>(0.0);
    if pixel.y + 1u < params.output_size.y {
        dy = map[index + w] - p;
    } else if pixel.y > 0u {
        dy = p - map[index - w];
    }
    if !inside(p + dx) || !inside(p + dy) || !inside(p - dx) || !inside(p - dy) {
        return sample_source(params.source_size, p, filter_kind);
    }
    var sum = vec4<f32>(0.0);
    for (var j = 0u; j < n; j++) {
        for (var i = 0u; i < n; i++) {
            let o = (vec2<f32>(f32(i), f32(j)) + vec2<f32>(0.5)) / f32(n) - vec2<f32>(0.5);
            sum += sample_source(params.source_size, p + dx * o.x + dy * o.y, filter_kind);
        }
    }
    return sum / f32(n * n);
}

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
        colour = supersampled(index, id.xy, p);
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
