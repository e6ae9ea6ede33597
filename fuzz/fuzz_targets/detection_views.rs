// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker detection's view layout for any lens a lens file gives (the real loader, a file in a
//! temporary folder): no panic, every view of a size the samplers take, and at least one view for
//! a lens whose centre pixel has a ray. Lenses are kept to 512 x 512 pixels (the layout's cost
//! does not grow with the picture, but its views' do).
#![no_main]
use visphere::markers::views::{MAX_VIEW_SIDE, detection_views};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("lens.toml");
    std::fs::write(&path, data).expect("the input file");
    let Ok(lens) = visphere::io::lens_file::load_lens(&path) else {
        return;
    };
    if u64::from(lens.width()) * u64::from(lens.height()) > 512 * 512 {
        return;
    }
    let Ok(views) = detection_views(&lens, 1.0, 6) else {
        return;
    };
    let centre = glam::DVec2::new(
        f64::from(lens.width() - 1) / 2.0,
        f64::from(lens.height() - 1) / 2.0,
    );
    if lens
        .pixel_to_direction(centre)
        .and_then(|ray| lens.direction_to_pixel(ray))
        .is_some_and(|p| lens.contains_pixel(p))
    {
        assert!(!views.is_empty(), "no view of a lens that sees its centre");
    }
    for v in &views {
        let (w, h) = (v.view.width(), v.view.height());
        assert!((1..=MAX_VIEW_SIDE).contains(&w) && (1..=MAX_VIEW_SIDE).contains(&h));
        assert!(v.margin.is_finite() && v.margin > 0.0);
    }
});
