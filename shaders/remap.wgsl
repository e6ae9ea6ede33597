// SPDX-License-Identifier: MIT OR Apache-2.0
// Samples a picture through a coordinate map: output pixel i takes the source at map[i] (source
// pixel position, from `reproject.wgsl` or any exported map), or the background where the entry
// is REPROJECT_INVALID (any negative coordinate below -0.5 counts as outside). 8-bit, 16-bit and
// float pictures, by pipeline (`output_words`, `sampling_unit_range`).
//
// CPU twin: src/cpu/remap.rs (untiled: tiling changes where texels are read from, not what is
// computed). Host side: src/gpu/remap.rs.

#import sampling

// This struct must be kept in sync with `RemapParamsGpu` in src/gpu/uniforms.rs.
struct RemapParams {
    source_size: vec2<u32>,
    output_size: vec2<u32>,
    background: vec4<f32>,
    // The part of the source the texture holds (origin and size, pixels): the whole source, or
    // one tile of a source beyond the GPU's texture limit.
    tile_origin: vec2<u32>,
    tile_size: vec2<u32>,
    // Source positions this dispatch writes, [core_min, core_max): each tile writes the output
    // pixels whose source lies in its core; its texture reaches a margin beyond the core so
    // every filter tap is in it, which keeps tiles seamless.
    core_min: vec2<f32>,
    core_max: vec2<f32>,
    // N for N x N supersampling (1: one sample per pixel).
    supersample: u32,
    // 1 for the dispatch that also writes the background (the first tile).
    write_background: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> params: RemapParams;
@group(0) @binding(2) var<storage, read_write> output_pixels: array<u32>;
@group(0) @binding(3) var<storage, read> map: array<vec2<f32>>;

// FILTER_* of shaders/shared/sampling.wgsl, fixed per pipeline.
override filter_kind: u32 = FILTER_BILINEAR;
// Whether the N x N supersampling loop is compiled in, fixed per pipeline: without it the
// kernel takes one sample a pixel and is about twice as fast on lavapipe.
override supersampling: bool = false;
// Output words per pixel, fixed per pipeline: 1 packed RGBA8, 2 RGBA16 unorm (pack2x16unorm of
// RG then BA), 4 RGBA f32 bits.
override output_words: u32 = 1u;

// The source at full-picture position q, read from the tile the texture holds.
fn tile_sample(q: vec2<f32>) -> vec4<f32> {
    return sample_source(params.tile_size, q - vec2<f32>(params.tile_origin), filter_kind);
}

fn inside(p: vec2<f32>) -> bool {
    return all(p >= vec2<f32>(-0.5)) && all(p <= vec2<f32>(params.source_size) - vec2<f32>(0.5));
}

// The average of N x N samples spread over the output pixel, placed through the map's local
// derivative: sub-pixel offset o lands at p + o.x * dx + o.y * dy, with dx and dy the map's
// forward differences (backward at the last row and column). Where a neighbour has no source,
// or N = 1, the single sample at p. One call site of the filter keeps the kernel small (each
// inlined Lanczos costs lavapipe dearly).
fn supersampled(index: u32, pixel: vec2<u32>, p: vec2<f32>) -> vec4<f32> {
    var n = params.supersample;
    let w = params.output_size.x;
    var dx = vec2<f32>(0.0);
    var dy = vec2<f32>(0.0);
    if n > 1u {
        if pixel.x + 1u < w {
            dx = map[index + 1u] - p;
        } else if pixel.x > 0u {
            dx = p - map[index - 1u];
        }
        if pixel.y + 1u < params.output_size.y {
            dy = map[index + w] - p;
        } else if pixel.y > 0u {
            dy = p - map[index - w];
        }
        if !inside(p + dx) || !inside(p + dy) || !inside(p - dx) || !inside(p - dy) {
            n = 1u;
        }
    }
    if n <= 1u {
        n = 1u;
        dx = vec2<f32>(0.0);
        dy = vec2<f32>(0.0);
    }
    var sum = vec4<f32>(0.0);
    for (var j = 0u; j < n; j++) {
        for (var i = 0u; i < n; i++) {
            let o = (vec2<f32>(f32(i), f32(j)) + vec2<f32>(0.5)) / f32(n) - vec2<f32>(0.5);
            sum += tile_sample(p + dx * o.x + dy * o.y);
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
        if any(p < params.core_min) || any(p >= params.core_max) {
            return;
        }
        if supersampling {
            colour = supersampled(index, id.xy, p);
        } else {
            colour = tile_sample(p);
        }
    } else if params.write_background == 0u {
        return;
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
