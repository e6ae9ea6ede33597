// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere demo`: the main job on built-in data. Bakes the vector map of a built-in
//! 200-degree equidistant fisheye, checks it against the model, and writes it with a picture
//! that shows it; then poses, marker detection through the fisheye (one marker 95 degrees
//! off-axis), quad rectification, reprojection and a real lens.

use std::path::{Path, PathBuf};

use glam::DVec2;
use visphere::engine::{Engine, RemapOptions};
use visphere::io::atomic::{Overwrite, create_output_dir, write_picture, write_text};
use visphere::io::corners::{CornerFile, CornerQuad, write_corner_file};
use visphere::io::lens_file::LensFile;
use visphere::io::vector_map::{MapPrecision, write_vector_map};
use visphere::lens::{FovAxis, Lens, UniversalLens, VectorMapLens};
use visphere::preview::vector_map_preview;
use visphere::scene::SceneKind;

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct DemoArgs {
    /// Folder for the outputs (created if missing; the demo's own files in it are replaced).
    #[arg(long, default_value = "demo-out")]
    output_dir: PathBuf,
}

pub(crate) fn run(args: &DemoArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let dir = &args.output_dir;
    create_output_dir(dir)?;
    let lens = Lens::Universal(UniversalLens::from_fov(
        0.0,
        200.0,
        FovAxis::Horizontal,
        1024,
        1024,
    )?);
    let device = if engine.adapter().is_some() {
        "gpu"
    } else {
        "cpu"
    };
    outln!("visphere demo: 200-degree equidistant fisheye, 1024x1024, on the {device}")?;

    let lens_path = dir.join("fisheye-200.toml");
    LensFile {
        model: Some("universal".into()),
        k: Some(0.0),
        width: Some(1024),
        height: Some(1024),
        fov_deg: Some(200.0),
        fov_axis: Some(FovAxis::Horizontal),
        ..LensFile::default()
    }
    .write(
        &lens_path,
        "visphere demo lens: a 200-degree equidistant fisheye",
        Overwrite::Allow,
    )?;
    report(&lens_path, "the lens file (usable with --lens)")?;

    let map = engine.bake(&lens)?.value;
    let exr = dir.join("fisheye-200-map.exr");
    write_vector_map(
        &exr,
        &map,
        MapPrecision::F32,
        &lens.describe(),
        Overwrite::Allow,
    )?;
    report(
        &exr,
        "perspective vector map, RGBA f32 (RGB = direction, A = valid)",
    )?;
    let png = dir.join("fisheye-200-map.png");
    write_vector_map(
        &png,
        &map,
        MapPrecision::F32,
        &lens.describe(),
        Overwrite::Allow,
    )?;
    report(&png, "perspective vector map, 16-bit PNG, c = (v + 1)/2")?;

    let preview = dir.join("fisheye-200-preview.png");
    let picture = vector_map_preview(&map);
    save(&preview, image::DynamicImage::from(picture.clone()))?;
    report(
        &preview,
        "directions as colours, 10-degree circles, 90-degree circle in white",
    )?;

    let worst = worst_map_error_deg(&lens, &VectorMapLens::new(map)?);
    outln!(
        "check: the baked map read back as a lens agrees with the model to {worst:.2e} degrees"
    )?;

    demo_pose(dir, &lens, picture)?;
    demo_detect(dir, &lens, engine)?;
    demo_rectify_quad(dir, engine)?;
    demo_reproject(dir, &lens, engine)?;
    demo_real_lens(dir, engine)?;
    Ok(Exit::Success)
}

/// A real camera's calibration, built in: Gyroflow's public profile of a GoPro HERO8 Black, Wide,
/// 2.7K 4:3 (CC0; tests/fixtures/calibrations/LICENSES.md).
const GOPRO_PROFILE: &str = include_str!(
    "../../tests/fixtures/calibrations/gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json"
);

/// A real lens: the GoPro profile imported at half size, its coverage, its vector map, the test
/// room rendered through it and rectified, and the universal lens nearest to it.
fn demo_real_lens(dir: &Path, engine: &Engine) -> anyhow::Result<()> {
    use visphere::io::calibration::{lens_file_of, read_calibration};
    use visphere::io::view_file::load_view;
    use visphere::lens::fit::fit_lens;
    use visphere::lens::info::lens_info;
    use visphere::picture::Picture;
    use visphere::sampling::Filter;
    use visphere::view::{Projection, View};

    outln!(
        "real lens: a GoPro HERO8 Black (Wide, 2.7K 4:3) from its Gyroflow profile, a KB4 lens:"
    )?;
    let profile = dir.join("gopro-hero8-wide.json");
    write_text(&profile, GOPRO_PROFILE, Overwrite::Allow)?;
    report(
        &profile,
        "the Gyroflow lens profile (CC0), as users hold it",
    )?;
    let calibration = read_calibration(&profile, None, None)?;
    let (file, camera) = lens_file_of(&profile, &calibration, None, Some((1352, 1014)))?;
    let lens_path = dir.join("gopro-hero8-wide.toml");
    file.write(
        &lens_path,
        "visphere demo: imported from the Gyroflow profile at half size (1352x1014)",
        Overwrite::Allow,
    )?;
    report(
        &lens_path,
        "`visphere lens import ... --size 1352x1014` of it",
    )?;
    let lens = Lens::Calibrated(camera.lens);
    let info = lens_info(&lens);
    let angle = |v: Option<f64>| v.map_or("-".to_string(), |d| format!("{d:.1}"));
    outln!(
        "  lens info: {} degrees across, {} down, {} diagonally; up to {:.1} degrees off-axis; {:.1} % of pixels have a direction",
        angle(info.fov_horizontal_deg),
        angle(info.fov_vertical_deg),
        angle(info.fov_diagonal_deg),
        info.max_incidence_deg,
        100.0 * info.valid_share
    )?;
    let baked = engine.bake(&lens)?;
    let exr = dir.join("gopro-hero8-wide-map.exr");
    write_vector_map(
        &exr,
        &baked.value,
        MapPrecision::F32,
        &lens.describe(),
        Overwrite::Allow,
    )?;
    report(
        &exr,
        &format!(
            "its perspective vector map (baked on the {})",
            baked.on.device_name()
        ),
    )?;
    let camera_position = glam::DVec3::new(0.2, -0.1, 0.3);
    let through_lens = View {
        projection: Projection::Calibrated(camera.lens),
        rotation: View::yaw_pitch_roll(20.0, 0.0, 0.0),
    };
    let picture = engine
        .render_scene(&through_lens, SceneKind::Room, camera_position, 2)?
        .value;
    let room = dir.join("room-gopro.png");
    save(&room, image::DynamicImage::from(picture.to_rgba()))?;
    report(
        &room,
        "the test room through the GoPro's lens, 2x2 supersampled",
    )?;
    let view_path = dir.join("view-gopro-rectilinear.toml");
    write_text(
        &view_path,
        "# visphere demo view: a 100-degree rectilinear view of the GoPro picture
k = 1.0
width = 1280
height = 960
fov_deg = 100.0
",
        Overwrite::Allow,
    )?;
    let view = load_view(&view_path)?;
    let rectified = engine
        .remapper(
            &lens,
            &view,
            RemapOptions {
                filter: Filter::Bicubic,
                ..RemapOptions::default()
            },
        )?
        .remap(&Picture::Rgba8(picture))?
        .value;
    let Picture::Rgba8(rectified) = rectified else {
        anyhow::bail!("an 8-bit picture remaps to an 8-bit picture")
    };
    let out = dir.join("room-gopro-rectified.png");
    save(&out, image::DynamicImage::from(rectified.to_rgba()))?;
    report(
        &out,
        "rectified: straight lines straight again, 100 degrees across",
    )?;
    let direct_view = View {
        rotation: View::yaw_pitch_roll(20.0, 0.0, 0.0),
        ..view
    };
    let direct = engine
        .render_scene(&direct_view, SceneKind::Room, camera_position, 2)?
        .value;
    outln!(
        "  check: rectified against the rectilinear view rendered directly: {:.1} dB PSNR",
        direct.psnr_where_both_drawn(&rectified)
    )?;
    let fit = fit_lens(&lens, "universal")?;
    if let Lens::Universal(nearest) = &fit.lens {
        outln!(
            "  lens fit: the nearest universal lens is k = {:.3}, f = {:.1} px, missing the GoPro by {:.2} px RMS, {:.1} px at the worst pixel ({:.1}, {:.1})",
            nearest.k,
            nearest.focal_px,
            fit.report.rms_px,
            fit.report.max_px,
            fit.report.worst_pixel[0],
            fit.report.worst_pixel[1]
        )?;
    }
    Ok(())
}

/// Renders the test room through the 200-degree fisheye, then reprojects that picture into a
/// rectilinear and an equirectangular view, checking the first against a direct render.
fn demo_reproject(dir: &Path, lens: &Lens, engine: &Engine) -> anyhow::Result<()> {
    use glam::DVec3;
    use visphere::io::view_file::{ViewFile, ViewProjection, load_view};
    use visphere::picture::{PackedImage, Picture};
    use visphere::sampling::Filter;
    use visphere::view::{Projection, View};

    let Lens::Universal(fisheye) = lens else {
        anyhow::bail!("the demo lens is parametric")
    };
    let camera = DVec3::new(0.2, -0.1, 0.3);
    let fisheye_view = View {
        projection: Projection::Universal(*fisheye),
        rotation: glam::DMat3::IDENTITY,
    };
    let render = |view: &View| -> anyhow::Result<PackedImage> {
        Ok(engine.render_scene(view, SceneKind::Room, camera, 1)?.value)
    };
    outln!(
        "reproject: a room of checkered walls with a marker, seen through the fisheye, reprojected:"
    )?;
    let picture = render(&fisheye_view)?;
    let fisheye_path = dir.join("room-fisheye-200.png");
    save(&fisheye_path, image::DynamicImage::from(picture.to_rgba()))?;
    report(&fisheye_path, "the room through the 200-degree fisheye")?;
    let rectilinear = ViewFile {
        projection: ViewProjection::Lens(LensFile {
            k: Some(1.0),
            width: Some(960),
            height: Some(720),
            fov_deg: Some(90.0),
            ..LensFile::default()
        }),
        yaw_pitch_roll_deg: [30.0, 0.0, 0.0],
    };
    let equirectangular = ViewFile {
        projection: ViewProjection::Equirectangular {
            width: 1024,
            height: 512,
        },
        yaw_pitch_roll_deg: [0.0; 3],
    };
    for (name, file, what) in [
        (
            "view-rectilinear",
            rectilinear,
            "rectilinear 90-degree view, turned 30 degrees right",
        ),
        (
            "view-equirectangular",
            equirectangular,
            "equirectangular view of the whole sphere, longitude across, latitude down",
        ),
    ] {
        let view_path = dir.join(format!("{name}.toml"));
        write_text(
            &view_path,
            &file.to_toml(&format!("visphere demo view: {what}"))?,
            Overwrite::Allow,
        )?;
        report(&view_path, "a view file (usable with --view)")?;
        let view = load_view(&view_path)?;
        let options = RemapOptions {
            filter: Filter::Bicubic,
            ..RemapOptions::default()
        };
        let remapped = engine
            .remapper(lens, &view, options)?
            .remap(&Picture::Rgba8(picture.clone()))?
            .value;
        let Picture::Rgba8(out) = remapped else {
            anyhow::bail!("an 8-bit picture remaps to an 8-bit picture")
        };
        let out_path = dir.join(format!("room-{name}.png"));
        save(&out_path, image::DynamicImage::from(out.to_rgba()))?;
        report(&out_path, what)?;
        if matches!(view.projection, Projection::Universal(_)) {
            let direct = render(&view)?;
            outln!(
                "  check: reprojected against rendered directly: {:.1} dB PSNR",
                direct.psnr_where_both_drawn(&out)
            )?;
        }
    }
    outln!(
        "  try: visphere rectify --lens {} --view {} {} --output-dir rectified",
        dir.join("fisheye-200.toml").display(),
        dir.join("view-rectilinear.toml").display(),
        fisheye_path.display()
    )?;
    Ok(())
}

/// 5x7 glyphs of the demo poster's lettering: 7 rows of 5 cells each, rows split by `/`.
const GLYPHS: [(char, &str); 7] = [
    ('V', "#...#/#...#/#...#/#...#/.#.#./.#.#./..#.."),
    ('I', ".###./..#../..#../..#../..#../..#../.###."),
    ('S', ".####/#..../#..../.###./....#/....#/####."),
    ('P', "####./#...#/#...#/####./#..../#..../#...."),
    ('H', "#...#/#...#/#...#/#####/#...#/#...#/#...#"),
    ('E', "#####/#..../#..../####./#..../#..../#####"),
    ('R', "####./#...#/#...#/####./#.#../#..#./#...#"),
];

/// The demo poster at (u, v) in [0, 1]^2: a checker border, a colour ramp and "VISPHERE".
fn poster(u: f64, v: f64) -> image::Rgba<u8> {
    let text = "VISPHERE";
    // Lettering band: v in [0.35, 0.65], letters 6 cells wide (5 + gap) across u in [0.08, 0.92].
    let (u0, u1, v0, v1) = (0.08, 0.92, 0.35, 0.65);
    if (u0..u1).contains(&u) && (v0..v1).contains(&v) {
        let cell_u = (u - u0) / (u1 - u0) * (text.len() * 6) as f64;
        let (letter, column) = ((cell_u / 6.0) as usize, (cell_u as usize) % 6);
        let row = ((v - v0) / (v1 - v0) * 7.0) as usize;
        let glyph = text
            .chars()
            .nth(letter)
            .and_then(|c| GLYPHS.iter().find(|(g, _)| *g == c));
        if let Some((_, rows)) = glyph
            && column < 5
            && rows
                .split('/')
                .nth(row.min(6))
                .is_some_and(|cells| cells.as_bytes()[column] == b'#')
        {
            return image::Rgba([20, 20, 40, 255]);
        }
    }
    let border = !(0.06..=0.94).contains(&u) || !(0.08..=0.92).contains(&v);
    if border {
        let checker = ((u * 24.0) as i32 + (v * 17.0) as i32) % 2 == 0;
        return if checker {
            image::Rgba([30, 30, 30, 255])
        } else {
            image::Rgba([240, 240, 240, 255])
        };
    }
    image::Rgba([
        (200.0 + 55.0 * u) as u8,
        (150.0 + 80.0 * v) as u8,
        (230.0 - 100.0 * u) as u8,
        255,
    ])
}

/// Renders a tilted A3 poster through a rectilinear camera, then rectifies it from its corners
/// alone, printing the focal length and aspect recovered beside the true ones.
fn demo_rectify_quad(dir: &Path, engine: &Engine) -> anyhow::Result<()> {
    use glam::{DMat3, DVec3};
    use visphere::picture::PackedImage;
    use visphere::pose::{MarkerSize, Pose};
    use visphere::quad::{estimate_focal, quad_to_rectangle, true_aspect};
    use visphere::sampling::{Background, Filter};

    let (true_focal, size) = (
        1150.0,
        MarkerSize {
            width: 0.42,
            height: 0.297,
        },
    );
    let camera = Lens::Universal(UniversalLens::new(
        1.0, true_focal, 799.5, 599.5, 1600, 1200,
    )?);
    let facing = DMat3::from_rotation_y(0.7) * DMat3::from_rotation_x(std::f64::consts::PI - 0.35);
    let pose = Pose {
        rotation: DMat3::from_rotation_z(0.12) * facing,
        translation: DVec3::new(0.03, -0.02, 0.62),
    };
    let picture = visphere::draw::render_rectangle(
        &camera,
        &pose,
        size,
        poster,
        image::Rgba([70, 90, 70, 255]),
    );
    let jitter = [(0.3, -0.2), (-0.25, 0.3), (0.2, 0.25), (-0.3, -0.15)];
    let corners: Vec<DVec2> = size
        .object_points()
        .iter()
        .zip(jitter)
        .map(|(p, (jx, jy))| {
            camera
                .direction_to_pixel(pose.rotation * *p + pose.translation)
                .map(|q| q + DVec2::new(jx, jy))
        })
        .collect::<Option<_>>()
        .ok_or_else(|| anyhow::anyhow!("the demo poster is outside the camera"))?;
    let corners = [corners[0], corners[1], corners[2], corners[3]];
    let principal = DVec2::new(799.5, 599.5);
    let focal = estimate_focal(&corners, principal).focal_px?;
    let aspect =
        true_aspect(&corners, principal, focal).ok_or_else(|| anyhow::anyhow!("no aspect"))?;
    outln!(
        "rectify-quad: an A3 poster photographed at an angle, rectified from its corners alone (0.3 px jitter):"
    )?;
    outln!("  focal length: true {true_focal:.1} px, estimated {focal:.1} px")?;
    outln!(
        "  aspect ratio: true {:.4}, recovered {aspect:.4}",
        size.width / size.height
    )?;
    let photo_path = dir.join("poster-photo.png");
    save(&photo_path, image::DynamicImage::from(picture.clone()))?;
    report(&photo_path, "the poster as the camera sees it")?;
    let corners_path = dir.join("poster-corners.json");
    let quads = CornerFile {
        quads: vec![CornerQuad::new("poster", &corners)],
    };
    write_corner_file(&corners_path, &quads, Overwrite::Allow)?;
    report(
        &corners_path,
        "its corners, for `visphere rectify-quad` and `visphere focal`",
    )?;
    let (width, height) = (840u32, (840.0f64 / aspect).round() as u32);
    let sampling =
        quad_to_rectangle(&corners, principal, f64::from(width), f64::from(height)).inverse();
    let source = PackedImage::from_rgba(&picture);
    let rectified = engine
        .warp(
            &source,
            &sampling,
            (width, height),
            Filter::Bicubic,
            Background::default(),
        )?
        .value;
    let rectified_path = dir.join("poster-rectified.png");
    let rectified_image = rectified.to_rgba();
    save(&rectified_path, image::DynamicImage::from(rectified_image))?;
    report(
        &rectified_path,
        "the poster rectified to an upright rectangle of the recovered aspect",
    )?;
    outln!(
        "  try: visphere rectify-quad {} --corners {} -o rectified.png",
        photo_path.display(),
        corners_path.display()
    )?;
    Ok(())
}

/// Markers of the pose demo: (name, degrees off the optical axis, azimuth degrees, distance m,
/// tilt degrees).
const DEMO_MARKERS: [(&str, f64, f64, f64, f64); 3] = [
    ("ahead", 10.0, 30.0, 0.6, 35.0),
    ("side-60", 60.0, 200.0, 0.8, 20.0),
    ("behind-95", 95.0, -20.0, 0.7, 10.0),
];
/// Side of the demo's square markers, metres.
const DEMO_MARKER_SIZE: f64 = 0.15;

/// Places square markers in the fisheye's view (one 95 degrees off-axis, behind the camera's
/// plane), projects their corners with a deterministic 0.3 px jitter, solves them, prints truth
/// against estimate and draws the result.
fn demo_pose(dir: &Path, lens: &Lens, picture: image::RgbImage) -> anyhow::Result<()> {
    use glam::{DMat3, DVec3};
    use visphere::pose::{MarkerSize, Pose, PoseMethod, solve};
    let size = MarkerSize::square(DEMO_MARKER_SIZE);
    let jitter = [(0.3, -0.2), (-0.25, 0.3), (0.2, 0.25), (-0.3, -0.15)];
    let mut quads = Vec::new();
    outln!(
        "pose: {}-cm markers solved from corners with 0.3 px of jitter (refined method):",
        DEMO_MARKER_SIZE * 100.0
    )?;
    let mut overlay = image::DynamicImage::ImageRgb8(picture).into_rgba8();
    for (name, off_axis, azimuth, distance, tilt) in DEMO_MARKERS {
        let (theta, phi) = (off_axis.to_radians(), azimuth.to_radians());
        let sight = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        let z = DMat3::from_axis_angle(sight.any_orthonormal_vector(), tilt.to_radians()) * -sight;
        let x = z.cross(DVec3::Y).normalize();
        let truth = Pose {
            rotation: DMat3::from_cols(x, z.cross(x), z),
            translation: sight * distance,
        };
        let corners: Vec<DVec2> = size
            .object_points()
            .iter()
            .zip(jitter)
            .map(|(p, (jx, jy))| {
                lens.direction_to_pixel(truth.rotation * *p + truth.translation)
                    .map(|q| q + DVec2::new(jx, jy))
                    .ok_or_else(|| anyhow::anyhow!("demo marker {name} is outside the lens"))
            })
            .collect::<anyhow::Result<_>>()?;
        let corners = [corners[0], corners[1], corners[2], corners[3]];
        let estimate = solve(lens, &corners, size, PoseMethod::Refined)?;
        let best = estimate.best.pose;
        outln!(
            "  {name:>10}: {off_axis:>3} deg off-axis at {distance} m: rotation off by {:.2} deg, position off by {:.1} mm, RMS {:.2} px",
            best.rotation_angle_to(&truth),
            (best.translation - truth.translation).length() * 1000.0,
            estimate.best.rms_px
        )?;
        visphere::draw::draw_marker(&mut overlay, lens, &best, size);
        quads.push(CornerQuad::new(name, &corners));
    }
    let corners_path = dir.join("fisheye-200-corners.json");
    write_corner_file(&corners_path, &CornerFile { quads }, Overwrite::Allow)?;
    report(&corners_path, "the markers' corners, for `visphere pose`")?;
    let drawn = dir.join("fisheye-200-poses.png");
    save(&drawn, image::DynamicImage::from(overlay))?;
    report(
        &drawn,
        "the solved markers' outlines and axes drawn through the lens",
    )?;
    outln!(
        "  try: visphere pose --lens {} --corners {} --marker-size {DEMO_MARKER_SIZE}",
        dir.join("fisheye-200.toml").display(),
        corners_path.display()
    )?;
    Ok(())
}

/// Writes one of the demo's pictures (the demo replaces its own outputs).
/// Dictionary markers rendered through the 200-degree fisheye, one of them 95 degrees off-axis,
/// found through the lens over its whole field, their corners compared with the truth, and solved.
fn demo_detect(dir: &Path, lens: &Lens, engine: &Engine) -> anyhow::Result<()> {
    use glam::DVec3;
    use visphere::markers::{DetectOptions, Dictionary, MarkerDetector};
    use visphere::picture::Picture;
    use visphere::pose::{MarkerSize, PoseMethod};
    use visphere::scene::{SceneMarker, marker_truth};
    use visphere::view::{Projection, View};

    let Lens::Universal(fisheye) = lens else {
        anyhow::bail!("the demo lens is parametric")
    };
    let dictionary: Dictionary = "aruco:4x4_50".parse()?;
    let side = 0.2;
    // (angle off the axis, azimuth) in degrees: the last one towards a corner of the frame, where
    // the 200-degree lens reaches past 95 degrees.
    let places = [
        (0.0, 0.0),
        (30.0, 200.0),
        (55.0, 100.0),
        (75.0, 300.0),
        (85.0, 170.0),
        (95.0, 45.0),
    ];
    let placed = places
        .iter()
        .enumerate()
        .map(|(id, &(theta, phi)): (usize, &(f64, f64))| {
            let (t, p) = (theta.to_radians(), phi.to_radians());
            let centre = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()) * 1.2;
            SceneMarker::facing(
                dictionary,
                id,
                side,
                centre,
                DVec3::ZERO,
                10.0 + 25.0 * id as f64,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let view = View {
        projection: Projection::Universal(*fisheye),
        rotation: glam::DMat3::IDENTITY,
    };
    let picture = engine
        .render_scene_with(&view, SceneKind::Walls, &placed, DVec3::ZERO, 3)?
        .value;
    outln!(
        "detect: six {dictionary} markers through the 200-degree fisheye, 0 to 95 degrees off-axis:"
    )?;
    let picture_path = dir.join("markers-fisheye-200.png");
    save(&picture_path, image::DynamicImage::from(picture.to_rgba()))?;
    report(&picture_path, "the rendered picture (its truth below)")?;
    let truth = marker_truth(SceneKind::Walls, &placed, &view, DVec3::ZERO);
    let detector = MarkerDetector::new(engine, lens, DetectOptions::new(vec![dictionary]))?;
    let found = detector.detect(&Picture::Rgba8(picture.clone()))?;
    let corners_path = dir.join("markers-fisheye-200.corners.json");
    write_text(
        &corners_path,
        &(serde_json::to_string_pretty(&super::detect::corner_file(&found))? + "\n"),
        Overwrite::Allow,
    )?;
    report(
        &corners_path,
        &format!(
            "{} markers found, each through its own view (`visphere detect`)",
            found.len()
        ),
    )?;
    let size = MarkerSize::square(side);
    let mut drawn = picture.to_rgba();
    for marker in &truth {
        let id = marker.marker.marker_id.unwrap_or(usize::MAX);
        let off_axis = marker.pose.translation.angle_between(DVec3::Z).to_degrees();
        let Some(detection) = found.iter().find(|d| d.id == id) else {
            outln!("  marker {id}, {off_axis:.0} degrees off-axis: not found")?;
            continue;
        };
        let error = (0..4)
            .filter_map(|i| {
                marker.corners_px[i].map(|t| detection.corners_px[i].distance_squared(t))
            })
            .sum::<f64>()
            / 4.0;
        let solved = visphere::pose::solve(lens, &detection.corners_px, size, PoseMethod::Refined)?;
        let r = solved.best.pose.rotation.transpose() * marker.pose.rotation;
        let rotation_error = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        let translation_error = (solved.best.pose.translation - marker.pose.translation).length();
        outln!(
            "  marker {id}, {off_axis:.0} degrees off-axis: corners {:.3} px RMS from the truth, pose {rotation_error:.2} degrees / {:.1} mm off",
            error.sqrt(),
            1e3 * translation_error
        )?;
        visphere::draw::draw_marker(&mut drawn, lens, &solved.best.pose, size);
    }
    let drawn_path = dir.join("markers-fisheye-200-poses.png");
    save(&drawn_path, image::DynamicImage::from(drawn))?;
    report(&drawn_path, "the solved poses drawn through the lens")?;
    outln!(
        "  try: visphere pose --lens {} --image {} --markers {dictionary} --marker-size {side}",
        dir.join("fisheye-200.toml").display(),
        picture_path.display()
    )?;
    Ok(())
}

fn save(path: &Path, picture: image::DynamicImage) -> anyhow::Result<()> {
    Ok(write_picture(path, &picture, Overwrite::Allow)?)
}

fn report(path: &Path, what: &str) -> std::io::Result<()> {
    outln!("  wrote {}: {what}", path.display())
}

/// Largest angle between the model's and the map's direction over a grid of sub-pixel positions.
fn worst_map_error_deg(model: &Lens, map: &VectorMapLens) -> f64 {
    let mut worst: f64 = 0.0;
    for j in 0..64 {
        for i in 0..64 {
            let pixel = DVec2::new(i as f64 * 15.97 + 0.3, j as f64 * 15.97 + 0.7);
            if let (Some(a), Some(b)) = (
                model.pixel_to_direction(pixel),
                map.pixel_to_direction(pixel),
            ) {
                worst = worst.max(a.angle_between(b).to_degrees());
            }
        }
    }
    worst
}
