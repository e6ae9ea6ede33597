// SPDX-License-Identifier: MIT OR Apache-2.0
//! Exported reprojection maps (ST map, OpenCV .npy, ffmpeg PGM) applied back reproduce
//! visphere's own reprojection, each read in its format's documented convention.

use visphere::io::remap_maps::{
    ffmpeg_map_paths, read_st_map, write_ffmpeg_pgm, write_opencv_npy, write_st_map,
};
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::picture::PackedImage;
use visphere::sampling::{Background, Filter};
use visphere::view::{Projection, REPROJECT_INVALID, ReprojectionMap, View};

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

fn max_difference(a: &PackedImage, b: &PackedImage) -> u8 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| {
            x.to_le_bytes()
                .iter()
                .zip(y.to_le_bytes())
                .map(|(p, q)| p.abs_diff(q))
                .max()
                .unwrap_or(0)
        })
        .max()
        .unwrap_or(0)
}

#[test]
fn st_map_applied_back_matches() {
    let dir = tempfile::tempdir().unwrap();
    let (map, picture) = setup();
    let path = dir.path().join("st.exr");
    write_st_map(&path, &map).unwrap();
    let back = read_st_map(&path, 300, 240).unwrap();
    let ours = visphere::cpu::remap::remap(&picture, &map, Filter::Bilinear, Background::default());
    let theirs =
        visphere::cpu::remap::remap(&picture, &back, Filter::Bilinear, Background::default());
    assert!(max_difference(&ours, &theirs) <= 1);
}

/// A minimal .npy reader for the float32 (H, W, 2) arrays visphere writes.
fn read_npy(path: &std::path::Path) -> (usize, usize, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(
        header.contains("'descr': '<f4'")
            && header.ends_with('\n')
            && (10 + header_len).is_multiple_of(64)
    );
    let shape = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let dims: Vec<usize> = shape
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    let data = bytes[10 + header_len..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    (dims[0], dims[1], data)
}

#[test]
fn opencv_map_applied_back_matches() {
    let dir = tempfile::tempdir().unwrap();
    let (map, picture) = setup();
    let path = dir.path().join("map.npy");
    write_opencv_npy(&path, &map).unwrap();
    let (h, w, data) = read_npy(&path);
    assert_eq!((w as u32, h as u32), (map.width, map.height));
    // cv2.remap semantics: map_x, map_y are source pixel positions; outside means the border.
    let coords = data
        .chunks_exact(2)
        .map(|c| {
            if c[0] < -0.5 {
                [REPROJECT_INVALID; 2]
            } else {
                [c[0], c[1]]
            }
        })
        .collect();
    let back = ReprojectionMap {
        coords,
        ..map.clone()
    };
    let ours = visphere::cpu::remap::remap(&picture, &map, Filter::Bilinear, Background::default());
    let theirs =
        visphere::cpu::remap::remap(&picture, &back, Filter::Bilinear, Background::default());
    assert_eq!(max_difference(&ours, &theirs), 0);
}

fn read_pgm16(path: &std::path::Path) -> (usize, usize, Vec<u16>) {
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&bytes[..32]).into_owned();
    let mut fields = text.split_whitespace();
    assert_eq!(fields.next(), Some("P5"));
    let w: usize = fields.next().unwrap().parse().unwrap();
    let h: usize = fields.next().unwrap().parse().unwrap();
    assert_eq!(fields.next(), Some("65535"));
    let start = bytes.len() - w * h * 2;
    (
        w,
        h,
        bytes[start..]
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect(),
    )
}

#[test]
fn ffmpeg_maps_applied_back_match_nearest_sampling() {
    let dir = tempfile::tempdir().unwrap();
    let (map, picture) = setup();
    let path = dir.path().join("ff.pgm");
    write_ffmpeg_pgm(&path, &map).unwrap();
    let (xs, ys) = ffmpeg_map_paths(&path);
    let (w, h, x_map) = read_pgm16(&xs);
    let (_, _, y_map) = read_pgm16(&ys);
    assert_eq!((w as u32, h as u32), (map.width, map.height));
    // ffmpeg's remap takes the pixel at (xmap, ymap); out-of-range values give the fill colour.
    let ours = visphere::cpu::remap::remap(&picture, &map, Filter::Nearest, Background::default());
    let mut differing = 0;
    for i in 0..w * h {
        let expected = if x_map[i] == u16::MAX {
            0
        } else {
            picture.pixels[y_map[i] as usize * 300 + x_map[i] as usize]
        };
        differing += usize::from(expected != ours.pixels[i]);
    }
    // Rounding ties (positions exactly at .5) may fall either way.
    assert!(differing * 1000 < w * h, "{differing} pixels differ");
}
