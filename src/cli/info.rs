// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere info`: the adapter visphere would use, and the CPU path's sampling code and JPEG
//! codec.

use visphere::engine::DeviceChoice;

use super::Exit;

pub(crate) fn run(device: DeviceChoice) -> anyhow::Result<Exit> {
    outln!("visphere {}", env!("CARGO_PKG_VERSION"))?;
    // The CPU path's own speed, whatever the device: its sampling code and the JPEG codec's
    // (a build whose libjpeg-turbo lacks SIMD runs JPEG three times slower).
    outln!("cpu sampling: {}", visphere::fast::remap::sampling_code())?;
    if visphere::fast::jpeg_codec_has_simd() {
        outln!("jpeg codec: libjpeg-turbo with SIMD")?;
    } else {
        outln!(
            "jpeg codec: libjpeg-turbo without SIMD (nasm was missing when it was built; \
             install nasm, then `cargo clean --release -p mozjpeg-sys` and rebuild)"
        )?;
    }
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
