// SPDX-License-Identifier: MIT OR Apache-2.0
// Brown-Conrady distortion with OpenCV's rational and thin-prism terms, of a normalised point.
//
// Mirror of src/lens/models/brown_conrady.rs (the f64 oracle); if changing one, also change the
// other. Coefficients in OpenCV's order, three vec4s: (k1 k2 p1 p2) (k3 k4 k5 k6) (s1 s2 s3 s4).
//   radial = (1 + k1 r2 + k2 r4 + k3 r6) / (1 + k4 r2 + k5 r4 + k6 r6)
//   xd = x radial + 2 p1 x y + p2 (r2 + 2 x2) + s1 r2 + s2 r4
//   yd = y radial + p1 (r2 + 2 y2) + 2 p2 x y + s3 r2 + s4 r4
// Domain: undistorted radius below `radius_limit` (computed on the host, where the radial image
// stops growing). The inverse: a monotone radial solve, then Newton in 2-D; invalid where it
// does not converge to f32 rounding. The f64 twin goes further near the fold (a line search and
// further starts inside it); the two agree on every test lens (tests/gpu_vs_cpu.rs), and a
// point the twin recovers only from those extra starts would be invalid here.

#import lens_types

struct BrownConrady {
    a: vec4<f32>,
    b: vec4<f32>,
    c: vec4<f32>,
    radius_limit: f32,
}

struct Distorted {
    point: vec2<f32>,
    // Columns d/dx, d/dy.
    dx: vec2<f32>,
    dy: vec2<f32>,
}

// (radial factor, its derivative in r2) at r2 = s.
fn brown_conrady_radial(bc: BrownConrady, s: f32) -> vec2<f32> {
    let num = 1.0 + s * (bc.a.x + s * (bc.a.y + s * bc.b.x));
    let den = 1.0 + s * (bc.b.y + s * (bc.b.z + s * bc.b.w));
    let d_num = bc.a.x + s * (2.0 * bc.a.y + 3.0 * s * bc.b.x);
    let d_den = bc.b.y + s * (2.0 * bc.b.z + 3.0 * s * bc.b.w);
    return vec2<f32>(num / den, (d_num * den - num * d_den) / (den * den));
}

fn brown_conrady_distort(bc: BrownConrady, p: vec2<f32>) -> Distorted {
    let p1 = bc.a.z;
    let p2 = bc.a.w;
    let x = p.x;
    let y = p.y;
    let s = x * x + y * y;
    let radial = brown_conrady_radial(bc, s);
    let point = vec2<f32>(
        x * radial.x + 2.0 * p1 * x * y + p2 * (s + 2.0 * x * x) + bc.c.x * s + bc.c.y * s * s,
        y * radial.x + p1 * (s + 2.0 * y * y) + 2.0 * p2 * x * y + bc.c.z * s + bc.c.w * s * s,
    );
    let prism_x = bc.c.x + 2.0 * bc.c.y * s;
    let prism_y = bc.c.z + 2.0 * bc.c.w * s;
    let dxd_dx = radial.x + 2.0 * x * x * radial.y + 2.0 * p1 * y + 6.0 * p2 * x + 2.0 * prism_x * x;
    let dxd_dy = 2.0 * x * y * radial.y + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * prism_x * y;
    let dyd_dx = 2.0 * x * y * radial.y + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * prism_y * x;
    let dyd_dy = radial.x + 2.0 * y * y * radial.y + 6.0 * p1 * y + 2.0 * p2 * x + 2.0 * prism_y * y;
    return Distorted(point, vec2<f32>(dxd_dx, dyd_dx), vec2<f32>(dxd_dy, dyd_dy));
}

// The distorted point of p, valid inside the domain.
fn brown_conrady_forward(bc: BrownConrady, p: vec2<f32>) -> LensPixel {
    if length(p) >= bc.radius_limit {
        return no_pixel();
    }
    return LensPixel(brown_conrady_distort(bc, p).point, true);
}

// The undistorted point whose image is m, valid where found inside the domain.
fn brown_conrady_inverse(bc: BrownConrady, m: vec2<f32>) -> LensPixel {
    let wanted = length(m);
    if wanted == 0.0 {
        return LensPixel(vec2<f32>(0.0), true);
    }
    // Radial start: r with r radial(r2) = |m|, safeguarded Newton on [0, radius_limit].
    var lo = 0.0;
    var hi = min(bc.radius_limit, 1.0e4);
    var r = min(wanted, hi);
    for (var i = 0; i < 24; i++) {
        let radial = brown_conrady_radial(bc, r * r);
        let f = r * radial.x - wanted;
        if abs(f) <= 1.0e-7 * max(wanted, 1.0) {
            break;
        }
        if f > 0.0 {
            hi = r;
        } else {
            lo = r;
        }
        let slope = radial.x + 2.0 * r * r * radial.y;
        let next = r - f / slope;
        if next >= lo && next <= hi {
            r = next;
        } else {
            r = 0.5 * (lo + hi);
        }
    }
    var p = m * (r / wanted);
    for (var i = 0; i < 6; i++) {
        let d = brown_conrady_distort(bc, p);
        let e = d.point - m;
        let det = d.dx.x * d.dy.y - d.dy.x * d.dx.y;
        if det == 0.0 {
            return no_pixel();
        }
        // Inverse of the 2x2 [dx dy] applied to e.
        p -= vec2<f32>(d.dy.y * e.x - d.dy.x * e.y, -d.dx.y * e.x + d.dx.x * e.y) / det;
    }
    let residual = length(brown_conrady_distort(bc, p).point - m);
    let valid = residual <= 4.0e-6 * max(wanted, 1.0) && length(p) < bc.radius_limit;
    return LensPixel(select(vec2<f32>(0.0), p, valid), valid);
}
