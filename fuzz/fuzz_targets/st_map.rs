// SPDX-License-Identifier: MIT OR Apache-2.0
//! Reprojection maps from outside, through the CPU remap: the first byte's low bit picks an ST
//! map EXR (`io::remap_maps::read_st_map`, for an 11 x 7 source) or raw little-endian f32 (x, y)
//! pairs, seven entries a row (a `ReprojectionMap` whose public fields a library caller filled);
//! its next two bits pick the filter. A map of at most 4,095 entries is then remapped by the
//! production path (`fast::remap`, whose vector code is the crate's `unsafe`) and by its spec
//! (`cpu::remap`): whatever the positions (NaN, infinities, the picture's edges, 1e30), neither
//! may panic or read outside the picture, and they must agree as their test says: within 1 LSB
//! per channel, nearest identical. 11 x 7 and the limit are odd: libFuzzer's 8-bit edge counters
//! wrap at 256 (fuzz/coverage.sh).
#![no_main]
use visphere::picture::PackedImage;
use visphere::sampling::{Background, Filter};
use visphere::view::ReprojectionMap;

const SOURCE: (u32, u32) = (11, 7);
const MAX_ENTRIES: usize = 4095;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    let map = if kind & 1 == 0 {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let path = dir.path().join("st.exr");
        std::fs::write(&path, bytes).expect("the input file");
        match visphere::io::remap_maps::read_st_map(&path, SOURCE.0, SOURCE.1) {
            Ok(map) => map,
            Err(_) => return,
        }
    } else {
        let coords: Vec<[f32; 2]> = bytes
            .chunks_exact(8)
            .map(|pair| {
                let x = f32::from_le_bytes(pair[..4].try_into().expect("4 bytes"));
                let y = f32::from_le_bytes(pair[4..].try_into().expect("4 bytes"));
                [x, y]
            })
            .collect();
        let rows = coords.len() / 7;
        if rows == 0 {
            return;
        }
        let mut coords = coords;
        coords.truncate(rows * 7);
        ReprojectionMap::new((7, rows as u32), SOURCE, coords)
    };
    assert_eq!(
        map.coords.len(),
        map.width as usize * map.height as usize,
        "the map's entries and its size"
    );
    if map.coords.len() > MAX_ENTRIES {
        return;
    }
    // A picture whose every channel of every pixel differs, so that a wrong texel shows.
    let source = PackedImage {
        width: SOURCE.0,
        height: SOURCE.1,
        pixels: (0..SOURCE.0 * SOURCE.1)
            .map(|i| (i * 37 + 11) | ((i * 91 + 5) % 256) << 8 | ((i * 53) % 256) << 16 | 0xff00_0000)
            .collect(),
    };
    let filter = Filter::ALL[usize::from(kind >> 1) % 4];
    let background = Background([0.25, 0.5, 0.75, 1.0]);
    let fast = visphere::fast::remap::remap(&source, &map, filter, background);
    let spec = visphere::cpu::remap::remap(&source, &map, filter, background);
    assert_eq!((fast.width, fast.height), (map.width, map.height));
    assert_eq!(fast.pixels.len(), spec.pixels.len());
    for (i, (a, b)) in fast.pixels.iter().zip(&spec.pixels).enumerate() {
        let worst = a
            .to_le_bytes()
            .iter()
            .zip(b.to_le_bytes())
            .map(|(&x, y)| x.abs_diff(y))
            .max()
            .unwrap_or(0);
        let allowed = if filter == Filter::Nearest { 0 } else { 1 };
        assert!(
            worst <= allowed,
            "{filter:?} entry {i} at {:?}: fast {a:08x}, spec {b:08x}",
            map.coords[i]
        );
    }
});
