// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere focal --corners CORNERS.json --image-size WxH`: the focal length a rectangle's
//! corners imply for a rectilinear picture (pose paper §5), with the field of view, the
//! rectangle's aspect ratio and the vanishing points, as JSON.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use visphere::io::corners::{ReadQuad, read_corner_file};
use visphere::quad::{FocalReport, focal_report, picture_centre};

use super::Exit;
use super::rectify_quad::parse_point;

#[derive(Debug, clap::Args)]
pub(crate) struct FocalArgs {
    /// Corner file (JSON, as for `pose`).
    #[arg(long)]
    corners: PathBuf,
    /// Picture size "WxH" in pixels.
    #[arg(long)]
    image_size: String,
    /// Principal point "X,Y" in pixels (default: the picture's centre).
    #[arg(long)]
    principal_point: Option<String>,
}

#[derive(Serialize)]
struct FocalJson {
    id: String,
    status: String,
    #[serde(flatten)]
    report: FocalReport,
}

/// The file written: each quad's entry made as the writer reaches it (a corner file of
/// millions of quads held every entry: 795 bytes a quad at 2 million quads).
struct Output<'a, F> {
    quads: &'a [ReadQuad],
    entry: F,
}

impl<F: Fn(&ReadQuad) -> FocalJson> Serialize for Output<'_, F> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        /// The entries, made one at a time.
        struct Entries<'b, F>(&'b Output<'b, F>);
        impl<F: Fn(&ReadQuad) -> FocalJson> Serialize for Entries<'_, F> {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.collect_seq(self.0.quads.iter().map(&self.0.entry))
            }
        }
        let mut file = serializer.serialize_struct("Output", 1)?;
        file.serialize_field("quads", &Entries(self))?;
        file.end()
    }
}

pub(crate) fn run(args: &FocalArgs) -> anyhow::Result<Exit> {
    let (w, h) = super::parse_pixel_size(&args.image_size)
        .map_err(|reason| anyhow::anyhow!("--image-size {reason}"))?;
    let principal = args
        .principal_point
        .as_deref()
        .map(parse_point)
        .transpose()
        .context("--principal-point")?;
    if let Some(p) = principal {
        visphere::quad::check_principal_point(p, (w, h))
            .map_err(|e| anyhow::anyhow!("--principal-point: {e}"))?;
    }
    let quads = read_corner_file(&args.corners)?;
    // A quad's report, or why it has none (closed form: made again where it is needed).
    let report_of = |quad: &ReadQuad| {
        quad.corners
            .clone()
            .and_then(|c| focal_report(&c, (w, h), principal).map_err(|e| e.to_string()))
    };
    let entry = |quad: &ReadQuad| match report_of(quad) {
        Ok(report) => FocalJson {
            id: quad.id.clone(),
            status: "ok".into(),
            report,
        },
        Err(message) => FocalJson {
            id: quad.id.clone(),
            status: message,
            report: FocalReport {
                focal_px: None,
                focal_undefined: None,
                fov_deg: None,
                aspect: None,
                vanishing_x: None,
                vanishing_y: None,
                principal_point: principal
                    .unwrap_or_else(|| picture_centre((w, h)))
                    .to_array(),
            },
        },
    };
    // Streamed: a corner file of millions of quads made a string of gigabytes.
    super::output::write_stdout_with(|w| {
        serde_json::to_writer_pretty(
            &mut *w,
            &Output {
                quads: &quads,
                entry,
            },
        )?;
        w.write_all(b"\n")
    })?;
    let failure = |quad: &ReadQuad| match report_of(quad) {
        Ok(report) => report
            .focal_undefined
            .map(|reason| format!("{}: {reason}", quad.id)),
        Err(message) => Some(format!("{}: {message}", quad.id)),
    };
    let failed = quads.iter().filter(|q| failure(q).is_some()).count();
    if failed == 0 {
        return Ok(Exit::Success);
    }
    errln!(
        "visphere: {} no focal length:",
        match failed {
            1 => "1 quad has".to_string(),
            n => format!("{n} quads have"),
        }
    );
    super::batch::list_failures(failed, quads.iter().filter_map(failure));
    Ok(Exit::SomeFailed)
}
