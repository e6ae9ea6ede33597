// SPDX-License-Identifier: MIT OR Apache-2.0
//! Positions from outside through the CPU samplers. The first byte modulo 3 picks where the
//! positions come from: 0, an ST map EXR (`io::remap_maps::read_st_map`, for the 11 x 7
//! source); 1, raw little-endian f32 (x, y) pairs, seven entries a row (a `ReprojectionMap`
//! whose public fields a library caller filled); 2, a homography, nine little-endian f64
//! (column-major, output pixel to source pixel) after two bytes giving the output's size (1 to
//! 33 a side), for the warp of `rectify-quad`. The first byte over 3, modulo 4, picks the filter.
//! The positions are then sampled by the production path (`fast::remap` or `fast::warp`, whose
//! vector code is the crate's `unsafe`) and by its spec (`cpu::remap`, `cpu::warp`): whatever
//! the positions (NaN, infinities, the picture's edges, 1e30), neither may panic or read outside
//! the picture, and the two must agree as their tests say: within 1 LSB per channel, nearest
//! identical. Maps above 4,095 entries are read, not sampled. 11 x 7 and that limit are odd:
//! libFuzzer's 8-bit edge counters wrap at 256 (fuzz/coverage.sh).
#![no_main]
use glam::DMat3;
use visphere::picture::PackedImage;
use visphere::sampling::{Background, Filter};
use visphere::view::ReprojectionMap;

const SOURCE: (u32, u32) = (11, 7);
const MAX_ENTRIES: usize = 4095;

/// The fast path's and the spec's pictures agree within their tolerance; `at` names an entry.
fn agree(fast: &PackedImage, spec: &PackedImage, filter: Filter, at: impl Fn(usize) -> String) {
    assert_eq!((fast.width, fast.height), (spec.width, spec.height));
    assert_eq!(fast.pixels.len(), spec.pixels.len());
    let allowed = if filter == Filter::Nearest { 0 } else { 1 };
    for (i, (&a, &b)) in fast.pixels.iter().zip(&spec.pixels).enumerate() {
        let worst = visphere::picture::lsb_difference(a, b);
        assert!(
            worst <= allowed,
            "{filter:?} {}: fast {a:08x}, spec {b:08x}",
            at(i)
        );
    }
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    // A picture whose every channel of every pixel differs, so that a wrong texel shows.
    let source = PackedImage {
        width: SOURCE.0,
        height: SOURCE.1,
        pixels: (0..SOURCE.0 * SOURCE.1)
            .map(|i| {
                ((i * 37 + 11) % 256)
                    | (((i * 91 + 5) % 256) << 8)
                    | (((i * 53) % 256) << 16)
                    | 0xff00_0000
            })
            .collect(),
    };
    let filter = Filter::ALL[usize::from(kind / 3) % 4];
    let background = Background([0.25, 0.5, 0.75, 1.0]);
    let map = match kind % 3 {
        0 => {
            let dir = tempfile::tempdir().expect("a temporary folder");
            let path = dir.path().join("st.exr");
            std::fs::write(&path, bytes).expect("the input file");
            match visphere::io::remap_maps::read_st_map(&path, SOURCE.0, SOURCE.1) {
                Ok(map) => map,
                Err(_) => return,
            }
        }
        1 => {
            let mut coords: Vec<[f32; 2]> = bytes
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
            coords.truncate(rows * 7);
            ReprojectionMap::new((7, rows as u32), SOURCE, coords)
        }
        _ => {
            let Some((size, numbers)) = bytes.split_at_checked(2) else {
                return;
            };
            if numbers.len() < 72 {
                return;
            }
            let entries: Vec<f64> = numbers[..72]
                .chunks_exact(8)
                .map(|n| f64::from_le_bytes(n.try_into().expect("8 bytes")))
                .collect();
            let homography = DMat3::from_cols_slice(&entries);
            let (width, height) = (u32::from(size[0] % 33) + 1, u32::from(size[1] % 33) + 1);
            let fast =
                visphere::fast::warp::warp(&source, &homography, width, height, filter, background);
            let spec =
                visphere::cpu::warp::warp(&source, &homography, width, height, filter, background);
            agree(&fast, &spec, filter, |i| {
                format!(
                    "pixel ({}, {}) of {homography:?}",
                    i as u32 % width,
                    i as u32 / width
                )
            });
            return;
        }
    };
    assert_eq!(
        map.coords.len(),
        map.width as usize * map.height as usize,
        "the map's entries and its size"
    );
    if map.coords.len() > MAX_ENTRIES {
        return;
    }
    let fast = visphere::fast::remap::remap(&source, &map, filter, background);
    let spec = visphere::cpu::remap::remap(&source, &map, filter, background);
    assert_eq!((fast.width, fast.height), (map.width, map.height));
    agree(&fast, &spec, filter, |i| {
        format!("entry {i} at {:?}", map.coords[i])
    });
});
