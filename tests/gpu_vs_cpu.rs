// SPDX-License-Identifier: MIT OR Apache-2.0
//! Each WGSL kernel against its CPU twin.

mod common;

use visphere::gpu::bake::GpuBake;
use visphere::lens::{FovAxis, Lens, UniversalLens, VectorMap};

/// Largest angle allowed between a GPU (f32) and CPU (f64, stored as f32) direction, where the
/// model is well conditioned. f32 rounding of the stored vector alone is about 6e-8 rad; the
/// kernel's refined atan/asin (shaders/shared/precise_math.wgsl) keep lavapipe to about 3e-7.
const BAKE_ANGLE_TOLERANCE_RAD: f64 = 2e-6;
/// Relative f32 rounding of the pixel radius the kernel starts from (2^-23).
const F32_EPSILON: f64 = 1.1920929e-7;

/// The tolerance at one texel: the constant above, plus the f32 rounding of the radius carried
/// through the model's slope, ε·r/(dr/dθ). The second term matters only where dr/dθ → 0
/// (equisolid and orthographic lenses near their outer rim), where any f32 input is ill
/// conditioned.
fn texel_tolerance(lens: &UniversalLens, x: f64, y: f64) -> f64 {
    let r = (x - lens.cx).hypot(y - lens.cy);
    let slope = lens
        .theta_of_radius(r)
        .map_or(f64::INFINITY, |theta| lens.radius_derivative(theta));
    BAKE_ANGLE_TOLERANCE_RAD + 4.0 * F32_EPSILON * r / slope.abs().max(1e-300)
}
/// Texels whose validity may differ: only those whose incidence angle (or asin argument) is
/// within this of the domain boundary, where f32 and f64 may round to different sides.
const BOUNDARY_BAND: f64 = 1e-5;

struct Comparison {
    /// Worst angle, radians.
    worst_angle: f64,
    /// Worst ratio of angle to the texel's tolerance (must stay below 1).
    worst_ratio: f64,
    validity_mismatches: usize,
    valid: usize,
}

fn compare(lens: &UniversalLens, gpu: &VectorMap, cpu: &VectorMap) -> Comparison {
    let mut worst_angle: f64 = 0.0;
    let mut worst_ratio: f64 = 0.0;
    let mut validity_mismatches = 0;
    let mut valid = 0;
    for (i, (g, c)) in gpu.texels.iter().zip(&cpu.texels).enumerate() {
        match (g.w > 0.5, c.w > 0.5) {
            (true, true) => {
                valid += 1;
                let (x, y) = (
                    (i % gpu.width as usize) as f64,
                    (i / gpu.width as usize) as f64,
                );
                let angle = common::angle_between(g.truncate().as_dvec3(), c.truncate().as_dvec3());
                worst_angle = worst_angle.max(angle);
                worst_ratio = worst_ratio.max(angle / texel_tolerance(lens, x, y));
            }
            (false, false) => {}
            _ => {
                let (x, y) = (
                    (i % gpu.width as usize) as f64,
                    (i / gpu.width as usize) as f64,
                );
                let r = (x - lens.cx).hypot(y - lens.cy) / lens.focal_px;
                let near_boundary = if lens.k < 0.0 {
                    (lens.k.abs() * r - 1.0).abs() < BOUNDARY_BAND
                } else {
                    let theta = lens.theta_of_radius(r * lens.focal_px).unwrap_or(f64::MAX);
                    (theta - lens.theta_max().angle).abs() < BOUNDARY_BAND
                };
                assert!(
                    near_boundary,
                    "validity differs away from the boundary at ({x}, {y})"
                );
                validity_mismatches += 1;
            }
        }
    }
    Comparison {
        worst_angle,
        worst_ratio,
        validity_mismatches,
        valid,
    }
}

#[test]
fn bake_matches_cpu_across_models_and_fields_of_view() {
    let Some(gpu) = common::gpu() else { return };
    let cases = [
        (1.0, 90.0, FovAxis::Horizontal),
        (1.0, 170.0, FovAxis::Diagonal),
        (0.75, 230.0, FovAxis::Diagonal),
        (0.5, 280.0, FovAxis::Horizontal),
        (0.25, 360.0, FovAxis::Diagonal),
        (0.0, 200.0, FovAxis::Horizontal),
        (0.0, 360.0, FovAxis::Vertical),
        (-0.25, 300.0, FovAxis::Horizontal),
        (-0.5, 280.0, FovAxis::Horizontal),
        (-0.75, 240.0, FovAxis::Vertical),
        (-1.0, 180.0, FovAxis::Vertical),
    ];
    for (k, fov, axis) in cases {
        let lens = UniversalLens::from_fov(k, fov, axis, 641, 479).unwrap();
        let gpu_map = visphere::gpu::bake::bake(gpu, &lens).unwrap();
        let cpu_map = visphere::cpu::bake::bake(&Lens::Universal(lens)).unwrap();
        let result = compare(&lens, &gpu_map, &cpu_map);
        eprintln!(
            "k={k} fov={fov} {axis:?}: worst {:.2e} rad ({:.2} of tolerance) over {} valid texels, {} boundary mismatches",
            result.worst_angle, result.worst_ratio, result.valid, result.validity_mismatches
        );
        assert!(result.valid > 0);
        assert!(
            result.worst_ratio < 1.0,
            "k={k} fov={fov}: {} rad, {} of tolerance",
            result.worst_angle,
            result.worst_ratio
        );
        if k >= 0.0 {
            assert!(
                result.worst_angle < BAKE_ANGLE_TOLERANCE_RAD,
                "k={k} fov={fov}: {}",
                result.worst_angle
            );
        }
        assert!(
            result.validity_mismatches * 1000 < result.valid.max(1),
            "k={k} fov={fov}"
        );
    }
}

#[test]
fn bake_in_bands_equals_one_dispatch_and_4k_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 3840, 2160).unwrap();
    let whole = GpuBake::new(gpu, &lens).unwrap().run().unwrap();
    let banded = GpuBake::with_max_band_rows(gpu, &lens, 333)
        .unwrap()
        .run()
        .unwrap();
    assert!(whole.texels == banded.texels, "banding changed the result");
    let cpu_map = visphere::cpu::bake::bake(&Lens::Universal(lens)).unwrap();
    let result = compare(&lens, &whole, &cpu_map);
    eprintln!(
        "4K: worst {:.2e} rad, {} boundary mismatches",
        result.worst_angle, result.validity_mismatches
    );
    assert!(result.worst_angle < BAKE_ANGLE_TOLERANCE_RAD);
    assert_eq!(result.validity_mismatches, 0);
    // Every texel of a 200-degree equidistant picture is a unit vector.
    let worst_norm = whole
        .texels
        .iter()
        .map(|t| (t.truncate().as_dvec3().length() - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(worst_norm < 1e-6, "{worst_norm}");
}

#[test]
fn bake_into_a_reused_map_equals_a_fresh_one() {
    let Some(gpu) = common::gpu() else { return };
    let small = UniversalLens::from_fov(0.5, 250.0, FovAxis::Diagonal, 97, 61).unwrap();
    let lens = UniversalLens::from_fov(-0.5, 200.0, FovAxis::Horizontal, 130, 90).unwrap();
    let mut reused = visphere::gpu::bake::bake(gpu, &small).unwrap();
    let prepared = GpuBake::with_max_band_rows(gpu, &lens, 17).unwrap();
    prepared.run_into(&mut reused).unwrap();
    assert_eq!(reused, prepared.run().unwrap());
}
