// SPDX-License-Identifier: MIT OR Apache-2.0
//! How far the refined solver's best pose stops from the optimum: each best pose polished by a
//! plain, independent Levenberg–Marquardt (central-difference Jacobian, 200 iterations), on
//! 1,500 markers at 0.5 px noise through a pinhole and a 280° fisheye. Prints the rotation
//! between the two (degrees) and the corners' displacement in units of the noise σ, p50 to max:
//! the figures `refine::PREDICTED_DECREASE_STOP`'s docs quote. `cargo bench --bench pose_optimum`.
use glam::{DMat3, DQuat, DVec2, DVec3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::Normal;
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::pose::{MarkerSize, Pose, PoseMethod, solve};

#[path = "support/markers.rs"]
mod markers;

fn error(lens: &Lens, pose: &Pose, object: &[DVec3; 4], px: &[DVec2; 4]) -> f64 {
    object
        .iter()
        .zip(px)
        .map(|(p, q)| {
            lens.direction_to_pixel(pose.rotation * *p + pose.translation)
                .map_or(f64::INFINITY, |v| v.distance_squared(*q))
        })
        .sum()
}

/// Plain LM with numeric Jacobian in (rotation vector, t), 200 iterations, tiny steps.
fn optimum(lens: &Lens, start: Pose, object: &[DVec3; 4], px: &[DVec2; 4]) -> Pose {
    let mut pose = start;
    let mut lambda: f64 = 1e-6;
    let apply = |pose: &Pose, d: &[f64; 6]| Pose {
        rotation: DMat3::from_quat(DQuat::from_scaled_axis(DVec3::new(d[0], d[1], d[2])))
            * pose.rotation,
        translation: pose.translation + DVec3::new(d[3], d[4], d[5]),
    };
    let residuals = |pose: &Pose| -> [f64; 8] {
        let mut r = [0.0; 8];
        for i in 0..4 {
            let p = lens
                .direction_to_pixel(pose.rotation * object[i] + pose.translation)
                .unwrap_or(DVec2::splat(1e9));
            r[2 * i] = p.x - px[i].x;
            r[2 * i + 1] = p.y - px[i].y;
        }
        r
    };
    for _ in 0..200 {
        let r0 = residuals(&pose);
        let mut j = [[0.0; 6]; 8];
        for a in 0..6 {
            let mut d = [0.0; 6];
            let h = if a < 3 {
                1e-7
            } else {
                1e-7 * (1.0 + pose.translation.length())
            };
            d[a] = h;
            let rp = residuals(&apply(&pose, &d));
            d[a] = -h;
            let rm = residuals(&apply(&pose, &d));
            for k in 0..8 {
                j[k][a] = (rp[k] - rm[k]) / (2.0 * h);
            }
        }
        let mut m = [[0.0f64; 7]; 6];
        for k in 0..8 {
            for a in 0..6 {
                m[a][6] -= j[k][a] * r0[k];
                for b in 0..6 {
                    m[a][b] += j[k][a] * j[k][b];
                }
            }
        }
        for (a, row) in m.iter_mut().enumerate() {
            row[a] *= 1.0 + lambda;
        }
        // Gaussian elimination with partial pivoting.
        for c in 0..6 {
            let p = (c..6)
                .max_by(|x, y| m[*x][c].abs().total_cmp(&m[*y][c].abs()))
                .unwrap();
            m.swap(c, p);
            for r in 0..6 {
                if r != c {
                    let f = m[r][c] / m[c][c];
                    let pivot = m[c];
                    for (value, p) in m[r][c..].iter_mut().zip(&pivot[c..]) {
                        *value -= f * p;
                    }
                }
            }
        }
        let d: [f64; 6] = std::array::from_fn(|a| m[a][6] / m[a][a]);
        if !d.iter().all(|v| v.is_finite()) {
            break;
        }
        let cand = apply(&pose, &d);
        if error(lens, &cand, object, px) <= error(lens, &pose, object, px) {
            pose = cand;
            lambda = (lambda * 0.3).max(1e-12);
        } else {
            lambda *= 10.0;
        }
    }
    pose
}

fn main() {
    for (k, fov, w, h) in [(1.0, 90.0, 1280u32, 720u32), (-0.5, 280.0, 1024, 1024)] {
        let lens =
            Lens::Universal(UniversalLens::from_fov(k, fov, FovAxis::Horizontal, w, h).unwrap());
        let size = MarkerSize::square(0.1);
        let object = size.object_points();
        let mut rng = StdRng::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.5).unwrap();
        let (mut rot, mut lower, mut n) = (Vec::new(), 0, 0usize);
        let mut mahas: Vec<f64> = Vec::new();
        while n < 1500 {
            let pixels = (60.0..f64::from(w) - 60.0, 60.0..f64::from(h) - 60.0);
            let Some(quad) = markers::random_marker(&mut rng, &lens, size, pixels, &noise) else {
                continue;
            };
            let Ok(e) = solve(&lens, &quad, size, PoseMethod::Refined) else {
                continue;
            };
            n += 1;
            let best = optimum(&lens, e.best.pose, &object, &quad);
            let d = e.best.pose.rotation_angle_to(&best);
            let place = |pose: &Pose| -> Vec<DVec2> {
                object
                    .iter()
                    .map(|p| {
                        lens.direction_to_pixel(pose.rotation * *p + pose.translation)
                            .unwrap_or(DVec2::NAN)
                    })
                    .collect()
            };
            let (pb, po) = (place(&e.best.pose), place(&best));
            mahas.push(
                pb.iter()
                    .zip(&po)
                    .map(|(a, b)| a.distance_squared(*b))
                    .sum::<f64>()
                    .sqrt()
                    / 0.5,
            );
            if error(&lens, &best, &object, &quad)
                < error(&lens, &e.best.pose, &object, &quad) * (1.0 - 1e-6)
            {
                lower += 1;
            }
            rot.push(d);
        }
        rot.sort_by(f64::total_cmp);
        mahas.sort_by(f64::total_cmp);
        let m = |p: f64| mahas[((mahas.len() - 1) as f64 * p) as usize];
        println!(
            "  corners from the optimum's / sigma: p50 {:.2e} p90 {:.2e} p99 {:.2e} max {:.2e}",
            m(0.5),
            m(0.9),
            m(0.99),
            m(1.0)
        );
        let q = |p: f64| rot[((rot.len() - 1) as f64 * p) as usize];
        println!(
            "k {k}: best vs exact optimum deg p50 {:.2e} p90 {:.2e} p99 {:.2e} max {:.2e}; optimum lower error by > 1e-6 rel in {lower} of {n}",
            q(0.5),
            q(0.9),
            q(0.99),
            q(1.0)
        );
    }
}
