// SPDX-License-Identifier: MIT OR Apache-2.0
//! The marker-detection layout of a lens file (`markers::views::detection_views`, markers of 6
//! cells, the lens's own scale): how long it takes (best of three) and its views, level by level.
//!
//! ```sh
//! cargo run --release --example detection_layout -- LENS.toml
//! # the lens the fuzzer found slow (0.6 s before the fix), 0.02 degrees over 356 x 672 pixels
//! # (README "Bad input"):
//! cargo run --release --example detection_layout -- \
//!     fuzz/kept-corpus/detection_views/f64ff8b93da1a8302e55ef76e211236a63523e67
//! ```

use std::time::Instant;

fn main() -> Result<(), visphere::Error> {
    let Some(path) = std::env::args_os().nth(1) else {
        eprintln!("usage: detection_layout LENS.toml");
        std::process::exit(2);
    };
    let lens = visphere::io::lens_file::load_lens(std::path::Path::new(&path))?;
    let mut best = f64::INFINITY;
    let mut views = Vec::new();
    for _ in 0..3 {
        let start = Instant::now();
        views = visphere::markers::views::detection_views(&lens, 1.0, 6)?;
        best = best.min(start.elapsed().as_secs_f64());
    }
    let pixels: u64 = views
        .iter()
        .map(|v| u64::from(v.view.width()) * u64::from(v.view.height()))
        .sum();
    let levels = views.iter().map(|v| v.level + 1).max().unwrap_or(0);
    println!(
        "{}x{} lens: {best:.3} s (best of 3), {} views on {levels} levels, {:.2} Mpx",
        lens.width(),
        lens.height(),
        views.len(),
        pixels as f64 / 1e6
    );
    for level in 0..levels {
        let sizes: Vec<String> = views
            .iter()
            .filter(|v| v.level == level)
            .map(|v| format!("{}x{}", v.view.width(), v.view.height()))
            .collect();
        println!("  level {level}: {}", sizes.join(" "));
    }
    Ok(())
}
