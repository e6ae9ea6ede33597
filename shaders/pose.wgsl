// SPDX-License-Identifier: MIT OR Apache-2.0
// Marker pose for a batch of quads, one invocation per quad, through a parametric lens (any model of shared/lens.wgsl).
//
// Mirrors src/pose/ (checks.rs, closed_form.rs, refine.rs, mod.rs) step for step, in f32:
// corner checks on the sphere, the paper's vanishing directions (eq. 2) oriented from the rays,
// their nearest rotation, rectification to the plane (eq. 5) and the scale from all four sides,
// then Levenberg-Marquardt on the pixel reprojection error for that pose and for its planar flip.
// (The CPU solver starts instead from the two poses of src/pose/tangent_plane.rs, nearer the
// optimum; ported here, that start made this kernel 1.4x slower on lavapipe for the same optimum.)
// CPU twin: src/cpu/pose.rs. Host side: src/gpu/pose.rs. If changing a constant or a step here,
// also change it there and in src/pose/.

#import lens

// This struct must be kept in sync with `PoseParamsGpu` in src/gpu/uniforms.rs.
struct PoseParams {
    lens: Lens,
    marker_width: f32,
    marker_height: f32,
    quad_count: u32,
    // METHOD_REFINED or METHOD_CLOSED_FORM.
    method: u32,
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

// Methods, as `PoseMethod` in src/pose/mod.rs.
const METHOD_REFINED: u32 = 0u;
const METHOD_CLOSED_FORM: u32 = 1u;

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
// STEP_STOP, scaled for f32.
const STEP_STOP: f32 = 1e-6;
// src/pose/mod.rs
const AMBIGUITY_RATIO: f32 = 1.5;
const AMBIGUITY_FLOOR_PX: f32 = 0.05;
const SAME_SOLUTION_DEG: f32 = 0.01;
// src/pose/refine.rs
const ONE_MINIMUM_MAX_DEG: f32 = 10.0;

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

// The rotation of the unit quaternion normalize(w / 2, 1): the LM rotation increment
// (src/pose/refine.rs `cayley` forms the same rotation from (w / 2, 1) without normalising).
fn rotation_from_cayley(w: vec3<f32>) -> mat3x3<f32> {
    let q = normalize(vec4<f32>(w * 0.5, 1.0));
    let x = q.x;
    let y = q.y;
    let z = q.z;
    let s = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + s * z), 2.0 * (x * z - s * y)),
        vec3<f32>(2.0 * (x * y - s * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + s * x)),
        vec3<f32>(2.0 * (x * z + s * y), 2.0 * (y * z - s * x), 1.0 - 2.0 * (x * x + y * y)),
    );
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

// The 6x6 normal equations J^T J, J^T r in 3x3 blocks (w = rotation, t = translation), summed
// corner by corner so that no per-residual arrays are needed.
struct Normal {
    ww: mat3x3<f32>,
    wt: mat3x3<f32>,
    tt: mat3x3<f32>,
    gw: vec3<f32>,
    gt: vec3<f32>,
    error: f32,
    valid: bool,
}

// a b^T: column j is a * b[j].
fn outer(a: vec3<f32>, b: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(a * b.x, a * b.y, a * b.z);
}

fn accumulate(n: ptr<function, Normal>, pose: Pose, object: vec3<f32>, pixel: vec2<f32>) {
    let rotated = pose.r * object;
    let projection = lens_direction_to_pixel_with_jacobian(params.lens, rotated + pose.t);
    if !projection.valid {
        (*n).valid = false;
        return;
    }
    let residual = projection.pixel - pixel;
    (*n).error += dot(residual, residual);
    // Rows of the 2x6 Jacobian: (wx | jx) and (wy | jy), with w = (R P) x j (src/pose/refine.rs).
    let wx = cross(rotated, projection.jx);
    let wy = cross(rotated, projection.jy);
    (*n).ww += outer(wx, wx) + outer(wy, wy);
    (*n).wt += outer(wx, projection.jx) + outer(wy, projection.jy);
    (*n).tt += outer(projection.jx, projection.jx) + outer(projection.jy, projection.jy);
    (*n).gw += wx * residual.x + wy * residual.y;
    (*n).gt += projection.jx * residual.x + projection.jy * residual.y;
}

struct Corners {
    a: vec2<f32>,
    b: vec2<f32>,
    c: vec2<f32>,
    d: vec2<f32>,
}

fn evaluate(pose: Pose, corners: Corners) -> Normal {
    let zero = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    var n = Normal(zero, zero, zero, vec3<f32>(0.0), vec3<f32>(0.0), 0.0, true);
    accumulate(&n, pose, object_point(0u), corners.a);
    accumulate(&n, pose, object_point(1u), corners.b);
    accumulate(&n, pose, object_point(2u), corners.c);
    accumulate(&n, pose, object_point(3u), corners.d);
    return n;
}

// Sum of squared reprojection errors, negative where a corner does not project.
fn reprojection_error(pose: Pose, corners: Corners) -> f32 {
    let pa = lens_direction_to_pixel(params.lens, pose.r * object_point(0u) + pose.t);
    let pb = lens_direction_to_pixel(params.lens, pose.r * object_point(1u) + pose.t);
    let pc = lens_direction_to_pixel(params.lens, pose.r * object_point(2u) + pose.t);
    let pd = lens_direction_to_pixel(params.lens, pose.r * object_point(3u) + pose.t);
    if !(pa.valid && pb.valid && pc.valid && pd.valid) {
        return -1.0;
    }
    let ea = pa.pixel - corners.a;
    let eb = pb.pixel - corners.b;
    let ec = pc.pixel - corners.c;
    let ed = pd.pixel - corners.d;
    return dot(ea, ea) + dot(eb, eb) + dot(ec, ec) + dot(ed, ed);
}

struct Inverse3 {
    m: mat3x3<f32>,
    valid: bool,
}

// Inverse of a symmetric positive-definite 3x3 matrix by its adjugate; invalid unless every
// leading minor is positive (as Cholesky would require).
fn inverse_spd3(m: mat3x3<f32>) -> Inverse3 {
    let c0 = cross(m[1], m[2]);
    let c1 = cross(m[2], m[0]);
    let c2 = cross(m[0], m[1]);
    let det = dot(m[0], c0);
    let minor2 = m[0].x * m[1].y - m[1].x * m[0].y;
    if !(m[0].x > 0.0) || !(minor2 > 0.0) || !(det > 0.0) {
        return Inverse3(m, false);
    }
    return Inverse3(transpose(mat3x3<f32>(c0, c1, c2)) * (1.0 / det), true);
}

fn damp(m: mat3x3<f32>, lambda: f32) -> mat3x3<f32> {
    let d = vec3<f32>(max(m[0].x, 1e-12), max(m[1].y, 1e-12), max(m[2].z, 1e-12)) * lambda;
    return m + mat3x3<f32>(vec3<f32>(d.x, 0.0, 0.0), vec3<f32>(0.0, d.y, 0.0), vec3<f32>(0.0, 0.0, d.z));
}

struct Step {
    w: vec3<f32>,
    t: vec3<f32>,
    valid: bool,
}

// Solves (JtJ + lambda diag(JtJ)) delta = -Jt r by the Schur complement on the translation block:
//   S = Aww - Awt Att^-1 Awt^T,  S dw = -gw + Awt Att^-1 gt,  dt = Att^-1 (-gt - Awt^T dw).
// The CPU twin solves the same system by a 6x6 Cholesky factorisation.
fn damped_step(n: Normal, lambda: f32) -> Step {
    let aww = damp(n.ww, lambda);
    let att = damp(n.tt, lambda);
    let att_inv = inverse_spd3(att);
    if !att_inv.valid {
        return Step(vec3<f32>(0.0), vec3<f32>(0.0), false);
    }
    let k = n.wt * att_inv.m;
    let schur = aww - k * transpose(n.wt);
    let schur_inv = inverse_spd3(schur);
    if !schur_inv.valid {
        return Step(vec3<f32>(0.0), vec3<f32>(0.0), false);
    }
    let dw = schur_inv.m * (-n.gw + k * n.gt);
    let dt = att_inv.m * (-n.gt - transpose(n.wt) * dw);
    return Step(dw, dt, true);
}

struct Refined {
    pose: Pose,
    error: f32,
    iterations: u32,
    valid: bool,
}

fn refine(start: Pose, corners: Corners) -> Refined {
    var pose = start;
    var n = evaluate(pose, corners);
    var out: Refined;
    out.valid = n.valid;
    out.iterations = 0u;
    if !n.valid {
        return out;
    }
    var lambda = INITIAL_LAMBDA;
    var iterations = 0u;
    while iterations < MAX_ITERATIONS && n.error > 0.0 {
        iterations += 1u;
        var improved = false;
        for (var attempt = 0u; attempt < MAX_DAMPING_TRIES; attempt++) {
            let step = damped_step(n, lambda);
            if !step.valid {
                lambda *= 10.0;
                continue;
            }
            let candidate = Pose(rotation_from_cayley(step.w) * pose.r, pose.t + step.t);
            let trial = evaluate(candidate, corners);
            if trial.valid && trial.error < n.error {
                let tiny_step = length(step.w) < STEP_STOP && length(step.t) < STEP_STOP * (1.0 + length(pose.t));
                pose = candidate;
                n = trial;
                lambda = max(lambda * 0.1, 1e-12);
                improved = !tiny_step;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    out.pose = Pose(orthonormalize(pose.r), pose.t);
    out.error = n.error;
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

// Whether two refinements of one marker ended in one minimum, reached twice (src/pose/refine.rs
// `one_minimum`): `first` lies within `last`'s noise ellipsoid, d^2 = D^T JtJ D at most the
// smaller of their squared errors, JtJ at `last`'s pose (evaluated again here; the CPU keeps its
// last linearisation), D = (w, dt) the increment from `last` to `first` (w from the skew part of
// R_f R_l^T), for rotations at most ONE_MINIMUM_MAX_DEG apart.
fn one_minimum(first: Refined, last: Refined, corners: Corners) -> bool {
    if rotation_angle_deg(first.pose.r, last.pose.r) > ONE_MINIMUM_MAX_DEG {
        return false;
    }
    let n = evaluate(last.pose, corners);
    if !n.valid {
        return false;
    }
    let q = first.pose.r * transpose(last.pose.r);
    let w = vec3<f32>(q[1].z - q[2].y, q[2].x - q[0].z, q[0].y - q[1].x) * 0.5;
    let dt = first.pose.t - last.pose.t;
    let d2 = dot(w, n.ww * w) + 2.0 * dot(w, n.wt * dt) + dot(dt, n.tt * dt);
    return d2 <= min(first.error, last.error);
}

// (sine of the spherical angle at q between arcs q-p and q-r, det(p, q, r)).
fn corner_turn(p: vec3<f32>, q: vec3<f32>, r: vec3<f32>) -> vec2<f32> {
    let det = dot(p, cross(q, r));
    return vec2<f32>(abs(det) / (length(cross(q, p)) * length(cross(q, r))), det);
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
    let corners = Corners(quad.ab.xy, quad.ab.zw, quad.cd.xy, quad.cd.zw);

    // Checks, as src/pose/checks.rs. Written out corner by corner: lavapipe keeps small
    // dynamically indexed arrays in memory, which made this kernel several times slower.
    let finite = is_finite(quad.ab.x) && is_finite(quad.ab.y) && is_finite(quad.ab.z) && is_finite(quad.ab.w)
        && is_finite(quad.cd.x) && is_finite(quad.cd.y) && is_finite(quad.cd.z) && is_finite(quad.cd.w);
    if !finite {
        fail(index, STATUS_NON_FINITE, 0u);
        return;
    }
    let ab = distance(corners.a, corners.b);
    let bc = distance(corners.b, corners.c);
    let cd = distance(corners.c, corners.d);
    let da = distance(corners.d, corners.a);
    let ac = distance(corners.a, corners.c);
    let bd = distance(corners.b, corners.d);
    if min(min(min(ab, bc), min(cd, da)), min(ac, bd)) < REPEATED_CORNER_PX {
        fail(index, STATUS_REPEATED, 0u);
        return;
    }
    if min(min(ab, bc), min(cd, da)) < MIN_SIDE_PX {
        fail(index, STATUS_TOO_SMALL, 0u);
        return;
    }
    let ray_a = lens_pixel_to_direction(params.lens, corners.a);
    let ray_b = lens_pixel_to_direction(params.lens, corners.b);
    let ray_c = lens_pixel_to_direction(params.lens, corners.c);
    let ray_d = lens_pixel_to_direction(params.lens, corners.d);
    if !(ray_a.valid && ray_b.valid && ray_c.valid && ray_d.valid) {
        fail(index, STATUS_OUTSIDE_DOMAIN, 0u);
        return;
    }
    let a = ray_a.direction;
    let b = ray_b.direction;
    let c = ray_c.direction;
    let d = ray_d.direction;
    let turn_a = corner_turn(d, a, b);
    let turn_b = corner_turn(a, b, c);
    let turn_c = corner_turn(b, c, d);
    let turn_d = corner_turn(c, d, a);
    if !(min(min(turn_a.x, turn_b.x), min(turn_c.x, turn_d.x)) >= COLLINEAR_SINE) {
        fail(index, STATUS_COLLINEAR, 0u);
        return;
    }
    let sign_sum = sign(turn_a.y) + sign(turn_b.y) + sign(turn_c.y) + sign(turn_d.y);
    if sign_sum == -4.0 {
        fail(index, STATUS_BACK_FACING, 0u);
        return;
    }
    if sign_sum != 4.0 {
        fail(index, STATUS_SELF_INTERSECTING, 0u);
        return;
    }

    // Vanishing directions (eq. 2), oriented from the rays (src/pose/closed_form.rs).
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
    var record: PoseRecord;

    // Nearest rotation, rectification on its normal (eq. 5), scale from all four sides.
    let plus = normalize(x + y);
    let minus = normalize(x - y);
    let rx = (plus + minus) * 0.70710678;
    let ry = (plus - minus) * 0.70710678;
    let rotation = mat3x3<f32>(rx, ry, cross(rx, ry));
    // The paper as written rectifies on its own Z = X x Y and scales by side AB alone (eq. 5, 7).
    let closed_form = params.method == METHOD_CLOSED_FORM;
    let normal = select(rotation[2], normalize(cross(x, y)), closed_form);
    let numerator = dot(c, normal);
    let ratios = numerator / vec4<f32>(dot(a, normal), dot(b, normal), dot(c, normal), dot(d, normal));
    if !all(ratios > vec4<f32>(0.0)) || !(is_finite(ratios.x) && is_finite(ratios.y) && is_finite(ratios.z) && is_finite(ratios.w)) {
        fail(index, STATUS_EDGE_ON, 0u);
        return;
    }
    let pa = a * ratios.x;
    let pb = b * ratios.y;
    let pc = c * ratios.z;
    let pd = d * ratios.w;
    // Least-squares scale over the sides AB, BC, CD, DA (true lengths w, h, w, h).
    let sides = vec4<f32>(length(pb - pa), length(pc - pb), length(pd - pc), length(pa - pd));
    let truth = vec4<f32>(params.marker_width, params.marker_height, params.marker_width, params.marker_height);
    let side_scale = select(dot(truth, sides) / dot(sides, sides), params.marker_width / sides.x, closed_form);
    let centre = (pa + pb + pc + pd) * (side_scale * 0.25);
    let start = Pose(rotation, centre);
    if closed_form {
        let error = reprojection_error(start, corners);
        let nan = bitcast<f32>(0x7fc00000u);
        let rows = write_pose_rows(start);
        record.best_row0 = rows[0];
        record.best_row1 = rows[1];
        record.best_row2 = rows[2];
        record.fit = vec4<f32>(select(nan, sqrt(error * 0.25), error >= 0.0), 0.0, vanishing_angle, 0.0);
        record.info = vec4<u32>(STATUS_OK, 0u, 0u, 0u);
        records[index] = record;
        return;
    }

    // Refinement of the start and of its flip; the better first.
    let first = refine(start, corners);
    if !first.valid {
        fail(index, STATUS_REFINEMENT_FAILED, 0u);
        return;
    }
    var best = first;
    var second = first;
    var has_second = false;
    let flipped = flip(first.pose);
    if flipped.valid {
        let other = refine(flipped.pose, corners);
        if other.valid {
            // The better of the two is the best, one solution or two (as the CPU's).
            if other.error < first.error {
                best = other;
                second = first;
            } else {
                second = other;
            }
            has_second = rotation_angle_deg(other.pose.r, first.pose.r) > SAME_SOLUTION_DEG
                && !one_minimum(first, other, corners);
        }
    }
    let best_rms = sqrt(best.error * 0.25);
    let second_rms = select(0.0, sqrt(second.error * 0.25), has_second);
    let ambiguous = has_second && second_rms <= AMBIGUITY_RATIO * best_rms + AMBIGUITY_FLOOR_PX;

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
