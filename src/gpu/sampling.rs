// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side shared by the kernels that sample a source picture (`#import sampling`): their
//! pipelines, one per filter (the `filter_kind` override) and, for kernels that write several
//! depths, per depth (the `output_words` override), on one bind-group layout (0 uniform
//! parameters, 1 source texture, 2 output words, and for some kernels 3 a read-only storage
//! buffer such as a coordinate map), and the buffers of a run.

use super::GpuContext;
use super::readback::ResultBuffer;
use crate::error::{Error, Result};
use crate::picture::{FloatImage, PackedRef};
use crate::sampling::Filter;

/// `@workgroup_size(16, 16)` of every sampling kernel; if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;

/// The pixel depth a sampling kernel reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Depth {
    /// rgba8unorm texture in, packed RGBA8 out (one word per pixel).
    Rgba8,
    /// rgba32float texture in (16-bit values scaled to [0, 1]), RGBA16 unorm out (two words).
    Rgba16,
    /// rgba32float texture in and out (four words), unclamped.
    Rgba32Float,
}

impl Depth {
    const ALL: [Depth; 3] = [Depth::Rgba8, Depth::Rgba16, Depth::Rgba32Float];

    /// Output words per pixel (`output_words` in the kernels).
    fn words(self) -> u32 {
        match self {
            Depth::Rgba8 => 1,
            Depth::Rgba16 => 2,
            Depth::Rgba32Float => 4,
        }
    }

    fn texture_format(self) -> wgpu::TextureFormat {
        match self {
            Depth::Rgba8 => wgpu::TextureFormat::Rgba8Unorm,
            Depth::Rgba16 | Depth::Rgba32Float => wgpu::TextureFormat::Rgba32Float,
        }
    }
}

/// A source picture at any depth, as the GPU uploads it.
pub(crate) enum Source<'a> {
    /// 8-bit.
    Packed(PackedRef<'a>),
    /// 16-bit (`unit_range`) or float.
    Float(&'a FloatImage),
}

impl Source<'_> {
    fn size(&self) -> (u32, u32) {
        match self {
            Source::Packed(p) => (p.width, p.height),
            Source::Float(f) => (f.width, f.height),
        }
    }

    pub(crate) fn depth(&self) -> Depth {
        match self {
            Source::Packed(_) => Depth::Rgba8,
            Source::Float(f) if f.unit_range => Depth::Rgba16,
            Source::Float(_) => Depth::Rgba32Float,
        }
    }

    fn bytes(&self) -> &[u8] {
        match self {
            Source::Packed(p) => bytemuck::cast_slice(p.pixels),
            Source::Float(f) => bytemuck::cast_slice(&f.pixels),
        }
    }
}

/// The variants a sampling kernel's remap-style features select (`all_variants` kernels).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Variant {
    pub(crate) depth: Depth,
    pub(crate) filter: Filter,
    /// Whether the `supersampling` override is on (the N x N loop is compiled in).
    pub(crate) supersampling: bool,
}

/// A sampling kernel's pipelines, built on first use: one per filter and, for kernels that
/// declare the `output_words` and `supersampling` overrides, per depth and supersampling.
/// Building lazily keeps context creation cheap, and a variant that is never used never costs
/// a shader compilation.
pub(crate) struct SamplingPipelines {
    device: wgpu::Device,
    name: &'static str,
    pipeline_layout: wgpu::PipelineLayout,
    layout: wgpu::BindGroupLayout,
    label: &'static str,
    all_variants: bool,
    /// Indexed by [`SamplingPipelines::slot`].
    built: Vec<std::sync::OnceLock<wgpu::ComputePipeline>>,
}

impl SamplingPipelines {
    /// Prepares kernel `name`'s pipelines; `with_map` adds binding 3; `all_variants` also
    /// builds the 16-bit, float and supersampling variants (the kernel then declares the
    /// `output_words`, `sampling_unit_range` and `supersampling` overrides).
    pub(crate) fn new(
        device: &wgpu::Device,
        name: &'static str,
        with_map: bool,
        all_variants: bool,
    ) -> Result<Self> {
        let label = super::shader::kernel(name)?.label;
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let storage = |read_only| wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let mut entries = vec![
            entry(
                0,
                wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
            ),
            entry(
                1,
                wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
            ),
            entry(2, storage(false)),
        ];
        if with_map {
            entries.push(entry(3, storage(true)));
        }
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let slots = if all_variants {
            Depth::ALL.len() * 4 * 2
        } else {
            4
        };
        let built = (0..slots).map(|_| std::sync::OnceLock::new()).collect();
        let pipelines = SamplingPipelines {
            device: device.clone(),
            name,
            pipeline_layout,
            layout,
            label,
            all_variants,
            built,
        };
        // Build the common variant now, so a shader error shows at context creation.
        pipelines.pipeline(Variant {
            depth: Depth::Rgba8,
            filter: Filter::Bilinear,
            supersampling: false,
        })?;
        Ok(pipelines)
    }

    fn slot(&self, v: Variant) -> usize {
        let filter = v.filter as usize;
        if !self.all_variants {
            return filter;
        }
        let depth = Depth::ALL.iter().position(|d| *d == v.depth).unwrap_or(0);
        (depth * 2 + usize::from(v.supersampling)) * 4 + filter
    }

    /// The pipeline of variant `v`, built now if it has not been.
    pub(crate) fn pipeline(&self, v: Variant) -> Result<&wgpu::ComputePipeline> {
        if !self.all_variants && (v.depth != Depth::Rgba8 || v.supersampling) {
            return Err(Error::Internal(format!(
                "{} samples 8-bit pictures, one sample a pixel",
                self.label
            )));
        }
        let slot = self.slot(v);
        if let Some(pipeline) = self.built[slot].get() {
            return Ok(pipeline);
        }
        let mut constants = vec![("filter_kind", f64::from(v.filter as u32))];
        if self.all_variants {
            constants.push(("output_words", f64::from(v.depth.words())));
            constants.push((
                "sampling_unit_range",
                if v.depth == Depth::Rgba32Float {
                    0.0
                } else {
                    1.0
                },
            ));
            constants.push(("supersampling", if v.supersampling { 1.0 } else { 0.0 }));
        }
        let pipeline = GpuContext::build_pipeline_with(
            &self.device,
            self.name,
            Some(&self.pipeline_layout),
            &constants,
        )?;
        let _ = self.built[slot].set(pipeline);
        self.built[slot]
            .get()
            .ok_or_else(|| Error::Internal("pipeline cache".into()))
    }
}

/// One tile of a tiled run: its kernel parameters, and the region of the source (origin, size in
/// pixels) its texture holds.
pub(crate) struct Tile {
    pub(crate) params: Vec<u8>,
    pub(crate) origin: (u32, u32),
    pub(crate) size: (u32, u32),
}

/// The buffers of a sampling kernel for one source size, depth and output size, allocated once
/// so a batch of pictures pays for allocation (and first-touch page faults) once.
pub(crate) struct SamplingRun {
    source_size: (u32, u32),
    output_size: (u32, u32),
    depth: Depth,
    uniform: wgpu::Buffer,
    input: wgpu::Texture,
    output: ResultBuffer,
    bind_group: wgpu::BindGroup,
}

impl SamplingRun {
    pub(crate) fn new(
        context: &GpuContext,
        pipelines: &SamplingPipelines,
        uniform_size: u64,
        source_size: (u32, u32),
        output_size: (u32, u32),
        depth: Depth,
        map: Option<&wgpu::Buffer>,
    ) -> Result<Self> {
        Self::with_texture_size(
            context,
            pipelines,
            uniform_size,
            source_size,
            source_size,
            output_size,
            depth,
            map,
        )
    }

    /// As [`SamplingRun::new`], with a source texture of `texture_size` (at most the source's)
    /// that holds one tile of the source at a time (see [`SamplingRun::run_tiles`]).
    #[expect(
        clippy::too_many_arguments,
        reason = "every field of the run, set once"
    )]
    pub(crate) fn with_texture_size(
        context: &GpuContext,
        pipelines: &SamplingPipelines,
        uniform_size: u64,
        source_size: (u32, u32),
        texture_size: (u32, u32),
        output_size: (u32, u32),
        depth: Depth,
        map: Option<&wgpu::Buffer>,
    ) -> Result<Self> {
        let device = &context.device;
        let limits = device.limits();
        let out_bytes =
            u64::from(output_size.0) * u64::from(output_size.1) * 4 * u64::from(depth.words());
        let max_side = limits.max_texture_dimension_2d;
        if out_bytes == 0
            || out_bytes > limits.max_storage_buffer_binding_size
            || texture_size.0 > max_side
            || texture_size.1 > max_side
        {
            return Err(Error::DeviceLimit {
                kernel: pipelines.label,
                reason: format!(
                    "a {}x{} to {}x{} picture at this depth exceeds this GPU's limits ({max_side}-pixel textures, {}-byte buffers)",
                    source_size.0,
                    source_size.1,
                    output_size.0,
                    output_size.1,
                    limits.max_storage_buffer_binding_size
                ),
            });
        }
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(pipelines.label),
            size: uniform_size,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let input = device.create_texture(&wgpu::TextureDescriptor {
            label: Some(pipelines.label),
            size: wgpu::Extent3d {
                width: texture_size.0,
                height: texture_size.1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: depth.texture_format(),
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let view = input.create_view(&wgpu::TextureViewDescriptor::default());
        let output = ResultBuffer::new(context, pipelines.label, out_bytes);
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: output.storage().as_entire_binding(),
            },
        ];
        if let Some(map) = map {
            entries.push(wgpu::BindGroupEntry {
                binding: 3,
                resource: map.as_entire_binding(),
            });
        }
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(pipelines.label),
            layout: &pipelines.layout,
            entries: &entries,
        });
        Ok(SamplingRun {
            source_size,
            output_size,
            depth,
            uniform,
            input,
            output,
            bind_group,
        })
    }

    /// Uploads `source` and `params`, runs the kernel with `filter`, and returns the output words.
    pub(crate) fn run(
        &self,
        context: &GpuContext,
        pipelines: &SamplingPipelines,
        params: &[u8],
        source: Source<'_>,
        filter: Filter,
    ) -> Result<Vec<u32>> {
        let tile = Tile {
            params: params.to_vec(),
            origin: (0, 0),
            size: self.source_size,
        };
        self.run_tiles(context, pipelines, &[tile], source, filter, false)
    }

    /// Runs the kernel once per tile of the source: each tile's region is uploaded into the
    /// texture (from its origin) with that tile's parameters, and all tiles write into one
    /// output, read back at the end.
    pub(crate) fn run_tiles(
        &self,
        context: &GpuContext,
        pipelines: &SamplingPipelines,
        tiles: &[Tile],
        source: Source<'_>,
        filter: Filter,
        supersampling: bool,
    ) -> Result<Vec<u32>> {
        if source.size() != self.source_size || source.depth() != self.depth {
            return Err(Error::InvalidInput(format!(
                "prepared for {}x{} {:?} pictures, not {}x{} {:?}",
                self.source_size.0,
                self.source_size.1,
                self.depth,
                source.size().0,
                source.size().1,
                source.depth()
            )));
        }
        let pipeline = pipelines.pipeline(Variant {
            depth: self.depth,
            filter,
            supersampling,
        })?;
        let queue = &context.queue;
        let texel_bytes = match self.depth {
            Depth::Rgba8 => 4,
            Depth::Rgba16 | Depth::Rgba32Float => 16,
        };
        let (width, height) = self.output_size;
        let out_bytes = u64::from(width) * u64::from(height) * 4 * u64::from(self.depth.words());
        for (index, tile) in tiles.iter().enumerate() {
            queue.write_buffer(&self.uniform, 0, &tile.params);
            let offset = (u64::from(tile.origin.1) * u64::from(self.source_size.0)
                + u64::from(tile.origin.0))
                * u64::from(texel_bytes);
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.input,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                source.bytes(),
                wgpu::TexelCopyBufferLayout {
                    offset,
                    bytes_per_row: Some(self.source_size.0 * texel_bytes),
                    rows_per_image: Some(tile.size.1),
                },
                wgpu::Extent3d {
                    width: tile.size.0,
                    height: tile.size.1,
                    depth_or_array_layers: 1,
                },
            );
            let mut encoder =
                context
                    .device
                    .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                        label: Some(pipelines.label),
                    });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(pipelines.label),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &self.bind_group, &[]);
                pass.dispatch_workgroups(
                    width.div_ceil(WORKGROUP_EDGE),
                    height.div_ceil(WORKGROUP_EDGE),
                    1,
                );
            }
            if index + 1 == tiles.len() {
                self.output.encode_copy(&mut encoder, out_bytes);
            }
            queue.submit([encoder.finish()]);
        }
        self.output
            .read(context, out_bytes, bytemuck::pod_collect_to_vec::<u8, u32>)
    }

    /// The output size.
    pub(crate) fn output_size(&self) -> (u32, u32) {
        self.output_size
    }
}
