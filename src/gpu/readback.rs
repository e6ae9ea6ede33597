// SPDX-License-Identifier: MIT OR Apache-2.0
//! The storage buffer a kernel writes and the host reads back. Where GPU memory is host memory
//! (`GpuContext::unified_memory`, lavapipe among them) the storage buffer itself is mapped;
//! elsewhere its contents are copied to a staging buffer first.

use super::GpuContext;
use crate::error::{Error, Result};

/// A kernel's output buffer and, off unified memory, its staging twin.
pub(crate) struct ResultBuffer {
    storage: wgpu::Buffer,
    staging: Option<wgpu::Buffer>,
    kernel: &'static str,
}

impl ResultBuffer {
    /// A `size`-byte result buffer for kernel `kernel` (its pipeline label).
    pub(crate) fn new(context: &GpuContext, kernel: &'static str, size: u64) -> ResultBuffer {
        let device = &context.device;
        let usage = if context.unified_memory {
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::MAP_READ
        } else {
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC
        };
        let storage = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(kernel),
            size,
            usage,
            mapped_at_creation: false,
        });
        let staging = (!context.unified_memory).then(|| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(kernel),
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        ResultBuffer {
            storage,
            staging,
            kernel,
        }
    }

    /// The buffer to bind as the kernel's output.
    pub(crate) fn storage(&self) -> &wgpu::Buffer {
        &self.storage
    }

    /// Encodes the copy of the first `bytes` to the staging buffer (nothing on unified memory).
    pub(crate) fn encode_copy(&self, encoder: &mut wgpu::CommandEncoder, bytes: u64) {
        if let Some(staging) = &self.staging {
            encoder.copy_buffer_to_buffer(&self.storage, 0, staging, 0, bytes);
        }
    }

    /// Waits for the submitted work, maps the first `bytes`, and hands them to `read`.
    pub(crate) fn read<T>(
        &self,
        context: &GpuContext,
        bytes: u64,
        read: impl FnOnce(&[u8]) -> T,
    ) -> Result<T> {
        let readable = self.staging.as_ref().unwrap_or(&self.storage);
        let slice = readable.slice(..bytes);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        context.wait(self.kernel)?;
        let result = {
            let view = slice.get_mapped_range().map_err(|e| Error::Gpu {
                kernel: self.kernel,
                reason: e.to_string(),
            })?;
            read(&view)
        };
        readable.unmap();
        Ok(result)
    }
}
