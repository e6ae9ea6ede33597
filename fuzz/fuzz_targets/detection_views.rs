// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker detection's view layout for any lens a lens file gives (the real loader, a file in a
//! temporary folder): no panic, every view of a size the samplers take, and at least one view for
//! a lens whose centre pixel and its eight neighbours (kept on the picture) have rays that land
//! back on the picture. (The centre alone is not enough: an EUCM lens with β = 10¹² maps the whole
//! sphere inside a millionth of a pixel of its centre, whose ray is the axis; no marker is seen
//! there, and no view is owed. The lens loader refuses such a lens now, and one whose fy is
//! 4.8·10⁹ times its fx, a picture that is a line of the sphere: `MAX_PIXEL_ASPECT`.) Lenses are
//! kept to 512 pixels a side (the layout's cost does not grow with the picture, but its views'
//! do: a 6 x 8000 lens, within 512² pixels, took 0.11 s in the release build and 7.5 s under
//! AddressSanitizer, a slow unit that said nothing new). A small vector map lies beside each input (`map.exr`, `map.png`), for vector-map lens
//! files.
#![no_main]
use visphere::markers::views::{MAX_VIEW_SIDE, detection_views};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(lens) = visphere_fuzz::load_lens_bytes(data) else {
        return;
    };
    if lens.width() > 512 || lens.height() > 512 {
        return;
    }
    let Ok(views) = detection_views(&lens, 1.0, 6) else {
        return;
    };
    let (right, bottom) = (f64::from(lens.width() - 1), f64::from(lens.height() - 1));
    let centre = glam::DVec2::new(right / 2.0, bottom / 2.0);
    let sees = |p: glam::DVec2| {
        lens.pixel_to_direction(p)
            .and_then(|ray| lens.direction_to_pixel(ray))
            .is_some_and(|q| lens.contains_pixel(q))
    };
    let mut patch = (-1..=1)
        .flat_map(|j| (-1..=1).map(move |i| (i, j)))
        .map(|(i, j)| {
            glam::DVec2::new(
                (centre.x + f64::from(i)).clamp(0.0, right),
                (centre.y + f64::from(j)).clamp(0.0, bottom),
            )
        });
    if patch.all(sees) {
        assert!(
            !views.is_empty(),
            "no view of a lens that sees the pixels about its centre"
        );
    }
    for v in &views {
        let (w, h) = (v.view.width(), v.view.height());
        assert!((1..=MAX_VIEW_SIDE).contains(&w) && (1..=MAX_VIEW_SIDE).contains(&h));
        assert!(v.margin.is_finite() && v.margin > 0.0);
    }
});
