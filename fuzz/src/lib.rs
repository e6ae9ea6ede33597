// SPDX-License-Identifier: MIT OR Apache-2.0
//! What the fuzz targets share.

/// Maps `lens`'s centre pixel to its ray and the ray back to a pixel: neither may panic, whatever
/// lens a file gave (the targets check that, not the values).
pub fn map_centre_and_back(lens: &visphere::lens::Lens) {
    let centre = glam::DVec2::new(
        f64::from(lens.width()) / 2.0,
        f64::from(lens.height()) / 2.0,
    );
    if let Some(ray) = lens.pixel_to_direction(centre) {
        let _ = lens.direction_to_pixel(ray);
    }
}
