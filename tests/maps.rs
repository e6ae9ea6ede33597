// SPDX-License-Identifier: MIT OR Apache-2.0
//! Exported reprojection maps (ST map, OpenCV .npy, ffmpeg PGM) applied back reproduce
//! visphere's own reprojection, each read in its format's documented convention.

use visphere::io::remap_maps::{
    read_ffmpeg_pgm, read_opencv_npy, read_st_map, write_ffmpeg_pgm, write_opencv_npy, write_st_map,
};
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::picture::PackedImage;
use visphere::sampling::{Background, Filter};
use visphere::view::{Projection, ReprojectionMap, View};

fn setup() -> (ReprojectionMap, PackedImage) {
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 300, 240).unwrap();
    let pinhole = UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 160, 120).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 20.0, -10.0, 5.0);
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let picture = image::RgbaImage::from_fn(300, 240, |x, y| {
        image::Rgba([
            (x * 255 / 299) as u8,
            (y * 255 / 239) as u8,
            ((x + y) % 256) as u8,
            255,
        ])
    });
    (map, PackedImage::from_rgba(&picture))
}

#[test]
fn st_map_applied_back_matches() {
    let dir = tempfile::tempdir().unwrap();
    let (map, picture) = setup();
    let path = dir.path().join("st.exr");
    write_st_map(&path, &map, visphere::io::atomic::Overwrite::Allow).unwrap();
    let back = read_st_map(&path, 300, 240).unwrap();
    let ours = visphere::cpu::remap::remap(&picture, &map, Filter::Bilinear, Background::default());
    let theirs =
        visphere::cpu::remap::remap(&picture, &back, Filter::Bilinear, Background::default());
    assert!(ours.max_lsb_difference(&theirs) <= 1);
}

#[test]
fn opencv_map_applied_back_matches() {
    let dir = tempfile::tempdir().unwrap();
    let (map, picture) = setup();
    let path = dir.path().join("map.npy");
    write_opencv_npy(&path, &map, visphere::io::atomic::Overwrite::Allow).unwrap();
    // cv2.remap semantics: map_x, map_y are source pixel positions; outside means the border.
    let back = read_opencv_npy(&path, 300, 240).unwrap();
    assert_eq!((back.width, back.height), (map.width, map.height));
    let ours = visphere::cpu::remap::remap(&picture, &map, Filter::Bilinear, Background::default());
    let theirs =
        visphere::cpu::remap::remap(&picture, &back, Filter::Bilinear, Background::default());
    assert_eq!(ours.max_lsb_difference(&theirs), 0);
}

#[test]
fn ffmpeg_maps_applied_back_match_nearest_sampling() {
    let dir = tempfile::tempdir().unwrap();
    let (map, picture) = setup();
    let path = dir.path().join("ff.pgm");
    write_ffmpeg_pgm(&path, &map, visphere::io::atomic::Overwrite::Allow).unwrap();
    let back = read_ffmpeg_pgm(&path, 300, 240).unwrap();
    assert_eq!((back.width, back.height), (map.width, map.height));
    // ffmpeg's remap takes the pixel at (xmap, ymap); out-of-range values give the fill colour:
    // nearest sampling at whole positions is that.
    let ours = visphere::cpu::remap::remap(&picture, &map, Filter::Nearest, Background::default());
    let theirs =
        visphere::cpu::remap::remap(&picture, &back, Filter::Nearest, Background::default());
    let differing = ours
        .pixels
        .iter()
        .zip(&theirs.pixels)
        .filter(|(a, b)| a != b)
        .count();
    // Rounding ties (positions exactly at .5) may fall either way.
    assert!(
        differing * 1000 < ours.pixels.len(),
        "{differing} pixels differ"
    );
    // A truncated or foreign file is an error naming it, not a panic.
    let (xs, _) = visphere::io::remap_maps::ffmpeg_map_paths(&path);
    let bytes = std::fs::read(&xs).unwrap();
    std::fs::write(&xs, &bytes[..bytes.len() / 2]).unwrap();
    let message = read_ffmpeg_pgm(&path, 300, 240).unwrap_err().to_string();
    assert!(
        message.contains("ff_x.pgm") && message.contains("bytes"),
        "{message}"
    );
    std::fs::write(dir.path().join("bad.npy"), b"\x93NUMPY\x01\x00\x05\x00{}").unwrap();
    assert!(read_opencv_npy(&dir.path().join("bad.npy"), 3, 3).is_err());
}
