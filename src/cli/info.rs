// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere info`: the adapter visphere would use.

use visphere::engine::DeviceChoice;

use super::Exit;

pub(crate) fn run(device: DeviceChoice) -> anyhow::Result<Exit> {
    println!("visphere {}", env!("CARGO_PKG_VERSION"));
    if device == DeviceChoice::Cpu {
        println!("device: cpu (requested; wgpu not opened)");
        return Ok(Exit::Success);
    }
    // Opened quietly: the fallback is reported below, as the answer to the question.
    let engine =
        visphere::engine::Engine::open_with_notices(device, std::sync::Arc::new(|_: &str| {}))?;
    match engine.adapter() {
        Some(adapter) => {
            println!("adapter: {}", adapter.summary);
            println!(
                "max_texture_dimension_2d: {}",
                adapter.max_texture_dimension_2d
            );
            println!(
                "max_storage_buffer_binding_size: {}",
                adapter.max_storage_buffer_binding_size
            );
            println!(
                "max_compute_invocations_per_workgroup: {}",
                adapter.max_compute_invocations_per_workgroup
            );
        }
        None => {
            println!(
                "adapter: none ({})",
                engine.fallback_reason().unwrap_or("not opened")
            );
            println!("device: cpu (fallback)");
        }
    }
    Ok(Exit::Success)
}
