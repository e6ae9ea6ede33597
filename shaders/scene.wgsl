// SPDX-License-Identifier: MIT OR Apache-2.0
// Renders a test scene through any view, N x N rays a pixel: `room`, a 4 m cube room around the
// camera, each wall tinted and covered in a smooth checker (period 0.5 m), with a 0.6 m square
// marker (black border, a 4 x 4 code of black and white cells) on the front wall (z = +2 m);
// `markers`, the room with a marker on each wall; `walls`, the room without markers; `checker`,
// sharp 10-degree cells of longitude and latitude. The markers (the walls' and any placed ones)
// come in a buffer: cards of (N + 2 + 2m) cells across, an N x N code in a black border in a white
// margin of m cells, seen from the front only, the nearest one before the wall winning. Ground
// truth for rendering tests, detection tests, reprojection tests and the demo.
//
// CPU twin: src/cpu/scene.rs (also its definition of the scene). Host side: src/gpu/scene.rs.

#import lens

// This struct must be kept in sync with `SceneParamsGpu` in src/gpu/uniforms.rs.
struct SceneParams {
    view_lens: Lens,
    // Rows of R: world (room) ray = R * view ray; w unused.
    row0: vec4<f32>,
    row1: vec4<f32>,
    row2: vec4<f32>,
    // Camera position in the room, metres; w unused.
    camera: vec4<f32>,
    output_size: vec2<u32>,
    // 0 lens view (any model), 1 equirectangular.
    view_kind: u32,
    // 0 room, 1 markers, 2 checker, 3 walls (`SceneKind` in scene.rs).
    scene_kind: u32,
    // N: N x N rays a pixel.
    supersample: u32,
    // Markers in `markers` (the buffer holds at least one, unused when this is 0).
    marker_count: u32,
    pad1: u32,
    pad2: u32,
}

// A marker card. This struct must be kept in sync with `SceneMarkerGpu` in src/gpu/uniforms.rs.
struct SceneMarker {
    // Its x axis in the room; w: half the black square's side, metres.
    x_axis: vec4<f32>,
    // Down its face (−y of its pose); w: white margin cells.
    y_down: vec4<f32>,
    // Out of its face, towards whoever sees it; w: data cells per side, N.
    out: vec4<f32>,
    // Its centre in the room, metres; w unused.
    centre: vec4<f32>,
    // Data cells row-major from the top-left, cell i at bit i % 32 of word i / 32; 1 = white.
    bits: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: SceneParams;
@group(0) @binding(1) var<storage, read_write> output_pixels: array<u32>;
@group(0) @binding(2) var<storage, read> markers: array<SceneMarker>;

const PI: f32 = 3.14159265358979;
const ROOM_HALF: f32 = 2.0;
const CHECKER_PERIOD: f32 = 0.5;
const CHECKER_CELL_DEG: f32 = 10.0;

// How far past the wall a card on it still wins (relative to the ray's length to the wall).
const ON_WALL: f32 = 1e-5;

// The shade of marker card `k` at `m` on its plane (along x, down its face, from its centre), or
// -1 off the card.
fn card_shade(k: u32, m: vec2<f32>) -> f32 {
    let marker = markers[k];
    let n = i32(marker.out.w);
    let margin = i32(marker.y_down.w);
    let across = n + 2 + 2 * margin;
    let half_card = marker.x_axis.w * f32(across) / f32(n + 2);
    if abs(m.x) >= half_card || abs(m.y) >= half_card {
        return -1.0;
    }
    let cell = vec2<i32>(floor((m + vec2<f32>(half_card)) / (2.0 * half_card) * f32(across))) - vec2<i32>(margin);
    if cell.x < 0 || cell.y < 0 || cell.x > n + 1 || cell.y > n + 1 {
        return 0.95;
    }
    if cell.x == 0 || cell.y == 0 || cell.x == n + 1 || cell.y == n + 1 {
        return 0.05;
    }
    let bit = u32((cell.y - 1) * n + (cell.x - 1));
    let word = select(marker.bits.x, marker.bits.y, bit >= 32u);
    return select(0.05, 0.95, ((word >> (bit % 32u)) & 1u) == 1u);
}

// The shade of the nearest card along the ray before `wall_t`, or -1 where there is none.
fn nearest_card(o: vec3<f32>, d: vec3<f32>, wall_t: f32) -> f32 {
    var nearest_t = wall_t * (1.0 + ON_WALL);
    var shade = -1.0;
    for (var k = 0u; k < params.marker_count; k++) {
        let marker = markers[k];
        let facing = dot(d, marker.out.xyz);
        if facing >= 0.0 {
            continue;
        }
        let t = dot(marker.centre.xyz - o, marker.out.xyz) / facing;
        if t <= 0.0 || t > nearest_t {
            continue;
        }
        let offset = o + d * t - marker.centre.xyz;
        let s = card_shade(k, vec2<f32>(dot(offset, marker.x_axis.xyz), dot(offset, marker.y_down.xyz)));
        if s >= 0.0 {
            nearest_t = t;
            shade = s;
        }
    }
    return shade;
}

fn wall_tint(face: u32) -> vec3<f32> {
    switch face {
        case 0u: { return vec3<f32>(0.95, 0.55, 0.45); }   // +x
        case 1u: { return vec3<f32>(0.45, 0.85, 0.55); }   // -x
        case 2u: { return vec3<f32>(0.75, 0.75, 0.75); }   // +y (floor, y down)
        case 3u: { return vec3<f32>(0.55, 0.65, 0.95); }   // -y (ceiling)
        case 4u: { return vec3<f32>(0.95, 0.9, 0.6); }     // +z (front)
        default: { return vec3<f32>(0.8, 0.6, 0.9); }      // -z (back)
    }
}

// Colour of the checker scene along unit ray d.
fn checker_colour(d: vec3<f32>) -> vec3<f32> {
    // atan2 for both angles: well conditioned at the poles, where asin(-y) is not.
    let lon = degrees(precise_atan2(d.x, d.z));
    let lat = degrees(precise_atan2(-d.y, length(d.xz)));
    let parity = i32(floor(lon / CHECKER_CELL_DEG) + floor(lat / CHECKER_CELL_DEG));
    return vec3<f32>(select(0.9, 0.1, (parity & 1) == 0));
}

// Colour seen along unit ray d from point o inside the room, with the scene's markers.
fn scene_colour(o: vec3<f32>, d: vec3<f32>) -> vec3<f32> {
    let bounds = select(vec3<f32>(-ROOM_HALF), vec3<f32>(ROOM_HALF), d > vec3<f32>(0.0));
    let t = (bounds - o) / d;
    var hit_t = t.x;
    var axis = 0u;
    if t.y < hit_t {
        hit_t = t.y;
        axis = 1u;
    }
    if t.z < hit_t {
        hit_t = t.z;
        axis = 2u;
    }
    let p = o + d * hit_t;
    var uv = p.yz;
    var positive = d.x > 0.0;
    if axis == 1u {
        uv = p.xz;
        positive = d.y > 0.0;
    } else if axis == 2u {
        uv = p.xy;
        positive = d.z > 0.0;
    }
    let face = axis * 2u + select(1u, 0u, positive);
    let shade = nearest_card(o, d, hit_t);
    if shade >= 0.0 {
        return vec3<f32>(shade);
    }
    let wave = sin(2.0 * PI * uv.x / CHECKER_PERIOD) * sin(2.0 * PI * uv.y / CHECKER_PERIOD);
    return wall_tint(face) * (0.6 + 0.35 * wave);
}

// The view's ray of pixel position `pixel`, turned into the room.
fn room_ray(pixel: vec2<f32>) -> LensRay {
    var ray = LensRay(vec3<f32>(0.0), false);
    if params.view_kind == 1u {
        let lon = ((pixel.x + 0.5) / f32(params.output_size.x) * 2.0 - 1.0) * PI;
        let lat = (0.5 - (pixel.y + 0.5) / f32(params.output_size.y)) * PI;
        ray = LensRay(vec3<f32>(cos(lat) * sin(lon), -sin(lat), cos(lat) * cos(lon)), true);
    } else {
        ray = lens_pixel_to_direction(params.view_lens, pixel);
    }
    let d = ray.direction;
    ray.direction = normalize(vec3<f32>(dot(params.row0.xyz, d), dot(params.row1.xyz, d), dot(params.row2.xyz, d)));
    return ray;
}

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= params.output_size.x || id.y >= params.output_size.y {
        return;
    }
    let n = max(params.supersample, 1u);
    var sum = vec3<f32>(0.0);
    var inside = 0u;
    for (var j = 0u; j < n; j++) {
        for (var i = 0u; i < n; i++) {
            let offset = (vec2<f32>(f32(i), f32(j)) + 0.5) / f32(n) - 0.5;
            let ray = room_ray(vec2<f32>(id.xy) + offset);
            if ray.valid {
                if params.scene_kind == 2u {
                    sum += checker_colour(ray.direction);
                } else {
                    sum += scene_colour(params.camera.xyz, ray.direction);
                }
                inside += 1u;
            }
        }
    }
    // Colour averaged over the rays inside the view's domain, alpha their share.
    var colour = vec4<f32>(0.0);
    if inside > 0u {
        colour = vec4<f32>(sum / f32(inside), f32(inside) / f32(n * n));
    }
    output_pixels[id.y * params.output_size.x + id.x] = pack4x8unorm(colour);
}
