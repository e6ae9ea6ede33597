// SPDX-License-Identifier: MIT OR Apache-2.0
// Sampling a source picture in floating point: nearest, bilinear, bicubic (Catmull-Rom) and
// Lanczos-3, with clamp-to-edge taps. Positions are OpenCV pixels (texel centres at integers).
//
// CPU twin: src/cpu/sampling.rs; if changing a filter here, also change it there.
// A kernel importing this module binds the source picture as an rgba8unorm texture at group 0,
// binding 1 (read with textureLoad: no sampler, so nothing is quantised; lavapipe fetches
// textures about three times faster than storage-buffer words).

@group(0) @binding(1) var source_texture: texture_2d<f32>;

const FILTER_NEAREST: u32 = 0u;
const FILTER_BILINEAR: u32 = 1u;
const FILTER_BICUBIC: u32 = 2u;
const FILTER_LANCZOS3: u32 = 3u;
const PI: f32 = 3.14159265358979;

// Whether bicubic and Lanczos results are clamped to [0, 1]: true for integer pictures, false
// for float data (set per pipeline).
override sampling_unit_range: bool = true;

fn clamp_filtered(c: vec4<f32>) -> vec4<f32> {
    if sampling_unit_range {
        return clamp(c, vec4<f32>(0.0), vec4<f32>(1.0));
    }
    return c;
}

fn source_texel(size: vec2<u32>, x: i32, y: i32) -> vec4<f32> {
    let cx = u32(clamp(x, 0, i32(size.x) - 1));
    let cy = u32(clamp(y, 0, i32(size.y) - 1));
    return textureLoad(source_texture, vec2<u32>(cx, cy), 0);
}

// Catmull-Rom weights of the taps at offsets -1, 0, 1, 2 for fraction t.
fn catmull_rom_weights(t: f32) -> vec4<f32> {
    let t2 = t * t;
    let t3 = t2 * t;
    return vec4<f32>(
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    );
}

// sinc(x) sinc(x/3) for |x| < 3, else 0.
fn lanczos3_weight(x: f32) -> f32 {
    let ax = abs(x);
    if ax < 1e-6 {
        return 1.0;
    }
    if ax >= 3.0 {
        return 0.0;
    }
    let px = PI * x;
    return 3.0 * sin(px) * sin(px / 3.0) / (px * px);
}

fn sample_source(size: vec2<u32>, p: vec2<f32>, kind: u32) -> vec4<f32> {
    if kind == FILTER_NEAREST {
        let n = vec2<i32>(floor(p + vec2<f32>(0.5)));
        return source_texel(size, n.x, n.y);
    }
    let base = floor(p);
    let f = p - base;
    let x0 = i32(base.x);
    let y0 = i32(base.y);
    if kind == FILTER_BILINEAR {
        let top = mix(source_texel(size, x0, y0), source_texel(size, x0 + 1, y0), f.x);
        let bottom = mix(source_texel(size, x0, y0 + 1), source_texel(size, x0 + 1, y0 + 1), f.x);
        return mix(top, bottom, f.y);
    }
    if kind == FILTER_BICUBIC {
        let wx = catmull_rom_weights(f.x);
        let wy = catmull_rom_weights(f.y);
        var sum = vec4<f32>(0.0);
        for (var j = 0; j < 4; j++) {
            let row = source_texel(size, x0 - 1, y0 - 1 + j) * wx.x + source_texel(size, x0, y0 - 1 + j) * wx.y
                + source_texel(size, x0 + 1, y0 - 1 + j) * wx.z + source_texel(size, x0 + 2, y0 - 1 + j) * wx.w;
            sum += row * wy[j];
        }
        return clamp_filtered(sum);
    }
    // Lanczos-3: 6 x 6 taps at offsets -2..3, separable weights normalised to sum 1.
    let wx_lo = vec3<f32>(lanczos3_weight(-2.0 - f.x), lanczos3_weight(-1.0 - f.x), lanczos3_weight(-f.x));
    let wx_hi = vec3<f32>(lanczos3_weight(1.0 - f.x), lanczos3_weight(2.0 - f.x), lanczos3_weight(3.0 - f.x));
    var sum = vec4<f32>(0.0);
    var weight_sum = 0.0;
    for (var j = -2; j <= 3; j++) {
        let wy = lanczos3_weight(f32(j) - f.y);
        let y = y0 + j;
        let row = source_texel(size, x0 - 2, y) * wx_lo.x + source_texel(size, x0 - 1, y) * wx_lo.y
            + source_texel(size, x0, y) * wx_lo.z + source_texel(size, x0 + 1, y) * wx_hi.x
            + source_texel(size, x0 + 2, y) * wx_hi.y + source_texel(size, x0 + 3, y) * wx_hi.z;
        sum += row * wy;
        weight_sum += wy * (wx_lo.x + wx_lo.y + wx_lo.z + wx_hi.x + wx_hi.y + wx_hi.z);
    }
    return clamp_filtered(sum / weight_sum);
}
