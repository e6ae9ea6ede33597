// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/remap.wgsl`: pictures sampled through a reprojection map on the GPU,
//! the map uploaded once for a whole batch; 8-bit, 16-bit and float pictures. A source beyond the
//! GPU's texture limit is processed in tiles: each tile's texture holds its core plus a margin
//! that every filter tap (and supersample) of the core's output pixels falls in, so the tiles
//! join without a seam. CPU twin: [`crate::cpu::remap`].

use std::cell::RefCell;

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::sampling::{Depth, SamplingRun, Source, Tile};
use super::uniforms::RemapParamsGpu;
use crate::error::{Error, Result};
use crate::picture::{FloatImage, PackedImage, PackedRef};
use crate::sampling::{Background, Filter};
use crate::view::{REPROJECT_INVALID, ReprojectionMap};

/// Pixels a filter reaches beyond its sample position: Lanczos-3 reads floor(p) - 2 ..
/// floor(p) + 3, and position rounding adds one.
const FILTER_REACH_PX: u32 = 4;
/// Label of the remap kernel.
const LABEL: &str = "visphere.remap";

/// A map uploaded to the GPU, with the buffers to remap pictures of its source size through it
/// (allocated at the first picture of each depth).
pub struct GpuRemapper<'a> {
    context: &'a GpuContext,
    map: wgpu::Buffer,
    sizes: ((u32, u32), (u32, u32)),
    params: RemapParamsGpu,
    /// Largest tile side: the GPU's texture limit, or less (`with_max_tile`).
    max_tile: u32,
    /// Largest |dx| + |dy| of the map's local derivative, pixels (how far supersamples reach).
    spread: f32,
    runs: RefCell<Vec<(Depth, SamplingRun)>>,
}

/// The largest |dx| + |dy| (L1, pixels) between neighbouring valid map entries.
fn map_spread(map: &ReprojectionMap) -> f32 {
    let w = map.width as usize;
    let mut spread = 0.0f32;
    for i in 0..map.coords.len() {
        if !map.is_valid(i) {
            continue;
        }
        let l1 = |j: usize| {
            (map.coords[j][0] - map.coords[i][0]).abs()
                + (map.coords[j][1] - map.coords[i][1]).abs()
        };
        let dx = if (i + 1) % w != 0 && map.is_valid(i + 1) {
            l1(i + 1)
        } else {
            0.0
        };
        let dy = if i + w < map.coords.len() && map.is_valid(i + w) {
            l1(i + w)
        } else {
            0.0
        };
        spread = spread.max(dx + dy);
    }
    spread
}

impl<'a> GpuRemapper<'a> {
    /// Uploads `map`.
    pub fn new(
        context: &'a GpuContext,
        map: &ReprojectionMap,
        background: Background,
    ) -> Result<Self> {
        let device = &context.device;
        let bytes = map.coords.len() as u64 * 8;
        if bytes == 0 {
            return Err(Error::InvalidInput("the map has no pixels".into()));
        }
        let limit = device.limits().max_storage_buffer_binding_size;
        if bytes > limit {
            return Err(Error::DeviceLimit {
                kernel: LABEL,
                reason: format!(
                    "a {}x{} map of {bytes} bytes exceeds the {limit}-byte buffer binding",
                    map.width, map.height
                ),
            });
        }
        // WGSL lets a driver assume no NaN or infinity reaches a shader: an entry holding one
        // (only a map filled by hand: visphere's own mark a pixel without a source with
        // `REPROJECT_INVALID`) is uploaded as that marker, which samples the background, as
        // the spec does for such a position. A copy only where there is one.
        let coords: std::borrow::Cow<'_, [[f32; 2]]> =
            if map.coords.iter().flatten().all(|v| v.is_finite()) {
                std::borrow::Cow::Borrowed(&map.coords)
            } else {
                map.coords
                    .iter()
                    .map(|c| {
                        if c.iter().all(|v| v.is_finite()) {
                            *c
                        } else {
                            [REPROJECT_INVALID; 2]
                        }
                    })
                    .collect()
            };
        let map_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("visphere.remap.map"),
            contents: bytemuck::cast_slice(&coords),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let params = RemapParamsGpu {
            source_size: [map.source_width, map.source_height],
            output_size: [map.width, map.height],
            background: background.0,
            tile_origin: [0, 0],
            tile_size: [map.source_width, map.source_height],
            core_min: [-1.0, -1.0],
            core_max: [map.source_width as f32, map.source_height as f32],
            supersample: 1,
            write_background: 1,
            pad: [0; 2],
        };
        let sizes = (
            (map.source_width, map.source_height),
            (map.width, map.height),
        );
        let max_tile = device.limits().max_texture_dimension_2d;
        let needs_tiles = map.source_width > max_tile || map.source_height > max_tile;
        let spread = if needs_tiles { map_spread(map) } else { 0.0 };
        Ok(GpuRemapper {
            context,
            map: map_buffer,
            sizes,
            params,
            max_tile,
            spread,
            runs: RefCell::new(Vec::new()),
        })
    }

    /// Takes `n` x `n` samples a pixel (see `supersampled` in remap.wgsl); 1 by default.
    #[must_use]
    pub fn with_supersample(mut self, n: u32) -> Self {
        self.params.supersample = n.max(1);
        self
    }

    /// Tiles sources whose side exceeds `side` pixels (at most the GPU's texture limit): for
    /// tests of the tiled path, or to bound GPU memory. Needs the map to measure its spread.
    #[must_use]
    pub fn with_max_tile(mut self, side: u32, map: &ReprojectionMap) -> Self {
        self.max_tile = side.min(self.max_tile).max(1);
        self.spread = map_spread(map);
        self
    }

    /// The tiles covering the source: cores of at most `max_tile - 2 * margin` pixels a side,
    /// each texture reaching `margin` beyond its core (clipped to the picture).
    fn tiles(&self) -> Result<Vec<Tile>> {
        let (sw, sh) = self.sizes.0;
        if sw <= self.max_tile && sh <= self.max_tile {
            return Ok(vec![Tile {
                params: bytemuck::bytes_of(&self.params).to_vec(),
                origin: (0, 0),
                size: (sw, sh),
            }]);
        }
        // A spread beyond u32 (an entry at 1e30 or an infinity beside one on the picture: only
        // a map filled by hand) saturates, and such a margin fits no tile: `DeviceLimit`, and
        // the engine's CPU path (its u32 sums had wrapped, or panicked in a debug build).
        let reach = if self.params.supersample > 1 {
            self.spread.ceil() as u32
        } else {
            0
        };
        let margin = FILTER_REACH_PX.saturating_add(reach);
        let core = self
            .max_tile
            .checked_sub(margin.saturating_mul(2))
            .filter(|c| *c > 0)
            .ok_or_else(|| Error::DeviceLimit {
                kernel: LABEL,
                reason: format!(
                    "tiles of {} px cannot hold a {margin}-px margin",
                    self.max_tile
                ),
            })?;
        let spans = |size: u32| {
            (0..size)
                .step_by(core as usize)
                .map(move |start| (start, (start + core).min(size)))
                .collect::<Vec<_>>()
        };
        let mut tiles = Vec::new();
        for &(y0, y1) in &spans(sh) {
            for &(x0, x1) in &spans(sw) {
                let (rx0, ry0) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
                let (rx1, ry1) = ((x1 + margin).min(sw), (y1 + margin).min(sh));
                let edge_min = |start: u32| if start == 0 { -1.0 } else { start as f32 - 0.5 };
                let edge_max = |end: u32, size: u32| {
                    if end == size {
                        size as f32
                    } else {
                        end as f32 - 0.5
                    }
                };
                let params = RemapParamsGpu {
                    tile_origin: [rx0, ry0],
                    tile_size: [rx1 - rx0, ry1 - ry0],
                    core_min: [edge_min(x0), edge_min(y0)],
                    core_max: [edge_max(x1, sw), edge_max(y1, sh)],
                    write_background: u32::from(tiles.is_empty()),
                    ..self.params
                };
                tiles.push(Tile {
                    params: bytemuck::bytes_of(&params).to_vec(),
                    origin: (rx0, ry0),
                    size: (rx1 - rx0, ry1 - ry0),
                });
            }
        }
        Ok(tiles)
    }

    fn run(&self, source: Source<'_>, filter: Filter) -> Result<Vec<u32>> {
        let depth = source.depth();
        let tiles = self.tiles()?;
        let mut runs = self.runs.borrow_mut();
        if !runs.iter().any(|(d, _)| *d == depth) {
            let uniform_size = std::mem::size_of::<RemapParamsGpu>() as u64;
            let texture = (
                self.sizes.0.0.min(self.max_tile),
                self.sizes.0.1.min(self.max_tile),
            );
            let run = SamplingRun::with_texture_size(
                self.context,
                self.context.remap_kernel()?,
                uniform_size,
                self.sizes.0,
                texture,
                self.sizes.1,
                depth,
                Some(&self.map),
            )?;
            runs.push((depth, run));
        }
        let run = runs
            .iter()
            .find(|(d, _)| *d == depth)
            .map(|(_, r)| r)
            .ok_or_else(|| Error::Internal("remap run missing after it was made".into()))?;
        run.run_tiles(
            self.context,
            self.context.remap_kernel()?,
            &tiles,
            source,
            filter,
            self.params.supersample > 1,
        )
    }

    /// An 8-bit picture through the map.
    pub fn remap<'s>(
        &self,
        source: impl Into<PackedRef<'s>>,
        filter: Filter,
    ) -> Result<PackedImage> {
        let pixels = self.run(Source::Packed(source.into()), filter)?;
        Ok(PackedImage {
            width: self.sizes.1.0,
            height: self.sizes.1.1,
            pixels,
        })
    }

    /// A 16-bit (`unit_range`) or float picture through the map.
    pub fn remap_float(&self, source: &FloatImage, filter: Filter) -> Result<FloatImage> {
        let words = self.run(Source::Float(source), filter)?;
        let pixels = if source.unit_range {
            words
                .chunks_exact(2)
                .map(|w| {
                    let unpack = |v: u32| {
                        [
                            f32::from((v & 0xffff) as u16) / 65535.0,
                            f32::from((v >> 16) as u16) / 65535.0,
                        ]
                    };
                    let (rg, ba) = (unpack(w[0]), unpack(w[1]));
                    [rg[0], rg[1], ba[0], ba[1]]
                })
                .collect()
        } else {
            words
                .chunks_exact(4)
                .map(|w| {
                    [
                        f32::from_bits(w[0]),
                        f32::from_bits(w[1]),
                        f32::from_bits(w[2]),
                        f32::from_bits(w[3]),
                    ]
                })
                .collect()
        };
        Ok(FloatImage {
            width: self.sizes.1.0,
            height: self.sizes.1.1,
            pixels,
            unit_range: source.unit_range,
        })
    }
}
