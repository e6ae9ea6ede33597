// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/lens_map.wgsl`: a parametric lens's (any model) unprojection or projection over a
//! batch of points on the GPU, in f32, in chunks of at most one storage-buffer binding. CPU twin:
//! [`crate::cpu::lens_map`].

use glam::{DVec2, DVec3};

use super::GpuContext;
use super::readback::ResultBuffer;
use super::uniforms::{LensGpu, LensMapParamsGpu};
use crate::error::Result;
use crate::lens::CalibratedLens;

const LABEL: &str = "visphere.lens_map";
/// `@workgroup_size(64)` of the kernel; if changing, also change it there.
const WORKGROUP: u32 = 64;
/// Points per dispatch: 16 bytes each in and out, 16 MiB a buffer.
const CHUNK_POINTS: usize = 1 << 20;

/// Runs the kernel in `mode` (0 unproject, 1 project) over `points` (xyz used, w ignored).
fn run(
    context: &GpuContext,
    lens: &CalibratedLens,
    points: &[[f32; 4]],
    mode: u32,
) -> Result<Vec<[f32; 4]>> {
    use wgpu::util::DeviceExt;
    let kernel = context.lens_map_kernel()?;
    let device = &context.device;
    let mut out = Vec::with_capacity(points.len());
    for chunk in points.chunks(CHUNK_POINTS) {
        let params = LensMapParamsGpu {
            lens: LensGpu::from(lens),
            count: chunk.len() as u32,
            mode,
            pad: [0; 2],
        };
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(LABEL),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(LABEL),
            contents: bytemuck::cast_slice(chunk),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let bytes = std::mem::size_of_val(chunk) as u64;
        let output = ResultBuffer::new(context, LABEL, bytes);
        let bind_group = super::bind_buffers(
            device,
            LABEL,
            &kernel.layout,
            &[&uniform, &input, output.storage()],
        );
        let mut encoder =
            device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(LABEL) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(LABEL),
                timestamp_writes: None,
            });
            pass.set_pipeline(&kernel.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups((chunk.len() as u32).div_ceil(WORKGROUP), 1, 1);
        }
        output.encode_copy(&mut encoder, bytes);
        context.queue.submit([encoder.finish()]);
        out.extend(output.read(context, bytes, bytemuck::pod_collect_to_vec::<u8, [f32; 4]>)?);
    }
    Ok(out)
}

/// Runs the kernel in `mode` over `points` made by `input`, each output read by `output`
/// where valid (w = 1).
fn map_points<P, Q>(
    context: &GpuContext,
    lens: &CalibratedLens,
    points: &[P],
    mode: u32,
    input: impl Fn(&P) -> [f32; 4],
    output: impl Fn(&[f32; 4]) -> Q,
) -> Result<Vec<Option<Q>>> {
    let packed: Vec<[f32; 4]> = points.iter().map(input).collect();
    Ok(run(context, lens, &packed, mode)?
        .iter()
        .map(|m| (m[3] > 0.5).then(|| output(m)))
        .collect())
}

/// The unit direction of every pixel, `None` outside the lens's domain, on the GPU.
pub fn unproject(
    context: &GpuContext,
    lens: impl Into<CalibratedLens>,
    pixels: &[DVec2],
) -> Result<Vec<Option<DVec3>>> {
    map_points(
        context,
        &lens.into(),
        pixels,
        0,
        |p| [p.x as f32, p.y as f32, 0.0, 0.0],
        |m| DVec3::new(m[0].into(), m[1].into(), m[2].into()),
    )
}

/// The pixel of every direction, `None` outside the lens's domain, on the GPU.
pub fn project(
    context: &GpuContext,
    lens: impl Into<CalibratedLens>,
    directions: &[DVec3],
) -> Result<Vec<Option<DVec2>>> {
    map_points(
        context,
        &lens.into(),
        directions,
        1,
        |d| [d.x as f32, d.y as f32, d.z as f32, 0.0],
        |m| DVec2::new(m[0].into(), m[1].into()),
    )
}
