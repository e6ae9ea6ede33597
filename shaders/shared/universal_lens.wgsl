// SPDX-License-Identifier: MIT OR Apache-2.0
// Fober's universal perspective model (paper convention: k = +1 rectilinear), pixel -> direction.
//
// Mirror of src/lens/universal.rs (the f64 oracle); if changing one, also change the other.
// Frames: OpenCV pixels (centre of the top-left pixel is (0, 0)), OpenCV camera (x right,
// y down, z forward). Radii and focal length in pixels.
//
//   k > 0: theta = atan(k r / f) / k
//   k = 0: theta = r / f
//   k < 0: theta = asin(|k| r / f) / |k|     (invalid where |k| r / f > 1)
//   v = (sin(theta) d / r, cos(theta)), d = pixel - c, r = |d|; v = (0, 0, 1) at r = 0.
// atan and asin come from precise_math (WGSL's built-ins are too loose for 1e-6 rad).

#import precise_math
#import lens_types

// This struct must be kept in sync with `UniversalLensGpu` in src/gpu/uniforms.rs.
struct UniversalLens {
    k: f32,
    focal_px: f32,
    cx: f32,
    cy: f32,
    // Domain bound min(pi / (2 |k|), pi); inclusive != 0 when theta_max itself is valid.
    theta_max: f32,
    theta_max_inclusive: u32,
    width: u32,
    height: u32,
}

struct LensAngle {
    theta: f32,
    valid: bool,
}

fn universal_admits_theta(lens: UniversalLens, theta: f32) -> bool {
    if theta < 0.0 {
        return false;
    }
    if lens.theta_max_inclusive != 0u {
        return theta <= lens.theta_max;
    }
    return theta < lens.theta_max;
}

fn universal_theta_of_radius(lens: UniversalLens, radius_px: f32) -> LensAngle {
    let r = radius_px / lens.focal_px;
    var theta = r;
    if lens.k > 0.0 {
        theta = precise_atan(lens.k * r) / lens.k;
    } else if lens.k < 0.0 {
        let s = -lens.k * r;
        if s > 1.0 {
            return LensAngle(0.0, false);
        }
        theta = precise_asin(s) / -lens.k;
    }
    return LensAngle(theta, universal_admits_theta(lens, theta));
}

fn universal_pixel_to_direction(lens: UniversalLens, pixel: vec2<f32>) -> LensRay {
    let offset = pixel - vec2<f32>(lens.cx, lens.cy);
    if lens.k == 1.0 {
        // Rectilinear: exactly normalize(d, f), no trigonometry.
        return LensRay(normalize(vec3<f32>(offset, lens.focal_px)), true);
    }
    let radius = length(offset);
    let angle = universal_theta_of_radius(lens, radius);
    if !angle.valid {
        return LensRay(vec3<f32>(0.0), false);
    }
    if radius == 0.0 {
        return LensRay(vec3<f32>(0.0, 0.0, 1.0), true);
    }
    let lateral = offset * (sin(angle.theta) / radius);
    return LensRay(vec3<f32>(lateral, cos(angle.theta)), true);
}

// Forward model: image radius (pixels) of incidence angle theta, valid inside the domain.
struct LensRadius {
    radius: f32,
    valid: bool,
}

fn universal_radius_of_theta(lens: UniversalLens, theta: f32) -> LensRadius {
    if !universal_admits_theta(lens, theta) {
        return LensRadius(0.0, false);
    }
    var r_over_f = theta;
    if lens.k > 0.0 {
        r_over_f = tan(lens.k * theta) / lens.k;
    } else if lens.k < 0.0 {
        r_over_f = sin(-lens.k * theta) / -lens.k;
    }
    return LensRadius(lens.focal_px * r_over_f, true);
}

// dr/dtheta in pixels per radian: f / cos^2(k theta), f, f cos(|k| theta).
fn universal_radius_derivative(lens: UniversalLens, theta: f32) -> f32 {
    if lens.k > 0.0 {
        let c = cos(lens.k * theta);
        return lens.focal_px / (c * c);
    } else if lens.k < 0.0 {
        return lens.focal_px * cos(-lens.k * theta);
    }
    return lens.focal_px;
}

// Pixel of a direction, valid inside the domain (the back pole has no azimuth).
fn universal_direction_to_pixel(lens: UniversalLens, d: vec3<f32>) -> LensPixel {
    let centre = vec2<f32>(lens.cx, lens.cy);
    let rho = length(d.xy);
    if lens.k == 1.0 || rho == 0.0 {
        // Rectilinear r = f tan(theta) = f rho / z, and the front pole of any lens.
        return LensPixel(centre + d.xy * (lens.focal_px / d.z), d.z > 0.0);
    }
    let radius = universal_radius_of_theta(lens, precise_atan2(rho, d.z));
    return LensPixel(centre + d.xy * (radius.radius / rho), radius.valid);
}

// Pixel of a direction with its 2x3 Jacobian d(pixel)/d(direction), rows jx, jy.
// With rho = |(dx, dy)|, theta = atan2(rho, dz), u = (dx, dy)/rho, g = r(theta)/rho:
//   pixel = c + g (dx, dy),  dp/dd = g [I | 0] + (dx, dy)^T grad(g),
//   grad(g) = (r'(theta) grad(theta) - g grad(rho)) / rho,
//   grad(theta) = (dz u, -rho) / |d|^2,  grad(rho) = (u, 0).
// Near the front pole the map is linear: pixel = c + f (dx, dy)/dz.
fn universal_direction_to_pixel_with_jacobian(lens: UniversalLens, d: vec3<f32>) -> LensProjection {
    let centre = vec2<f32>(lens.cx, lens.cy);
    let lateral = d.xy;
    let rho = length(lateral);
    let norm2 = dot(d, d);
    if lens.k == 1.0 || rho <= 1e-7 * sqrt(norm2) {
        // Rectilinear everywhere, and any lens near its front pole.
        if d.z <= 0.0 {
            return LensProjection(vec2<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), false);
        }
        let scale = lens.focal_px / d.z;
        let jx = vec3<f32>(scale, 0.0, -scale * d.x / d.z);
        let jy = vec3<f32>(0.0, scale, -scale * d.y / d.z);
        return LensProjection(centre + lateral * scale, jx, jy, true);
    }
    let theta = precise_atan2(rho, d.z);
    let radius = universal_radius_of_theta(lens, theta);
    if !radius.valid {
        return LensProjection(vec2<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), false);
    }
    let u = lateral / rho;
    let g = radius.radius / rho;
    let grad_theta = vec3<f32>(d.z * u.x, d.z * u.y, -rho) / norm2;
    let grad_rho = vec3<f32>(u, 0.0);
    let grad_g = (grad_theta * universal_radius_derivative(lens, theta) - grad_rho * g) / rho;
    let jx = vec3<f32>(g, 0.0, 0.0) + grad_g * d.x;
    let jy = vec3<f32>(0.0, g, 0.0) + grad_g * d.y;
    return LensProjection(centre + lateral * g, jx, jy, true);
}
