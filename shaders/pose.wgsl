// SPDX-License-Identifier: MIT OR Apache-2.0
// Marker pose for a batch of quads, one invocation per quad, through a universal lens.
//
// Mirrors src/pose/ (checks.rs, closed_form.rs, refine.rs, mod.rs) step for step, in f32:
// corner checks on the sphere, the paper's vanishing directions (eq. 2) oriented from the rays,
// their nearest rotation, rectification to the plane (eq. 5) and the scale from all four sides,
// then Levenberg-Marquardt on the pixel reprojection error for that pose and for its planar flip.
// CPU twin: src/cpu/pose.rs. Host side: src/gpu/pose.rs. If changing a constant or a step here,
// also change it there and in src/pose/.

#import universal_lens

// This struct must be kept in sync with `PoseParamsGpu` in src/gpu/uniforms.rs.
struct PoseParams {
    lens: UniversalLens,
    marker_width: f32,
    marker_height: f32,
    quad_count: u32,
    pad0: u32,
}

// One quad's corners A, B, C, D: (ax, ay, bx, by), (cx, cy, dx, dy).
// This struct must be kept in sync with `QuadGpu` in src/gpu/uniforms.rs.
struct Quad {
    ab: vec4<f32>,
    cd: vec4<f32>,
}

// This struct must be kept in sync with `PoseRecordGpu` in src/gpu/uniforms.rs.
struct PoseRecord {
    // Rows of [R | t] of the best solution, then of the second (the refined flip).
    best_row0: vec4<f32>,
    best_row1: vec4<f32>,
    best_row2: vec4<f32>,
    second_row0: vec4<f32>,
    second_row1: vec4<f32>,
    second_row2: vec4<f32>,
    // (best RMS px, second RMS px, angle between the vanishing directions in degrees, 0)
    fit: vec4<f32>,
    // (status, LM iterations of the best, flags: 1 ambiguous | 2 has second, corner index)
    info: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: PoseParams;
@group(0) @binding(1) var<storage, read> quads: array<Quad>;
@group(0) @binding(2) var<storage, read_write> records: array<PoseRecord>;

// Status codes, as `GpuPoseStatus` in src/gpu/pose.rs.
const STATUS_OK: u32 = 0u;
const STATUS_NON_FINITE: u32 = 1u;
const STATUS_REPEATED: u32 = 2u;
const STATUS_TOO_SMALL: u32 = 3u;
const STATUS_OUTSIDE_DOMAIN: u32 = 4u;
const STATUS_COLLINEAR: u32 = 5u;
const STATUS_SELF_INTERSECTING: u32 = 6u;
const STATUS_BACK_FACING: u32 = 7u;
const STATUS_EDGE_ON: u32 = 8u;
const STATUS_REFINEMENT_FAILED: u32 = 9u;

// src/pose/checks.rs
const REPEATED_CORNER_PX: f32 = 1e-6;
const MIN_SIDE_PX: f32 = 2.0;
const COLLINEAR_SINE: f32 = 1e-6;
// src/pose/closed_form.rs (scaled for f32)
const EDGE_ON_EPSILON: f32 = 1e-7;
// src/pose/refine.rs
const MAX_ITERATIONS: u32 = 20u;
const INITIAL_LAMBDA: f32 = 1e-3;
const MAX_DAMPING_TRIES: u32 = 10u;
// src/pose/mod.rs
const AMBIGUITY_RATIO: f32 = 1.5;
const AMBIGUITY_FLOOR_PX: f32 = 0.05;
const SAME_SOLUTION_DEG: f32 = 0.01;

struct Pose {
    r: mat3x3<f32>,
    t: vec3<f32>,
}

fn object_point(i: u32) -> vec3<f32> {
    let w = params.marker_width * 0.5;
    let h = params.marker_height * 0.5;
    switch i {
        case 0u: { return vec3<f32>(-w, h, 0.0); }
        case 1u: { return vec3<f32>(w, h, 0.0); }
        case 2u: { return vec3<f32>(w, -h, 0.0); }
        default: { return vec3<f32>(-w, -h, 0.0); }
    }
}

fn is_finite(v: f32) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) != 0x7f800000u;
}

// exp([w]x) by Rodrigues' formula.
fn rotation_from_vector(w: vec3<f32>) -> mat3x3<f32> {
    let angle = length(w);
    let k = select(vec3<f32>(0.0), w / angle, angle > 0.0);
    let kx = mat3x3<f32>(vec3<f32>(0.0, k.z, -k.y), vec3<f32>(-k.z, 0.0, k.x), vec3<f32>(k.y, -k.x, 0.0));
    let identity = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    return identity + kx * sin(angle) + (kx * kx) * (1.0 - cos(angle));
}

fn orthonormalize(r: mat3x3<f32>) -> mat3x3<f32> {
    let x = normalize(r[0]);
    let y = normalize(r[1] - x * dot(x, r[1]));
    return mat3x3<f32>(x, y, cross(x, y));
}

// Angle in degrees between two rotations, from |R1 - R2|_F = 2 sqrt(2) sin(angle / 2), which
// stays accurate for small angles in f32.
fn rotation_angle_deg(a: mat3x3<f32>, b: mat3x3<f32>) -> f32 {
    let d0 = a[0] - b[0];
    let d1 = a[1] - b[1];
    let d2 = a[2] - b[2];
    let frobenius = sqrt(dot(d0, d0) + dot(d1, d1) + dot(d2, d2));
    return degrees(2.0 * asin(min(frobenius / (2.0 * sqrt(2.0)), 1.0)));
}

struct Evaluation {
    residual: array<f32, 8>,
    jacobian: array<array<f32, 6>, 8>,
    error: f32,
    valid: bool,
}

fn evaluate(pose: Pose, pixels: array<vec2<f32>, 4>) -> Evaluation {
    var e: Evaluation;
    e.valid = true;
    e.error = 0.0;
    var corners = pixels;
    for (var i = 0u; i < 4u; i++) {
        let rotated = pose.r * object_point(i);
        let projection = universal_direction_to_pixel_with_jacobian(params.lens, rotated + pose.t);
        if !projection.valid {
            e.valid = false;
            return e;
        }
        let residual = projection.pixel - corners[i];
        e.residual[2u * i] = residual.x;
        e.residual[2u * i + 1u] = residual.y;
        e.error += dot(residual, residual);
        let wx = cross(rotated, projection.jx);
        let wy = cross(rotated, projection.jy);
        e.jacobian[2u * i] = array<f32, 6>(wx.x, wx.y, wx.z, projection.jx.x, projection.jx.y, projection.jx.z);
        e.jacobian[2u * i + 1u] = array<f32, 6>(wy.x, wy.y, wy.z, projection.jy.x, projection.jy.y, projection.jy.z);
    }
    return e;
}

struct Step {
    delta: array<f32, 6>,
    valid: bool,
}

// Cholesky solve of the 6x6 system a x = b.
fn solve6(a_in: array<array<f32, 6>, 6>, b: array<f32, 6>) -> Step {
    var a = a_in;
    var l: array<array<f32, 6>, 6>;
    var out: Step;
    out.valid = false;
    for (var i = 0u; i < 6u; i++) {
        for (var j = 0u; j <= i; j++) {
            var sum = a[i][j];
            for (var k = 0u; k < j; k++) {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(sum > 0.0) {
                    return out;
                }
                l[i][i] = sqrt(sum);
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    var rhs = b;
    var y: array<f32, 6>;
    for (var i = 0u; i < 6u; i++) {
        var sum = rhs[i];
        for (var k = 0u; k < i; k++) {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    for (var ii = 0u; ii < 6u; ii++) {
        let i = 5u - ii;
        var sum = y[i];
        for (var k = i + 1u; k < 6u; k++) {
            sum -= l[k][i] * out.delta[k];
        }
        out.delta[i] = sum / l[i][i];
    }
    out.valid = true;
    return out;
}

struct Refined {
    pose: Pose,
    error: f32,
    iterations: u32,
    valid: bool,
}

fn refine(start: Pose, pixels: array<vec2<f32>, 4>) -> Refined {
    var pose = start;
    var e = evaluate(pose, pixels);
    var out: Refined;
    out.valid = e.valid;
    out.iterations = 0u;
    if !e.valid {
        return out;
    }
    var lambda = INITIAL_LAMBDA;
    var iterations = 0u;
    while iterations < MAX_ITERATIONS && e.error > 0.0 {
        iterations += 1u;
        var normal: array<array<f32, 6>, 6>;
        var gradient: array<f32, 6>;
        for (var r = 0u; r < 8u; r++) {
            for (var a = 0u; a < 6u; a++) {
                gradient[a] += e.jacobian[r][a] * e.residual[r];
                for (var b = 0u; b < 6u; b++) {
                    normal[a][b] += e.jacobian[r][a] * e.jacobian[r][b];
                }
            }
        }
        var improved = false;
        for (var attempt = 0u; attempt < MAX_DAMPING_TRIES; attempt++) {
            var damped = normal;
            var rhs: array<f32, 6>;
            for (var a = 0u; a < 6u; a++) {
                damped[a][a] += lambda * max(normal[a][a], 1e-12);
                rhs[a] = -gradient[a];
            }
            let step = solve6(damped, rhs);
            if !step.valid {
                lambda *= 10.0;
                continue;
            }
            let omega = vec3<f32>(step.delta[0], step.delta[1], step.delta[2]);
            let candidate = Pose(rotation_from_vector(omega) * pose.r, pose.t + vec3<f32>(step.delta[3], step.delta[4], step.delta[5]));
            let trial = evaluate(candidate, pixels);
            if trial.valid && trial.error < e.error {
                pose = candidate;
                e = trial;
                lambda = max(lambda * 0.1, 1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    out.pose = Pose(orthonormalize(pose.r), pose.t);
    out.error = e.error;
    out.iterations = iterations;
    return out;
}

// The planar flip: the normal reflected about the line of sight to the marker's centre.
struct Flip {
    pose: Pose,
    valid: bool,
}

fn flip(pose: Pose) -> Flip {
    let sight = normalize(pose.t);
    let normal = pose.r[2];
    let reflected = normalize(2.0 * dot(normal, sight) * sight - normal);
    let axis = cross(normal, reflected);
    let s = length(axis);
    if s < 1e-6 {
        return Flip(pose, false);
    }
    let turn = rotation_from_vector(axis / s * precise_atan2(s, dot(normal, reflected)));
    return Flip(Pose(turn * pose.r, pose.t), true);
}

fn fail(index: u32, status: u32, corner: u32) {
    var record: PoseRecord;
    record.info = vec4<u32>(status, 0u, 0u, corner);
    records[index] = record;
}

fn write_pose_rows(pose: Pose) -> array<vec4<f32>, 3> {
    // Row i of [R | t]: (R[0][i], R[1][i], R[2][i], t[i]) since WGSL matrices are column-major.
    return array<vec4<f32>, 3>(
        vec4<f32>(pose.r[0].x, pose.r[1].x, pose.r[2].x, pose.t.x),
        vec4<f32>(pose.r[0].y, pose.r[1].y, pose.r[2].y, pose.t.y),
        vec4<f32>(pose.r[0].z, pose.r[1].z, pose.r[2].z, pose.t.z),
    );
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let index = id.x;
    if index >= params.quad_count {
        return;
    }
    let quad = quads[index];
    var pixels = array<vec2<f32>, 4>(quad.ab.xy, quad.ab.zw, quad.cd.xy, quad.cd.zw);

    // Checks, as src/pose/checks.rs.
    for (var i = 0u; i < 4u; i++) {
        if !is_finite(pixels[i].x) || !is_finite(pixels[i].y) {
            fail(index, STATUS_NON_FINITE, i);
            return;
        }
    }
    for (var i = 0u; i < 4u; i++) {
        for (var j = i + 1u; j < 4u; j++) {
            if distance(pixels[i], pixels[j]) < REPEATED_CORNER_PX {
                fail(index, STATUS_REPEATED, i);
                return;
            }
        }
    }
    for (var i = 0u; i < 4u; i++) {
        if distance(pixels[i], pixels[(i + 1u) % 4u]) < MIN_SIDE_PX {
            fail(index, STATUS_TOO_SMALL, i);
            return;
        }
    }
    var rays: array<vec3<f32>, 4>;
    for (var i = 0u; i < 4u; i++) {
        let ray = universal_pixel_to_direction(params.lens, pixels[i]);
        if !ray.valid {
            fail(index, STATUS_OUTSIDE_DOMAIN, i);
            return;
        }
        rays[i] = ray.direction;
    }
    var sign_sum = 0;
    for (var i = 0u; i < 4u; i++) {
        let p = rays[(i + 3u) % 4u];
        let q = rays[i];
        let r = rays[(i + 1u) % 4u];
        let det = dot(p, cross(q, r));
        let sine = abs(det) / (length(cross(q, p)) * length(cross(q, r)));
        if !(sine >= COLLINEAR_SINE) {
            fail(index, STATUS_COLLINEAR, i);
            return;
        }
        sign_sum += select(-1, 1, det > 0.0);
    }
    if sign_sum == -4 {
        fail(index, STATUS_BACK_FACING, 0u);
        return;
    }
    if sign_sum != 4 {
        fail(index, STATUS_SELF_INTERSECTING, 0u);
        return;
    }

    // Vanishing directions (eq. 2), oriented from the rays (src/pose/closed_form.rs).
    let a = rays[0];
    let b = rays[1];
    let c = rays[2];
    let d = rays[3];
    var x = cross(cross(a, b), cross(c, d));
    var y = cross(cross(a, d), cross(c, b));
    let scale = length(cross(a, b)) * length(cross(c, d)) + length(cross(a, d)) * length(cross(c, b));
    if length(x) <= EDGE_ON_EPSILON * scale || length(y) <= EDGE_ON_EPSILON * scale {
        fail(index, STATUS_EDGE_ON, 0u);
        return;
    }
    x = normalize(x);
    y = normalize(y);
    if dot(cross(a, x), cross(a, b)) < 0.0 {
        x = -x;
    }
    if dot(cross(d, y), cross(d, a)) < 0.0 {
        y = -y;
    }
    let vanishing_angle = degrees(precise_atan2(length(cross(x, y)), dot(x, y)));

    // Nearest rotation, rectification on its normal (eq. 5), scale from all four sides.
    let plus = normalize(x + y);
    let minus = normalize(x - y);
    let rx = (plus + minus) * 0.70710678;
    let ry = (plus - minus) * 0.70710678;
    let rotation = mat3x3<f32>(rx, ry, cross(rx, ry));
    let normal = rotation[2];
    var on_plane: array<vec3<f32>, 4>;
    let numerator = dot(c, normal);
    for (var i = 0u; i < 4u; i++) {
        let ratio = numerator / dot(rays[i], normal);
        if !(ratio > 0.0) || !is_finite(ratio) {
            fail(index, STATUS_EDGE_ON, i);
            return;
        }
        on_plane[i] = rays[i] * ratio;
    }
    var fit_num = 0.0;
    var fit_den = 0.0;
    for (var i = 0u; i < 4u; i++) {
        let side = length(on_plane[(i + 1u) % 4u] - on_plane[i]);
        let truth = select(params.marker_height, params.marker_width, i % 2u == 0u);
        fit_num += truth * side;
        fit_den += side * side;
    }
    let centre = (on_plane[0] + on_plane[1] + on_plane[2] + on_plane[3]) * (fit_num / fit_den * 0.25);
    let start = Pose(rotation, centre);

    // Refinement of the start and of its flip; the better first.
    let first = refine(start, pixels);
    if !first.valid {
        fail(index, STATUS_REFINEMENT_FAILED, 0u);
        return;
    }
    var best = first;
    var second = first;
    var has_second = false;
    let flipped = flip(first.pose);
    if flipped.valid {
        let other = refine(flipped.pose, pixels);
        if other.valid && rotation_angle_deg(other.pose.r, first.pose.r) > SAME_SOLUTION_DEG {
            has_second = true;
            if other.error < first.error {
                best = other;
                second = first;
            } else {
                second = other;
            }
        }
    }
    let best_rms = sqrt(best.error * 0.25);
    let second_rms = select(0.0, sqrt(second.error * 0.25), has_second);
    let ambiguous = has_second && second_rms <= AMBIGUITY_RATIO * best_rms + AMBIGUITY_FLOOR_PX;

    var record: PoseRecord;
    let best_rows = write_pose_rows(best.pose);
    record.best_row0 = best_rows[0];
    record.best_row1 = best_rows[1];
    record.best_row2 = best_rows[2];
    if has_second {
        let second_rows = write_pose_rows(second.pose);
        record.second_row0 = second_rows[0];
        record.second_row1 = second_rows[1];
        record.second_row2 = second_rows[2];
    }
    record.fit = vec4<f32>(best_rms, second_rms, vanishing_angle, 0.0);
    record.info = vec4<u32>(STATUS_OK, best.iterations, select(0u, 1u, ambiguous) | select(0u, 2u, has_second), 0u);
    records[index] = record;
}
