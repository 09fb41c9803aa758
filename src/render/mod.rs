//! Rendering: the settings and results shared by the GPU path ([`gpu`]) and the CPU
//! reference ([`cpu`]). Both consume a [`FlatScene`] plus one [`PushConstants`] block
//! built here, so they see exactly the same inputs.
pub mod aov;
pub mod control;
pub mod cpu;
pub mod gpu;
pub mod probe;
pub mod specialize;
pub mod view_rays;
pub mod workarounds;

use serde::Serialize;

use crate::gpu_types::PushConstants;
use crate::scene::flatten::FlatScene;
use crate::scene::SceneError;

/// Largest image side accepted (larger images are rendered in tiles regardless).
pub const MAX_DIMENSION: u32 = 16384;
pub const MAX_SPP: u32 = 65536;
/// Area-light samples per shading point: beyond this, more pixel samples serve better.
pub const MAX_LIGHT_SAMPLES: u32 = 1024;
pub const MAX_DEPTH: u32 = 1024;
/// Cap on the shader's path-stack entries (each ~40 bytes of per-invocation memory).
/// Depth-first order keeps at most `max_depth` pending refractions, so up to depth 64
/// nothing can ever be dropped; beyond it only a chain of 64 pending glass splits could
/// overflow, and the `dropped` counter reports it.
pub const MAX_STACK: u32 = 64;

/// How light transport is estimated (docs/path-tracing.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Whitted's recursive ray tracing: direct light at every hit, mirror and glass
    /// rays through the path stack, no indirect diffuse light.
    #[default]
    Whitted,
    /// Unidirectional path tracing: next-event estimation and BSDF sampling combined by
    /// multiple importance sampling, Russian roulette; global illumination.
    Path,
}

impl Integrator {
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Whitted => "whitted",
            Integrator::Path => "path",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// Reflection/refraction bounces after the camera ray (0 = direct light only).
    pub max_depth: u32,
    /// Children whose throughput (max channel) is below this are not traced.
    pub min_throughput: f32,
    /// Seed of the sample-position hash: same seed, same image.
    pub seed: u32,
    /// Samples of lights with area per shading point (and per pixel sample); point and
    /// directional lights are exact and need none.
    pub light_samples: u32,
    /// Whitted (the default) or path tracing.
    pub integrator: Integrator,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            spp: 4,
            max_depth: 5,
            min_throughput: 1e-3,
            seed: 0,
            light_samples: 4,
            integrator: Integrator::Whitted,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    #[error("image size {0}x{1} is invalid: width and height must be in 1..={MAX_DIMENSION}")]
    Resolution(u32, u32),
    #[error("spp {0} is invalid: samples per pixel must be in 1..={MAX_SPP}")]
    Spp(u32),
    #[error("max depth {0} is invalid: must be at most {MAX_DEPTH}")]
    Depth(u32),
    #[error("min throughput {0} is invalid: must be finite and in [0, 1]")]
    Throughput(f32),
    #[error("light samples {0} is invalid: must be in 1..={MAX_LIGHT_SAMPLES}")]
    LightSamples(u32),
}

impl RenderSettings {
    pub fn validate(&self) -> Result<(), SettingsError> {
        let dim_ok = |d: u32| (1..=MAX_DIMENSION).contains(&d);
        if !dim_ok(self.width) || !dim_ok(self.height) {
            return Err(SettingsError::Resolution(self.width, self.height));
        }
        if !(1..=MAX_SPP).contains(&self.spp) {
            return Err(SettingsError::Spp(self.spp));
        }
        if self.max_depth > MAX_DEPTH {
            return Err(SettingsError::Depth(self.max_depth));
        }
        if !(0.0..=1.0).contains(&self.min_throughput) {
            return Err(SettingsError::Throughput(self.min_throughput));
        }
        if !(1..=MAX_LIGHT_SAMPLES).contains(&self.light_samples) {
            return Err(SettingsError::LightSamples(self.light_samples));
        }
        Ok(())
    }
}

/// Builds the per-frame constants both renderers read (the tile fields are filled in
/// per dispatch by the GPU path; the CPU path renders the whole frame at once).
pub fn frame_constants(
    scene: &FlatScene,
    s: &RenderSettings,
) -> Result<PushConstants, RenderError> {
    s.validate()?;
    let b = scene.camera.basis(s.width, s.height)?;
    Ok(PushConstants {
        eye: b.eye.to_array(),
        width: s.width,
        u_scaled: (b.u * b.tan_half_fovx).to_array(),
        height: s.height,
        v_scaled: (b.v * b.tan_half_fovy).to_array(),
        spp: s.spp,
        w: b.w.to_array(),
        max_depth: s.max_depth,
        background: scene.background,
        min_throughput: s.min_throughput,
        tile: [0, 0, s.width, s.height],
        num_planes: scene.planes.len() as u32,
        light_samples: s.light_samples,
        num_prims: scene.prims.len() as u32,
        seed: s.seed,
        tile_index: 0,
        sample_offset: 0,
        sample_count: s.spp,
        num_point_lights: scene.num_point_lights,
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Interrupted(#[from] control::Interrupted),
    #[error(
        "a {width}x{height} image needs about {:.1} GB of host memory ({what}); only {:.1} GB are available",
        *need as f64 / 1e9,
        *available as f64 / 1e9
    )]
    HostMemory {
        width: u32,
        height: u32,
        what: &'static str,
        need: u64,
        available: u64,
    },
}

/// Bytes of host memory the system can still hand out (Linux: `MemAvailable` of
/// /proc/meminfo), or `None` where that is not known.
pub fn host_memory_available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Fails before allocation when an image of `s`'s size at `bytes_per_pixel` would not
/// fit in the host memory available (a render of the largest size holds gigabytes).
pub fn check_host_memory(
    s: &RenderSettings,
    bytes_per_pixel: u64,
    what: &'static str,
) -> Result<(), RenderError> {
    let need = s.width as u64 * s.height as u64 * bytes_per_pixel;
    match host_memory_available() {
        Some(available) if need > available => Err(RenderError::HostMemory {
            width: s.width,
            height: s.height,
            what,
            need,
            available,
        }),
        _ => Ok(()),
    }
}

/// Host bytes per pixel the CPU reference holds at its peak: the rows it renders and
/// the image they are gathered into (`f64`: of doubles).
pub fn cpu_bytes_per_pixel(f64: bool) -> u64 {
    if f64 {
        48
    } else {
        24
    }
}

/// Host bytes per pixel the GPU path holds: the linear f32 image.
pub const GPU_BYTES_PER_PIXEL: u64 = 12;

/// Rays traced, by kind. Counted by the renderers, not estimated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RayCounts {
    pub primary: u64,
    pub shadow: u64,
    pub secondary: u64,
    /// Refraction children lost to a full path stack (0 unless max depth > 64).
    pub dropped: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.primary + self.shadow + self.secondary
    }
}

/// Where a GPU time came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimingSource {
    /// Vulkan timestamp queries around each dispatch.
    Timestamps,
    /// The device lacks compute timestamps: host time around submit+wait.
    HostFallback,
    /// The CPU reference: wall time of the render loop.
    Cpu,
}

#[derive(Clone, Debug, Serialize)]
pub struct RenderStats {
    pub device: String,
    /// Milliseconds of GPU execution (summed over tiles), or the CPU render time.
    pub gpu_ms: f64,
    pub timing: TimingSource,
    pub tiles: u32,
    /// GPU path: samples per pixel per dispatch in the end (see `render::gpu`).
    pub samples_per_pass: u32,
    /// GPU path: tiles rendered again because the driver cut the shader's loops short.
    pub retries: u32,
    pub rays: RayCounts,
}

/// A rendered image: linear RGB, row-major, top row first.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
}

/// Renders with the CPU reference (f32, the shader's arithmetic).
pub fn render_cpu(
    scene: &FlatScene,
    s: &RenderSettings,
) -> Result<(Image, RenderStats), RenderError> {
    render_cpu_with(scene, s, &control::Cancel::new(), false)
}

/// As [`render_cpu`], stopped by `cancel` (then `Err(RenderError::Interrupted)`), with
/// progress on stderr for long renders when `progress` is set.
pub fn render_cpu_with(
    scene: &FlatScene,
    s: &RenderSettings,
    cancel: &control::Cancel,
    progress: bool,
) -> Result<(Image, RenderStats), RenderError> {
    let pc = frame_constants(scene, s)?;
    check_host_memory(s, cpu_bytes_per_pixel(false), "the CPU reference's image")?;
    let p = control::Progress::new(progress, "rendering", samples(s));
    let start = std::time::Instant::now();
    let (pixels, c) = cpu::render_controlled(scene, &pc, s.integrator, cancel, &p)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let image = Image {
        width: s.width,
        height: s.height,
        pixels,
    };
    Ok((image, cpu_stats("CPU reference", s, ms, c)))
}

/// Renders with the CPU reference in f64: the ground truth of the f32 paths (the same
/// scene buffers, BVH and random numbers). Pixels stay f64.
pub fn render_cpu_f64(
    scene: &FlatScene,
    s: &RenderSettings,
) -> Result<(Vec<[f64; 3]>, RenderStats), RenderError> {
    render_cpu_f64_with(scene, s, &control::Cancel::new(), false)
}

/// The CPU reference's image of `scene`, in f32 or (`f64`) in f64 rounded to f32 at the
/// end, with the AOVs `aovs` asks for. The AOVs are always the f32 reference's: what
/// the GPU computes, so a `--f64` image and its AOVs describe the same hits as the
/// GPU's would.
pub fn render_cpu_image(
    scene: &FlatScene,
    s: &RenderSettings,
    f64: bool,
    aovs: Option<&aov::AovRequest>,
    cancel: &control::Cancel,
    progress: bool,
) -> Result<(Image, Option<aov::Aovs>, RenderStats), RenderError> {
    let (img, st) = if f64 {
        let (pixels, st) = render_cpu_f64_with(scene, s, cancel, progress)?;
        let img = Image {
            width: s.width,
            height: s.height,
            pixels: pixels.iter().map(|p| p.map(|c| c as f32)).collect(),
        };
        (img, st)
    } else {
        render_cpu_with(scene, s, cancel, progress)?
    };
    let aovs = aovs
        .map(|req| aov::render_cpu(scene, s, req, cancel))
        .transpose()?;
    Ok((img, aovs, st))
}

/// As [`render_cpu_f64`], stopped by `cancel`, with progress as [`render_cpu_with`].
pub fn render_cpu_f64_with(
    scene: &FlatScene,
    s: &RenderSettings,
    cancel: &control::Cancel,
    progress: bool,
) -> Result<(Vec<[f64; 3]>, RenderStats), RenderError> {
    let pc = frame_constants(scene, s)?;
    check_host_memory(s, cpu_bytes_per_pixel(true), "the f64 reference's image")?;
    let p = control::Progress::new(progress, "rendering", samples(s));
    let start = std::time::Instant::now();
    let (pixels, c) = cpu::double::render_controlled(scene, &pc, s.integrator, cancel, &p)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    Ok((pixels, cpu_stats("CPU reference, f64", s, ms, c)))
}

/// Camera samples in a frame (pixels × samples per pixel).
pub fn samples(s: &RenderSettings) -> u64 {
    s.width as u64 * s.height as u64 * s.spp as u64
}

fn cpu_stats(what: &str, s: &RenderSettings, ms: f64, c: [u64; 4]) -> RenderStats {
    RenderStats {
        device: format!("{what} ({} threads)", rayon::current_num_threads()),
        gpu_ms: ms,
        timing: TimingSource::Cpu,
        tiles: 1,
        samples_per_pass: s.spp,
        retries: 0,
        rays: RayCounts {
            primary: c[0],
            shadow: c[1],
            secondary: c[2],
            dropped: c[3],
        },
    }
}
