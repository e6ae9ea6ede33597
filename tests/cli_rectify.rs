// SPDX-License-Identifier: MIT OR Apache-2.0
//! The real `visphere rectify`, `rectify-quad` and `focal` commands, run in a temporary directory.

mod common;

use common::cli::{rectify_args, visphere, visphere_with_env, write};

#[test]
fn rectify_quad_and_focal_work_on_the_demo_poster() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    visphere(d, &["demo"]).success();
    let photo = "demo-out/poster-photo.png";
    let corners = "demo-out/poster-corners.json";
    for device in ["cpu", "auto"] {
        let out = format!("rect-{device}.png");
        let run = visphere(
            d,
            &[
                "--device",
                device,
                "rectify-quad",
                photo,
                "--corners",
                corners,
                "-o",
                &out,
                "--width",
                "420",
            ],
        )
        .success();
        assert!(run.stdout().contains("recovered"), "{}", run.stdout());
        let image = image::open(d.join(&out)).unwrap();
        assert_eq!(image.width(), 420);
        // The recovered aspect (about 1.41) sets the height.
        assert!(
            (image.height() as i32 - 297).abs() <= 3,
            "height {}",
            image.height()
        );
    }
    // A given aspect, JPEG output, the whole frame kept.
    let run_said = |run: &common::cli::Run, words: &str| run.stderr().contains(words);
    let kept_frame = visphere(
        d,
        &[
            "rectify-quad",
            photo,
            "--corners",
            corners,
            "-o",
            "a.jpg",
            "--aspect",
            "4:3",
            "--height",
            "300",
            "--interpolation",
            "lanczos3",
            "--keep-frame",
            "--background",
            "#336699",
        ],
    )
    .success();
    assert!(
        !run_said(&kept_frame, "keeps no alpha"),
        "{}",
        kept_frame.stderr()
    );
    let kept = image::open(d.join("a.jpg")).unwrap();
    assert!(kept.width() > 400 && kept.height() > 300);
    // A half-transparent background in a JPEG: written opaque, with a notice saying so.
    let half = visphere(
        d,
        &[
            "rectify-quad",
            photo,
            "--corners",
            corners,
            "-o",
            "half.jpg",
            "--aspect",
            "4:3",
            "--keep-frame",
            "--background",
            "#33669980",
        ],
    )
    .success();
    let says = "JPEG keeps no alpha: the background's colour is written opaque, its alpha 0.502";
    assert!(run_said(&half, says), "{}", half.stderr());
    // A physical size and a resolution set the output size.
    visphere(
        d,
        &[
            "rectify-quad",
            photo,
            "--corners",
            corners,
            "-o",
            "a3.png",
            "--size",
            "0.42x0.297",
            "--pixels-per-unit",
            "1000",
        ],
    )
    .success();
    let a3 = image::open(d.join("a3.png")).unwrap();
    assert_eq!((a3.width(), a3.height()), (420, 297));
    // The photo as an EXR (8-bit values as floats): read as every picture is (image::open had
    // no EXR decoder), warped at 8 bits with a notice, to the PNG's very pixels.
    let photo_picture = visphere::io::picture::read_picture(&d.join(photo)).unwrap();
    let float = match photo_picture {
        visphere::picture::Picture::Rgba8(packed) => visphere::picture::FloatImage {
            width: packed.width,
            height: packed.height,
            pixels: packed
                .pixels
                .iter()
                .map(|p| p.to_le_bytes().map(|b| f32::from(b) / 255.0))
                .collect(),
            unit_range: false,
        },
        other => panic!("the demo's photo is {}", other.depth_name()),
    };
    visphere::io::picture::write_picture_at_depth(
        &d.join("photo.exr"),
        &visphere::picture::Picture::Float(float),
        Default::default(),
    )
    .unwrap();
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "rectify-quad",
            "photo.exr",
            "--corners",
            corners,
            "-o",
            "from-exr.png",
            "--width",
            "420",
        ],
    )
    .success();
    assert!(
        run.stderr()
            .contains("the float picture is warped at 8 bits"),
        "{}",
        run.stderr()
    );
    let from_exr = image::open(d.join("from-exr.png")).unwrap().into_rgba8();
    let from_png = image::open(d.join("rect-cpu.png")).unwrap().into_rgba8();
    assert!(
        from_exr == from_png,
        "the EXR's warp differs from the PNG's"
    );
    // Written as EXR too (the `image` crate has no EXR encoder built in): the same values, as
    // floats.
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "rectify-quad",
            photo,
            "--corners",
            corners,
            "-o",
            "to-exr.exr",
            "--width",
            "420",
        ],
    )
    .success();
    let to_exr = visphere::io::picture::read_picture(&d.join("to-exr.exr")).unwrap();
    let visphere::picture::Picture::Float(to_exr) = to_exr else {
        panic!("an EXR is read as floats");
    };
    assert_eq!((to_exr.width, to_exr.height), from_png.dimensions());
    for (f, p) in to_exr.pixels.iter().zip(from_png.pixels()) {
        assert!(
            f.iter()
                .zip(p.0)
                .all(|(f, b)| (f * 255.0 - f32::from(b)).abs() < 1e-3),
            "{f:?} is not {p:?}"
        );
    }
    // focal: JSON with the focal length near the true 1150 px, its field of view, the aspect.
    let run = visphere(
        d,
        &["focal", "--corners", corners, "--image-size", "1600x1200"],
    )
    .success();
    let out: serde_json::Value = serde_json::from_str(&run.stdout()).unwrap();
    let quad = &out["quads"][0];
    let f = quad["focal_px"].as_f64().unwrap();
    assert!((f - 1150.0).abs() < 20.0, "{f}");
    assert!(quad["fov_deg"]["horizontal"].as_f64().unwrap() > 60.0);
    assert!((quad["aspect"].as_f64().unwrap() - 1.414).abs() < 0.02);
    assert!(quad["vanishing_x"].is_array());
}

#[test]
fn rectify_quad_refuses_bad_quads_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    image::RgbaImage::from_pixel(400, 300, image::Rgba([100, 100, 100, 255]))
        .save(d.join("p.png"))
        .unwrap();
    let cases = [
        (
            "collinear",
            "[[[10,10],[100,10],[200,10],[10,200]]]",
            "collinear",
        ),
        (
            "bowtie",
            "[[[10,10],[300,250],[300,10],[10,250]]]",
            "self-intersecting",
        ),
        (
            "outside",
            "[[[-50,10],[300,10],[300,250],[10,250]]]",
            "outside",
        ),
        (
            "mirrored",
            "[[[10,250],[300,250],[300,10],[10,10]]]",
            "counter-clockwise",
        ),
        ("square", "[[[50,50],[250,50],[250,250],[50,250]]]", ""),
        (
            "trapezoid",
            "[[[80,50],[220,50],[250,250],[50,250]]]",
            "parallel",
        ),
    ];
    for (name, quads, needle) in cases {
        write(d, &format!("{name}.json"), quads);
        let run = visphere(
            d,
            &[
                "--device",
                "cpu",
                "rectify-quad",
                "p.png",
                "--corners",
                &format!("{name}.json"),
                "-o",
                &format!("{name}.png"),
            ],
        );
        if name == "square" {
            // No perspective: the aspect comes straight from the picture.
            assert_eq!(run.code(), 0, "{}", run.stderr());
            continue;
        }
        assert_eq!(run.code(), 1, "{name}: {}", run.stderr());
        assert!(run.stderr().contains(needle), "{name}: {}", run.stderr());
        assert_eq!(
            run.stderr().trim_end().lines().count(),
            1,
            "{name}: {}",
            run.stderr()
        );
        assert!(!d.join(format!("{name}.png")).exists());
    }
    // An output size beyond visphere's pixel limit is refused before anything is allocated.
    for size in [
        ["--width", "1000000", "--height", "1000000"],
        ["--width", "4000000", "--aspect", "1"],
    ] {
        let mut args = vec![
            "--device",
            "cpu",
            "rectify-quad",
            "p.png",
            "--corners",
            "square.json",
            "-o",
            "huge.png",
            "--overwrite",
        ];
        args.extend(size);
        let run = visphere(d, &args);
        assert_eq!(run.code(), 1, "{}", run.stderr());
        assert!(
            run.stderr().contains("above visphere's limit"),
            "{}",
            run.stderr()
        );
        assert!(!d.join("huge.png").exists());
    }
    // focal reports the undefined case with its reason and a non-zero exit.
    let run = visphere(
        d,
        &[
            "focal",
            "--corners",
            "trapezoid.json",
            "--image-size",
            "400x300",
        ],
    );
    assert_eq!(run.code(), 3);
    let out: serde_json::Value = serde_json::from_str(&run.stdout()).unwrap();
    assert!(out["quads"][0]["focal_px"].is_null());
    assert!(
        out["quads"][0]["focal_undefined"]
            .as_str()
            .unwrap()
            .contains("parallel")
    );
}

#[test]
fn rectify_batches_skip_bad_inputs_resume_and_shard() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 320\nheight = 240\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 160\nheight = 120\nfov_deg = 100.0\nyaw_deg = 15.0\n",
    );
    write(
        d,
        "equirect.toml",
        "projection = \"equirectangular\"\nwidth = 256\nheight = 128\n",
    );
    std::fs::create_dir(d.join("in")).unwrap();
    for i in 0..5 {
        image::RgbaImage::from_fn(320, 240, |x, y| {
            image::Rgba([(x + i * 10) as u8, y as u8, 128, 255])
        })
        .save(d.join(format!("in/f{i}.png")))
        .unwrap();
    }
    write(d, "in/corrupt.jpg", "not a jpeg");
    image::RgbaImage::new(100, 100)
        .save(d.join("in/small.png"))
        .unwrap();
    for device in ["cpu", "auto"] {
        let out = format!("out-{device}");
        let run = visphere(
            d,
            &[
                "--device",
                device,
                "rectify",
                "--lens",
                "fisheye.toml",
                "--view",
                "view.toml",
                "in",
                "--output-dir",
                &out,
            ],
        );
        assert_eq!(run.code(), 3, "{}", run.stderr());
        assert!(
            run.stderr().contains("5 written, 0 skipped, 2 failed"),
            "{}",
            run.stderr()
        );
        assert!(
            run.stderr().contains("corrupt.jpg") && run.stderr().contains("small.png"),
            "{}",
            run.stderr()
        );
        // Each picture's own line (stderr is not a terminal here) names the input that failed,
        // not the output it would have had.
        let stderr = run.stderr();
        let failed: Vec<&str> = stderr
            .lines()
            .filter(|l| l.starts_with('[') && l.contains("] failed "))
            .collect();
        assert_eq!(failed.len(), 2, "{stderr}");
        for line in failed {
            assert!(
                line.contains(&format!("in{}", std::path::MAIN_SEPARATOR)) && !line.contains(&out),
                "{line}"
            );
        }
        for i in 0..5 {
            let picture = image::open(d.join(format!("{out}/f{i}.png"))).unwrap();
            assert_eq!((picture.width(), picture.height()), (160, 120));
        }
        assert!(!d.join(format!("{out}/corrupt.png")).exists());
    }
    // GPU and CPU outputs agree within 1 LSB.
    let a = image::open(d.join("out-cpu/f3.png")).unwrap().into_rgba8();
    let b = image::open(d.join("out-auto/f3.png")).unwrap().into_rgba8();
    assert!(
        a.as_raw()
            .iter()
            .zip(b.as_raw())
            .all(|(x, y)| x.abs_diff(*y) <= 1)
    );
    // Existing outputs: refused without --overwrite, kept with --skip-existing.
    let run = visphere(
        d,
        &rectify_args(
            "fisheye.toml",
            "view.toml",
            &["in/f*.png", "--output-dir", "out-cpu"],
        ),
    );
    assert_eq!(run.code(), 3);
    assert!(run.stderr().contains("--overwrite"), "{}", run.stderr());
    let run = visphere(
        d,
        &rectify_args(
            "fisheye.toml",
            "view.toml",
            &["in/f*.png", "--output-dir", "out-cpu", "--skip-existing"],
        ),
    )
    .success();
    assert!(
        run.stderr().contains("0 written, 5 skipped, 0 failed"),
        "{}",
        run.stderr()
    );
    // Shards split the sorted list deterministically: item i goes to shard i mod N.
    for shard in 0..2 {
        let run = visphere(
            d,
            &rectify_args(
                "fisheye.toml",
                "equirect.toml",
                &[
                    "in/f*.png",
                    "--output-dir",
                    "sharded",
                    "--shard",
                    &format!("{shard}/2"),
                    "--format",
                    "jpg",
                ],
            ),
        )
        .success();
        let expected = if shard == 0 { 3 } else { 2 };
        assert!(
            run.stderr().contains(&format!("{expected} written")),
            "{}",
            run.stderr()
        );
    }
    let slurm = visphere_with_env(
        d,
        &rectify_args(
            "fisheye.toml",
            "equirect.toml",
            &["in/f*.png", "--output-dir", "slurm", "--shard", "slurm"],
        ),
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "5"),
        ],
    )
    .success();
    assert!(slurm.stderr().contains("1 written"), "{}", slurm.stderr());
    assert!(d.join("slurm/f1.png").exists());
    // Exported maps for other tools.
    for (output, files) in [
        ("st.exr", vec!["st.exr"]),
        ("cv.npy", vec!["cv.npy"]),
        ("ff.pgm", vec!["ff_x.pgm", "ff_y.pgm"]),
    ] {
        visphere(
            d,
            &[
                "bake",
                "--lens",
                "fisheye.toml",
                "--view",
                "view.toml",
                "--output",
                output,
            ],
        )
        .success();
        for file in files {
            assert!(d.join(file).exists(), "{file}");
        }
    }
}

#[test]
fn rectify_keeps_16_bit_and_float_depth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 160\nheight = 120\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 80\nheight = 60\nfov_deg = 90.0\n",
    );
    let deep = image::ImageBuffer::<image::Rgba<u16>, Vec<u16>>::from_fn(160, 120, |x, y| {
        image::Rgba([(x * 400) as u16, (y * 500) as u16, 1234, 65535])
    });
    deep.save(d.join("deep.png")).unwrap();
    let hdr = visphere::picture::FloatImage {
        width: 160,
        height: 120,
        pixels: (0..160 * 120)
            .map(|i| [(i % 160) as f32 / 20.0, 0.5, 2.5, 1.0])
            .collect(),
        unit_range: false,
    };
    visphere::io::picture::write_picture_at_depth(
        &d.join("hdr.exr"),
        &visphere::picture::Picture::Float(hdr),
        visphere::io::atomic::Overwrite::Allow,
    )
    .unwrap();
    // A depth map: grey float32 TIFF in metres (the `image` crate does not read grey float;
    // `io::tiff` does), kept a float TIFF by `--format auto`.
    let metres: Vec<f32> = (0..160 * 120)
        .map(|i| 0.5 + (i % 160) as f32 / 10.0)
        .collect();
    tiff::encoder::TiffEncoder::new(std::fs::File::create(d.join("depth.tif")).unwrap())
        .unwrap()
        .write_image::<tiff::encoder::colortype::Gray32Float>(160, 120, &metres)
        .unwrap();
    for device in ["cpu", "auto"] {
        let out = format!("out-{device}");
        visphere(
            d,
            &[
                "--device",
                device,
                "rectify",
                "--lens",
                "fisheye.toml",
                "--view",
                "view.toml",
                "deep.png",
                "hdr.exr",
                "depth.tif",
                "--output-dir",
                &out,
            ],
        )
        .success();
        match visphere::io::picture::read_picture(&d.join(format!("{out}/depth.tif"))).unwrap() {
            visphere::picture::Picture::Float(f) => assert!(
                f.pixels
                    .iter()
                    .any(|p| p[0] > 8.0 && p[0] == p[1] && p[1] == p[2]),
                "{device}: depth.tif lost its metres"
            ),
            other => panic!("{device}: depth.tif came back {}", other.depth_name()),
        }
        match visphere::io::picture::read_picture(&d.join(format!("{out}/deep.png"))).unwrap() {
            visphere::picture::Picture::Rgba16(f) => {
                let levels: std::collections::BTreeSet<u32> =
                    f.pixels.iter().map(|p| p[0].to_bits()).collect();
                assert!(
                    levels.len() > 256,
                    "only {} levels: not 16-bit",
                    levels.len()
                );
            }
            other => panic!("{device}: deep.png came back {}", other.depth_name()),
        }
        match visphere::io::picture::read_picture(&d.join(format!("{out}/hdr.exr"))).unwrap() {
            visphere::picture::Picture::Float(f) => assert!(
                f.pixels
                    .iter()
                    .any(|p| p[0] > 5.0 && (p[2] - 2.5).abs() < 1e-5)
            ),
            other => panic!("{device}: hdr.exr came back {}", other.depth_name()),
        }
    }
}

/// A picture wider than the GPU's largest texture (16384 px on lavapipe) is still reprojected,
/// in tiles on the GPU, with the same result as the CPU path.
#[test]
fn rectify_handles_pictures_beyond_the_gpu_texture_limit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "wide.toml",
        "k = 0.0\nwidth = 17000\nheight = 8\nfov_deg = 300.0\n",
    );
    // An odd height puts a row of pixel centres on the equator, inside the thin picture.
    write(
        d,
        "view.toml",
        "projection = \"equirectangular\"\nwidth = 64\nheight = 33\n",
    );
    image::RgbaImage::from_fn(17000, 8, |x, _| {
        image::Rgba([(x % 256) as u8, 100, 50, 255])
    })
    .save(d.join("wide.png"))
    .unwrap();
    let run = visphere(
        d,
        &[
            "rectify",
            "--lens",
            "wide.toml",
            "--view",
            "view.toml",
            "wide.png",
            "--output-dir",
            "out",
        ],
    )
    .success();
    assert!(run.stderr().contains("1 written"), "{}", run.stderr());
    let gpu_out = image::open(d.join("out/wide.png")).unwrap().into_rgba8();
    visphere(
        d,
        &rectify_args(
            "wide.toml",
            "view.toml",
            &["wide.png", "--output-dir", "cpu"],
        ),
    )
    .success();
    let cpu_out = image::open(d.join("cpu/wide.png")).unwrap().into_rgba8();
    assert_eq!(gpu_out, cpu_out);
    assert!(gpu_out.pixels().any(|p| p[3] == 255), "nothing was sampled");
}

/// A lens file works unchanged as a view: with its `model` line, in its focal-length form, or
/// named by `lens = "..."`, the reprojection is the one of the equivalent plain view; a misspelt
/// key is named.
#[test]
fn a_lens_file_works_unchanged_as_a_view() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    visphere(d, &["--device", "cpu", "demo"]).success();
    let lens = "demo-out/fisheye-200.toml";
    let picture = "demo-out/room-fisheye-200.png";
    write(
        d,
        "pinhole.toml",
        "# a lens file, as written by hand\nmodel = \"universal\"\nk = 1.0\nwidth = 320\nheight = 240\nfocal_px = 160.0\ncx = 159.5\ncy = 119.5\n",
    );
    write(
        d,
        "plain.toml",
        "k = 1.0\nwidth = 320\nheight = 240\nfocal_px = 160.0\nyaw_deg = 0.0\n",
    );
    write(d, "named.toml", "lens = \"pinhole.toml\"\n");
    let mut outputs = Vec::new();
    for view in ["pinhole.toml", "plain.toml", "named.toml"] {
        let out = format!("out-{view}");
        visphere(
            d,
            &[
                "--device",
                "cpu",
                "rectify",
                "--lens",
                lens,
                "--view",
                view,
                picture,
                "--output-dir",
                &out,
            ],
        )
        .success();
        outputs.push(std::fs::read(d.join(out).join("room-fisheye-200.png")).unwrap());
    }
    assert!(outputs.iter().all(|o| *o == outputs[0]));
    // The lens file as the view of `bake --view` too.
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "bake",
            "--lens",
            lens,
            "--view",
            "pinhole.toml",
            "-o",
            "map.npy",
        ],
    )
    .success();
    // A misspelt key of either kind is named, in one line.
    for (name, text, key) in [
        (
            "typo-lens.toml",
            "model = \"universal\"\nk = 1.0\nwidth = 32\nheight = 24\nfov_dg = 90.0\n",
            "fov_dg",
        ),
        (
            "typo-view.toml",
            "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\nyaw = 3.0\n",
            "yaw",
        ),
        ("both.toml", "lens = \"pinhole.toml\"\nk = 1.0\n", "k"),
    ] {
        write(d, name, text);
        let run = visphere(
            d,
            &[
                "--device",
                "cpu",
                "rectify",
                "--lens",
                lens,
                "--view",
                name,
                picture,
                "--output-dir",
                "typo",
            ],
        );
        assert_eq!(run.code(), 1, "{name}: {}", run.stderr());
        let stderr = run.stderr();
        assert!(
            stderr.contains(key) && stderr.contains(name),
            "{name}: {stderr}"
        );
        assert_eq!(stderr.trim_end().lines().count(), 1, "{name}: {stderr}");
    }
}

/// A lens rectified into itself (the view its own lens file): every pixel has a source, so
/// every output pixel of an opaque picture is opaque, whatever the filter. The map of such a
/// view holds positions a hair below 0 along the top row and the left column (-1e-14 and so
/// on: the ray of pixel 0 projected back), whose fraction p - floor(p) is 1 in f32; the CPU
/// path's Lanczos-3 had made those pixels transparent black (about half of the first row and
/// column: 70 of a 64 x 48 picture's pixels).
#[test]
fn a_lens_rectified_into_itself_keeps_every_pixel_for_every_filter() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "lens.toml",
        "model = \"universal\"\nk = 0.0\nfov_deg = 180\nwidth = 64\nheight = 48\n",
    );
    visphere(
        d,
        &[
            "--device",
            "cpu",
            "render",
            "--view",
            "lens.toml",
            "-o",
            "room.png",
        ],
    )
    .success();
    for filter in ["nearest", "bilinear", "bicubic", "lanczos3"] {
        let out = format!("out-{filter}");
        visphere(
            d,
            &rectify_args(
                "lens.toml",
                "lens.toml",
                &["room.png", "--output-dir", &out, "--interpolation", filter],
            ),
        )
        .success();
        let picture = image::open(d.join(&out).join("room.png"))
            .unwrap()
            .to_rgba8();
        let transparent = picture.pixels().filter(|p| p.0[3] != 255).count();
        assert_eq!(transparent, 0, "{filter}: {transparent} pixels not opaque");
    }
}

/// Output names in a batch: two inputs of one stem (`a/x.png` and `b/x.png`, `x.png` and
/// `x.jpg`) would write one file, the later replacing the earlier under `--overwrite`: the
/// second is reported and nothing is replaced, in `rectify` (every shard agreeing) and
/// `detect`. A name that is not UTF-8 keeps its bytes (it was made lossy, so two such names could
/// meet), and a file whose name holds glob characters is taken as named.
#[test]
fn batch_outputs_of_one_name_are_reported_and_names_keep_their_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 64\nheight = 48\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\n",
    );
    let picture = |shade: u8| image::RgbImage::from_pixel(64, 48, image::Rgb([shade, 0, 0]));
    for (name, shade) in [("a/x.png", 10), ("b/x.png", 200), ("a/x.jpg", 90)] {
        std::fs::create_dir_all(d.join(name).parent().unwrap()).unwrap();
        picture(shade).save(d.join(name)).unwrap();
    }
    let rectify = |extra: &[&str]| {
        let mut args = vec![
            "--device",
            "cpu",
            "rectify",
            "--lens",
            "fisheye.toml",
            "--view",
            "view.toml",
            "a",
            "b",
            "--output-dir",
            "out",
        ];
        args.extend_from_slice(extra);
        visphere(d, &args)
    };
    let run = rectify(&[]);
    assert_eq!(run.code(), 3, "{}", run.stderr());
    // Sorted, a/x.jpg comes first and wins its name.
    for loser in ["a/x.png", "b/x.png"] {
        assert!(
            run.stderr().contains(&format!(
                "failed: {loser}: its output out/x.png is also a/x.jpg's"
            )),
            "{}",
            run.stderr()
        );
    }
    let first = std::fs::read(d.join("out/x.png")).unwrap();
    let run = rectify(&["--overwrite"]);
    assert_eq!(run.code(), 3, "{}", run.stderr());
    assert_eq!(
        std::fs::read(d.join("out/x.png")).unwrap(),
        first,
        "replaced"
    );
    assert_eq!(std::fs::read_dir(d.join("out")).unwrap().count(), 1);
    // One file named twice (by two spellings, and by its folder and itself) is one input.
    let run = visphere(
        d,
        &rectify_args(
            "fisheye.toml",
            "view.toml",
            &["b/x.png", "./b/x.png", "b", "--output-dir", "once"],
        ),
    )
    .success();
    assert!(
        run.stderr().contains("1 written, 0 skipped, 0 failed"),
        "{}",
        run.stderr()
    );
    // Every shard refuses the same inputs, whichever of them it holds.
    for shard in ["0/2", "1/2"] {
        let run = rectify(&["--overwrite", "--shard", shard]);
        assert_eq!(run.code(), 3, "{shard}: {}", run.stderr());
        assert!(
            run.stderr().contains("is also a/x.jpg's"),
            "{}",
            run.stderr()
        );
        assert_eq!(
            std::fs::read(d.join("out/x.png")).unwrap(),
            first,
            "{shard}"
        );
    }
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "detect",
            "--lens",
            "fisheye.toml",
            "--markers",
            "aruco:4x4_50",
            "a",
            "b",
            "-o",
            "corners",
        ],
    );
    assert_eq!(run.code(), 3, "{}", run.stderr());
    assert!(
        run.stderr()
            .contains("its output corners/x.corners.json is also a/x.jpg's"),
        "{}",
        run.stderr()
    );

    // Names: bytes that are not UTF-8, and glob characters in a name that exists.
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let names = [
            std::ffi::OsStr::from_bytes(b"odd/\xff.png"),
            std::ffi::OsStr::from_bytes(b"odd/\xfe.png"),
        ];
        std::fs::create_dir_all(d.join("odd")).unwrap();
        for name in names {
            picture(50).save(d.join(name)).unwrap();
        }
        picture(60).save(d.join("shot [1].png")).unwrap();
        let run = visphere(
            d,
            &rectify_args(
                "fisheye.toml",
                "view.toml",
                &["odd", "shot [1].png", "--output-dir", "named"],
            ),
        );
        assert_eq!(run.code(), 0, "{}", run.stderr());
        let mut written: Vec<Vec<u8>> = std::fs::read_dir(d.join("named"))
            .unwrap()
            .map(|e| e.unwrap().file_name().as_bytes().to_vec())
            .collect();
        written.sort();
        assert_eq!(
            written,
            [
                b"shot [1].png".to_vec(),
                b"\xfe.png".to_vec(),
                b"\xff.png".to_vec()
            ]
        );
    }
}

/// Writes `rgba` (64 x 48) as a JPEG at `path` carrying EXIF orientation `orientation`: an
/// APP1 segment ("Exif\0\0", a little-endian TIFF header, one IFD entry: 0x0112, SHORT, 1,
/// `orientation`) after the start-of-image marker.
fn write_jpeg_with_orientation(path: &std::path::Path, rgba: &[u8], orientation: u8) {
    visphere::io::atomic::write_jpeg_rgba8(path, 64, 48, rgba, Default::default()).unwrap();
    let plain = std::fs::read(path).unwrap();
    let mut app1 = b"\xff\xe1\x00\x22Exif\x00\x00II*\x00\x08\x00\x00\x00\x01\x00\
                     \x12\x01\x03\x00\x01\x00\x00\x00\x06\x00\x00\x00\x00\x00\x00\x00"
        .to_vec();
    app1[28] = orientation;
    std::fs::write(path, [&plain[..2], &app1[..], &plain[2..]].concat()).unwrap();
}

/// A JPEG cut short (a download stopped halfway) decodes without an error in libjpeg and in
/// the `image` crate alike, its missing rows grey or smeared: the batch reports it as truncated
/// and writes nothing for it; the same file lacking only its end marker, and one with bytes
/// after that marker, are whole pictures and rectify to the bytes of the complete file's output.
#[test]
fn a_truncated_jpeg_is_reported_not_rectified() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rgba: Vec<u8> = (0..64 * 48 * 4).map(|i| (i * 7 % 251) as u8).collect();
    std::fs::create_dir(d.join("pics")).unwrap();
    let whole = d.join("pics/whole.jpg");
    visphere::io::atomic::write_jpeg_rgba8(&whole, 64, 48, &rgba, Default::default()).unwrap();
    let bytes = std::fs::read(&whole).unwrap();
    std::fs::write(d.join("pics/cut.jpg"), &bytes[..bytes.len() * 6 / 10]).unwrap();
    std::fs::write(d.join("pics/no-end.jpg"), &bytes[..bytes.len() - 2]).unwrap();
    std::fs::write(
        d.join("pics/tail.jpg"),
        [&bytes[..], b"more bytes"].concat(),
    )
    .unwrap();
    write(
        d,
        "lens.toml",
        "model = \"universal\"\nk = 0.0\nwidth = 64\nheight = 48\nfov_deg = 180.0\n",
    );
    write(
        d,
        "view.toml",
        "model = \"universal\"\nk = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\n",
    );
    let run = visphere(
        d,
        &rectify_args("lens.toml", "view.toml", &["pics", "--output-dir", "out"]),
    );
    assert_eq!(run.code(), 3, "{}", run.stderr());
    assert!(
        run.stderr().contains(
            "cut.jpg: reading the picture: its image data ends before its last pixel: a \
             truncated or corrupt JPEG"
        ),
        "{}",
        run.stderr()
    );
    assert!(
        run.stderr().contains("3 written, 0 skipped, 1 failed"),
        "{}",
        run.stderr()
    );
    assert!(!d.join("out/cut.png").exists());
    let expected = std::fs::read(d.join("out/whole.png")).unwrap();
    for name in ["no-end", "tail"] {
        let got = std::fs::read(d.join(format!("out/{name}.png"))).unwrap();
        assert!(got == expected, "{name}.jpg rectified to other bytes");
    }
}

/// A phone's JPEG, stored 64 x 48 and shown turned (EXIF orientation 6), against a lens
/// calibrated on turned pictures (48 x 64): `rectify` and `detect` say that the orientation
/// explains the mismatch and what to do, not that the lens should be imported at 64 x 48 (which
/// would squeeze it); the other pictures of the batch go on.
#[test]
fn a_picture_turned_by_its_exif_orientation_is_said_to_be_turned() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rgba: Vec<u8> = (0..64 * 48 * 4).map(|i| (i % 253) as u8).collect();
    std::fs::create_dir(d.join("pics")).unwrap();
    write_jpeg_with_orientation(&d.join("pics/turned.jpg"), &rgba, 6);
    let upright = d.join("pics/upright.jpg");
    visphere::io::atomic::write_jpeg_rgba8(&upright, 48, 64, &rgba, Default::default()).unwrap();
    write(
        d,
        "lens.toml",
        "model = \"universal\"\nk = 0.0\nwidth = 48\nheight = 64\nfov_deg = 180.0\n",
    );
    let view = "model = \"universal\"\nk = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\n";
    write(d, "view.toml", view);
    let run = visphere(
        d,
        &rectify_args("lens.toml", "view.toml", &["pics", "--output-dir", "out"]),
    );
    assert_eq!(run.code(), 3, "{}", run.stderr());
    let says = "turned.jpg: the picture is 64x48 but the lens is 48x64 (its EXIF orientation 6 \
                shows it turned by 90°, as 48x64";
    assert!(run.stderr().contains(says), "{}", run.stderr());
    assert!(!run.stderr().contains("--size 64x48"), "{}", run.stderr());
    assert!(d.join("out/upright.png").is_file(), "{}", run.stderr());
    let run = visphere(
        d,
        &[
            "--device",
            "cpu",
            "detect",
            "--lens",
            "lens.toml",
            "--markers",
            "aruco:4x4_50",
            "pics/turned.jpg",
        ],
    );
    assert_eq!(run.code(), 3, "{}", run.stderr());
    assert!(run.stderr().contains(says), "{}", run.stderr());
}

/// A picture shown turned by 180° (EXIF orientation 3) is of the lens's size: nothing else says
/// that its stored pixels are not what a viewer shows (a calibration made on `cv2.imread`'s
/// turned pictures is then used mirrored). The batch says so for the first picture of each
/// orientation, wherever it comes in the batch (a phone's pictures differ: the first of this
/// batch is upright), counts them at the end, and goes on.
#[test]
fn a_batch_of_pictures_shown_turned_by_180_degrees_gets_a_notice() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rgba: Vec<u8> = (0..64 * 48 * 4).map(|i| (i % 251) as u8).collect();
    let plain = d.join("plain.jpg");
    visphere::io::atomic::write_jpeg_rgba8(&plain, 64, 48, &rgba, Default::default()).unwrap();
    std::fs::create_dir(d.join("pics")).unwrap();
    std::fs::copy(&plain, d.join("pics/0-upright.jpg")).unwrap();
    for name in ["a.jpg", "b.jpg"] {
        write_jpeg_with_orientation(&d.join("pics").join(name), &rgba, 3);
    }
    write_jpeg_with_orientation(&d.join("pics/c.jpg"), &rgba, 2);
    write(
        d,
        "lens.toml",
        "model = \"universal\"\nk = 0.0\nwidth = 64\nheight = 48\nfov_deg = 180.0\n",
    );
    let view = "model = \"universal\"\nk = 1.0\nwidth = 32\nheight = 24\nfov_deg = 90.0\n";
    write(d, "view.toml", view);
    let says = "a.jpg: its EXIF orientation 3 shows it turned by 180°; visphere works in the \
                pixels as stored";
    for args in [
        &rectify_args("lens.toml", "view.toml", &["pics", "--output-dir", "out"])[..],
        &[
            "--device",
            "cpu",
            "detect",
            "--lens",
            "lens.toml",
            "--markers",
            "aruco:4x4_50",
            "pics",
            "-o",
            "corners",
        ][..],
        &[
            "--device",
            "cpu",
            "pose",
            "--lens",
            "lens.toml",
            "--image",
            "pics",
            "--markers",
            "aruco:4x4_50",
            "--marker-size",
            "0.1",
            "-o",
            "poses",
        ][..],
    ] {
        let run = visphere(d, args).success();
        let stderr = run.stderr();
        assert_eq!(stderr.matches(says).count(), 1, "{stderr}");
        assert_eq!(stderr.matches("EXIF orientation 3").count(), 1, "{stderr}");
        assert!(!stderr.contains("b.jpg: its EXIF"), "{stderr}");
        let mirrored = "c.jpg: its EXIF orientation 2 shows it mirrored left to right";
        assert_eq!(stderr.matches(mirrored).count(), 1, "{stderr}");
        let counted = "3 of 4 pictures carry an EXIF orientation other than 1";
        assert_eq!(stderr.matches(counted).count(), 1, "{stderr}");
    }
    assert!(d.join("out/a.png").is_file() && d.join("out/b.png").is_file());
    // A picture without the tag gets no notice.
    let run = visphere(
        d,
        &rectify_args(
            "lens.toml",
            "view.toml",
            &["plain.jpg", "--output-dir", "out2"],
        ),
    )
    .success();
    assert!(!run.stderr().contains("EXIF"), "{}", run.stderr());
}

/// A measured lens, given as its vector map, rectifies on the GPU (`--device gpu`: the
/// reprojection kernel through `vector_map_lens.wgsl`) as on the CPU path, within 1 LSB, into
/// a pinhole and into the whole sphere, most of whose rays miss the lens.
#[test]
fn a_vector_map_lens_rectifies_on_the_gpu_as_on_the_cpu() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 320\nheight = 240\nfov_deg = 200.0\n",
    );
    write(
        d,
        "pinhole.toml",
        "k = 1.0\nwidth = 200\nheight = 150\nfov_deg = 90.0\nyaw_deg = 30.0\n",
    );
    write(
        d,
        "sphere.toml",
        "projection = \"equirectangular\"\nwidth = 256\nheight = 128\n",
    );
    let cpu = |args: &[&str]| {
        let mut all = vec!["--device", "cpu"];
        all.extend_from_slice(args);
        visphere(d, &all).success();
    };
    cpu(&["bake", "--lens", "fisheye.toml", "--output", "map.exr"]);
    cpu(&["render", "--view", "fisheye.toml", "--output", "room.png"]);
    for view in ["pinhole.toml", "sphere.toml"] {
        let args = |device: &'static str, out: &'static str| {
            vec![
                "-v",
                "--device",
                device,
                "rectify",
                "--lens",
                "map.exr",
                "--view",
                view,
                "room.png",
                "--output-dir",
                out,
            ]
        };
        let on_gpu = visphere(d, &args("gpu", "gpu")).success();
        assert!(
            on_gpu.stderr().contains("map in") && on_gpu.stderr().contains("on the gpu"),
            "{view}: {}",
            on_gpu.stderr()
        );
        visphere(d, &args("cpu", "cpu")).success();
        let gpu_out = image::open(d.join("gpu/room.png")).unwrap().into_rgba8();
        let cpu_out = image::open(d.join("cpu/room.png")).unwrap().into_rgba8();
        let worst = gpu_out
            .as_raw()
            .iter()
            .zip(cpu_out.as_raw())
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap();
        assert!(worst <= 1, "{view}: {worst} LSB");
        assert!(
            gpu_out.pixels().filter(|p| p[3] == 255).count() > 1000,
            "{view}: little was sampled"
        );
        std::fs::remove_dir_all(d.join("gpu")).unwrap();
        std::fs::remove_dir_all(d.join("cpu")).unwrap();
    }
}

/// Each output keeps its input's channels: grey stays grey (8-bit, 16-bit, a grey JPEG, a float
/// depth TIFF), to PNG, TIFF and JPEG; alpha is written where the input has it or the
/// background is not opaque; a colour background makes a grey input's output colour. The grey
/// values are the red channel of the same picture's output in RGB, to the bit.
#[test]
fn rectify_keeps_the_inputs_channels() {
    use image::ColorType as C;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "k = 0.0\nwidth = 160\nheight = 120\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 80\nheight = 60\nfov_deg = 120.0\n",
    );
    let level = |x: u32, y: u32| ((x * 7 + y * 3) % 256) as u8;
    image::GrayImage::from_fn(160, 120, |x, y| image::Luma([level(x, y)]))
        .save(d.join("grey8.png"))
        .unwrap();
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(160, 120, |x, y| {
        image::Luma([(x * 400 + y) as u16])
    })
    .save(d.join("grey16.png"))
    .unwrap();
    image::GrayAlphaImage::from_fn(160, 120, |x, y| image::LumaA([level(x, y), 200]))
        .save(d.join("greya.png"))
        .unwrap();
    image::RgbImage::from_fn(160, 120, |x, y| image::Rgb([level(x, y); 3]))
        .save(d.join("rgb.png"))
        .unwrap();
    image::RgbaImage::from_fn(160, 120, |x, y| image::Rgba([level(x, y), 9, 9, 255]))
        .save(d.join("rgba.png"))
        .unwrap();
    image::DynamicImage::ImageLuma8(image::GrayImage::from_fn(160, 120, |x, y| {
        image::Luma([level(x, y)])
    }))
    .save(d.join("greyj.jpg"))
    .unwrap();
    let metres: Vec<f32> = (0..160 * 120)
        .map(|i| 0.5 + (i % 160) as f32 / 10.0)
        .collect();
    tiff::encoder::TiffEncoder::new(std::fs::File::create(d.join("depth.tif")).unwrap())
        .unwrap()
        .write_image::<tiff::encoder::colortype::Gray32Float>(160, 120, &metres)
        .unwrap();
    let inputs = [
        "grey8.png",
        "grey16.png",
        "greya.png",
        "rgb.png",
        "rgba.png",
        "greyj.jpg",
        "depth.tif",
    ];
    let colour = |path: &std::path::Path| -> String {
        if path.extension().is_some_and(|e| e == "tif") {
            let file = std::fs::File::open(path).unwrap();
            let mut decoder = tiff::decoder::Decoder::new(std::io::BufReader::new(file)).unwrap();
            return format!("{:?}", decoder.colortype().unwrap());
        }
        format!("{:?}", image::open(path).unwrap().color())
    };
    for (background, expected) in [
        (
            "transparent",
            [C::La8, C::La16, C::La8, C::Rgba8, C::Rgba8, C::La8],
        ),
        ("black", [C::L8, C::L16, C::La8, C::Rgb8, C::Rgba8, C::L8]),
        (
            "#ff0000",
            [C::Rgb8, C::Rgb16, C::Rgba8, C::Rgb8, C::Rgba8, C::Rgb8],
        ),
    ] {
        let out = format!("out-{}", background.trim_start_matches('#'));
        let mut args = rectify_args(
            "fisheye.toml",
            "view.toml",
            &["--background", background, "--output-dir", &out],
        );
        args.extend(inputs);
        visphere(d, &args).success();
        for (input, expected) in inputs.iter().zip(expected) {
            let output = d.join(&out).join(input.replace(".jpg", ".png"));
            assert_eq!(
                colour(&output),
                format!("{expected:?}"),
                "{input} over {background}"
            );
        }
        let depth = colour(&d.join(&out).join("depth.tif"));
        let expected_depth = match background {
            "black" => "Gray(32)",
            "transparent" => "RGBA(32)",
            _ => "RGB(32)",
        };
        assert_eq!(depth, expected_depth, "depth.tif over {background}");
        if background == "black" {
            let grey = image::open(d.join(&out).join("grey8.png"))
                .unwrap()
                .into_luma8();
            let rgb = image::open(d.join(&out).join("rgb.png"))
                .unwrap()
                .into_rgb8();
            assert!(grey.pixels().zip(rgb.pixels()).all(|(g, c)| g[0] == c[0]));
            assert!(grey.pixels().any(|g| g[0] > 100), "nothing was sampled");
        }
    }
    // To JPEG: a grey input gives a one-channel JPEG, a colour one an RGB JPEG.
    let mut args = rectify_args(
        "fisheye.toml",
        "view.toml",
        &[
            "--format",
            "jpg",
            "--output-dir",
            "jpeg",
            "grey8.png",
            "rgba.png",
        ],
    );
    args.extend(["greyj.jpg"]);
    visphere(d, &args).success();
    for (output, expected) in [
        ("grey8.jpg", C::L8),
        ("rgba.jpg", C::Rgb8),
        ("greyj.jpg", C::L8),
    ] {
        assert_eq!(
            image::open(d.join("jpeg").join(output)).unwrap().color(),
            expected,
            "{output}"
        );
    }
}
