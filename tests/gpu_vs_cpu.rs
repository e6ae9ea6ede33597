// SPDX-License-Identifier: MIT OR Apache-2.0
//! Each WGSL kernel against its CPU twin, the spec: one `<kernel>_matches_cpu` test per kernel
//! (`tests/shaders.rs` checks that every registered kernel has one), tolerances stated as data
//! beside each.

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
fn bake_matches_cpu() {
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
        let gpu_map = visphere::gpu::bake::bake(gpu, lens).unwrap();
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
    let whole = GpuBake::new(gpu, lens).unwrap().run().unwrap();
    let banded = GpuBake::with_max_band_rows(gpu, lens, 333)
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
    let mut reused = visphere::gpu::bake::bake(gpu, small).unwrap();
    let prepared = GpuBake::with_max_band_rows(gpu, lens, 17).unwrap();
    prepared.run_into(&mut reused).unwrap();
    assert_eq!(reused, prepared.run().unwrap());
}

/// GPU (f32) pose against its CPU twin (f64), where both find the same solution. Both minimise
/// the reprojection error, so the primary check is that the GPU reaches the CPU's minimum within
/// this (pixels RMS); f32 pixels (6e-5 px at 1000 px) and the flat cost of small, distant
/// markers leave the pose itself less tightly pinned, within the rotation (degrees) and
/// translation (share of distance) bounds below. Noise-free markers must be solved to the
/// rotation bound. Under noise the CPU solver stops within a few hundredths of the pose's own
/// standard deviation of the optimum (`refine::PREDICTED_DECREASE_STOP`), which along the flat
/// direction of a small, distant marker's cost (its depth: about 1 % of the distance at 0.5 px
/// here) is up to about 0.06 % of the distance.
const POSE_RMS_TOLERANCE_PX: f64 = 2e-3;
const POSE_ROTATION_TOLERANCE_DEG: f64 = 0.05;
const POSE_TRANSLATION_TOLERANCE: f64 = 1e-3;
/// The rotation bound between the two under noise. Where a noisy marker's two flips end in one
/// minimum (`refine::one_minimum`, about one marker in twenty at 0.5 px), that minimum is flat
/// along a rotation: the CPU's stop leaves its pose where a further step would change the fit by
/// a negligible share of the noise, which along such a direction is up to half a degree from
/// the f32 kernel's, fitting as well (within 1e-4 px RMS; 0.54° the largest here,
/// `cargo bench --bench pose_optimum` has the CPU's stop within 0.7° of an independent optimum
/// at worst on a pinhole). Such markers were skipped here as ambiguous until the CPU reported
/// their two flips as one solution; the others agree within the noise-free bound.
const POSE_ROTATION_TOLERANCE_NOISY_DEG: f64 = 1.0;

#[test]
fn pose_matches_cpu() {
    use glam::DVec2;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use visphere::pose::{MarkerSize, PoseMethod};

    let Some(gpu) = common::gpu() else { return };
    let mut rng = rand::rngs::StdRng::seed_from_u64(21);
    let size = MarkerSize {
        width: 0.1,
        height: 0.07,
    };
    let noise = Normal::new(0.0, 0.5).unwrap();
    for (k, fov) in [(1.0, 90.0), (0.5, 200.0), (0.0, 280.0), (-0.5, 250.0)] {
        let lens = UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1600, 1600).unwrap();
        let any = Lens::Universal(lens);
        let max_theta = (fov / 2.0 - 8.0f64).to_radians();
        let markers: Vec<_> = (0..300)
            .map(|_| common::random_marker(&mut rng, &any, size, max_theta))
            .collect();
        let mut quads: Vec<[DVec2; 4]> = markers.iter().map(|m| m.corners).collect();
        // Half of them noisy, and a few bad quads that must fail alike.
        for quad in quads.iter_mut().skip(150) {
            for c in quad.iter_mut() {
                *c += DVec2::new(noise.sample(&mut rng), noise.sample(&mut rng));
            }
        }
        quads.push([quads[0][3], quads[0][2], quads[0][1], quads[0][0]]);
        quads.push([quads[1][0], quads[1][0], quads[1][2], quads[1][3]]);
        quads.push([
            DVec2::new(f64::NAN, 0.0),
            quads[2][1],
            quads[2][2],
            quads[2][3],
        ]);
        let cpu = visphere::cpu::pose::pose(&any, &quads, size, PoseMethod::Refined);
        let gpu_results =
            visphere::gpu::pose::pose(gpu, lens, &quads, size, PoseMethod::Refined).unwrap();
        assert_eq!(cpu.len(), gpu_results.len());
        let (mut worst_rotation, mut worst_translation, mut worst_rms, mut compared, mut flipped) =
            (0.0f64, 0.0f64, 0.0f64, 0, 0);
        let (mut worst_noisy_rotation, mut beyond_noise_free_bound) = (0.0f64, 0);
        let (mut second_mismatches, mut seconds, mut worst_second) = (0, 0, 0.0f64);
        let (mut ambiguity_mismatches, mut near_seconds, mut solved) = (0, Vec::new(), 0);
        for (i, (c, g)) in cpu.iter().zip(&gpu_results).enumerate() {
            match (c, g) {
                (Ok(c), Ok(g)) => {
                    if i < 150 {
                        // Noise-free: both solve the marker.
                        let truth = &markers[i].truth;
                        assert!(
                            g.best.rotation_angle_to(truth) < POSE_ROTATION_TOLERANCE_DEG,
                            "k={k} #{i}: GPU off by {} deg",
                            g.best.rotation_angle_to(truth)
                        );
                    }
                    solved += 1;
                    second_mismatches += usize::from(c.second.is_some() != g.second.is_some());
                    if let Some((second, _)) = &g.second {
                        let angle = g.best.rotation_angle_to(second);
                        if angle < 1.0 {
                            near_seconds.push(angle);
                        }
                    }
                    ambiguity_mismatches += usize::from(c.ambiguous != g.ambiguous);
                    if c.ambiguous || g.ambiguous || c.best.rotation_angle_to(&g.best) > 1.0 {
                        // Near-tied flips may swap order between f32 and f64.
                        flipped += 1;
                        continue;
                    }
                    let rotation = c.best.rotation_angle_to(&g.best);
                    if i < 150 {
                        worst_rotation = worst_rotation.max(rotation);
                    } else {
                        worst_noisy_rotation = worst_noisy_rotation.max(rotation);
                        beyond_noise_free_bound +=
                            usize::from(rotation >= POSE_ROTATION_TOLERANCE_DEG);
                    }
                    worst_rms = worst_rms.max(g.best_rms_px - c.best_rms_px);
                    if let (Some(cs), Some(gs)) = (&c.second, &g.second) {
                        seconds += 1;
                        worst_second = worst_second.max(cs.0.rotation_angle_to(&gs.0));
                    }
                    let distance = c.best.translation.length();
                    worst_translation = worst_translation
                        .max((c.best.translation - g.best.translation).length() / distance);
                    compared += 1;
                }
                (Err(a), Err(b)) => assert_eq!(a, b, "k={k} #{i}"),
                _ => panic!("k={k} #{i}: CPU {c:?} vs GPU {g:?}"),
            }
        }
        eprintln!(
            "pose k={k} fov={fov}: {compared} compared, {flipped} near-tied flips skipped, worst rotation {worst_rotation:.2e} deg noise-free, {worst_noisy_rotation:.2e} deg noisy ({beyond_noise_free_bound} beyond {POSE_ROTATION_TOLERANCE_DEG}), translation {worst_translation:.2e}, RMS excess {worst_rms:.2e} px; {seconds} seconds on both, worst {worst_second:.2e} deg apart, {second_mismatches} solved markers with a second on one side only, {ambiguity_mismatches} ambiguous on one side only, GPU seconds within 1 deg of the best {near_seconds:?}"
        );
        assert!(compared > 220, "k={k}: only {compared} compared");
        assert!(
            worst_rms < POSE_RMS_TOLERANCE_PX,
            "k={k}: GPU minimum {worst_rms} px above the CPU's"
        );
        assert!(
            worst_rotation < POSE_ROTATION_TOLERANCE_DEG
                && worst_noisy_rotation < POSE_ROTATION_TOLERANCE_NOISY_DEG
                && worst_translation < POSE_TRANSLATION_TOLERANCE,
            "k={k}"
        );
        // The kernel's one-minimum test, as the CPU's, leaves no second that is its best's
        // minimum reached twice (with it off, 3-5 a lens here, 0.01-0.09 degrees from the best).
        assert!(
            near_seconds.is_empty(),
            "k={k}: GPU seconds within 1 degree of the best: {near_seconds:?}"
        );
        // Whether a marker has a second solution, and is ambiguous, is decided alike but for a
        // few decisions at the edge of a test in f32 (measured on lavapipe: 0-2 of about 300
        // solved markers a lens); the seconds themselves, in weak minima, lie up to 15 degrees
        // apart (k = -0.5) and are not compared.
        assert!(
            second_mismatches.max(ambiguity_mismatches) * 50 < solved,
            "k={k}: of {solved} solved, {second_mismatches} with a second on one side only, {ambiguity_mismatches} ambiguous on one side only"
        );
        // The flat minima are the few: the others agree within the noise-free bound.
        assert!(
            beyond_noise_free_bound * 20 < compared,
            "k={k}: {beyond_noise_free_bound} of {compared} beyond {POSE_ROTATION_TOLERANCE_DEG} deg"
        );
    }
}

/// The closed-form mode of the pose kernel against the paper's closed form on the CPU: no
/// optimisation, so the f32 rounding of the rays' cross products is all that separates them.
const CLOSED_FORM_ROTATION_TOLERANCE_DEG: f64 = 0.02;
const CLOSED_FORM_TRANSLATION_TOLERANCE: f64 = 5e-4;

#[test]
fn pose_closed_form_matches_cpu() {
    use rand::SeedableRng;
    use visphere::pose::{MarkerSize, PoseMethod};

    let Some(gpu) = common::gpu() else { return };
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    let size = MarkerSize::square(0.1);
    for (k, fov) in [(1.0, 90.0), (0.0, 280.0)] {
        let lens = UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1600, 1600).unwrap();
        let any = Lens::Universal(lens);
        let max_theta = (fov / 2.0 - 8.0f64).to_radians();
        let markers: Vec<_> = (0..300)
            .map(|_| common::random_marker(&mut rng, &any, size, max_theta))
            .collect();
        let quads: Vec<_> = markers.iter().map(|m| m.corners).collect();
        let cpu = visphere::cpu::pose::pose(&any, &quads, size, PoseMethod::ClosedForm);
        let gpu_results =
            visphere::gpu::pose::pose(gpu, lens, &quads, size, PoseMethod::ClosedForm).unwrap();
        let (mut worst_rotation, mut worst_translation) = (0.0f64, 0.0f64);
        for ((c, g), marker) in cpu.iter().zip(&gpu_results).zip(&markers) {
            let (c, g) = (c.as_ref().unwrap(), g.as_ref().unwrap());
            assert!(g.second.is_none() && g.iterations == 0);
            worst_rotation = worst_rotation.max(c.best.rotation_angle_to(&g.best));
            worst_translation = worst_translation.max(
                (c.best.translation - g.best.translation).length()
                    / marker.truth.translation.length(),
            );
        }
        eprintln!(
            "closed form k={k} fov={fov}: worst rotation {worst_rotation:.2e} deg, translation {worst_translation:.2e}"
        );
        assert!(
            worst_rotation < CLOSED_FORM_ROTATION_TOLERANCE_DEG
                && worst_translation < CLOSED_FORM_TRANSLATION_TOLERANCE
        );
    }
}

/// The lens-map kernel (f32) against the f64 model: directions within this (radians) of the
/// model's, pixels on the picture within this (pixels) of the model's; validity alike but
/// within 1e-5 rad of the domain's edge.
const LENS_MAP_ANGLE_TOLERANCE_RAD: f64 = 2e-6;
const LENS_MAP_PIXEL_TOLERANCE_PX: f64 = 5e-4;

#[test]
fn lens_map_matches_cpu() {
    use glam::{DVec2, DVec3};
    use rand::{Rng, SeedableRng};
    let Some(gpu) = common::gpu() else { return };
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    for (k, fov) in [(1.0, 100.0), (0.5, 220.0), (0.0, 280.0), (-0.5, 200.0)] {
        let lens = UniversalLens::from_fov(k, fov, FovAxis::Diagonal, 800, 600).unwrap();
        let any = Lens::Universal(lens);
        let pixels: Vec<DVec2> = (0..4000)
            .map(|_| DVec2::new(rng.random_range(-0.5..799.5), rng.random_range(-0.5..599.5)))
            .collect();
        let cpu = visphere::cpu::lens_map::unproject(&any, &pixels);
        let on_gpu = visphere::gpu::lens_map::unproject(gpu, lens, &pixels).unwrap();
        let (mut worst_angle, mut mismatched) = (0.0f64, 0);
        for (c, g) in cpu.iter().zip(&on_gpu) {
            match (c, g) {
                (Some(c), Some(g)) => worst_angle = worst_angle.max(common::angle_between(*c, *g)),
                (None, None) => {}
                _ => mismatched += 1,
            }
        }
        // Pixels: of directions that land on the picture (the unprojected pixels), within
        // the tolerance; validity: of directions all over the sphere.
        let on_picture: Vec<DVec3> = cpu.iter().flatten().copied().collect();
        let cpu_pixels = visphere::cpu::lens_map::project(&any, &on_picture);
        let gpu_pixels = visphere::gpu::lens_map::project(gpu, lens, &on_picture).unwrap();
        let mut worst_px = 0.0f64;
        for (c, g) in cpu_pixels.iter().zip(&gpu_pixels) {
            if let (Some(c), Some(g)) = (c, g) {
                worst_px = worst_px.max((*c - *g).length());
            }
        }
        let sphere: Vec<DVec3> = (0..4000).map(|_| common::random_unit(&mut rng)).collect();
        let cpu_valid = visphere::cpu::lens_map::project(&any, &sphere);
        let gpu_valid = visphere::gpu::lens_map::project(gpu, lens, &sphere).unwrap();
        for ((c, g), d) in cpu_valid.iter().zip(&gpu_valid).zip(&sphere) {
            if c.is_some() != g.is_some() {
                let edge = (d.z.clamp(-1.0, 1.0).acos() - lens.theta_max().angle).abs();
                assert!(
                    edge < 1e-5,
                    "k={k}: validity differs away from the edge at {d}"
                );
                mismatched += 1;
            }
        }
        eprintln!(
            "lens_map k={k} fov={fov}: worst {worst_angle:.2e} rad, {worst_px:.2e} px, {mismatched} edge mismatches"
        );
        assert!(
            worst_angle < LENS_MAP_ANGLE_TOLERANCE_RAD,
            "k={k}: {worst_angle}"
        );
        assert!(worst_px < LENS_MAP_PIXEL_TOLERANCE_PX, "k={k}: {worst_px}");
        assert!(mismatched < 8, "k={k}: {mismatched}");
    }
}

/// GPU (f32 rays, refined atan/asin) against the f64 CPU map, pixels; validity may differ only
/// where a ray lands on the picture's edge.
const REPROJECT_TOLERANCE_PX: f32 = 2e-3;

#[test]
fn reproject_matches_cpu() {
    use visphere::view::{Projection, View};
    let Some(gpu) = common::gpu() else { return };
    let fisheye = UniversalLens::from_fov(-0.25, 250.0, FovAxis::Diagonal, 640, 480).unwrap();
    let views = [
        View::from_yaw_pitch_roll(
            Projection::Universal(
                UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 320, 240).unwrap(),
            ),
            35.0,
            -10.0,
            5.0,
        ),
        View::from_yaw_pitch_roll(
            Projection::Universal(
                UniversalLens::from_fov(0.5, 180.0, FovAxis::Diagonal, 300, 300).unwrap(),
            ),
            -120.0,
            20.0,
            0.0,
        ),
        View::from_yaw_pitch_roll(
            Projection::Equirectangular {
                width: 360,
                height: 180,
            },
            0.0,
            0.0,
            0.0,
        ),
    ];
    for view in views {
        let cpu = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
        let gpu_map = visphere::gpu::reproject::reproject_map(gpu, fisheye, &view).unwrap();
        let MapDifference {
            worst,
            valid,
            one_sided,
        } = map_difference(&cpu, &gpu_map);
        let mismatched = one_sided.len();
        eprintln!(
            "reproject {:?}: worst {worst:.2e} px over {valid} entries, {mismatched} validity mismatches",
            view.projection
        );
        assert!(valid > 1000);
        assert!(worst < REPROJECT_TOLERANCE_PX, "{worst}");
        assert!(mismatched * 1000 < cpu.coords.len(), "{mismatched}");
    }
}

/// The reprojection kernel through a vector-map lens (`vector_map_lens.wgsl`, f32 Gauss–Newton)
/// against the CPU twin (`lens::vector_map`, f64): a 250° fisheye's map, whole and with holes
/// (a block of invalid texels and every seventh one), into a turned pinhole, a 180° view and
/// the whole sphere (where most rays miss the lens, and those beside its rim reach the coarse
/// search). Positions within [`VECTOR_MAP_REPROJECT_TOLERANCE_PX`]; validity may differ only for
/// rays whose CPU or GPU position is within a pixel of the picture's edge or of an invalid texel.
const VECTOR_MAP_REPROJECT_TOLERANCE_PX: f32 = 2e-3;

#[test]
fn reproject_through_a_vector_map_matches_cpu() {
    use visphere::lens::VectorMapLens;
    use visphere::view::{Projection, View};
    let Some(gpu) = common::gpu() else { return };
    let fisheye = UniversalLens::from_fov(-0.25, 250.0, FovAxis::Diagonal, 320, 240).unwrap();
    let whole = visphere::cpu::bake::bake(&Lens::Universal(fisheye)).unwrap();
    let mut holed = whole.clone();
    for (i, t) in holed.texels.iter_mut().enumerate() {
        let (x, y) = (i % 320, i / 320);
        if ((100..140).contains(&x) && (80..120).contains(&y)) || i % 7 == 3 {
            *t = glam::Vec4::ZERO;
        }
    }
    let views = [
        View::from_yaw_pitch_roll(
            Projection::Universal(
                UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 160, 120).unwrap(),
            ),
            35.0,
            -10.0,
            5.0,
        ),
        View::from_yaw_pitch_roll(
            Projection::Universal(
                UniversalLens::from_fov(0.5, 180.0, FovAxis::Diagonal, 150, 150).unwrap(),
            ),
            -120.0,
            20.0,
            0.0,
        ),
        View::from_yaw_pitch_roll(
            Projection::Equirectangular {
                width: 240,
                height: 120,
            },
            0.0,
            0.0,
            0.0,
        ),
    ];
    for (name, map) in [("whole", whole), ("with holes", holed)] {
        let lens = VectorMapLens::new(map.clone()).unwrap();
        let beside_the_edge_or_a_hole = |p: [f32; 2]| {
            let (x, y) = (p[0].round() as i64, p[1].round() as i64);
            (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (tx, ty) = (x + dx, y + dy);
                    !(0..320).contains(&tx)
                        || !(0..240).contains(&ty)
                        || map.texel(tx as u32, ty as u32).w < 0.5
                })
            })
        };
        for view in &views {
            let cpu = visphere::cpu::reproject::reproject_map(&Lens::VectorMap(lens.clone()), view);
            let gpu_map =
                visphere::gpu::reproject::reproject_map_of_vector_map(gpu, &lens, view).unwrap();
            let MapDifference {
                worst,
                valid,
                one_sided,
            } = map_difference(&cpu, &gpu_map);
            for source in &one_sided {
                assert!(
                    beside_the_edge_or_a_hole(*source),
                    "{name} {:?}: a source at {source:?} on one path only",
                    view.projection
                );
            }
            let mismatched = one_sided.len();
            eprintln!(
                "vector map {name}, {:?}: worst {worst:.2e} px over {valid} entries, {mismatched} validity mismatches",
                view.projection
            );
            assert!(valid > 1000);
            assert!(worst < VECTOR_MAP_REPROJECT_TOLERANCE_PX, "{worst}");
            assert!(mismatched * 200 < cpu.coords.len(), "{mismatched}");
        }
    }
}

/// Two reprojection maps entry by entry ([`map_difference`]).
struct MapDifference {
    /// The largest coordinate difference where both have a source, pixels.
    worst: f32,
    /// Entries where both have one.
    valid: usize,
    /// The source of each entry only one of them has.
    one_sided: Vec<[f32; 2]>,
}

fn map_difference(
    a: &visphere::view::ReprojectionMap,
    b: &visphere::view::ReprojectionMap,
) -> MapDifference {
    let mut difference = MapDifference {
        worst: 0.0,
        valid: 0,
        one_sided: Vec::new(),
    };
    for i in 0..a.coords.len() {
        match (a.is_valid(i), b.is_valid(i)) {
            (true, true) => {
                let (p, q) = (a.coords[i], b.coords[i]);
                difference.worst = difference
                    .worst
                    .max((p[0] - q[0]).abs().max((p[1] - q[1]).abs()));
                difference.valid += 1;
            }
            (false, false) => {}
            (true, false) => difference.one_sided.push(a.coords[i]),
            (false, true) => difference.one_sided.push(b.coords[i]),
        }
    }
    difference
}

/// A detailed 8-bit source (the test room through a fisheye) and a map into a turned pinhole.
fn room_and_map() -> (
    visphere::picture::PackedImage,
    visphere::view::ReprojectionMap,
) {
    use glam::{DMat3, DVec3};
    use visphere::view::{Projection, View};
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 400, 400).unwrap();
    let room = visphere::cpu::scene::scene(
        &View {
            projection: Projection::Universal(fisheye),
            rotation: DMat3::IDENTITY,
        },
        DVec3::new(0.2, -0.1, 0.3),
    );
    let pinhole = UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 320, 240).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 20.0, -5.0, 3.0);
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    (room, map)
}

/// GPU sampling against the spec's, per filter: f32 in both, the same taps and weights, so a
/// pixel may differ by more than 1 LSB only where another order of f32 operations tips a nearest
/// tap across a texel boundary (none did on lavapipe: worst 1 LSB, 0 pixels beyond, every
/// filter; the share allows a driver with other rounding a few).
const SAMPLING_TOLERANCE: common::compare::Tolerance = common::compare::Tolerance {
    max_lsb: 1,
    max_share_beyond: 0.0005,
};

#[test]
fn remap_matches_cpu() {
    use visphere::sampling::{Background, Filter};
    let Some(gpu) = common::gpu() else { return };
    let (room, map) = room_and_map();
    let background = Background([0.25, 0.5, 0.75, 1.0]);
    for supersample in [1, 2] {
        let remapper = visphere::gpu::remap::GpuRemapper::new(gpu, &map, background)
            .unwrap()
            .with_supersample(supersample);
        for filter in Filter::ALL {
            let spec = visphere::cpu::remap::remap_supersampled(
                &room,
                &map,
                filter,
                background,
                supersample,
            );
            let on_gpu = remapper.remap(&room, filter).unwrap();
            common::compare::assert_pictures_close(
                &format!("remap-{filter:?}-x{supersample}"),
                &on_gpu,
                &spec,
                SAMPLING_TOLERANCE,
            );
        }
    }
}

/// The remap kernel at the positions where a sampler's arithmetic has its edge cases, against
/// the spec, every filter: the picture's edges (-0.5 and w - 0.5, and a float step either side),
/// texel centres, positions whose fraction p - floor(p) rounds to 1 in f32 (within 3e-8 below
/// 0: the CPU fast path's Lanczos-3 had made those pixels transparent black), NaN, the
/// infinities, 1e30 and the map's invalid marker. Each pixel within 1 LSB, none beyond.
#[test]
fn remap_matches_cpu_at_the_edge_cases_of_sampling() {
    use visphere::picture::PackedImage;
    use visphere::sampling::{Background, Filter};
    use visphere::view::{REPROJECT_INVALID, ReprojectionMap};
    let Some(gpu) = common::gpu() else { return };
    let (w, h) = (11u32, 7u32);
    let source = PackedImage {
        width: w,
        height: h,
        pixels: (0..w * h)
            .map(|i| {
                ((i * 37 + 11) % 256)
                    | (((i * 91 + 5) % 256) << 8)
                    | (((i * 53) % 256) << 16)
                    | 0xff00_0000
            })
            .collect(),
    };
    let specials = |extent: u32| {
        let last = extent as f32 - 0.5;
        [
            -0.5,
            f32::from_bits((-0.5f32).to_bits() + 1),
            f32::from_bits((-0.5f32).to_bits() - 1),
            last,
            f32::from_bits(last.to_bits() + 1),
            f32::from_bits(last.to_bits() - 1),
            0.0,
            -1.3e-27,
            -2.9e-8,
            2.0,
            2.5,
            3.999_999_8,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e30,
            REPROJECT_INVALID,
        ]
    };
    let (xs, ys) = (specials(w), specials(h));
    let coords: Vec<[f32; 2]> = ys
        .iter()
        .flat_map(|&y| xs.iter().map(move |&x| [x, y]))
        .collect();
    let map = ReprojectionMap::new((xs.len() as u32, ys.len() as u32), (w, h), coords);
    let background = Background([0.25, 0.5, 0.75, 1.0]);
    // Supersampled, each pixel's samples spread through its neighbours' entries: beside a NaN
    // or an infinity the spec's spread is not finite and the GPU's neighbour is the invalid
    // marker, and both take the one sample at the pixel's own entry.
    for supersample in [1, 2, 3] {
        let remapper = visphere::gpu::remap::GpuRemapper::new(gpu, &map, background)
            .unwrap()
            .with_supersample(supersample);
        for filter in Filter::ALL {
            let spec = visphere::cpu::remap::remap_supersampled(
                &source,
                &map,
                filter,
                background,
                supersample,
            );
            if supersample > 1 && filter != Filter::Nearest {
                // Some pixels (2 and 2.5 beside each other) spread their samples.
                let single = visphere::cpu::remap::remap(&source, &map, filter, background);
                assert_ne!(spec.pixels, single.pixels, "{filter:?} x{supersample}");
            }
            let on_gpu = remapper.remap(&source, filter).unwrap();
            common::compare::assert_pictures_close(
                &format!("remap-edge-cases-{filter:?}-x{supersample}"),
                &on_gpu,
                &spec,
                common::compare::Tolerance {
                    max_lsb: 1,
                    max_share_beyond: 0.0,
                },
            );
        }
    }
}

#[test]
fn warp_matches_cpu() {
    use glam::DMat3;
    use visphere::sampling::{Background, Filter};
    let Some(gpu) = common::gpu() else { return };
    let (room, _) = room_and_map();
    // A perspective warp whose horizon crosses the output.
    let homography = DMat3::from_cols_array_2d(&[
        [0.9, 0.05, 0.0011],
        [-0.1, 1.1, -0.0025],
        [30.0, -20.0, 1.0],
    ]);
    for filter in Filter::ALL {
        let spec =
            visphere::cpu::warp::warp(&room, &homography, 360, 300, filter, Background::default());
        let on_gpu = visphere::gpu::warp::warp(
            gpu,
            &room,
            &homography,
            360,
            300,
            filter,
            Background::default(),
        )
        .unwrap();
        let background = spec.pixels.iter().filter(|&&p| p == 0).count();
        assert!(
            background > 0 && background < spec.pixels.len(),
            "{filter:?}"
        );
        common::compare::assert_pictures_close(
            &format!("warp-{filter:?}"),
            &on_gpu,
            &spec,
            SAMPLING_TOLERANCE,
        );
    }
}

/// The scene kernel against its twin: f32 rays against f64, so only pixels whose ray grazes a
/// wall's corner or a marker cell's edge may take the other side's colour (none did on
/// lavapipe: worst 1 LSB).
const SCENE_TOLERANCE: common::compare::Tolerance = common::compare::Tolerance {
    max_lsb: 1,
    max_share_beyond: 0.0005,
};

/// The sharp cells of the checker scene and the markers' edges: a ray on an edge may fall on
/// the other side in f32, so a few pixels there differ by a whole shade (on lavapipe 10 of
/// 262,144 for the markers at 2 x 2 rays, none for the checker).
const SHARP_SCENE_TOLERANCE: common::compare::Tolerance = common::compare::Tolerance {
    max_lsb: 1,
    max_share_beyond: 0.0005,
};

#[test]
fn scene_matches_cpu() {
    use glam::DVec3;
    use visphere::scene::SceneKind;
    use visphere::view::{Projection, View};
    let Some(gpu) = common::gpu() else { return };
    let camera = DVec3::new(0.2, -0.1, 0.3);
    let fisheye = View::from_yaw_pitch_roll(
        Projection::Universal(
            UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 512, 512).unwrap(),
        ),
        0.0,
        0.0,
        0.0,
    );
    let equirectangular = View::from_yaw_pitch_roll(
        Projection::Equirectangular {
            width: 512,
            height: 256,
        },
        15.0,
        0.0,
        0.0,
    );
    // Dictionary markers placed from the axis to the rim, every code size (4 to 7 cells).
    let mut placed = Vec::new();
    // Each field at its own distance: where cards overlap the nearer wins, without a tie.
    for (family, reach, distance) in [
        ("aruco:4x4_50", 60.0, 1.1),
        ("aruco:7x7_50", 100.0, 1.3),
        ("apriltag:36h11", 30.0, 1.5),
    ] {
        let dictionary: visphere::markers::Dictionary = family.parse().unwrap();
        placed.extend(
            visphere::scene::marker_field(dictionary, reach, 25.0, 0.2, distance, camera).unwrap(),
        );
    }
    for (view, kind, supersample, tolerance) in [
        (fisheye, SceneKind::Room, 1, SCENE_TOLERANCE),
        (fisheye, SceneKind::Walls, 2, SHARP_SCENE_TOLERANCE),
        (equirectangular, SceneKind::Room, 1, SCENE_TOLERANCE),
        (fisheye, SceneKind::Markers, 2, SHARP_SCENE_TOLERANCE),
        (
            equirectangular,
            SceneKind::Checker,
            1,
            SHARP_SCENE_TOLERANCE,
        ),
        (fisheye, SceneKind::Checker, 3, SHARP_SCENE_TOLERANCE),
    ] {
        let markers: &[visphere::scene::SceneMarker] = match kind {
            SceneKind::Walls => &placed,
            _ => &[],
        };
        let spec = visphere::cpu::scene::render(&view, kind, markers, camera, supersample);
        let on_gpu =
            visphere::gpu::scene::render(gpu, &view, kind, markers, camera, supersample).unwrap();
        common::compare::assert_pictures_close(
            &format!(
                "scene-{kind:?}-{}x{}-x{supersample}",
                view.width(),
                view.height()
            ),
            &on_gpu,
            &spec,
            tolerance,
        );
    }
}

/// The comparison helper fails beyond its tolerance and leaves the three pictures behind.
#[test]
fn the_comparison_helper_writes_the_pictures_of_a_failure() {
    use visphere::picture::PackedImage;
    let expected = PackedImage {
        width: 8,
        height: 4,
        pixels: vec![0xff80_8080; 32],
    };
    let mut actual = expected.clone();
    actual.pixels[5] = 0xff80_8090;
    let tolerance = common::compare::Tolerance {
        max_lsb: 1,
        max_share_beyond: 0.0,
    };
    let name = "helper-self-test";
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target/test-failures")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let failed = std::panic::catch_unwind(|| {
        common::compare::assert_pictures_close(name, &actual, &expected, tolerance);
    });
    let message = *failed.unwrap_err().downcast::<String>().unwrap();
    assert!(message.contains("worst 16 LSB"), "{message}");
    for file in ["actual.png", "expected.png", "difference.png"] {
        assert!(dir.join(file).exists(), "{file}");
    }
    let close =
        common::compare::assert_pictures_close("helper-close", &expected, &expected, tolerance);
    assert_eq!((close.worst_lsb, close.beyond), (0, 0));
}

/// The lens-map kernel against the f64 models, for every calibrated model: directions within
/// this (radians; Mei with ξ > 1 near its fold is the worst, where a pixel spans a wide angle),
/// the GPU's direction of a pixel projected back by the f64 model within this of the pixel, and
/// pixels on the picture within this (pixels); validity may differ only for a few points next
/// to a domain's edge (at most 0.2 %).
const CALIBRATED_ANGLE_TOLERANCE_RAD: f64 = 2e-5;
const CALIBRATED_PIXEL_TOLERANCE_PX: f64 = 2e-3;

#[test]
fn lens_map_matches_cpu_for_every_calibrated_model() {
    use glam::{DVec2, DVec3};
    use rand::{Rng, SeedableRng};
    let Some(gpu) = common::gpu() else { return };
    let mut rng = rand::rngs::StdRng::seed_from_u64(15);
    for (name, any) in common::every_calibrated_model() {
        let Lens::Calibrated(lens) = any else {
            unreachable!()
        };
        let (w, h) = (f64::from(lens.width()), f64::from(lens.height()));
        let pixels: Vec<DVec2> = (0..6000)
            .map(|_| {
                DVec2::new(
                    rng.random_range(-0.5..w - 0.5),
                    rng.random_range(-0.5..h - 0.5),
                )
            })
            .collect();
        let cpu = visphere::cpu::lens_map::unproject(&any, &pixels);
        let on_gpu = visphere::gpu::lens_map::unproject(gpu, lens, &pixels).unwrap();
        let (mut worst_angle, mut worst_back_px, mut mismatched) = (0.0f64, 0.0f64, 0);
        for ((c, g), pixel) in cpu.iter().zip(&on_gpu).zip(&pixels) {
            match (c, g) {
                (Some(c), Some(g)) => {
                    worst_angle = worst_angle.max(common::angle_between(*c, *g));
                    if let Some(back) = any.direction_to_pixel(*g) {
                        worst_back_px = worst_back_px.max((back - *pixel).length());
                    }
                }
                (None, None) => {}
                _ => mismatched += 1,
            }
        }
        let on_picture: Vec<DVec3> = cpu.iter().flatten().copied().collect();
        let cpu_pixels = visphere::cpu::lens_map::project(&any, &on_picture);
        let gpu_pixels = visphere::gpu::lens_map::project(gpu, lens, &on_picture).unwrap();
        let mut worst_px = 0.0f64;
        for (c, g) in cpu_pixels.iter().zip(&gpu_pixels) {
            match (c, g) {
                (Some(c), Some(g)) => worst_px = worst_px.max((*c - *g).length()),
                _ => mismatched += 1,
            }
        }
        let sphere: Vec<DVec3> = (0..6000).map(|_| common::random_unit(&mut rng)).collect();
        let cpu_valid = visphere::cpu::lens_map::project(&any, &sphere);
        let gpu_valid = visphere::gpu::lens_map::project(gpu, lens, &sphere).unwrap();
        mismatched += cpu_valid
            .iter()
            .zip(&gpu_valid)
            .filter(|(c, g)| c.is_some() != g.is_some())
            .count();
        eprintln!(
            "lens_map {name}: worst {worst_angle:.2e} rad ({worst_back_px:.2e} px back), {worst_px:.2e} px, {mismatched} edge mismatches of 18000"
        );
        assert!(
            worst_angle < CALIBRATED_ANGLE_TOLERANCE_RAD,
            "{name}: {worst_angle}"
        );
        assert!(
            worst_back_px < CALIBRATED_PIXEL_TOLERANCE_PX,
            "{name}: {worst_back_px}"
        );
        assert!(
            worst_px < CALIBRATED_PIXEL_TOLERANCE_PX,
            "{name}: {worst_px}"
        );
        assert!(mismatched < 36, "{name}: {mismatched}");
    }
}

/// Bake, the reprojection map and pose through calibrated lenses on the GPU, against the CPU.
#[test]
fn calibrated_models_run_in_every_kernel() {
    use glam::DVec2;
    use rand::SeedableRng;
    use visphere::pose::{MarkerSize, PoseMethod};
    use visphere::view::{Projection, View};
    let Some(gpu) = common::gpu() else { return };
    let models = common::every_calibrated_model();
    let rectilinear = UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 320, 240).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(31);
    for (name, any) in &models {
        let Lens::Calibrated(lens) = any else {
            unreachable!()
        };
        // Bake, at a quarter of the size (the same model on smaller pictures).
        let (small, _) = lens.scaled(lens.width() / 4, lens.height() / 4).unwrap();
        let small_any = Lens::Calibrated(small);
        let cpu_map = visphere::cpu::bake::bake(&small_any).unwrap();
        let gpu_map = visphere::gpu::bake::bake(gpu, small).unwrap();
        let (mut worst_bake, mut bake_mismatch) = (0.0f64, 0);
        for (c, g) in cpu_map.texels.iter().zip(&gpu_map.texels) {
            if (c.w > 0.5) != (g.w > 0.5) {
                bake_mismatch += 1;
            } else if c.w > 0.5 {
                worst_bake = worst_bake.max(common::angle_between(
                    c.truncate().as_dvec3(),
                    g.truncate().as_dvec3(),
                ));
            }
        }
        // The map of the lens into a turned pinhole view, and the lens itself as a view of it.
        let view = View::from_yaw_pitch_roll(Projection::Universal(rectilinear), 30.0, -10.0, 0.0);
        let cpu_reproject = visphere::cpu::reproject::reproject_map(any, &view);
        let gpu_reproject = visphere::gpu::reproject::reproject_map(gpu, lens, &view).unwrap();
        let redistort = View::from_yaw_pitch_roll(Projection::Calibrated(small), 0.0, 0.0, 0.0);
        let pinhole = Lens::Universal(
            UniversalLens::from_fov(1.0, 150.0, FovAxis::Horizontal, 640, 480).unwrap(),
        );
        let cpu_redistort = visphere::cpu::reproject::reproject_map(&pinhole, &redistort);
        let gpu_redistort = visphere::gpu::reproject::reproject_map(
            gpu,
            UniversalLens::from_fov(1.0, 150.0, FovAxis::Horizontal, 640, 480).unwrap(),
            &redistort,
        )
        .unwrap();
        let (mut worst_reproject, mut reproject_mismatch) = (0.0f32, 0);
        for (cpu_map, gpu_map) in [
            (&cpu_reproject, &gpu_reproject),
            (&cpu_redistort, &gpu_redistort),
        ] {
            for i in 0..cpu_map.coords.len() {
                match (cpu_map.is_valid(i), gpu_map.is_valid(i)) {
                    (true, true) => {
                        let (a, b) = (cpu_map.coords[i], gpu_map.coords[i]);
                        worst_reproject =
                            worst_reproject.max((a[0] - b[0]).abs().max((a[1] - b[1]).abs()));
                    }
                    (false, false) => {}
                    _ => reproject_mismatch += 1,
                }
            }
        }
        // Pose of noise-free markers through the lens.
        let size = MarkerSize {
            width: 0.1,
            height: 0.1,
        };
        let max_theta = if name.starts_with("opencv") { 0.5 } else { 1.2 };
        let markers: Vec<_> = (0..64)
            .map(|_| common::random_marker(&mut rng, any, size, max_theta))
            .collect();
        let quads: Vec<[DVec2; 4]> = markers.iter().map(|m| m.corners).collect();
        let gpu_poses =
            visphere::gpu::pose::pose(gpu, lens, &quads, size, PoseMethod::Refined).unwrap();
        let mut worst_rotation = 0.0f64;
        for (marker, result) in markers.iter().zip(&gpu_poses) {
            let solved = result.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
            worst_rotation = worst_rotation.max(solved.best.rotation_angle_to(&marker.truth));
        }
        eprintln!(
            "{name}: bake {worst_bake:.2e} rad ({bake_mismatch} edge), reproject {worst_reproject:.2e} px ({reproject_mismatch} edge), pose {worst_rotation:.2e} deg"
        );
        assert!(worst_bake < CALIBRATED_ANGLE_TOLERANCE_RAD, "{name}");
        assert!(
            bake_mismatch * 500 < cpu_map.texels.len(),
            "{name}: {bake_mismatch}"
        );
        assert!(worst_reproject < 2e-2, "{name}: {worst_reproject}");
        assert!(
            reproject_mismatch * 500 < cpu_reproject.coords.len() + cpu_redistort.coords.len(),
            "{name}"
        );
        assert!(
            worst_rotation < POSE_ROTATION_TOLERANCE_DEG,
            "{name}: {worst_rotation}"
        );
    }
}
