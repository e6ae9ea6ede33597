// SPDX-License-Identifier: MIT OR Apache-2.0
//! Timing shared by the benchmark binaries.

use std::time::Instant;

/// Repetitions per measurement: 3 with `--quick` on the command line, 7 otherwise.
pub(crate) fn runs() -> usize {
    if std::env::args().any(|a| a == "--quick") {
        3
    } else {
        7
    }
}

/// Median wall time in milliseconds of `runs` calls of `f`, after one warm-up call.
pub(crate) fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}
