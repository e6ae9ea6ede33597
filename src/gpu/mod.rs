// SPDX-License-Identifier: MIT OR Apache-2.0
//! The headless GPU context and the host side of each WGSL kernel.
//!
//! One [`GpuContext`] per process: it opens the adapter (Vulkan; `WGPU_BACKEND` is honoured
//! among the compiled backends), requests the adapter's own limits and only the features the
//! kernels use, and builds each kernel's pipeline once, on its first use (each sampling
//! kernel's filter, depth and supersampling variants likewise): a command pays only for the
//! kernels it runs, which on lavapipe, where building a pipeline compiles it, saves 0.1-0.3 s
//! of start-up. Kernel functions take `&GpuContext` and never open a
//! device of their own.

pub mod bake;
mod grid;
pub mod lens_map;
pub mod pose;
mod readback;
pub mod remap;
pub mod reproject;
mod sampling;
pub mod scene;
pub mod shader;
pub mod uniforms;
pub mod warp;

use std::sync::OnceLock;

use crate::error::{Error, Result};

/// The Wayland display to name so that opening Vulkan stays quiet on a headless machine, or
/// `None` where nothing needs naming.
///
/// Mesa's Vulkan drivers (lavapipe among them) load libwayland-client, which prints "error:
/// XDG_RUNTIME_DIR is invalid or not set in the environment." twice each time a Vulkan
/// instance is made without that variable: on every run on a headless server or in a container.
/// Without it, and without `WAYLAND_DISPLAY` or `WAYLAND_SOCKET`, no Wayland session can be
/// reached, so the display libwayland would look for may be named (as `WAYLAND_DISPLAY`) as an
/// absolute path that cannot exist (nothing can be made under `/proc`): it tries that, fails,
/// and says nothing. The front ends set it, each the way its process allows (the command line
/// before any thread starts; the Python package through `os.environ` while it opens the device).
#[must_use]
pub fn quiet_wayland_display() -> Option<&'static str> {
    let unset = |name: &str| std::env::var_os(name).is_none_or(|value| value.is_empty());
    (cfg!(target_os = "linux")
        && unset("XDG_RUNTIME_DIR")
        && unset("WAYLAND_DISPLAY")
        && unset("WAYLAND_SOCKET"))
    .then_some("/proc/visphere-headless/no-wayland")
}

/// Features the kernels need; none beyond WebGPU's core so far.
const REQUIRED_FEATURES: wgpu::Features = wgpu::Features::empty();

/// An open GPU: adapter, device, queue and the kernels' pipelines.
pub struct GpuContext {
    /// The wgpu instance.
    pub instance: wgpu::Instance,
    /// The adapter in use.
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Whether storage buffers can be mapped directly (`MAPPABLE_PRIMARY_BUFFERS`), requested
    /// only where GPU memory is host memory (CPU and integrated adapters, lavapipe among them):
    /// results are then read without a staging copy.
    pub(crate) unified_memory: bool,
    pub(crate) kernels: Kernels,
}

/// Every kernel's pipeline, built once per context on first use (see the accessors on
/// [`GpuContext`]).
#[derive(Default)]
pub(crate) struct Kernels {
    bake: OnceLock<BufferKernel>,
    lens_map: OnceLock<BufferKernel>,
    pose: OnceLock<BufferKernel>,
    warp: OnceLock<sampling::SamplingPipelines>,
    remap: OnceLock<sampling::SamplingPipelines>,
    reproject: OnceLock<grid::GridKernel>,
    scene: OnceLock<grid::GridKernel>,
}

/// The pipeline of a kernel that binds only buffers (bake, lens_map, pose), and its bind-group
/// layout.
pub(crate) struct BufferKernel {
    pub(crate) pipeline: wgpu::ComputePipeline,
    pub(crate) layout: wgpu::BindGroupLayout,
}

impl BufferKernel {
    /// Builds kernel `name`'s pipeline with the layout its bindings imply.
    pub(crate) fn new(device: &wgpu::Device, name: &str) -> Result<Self> {
        let pipeline = GpuContext::build_pipeline(device, name)?;
        let layout = pipeline.get_bind_group_layout(0);
        Ok(BufferKernel { pipeline, layout })
    }
}

/// A bind group of `buffers` at bindings 0, 1, 2, ... of `layout` (the kernels that take only
/// buffers: bake, pose, reproject, scene).
pub(crate) fn bind_buffers(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    buffers: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry<'_>> = buffers
        .iter()
        .zip(0u32..)
        .map(|(buffer, binding)| wgpu::BindGroupEntry {
            binding,
            resource: buffer.as_entire_binding(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// The value in `cell`, built by `build` on first use. Two threads asking at once may both
/// build it; one result is kept.
fn built<T>(cell: &OnceLock<T>, build: impl FnOnce() -> Result<T>) -> Result<&T> {
    if let Some(value) = cell.get() {
        return Ok(value);
    }
    let value = build()?;
    Ok(cell.get_or_init(|| value))
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter_summary())
            .finish()
    }
}

impl GpuContext {
    /// The `bake` kernel's pipeline.
    pub(crate) fn bake_kernel(&self) -> Result<&BufferKernel> {
        built(&self.kernels.bake, || {
            BufferKernel::new(&self.device, "bake")
        })
    }

    /// The `lens_map` kernel's pipeline.
    pub(crate) fn lens_map_kernel(&self) -> Result<&BufferKernel> {
        built(&self.kernels.lens_map, || {
            BufferKernel::new(&self.device, "lens_map")
        })
    }

    /// The `pose` kernel's pipeline.
    pub(crate) fn pose_kernel(&self) -> Result<&BufferKernel> {
        built(&self.kernels.pose, || {
            BufferKernel::new(&self.device, "pose")
        })
    }

    /// The `warp` kernel's pipelines (variants built on their first use).
    pub(crate) fn warp_kernel(&self) -> Result<&sampling::SamplingPipelines> {
        built(&self.kernels.warp, || {
            sampling::SamplingPipelines::new(&self.device, "warp", false, false)
        })
    }

    /// The `remap` kernel's pipelines (variants built on their first use).
    pub(crate) fn remap_kernel(&self) -> Result<&sampling::SamplingPipelines> {
        built(&self.kernels.remap, || {
            sampling::SamplingPipelines::new(&self.device, "remap", true, true)
        })
    }

    /// The `reproject` kernel's pipeline.
    pub(crate) fn reproject_kernel(&self) -> Result<&grid::GridKernel> {
        built(&self.kernels.reproject, || {
            grid::GridKernel::new(&self.device, "reproject")
        })
    }

    /// The `scene` kernel's pipeline.
    pub(crate) fn scene_kernel(&self) -> Result<&grid::GridKernel> {
        built(&self.kernels.scene, || {
            grid::GridKernel::new(&self.device, "scene")
        })
    }

    /// Opens the first suitable adapter, blocking until it is ready.
    pub fn new() -> Result<GpuContext> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<GpuContext> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions::default())
            .await
            .map_err(|e| Error::NoAdapter {
                reason: e.to_string(),
            })?;
        let info = adapter.get_info();
        if info.backend != wgpu::Backend::Vulkan {
            return Err(Error::NoAdapter {
                reason: format!(
                    "adapter `{}` is on {:?}, visphere needs Vulkan",
                    info.name, info.backend
                ),
            });
        }
        let unified_memory = matches!(
            info.device_type,
            wgpu::DeviceType::Cpu | wgpu::DeviceType::IntegratedGpu
        ) && adapter
            .features()
            .contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS);
        let optional = if unified_memory {
            wgpu::Features::MAPPABLE_PRIMARY_BUFFERS
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("visphere"),
                required_features: REQUIRED_FEATURES | optional,
                required_limits: adapter.limits(),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::NoAdapter {
                reason: format!("request_device: {e}"),
            })?;
        // wgpu's default handler panics on an error no scope caught; visphere logs it instead
        // (at error level, shown without -v), so a driver fault is reported, never an abort.
        device.on_uncaptured_error(std::sync::Arc::new(|error: wgpu::Error| {
            log::error!("GPU error outside a kernel's error scope: {error}");
        }));
        let kernels = Kernels::default();
        Ok(GpuContext {
            instance,
            adapter,
            device,
            queue,
            unified_memory,
            kernels,
        })
    }

    /// Whether the adapter runs on the CPU (lavapipe, llvmpipe): kernels then compete with the
    /// host for the same cores.
    #[must_use]
    pub fn is_software(&self) -> bool {
        self.adapter.get_info().device_type == wgpu::DeviceType::Cpu
    }

    /// "name (backend, device type, driver)" of the adapter.
    #[must_use]
    pub fn adapter_summary(&self) -> String {
        let info = self.adapter.get_info();
        format!(
            "{} ({:?}, {:?}, {} {})",
            info.name, info.backend, info.device_type, info.driver, info.driver_info
        )
    }

    /// Builds a compute pipeline for kernel `name`, with its label `visphere.<name>`, reporting
    /// shader or pipeline errors instead of panicking.
    pub(crate) fn build_pipeline(
        device: &wgpu::Device,
        name: &str,
    ) -> Result<wgpu::ComputePipeline> {
        Self::build_pipeline_with(device, name, None, &[])
    }

    /// As [`GpuContext::build_pipeline`], with an explicit layout and values for the kernel's
    /// pipeline-overridable constants.
    pub(crate) fn build_pipeline_with(
        device: &wgpu::Device,
        name: &str,
        layout: Option<&wgpu::PipelineLayout>,
        constants: &[(&str, f64)],
    ) -> Result<wgpu::ComputePipeline> {
        let kernel = shader::kernel(name)?;
        let source = shader::compose(kernel)?;
        let label = kernel.label;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout,
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: None,
        });
        match pollster::block_on(scope.pop()) {
            None => Ok(pipeline),
            Some(error) => Err(Error::Gpu {
                kernel: label,
                reason: error.to_string(),
            }),
        }
    }

    /// Waits for all submitted work, reporting a device loss as an error.
    pub(crate) fn wait(&self, kernel: &'static str) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Gpu {
                kernel,
                reason: e.to_string(),
            })
    }
}
