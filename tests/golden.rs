// SPDX-License-Identifier: MIT OR Apache-2.0
//! The committed presets and generated maps in luts/: presets load, maps equal a fresh bake of
//! their preset, and the folder stays small.

mod common;

use std::path::Path;

use visphere::io::lens_file::load_lens;
use visphere::io::vector_map::read_vector_map;

/// luts/ is committed to the repository: keep it small.
const LUTS_SIZE_CAP_BYTES: u64 = 2 << 20;

fn luts() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("luts")
}

#[test]
fn every_preset_loads() {
    let mut presets = 0;
    for entry in std::fs::read_dir(luts()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            load_lens(&path).unwrap_or_else(|e| panic!("{e}"));
            presets += 1;
        }
    }
    assert!(presets >= 6);
}

#[test]
fn committed_maps_equal_a_fresh_bake() {
    let source = load_lens(&luts().join("equidistant-200-256x256.toml")).unwrap();
    let fresh = visphere::cpu::bake::bake(&source).unwrap();
    // Quantisation: 16-bit PNG about 2.6e-5 rad, f16 about 1e-3 rad (see tests/vector_maps.rs).
    for (name, tolerance) in [
        ("equidistant-200-256x256.png", 3e-5),
        ("equidistant-200-256x256-half.exr", 1e-3),
    ] {
        let committed = read_vector_map(&luts().join(name)).unwrap();
        assert_eq!(
            (committed.width, committed.height),
            (fresh.width, fresh.height),
            "{name}"
        );
        for (a, b) in committed.texels.iter().zip(&fresh.texels) {
            assert_eq!(a.w > 0.5, b.w > 0.5, "{name}: validity");
            if a.w > 0.5 {
                let angle = common::angle_between(a.truncate().as_dvec3(), b.truncate().as_dvec3());
                assert!(
                    angle < tolerance,
                    "{name}: {angle} rad; regenerate with the command in luts/README.md"
                );
            }
        }
    }
}

#[test]
fn luts_folder_stays_small() {
    let total: u64 = std::fs::read_dir(luts())
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum();
    assert!(total < LUTS_SIZE_CAP_BYTES, "luts/ holds {total} bytes");
}
