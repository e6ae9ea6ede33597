// SPDX-License-Identifier: MIT OR Apache-2.0
// A lens given by its perspective vector map (pose paper §2.1), in f32: the mirror of
// `VectorMapLens` in src/lens/vector_map.rs, whose module docs state the model; keep the two in
// sync. Texel (i, j) holds the unit direction of pixel (i, j) (OpenCV pixels and camera frame)
// and a validity flag (w > 0.5).
//
// Pixel -> direction: bilinear over the valid texels of the pixel's texel cell (where they carry
// at least half the weight), re-normalised; in the half pixel beyond the outermost texel centres,
// extrapolated from the 2 x 2 texels nearest the edge where all four are valid.
// Direction -> pixel: Gauss-Newton on the interpolated map from the start that the direction's
// cell of the cube-map index holds (none: the map does not cover the direction, where the index
// covers the map), else from the best texel of a coarse grid.
//
// A kernel that imports this module binds the map's texels (vec4 per texel, row-major, top row
// first) at group 0, binding 2, and the direction index (per cube cell, face-major, then v, then
// u: the start texel's index plus 1, 0 for none) at binding 3, and passes a VectorMapShape.

#import lens_types

struct VectorMapShape {
    width: u32,
    height: u32,
    // Cells along a cube face's side of the direction index.
    face_cells: u32,
    // Texel spacing of the coarse grid searched where the index's start does not converge.
    coarse_stride: u32,
    // 1 where a cell without a start holds no covered direction; 0 where the index could not
    // be made to cover the map (`DirectionIndex::covers_all`), and such a cell's directions are
    // searched.
    covers_all: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(2) var<storage, read> vector_map_texels: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> vector_map_index: array<u32>;

// Gauss-Newton iterations of the inverse, as INVERSE_MAX_ITERATIONS.
const VECTOR_MAP_MAX_ITERATIONS: u32 = 30u;
// The inverse stops after a step shorter than this, pixels, where the Jacobian is the texel
// cell's own. The CPU's 1e-6 px is below f32's resolution here (2.4e-4 px at 4K): after a step
// of 1e-3 px, quadratic convergence leaves the pixel within about 1e-6 px of the root, which
// f32 cannot tell apart.
const VECTOR_MAP_STOP_STEP_PX: f32 = 1.0e-3;
// The same where the Jacobian is by differences (beside invalid texels and at the edges): there
// convergence is linear, and a step of 1e-3 px left a pixel 0.016 px from the CPU's; on a large
// map f32 may not resolve this step, and the iterations run out instead.
const VECTOR_MAP_STOP_STEP_BY_DIFFERENCES_PX: f32 = 1.0e-5;
// Finite-difference step of the Jacobian outside the texel cells, pixels.
const VECTOR_MAP_JACOBIAN_STEP_PX: f32 = 0.25;
// The inverse accepts a pixel whose direction misses by at most this share of a pixel's angle.
const VECTOR_MAP_ACCEPT_PIXEL_FRACTION: f32 = 0.05;

struct VectorMapLinearised {
    direction: vec3<f32>,
    dx: vec3<f32>,
    dy: vec3<f32>,
    valid: bool,
}

fn vector_map_texel(shape: VectorMapShape, x: u32, y: u32) -> vec4<f32> {
    return vector_map_texels[y * shape.width + x];
}

fn vector_map_last_centre(shape: VectorMapShape) -> vec2<f32> {
    return vec2<f32>(f32(shape.width - 1u), f32(shape.height - 1u));
}

// The unit direction of s, or no ray where s is zero or not finite.
fn vector_map_normalised(s: vec3<f32>) -> LensRay {
    let length_s = length(s);
    if !(length_s > 0.0 && length_s < 3.0e38) {
        return no_ray();
    }
    return LensRay(s / length_s, true);
}

// Bilinear weights of f from texel a towards texel b, in the order (a.x, a.y), (b.x, a.y),
// (a.x, b.y), (b.x, b.y); weights outside [0, 1] extrapolate.
fn vector_map_weights(f: vec2<f32>) -> vec4<f32> {
    return vec4<f32>((1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y);
}

// The four texels of the texel cell from texel a: (a.x, a.y), (a.x + 1, a.y), (a.x, a.y + 1),
// (a.x + 1, a.y + 1), the order of vector_map_weights.
fn vector_map_cell_texels(shape: VectorMapShape, a: vec2<u32>) -> array<vec4<f32>, 4> {
    return array<vec4<f32>, 4>(
        vector_map_texel(shape, a.x, a.y),
        vector_map_texel(shape, a.x + 1u, a.y),
        vector_map_texel(shape, a.x, a.y + 1u),
        vector_map_texel(shape, a.x + 1u, a.y + 1u),
    );
}

fn vector_map_all_valid(t: array<vec4<f32>, 4>) -> bool {
    return t[0].w > 0.5 && t[1].w > 0.5 && t[2].w > 0.5 && t[3].w > 0.5;
}

// The direction beyond the outermost texel centres, where all four texels nearest the edge are
// valid (`extrapolated_at_edge`); no ray inside the centres or on a map one texel wide or tall.
fn vector_map_extrapolated_at_edge(shape: VectorMapShape, pixel: vec2<f32>) -> LensRay {
    let last = vector_map_last_centre(shape);
    let beyond = pixel.x < 0.0 || pixel.y < 0.0 || pixel.x > last.x || pixel.y > last.y;
    if !beyond || last.x < 1.0 || last.y < 1.0 {
        return no_ray();
    }
    let origin = clamp(floor(pixel), vec2<f32>(0.0), last - vec2<f32>(1.0));
    let w = vector_map_weights(pixel - origin);
    let t = vector_map_cell_texels(shape, vec2<u32>(origin));
    if !vector_map_all_valid(t) {
        return no_ray();
    }
    return vector_map_normalised(t[0].xyz * w.x + t[1].xyz * w.y + t[2].xyz * w.z + t[3].xyz * w.w);
}

// The unit direction at a pixel position (`pixel_to_direction`); no ray off the picture or where
// valid texels carry under half the weight.
fn vector_map_pixel_to_direction(shape: VectorMapShape, pixel: vec2<f32>) -> LensRay {
    let size = vec2<f32>(f32(shape.width), f32(shape.height));
    if !(all(pixel >= vec2<f32>(-0.5)) && all(pixel <= size - vec2<f32>(0.5))) {
        return no_ray();
    }
    let edge = vector_map_extrapolated_at_edge(shape, pixel);
    if edge.valid {
        return edge;
    }
    let last = vector_map_last_centre(shape);
    let p = clamp(pixel, vec2<f32>(0.0), last);
    let origin = min(floor(p), max(last - vec2<f32>(1.0), vec2<f32>(0.0)));
    let w = vector_map_weights(p - origin);
    let a = vec2<u32>(origin);
    let b = min(a + vec2<u32>(1u), vec2<u32>(shape.width - 1u, shape.height - 1u));
    let taps = array<vec4<f32>, 4>(
        vector_map_texel(shape, a.x, a.y),
        vector_map_texel(shape, b.x, a.y),
        vector_map_texel(shape, a.x, b.y),
        vector_map_texel(shape, b.x, b.y),
    );
    var sum = vec3<f32>(0.0);
    var valid_weight = 0.0;
    for (var i = 0u; i < 4u; i++) {
        if taps[i].w > 0.5 && w[i] > 0.0 {
            sum += taps[i].xyz * w[i];
            valid_weight += w[i];
        }
    }
    if valid_weight < 0.5 {
        return no_ray();
    }
    return vector_map_normalised(sum);
}

// The direction at a pixel between texel centres whose four texels are valid, with its
// derivatives along x and y (`direction_with_jacobian`): n = s/|s|, ∂n = (∂s − n (n·∂s))/|s|.
fn vector_map_linearised(shape: VectorMapShape, pixel: vec2<f32>) -> VectorMapLinearised {
    let none = VectorMapLinearised(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), false);
    let last = vector_map_last_centre(shape);
    if !(pixel.x >= 0.0 && pixel.y >= 0.0 && pixel.x < last.x && pixel.y < last.y) {
        return none;
    }
    let origin = floor(pixel);
    let f = pixel - origin;
    let t = vector_map_cell_texels(shape, vec2<u32>(origin));
    if !vector_map_all_valid(t) {
        return none;
    }
    let t00 = t[0];
    let t10 = t[1];
    let t01 = t[2];
    let t11 = t[3];
    let w = vector_map_weights(f);
    // The sum as vector_map_pixel_to_direction forms it, so that the two agree.
    var sum = vec3<f32>(0.0);
    if w.x > 0.0 {
        sum += t00.xyz * w.x;
    }
    if w.y > 0.0 {
        sum += t10.xyz * w.y;
    }
    if w.z > 0.0 {
        sum += t01.xyz * w.z;
    }
    if w.w > 0.0 {
        sum += t11.xyz * w.w;
    }
    let n = vector_map_normalised(sum);
    if !n.valid {
        return none;
    }
    let length_s = length(sum);
    let ds_dx = (t10.xyz - t00.xyz) * (1.0 - f.y) + (t11.xyz - t01.xyz) * f.y;
    let ds_dy = (t01.xyz - t00.xyz) * (1.0 - f.x) + (t11.xyz - t10.xyz) * f.x;
    let d = n.direction;
    return VectorMapLinearised(d, (ds_dx - d * dot(d, ds_dx)) / length_s, (ds_dy - d * dot(d, ds_dy)) / length_s, true);
}

// Gauss-Newton on the interpolated map from `start` to the pixel whose direction is the unit
// `wanted` (`refine_to`); no pixel where it does not get within the accepted miss.
fn vector_map_refine_to(shape: VectorMapShape, wanted: vec3<f32>, start: vec2<f32>) -> LensPixel {
    var pixel = start;
    let lo = vec2<f32>(-0.5);
    let hi = vec2<f32>(f32(shape.width), f32(shape.height)) - vec2<f32>(0.5);
    let h = VECTOR_MAP_JACOBIAN_STEP_PX;
    var pixel_angle = 0.0;
    for (var iteration = 0u; iteration < VECTOR_MAP_MAX_ITERATIONS; iteration++) {
        var here: vec3<f32>;
        var jx: vec3<f32>;
        var jy: vec3<f32>;
        let linearised = vector_map_linearised(shape, pixel);
        var stop_step = VECTOR_MAP_STOP_STEP_PX;
        if linearised.valid {
            here = linearised.direction;
            jx = linearised.dx;
            jy = linearised.dy;
        } else {
            let centre = vector_map_pixel_to_direction(shape, pixel);
            let x_plus = vector_map_pixel_to_direction(shape, clamp(pixel + vec2<f32>(h, 0.0), lo, hi));
            let x_minus = vector_map_pixel_to_direction(shape, clamp(pixel - vec2<f32>(h, 0.0), lo, hi));
            let y_plus = vector_map_pixel_to_direction(shape, clamp(pixel + vec2<f32>(0.0, h), lo, hi));
            let y_minus = vector_map_pixel_to_direction(shape, clamp(pixel - vec2<f32>(0.0, h), lo, hi));
            if !(centre.valid && x_plus.valid && x_minus.valid && y_plus.valid && y_minus.valid) {
                return no_pixel();
            }
            here = centre.direction;
            stop_step = VECTOR_MAP_STOP_STEP_BY_DIFFERENCES_PX;
            jx = (x_plus.direction - x_minus.direction) / (2.0 * h);
            jy = (y_plus.direction - y_minus.direction) / (2.0 * h);
        }
        pixel_angle = min(length(jx), length(jy));
        let residual = wanted - here;
        // Normal equations of min |J·δ − residual|².
        let a = dot(jx, jx);
        let b = dot(jx, jy);
        let c = dot(jy, jy);
        let det = a * c - b * b;
        if !(abs(det) > 0.0 && abs(det) < 3.0e38) {
            return no_pixel();
        }
        let rx = dot(jx, residual);
        let ry = dot(jy, residual);
        let step = vec2<f32>(c * rx - b * ry, a * ry - b * rx) / det;
        let next = clamp(pixel + step, lo, hi);
        let moved = length(next - pixel);
        pixel = next;
        if moved < stop_step {
            break;
        }
    }
    let reached = vector_map_pixel_to_direction(shape, pixel);
    if !reached.valid {
        return no_pixel();
    }
    let miss = atan2(length(cross(reached.direction, wanted)), dot(reached.direction, wanted));
    if miss <= VECTOR_MAP_ACCEPT_PIXEL_FRACTION * max(pixel_angle, 1.0e-12) {
        return LensPixel(pixel, true);
    }
    return no_pixel();
}

// The index's cell of the unit direction d (`DirectionIndex::cell`): the face of its largest
// component (ties to x, then y), (u, v) the other two over it, in cells, truncated.
fn vector_map_cell(shape: VectorMapShape, d: vec3<f32>) -> u32 {
    let a = abs(d);
    var face = 0u;
    var uv = vec2<f32>(0.0);
    var largest = 0.0;
    if a.x >= a.y && a.x >= a.z {
        face = select(0u, 1u, d.x < 0.0);
        uv = d.yz;
        largest = a.x;
    } else if a.y >= a.z {
        face = select(2u, 3u, d.y < 0.0);
        uv = d.xz;
        largest = a.y;
    } else {
        face = select(4u, 5u, d.z < 0.0);
        uv = d.xy;
        largest = a.z;
    }
    let n = f32(shape.face_cells);
    let at = clamp(uv * (0.5 * n / largest) + vec2<f32>(0.5 * n), vec2<f32>(0.0), vec2<f32>(n));
    let cell = min(vec2<u32>(at), vec2<u32>(shape.face_cells - 1u));
    return (face * shape.face_cells + cell.y) * shape.face_cells + cell.x;
}

// The pixel of direction d, any length (`direction_to_pixel`): no pixel where d's cell has no
// start (the map does not cover it) or neither start reaches it.
fn vector_map_direction_to_pixel(shape: VectorMapShape, d: vec3<f32>) -> LensPixel {
    let wanted = vector_map_normalised(d);
    if !wanted.valid {
        return no_pixel();
    }
    let start_plus_one = vector_map_index[vector_map_cell(shape, wanted.direction)];
    if start_plus_one == 0u && shape.covers_all != 0u {
        return no_pixel();
    }
    if start_plus_one != 0u {
        let start = start_plus_one - 1u;
        let from_index = vector_map_refine_to(shape, wanted.direction, vec2<f32>(f32(start % shape.width), f32(start / shape.width)));
        if from_index.valid {
            return from_index;
        }
    }
    // The coarse grid's best texel (the last of the best, as the CPU's search keeps).
    var best = -2.0;
    var best_texel = vec2<u32>(0u);
    var found = false;
    let stride = max(shape.coarse_stride, 1u);
    for (var y = 0u; y < shape.height; y += stride) {
        for (var x = 0u; x < shape.width; x += stride) {
            let t = vector_map_texel(shape, x, y);
            if t.w > 0.5 {
                let unit = vector_map_normalised(t.xyz);
                let cosine = select(-2.0, dot(unit.direction, wanted.direction), unit.valid);
                if cosine >= best {
                    best = cosine;
                    best_texel = vec2<u32>(x, y);
                    found = true;
                }
            }
        }
    }
    if !found {
        return no_pixel();
    }
    return vector_map_refine_to(shape, wanted.direction, vec2<f32>(best_texel));
}
