// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker detection on the visual sphere: a picture through any lens, seen through rectilinear
//! views (a straight edge is straight only in a rectilinear picture), markers found in each view
//! by kornia-apriltag's quad finder and decoder (the AprilTag library's method, fed the ArUco
//! dictionaries as custom families, [`super::dictionary`]; one pass at every pixel by default,
//! [`DetectOptions::passes`]), each corner mapped back exactly (view pixel → ray → picture pixel
//! through the lens), the same marker seen in several views merged, and its corners refined in
//! the original picture as great circles ([`super::refine`]). Where it looks ([`Search`]):
//!
//! * **At the candidates** (the default): the dark regions of the picture with a light hole
//!   ([`super::candidates`], found in the picture itself whatever the lens), each through its own
//!   small view ([`super::candidate_views`]), made and sampled per picture on the CPU. A view
//!   keeps only a detection whose centre lies in its candidate's box (the marker it was made
//!   for; a neighbour its edge cuts is another candidate's).
//! * **Exhaustively**: through the layout of [`super::views`], views covering the lens's whole
//!   domain on a pyramid of levels, their maps made once and sampled on the GPU or the CPU path as
//!   the engine routes them. A detection is taken from a view only if it lies within the margin
//!   its level is padded for of the view's tile (its angular radius, centre ray to its farthest
//!   corner, plus its centre's angle to the tile, under the margin): such a marker is wholly in
//!   the view, and a marker the view cuts at its edge (whose visible part may decode, a cut side
//!   taken for an edge) reaches the view's edge, which lies the margin from the tile, so is never
//!   taken; a coarser level, whose margin holds it, takes it. On a face's last level any
//!   detection clear of the view's edge is taken.
//!
//! Detections are the same marker when their centres are closer than half the marker's angular
//! size; of those the one kept has the fewest corrected bits, then (exhaustive) comes from the
//! finest level and lies nearest its view's axis (the least stretched), or (candidates) has the
//! largest decision margin. (A marker decoded as another id with a corrected bit, in a view that
//! samples it worse, is so dropped beside its clean decoding.) A decoding with a decision margin
//! under [`MIN_DECISION_MARGIN`] is not a marker, nor (with the refinement on, the default) one
//! whose four edges cannot all be fitted as great circles in the picture: a code-like patch of
//! texture decodes now and then, but has no marker's four straight edges. A detection with a
//! corner within [`VIEW_EDGE_PX`] of its view's edge, or whose centre does not land on the
//! picture, is dropped. (A corner may lie just off the picture: the view saw the marker's rest,
//! and its edges are fitted where they are on the picture.)

use glam::{DVec2, DVec3};
use kornia_apriltag::family::TagFamilyKind;
use kornia_apriltag::{AprilTagDecoder, DecodeTagsConfig};
use kornia_image::{Image, ImageSize};
use std::sync::Mutex;

use rayon::prelude::*;

use super::candidate_views::{NO_SOURCE_GREY, candidate_view, sample_grey, view_map};
use super::candidates::find_candidates;
use super::dictionary::Dictionary;
use super::refine::{GreyPicture, GreyValues, refine_corners};
use super::views::{DetectionView, detection_views};
use crate::engine::{Engine, RemapOptions, Remapper};
use crate::error::{Error, Result};
use crate::lens::Lens;
use crate::picture::{PackedImage, Picture};
use crate::sampling::{Background, Filter};
use crate::view::View;

/// How near the views' maps (on the CPU path) are to the spec, picture pixels: the corners are
/// refined in the picture itself, so the views need no 1/512 pixel.
pub const VIEW_MAP_TOLERANCE_PX: f64 = 1.0 / 32.0;

/// The stages of kornia's quad finder, as its `decode_timed` reports them.
const KORNIA_STAGES: [&str; 6] = [
    "decimation",
    "threshold",
    "components",
    "gradient clusters",
    "quads",
    "decoding",
];

/// The candidates' views of a picture hold at most this many pixels, or
/// [`CANDIDATE_VIEW_BUDGET_PICTURES`] times the picture's if more (the largest candidates first;
/// the rest are not looked at, with a warning): a hostile picture with thousands of candidates
/// costs a bounded time. (A real one's views are a fraction of its pixels: an eighth on the
/// benchmark's 4K picture.)
pub const CANDIDATE_VIEW_BUDGET_PX: u64 = 4_000_000;
/// See [`CANDIDATE_VIEW_BUDGET_PX`].
pub const CANDIDATE_VIEW_BUDGET_PICTURES: u64 = 3;

/// A detection whose corner is nearer its view's edge than this, pixels, is dropped.
pub const VIEW_EDGE_PX: f64 = 2.0;

/// The weakest decision margin (kornia's: the smallest gap between a bit's value and its
/// threshold, in grey levels) taken as a marker.
pub const MIN_DECISION_MARGIN: f32 = 20.0;

/// Whether a quad found in a view is shaped like a marker seen through a rectilinear view:
/// convex, each side at least 1.5 pixels a cell (`cells` across with the border), each corner's
/// angle within 20° to 160°. (The decoder's own checks let slivers through on noisy pictures.)
fn plausible_quad(corners: &[DVec2; 4], cells: usize) -> bool {
    let min_side = 1.5 * cells as f64;
    let mut sign = 0.0f64;
    for i in 0..4 {
        let (prev, here, next) = (corners[(i + 3) % 4], corners[i], corners[(i + 1) % 4]);
        let (a, b) = (prev - here, next - here);
        if (next - here).length() < min_side {
            return false;
        }
        let turn = (here - prev).perp_dot(next - here);
        if turn == 0.0 || (sign != 0.0 && turn.signum() != sign) {
            return false;
        }
        sign = turn.signum();
        let angle = a.angle_to(b).abs().to_degrees();
        if !(20.0..=160.0).contains(&angle) {
            return false;
        }
    }
    true
}

/// What to detect, and how.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectOptions {
    /// The dictionaries to look for (one or more).
    pub dictionaries: Vec<Dictionary>,
    /// View pixels to the picture's at each view's axis (1: the picture's own resolution).
    pub view_scale: f64,
    /// Whether to refine the corners in the original picture (great circles).
    pub refine: bool,
    /// The quad finder's passes over each view, each looking at every n-th pixel. Default: one,
    /// at every pixel (the views' levels are the coarser passes, [`super::views`]).
    pub passes: Vec<usize>,
    /// Where to look (default: at the candidates).
    pub search: Search,
}

/// Where the detector looks for markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Search {
    /// At each candidate of [`super::candidates`] (a dark region with a light hole) through its
    /// own small view ([`super::candidate_views`]), made and sampled per picture on the CPU:
    /// the views hold about the markers' pixels, not the picture's many times over.
    Candidates,
    /// Everywhere, through the layout of [`super::views`] (its maps made once, sampled on the GPU
    /// or the CPU path as the engine routes it): for markers the candidates miss (no light
    /// margin, a border the threshold breaks), at several times the time.
    Exhaustive,
}

impl DetectOptions {
    /// Defaults for `dictionaries`: views at the picture's resolution, refined, every pixel.
    #[must_use]
    pub fn new(dictionaries: Vec<Dictionary>) -> DetectOptions {
        DetectOptions {
            dictionaries,
            view_scale: 1.0,
            refine: true,
            passes: vec![1],
            search: Search::Candidates,
        }
    }
}

/// One marker found.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerDetection {
    /// Its dictionary.
    pub dictionary: Dictionary,
    /// Its id in the dictionary.
    pub id: usize,
    /// Bits of its code that were wrong and corrected.
    pub corrected_bits: u8,
    /// The decoder's decision margin (larger: clearer).
    pub decision_margin: f32,
    /// The index of the view it was found in (of [`MarkerDetector::views`] in the exhaustive
    /// search; of the picture's candidates, largest first, in the candidates').
    pub view: usize,
    /// Corners A (top-left), B, C, D of the marker as printed, in the picture's pixels.
    pub corners_px: [DVec2; 4],
    /// Their rays in the lens's frame (unit).
    pub corners_ray: [DVec3; 4],
}

/// A detector for pictures through one lens: the views and their maps made once (for the
/// exhaustive search).
pub struct MarkerDetector<'e> {
    /// The views' samplers (not shareable between threads: they may hold GPU state); none for
    /// the candidates' search.
    remappers: Vec<Remapper<'e>>,
    /// The rest, which the threads searching the views share.
    finder: Finder,
}

/// What the threads searching the views share: the lens, the views, the families, the options
/// and the decoder pool.
struct Finder {
    lens: Lens,
    /// The exhaustive search's layout (empty for the candidates').
    views: Vec<DetectionView>,
    families: Vec<(Dictionary, TagFamilyKind)>,
    options: DetectOptions,
    /// The most cells across (with the border) of the dictionaries' markers.
    cells: usize,
    /// kornia's decoders (each sized for one view size and pass), kept between views and
    /// pictures: built once, not per view and picture (each holds a few bytes a pixel).
    decoders: Mutex<Vec<PooledDecoder>>,
}

/// A decoder of the pool: the view size and pass it is built for.
struct PooledDecoder {
    size: ImageSize,
    factor: usize,
    decoder: AprilTagDecoder,
}

impl std::fmt::Debug for MarkerDetector<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MarkerDetector")
            .field("views", &self.finder.views.len())
            .field("options", &self.finder.options)
            .finish_non_exhaustive()
    }
}

/// The side of kornia-apriltag's threshold tiles (0.2: `TileMinMax::new(size, 4)`), pixels: a
/// picture smaller than one tile either way is an error to its decoder.
const KORNIA_TILE_PX: usize = 4;

/// A kornia error as the library's.
fn kornia_error(error: impl std::fmt::Display) -> Error {
    Error::Internal(format!("marker detector: {error}"))
}

/// A picture's luminance (Rec. 601): an 8-bit picture's in grey levels (rounded), another's in
/// [0, 1].
#[must_use]
pub fn grey_of(picture: &Picture) -> GreyPicture {
    let (width, height) = picture.size();
    let values = match picture {
        Picture::Rgba8(p) => GreyValues::Levels(p.pixels.par_iter().map(|&px| luma8(px)).collect()),
        Picture::Rgba16(f) | Picture::Float(f) => GreyValues::Fractions(
            f.pixels
                .par_iter()
                .map(|[r, g, b, _]| (0.299 * r + 0.587 * g + 0.114 * b).clamp(0.0, 1.0))
                .collect(),
        ),
    };
    GreyPicture {
        width,
        height,
        values,
    }
}

/// A grey picture's values in grey levels (rounded).
fn levels_of(grey: &GreyPicture) -> std::borrow::Cow<'_, [u8]> {
    match &grey.values {
        GreyValues::Levels(levels) => std::borrow::Cow::Borrowed(levels),
        GreyValues::Fractions(values) => std::borrow::Cow::Owned(
            values
                .par_iter()
                .map(|&v| (v * 255.0 + 0.5) as u8)
                .collect(),
        ),
    }
}

/// The grey picture packed as RGBA8 (R = G = B), what the 8-bit samplers take (for pictures
/// that are not 8-bit already).
fn packed_grey(grey: &GreyPicture) -> PackedImage {
    PackedImage {
        width: grey.width,
        height: grey.height,
        pixels: levels_of(grey)
            .par_iter()
            .map(|&g| {
                let g = u32::from(g);
                g | g << 8 | g << 16 | 0xFF00_0000
            })
            .collect(),
    }
}

/// The luminance (Rec. 601, rounded) of an RGBA8 pixel.
fn luma8(px: u32) -> u8 {
    let [r, g, b, _] = px.to_le_bytes();
    // 0.299, 0.587, 0.114 in 1/65536ths (they sum to 65536).
    let y = 19_595 * u32::from(r) + 38_470 * u32::from(g) + 7_471 * u32::from(b);
    ((y + 32_768) >> 16) as u8
}

/// One view's picture as kornia's grey image (its luminance); pixels with no source mid-grey.
fn view_image(packed: &PackedImage) -> Result<Image<u8, 1>> {
    let data: Vec<u8> = packed
        .pixels
        .iter()
        .map(|&px| {
            if px >> 24 == 0 {
                NO_SOURCE_GREY
            } else {
                luma8(px)
            }
        })
        .collect();
    grey_image(packed.width, packed.height, data)
}

/// Grey levels as kornia's image.
fn grey_image(width: u32, height: u32, data: Vec<u8>) -> Result<Image<u8, 1>> {
    let size = ImageSize {
        width: width as usize,
        height: height as usize,
    };
    Image::new(size, data).map_err(kornia_error)
}

impl<'e> MarkerDetector<'e> {
    /// A detector for pictures through `lens`, the view maps made by `engine`.
    pub fn new(engine: &'e Engine, lens: &Lens, options: DetectOptions) -> Result<Self> {
        if options.dictionaries.is_empty() {
            return Err(Error::InvalidInput("no marker dictionary to detect".into()));
        }
        if !(options.view_scale.is_finite()
            && options.view_scale > 0.0
            && options.view_scale <= 4.0)
        {
            return Err(Error::InvalidInput(format!(
                "the view scale (`--view-scale`) {} is not in (0, 4]",
                crate::Compact(options.view_scale)
            )));
        }
        if options.passes.is_empty() || options.passes.iter().any(|p| !(1..=4).contains(p)) {
            return Err(Error::InvalidInput(format!(
                "the quad finder's passes (`--passes`) {:?}: give factors 1 to 4",
                options.passes
            )));
        }
        let cells = options
            .dictionaries
            .iter()
            .map(|d| d.cells_across())
            .max()
            .unwrap_or(8);
        let (views, remappers) = match options.search {
            Search::Candidates => (Vec::new(), Vec::new()),
            Search::Exhaustive => {
                let views = detection_views(lens, options.view_scale, cells)?;
                let remap = RemapOptions {
                    filter: Filter::Bilinear,
                    background: Background::default(),
                    supersample: 1,
                };
                let view_list: Vec<_> = views.iter().map(|v| v.view).collect();
                let remappers =
                    engine.remappers_within(lens, &view_list, remap, VIEW_MAP_TOLERANCE_PX)?;
                (views, remappers)
            }
        };
        let families = options
            .dictionaries
            .iter()
            .map(|&d| d.kornia_family().map(|k| (d, k)).map_err(kornia_error))
            .collect::<Result<Vec<_>>>()?;
        Ok(MarkerDetector {
            remappers,
            finder: Finder {
                lens: lens.clone(),
                views,
                families,
                options,
                cells,
                decoders: Mutex::new(Vec::new()),
            },
        })
    }

    /// Where it looks.
    #[must_use]
    pub fn search(&self) -> Search {
        self.finder.options.search
    }

    /// The views it looks through everywhere (the exhaustive search's; none for the candidates',
    /// whose views are made per picture).
    #[must_use]
    pub fn views(&self) -> &[DetectionView] {
        &self.finder.views
    }

    /// The markers in `picture` (taken through the detector's lens), in order of dictionary,
    /// then id.
    pub fn detect(&self, picture: &Picture) -> Result<Vec<MarkerDetection>> {
        let (w, h) = picture.size();
        self.check_size(w, h)?;
        self.detect_with(Some(picture), &grey_of(picture))
    }

    /// The markers in a grey picture (its luminance, as [`grey_of`] makes it), in order of
    /// dictionary, then id: for callers that hold the grey picture already.
    pub fn detect_grey(&self, grey: &GreyPicture) -> Result<Vec<MarkerDetection>> {
        let expected = grey.width as usize * grey.height as usize;
        let held = match &grey.values {
            GreyValues::Levels(v) => v.len(),
            GreyValues::Fractions(v) => v.len(),
        };
        if held != expected {
            return Err(Error::InvalidInput(format!(
                "a {}x{} grey picture holds {held} values",
                grey.width, grey.height
            )));
        }
        self.check_size(grey.width, grey.height)?;
        self.detect_with(None, grey)
    }

    /// An error unless a `w` x `h` picture is the lens's size.
    fn check_size(&self, w: u32, h: u32) -> Result<()> {
        let lens = &self.finder.lens;
        if (w, h) != (lens.width(), lens.height()) {
            return Err(Error::picture_size((w, h), (lens.width(), lens.height())));
        }
        Ok(())
    }

    /// The markers in `grey`, the luminance of `picture` where the caller has it.
    fn detect_with(
        &self,
        picture: Option<&Picture>,
        grey: &GreyPicture,
    ) -> Result<Vec<MarkerDetection>> {
        let lens = &self.finder.lens;
        let started = std::time::Instant::now();
        let (found, rank): (Vec<MarkerDetection>, Rank<'_>) = match self.finder.options.search {
            Search::Candidates => (
                self.search_candidates(grey)?,
                Box::new(|d: &MarkerDetection| (0, -f64::from(d.decision_margin))),
            ),
            Search::Exhaustive => {
                let views = &self.finder.views;
                (
                    self.search_views(picture, grey)?,
                    Box::new(move |d: &MarkerDetection| {
                        (views[d.view].level, -centre_ray(d).dot(views[d.view].axis))
                    }),
                )
            }
        };
        let mut merged = merge(found, &rank);
        let t = std::time::Instant::now();
        if self.finder.options.refine {
            // Refined, or not a marker: four straight edges (module docs).
            merged = merged
                .into_par_iter()
                .filter_map(|mut d| {
                    let cells = d.dictionary.cells_across();
                    let rays = refine_corners(lens, grey, d.corners_ray, cells)?;
                    let pixels = rays.map(|r| lens.direction_to_pixel(r));
                    d.corners_px = [pixels[0]?, pixels[1]?, pixels[2]?, pixels[3]?];
                    d.corners_ray = rays;
                    Some(d)
                })
                .collect();
        }
        log::debug!(
            "detect: {:.1} ms, of which corners refined in {:.1} ms",
            ms(started),
            ms(t)
        );
        merged.sort_by_key(|d| (d.dictionary.to_string(), d.id));
        Ok(merged)
    }

    /// The markers found at the picture's candidates, each through its own view (module docs).
    fn search_candidates(&self, grey: &GreyPicture) -> Result<Vec<MarkerDetection>> {
        let finder = &self.finder;
        let (lens, options) = (&finder.lens, &finder.options);
        let t = std::time::Instant::now();
        let luma = levels_of(grey);
        let (w, h) = (grey.width, grey.height);
        let cells = finder.cells;
        let candidates = find_candidates(&luma, w, h, cells)?;
        let found_in = ms(t);
        let t = std::time::Instant::now();
        // The views, largest candidate first, within the budget of view pixels.
        let budget = CANDIDATE_VIEW_BUDGET_PX
            .max(CANDIDATE_VIEW_BUDGET_PICTURES * u64::from(w) * u64::from(h));
        let mut views = Vec::with_capacity(candidates.len());
        let mut sampled_px = 0u64;
        for (index, candidate) in candidates.iter().enumerate() {
            let Some(view) = candidate_view(lens, candidate, cells, options.view_scale) else {
                continue;
            };
            let px = u64::from(view.width()) * u64::from(view.height());
            if sampled_px + px > budget {
                log::warn!(
                    "detect: {} of {} candidates not looked at: their views would pass {:.1} Mpx",
                    candidates.len() - index,
                    candidates.len(),
                    budget as f64 / 1e6
                );
                break;
            }
            sampled_px += px;
            views.push((index, candidate, view));
        }
        let in_candidates = views
            .par_iter()
            .map(|(index, candidate, view)| {
                let map = view_map(lens, view);
                let image =
                    grey_image(view.width(), view.height(), sample_grey(&map, &luma, w, h))?;
                // The marker this candidate is for: its centre in the candidate's box.
                finder.detect_in_view(view, *index, &image, &|_, _, centre_px| {
                    candidate.contains(centre_px.x, centre_px.y)
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let mut stages = [0u64; 6];
        let mut found = Vec::new();
        for (in_view, stage_us) in in_candidates {
            found.extend(in_view);
            for (total, us) in stages.iter_mut().zip(stage_us) {
                *total += us;
            }
        }
        log::debug!(
            "detect: {} candidates found in {found_in:.1} ms, their views ({:.2} Mpx) made, \
             sampled and searched in {:.1} ms (CPU: {})",
            candidates.len(),
            sampled_px as f64 / 1e6,
            ms(t),
            stage_times(&stages)
        );
        Ok(found)
    }

    /// The markers found through the layout's views (module docs).
    fn search_views(
        &self,
        picture: Option<&Picture>,
        grey: &GreyPicture,
    ) -> Result<Vec<MarkerDetection>> {
        // The views sample an 8-bit picture as it is (their luminance is taken after), others
        // as their luminance.
        let converted;
        let packed = match picture {
            Some(Picture::Rgba8(p)) => p,
            _ => {
                converted = packed_grey(grey);
                &converted
            }
        };
        // Views a few at a time (as many as threads), the largest first so that each batch's
        // views take about as long: sampled, searched, dropped, so memory holds a handful of
        // views, not all.
        let finder = &self.finder;
        let views = &finder.views;
        let batch = rayon::current_num_threads().max(1);
        let mut order: Vec<usize> = (0..views.len()).collect();
        order.sort_by_key(|&i| {
            let v = &views[i].view;
            std::cmp::Reverse(u64::from(v.width()) * u64::from(v.height()))
        });
        let (mut found, mut sampled_px) = (Vec::new(), 0usize);
        let (mut sampling, mut searching) = (0.0f64, 0.0f64);
        let mut stages = [0u64; 6];
        for indices in order.chunks(batch) {
            let t = std::time::Instant::now();
            let sampled = indices
                .iter()
                .map(|&i| {
                    self.remappers[i]
                        .remap_rgba8(packed)
                        .map(|ran| (i, ran.value))
                })
                .collect::<Result<Vec<_>>>()?;
            sampled_px += sampled.iter().map(|(_, p)| p.pixels.len()).sum::<usize>();
            sampling += ms(t);
            let t = std::time::Instant::now();
            let in_batch = sampled
                .par_iter()
                .map(|(i, view_picture)| {
                    let layout = &views[*i];
                    // Taken only if it lies within the margin of the view's tile, so wholly in
                    // the view (module docs); on a face's last level, if it is in the view at all.
                    finder.detect_in_view(
                        &layout.view,
                        *i,
                        &view_image(view_picture)?,
                        &|radius, centre, _| {
                            layout.last_level
                                || radius + layout.angle_to_tile(centre) < layout.margin
                        },
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            for (in_view, stage_us) in in_batch {
                found.extend(in_view);
                for (total, us) in stages.iter_mut().zip(stage_us) {
                    *total += us;
                }
            }
            searching += ms(t);
        }
        log::debug!(
            "detect: {} views sampled ({:.1} Mpx) in {sampling:.1} ms, searched in \
             {searching:.1} ms (CPU: {})",
            views.len(),
            sampled_px as f64 / 1e6,
            stage_times(&stages)
        );
        Ok(found)
    }
}

/// Milliseconds since `since`.
fn ms(since: std::time::Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// kornia's stage times (µs), past its decimation, as a log line's list.
fn stage_times(stages: &[u64; 6]) -> String {
    KORNIA_STAGES
        .iter()
        .zip(stages)
        .skip(1)
        .map(|(name, us)| format!("{name} {:.0} ms", *us as f64 / 1e3))
        .collect::<Vec<_>>()
        .join(", ")
}

/// How detections of one marker rank, after their corrected bits (lower first).
type Rank<'a> = Box<dyn Fn(&MarkerDetection) -> (u32, f64) + Sync + 'a>;

impl Finder {
    /// A decoder for `size` and pass `factor`, from the pool or new.
    fn decoder(&self, size: ImageSize, factor: usize) -> Result<PooledDecoder> {
        let pooled = {
            let mut pool = self
                .decoders
                .lock()
                .map_err(|_| Error::Internal("the decoder pool's lock is poisoned".into()))?;
            pool.iter()
                .position(|d| d.size == size && d.factor == factor)
                .map(|i| pool.swap_remove(i))
        };
        if let Some(pooled) = pooled {
            return Ok(pooled);
        }
        let kinds: Vec<TagFamilyKind> = self.families.iter().map(|(_, k)| k.clone()).collect();
        let mut config = DecodeTagsConfig::new(kinds).map_err(kornia_error)?;
        config.downscale_factor = factor.max(1);
        // Quads too small to pass `plausible_quad` (1.5 pixels a cell) are dropped by the quad
        // finder itself, before their lines are fitted and their bits read.
        let smallest_cells = self
            .families
            .iter()
            .map(|(d, _)| d.cells_across())
            .min()
            .unwrap_or(6);
        config.min_tag_width = ((1.5 * smallest_cells as f64) as usize).max(3);
        config.fit_quad_config.min_cluster_pixels = 4 * config.min_tag_width;
        let decoder = AprilTagDecoder::new(config, size).map_err(kornia_error)?;
        Ok(PooledDecoder {
            size,
            factor,
            decoder,
        })
    }

    /// The markers kornia finds in `image`, seen through `view` (number `index`), their corners
    /// mapped to the picture, those `accept` takes (given a detection's angular radius, its
    /// centre's ray and its centre's picture pixel), and the time its quad finder's stages took
    /// (µs: [`KORNIA_STAGES`]).
    fn detect_in_view(
        &self,
        view: &View,
        index: usize,
        image: &Image<u8, 1>,
        accept: &(dyn Fn(f64, DVec3, DVec2) -> bool + Sync),
    ) -> Result<(Vec<MarkerDetection>, [u64; 6])> {
        let (lens, families) = (&self.lens, &self.families[..]);
        let mut detections = Vec::new();
        let mut stages = [0u64; 6];
        for &factor in &self.options.passes {
            // A view that this pass shrinks below kornia's threshold tile holds no marker it
            // could read (the smallest is 1.5 pixels a cell): skipped, not an error (a view cut
            // to a sliver of the picture, a lens a pixel wide).
            let shrunk = |side: usize| 1 + side.saturating_sub(1) / factor.max(1);
            if shrunk(image.width()) < KORNIA_TILE_PX || shrunk(image.height()) < KORNIA_TILE_PX {
                continue;
            }
            let mut pooled = self.decoder(image.size(), factor)?;
            let found = pooled.decoder.decode_timed(image).map_err(kornia_error);
            if let Ok(mut pool) = self.decoders.lock() {
                pool.push(pooled);
            }
            let (found, stage_us) = found?;
            for (total, us) in stages.iter_mut().zip(stage_us) {
                *total += us;
            }
            detections.extend(found);
        }
        let (vw, vh) = (f64::from(view.width()), f64::from(view.height()));
        let mut out = Vec::new();
        for detection in detections {
            if detection.decision_margin < MIN_DECISION_MARGIN {
                continue;
            }
            let Some(&(dictionary, _)) = families
                .iter()
                .find(|(_, k)| *k == detection.tag_family_kind)
            else {
                continue;
            };
            // Corners A, B, C, D: tag coordinates (−1, −1), (1, −1), (1, 1), (−1, 1) through the
            // decoded (turned) homography.
            let tag = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
            let view_px = tag.map(|(x, y)| {
                let p = detection.quad.homography_project(x, y);
                DVec2::new(f64::from(p.x), f64::from(p.y))
            });
            let inside = view_px.iter().all(|p| {
                p.x >= VIEW_EDGE_PX - 0.5
                    && p.y >= VIEW_EDGE_PX - 0.5
                    && p.x <= vw - 0.5 - VIEW_EDGE_PX
                    && p.y <= vh - 0.5 - VIEW_EDGE_PX
            });
            if !inside || !plausible_quad(&view_px, dictionary.cells_across()) {
                continue;
            }
            let rays: Option<Vec<DVec3>> = view_px.iter().map(|&p| view.input_ray(p)).collect();
            let Some(rays) = rays else { continue };
            let rays = [rays[0], rays[1], rays[2], rays[3]].map(DVec3::normalize);
            // Every corner through the lens, the centre on the picture (a corner may lie just off
            // it, the marker's rest seen: its edges are fitted where they are on the picture).
            let pixels: Option<Vec<DVec2>> =
                rays.iter().map(|&r| lens.direction_to_pixel(r)).collect();
            let Some(pixels) = pixels else { continue };
            let centre = rays.iter().sum::<DVec3>().normalize();
            let radius = rays
                .iter()
                .map(|r| r.angle_between(centre))
                .fold(0.0, f64::max);
            let Some(centre_px) = lens
                .direction_to_pixel(centre)
                .filter(|&p| lens.contains_pixel(p))
            else {
                continue;
            };
            if !accept(radius, centre, centre_px) {
                continue;
            }
            out.push(MarkerDetection {
                dictionary,
                id: usize::from(detection.id),
                corrected_bits: detection.hamming,
                decision_margin: detection.decision_margin,
                view: index,
                corners_px: [pixels[0], pixels[1], pixels[2], pixels[3]],
                corners_ray: rays,
            });
        }
        Ok((out, stages))
    }
}

/// The centre ray of a detection.
fn centre_ray(d: &MarkerDetection) -> DVec3 {
    d.corners_ray.iter().sum::<DVec3>().normalize()
}

/// One detection per marker (module docs): of each marker's, the one with the fewest corrected
/// bits, then the first by `rank`.
fn merge(mut all: Vec<MarkerDetection>, rank: &Rank<'_>) -> Vec<MarkerDetection> {
    all.sort_by(|a, b| {
        let (ra, rb) = (rank(a), rank(b));
        a.corrected_bits
            .cmp(&b.corrected_bits)
            .then(ra.0.cmp(&rb.0))
            .then(ra.1.total_cmp(&rb.1))
    });
    let mut kept: Vec<MarkerDetection> = Vec::new();
    for d in all {
        let centre = centre_ray(&d);
        let size = d.corners_ray[0].angle_between(d.corners_ray[2]);
        let duplicate = kept
            .iter()
            .any(|k| centre_ray(k).angle_between(centre) < size / 2.0);
        if !duplicate {
            kept.push(d);
        }
    }
    kept
}
