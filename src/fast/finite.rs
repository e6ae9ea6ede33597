// SPDX-License-Identifier: MIT OR Apache-2.0
//! Finiteness tests in floating-point arithmetic, for the checks on the pose solver's hot path.
//!
//! LLVM lowers `x.is_finite()`, and `x < f64::INFINITY` joined with a sign test, to a
//! floating-point class test that x86-64 computes in about fourteen integer instructions on the
//! bits. The same tests in float arithmetic take three to six: x·0 is ±0 for every finite x and
//! NaN for ±∞ and NaN, so x·0 = 0 holds exactly when x is finite. The results are the same as
//! `is_finite`'s for every input (tested); only the instructions differ.

use glam::DVec3;

/// `x.is_finite() && x > 0.0`.
#[inline(always)]
#[must_use]
pub fn is_positive_finite(x: f64) -> bool {
    (x > 0.0) & (x * 0.0 == 0.0)
}

/// `v.is_finite()` for a 3-vector: every coordinate finite (a NaN or ∞ in any makes the sum of
/// the products NaN).
#[inline(always)]
#[must_use]
pub fn is_finite3(v: DVec3) -> bool {
    v.x * 0.0 + v.y * 0.0 + v.z * 0.0 == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finite and non-finite values of every class: zeros, subnormals, normals, the extremes,
    /// infinities and NaNs of both signs.
    fn values() -> Vec<f64> {
        let mut values = vec![
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 4.0,
            -f64::MIN_POSITIVE / 4.0,
            5e-324,
            -5e-324,
            1.0,
            -1.0,
            0.5,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            f64::from_bits(0xfff8_0000_dead_beef),
        ];
        values.extend((0..64).map(|i| f64::from_bits(0x9e37_79b9_7f4a_7c15u64.rotate_left(i))));
        values
    }

    #[test]
    fn the_arithmetic_tests_agree_with_is_finite_on_every_class_of_value() {
        let values = values();
        for &x in &values {
            assert_eq!(is_positive_finite(x), x.is_finite() && x > 0.0, "{x:e}");
            for &y in &values {
                for &z in [0.0, -1.0, f64::MAX, f64::INFINITY, f64::NAN]
                    .iter()
                    .chain(&values[..8])
                {
                    let w = DVec3::new(x, y, z);
                    assert_eq!(is_finite3(w), w.is_finite(), "{w}");
                    let w = DVec3::new(z, x, y);
                    assert_eq!(is_finite3(w), w.is_finite(), "{w}");
                }
            }
        }
    }
}
