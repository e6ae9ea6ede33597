// SPDX-License-Identifier: MIT OR Apache-2.0
// Bakes the perspective vector map of a parametric lens (any model of shared/lens.wgsl): texel (i, j) = direction of pixel (i, j).
//
// CPU twin: src/cpu/bake.rs. Host side: src/gpu/bake.rs. One band of rows per dispatch.

#import lens

// This struct must be kept in sync with `BakeParamsGpu` in src/gpu/uniforms.rs.
struct BakeParams {
    lens: Lens,
    // First pixel of the band, and the band's size in pixels.
    origin: vec2<u32>,
    size: vec2<u32>,
}

@group(0) @binding(0) var<uniform> params: BakeParams;
// (x, y, z, valid) per texel of the band, row-major; (0, 0, 0, 0) outside the lens's domain.
@group(0) @binding(1) var<storage, read_write> band: array<vec4<f32>>;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= params.size.x || id.y >= params.size.y {
        return;
    }
    let pixel = vec2<f32>(params.origin + id.xy);
    let ray = lens_pixel_to_direction(params.lens, pixel);
    var texel = vec4<f32>(0.0);
    if ray.valid {
        texel = vec4<f32>(ray.direction, 1.0);
    }
    band[id.y * params.size.x + id.x] = texel;
}
