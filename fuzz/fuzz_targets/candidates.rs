// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker candidates in any grey picture (its size from the first two bytes, up to 256 x 256,
//! the rest its grey levels, repeated to fill it): no panic; every candidate's box on the picture,
//! its pixels within its box; and each candidate's view, through a 280° fisheye of the picture's
//! size, square, of a size the decoder pool takes, its map and grey picture as large as the view.
#![no_main]
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::markers::candidate_views::{
    MAX_SIDE, MIN_SIDE, candidate_view, sample_grey, view_map,
};
use visphere::markers::candidates::find_candidates;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let [a, b, rest @ ..] = data else { return };
    if rest.is_empty() {
        return;
    }
    let (width, height) = (u32::from(*a) + 1, u32::from(*b) + 1);
    let luma: Vec<u8> = rest
        .iter()
        .copied()
        .cycle()
        .take((width * height) as usize)
        .collect();
    let candidates = find_candidates(&luma, width, height, 7).expect("a small picture's regions");
    let Ok(universal) = UniversalLens::from_fov(0.0, 280.0, FovAxis::Horizontal, width, height)
    else {
        return;
    };
    let lens = Lens::Universal(universal);
    for c in &candidates {
        assert!(
            c.x0 < c.x1 && c.y0 < c.y1 && c.x1 <= width && c.y1 <= height,
            "{c:?}"
        );
        assert!(
            u64::from(c.dark_px) + u64::from(c.hole_px)
                <= u64::from(c.width()) * u64::from(c.height())
        );
        if let Some(view) = candidate_view(&lens, c, 7, 1.0) {
            let side = view.width();
            assert!(side == view.height() && (MIN_SIDE..=MAX_SIDE).contains(&side));
            let map = view_map(&lens, &view);
            assert_eq!(map.coords.len(), (side * side) as usize);
            assert_eq!(
                sample_grey(&map, &luma, width, height).len(),
                map.coords.len()
            );
        }
    }
});
