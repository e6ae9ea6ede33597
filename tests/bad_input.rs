// SPDX-License-Identifier: MIT OR Apache-2.0
//! The README's bad-input table, walked: every kind of input against its faults, through the
//! real binary, with the exit code and the words of the one line visphere answers, and nothing
//! written. The table in the README is rendered from `CASES`; after changing a case, regenerate
//! it with `VISPHERE_BLESS=1 cargo test --release --test bad_input`.

mod common;

use std::path::Path;

use common::cli::visphere;

/// One row: the input, its fault, the files it needs, the command, the exit code, and words of
/// the answer (for a batch, of its summary).
struct Case {
    input: &'static str,
    fault: &'static str,
    files: &'static [(&'static str, &'static str)],
    args: &'static [&'static str],
    code: i32,
    says: &'static str,
}

const LENS: (&str, &str) = (
    "lens.toml",
    "k = 0.0\nwidth = 64\nheight = 64\nfov_deg = 200.0\n",
);
const VIEW: (&str, &str) = (
    "view.toml",
    "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\n",
);
const CORNERS: (&str, &str) = ("c.json", "[[[30,30],[34,30],[34,34],[30,34]]]");

#[rustfmt::skip]
const BAKE: &[&str] = &[
    "--device", "cpu", "bake", "--lens", "in.toml", "-o", "out.exr",
];
#[rustfmt::skip]
const BAKE_VIEW: &[&str] = &[
    "--device",
    "cpu",
    "bake",
    "--lens",
    "lens.toml",
    "--view",
    "in.toml",
    "-o",
    "out.npy",
];
#[rustfmt::skip]
const POSE: &[&str] = &[
    "--device",
    "cpu",
    "pose",
    "--lens",
    "lens.toml",
    "--corners",
    "in.json",
    "--marker-size",
    "0.1",
    "-o",
    "out.json",
];

/// `visphere lens import in.yaml -o out.toml`.
const IMPORT: &[&str] = &["lens", "import", "in.yaml", "-o", "out.toml"];

#[rustfmt::skip]
const CASES: &[Case] = &[
    Case { input: "lens", fault: "missing", files: &[], args: BAKE, code: 1, says: "in.toml: No such file" },
    Case { input: "lens", fault: "empty", files: &[("in.toml", "")], args: BAKE, code: 1, says: "field `k`: missing" },
    Case { input: "lens", fault: "truncated", files: &[("in.toml", "k = 0.0\nwidth = 64\nhei")], args: BAKE, code: 1, says: "line 3" },
    Case { input: "lens", fault: "wrong type", files: &[("in.toml", "k = \"zero\"\nwidth = 64\nheight = 64\nfov_deg = 200.0\n")], args: BAKE, code: 1, says: "expected f64" },
    Case { input: "lens", fault: "misspelt key", files: &[("in.toml", "k = 0.0\nwidht = 64\nheight = 64\nfov_deg = 200.0\n")], args: BAKE, code: 1, says: "widht" },
    Case { input: "lens", fault: "out of range", files: &[("in.toml", "k = 1.5\nwidth = 64\nheight = 64\nfov_deg = 90.0\n")], args: BAKE, code: 1, says: "field `k`: 1.5 is outside [-1, 1]" },
    Case { input: "lens", fault: "out of range, huge", files: &[("in.toml", "model = \"mei\"\nwidth = 64\nheight = 48\nfx = 30.0\nxi = -1e300\ndistortion = [0.0, 0.0, 0.0, 0.0]\n")], args: BAKE, code: 1, says: "field `xi`: -1e300 is not a mirror parameter ≥ 0" },
    Case { input: "lens", fault: "NaN", files: &[("in.toml", "k = nan\nwidth = 64\nheight = 64\nfov_deg = 200.0\n")], args: BAKE, code: 1, says: "field `k`: NaN" },
    Case { input: "lens", fault: "infinite", files: &[("in.toml", "k = 0.0\nwidth = 64\nheight = 64\nfov_deg = inf\n")], args: BAKE, code: 1, says: "field `fov_deg`: inf" },
    Case { input: "lens", fault: "zero size", files: &[("in.toml", "k = 0.0\nwidth = 0\nheight = 64\nfov_deg = 200.0\n")], args: BAKE, code: 1, says: "field `width`: must be at least 1 pixel" },
    Case { input: "lens", fault: "negative size", files: &[("in.toml", "k = 0.0\nwidth = -3\nheight = 64\nfov_deg = 200.0\n")], args: BAKE, code: 1, says: "expected u32" },
    Case { input: "lens", fault: "huge", files: &[("in.toml", "k = 0.0\nwidth = 1000000\nheight = 1000000\nfov_deg = 200.0\n")], args: BAKE, code: 1, says: "above visphere's limit" },
    Case { input: "lens", fault: "focal length huge", files: &[("in.toml", "model = \"universal\"\nk = -0.7\nwidth = 28\nheight = 13\nfx = 1e308\n")], args: BAKE, code: 1, says: "field `fx`: 1e308 px is above visphere's limit of 1e12 px" },
    Case { input: "lens", fault: "field of view too small", files: &[("in.toml", "k = 0.5\nwidth = 640\nheight = 480\nfov_deg = 1e-11\n")], args: BAKE, code: 1, says: "field `fov_deg`: gives a focal length of 3666929888837269 px, above visphere's limit of 1e12 px (a pixel of 1e-12 rad): widen it" },
    Case { input: "calibration", fault: "focal length huge", files: &[("in.yaml", "cam0:\n  camera_model: pinhole\n  intrinsics: [1e20, 1e20, 320.0, 240.0]\n  distortion_model: radtan\n  distortion_coeffs: [0.0, 0.0, 0.0, 0.0]\n  resolution: [640, 480]\n")], args: IMPORT, code: 1, says: "1e20 px is above visphere's limit of 1e12 px" },
    Case { input: "lens", fault: "endless (a device)", files: &[], args: &["--device", "cpu", "bake", "--lens", "/dev/zero", "-o", "out.exr"], code: 1, says: "/dev/zero: more than 268435456 bytes, above visphere's limit of 268435456 for a text file" },
    Case { input: "lens", fault: "principal point far off the picture", files: &[("in.toml", "model = \"kb4\"\nwidth = 64\nheight = 48\nfx = 30.0\ncx = 1e308\ndistortion = [0.0, 0.0, 0.0, 0.0]\n")], args: BAKE, code: 1, says: "field `cx`: 1e308: the principal point is more than 64 picture sizes (64 px) off the picture" },
    Case { input: "lens", fault: "sees less than a pixel", files: &[("in.toml", "k = 0.0\nwidth = 64\nheight = 48\nfocal_px = 1e-300\n")], args: BAKE, code: 1, says: "field `focal_px`: 1e-300 px: the pixel (32.5, 23.5) beside the principal point has no ray" },
    Case { input: "lens", fault: "unknown model", files: &[("in.toml", "model = \"kannala\"\nk = 0.0\n")], args: BAKE, code: 1, says: "unknown model \"kannala\"" },
    Case { input: "lens", fault: "control characters (a terminal escape)", files: &[("in.toml", "\"\\u001b]0;pwned\\u0007\" = 1\n")], args: BAKE, code: 1, says: "unknown field `\\u{1b}]0;pwned\\u{7}`" },
    Case { input: "lens (calibrated)", fault: "wrong coefficient count", files: &[("in.toml", "model = \"kb4\"\nwidth = 64\nheight = 64\nfx = 30.0\ndistortion = [0.1, 0.2]\n")], args: BAKE, code: 1, says: "field `distortion`: 2 coefficients; a kb4 lens takes 4" },
    Case { input: "lens (calibrated)", fault: "parameter of another model", files: &[("in.toml", "model = \"fov\"\nwidth = 64\nheight = 64\nfx = 30.0\nw = 1.0\nxi = 0.5\n")], args: BAKE, code: 1, says: "field `xi`: does not apply to a fov lens" },
    Case { input: "lens (calibrated)", fault: "tilted sensor", files: &[("in.toml", "model = \"opencv\"\nwidth = 64\nheight = 64\nfx = 30.0\ndistortion = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0]\n")], args: BAKE, code: 1, says: "tilted-sensor terms" },
    Case { input: "lens (calibrated)", fault: "coefficient out of range", files: &[("in.toml", "model = \"opencv\"\nwidth = 64\nheight = 48\nfx = 50.0\ndistortion = [0.1, 1e308, 0.002, 0.002]\n")], args: BAKE, code: 1, says: "coefficient 1e308 is out of range: at most 1e12 in magnitude" },
    Case { input: "lens (calibrated)", fault: "pixels 10⁹ times taller than wide", files: &[("in.toml", "model = \"eucm\"\nwidth = 64\nheight = 48\nfx = 30.0\nfy = 142949672951.5\nalpha = 0.6\nbeta = 1.1\n")], args: BAKE, code: 1, says: "field `fy`: 142949672951.5 is 4.765e9 times fx (30): fx and fy may differ at most 100 times" },
    Case { input: "lens (calibrated)", fault: "sees less than a pixel", files: &[("in.toml", "model = \"eucm\"\nwidth = 64\nheight = 48\nfx = 30.0\nalpha = 0.6\nbeta = 1e12\n")], args: BAKE, code: 1, says: "field `beta`: the pixel (32.5, 23.5) beside the principal point has no ray" },
    Case { input: "calibration", fault: "missing", files: &[], args: IMPORT, code: 1, says: "in.yaml: No such file" },
    Case { input: "calibration", fault: "empty", files: &[("in.yaml", "")], args: IMPORT, code: 1, says: "in.yaml: not a calibration file" },
    Case { input: "calibration", fault: "truncated", files: &[("in.yaml", "cam0:\n  camera_model: pinhole\n  intrinsics: [461.6, 460.1")], args: IMPORT, code: 1, says: "in.yaml: not YAML" },
    Case { input: "calibration", fault: "missing key", files: &[("in.yaml", "cam0:\n  camera_model: pinhole\n  intrinsics: [461.6, 460.1, 362.7, 246.0]\n  distortion_model: radtan\n  distortion_coeffs: [0.0, 0.0, 0.0, 0.0]\n")], args: IMPORT, code: 1, says: "key `cam0.resolution` is missing" },
    Case { input: "calibration", fault: "wrong coefficient count", files: &[("in.yaml", "cam0:\n  camera_model: pinhole\n  intrinsics: [461.6, 460.1, 362.7, 246.0]\n  distortion_model: equidistant\n  distortion_coeffs: [0.1, 0.0]\n  resolution: [752, 480]\n")], args: IMPORT, code: 1, says: "2 coefficients for `equidistant`, expected 4" },
    Case { input: "calibration", fault: "unknown model", files: &[("in.yaml", "model_type: SCARAMUZZA\nimage_width: 640\nimage_height: 480\nprojection_parameters: {}\n")], args: IMPORT, code: 1, says: "model_type `SCARAMUZZA` is not supported" },
    Case { input: "calibration", fault: "no such camera", files: &[("in.yaml", "cam0:\n  camera_model: omni\n  intrinsics: [0.8, 833.0, 830.3, 373.8, 253.7]\n  distortion_model: none\n  resolution: [752, 480]\n")], args: &["lens", "import", "in.yaml", "--camera", "cam3", "-o", "out.toml"], code: 1, says: "no camera `cam3` in this file; it holds 0: cam0" },
    Case { input: "calibration", fault: "NaN", files: &[("in.json", "{\"calib_dimension\": {\"w\": 64, \"h\": 48}, \"fisheye_params\": {\"camera_matrix\": [[30, 0, 32], [0, 30, 24], [0, 0, 1]], \"distortion_coeffs\": [0.1, 0.0, 0.0, \"nan\"]}}")], args: &["lens", "import", "in.json", "-o", "out.toml"], code: 1, says: "`\"nan\"` is not a finite number" },
    Case { input: "calibration", fault: "principal point far off the picture", files: &[("in.yaml", "cam0:\n  camera_model: pinhole\n  intrinsics: [461.6, 460.1, 362.7, 4e8]\n  distortion_model: radtan\n  distortion_coeffs: [0.0, 0.0, 0.0, 0.0]\n  resolution: [752, 480]\n")], args: IMPORT, code: 1, says: "key `cam0.intrinsics`: lens: field `cy`: 400000000: the principal point is more than 64 picture sizes (480 px) off the picture" },
    Case { input: "calibration", fault: "huge", files: &[("in.yaml", "cam0:\n  camera_model: omni\n  intrinsics: [0.8, 833.0, 830.3, 373.8, 253.7]\n  distortion_model: none\n  resolution: [1000000, 1000000]\n")], args: IMPORT, code: 1, says: "above visphere's limit" },
    Case { input: "vector map", fault: "garbage", files: &[("in.exr", "garbage")], args: &["--device", "cpu", "bake", "--lens", "in.exr", "-o", "out.exr"], code: 1, says: "in.exr: reading EXR" },
    Case { input: "vector map", fault: "wrong type (not a PNG's bytes)", files: &[("in.png", "GIF89a")], args: &["--device", "cpu", "bake", "--lens", "in.png", "-o", "out.exr"], code: 1, says: "in.png: not a PNG: its bytes are a GIF file (a vector map is EXR or 16-bit PNG)" },
    Case { input: "view", fault: "a vector map", files: &[LENS, ("map.exr", "not read")], args: &["--device", "cpu", "render", "--view", "map.exr", "-o", "out.png"], code: 1, says: "map.exr: field `model`: a vector map cannot be a view yet" },
    Case { input: "view", fault: "misspelt key", files: &[LENS, ("in.toml", "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\nyaw = 3.0\n")], args: BAKE_VIEW, code: 1, says: "yaw" },
    Case { input: "view", fault: "two orientations", files: &[LENS, ("in.toml", "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\nyaw_deg = 3.0\nrotation = [[1,0,0],[0,1,0],[0,0,1]]\n")], args: BAKE_VIEW, code: 1, says: "either rotation or yaw/pitch/roll" },
    Case { input: "view", fault: "not a rotation", files: &[LENS, ("in.toml", "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\nrotation = [[1,0,0],[0,1,0],[0,0,2]]\n")], args: BAKE_VIEW, code: 1, says: "is not a rotation matrix" },
    Case { input: "view", fault: "huge", files: &[LENS, ("in.toml", "projection = \"equirectangular\"\nwidth = 1000000\nheight = 500000\n")], args: BAKE_VIEW, code: 1, says: "above visphere's limit" },
    Case { input: "poses (face_marker)", fault: "truncated", files: &[LENS, ("in.toml", "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\nface_marker = { poses = \"p.json\", id = \"m\" }\n"), ("p.json", "{\"quads\": [")], args: BAKE_VIEW, code: 1, says: "p.json: not a pose file" },
    Case { input: "poses (face_marker)", fault: "no such quad", files: &[LENS, ("in.toml", "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\nface_marker = { poses = \"p.json\", id = \"m\" }\n"), ("p.json", "{\"quads\": []}")], args: BAKE_VIEW, code: 1, says: "no quad with id \"m\"" },
    Case { input: "corners", fault: "empty", files: &[LENS, ("in.json", "")], args: POSE, code: 1, says: "in.json: not valid JSON" },
    Case { input: "corners", fault: "truncated", files: &[LENS, ("in.json", "{\"quads\": [")], args: POSE, code: 1, says: "in.json: not valid JSON" },
    Case { input: "corners", fault: "wrong shape", files: &[LENS, ("in.json", "{\"quad\": []}")], args: POSE, code: 1, says: "expected {\"quads\": [...]}" },
    Case { input: "corners", fault: "out of range", files: &[LENS, ("in.json", "[[[1,2],[3,4],[5,6],[7,1e999]]]")], args: POSE, code: 1, says: "number out of range" },
    Case { input: "corners", fault: "three corners (one quad)", files: &[LENS, ("in.json", "[[[1,2],[3,4],[5,6]]]")], args: POSE, code: 3, says: "expected 4 corners, got 3" },
    Case { input: "corners", fault: "degenerate quad", files: &[LENS, ("in.json", "[[[30,30],[30,30],[34,34],[30,34]]]")], args: POSE, code: 3, says: "0:" },
    Case { input: "pictures (batch)", fault: "empty, garbage", files: &[LENS, VIEW, ("pics/empty.png", ""), ("pics/garbage.jpg", "garbage")], args: &["--device", "cpu", "rectify", "--lens", "lens.toml", "--view", "view.toml", "pics", "--output-dir", "out"], code: 3, says: "pics/garbage.jpg: reading the picture" },
    Case { input: "pictures (batch)", fault: "truncated (a JPEG cut short)", files: &[LENS, VIEW, ("pics/cut.jpg", "@fixture pictures/room-64x64-cut-short.jpg")], args: &["--device", "cpu", "rectify", "--lens", "lens.toml", "--view", "view.toml", "pics", "--output-dir", "out"], code: 3, says: "pics/cut.jpg: reading the picture: its image data ends before its last pixel: a truncated or corrupt JPEG" },
    Case { input: "pictures (batch)", fault: "wrong size", files: &[LENS, VIEW, ("pics/small.png", "@fixture pictures/room-32x24.png")], args: &["--device", "cpu", "rectify", "--lens", "lens.toml", "--view", "view.toml", "pics", "--output-dir", "out"], code: 3, says: "pics/small.png: the picture is 32x24 but the lens is 64x64" },
    Case { input: "pictures (batch)", fault: "a folder with none", files: &[LENS, VIEW, ("pics/notes.txt", "no pictures here")], args: &["--device", "cpu", "rectify", "--lens", "lens.toml", "--view", "view.toml", "pics", "--output-dir", "out"], code: 1, says: "folder pics holds no pictures (.jpg, .jpeg, .png, .tif, .tiff, .exr)" },
    Case { input: "pictures (detect batch)", fault: "empty, garbage", files: &[LENS, ("pics/empty.png", ""), ("pics/garbage.jpg", "garbage")], args: &["--device", "cpu", "detect", "--lens", "lens.toml", "--markers", "aruco:4x4_50", "pics", "-o", "out"], code: 3, says: "2 of 2 pictures failed" },
    Case { input: "markers (render)", fault: "no such id", files: &[VIEW, ("m.toml", "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 50\nside = 0.2\ncentre = [0, 0, 1]\n")], args: &["--device", "cpu", "render", "--view", "view.toml", "--scene", "walls", "--markers", "m.toml", "-o", "out.png"], code: 1, says: "aruco:4x4_50 has no marker 50 (ids 0 to 49)" },
    Case { input: "markers (render)", fault: "zero side", files: &[VIEW, ("m.toml", "[[marker]]\nfamily = \"apriltag:36h11\"\nid = 1\nside = 0.0\ncentre = [0, 0, 1]\n")], args: &["--device", "cpu", "render", "--view", "view.toml", "--scene", "walls", "--markers", "m.toml", "-o", "out.png"], code: 1, says: "its side must be positive" },
    Case { input: "markers (render)", fault: "out of the room", files: &[VIEW, ("m.toml", "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 7\nside = 0.5\ncentre = [0, 0, 5]\n")], args: &["--device", "cpu", "render", "--view", "view.toml", "--scene", "walls", "--markers", "m.toml", "-o", "out.png"], code: 1, says: "its card reaches 5.000 m from the room's centre along an axis, out of the room" },
    Case { input: "command line", fault: "unknown marker family", files: &[LENS], args: &["--device", "cpu", "detect", "--lens", "lens.toml", "--markers", "aruco:9x9_50", "lens.toml"], code: 1, says: "unknown marker family `aruco:9x9_50`" },
    Case { input: "picture", fault: "empty", files: &[CORNERS, ("in.png", "")], args: &["--device", "cpu", "rectify-quad", "in.png", "--corners", "c.json", "-o", "out.png"], code: 1, says: "in.png: reading the picture" },
    Case { input: "pictures (compare)", fault: "a folder or a device", files: &[("a.png", "")], args: &["compare", "/dev/zero", "a.png"], code: 1, says: "/dev/zero: not a file (a folder, a pipe or a device)" },
    Case { input: "pictures (rectify-quad)", fault: "a device", files: &[CORNERS], args: &["--device", "cpu", "rectify-quad", "/dev/zero", "--corners", "c.json", "-o", "out.png"], code: 1, says: "/dev/zero: not a file (a folder, a pipe or a device)" },
    Case { input: "pictures (compare)", fault: "sizes differ", files: &[("a.png", "@fixture pictures/room-32x24.png"), ("b.jpg", "@fixture pictures/room-64x64.jpg")], args: &["compare", "a.png", "b.jpg"], code: 1, says: "the pictures differ in size: 32x24 and 64x64" },
    Case { input: "command line", fault: "NaN marker size", files: &[LENS, CORNERS], args: &["--device", "cpu", "pose", "--lens", "lens.toml", "--corners", "c.json", "--marker-size", "nan"], code: 1, says: "must be positive" },
    Case { input: "command line", fault: "zero aspect", files: &[CORNERS, ("in.png", "")], args: &["--device", "cpu", "rectify-quad", "in.png", "--corners", "c.json", "-o", "out.png", "--aspect", "0"], code: 1, says: "not a positive ratio" },
    Case { input: "command line", fault: "shard out of range", files: &[LENS, VIEW], args: &["--device", "cpu", "rectify", "--lens", "lens.toml", "--view", "view.toml", "lens.toml", "--output-dir", "out", "--shard", "3/2"], code: 1, says: "needs 0 <= I < N, got 3/2" },
    Case { input: "command line", fault: "NaN camera", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "--camera", "1,nan,0", "-o", "out.png"], code: 1, says: "is not X,Y,Z" },
    Case { input: "command line", fault: "camera out of the room", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "--camera", "5,0,0", "-o", "out.png"], code: 1, says: "--camera 5,0,0: camera at 5, 0, 0 m: not inside the room" },
    Case { input: "command line", fault: "camera for the checker", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "--scene", "checker", "--camera", "0.5,0,0", "-o", "out.png"], code: 1, says: "--camera places the camera in a room scene (room, markers, walls); `--scene checker` lies at infinity" },
    Case { input: "command line", fault: "interpolation for a room scene", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "--interpolation", "bicubic", "-o", "out.png"], code: 1, says: "--interpolation samples an environment picture (--scene PICTURE); `--scene room` is rendered" },
    Case { input: "command line", fault: "two outputs one file", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "-o", "out.png", "--truth", "./out.png"], code: 1, says: "./out.png: named for two outputs of one run (also named out.png); each output needs its own file" },
    Case { input: "command line", fault: "two outputs one file (pose)", files: &[LENS, CORNERS, ("d.png", "")], args: &["--device", "cpu", "pose", "--lens", "lens.toml", "--corners", "c.json", "--marker-size", "0.1", "-o", "out.png", "--draw", "d.png", "--draw-output", "out.png"], code: 1, says: "out.png: named for two outputs of one run; each output needs its own file" },
    Case { input: "command line", fault: "difference picture not PNG", files: &[("a.png", "")], args: &["compare", "a.png", "a.png", "--diff", "d.jpg"], code: 1, says: "d.jpg: a difference picture is written as .png" },
    Case { input: "command line", fault: "difference picture is the mask", files: &[("a.png", ""), ("m.png", "mine")], args: &["compare", "a.png", "a.png", "--mask", "m.png", "--diff", "m.png", "--overwrite"], code: 1, says: "m.png: the output is also an input; inputs are never overwritten" },
    Case { input: "command line", fault: "picture size not whole pixels", files: &[CORNERS], args: &["focal", "--corners", "c.json", "--image-size", "64.5x48"], code: 1, says: "--image-size `64.5` in `64.5x48` is not a size in pixels" },
    Case { input: "command line", fault: "principal point far off the picture", files: &[CORNERS], args: &["focal", "--corners", "c.json", "--image-size", "64x48", "--principal-point=1e200,0"], code: 1, says: "--principal-point: the principal point (1e200, 0.0) is more than the picture's size off the 64x48 picture" },
    Case { input: "command line", fault: "picture format not written", files: &[CORNERS, ("in.png", "")], args: &["--device", "cpu", "rectify-quad", "in.png", "--corners", "c.json", "-o", "out.webp"], code: 1, says: "out.webp: a picture is written as .png, .jpg, .tif or .exr" },
    Case { input: "command line", fault: "output without an extension", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "-o", "out"], code: 1, says: "out: a picture is written as .png, .jpg, .tif or .exr" },
    Case { input: "command line", fault: "supersample out of range", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "--supersample", "9", "-o", "out.png"], code: 2, says: "9 is not in 1..=8" },
    Case { input: "command line", fault: "existing output", files: &[LENS, ("out.exr", "mine")], args: &["--device", "cpu", "bake", "--lens", "lens.toml", "-o", "out.exr"], code: 1, says: "already exists" },
    Case { input: "command line", fault: "output is a folder", files: &[LENS, ("out.exr/keep", "mine")], args: &["--device", "cpu", "bake", "--lens", "lens.toml", "-o", "out.exr", "--overwrite"], code: 1, says: "out.exr: is a folder; an output is a file (name one inside it)" },
    Case { input: "command line", fault: "output's folder missing", files: &[LENS], args: &["--device", "cpu", "bake", "--lens", "lens.toml", "-o", "maps/out.exr"], code: 1, says: "maps/out.exr: cannot be written: its folder maps does not exist" },
    Case { input: "command line", fault: "output folder is a file", files: &[LENS, VIEW], args: &["--device", "cpu", "rectify", "--lens", "lens.toml", "--view", "view.toml", "lens.toml", "--output-dir", "view.toml/out"], code: 1, says: "view.toml/out: cannot hold the outputs: view.toml is a file, not a folder" },
    Case { input: "command line", fault: "`-` for a file output", files: &[VIEW], args: &["--device", "cpu", "render", "--view", "view.toml", "-o", "out.png", "--truth", "-"], code: 1, says: "-: the standard output takes no file here: this output is written to a file, name one" },
    Case { input: "command line", fault: "--size for a forward LUT", files: &[LENS, VIEW], args: &["--device", "cpu", "lut", "--lens", "lens.toml", "--view", "view.toml", "--size", "4x4", "-o", "out.exr"], code: 2, says: "the argument '--view <VIEW>' cannot be used with '--size <SIZE>'" },
    Case { input: "command line", fault: "--markers with a corner file", files: &[LENS, CORNERS], args: &["--device", "cpu", "pose", "--lens", "lens.toml", "--corners", "c.json", "--marker-size", "0.1", "--markers", "aruco:4x4_50"], code: 2, says: "cannot be used with '--markers <MARKERS>'" },
    Case { input: "command line", fault: "--half for a PNG map", files: &[LENS], args: &["--device", "cpu", "bake", "--lens", "lens.toml", "--half", "-o", "out.png"], code: 1, says: "--half applies to EXR output; PNG is 16-bit" },
    Case { input: "command line", fault: "negative tolerance", files: &[], args: &["compare", "a.png", "b.png", "--max-lsb=-1"], code: 1, says: "--max-lsb -1: a tolerance of 0 LSB or more" },
    Case { input: "command line", fault: "a .json file for a batch", files: &[LENS, ("a.png", ""), ("b.png", "")], args: &["--device", "cpu", "detect", "--lens", "lens.toml", "--markers", "aruco:4x4_50", "a.png", "b.png", "-o", "out.json"], code: 1, says: "out.json: several pictures write one file each into a folder; name a folder for their corner files, not a .json file" },
    Case { input: "command line", fault: "output is the input", files: &[LENS, CORNERS], args: &["--device", "cpu", "pose", "--lens", "lens.toml", "--corners", "c.json", "--marker-size", "0.1", "-o", "c.json", "--overwrite"], code: 1, says: "inputs are never overwritten" },
];

/// A case file's bytes: its text, or where the text is `@fixture PATH`, the bytes of
/// `tests/fixtures/PATH` (pictures, which are not text; `tests/fixtures/pictures/README.md`
/// says how each was made).
fn contents(text: &str) -> Vec<u8> {
    match text.strip_prefix("@fixture ") {
        Some(fixture) => {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/fixtures")
                .join(fixture);
            std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        }
        None => text.as_bytes().to_vec(),
    }
}

/// The table as the README shows it.
fn table() -> String {
    let mut text = String::from("| input | fault | command | answer |\n|---|---|---|---|\n");
    for case in CASES {
        let command = case.args.join(" ").replace('|', "\\|");
        text.push_str(&format!(
            "| {} | {} | `visphere {command}` | exit {}: \"{}\" |\n",
            case.input,
            case.fault,
            case.code,
            case.says.replace('|', "\\|")
        ));
    }
    text
}

#[test]
fn every_bad_input_of_the_readme_table_gets_its_answer() {
    for (row, case) in CASES.iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for (name, text) in case.files {
            let path = d.join(name);
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(path, contents(text)).unwrap();
        }
        let before: Vec<_> = walk(d);
        let run = visphere(d, case.args);
        let what = format!("row {row} ({} / {})", case.input, case.fault);
        assert_eq!(run.code(), case.code, "{what}: {}", run.stderr());
        let stderr = run.stderr();
        assert!(stderr.contains(case.says), "{what}: {stderr}");
        if case.code == 1 {
            assert_eq!(
                stderr.trim_end().lines().count(),
                1,
                "{what}: not one line:\n{stderr}"
            );
        }
        // Nothing written but what a batch or a solver reports; every input file unchanged.
        for (name, text) in case.files {
            assert!(
                std::fs::read(d.join(name)).unwrap() == contents(text),
                "{what}: {name} changed"
            );
        }
        let after = walk(d);
        let new: Vec<_> = after.iter().filter(|p| !before.contains(p)).collect();
        let allowed = |p: &&String| p.starts_with("out") && (case.code == 3 || p.ends_with('/'));
        assert!(new.iter().all(allowed), "{what}: wrote {new:?}");
    }
}

/// Every path under `dir`, relative, folders ending in '/'.
fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(folder) = stack.pop() {
        for entry in std::fs::read_dir(&folder).unwrap().flatten() {
            let path = entry.path();
            let relative = path
                .strip_prefix(dir)
                .unwrap()
                .to_string_lossy()
                .into_owned();
            if path.is_dir() {
                out.push(relative + "/");
                stack.push(path);
            } else {
                out.push(relative);
            }
        }
    }
    out
}

#[test]
fn the_readme_table_is_the_cases() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let (start, end) = ("<!-- bad-input-table -->\n", "<!-- /bad-input-table -->");
    let from = readme.find(start).expect("the README's bad-input table") + start.len();
    let to = readme.find(end).expect("its end marker");
    let expected = table();
    if std::env::var("VISPHERE_BLESS").is_ok_and(|v| v == "1") {
        let blessed = format!("{}{expected}{}", &readme[..from], &readme[to..]);
        std::fs::write(&path, blessed).unwrap();
        return;
    }
    assert!(
        readme[from..to] == expected,
        "the README's bad-input table is not the cases; regenerate it with VISPHERE_BLESS=1 cargo test --release --test bad_input"
    );
}
