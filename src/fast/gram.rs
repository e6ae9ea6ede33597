// SPDX-License-Identifier: MIT OR Apache-2.0
//! The Gram matrix of an 8 × 8 block of rows, G = Mᵀ·M (G_ab = Σ_k M_ka·M_kb), the normal
//! equations of a small least-squares problem in one product: with M's rows the residuals'
//! [J | r | 0], G holds JᵀJ, Jᵀr and |r|² ([`crate::pose::refine`]'s linearisation, eight
//! residuals and six parameters).
//!
//! Only what the normal equations read is computed: the upper triangle of G's first seven rows
//! (b ≥ a, a < 7); rows 0–3 come out whole (their lower part is the mirror of the upper) and rows
//! 4–6 from column 4 on, with columns 0–3 set to 0. Row 7 (M's padding column) is not computed.
//!
//! With AVX2 and FMA (detected at run time) each row of M is two 4-lane vectors and each of
//! its entries, broadcast, is fused into the rows of G it scales: 11 FMAs a row of M, 88 in all,
//! against 28 eight-term dot products summed across lanes. The sums run over k in order, one
//! rounding a term (fused), so they differ from [`gram_scalar_into`]'s (a product rounded, then added)
//! by a few units in the last place of Σ_k |M_ka·M_kb| (tested).

/// Rows of M: eight rows of eight entries.
pub type Rows = [[f64; 8]; 8];

/// G's first seven rows, entries as the [module docs](self) say.
pub type Gram = [[f64; 8]; 7];

/// The Gram matrix of `rows`, written into `out` (every entry), on the fastest path this CPU
/// has.
#[inline]
pub fn gram_into(rows: &Rows, out: &mut Gram) {
    #[cfg(target_arch = "x86_64")]
    if super::has_avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked just above).
        unsafe { gram_avx2(rows, out) };
        return;
    }
    gram_scalar_into(rows, out);
}

/// [`gram_into`] in plain f64: each product rounded, then summed over k in order.
pub fn gram_scalar_into(rows: &Rows, out: &mut Gram) {
    for (a, out_row) in out.iter_mut().enumerate() {
        let first = if a < 4 { 0 } else { 4 };
        out_row[..first].fill(0.0);
        for b in first..8 {
            out_row[b] = rows.iter().map(|row| row[a] * row[b]).sum();
        }
    }
}

/// [`gram_into`] with AVX2 and FMA: row k of M as two vectors (lo = entries 0–3, hi = 4–7), and for
/// each entry a of it, G's row a += M_ka · (lo, hi) (rows 0–3) or M_ka · hi (rows 4–6).
///
/// # Safety
/// AVX2 and FMA must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gram_avx2(rows: &Rows, out: &mut Gram) {
    use std::arch::x86_64::{
        __m256d, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd,
    };
    let zero = _mm256_setzero_pd();
    let mut lo: [__m256d; 4] = [zero; 4];
    let mut hi: [__m256d; 7] = [zero; 7];
    for row in rows {
        // SAFETY: `row` is eight contiguous f64; each load reads four of them.
        let (row_lo, row_hi) = unsafe {
            (
                _mm256_loadu_pd(row.as_ptr()),
                _mm256_loadu_pd(row.as_ptr().add(4)),
            )
        };
        for a in 0..4 {
            let scale = _mm256_set1_pd(row[a]);
            lo[a] = _mm256_fmadd_pd(scale, row_lo, lo[a]);
            hi[a] = _mm256_fmadd_pd(scale, row_hi, hi[a]);
        }
        for a in 4..7 {
            hi[a] = _mm256_fmadd_pd(_mm256_set1_pd(row[a]), row_hi, hi[a]);
        }
    }
    for (a, out_row) in out.iter_mut().enumerate() {
        // SAFETY: each store writes four of the row's eight f64.
        unsafe {
            _mm256_storeu_pd(out_row.as_mut_ptr(), if a < 4 { lo[a] } else { zero });
            _mm256_storeu_pd(out_row.as_mut_ptr().add(4), hi[a]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows with entries of mixed signs and magnitudes (1e-3 to 1e3), deterministic.
    fn sample_rows(seed: u64) -> Rows {
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let unit = (state >> 11) as f64 / (1u64 << 53) as f64;
            let magnitude = 10f64.powf(6.0 * ((state & 0xff) as f64 / 255.0) - 3.0);
            (unit - 0.5) * magnitude
        };
        std::array::from_fn(|_| std::array::from_fn(|_| next()))
    }

    #[test]
    fn the_fast_path_matches_the_scalar_sums_within_a_few_ulp_of_their_magnitude() {
        for seed in 0..200 {
            let rows = sample_rows(seed);
            let (mut fast, mut scalar) = ([[f64::NAN; 8]; 7], [[f64::NAN; 8]; 7]);
            gram_into(&rows, &mut fast);
            gram_scalar_into(&rows, &mut scalar);
            for a in 0..7 {
                for b in if a < 4 { 0 } else { 4 }..8 {
                    let magnitude: f64 = rows.iter().map(|r| (r[a] * r[b]).abs()).sum();
                    let difference = (fast[a][b] - scalar[a][b]).abs();
                    assert!(
                        difference <= 8.0 * f64::EPSILON * magnitude,
                        "seed {seed}, G[{a}][{b}]: {} vs {} (magnitude {magnitude})",
                        fast[a][b],
                        scalar[a][b]
                    );
                }
                if a >= 4 {
                    assert_eq!(&fast[a][..4], &[0.0; 4]);
                    assert_eq!(&scalar[a][..4], &[0.0; 4]);
                }
            }
        }
    }

    #[test]
    fn the_scalar_sums_are_the_definition() {
        let rows = sample_rows(7);
        let mut gram = [[f64::NAN; 8]; 7];
        gram_scalar_into(&rows, &mut gram);
        let mut expected = 0.0;
        for row in &rows {
            expected += row[2] * row[5];
        }
        assert_eq!(gram[2][5], expected);
        // Symmetric where both halves are computed.
        assert_eq!(gram[1][3], gram[3][1]);
    }
}
