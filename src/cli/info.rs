// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere info`: the adapter visphere would use.

use visphere::engine::DeviceChoice;

use super::Exit;

pub(crate) fn run(device: DeviceChoice) -> anyhow::Result<Exit> {
    outln!("visphere {}", env!("CARGO_PKG_VERSION"))?;
    if device == DeviceChoice::Cpu {
        outln!("device: cpu (requested; wgpu not opened)")?;
        return Ok(Exit::Success);
    }
    // Opened quietly: the fallback is reported below, as the answer to the question.
    let engine =
        visphere::engine::Engine::open_with_notices(device, std::sync::Arc::new(|_: &str| {}))?;
    match engine.adapter() {
        Some(adapter) => {
            outln!("adapter: {}", adapter.summary)?;
            outln!(
                "max_texture_dimension_2d: {}",
                adapter.max_texture_dimension_2d
            )?;
            outln!(
                "max_storage_buffer_binding_size: {}",
                adapter.max_storage_buffer_binding_size
            )?;
            outln!(
                "max_compute_invocations_per_workgroup: {}",
                adapter.max_compute_invocations_per_workgroup
            )?;
        }
        None => {
            outln!(
                "adapter: none ({})",
                engine.fallback_reason().unwrap_or("not opened")
            )?;
            outln!("device: cpu (fallback)")?;
        }
    }
    Ok(Exit::Success)
}
