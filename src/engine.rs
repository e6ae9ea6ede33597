// SPDX-License-Identifier: MIT OR Apache-2.0
//! The engine: one method per job, each choosing where it runs by one rule, for every front end
//! (the CLI, the demo, the Python package). Front ends call only this; they never name
//! [`crate::gpu`], [`crate::cpu`] or [`crate::fast`].
//!
//! # Where a job runs
//!
//! There are three places: the GPU kernel ([`RanOn::Gpu`]), the CPU spec that the kernel is
//! tested against ([`RanOn::CpuSpec`], [`crate::cpu`]), and the production CPU path
//! ([`RanOn::CpuFast`], [`crate::fast`], within a stated tolerance of the spec). Every job
//! returns its result with the place it ran ([`Ran`]). The rule, applied in this order:
//!
//! 1. `--device cpu` ([`DeviceChoice::Cpu`]): the CPU; wgpu is never opened.
//! 2. No adapter: `Gpu` is an error ([`Error::NoAdapter`]); `Auto` runs on the CPU, with one
//!    notice when the engine opens.
//! 3. No GPU kernel for this input (a vector-map lens, for the kernels that evaluate the
//!    parametric model: bake, reprojection map, pose): the CPU, with a notice under `Gpu`.
//! 4. `Auto` only, where the CPU path is measured faster than this adapter, or exact where the
//!    kernel is f32: the lens's own maps ([`Engine::unproject`], [`Engine::project`]) run in f64
//!    on the CPU (exact to 1e-9 px; the kernel's f32 differs by about 1e-4 px);
//!    (`Engine::cpu_is_faster`): on a software adapter (lavapipe, llvmpipe) 8-bit nearest
//!    and bilinear sampling at one sample a pixel (remap, warp) and the map of such a batch;
//!    pose batches below [`GPU_POSE_MIN_QUADS`] quads, and every pose batch on a software
//!    adapter.
//!    A notice names what moves.
//! 5. Otherwise the GPU. A kernel that answers [`Error::DeviceLimit`] (the job is beyond this
//!    adapter's textures or buffers) is run again on the CPU, which has no such limits, with a
//!    notice. No other error moves a job: a shader fault or a device loss is reported as it is.
//!
//! On the CPU a job takes the fast path where [`crate::fast`] has one (8-bit remap at one sample
//! a pixel, 8-bit warp) and the spec otherwise.
//!
//! # Keep in sync
//!
//! A new kernel gets a method here with its routing written through `Engine::on_gpu_or_cpu`,
//! its measured CPU-faster cases in `Engine::cpu_is_faster`, and a row in the rule above.

use std::cell::RefCell;
use std::sync::Arc;

use glam::{DMat3, DVec2, DVec3};

use crate::error::{Error, Result};
use crate::fast::reproject::INTERPOLATION_TOLERANCE_PX;
use crate::gpu::GpuContext;
use crate::gpu::remap::GpuRemapper;
use crate::lens::{CalibratedLens, Lens, VectorMap};
use crate::picture::{FloatImage, PackedImage, PackedRef, Picture};
use crate::pose::batch::BatchResult;
use crate::pose::{MarkerSize, PoseMethod};
use crate::sampling::{Background, Filter};
use crate::scene::{SceneKind, SceneMarker};
use crate::view::{ReprojectionMap, View};

/// With `--device auto`, pose batches at least this large go to the GPU kernel; smaller ones
/// stay on the CPU, where f64 is as fast for them. On a software adapter no pose batch goes to
/// the GPU: there the kernels are slower than the CPU solver (10^6 quads, `benches/pose.rs`, the
/// README's run of 2026-12-15: closed form 0.76 s end to end on lavapipe against 0.35 s on one
/// core; refined 5.2 s against 1.7 s on both cores).
pub const GPU_POSE_MIN_QUADS: usize = 4096;

/// Where the computation runs, as the user asked for it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DeviceChoice {
    /// The GPU if one opens, else the CPU with a notice; the CPU where it is faster.
    #[default]
    Auto,
    /// The GPU, or an error where no adapter opens.
    Gpu,
    /// The CPU; wgpu is never touched.
    Cpu,
}

/// Where a job ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RanOn {
    /// A WGSL kernel on the adapter.
    Gpu,
    /// The CPU spec ([`crate::cpu`]).
    CpuSpec,
    /// The production CPU path ([`crate::fast`]).
    CpuFast,
}

impl RanOn {
    /// "gpu" or "cpu", for messages.
    #[must_use]
    pub fn device_name(self) -> &'static str {
        match self {
            RanOn::Gpu => "gpu",
            RanOn::CpuSpec | RanOn::CpuFast => "cpu",
        }
    }
}

impl std::fmt::Display for RanOn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RanOn::Gpu => "gpu",
            RanOn::CpuSpec => "cpu",
            RanOn::CpuFast => "cpu (fast path)",
        })
    }
}

/// A job's result and where it ran.
#[derive(Clone, Debug, PartialEq)]
pub struct Ran<T> {
    /// The result.
    pub value: T,
    /// Where it was computed.
    pub on: RanOn,
}

impl<T> Ran<T> {
    fn on(on: RanOn, value: T) -> Ran<T> {
        Ran { value, on }
    }

    /// The result changed by `f`, from the same place.
    pub fn map<U>(self, f: impl FnOnce(T) -> U) -> Ran<U> {
        Ran {
            value: f(self.value),
            on: self.on,
        }
    }
}

/// What the adapter is and the limits the kernels meet.
#[derive(Clone, Debug)]
pub struct AdapterReport {
    /// "name (backend, device type, driver)".
    pub summary: String,
    /// Whether it runs on the CPU (lavapipe, llvmpipe).
    pub software: bool,
    /// Largest texture side.
    pub max_texture_dimension_2d: u32,
    /// Largest storage-buffer binding, bytes.
    pub max_storage_buffer_binding_size: u64,
    /// Largest workgroup.
    pub max_compute_invocations_per_workgroup: u32,
}

/// Sampling options shared by every picture of a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemapOptions {
    /// Interpolation.
    pub filter: Filter,
    /// Colour of pixels with no source.
    pub background: Background,
    /// N x N samples a pixel (1: one).
    pub supersample: u32,
}

impl Default for RemapOptions {
    fn default() -> Self {
        RemapOptions {
            filter: Filter::Bilinear,
            background: Background::default(),
            supersample: 1,
        }
    }
}

/// Receives the engine's one-line notices (a fallback, a job moved to the CPU).
pub type NoticeSink = Arc<dyn Fn(&str) + Send + Sync>;

/// The jobs, on the device the rule in the module docs picks.
pub struct Engine {
    choice: DeviceChoice,
    gpu: Option<GpuContext>,
    /// Why `Auto` has no GPU, if it has none.
    fallback_reason: Option<String>,
    notices: NoticeSink,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("choice", &self.choice)
            .field("gpu", &self.gpu)
            .finish_non_exhaustive()
    }
}

/// The kind of sampling job, for [`Engine::cpu_is_faster`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Job {
    /// 8-bit pictures sampled through a map or a homography with these options.
    SampleRgba8 { filter: Filter, supersample: u32 },
    /// A pose batch of this many quads.
    Poses { quads: usize },
}

impl Engine {
    /// Opens the device for `choice`; notices go to the `log` crate (warn level).
    pub fn open(choice: DeviceChoice) -> Result<Engine> {
        Self::open_with_notices(choice, Arc::new(|notice| log::warn!("{notice}")))
    }

    /// Opens the device for `choice`; notices go to `notices` (the CLI prints them on stderr).
    pub fn open_with_notices(choice: DeviceChoice, notices: NoticeSink) -> Result<Engine> {
        let (gpu, fallback_reason) = match choice {
            DeviceChoice::Cpu => (None, None),
            DeviceChoice::Gpu => (Some(GpuContext::new()?), None),
            DeviceChoice::Auto => match GpuContext::new() {
                Ok(context) => (Some(context), None),
                Err(error) => {
                    notices(&format!("{error}; using the CPU path"));
                    (None, Some(error.to_string()))
                }
            },
        };
        if let Some(gpu) = &gpu {
            log::info!("adapter: {}", gpu.adapter_summary());
        }
        Ok(Engine {
            choice,
            gpu,
            fallback_reason,
            notices,
        })
    }

    /// The choice this engine was opened with.
    #[must_use]
    pub fn choice(&self) -> DeviceChoice {
        self.choice
    }

    /// The adapter in use, or `None` on the CPU.
    #[must_use]
    pub fn adapter(&self) -> Option<AdapterReport> {
        let gpu = self.gpu.as_ref()?;
        let limits = gpu.device.limits();
        Some(AdapterReport {
            summary: gpu.adapter_summary(),
            software: gpu.is_software(),
            max_texture_dimension_2d: limits.max_texture_dimension_2d,
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
        })
    }

    /// Why `Auto` found no adapter, where it found none.
    #[must_use]
    pub fn fallback_reason(&self) -> Option<&str> {
        self.fallback_reason.as_deref()
    }

    /// The GPU context, for benchmarks and tests that time or compare a kernel by itself.
    #[must_use]
    pub fn gpu_context(&self) -> Option<&GpuContext> {
        self.gpu.as_ref()
    }

    fn notice(&self, text: &str) {
        (self.notices)(text);
    }

    /// Rule 4 of the module docs: whether `Auto` should run `job` on the CPU although an
    /// adapter is open (measured in `benches/reproject_vs_opencv.py`,
    /// `benches/rectify_vs_opencv.py` and `benches/pose.rs`).
    fn cpu_is_faster(&self, job: Job) -> bool {
        let Some(gpu) = &self.gpu else { return true };
        if self.choice != DeviceChoice::Auto {
            return false;
        }
        match job {
            Job::SampleRgba8 {
                filter,
                supersample,
            } => {
                gpu.is_software()
                    && matches!(filter, Filter::Nearest | Filter::Bilinear)
                    && supersample <= 1
            }
            Job::Poses { quads } => quads < GPU_POSE_MIN_QUADS || gpu.is_software(),
        }
    }

    /// The GPU for a job with a kernel for this input (rules 1-3 of the module docs): `None`
    /// means the CPU. `kernel_takes_input` is false where the input has no kernel (`why` says
    /// what), which `Gpu` reports as a notice.
    fn gpu_for(&self, job: &str, kernel_takes_input: bool, why: &str) -> Option<&GpuContext> {
        let gpu = self.gpu.as_ref()?;
        if !kernel_takes_input {
            if self.choice == DeviceChoice::Gpu {
                self.notice(&format!(
                    "{job} has no GPU kernel for {why}; on the CPU path"
                ));
            }
            return None;
        }
        Some(gpu)
    }

    /// Rule 5: `gpu`'s result, or on [`Error::DeviceLimit`] the CPU's, with a notice. Every other
    /// error is returned as it is.
    fn on_gpu_or_cpu<T>(
        &self,
        gpu: Result<T>,
        cpu: impl FnOnce() -> Ran<T>,
        what: &str,
    ) -> Result<Ran<T>> {
        fall_back_on_device_limit(gpu, cpu, |reason| {
            self.notice(&format!("{reason}; {what} on the CPU path"));
        })
    }

    /// The perspective vector map of `lens`.
    pub fn bake(&self, lens: &Lens) -> Result<Ran<VectorMap>> {
        ensure_memory(lens.width(), lens.height(), 16, "vector map")?;
        let cpu = || crate::cpu::bake::bake(lens).map(|map| Ran::on(RanOn::CpuSpec, map));
        match (
            parametric_form(lens),
            self.gpu_for("bake", is_parametric(lens), "a vector-map lens"),
        ) {
            (Some(parametric), Some(gpu)) => match crate::gpu::bake::bake(gpu, parametric) {
                Ok(map) => Ok(Ran::on(RanOn::Gpu, map)),
                Err(Error::DeviceLimit { reason, .. }) => {
                    self.notice(&format!("{reason}; the map is baked on the CPU path"));
                    cpu()
                }
                Err(error) => Err(error),
            },
            _ => cpu(),
        }
    }

    /// For every pixel of `view`, the pixel of a picture taken through `lens` that its ray
    /// lands on (the lens-to-view map).
    pub fn reprojection_map(&self, lens: &Lens, view: &View) -> Result<Ran<ReprojectionMap>> {
        self.reprojection_map_on(lens, view, false, INTERPOLATION_TOLERANCE_PX)
    }

    /// The map, on the CPU path when `prefer_cpu`, its cells interpolated there within
    /// `tolerance_px` ([`crate::fast::reproject`]; the GPU computes every pixel).
    fn reprojection_map_on(
        &self,
        lens: &Lens,
        view: &View,
        prefer_cpu: bool,
        tolerance_px: f64,
    ) -> Result<Ran<ReprojectionMap>> {
        ensure_memory(view.width(), view.height(), 8, "reprojection map")?;
        let cpu = || {
            Ran::on(
                RanOn::CpuFast,
                crate::fast::reproject::reproject_map_within(lens, view, tolerance_px),
            )
        };
        // Every lens has the kernel here: parametric models and vector maps alike.
        let Some(gpu) = self
            .gpu_for("the reprojection map", true, "")
            .filter(|_| !prefer_cpu)
        else {
            return Ok(cpu());
        };
        let on_gpu = match lens {
            Lens::VectorMap(map_lens) => {
                crate::gpu::reproject::reproject_map_of_vector_map(gpu, map_lens, view)
            }
            Lens::Universal(universal) => {
                crate::gpu::reproject::reproject_map(gpu, CalibratedLens::from(universal), view)
            }
            Lens::Calibrated(calibrated) => {
                crate::gpu::reproject::reproject_map(gpu, *calibrated, view)
            }
        };
        self.on_gpu_or_cpu(on_gpu, cpu, "the map is computed")
    }

    /// A remapper for pictures taken through `lens`, into `view`: the map computed once, where
    /// the batch's pictures will be sampled (rule 4: on the CPU beside a software adapter for
    /// 8-bit nearest and bilinear), then [`Remapper::remap`] for each picture.
    pub fn remapper(
        &self,
        lens: &Lens,
        view: &View,
        options: RemapOptions,
    ) -> Result<Remapper<'_>> {
        let rgba8_on_cpu =
            self.rgba8_sampling_on_cpu(options, "the map and 8-bit pictures are computed");
        let map = self.reprojection_map_on(lens, view, rgba8_on_cpu, INTERPOLATION_TOLERANCE_PX)?;
        Ok(self.remapper_for_map(map, options, rgba8_on_cpu))
    }

    /// Remappers for pictures taken through `lens`, into each of `views` (as
    /// [`Engine::remapper`] for each, the routing decided and noticed once).
    pub fn remappers(
        &self,
        lens: &Lens,
        views: &[View],
        options: RemapOptions,
    ) -> Result<Vec<Remapper<'_>>> {
        self.remappers_within(lens, views, options, INTERPOLATION_TOLERANCE_PX)
    }

    /// [`Engine::remappers`] with maps made on the CPU path within `tolerance_px` source pixels
    /// of the spec ([`crate::fast::reproject::reproject_map_within`]), for views whose use needs
    /// less than 1/512 pixel: marker detection's, whose corners are refined in the picture.
    pub fn remappers_within(
        &self,
        lens: &Lens,
        views: &[View],
        options: RemapOptions,
        tolerance_px: f64,
    ) -> Result<Vec<Remapper<'_>>> {
        let rgba8_on_cpu =
            self.rgba8_sampling_on_cpu(options, "the maps and 8-bit pictures are computed");
        views
            .iter()
            .map(|view| {
                let map = self.reprojection_map_on(lens, view, rgba8_on_cpu, tolerance_px)?;
                Ok(self.remapper_for_map(map, options, rgba8_on_cpu))
            })
            .collect()
    }

    /// A remapper for a map made elsewhere (read from a file, or by [`Engine::reprojection_map`]).
    #[must_use]
    pub fn remapper_with_map(&self, map: ReprojectionMap, options: RemapOptions) -> Remapper<'_> {
        let rgba8_on_cpu = self.rgba8_sampling_on_cpu(options, "8-bit pictures are sampled");
        self.remapper_for_map(Ran::on(RanOn::CpuSpec, map), options, rgba8_on_cpu)
    }

    /// Whether 8-bit pictures sampled with `options` go to the CPU although an adapter is open
    /// (rule 4), with the notice naming `what` moves.
    fn rgba8_sampling_on_cpu(&self, options: RemapOptions, what: &str) -> bool {
        let moved = self.gpu.is_some()
            && self.cpu_is_faster(Job::SampleRgba8 {
                filter: options.filter,
                supersample: options.supersample,
            });
        if moved {
            self.notice(&format!(
                "the adapter is a software one; {what} on the CPU path, which is faster there \
                 (`--device gpu` to use the adapter; `device=\"gpu\"` in Python)"
            ));
        }
        moved
    }

    fn remapper_for_map(
        &self,
        map: Ran<ReprojectionMap>,
        options: RemapOptions,
        rgba8_on_cpu: bool,
    ) -> Remapper<'_> {
        Remapper {
            engine: self,
            map_on: map.on,
            map: map.value,
            options,
            rgba8_on_cpu,
            gpu: RefCell::new(GpuRemapperState::NotMade),
        }
    }

    /// `source` warped into a `width` x `height` picture; `homography` maps output pixels to
    /// source pixels.
    pub fn warp<'s>(
        &self,
        source: impl Into<PackedRef<'s>>,
        homography: &DMat3,
        (width, height): (u32, u32),
        filter: Filter,
        background: Background,
    ) -> Result<Ran<PackedImage>> {
        let source = source.into();
        ensure_memory(width, height, 4, "warped picture")?;
        let cpu = || {
            Ran::on(
                RanOn::CpuFast,
                crate::fast::warp::warp(source, homography, width, height, filter, background),
            )
        };
        let options = RemapOptions {
            filter,
            background,
            supersample: 1,
        };
        let gpu = self
            .gpu
            .as_ref()
            .filter(|_| !self.rgba8_sampling_on_cpu(options, "warping"));
        match gpu {
            Some(gpu) => self.on_gpu_or_cpu(
                crate::gpu::warp::warp(gpu, source, homography, width, height, filter, background),
                cpu,
                "warping",
            ),
            None => Ok(cpu()),
        }
    }

    /// The poses of a batch of quads (corners A, B, C, D in pixels) through `lens`, in input
    /// order, one result per quad.
    pub fn solve_poses(
        &self,
        lens: &Lens,
        quads: &[[DVec2; 4]],
        size: MarkerSize,
        method: PoseMethod,
    ) -> Result<Ran<Vec<BatchResult>>> {
        let cpu = || {
            Ran::on(
                RanOn::CpuSpec,
                crate::cpu::pose::pose(lens, quads, size, method),
            )
        };
        ensure_items_memory::<BatchResult>(quads.len(), "poses")?;
        let job = Job::Poses { quads: quads.len() };
        let gpu = self
            .gpu_for("pose", is_parametric(lens), "a vector-map lens")
            .filter(|_| !self.cpu_is_faster(job));
        match (parametric_form(lens), gpu) {
            (Some(parametric), Some(gpu)) => self.on_gpu_or_cpu(
                crate::gpu::pose::pose(gpu, parametric, quads, size, method),
                cpu,
                "poses are solved",
            ),
            _ => Ok(cpu()),
        }
    }

    /// The unit direction of every pixel through `lens`, `None` outside its domain.
    pub fn unproject(&self, lens: &Lens, pixels: &[DVec2]) -> Result<Ran<Vec<Option<DVec3>>>> {
        ensure_items_memory::<Option<DVec3>>(pixels.len(), "rays")?;
        self.lens_map_job(
            lens,
            "pixels are unprojected",
            |gpu, parametric| crate::gpu::lens_map::unproject(gpu, parametric, pixels),
            || crate::cpu::lens_map::unproject(lens, pixels),
        )
    }

    /// The pixel of every direction through `lens`, `None` outside its domain.
    pub fn project(&self, lens: &Lens, directions: &[DVec3]) -> Result<Ran<Vec<Option<DVec2>>>> {
        ensure_items_memory::<Option<DVec2>>(directions.len(), "pixels")?;
        self.lens_map_job(
            lens,
            "directions are projected",
            |gpu, parametric| crate::gpu::lens_map::project(gpu, parametric, directions),
            || crate::cpu::lens_map::project(lens, directions),
        )
    }

    /// A lens-map job: the kernel under `--device gpu` for a parametric lens, else the f64 CPU
    /// model (rule 4).
    fn lens_map_job<T>(
        &self,
        lens: &Lens,
        what: &str,
        on_gpu: impl FnOnce(&GpuContext, &CalibratedLens) -> Result<T>,
        on_cpu: impl FnOnce() -> T,
    ) -> Result<Ran<T>> {
        let cpu = || Ran::on(RanOn::CpuSpec, on_cpu());
        let gpu = self
            .gpu_for("the lens map", is_parametric(lens), "a vector-map lens")
            .filter(|_| self.choice == DeviceChoice::Gpu);
        match (parametric_form(lens), gpu) {
            (Some(parametric), Some(gpu)) => {
                self.on_gpu_or_cpu(on_gpu(gpu, &parametric), cpu, what)
            }
            _ => Ok(cpu()),
        }
    }

    /// A test scene ([`crate::cpu::scene`]) through `view` from `camera` (room frame, metres),
    /// `supersample` x `supersample` rays a pixel.
    pub fn render_scene(
        &self,
        view: &View,
        kind: SceneKind,
        camera: DVec3,
        supersample: u32,
    ) -> Result<Ran<PackedImage>> {
        self.render_scene_with(view, kind, &[], camera, supersample)
    }

    /// As [`Engine::render_scene`], with `placed` markers in the room too.
    pub fn render_scene_with(
        &self,
        view: &View,
        kind: SceneKind,
        placed: &[SceneMarker],
        camera: DVec3,
        supersample: u32,
    ) -> Result<Ran<PackedImage>> {
        crate::scene::check_camera(kind, camera)?;
        ensure_memory(view.width(), view.height(), 4, "rendered picture")?;
        let cpu = || {
            Ran::on(
                RanOn::CpuSpec,
                crate::cpu::scene::render(view, kind, placed, camera, supersample),
            )
        };
        match &self.gpu {
            Some(gpu) => self.on_gpu_or_cpu(
                crate::gpu::scene::render(gpu, view, kind, placed, camera, supersample),
                cpu,
                "the scene is rendered",
            ),
            None => Ok(cpu()),
        }
    }

    /// An equirectangular environment picture seen through `view`, sampled with the shared
    /// filters at its own depth. The map is computed on the CPU (the reprojection kernel takes a
    /// universal input lens, rule 3); the sampling follows the remap's rule.
    pub fn render_environment(
        &self,
        environment: &Picture,
        view: &View,
        options: RemapOptions,
    ) -> Result<Ran<Picture>> {
        ensure_memory(view.width(), view.height(), 8, "reprojection map")?;
        let map = crate::cpu::reproject::environment_map(view, environment.size());
        self.remapper_with_map(map, options).remap(environment)
    }
}

/// [`Error::OutOfMemory`] unless a job's result of `bytes_per_pixel` for each of `width` x
/// `height` pixels can be allocated (see [`crate::memory`]: checked here, where every job is
/// routed, so that neither path aborts on it).
fn ensure_memory(width: u32, height: u32, bytes_per_pixel: u64, what: &str) -> Result<()> {
    let pixels = u64::from(width) * u64::from(height);
    crate::memory::ensure_available(crate::memory::bytes_of(pixels, bytes_per_pixel), || {
        format!("the {width}x{height} {what}")
    })
}

/// [`Error::OutOfMemory`] unless a job's `count` results of type `T` (`what`, in the message)
/// can be allocated: a batch of points or quads is sized by its caller (the Python package
/// takes arrays of any length), so neither path aborts on it.
fn ensure_items_memory<T>(count: usize, what: &str) -> Result<()> {
    let bytes = crate::memory::bytes_of(count as u64, size_of::<T>() as u64);
    crate::memory::ensure_available(bytes, || format!("a result buffer of {count} {what}"))
}

/// Whether `lens` is a parametric model the kernels evaluate (every model but a vector map).
fn is_parametric(lens: &Lens) -> bool {
    parametric_form(lens).is_some()
}

/// The lens in the one form the kernels take (`LensGpu`'s source), `None` for a vector map.
fn parametric_form(lens: &Lens) -> Option<CalibratedLens> {
    match lens {
        Lens::Universal(universal) => Some(CalibratedLens::from(universal)),
        Lens::Calibrated(calibrated) => Some(*calibrated),
        Lens::VectorMap(_) => None,
    }
}

/// `gpu`, or on [`Error::DeviceLimit`] `cpu()` after telling `notice` the reason; any other error
/// as it is. The engine's one fallback.
fn fall_back_on_device_limit<T>(
    gpu: Result<T>,
    cpu: impl FnOnce() -> Ran<T>,
    notice: impl FnOnce(&str),
) -> Result<Ran<T>> {
    match gpu {
        Ok(value) => Ok(Ran::on(RanOn::Gpu, value)),
        Err(Error::DeviceLimit { kernel, reason }) => {
            notice(&format!("{kernel}: {reason}"));
            Ok(cpu())
        }
        Err(error) => Err(error),
    }
}

/// The GPU side of a remapper: made at the first picture that needs it.
enum GpuRemapperState<'e> {
    NotMade,
    Made(GpuRemapper<'e>),
    /// Beyond the adapter's limits: every picture on the CPU.
    OnCpu,
}

/// Pictures of one source size sampled through one map: the map uploaded once to the GPU, or
/// the CPU path, per picture as the rule picks (see [`Engine::remapper`]).
pub struct Remapper<'e> {
    engine: &'e Engine,
    map: ReprojectionMap,
    map_on: RanOn,
    options: RemapOptions,
    rgba8_on_cpu: bool,
    gpu: RefCell<GpuRemapperState<'e>>,
}

impl Remapper<'_> {
    /// The map the pictures are sampled through.
    #[must_use]
    pub fn map(&self) -> &ReprojectionMap {
        &self.map
    }

    /// Where the map was computed.
    #[must_use]
    pub fn map_ran_on(&self) -> RanOn {
        self.map_on
    }

    /// `picture` (of the map's source size) sampled through the map, at its own depth.
    pub fn remap(&self, picture: &Picture) -> Result<Ran<Picture>> {
        self.remap_reusing(picture, Vec::new())
    }

    /// [`Remapper::remap`], an 8-bit result on the CPU path written into `buffer`'s memory
    /// where it holds enough (a batch hands back an output it has written; the GPU path and
    /// other depths drop it).
    pub fn remap_reusing(&self, picture: &Picture, buffer: Vec<u32>) -> Result<Ran<Picture>> {
        if let Picture::Rgba8(packed) = picture {
            return Ok(self.remap_rgba8_into(packed, buffer)?.map(Picture::Rgba8));
        }
        self.check_size(picture.size())?;
        ensure_memory(self.map.width, self.map.height, 16, "remapped picture")?;
        let float = match picture {
            Picture::Rgba16(f) | Picture::Float(f) => f,
            Picture::Rgba8(_) => {
                return Err(Error::Internal("8-bit picture on the float path".into()));
            }
        };
        let filter = self.options.filter;
        let on_gpu = self.on_gpu(|remapper| {
            remapper
                .remap_float(float, filter)
                .map(|image| same_depth(picture, image))
        })?;
        Ok(on_gpu.unwrap_or_else(|| self.on_cpu(picture)))
    }

    /// An 8-bit picture (of the map's source size, borrowed: a [`PackedImage`] or pixels from
    /// elsewhere) sampled through the map: [`Remapper::remap`] without a copy of the source.
    pub fn remap_rgba8<'s>(&self, source: impl Into<PackedRef<'s>>) -> Result<Ran<PackedImage>> {
        self.remap_rgba8_into(source, Vec::new())
    }

    /// [`Remapper::remap_rgba8`] into `buffer`'s memory on the CPU path, where it holds enough.
    pub fn remap_rgba8_into<'s>(
        &self,
        source: impl Into<PackedRef<'s>>,
        buffer: Vec<u32>,
    ) -> Result<Ran<PackedImage>> {
        let source = source.into();
        self.check_size((source.width, source.height))?;
        ensure_memory(self.map.width, self.map.height, 4, "remapped picture")?;
        let filter = self.options.filter;
        if !self.rgba8_on_cpu
            && let Some(done) = self.on_gpu(|remapper| remapper.remap(source, filter))?
        {
            return Ok(done);
        }
        let RemapOptions {
            filter,
            background,
            supersample,
        } = self.options;
        Ok(if supersample <= 1 {
            Ran::on(
                RanOn::CpuFast,
                crate::fast::remap::remap_into(source, &self.map, filter, background, buffer),
            )
        } else {
            Ran::on(
                RanOn::CpuSpec,
                crate::cpu::remap::remap_supersampled(
                    &source.to_owned_image(),
                    &self.map,
                    filter,
                    background,
                    supersample,
                ),
            )
        })
    }

    /// An error unless a picture of `(width, height)` is of the map's source size.
    fn check_size(&self, (width, height): (u32, u32)) -> Result<()> {
        let map = &self.map;
        if (width, height) != (map.source_width, map.source_height) {
            return Err(Error::picture_size(
                (width, height),
                (map.source_width, map.source_height),
            ));
        }
        Ok(())
    }

    /// The GPU's result, or `None` where this picture goes to the CPU (no adapter, or beyond its
    /// limits, with a notice).
    fn on_gpu<T>(
        &self,
        sample: impl FnOnce(&GpuRemapper<'_>) -> Result<T>,
    ) -> Result<Option<Ran<T>>> {
        let Some(context) = &self.engine.gpu else {
            return Ok(None);
        };
        let mut state = self.gpu.borrow_mut();
        if matches!(*state, GpuRemapperState::NotMade) {
            *state = match GpuRemapper::new(context, &self.map, self.options.background) {
                Ok(remapper) => {
                    GpuRemapperState::Made(remapper.with_supersample(self.options.supersample))
                }
                Err(Error::DeviceLimit { kernel, reason }) => {
                    self.engine
                        .notice(&format!("{kernel}: {reason}; sampling on the CPU path"));
                    GpuRemapperState::OnCpu
                }
                Err(error) => return Err(error),
            };
        }
        let GpuRemapperState::Made(remapper) = &*state else {
            return Ok(None);
        };
        match sample(remapper) {
            Ok(done) => Ok(Some(Ran::on(RanOn::Gpu, done))),
            // Pictures beyond the GPU's texture or buffer limits take the CPU path, which has
            // no such limit.
            Err(Error::DeviceLimit { kernel, reason }) => {
                log::info!("{kernel}: {reason}; this picture on the CPU path");
                Ok(None)
            }
            Err(error) => Err(error),
        }
    }

    /// A 16-bit or float picture on the CPU spec (8-bit ones take [`Remapper::remap_rgba8`]).
    fn on_cpu(&self, picture: &Picture) -> Ran<Picture> {
        let RemapOptions {
            filter,
            background,
            supersample,
        } = self.options;
        match picture {
            Picture::Rgba8(p) => Ran::on(
                RanOn::CpuSpec,
                Picture::Rgba8(crate::cpu::remap::remap_supersampled(
                    p,
                    &self.map,
                    filter,
                    background,
                    supersample,
                )),
            ),
            Picture::Rgba16(f) | Picture::Float(f) => Ran::on(
                RanOn::CpuSpec,
                same_depth(
                    picture,
                    crate::cpu::remap::remap_float_supersampled(
                        f,
                        &self.map,
                        filter,
                        background,
                        supersample,
                    ),
                ),
            ),
        }
    }
}

/// `image` at the depth of `like`.
fn same_depth(like: &Picture, image: FloatImage) -> Picture {
    match like {
        Picture::Float(_) => Picture::Float(image),
        _ => Picture::Rgba16(image),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_device_limit_moves_a_job_to_the_cpu() {
        let cpu = || Ran::on(RanOn::CpuSpec, 2);
        let mut notices = Vec::new();
        let limit: Result<i32> = Err(Error::DeviceLimit {
            kernel: "visphere.remap",
            reason: "too big".into(),
        });
        let moved = fall_back_on_device_limit(limit, cpu, |n| notices.push(n.to_string()));
        assert_eq!(moved.unwrap(), Ran::on(RanOn::CpuSpec, 2));
        assert_eq!(notices, ["visphere.remap: too big"]);

        // A broken shader import is a fault to report, not a reason to compute elsewhere.
        let broken = crate::gpu::shader::ShaderFile {
            name: "broken",
            path: "shaders/broken.wgsl",
            label: "visphere.broken",
            source: "#import no_such_module\n@compute @workgroup_size(1) fn main() {}\n",
        };
        let shader_error = crate::gpu::shader::compose(&broken).unwrap_err();
        assert!(matches!(shader_error, Error::Shader(_)), "{shader_error}");
        for error in [
            shader_error,
            Error::Internal("invariant".into()),
            Error::Gpu {
                kernel: "visphere.remap",
                reason: "device lost".into(),
            },
        ] {
            let text = error.to_string();
            let mut notices = Vec::new();
            let result = fall_back_on_device_limit(Err::<i32, _>(error), cpu, |n| {
                notices.push(n.to_string());
            });
            assert_eq!(result.unwrap_err().to_string(), text);
            assert!(notices.is_empty(), "{text}");
        }
    }

    #[test]
    fn the_cpu_engine_runs_every_job_on_the_cpu() {
        use crate::lens::{FovAxis, UniversalLens};
        let engine = Engine::open(DeviceChoice::Cpu).unwrap();
        assert!(engine.adapter().is_none());
        let lens = Lens::Universal(
            UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 64, 48).unwrap(),
        );
        assert_eq!(engine.bake(&lens).unwrap().on, RanOn::CpuSpec);
        let view = View {
            projection: crate::view::Projection::Universal(
                UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 32, 24).unwrap(),
            ),
            rotation: DMat3::IDENTITY,
        };
        let remapper = engine
            .remapper(&lens, &view, RemapOptions::default())
            .unwrap();
        assert_eq!(remapper.map_ran_on(), RanOn::CpuFast);
        let picture = Picture::Rgba8(PackedImage {
            width: 64,
            height: 48,
            pixels: vec![0xff00_00ff; 64 * 48],
        });
        assert_eq!(remapper.remap(&picture).unwrap().on, RanOn::CpuFast);
        let wrong = Picture::Rgba8(PackedImage {
            width: 8,
            height: 8,
            pixels: vec![0; 64],
        });
        assert!(matches!(
            remapper.remap(&wrong),
            Err(Error::PictureSize {
                picture: (8, 8),
                lens: (64, 48),
                ..
            })
        ));
    }
}
