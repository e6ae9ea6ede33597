// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/pose.wgsl`: refined marker poses for batches of quads, one invocation
//! per quad, in chunks that bound memory whatever the batch size. CPU twin:
//! [`crate::cpu::pose`].

use glam::{DMat3, DVec2, DVec3};
use rayon::prelude::*;
use wgpu::util::DeviceExt;

use super::GpuContext;
use super::readback::ResultBuffer;
use super::uniforms::{LensGpu, PoseParamsGpu, PoseRecordGpu, QuadGpu};
use crate::error::Result;
use crate::lens::{CalibratedLens, Lens};
use crate::pose::batch::{BatchPose, BatchResult};
use crate::pose::checks::corner_rays;
use crate::pose::{MarkerSize, Pose, PoseError, PoseMethod};

/// `@workgroup_size(64)` in pose.wgsl; if changing, also change it there.
const WORKGROUP_SIZE: u32 = 64;
/// Quads per dispatch: 256 Ki quads is 8 MiB in and 32 MiB out.
const CHUNK_QUADS: usize = 1 << 18;
const LABEL: &str = "visphere.pose";

/// Status codes written by the kernel (`STATUS_*` in pose.wgsl).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
enum GpuPoseStatus {
    Ok = 0,
    NonFinite = 1,
    Repeated = 2,
    TooSmall = 3,
    OutsideDomain = 4,
    Collinear = 5,
    SelfIntersecting = 6,
    BackFacing = 7,
    EdgeOn = 8,
    RefinementFailed = 9,
}

impl GpuPoseStatus {
    fn from_code(code: u32) -> GpuPoseStatus {
        use GpuPoseStatus::*;
        [
            Ok,
            NonFinite,
            Repeated,
            TooSmall,
            OutsideDomain,
            Collinear,
            SelfIntersecting,
            BackFacing,
            EdgeOn,
            RefinementFailed,
        ]
        .into_iter()
        .find(|s| *s as u32 == code)
        .unwrap_or(RefinementFailed)
    }
}

/// The pose of every quad (corners A, B, C, D in OpenCV pixels) by `method`, in input order,
/// computed on the GPU in f32.
pub fn pose(
    context: &GpuContext,
    lens: impl Into<CalibratedLens>,
    quads: &[[DVec2; 4]],
    size: MarkerSize,
    method: PoseMethod,
) -> Result<Vec<BatchResult>> {
    let lens: CalibratedLens = lens.into();
    let device = &context.device;
    let chunk_quads = CHUNK_QUADS.min(quads.len().max(1));
    let quad_bytes = (chunk_quads * std::mem::size_of::<QuadGpu>()) as u64;
    let record_bytes = (chunk_quads * std::mem::size_of::<PoseRecordGpu>()) as u64;
    let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("visphere.pose.params"),
        contents: bytemuck::bytes_of(&PoseParamsGpu::default()),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    });
    let input = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("visphere.pose.quads"),
        size: quad_bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let output = ResultBuffer::new(context, LABEL, record_bytes);
    let bind_group = super::bind_buffers(
        device,
        "visphere.pose.bind_group",
        &context.pose_kernel()?.layout,
        &[&params, &input, output.storage()],
    );
    let any_lens = Lens::Calibrated(lens);
    let mut results = Vec::with_capacity(quads.len());
    for chunk in quads.chunks(chunk_quads) {
        let packed: Vec<QuadGpu> = chunk
            .par_iter()
            .map(|c| QuadGpu {
                ab: [c[0].x as f32, c[0].y as f32, c[1].x as f32, c[1].y as f32],
                cd: [c[2].x as f32, c[2].y as f32, c[3].x as f32, c[3].y as f32],
            })
            .collect();
        let count = chunk.len() as u32;
        let uniform = PoseParamsGpu {
            lens: LensGpu::from(&lens),
            marker_width: size.width as f32,
            marker_height: size.height as f32,
            quad_count: count,
            method: match method {
                PoseMethod::Refined => 0,
                PoseMethod::ClosedForm => 1,
            },
        };
        context
            .queue
            .write_buffer(&params, 0, bytemuck::bytes_of(&uniform));
        context
            .queue
            .write_buffer(&input, 0, bytemuck::cast_slice(&packed));
        let mut encoder =
            device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(LABEL) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(LABEL),
                timestamp_writes: None,
            });
            pass.set_pipeline(&context.pose_kernel()?.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(count.div_ceil(WORKGROUP_SIZE), 1, 1);
        }
        let bytes = u64::from(count) * std::mem::size_of::<PoseRecordGpu>() as u64;
        output.encode_copy(&mut encoder, bytes);
        context.queue.submit([encoder.finish()]);
        let records: Vec<PoseRecordGpu> = output.read(context, bytes, |view| {
            view.par_chunks_exact(std::mem::size_of::<PoseRecordGpu>())
                .map(bytemuck::pod_read_unaligned)
                .collect()
        })?;
        results.par_extend(
            records
                .par_iter()
                .zip(chunk)
                .map(|(record, corners)| decode(record, &any_lens, corners)),
        );
    }
    Ok(results)
}

fn pose_from_rows(rows: &[[f32; 4]; 3]) -> Pose {
    let row = |i: usize| {
        DVec3::new(
            f64::from(rows[i][0]),
            f64::from(rows[i][1]),
            f64::from(rows[i][2]),
        )
    };
    Pose {
        rotation: DMat3::from_cols(row(0), row(1), row(2)).transpose(),
        translation: DVec3::new(
            f64::from(rows[0][3]),
            f64::from(rows[1][3]),
            f64::from(rows[2][3]),
        ),
    }
}

/// A record as a batch result. For a failed quad the CPU checks are rerun on its corners to
/// give the same detailed error as the CPU path; where f32 and f64 disagree at a threshold, the
/// kernel's status is reported as it is.
fn decode(record: &PoseRecordGpu, lens: &Lens, corners: &[DVec2; 4]) -> BatchResult {
    let status = GpuPoseStatus::from_code(record.info[0]);
    if status != GpuPoseStatus::Ok {
        corner_rays(lens, corners)?;
        let corner = record.info[3] as usize;
        return Err(match status {
            GpuPoseStatus::NonFinite => PoseError::NonFinite,
            GpuPoseStatus::Repeated => PoseError::RepeatedCorners {
                first: corner,
                second: (corner + 1) % 4,
            },
            GpuPoseStatus::TooSmall => PoseError::TooSmall {
                side_px: corners[corner % 4].distance(corners[(corner + 1) % 4]),
            },
            GpuPoseStatus::OutsideDomain => PoseError::OutsideDomain {
                corner,
                pixel: corners[corner % 4],
            },
            GpuPoseStatus::Collinear => PoseError::Collinear { corner },
            GpuPoseStatus::SelfIntersecting => PoseError::SelfIntersecting,
            GpuPoseStatus::BackFacing => PoseError::BackFacing,
            GpuPoseStatus::EdgeOn => PoseError::EdgeOn,
            GpuPoseStatus::RefinementFailed | GpuPoseStatus::Ok => PoseError::RefinementFailed,
        });
    }
    let flags = record.info[2];
    Ok(BatchPose {
        best: pose_from_rows(&record.best),
        best_rms_px: f64::from(record.fit[0]),
        second: (flags & 2 != 0)
            .then(|| (pose_from_rows(&record.second), f64::from(record.fit[1]))),
        ambiguous: flags & 1 != 0,
        vanishing_angle_deg: f64::from(record.fit[2]),
        iterations: record.info[1] as usize,
        paper_pose_matrix: None,
    })
}
