// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere info`: the adapter visphere would use.

use visphere::gpu::{DeviceChoice, GpuContext};

use super::Exit;

pub(crate) fn run(device: DeviceChoice) -> anyhow::Result<Exit> {
    println!("visphere {}", env!("CARGO_PKG_VERSION"));
    if device == DeviceChoice::Cpu {
        println!("device: cpu (requested; wgpu not opened)");
        return Ok(Exit::Success);
    }
    match GpuContext::new() {
        Ok(context) => {
            let limits = context.device.limits();
            println!("adapter: {}", context.adapter_summary());
            println!(
                "max_texture_dimension_2d: {}",
                limits.max_texture_dimension_2d
            );
            println!(
                "max_storage_buffer_binding_size: {}",
                limits.max_storage_buffer_binding_size
            );
            println!(
                "max_compute_invocations_per_workgroup: {}",
                limits.max_compute_invocations_per_workgroup
            );
            Ok(Exit::Success)
        }
        Err(error) if device == DeviceChoice::Auto => {
            println!("adapter: none ({error})");
            println!("device: cpu (fallback)");
            Ok(Exit::Success)
        }
        Err(error) => Err(error.into()),
    }
}
