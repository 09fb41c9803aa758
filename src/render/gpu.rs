//! The GPU path: upload the flat scene, then dispatch `trace.comp` tile by tile and
//! read each tile back.
//!
//! Per frame:
//! 1. upload: every scene buffer goes through a host-visible staging buffer into
//!    device-local memory (one command buffer of copies, then a barrier);
//! 2. per tile: timestamp → dispatch → timestamp → barrier → copy the tile's output
//!    (and its AOVs, when a frame asks for them: [`super::aov`]) to a host-visible
//!    readback buffer → barrier → submit, wait on the fence, read;
//! 3. the ray counters (one slot, zeroed before each tile) are read after each tile
//!    and summed on the host, so their buffer does not grow with the image.
//!
//! Tiles are rendered in a spread order ([`spread_order`]), and a render stops between
//! tiles once its [`Cancel`] is set (see [`super::control`]).
//!
//! Within a tile, the samples of each pixel are traced in passes of at most
//! `samples_per_pass`, one dispatch each, and a tile whose loops the driver cut short
//! is rendered again with fewer samples per pass: a workaround for lavapipe, like the
//! texel views, the 16-bit linear textures and the builds with fewer texture sites.
//! Their decisions live in [`super::workarounds`], which says why each exists.
//!
//! Tiles bound the work of one dispatch (some drivers kill dispatches that run for more
//! than a couple of seconds), and the output buffer is one tile, so image size is not
//! limited by device memory. A small image is a single dispatch.
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use ash::vk;
use gpu_allocator::MemoryLocation;

use super::aov::{AovRequest, Aovs, FileFrame};
use super::control::{Cancel, Progress};
use super::cpu::intersect;
use super::specialize::{Specialization, TextureSamplers, TEXTURE_SITES};
use super::workarounds::{self, SAMPLES_PER_PASS};
use super::{frame_constants, Image, RayCounts, RenderSettings, RenderStats, TimingSource};
use crate::gpu_types::{
    AovTexel, PrimNormals, PushConstants, QueryHit, QueryRay, RayCounters, TextureQuery,
    QUERY_SPAWN,
};
use crate::interface::{self, Fill, ScenePart, Shader};
use crate::scene::flatten::FlatScene;
use crate::vk::texture::{self, GpuSampler, GpuTexture};
use crate::vk::{
    record_copies_for_shaders, record_dispatch_for_host, Binding, Buffer, Commands,
    ComputePipeline, DescriptorSet, PipelineCache, Resource, TexelView, Timestamps, VulkanContext,
};

/// SPIR-V of the kernel, compiled by build.rs: the build with [`TEXTURE_SITES`] texture
/// sites, which can render every scene.
pub const TRACE_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/trace.spv"));
// TRACE_MODULES: trace.comp's builds by their number of texture sites, one per entry
// of `interface::TEXTURE_SITE_BUILDS`, fewest first, the last being TRACE_SPV (build.rs
// lists them). They differ only in how many textures they can sample, and give the
// same images; the renderer takes the smallest that can sample the scene
// (`workarounds::trace_module`).
include!(concat!(env!("OUT_DIR"), "/trace_modules.rs"));

/// The node buffer's contents: the wide BVH's nodes when the scene has them (the
/// `WIDE_BVH` pipelines read those), else the binary ones.
fn node_bytes(scene: &FlatScene) -> &[u8] {
    match scene.wide_nodes.is_empty() {
        true => bytemuck::cast_slice(&scene.nodes),
        false => bytemuck::cast_slice(&scene.wide_nodes),
    }
}

/// Which pipeline a query kernel runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Spec {
    /// Every scene feature compiled in: the tests probe the shared code paths.
    Full,
    /// The scene's own specialisation, as a render compiles it: for timing. A ray set
    /// also says whether the spawn point's code is compiled in (`SPAWN_QUERIES`), and
    /// the slab test's case of rays parallel to an axis (`PARALLEL_RAYS`).
    Scene {
        spawn_queries: bool,
        parallel_rays: bool,
    },
}

/// The compute kernels: the renderer and the ray-set kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Kernel {
    /// The renderer, from its module at this index of [`TRACE_MODULES`].
    Trace(usize),
    Rays,
    /// Texture lookups (shaders/texels.comp), for the sampler tests.
    Texels,
}

impl Kernel {
    /// Its entry in the interface table (src/interface_table.rs).
    fn shader(self) -> Shader {
        match self {
            Kernel::Trace(_) => Shader::Trace,
            Kernel::Rays => Shader::Rays,
            Kernel::Texels => Shader::Texels,
        }
    }
}

/// A compiled pipeline's identity: its kernel and specialization constants (every one,
/// the texture sites' samplers included: `Specialization::constants`).
type PipelineKey = (Kernel, Vec<(u32, u32)>);

/// The ray-set kernel (shaders/rays.comp), for the stability report.
pub const RAYS_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rays.spv"));
/// SPIR-V of the texture-lookup kernel.
pub const TEXELS_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/texels.spv"));

/// Camera samples per tile by default, the unit of tiling (about a second of lavapipe
/// time on the heaviest built-in scene).
pub const SAMPLES_PER_TILE: u32 = 1 << 20;
/// Default workgroup size of trace.comp (specialization constants 1 and 2).
pub const GROUP: [u32; 2] = [8, 8];

/// What the GPU path did beyond the common [`RenderStats`], for `--json`, `--explain`
/// and the benchmark.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GpuReport {
    pub upload_ms: f64,
    /// Pipeline lookup or creation (0 when this renderer had compiled it already).
    pub pipeline_ms: f64,
    /// The specialization constants the pipeline was compiled with.
    pub specialization: Specialization,
    /// Scene buffers not allocated or uploaded (bound to a placeholder instead).
    pub buffers_left_out: Vec<&'static str>,
}

pub struct GpuRenderer {
    ctx: Arc<VulkanContext>,
    /// Report long frames on stderr: an estimate, then progress (see [`super::control`]).
    pub progress: bool,
    /// Stops a frame between tiles once set; the render then fails with
    /// [`Interrupted`](super::control::Interrupted).
    pub cancel: Cancel,
    /// Camera samples per dispatch (tile size × spp); see [`SAMPLES_PER_TILE`].
    pub samples_per_tile: u32,
    /// Samples per pixel per dispatch; see [`SAMPLES_PER_PASS`].
    pub samples_per_pass: u32,
    /// Workgroup size (x, y).
    pub group: [u32; 2],
    /// Specialise the pipeline to each scene's features (default); `false` renders
    /// every scene with the full pipeline.
    pub specialize: bool,
    /// Read the node/primitive buffers through texel views; see
    /// [`workarounds::texel_fetch`].
    pub texel_fetch: bool,
    /// Render each scene with the smallest module of [`TRACE_MODULES`] that can sample
    /// its textures (default); `false` uses [`TRACE_SPV`] for every scene. The images
    /// are the same.
    pub fewest_texture_sites: bool,
    /// At most this many queries (rays, texture lookups) per dispatch of a query kernel,
    /// below the device's own limits (group count, storage-buffer range), which are
    /// always respected; the ray-set kernel's chunks are rounded to whole blocks of
    /// `RAYS_PER_INVOCATION`² rays. Lowered in tests so that chunking runs on small sets.
    pub max_queries_per_dispatch: usize,
    /// Compiled pipelines by kernel and specialization constants: creating one makes
    /// the driver compile the shader, so frames (and ray sets) reuse them.
    pipelines: Mutex<HashMap<PipelineKey, Arc<ComputePipeline>>>,
    /// Driver-side cache of compiled shaders (optionally persisted on disk).
    cache: PipelineCache,
}

/// The layouts of `kernel`'s descriptor sets 0 and 1, from the interface table: each
/// binding's descriptor type and array size (the arrays of images and samplers have one
/// element per texture or sampler of the scene, at least one).
fn set_layouts(kernel: Kernel, spec: &Specialization) -> Vec<Vec<Binding>> {
    interface::SETS
        .iter()
        .map(|&set| {
            interface::bindings(kernel.shader(), set)
                .iter()
                .map(|b| Binding {
                    ty: b.descriptor.vk_type(),
                    count: b.descriptor.count_constant().map_or(1, |name| {
                        spec.value(name)
                            .expect("an array sized by a specialization constant")
                            .max(1)
                    }),
                })
                .collect()
        })
        .collect()
}

/// The scene's buffers on the device.
struct SceneBuffers {
    /// The texel views of the parts also read through one (bindings 8, 9 and 12–17,
    /// where TEXEL_NODES, TEXEL_PRIMS, TEXEL_SCENE); the other texel bindings get
    /// `placeholder_view`, a view of `placeholder`.
    /// Declared before the buffers, so that they are dropped before the buffers they
    /// view.
    texel_views: HashMap<ScenePart, TexelView>,
    placeholder_view: TexelView,
    buffers: Vec<Buffer>,
    placeholder: Buffer,
    /// Each uploaded part's index into `buffers`; a part left out is bound to the
    /// placeholder.
    slots: HashMap<ScenePart, usize>,
    /// The scene's textures (or one 1×1 placeholder) and samplers (or one).
    images: Vec<GpuTexture>,
    samplers: Vec<GpuSampler>,
}

impl SceneBuffers {
    /// Part `p`'s buffer, or the placeholder.
    fn part(&self, p: ScenePart) -> &Buffer {
        self.slots
            .get(&p)
            .map_or(&self.placeholder, |&i| &self.buffers[i])
    }

    /// What `kernel`'s descriptor set `set` binds, binding by binding, as the interface
    /// table says: the scene's buffers, images and samplers from here, the frame's own
    /// buffers (output, counters, AOVs, queries) from `frame`.
    fn resources<'a>(
        &'a self,
        kernel: Kernel,
        set: u32,
        frame: &dyn Fn(Fill) -> Resource<'a>,
    ) -> Vec<Resource<'a>> {
        interface::bindings(kernel.shader(), set)
            .iter()
            .map(|b| match b.fill {
                Fill::Scene(p) => Resource::Buffer(self.part(p)),
                Fill::TexelView(p) => Resource::TexelView(
                    self.texel_views
                        .get(&p)
                        .unwrap_or(&self.placeholder_view)
                        .raw,
                ),
                Fill::Textures => Resource::Images(self.images.iter().map(|i| i.view).collect()),
                Fill::Samplers => Resource::Samplers(self.samplers.iter().map(|s| s.raw).collect()),
                frame_resource => frame(frame_resource),
            })
            .collect()
    }
}

/// Whether `scene` fits the device, checked from the scene's counts before the
/// flattening and the BVH build (which take time and host memory of their own): each
/// large buffer against the storage-buffer binding range, and all buffers and textures
/// together against the device-local heap, or against what VK_EXT_memory_budget says
/// this process may still allocate from it. `upload` checks the exact sizes again, and
/// an allocation that fails anyway is an error naming the buffer.
pub fn check_scene_fits(
    info: &crate::vk::devices::DeviceInfo,
    scene: &crate::scene::Scene,
) -> Result<()> {
    use std::mem::size_of;
    let prims = scene.unique_triangle_count() + scene.spheres.len();
    let instances: usize = scene.instanced.iter().map(|i| i.transforms.len()).sum();
    let limit = info.max_storage_buffer_range as u64;
    let parts = [
        (
            "primitives",
            prims as u64 * size_of::<crate::gpu_types::Prim>() as u64,
        ),
        (
            "vertex normals",
            prims as u64 * size_of::<PrimNormals>() as u64,
        ),
        // A binary BVH has fewer than 2 nodes per primitive. Its wide form takes about
        // the same bytes (one 128-byte node in place of about four 32-byte ones).
        (
            "BVH nodes",
            2 * (prims + instances) as u64 * size_of::<crate::gpu_types::BvhNode>() as u64,
        ),
        (
            "instances",
            instances as u64 * size_of::<crate::gpu_types::Instance>() as u64,
        ),
    ];
    if let Some((name, bytes)) = parts.iter().find(|p| p.1 > limit) {
        bail!(
            "the scene's {name} would take {} MB ({prims} primitives, {instances} instances), \
             more than {} allows in one storage buffer ({} MB); render it with --cpu",
            bytes / 1_000_000,
            info.name,
            limit / 1_000_000
        );
    }
    // Set 1's per-primitive rows (texture coordinates, vertex colours, tangents: three
    // vec4 each) and the textures' mip chains, beside the buffers above.
    let per_prim_maps = 3 * 3 * 16 * prims as u64;
    let texels: u64 = scene
        .textures
        .iter()
        .map(|t| {
            let bytes = workarounds::texel_bytes(t.srgb) as u64;
            t.levels
                .iter()
                .map(|l| bytes * l.width as u64 * l.height as u64)
                .sum::<u64>()
        })
        .sum();
    let total = parts.iter().map(|p| p.1).sum::<u64>() + per_prim_maps + texels;
    let (available, what) = match info.device_local_budget {
        Some(b) => (b, "its memory budget (VK_EXT_memory_budget) leaves"),
        None => (
            info.device_local_bytes,
            "its largest device-local heap holds",
        ),
    };
    // A device reporting no device-local heap at all is left to the allocator.
    if available > 0 && total > available {
        bail!(
            "the scene needs about {} MB of device memory ({prims} primitives, {instances} \
             instances, {} MB of textures), more than {} {} ({} MB); render it with --cpu",
            total.div_ceil(1_000_000),
            texels.div_ceil(1_000_000),
            info.name,
            what,
            available / 1_000_000
        );
    }
    Ok(())
}

/// A permutation of `0..n` that visits the tiles spread over the whole image (a stride
/// of about n/φ, coprime to n): whatever share of tiles is done, it samples every part
/// of the image, so an estimate extrapolated from it holds for the rest.
pub fn spread_order(n: usize) -> impl Iterator<Item = usize> {
    fn gcd(a: usize, b: usize) -> usize {
        if b == 0 {
            a
        } else {
            gcd(b, a % b)
        }
    }
    let mut step = ((n as f64 * 0.618_033_988_75).round() as usize).max(1);
    while n > 1 && gcd(step, n) != 1 {
        step += 1;
    }
    (0..n).map(move |i| (i * step) % n.max(1))
}

/// Tile rectangles (x, y, w, h) covering the image in row-major order, each holding
/// about `samples_per_tile` camera samples (at least 64 pixels).
pub fn tiles(s: &RenderSettings, samples_per_tile: u32) -> Vec<[u32; 4]> {
    let pixels = (samples_per_tile / s.spp).max(64);
    let tw = s.width.min(1024).min(pixels);
    let th = s.height.min((pixels / tw).max(1));
    let mut out = Vec::new();
    for y in (0..s.height).step_by(th as usize) {
        for x in (0..s.width).step_by(tw as usize) {
            out.push([x, y, tw.min(s.width - x), th.min(s.height - y)]);
        }
    }
    out
}

impl GpuRenderer {
    /// A renderer with an in-memory pipeline cache.
    pub fn new(ctx: Arc<VulkanContext>) -> Result<GpuRenderer> {
        let cache = PipelineCache::in_memory(&ctx)?;
        Ok(Self::with_cache(ctx, cache))
    }

    /// A renderer whose pipeline cache is loaded from and saved to the user's cache
    /// folder (see [`PipelineCache::persistent`]).
    pub fn with_disk_cache(ctx: Arc<VulkanContext>) -> Result<GpuRenderer> {
        let cache = PipelineCache::persistent(&ctx)?;
        Ok(Self::with_cache(ctx, cache))
    }

    pub fn with_cache(ctx: Arc<VulkanContext>, cache: PipelineCache) -> GpuRenderer {
        let texel_fetch = workarounds::texel_fetch(&ctx.info);
        // Tuning knob for experiments: ASHRAY_GROUP=WxH, within the device's limits
        // (anything else is ignored with a warning).
        let (max_inv, max_size) = (
            ctx.info.max_workgroup_invocations,
            ctx.info.max_workgroup_size,
        );
        let group = match std::env::var("ASHRAY_GROUP") {
            Err(_) => GROUP,
            Ok(g) => {
                let parsed = g
                    .split_once('x')
                    .and_then(|(w, h)| Some([w.parse::<u32>().ok()?, h.parse::<u32>().ok()?]));
                match parsed {
                    Some([w, h])
                        if w >= 1
                            && h >= 1
                            && w <= max_size[0]
                            && h <= max_size[1]
                            && w * h <= max_inv =>
                    {
                        [w, h]
                    }
                    _ => {
                        eprintln!("warning: ASHRAY_GROUP={g} is not a workgroup size this device allows; using 8x8");
                        GROUP
                    }
                }
            }
        };
        GpuRenderer {
            ctx,
            progress: false,
            cancel: Cancel::new(),
            samples_per_tile: SAMPLES_PER_TILE,
            samples_per_pass: SAMPLES_PER_PASS,
            group,
            specialize: true,
            max_queries_per_dispatch: usize::MAX,
            texel_fetch,
            fewest_texture_sites: true,
            pipelines: Mutex::default(),
            cache,
        }
    }

    pub fn pipeline_cache(&self) -> &PipelineCache {
        &self.cache
    }

    pub fn context(&self) -> &Arc<VulkanContext> {
        &self.ctx
    }

    /// The render pipeline for this specialization, compiled on first use.
    pub fn pipeline(&self, spec: &Specialization) -> Result<Arc<ComputePipeline>> {
        let module = workarounds::trace_module(spec.textures, self.fewest_texture_sites);
        self.kernel_pipeline(Kernel::Trace(module), spec)
    }

    /// `kernel`'s pipeline for this specialization, compiled on first use.
    fn kernel_pipeline(
        &self,
        kernel: Kernel,
        spec: &Specialization,
    ) -> Result<Arc<ComputePipeline>> {
        let constants = spec.constants(self.group);
        let mut pipelines = self.pipelines.lock().expect("pipeline map poisoned");
        let key = (kernel, constants);
        if let Some(p) = pipelines.get(&key) {
            return Ok(p.clone());
        }
        let spirv = match kernel {
            Kernel::Trace(module) => TRACE_MODULES[module].1,
            Kernel::Rays => RAYS_SPV,
            Kernel::Texels => TEXELS_SPV,
        };
        let sets = set_layouts(kernel, spec);
        let p = Arc::new(ComputePipeline::new(
            &self.ctx,
            spirv,
            &sets,
            std::mem::size_of::<PushConstants>() as u32,
            &key.1,
            self.cache.raw,
        )?);
        pipelines.insert(key, p.clone());
        Ok(p)
    }

    /// The specialization this renderer uses for `scene` under `s`.
    pub fn specialization(&self, scene: &FlatScene, s: &RenderSettings) -> Specialization {
        let spec = if self.specialize {
            Specialization {
                bvh_stack: scene.traversal_stack(),
                ..Specialization::for_scene(&scene.features, s)
            }
        } else {
            Specialization::full(s)
        };
        self.with_device_choices(scene, spec)
    }

    /// The full pipeline (every scene feature compiled in) on this device.
    pub fn full_specialization(&self, scene: &FlatScene, s: &RenderSettings) -> Specialization {
        self.with_device_choices(scene, Specialization::full(s))
    }

    fn with_device_choices(&self, scene: &FlatScene, mut spec: Specialization) -> Specialization {
        // The camera model is not an optional feature: even the full pipeline must use
        // the scene's.
        spec.orthographic = scene.features.orthographic;
        // Array sizes of set 1 are the scene's, whatever else is compiled in.
        spec.textures = scene.features.textures;
        spec.samplers = scene.features.samplers;
        // So is which sampler each texture is read with: texture_lookup's constants.
        spec.texture_samplers = TextureSamplers::new(scene.textures.iter().map(|t| t.sampler));
        let max_texels = self.ctx.info.max_texel_buffer_elements;
        let fits = |bytes| workarounds::fits_texel_view(self.texel_fetch, bytes, max_texels);
        // The layout the scene was flattened with decides what the node buffer holds.
        spec.wide_bvh = !scene.wide_nodes.is_empty();
        spec.texel_nodes = fits(node_bytes(scene).len());
        spec.texel_prims = fits(std::mem::size_of_val(scene.prims.as_slice()));
        // The smaller buffers share one constant.
        spec.texel_scene = [
            std::mem::size_of_val(scene.normals.as_slice()),
            std::mem::size_of_val(scene.materials.as_slice()),
            std::mem::size_of_val(scene.lights.as_slice()),
            std::mem::size_of_val(scene.instances.as_slice()),
            std::mem::size_of_val(scene.area_lights.as_slice()),
            std::mem::size_of_val(scene.planes.as_slice()),
        ]
        .into_iter()
        .all(fits);
        spec
    }

    /// Copies each needed byte slice into its own device-local storage buffer; the
    /// others share one placeholder.
    /// The parts in `texel` are also read through a texel view of their buffer.
    fn upload_parts(
        &self,
        cmds: &Commands,
        parts: &[(ScenePart, &'static str, &[u8], bool)],
        texel: Vec<ScenePart>,
    ) -> Result<SceneBuffers> {
        let mut staging = Vec::new();
        let mut buffers = Vec::new();
        let placeholder = Buffer::new(
            &self.ctx,
            "placeholder",
            16,
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER,
            MemoryLocation::GpuOnly,
        )?;
        // A texel binding whose view is unused still needs a view: of the placeholder.
        let placeholder_view = TexelView::new(&self.ctx, &placeholder, 1)?;
        let mut slots = HashMap::new();
        for &(part, name, bytes, needed) in parts {
            if !needed {
                continue;
            }
            slots.insert(part, buffers.len());
            let size = bytes.len() as u64;
            let as_texels = texel.contains(&part);
            let mut s = Buffer::new(
                &self.ctx,
                name,
                size,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            )?;
            s.write(bytes);
            let mut usage =
                vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST;
            if as_texels {
                usage |= vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER;
            }
            buffers.push(Buffer::new(
                &self.ctx,
                name,
                size,
                usage,
                MemoryLocation::GpuOnly,
            )?);
            staging.push((s, size));
        }
        let copies: Vec<(vk::Buffer, vk::Buffer, u64)> = staging
            .iter()
            .zip(&buffers)
            .map(|((src, size), dst)| (src.raw, dst.raw, *size))
            .collect();
        cmds.run(|d, cmd| {
            // The copies must land before any later submission's shader reads them.
            // SAFETY: recording into a command buffer in the recording state; the
            // staging and device buffers are live and at least `size` bytes long until
            // `run` has waited for the fence.
            unsafe { record_copies_for_shaders(d, cmd, &copies) };
        })?;
        // Staging buffers are dropped here, after the fence wait inside run().
        // The views, over each whole buffer (sizes are whole 16-byte rows: every struct
        // of gpu_types is).
        let mut texel_views = HashMap::new();
        for p in texel {
            if let Some(&i) = slots.get(&p) {
                let b = &buffers[i];
                texel_views.insert(p, TexelView::new(&self.ctx, b, b.size / 16)?);
            }
        }
        Ok(SceneBuffers {
            texel_views,
            placeholder_view,
            buffers,
            placeholder,
            slots,
            images: Vec::new(),
            samplers: Vec::new(),
        })
    }

    pub fn render(
        &self,
        scene: &FlatScene,
        s: &RenderSettings,
    ) -> Result<(Image, RenderStats, GpuReport)> {
        self.render_with(scene, s, self.specialization(scene, s))
    }

    /// Traces a ray set with the renderer's own traversal and intersection code
    /// (`shaders/rays.comp`, the full pipeline's features): the GPU side of the
    /// stability report's ray cases.
    pub fn trace_rays(&self, scene: &FlatScene, rays: &[QueryRay]) -> Result<Vec<QueryHit>> {
        let out = self
            .run_queries(Kernel::Rays, scene, bytemuck::cast_slice(rays), rays.len())
            .context("tracing a ray set")?;
        // Copied into records rather than cast in place: a `Vec<u8>` promises no
        // alignment for its bytes (an empty one points nowhere aligned at all).
        Ok(bytemuck::pod_collect_to_vec::<u8, QueryHit>(&out))
    }

    /// Traces a ray set `runs` times with the scene's own specialisation (what a render
    /// of it would compile) and reports each run's device time in milliseconds (the
    /// dispatches' timestamps; the submissions' wall time on a device without them),
    /// scene upload and pipeline creation excluded: the GPU side of
    /// `ashray bench --compare-embree`.
    pub fn time_rays(
        &self,
        scene: &FlatScene,
        rays: &[QueryRay],
        runs: usize,
    ) -> Result<(Vec<QueryHit>, Vec<f64>)> {
        let (out, ms) = self
            .run_queries_timed(
                Kernel::Rays,
                scene,
                bytemuck::cast_slice(rays),
                rays.len(),
                Spec::Scene {
                    // Compiled in only where some ray asks for its spawn point, and
                    // where some ray runs parallel to an axis.
                    spawn_queries: rays.iter().any(|r| r.flags & QUERY_SPAWN != 0),
                    parallel_rays: rays
                        .iter()
                        .any(|r| intersect::parallel_axes(r.dir.into()).any()),
                },
                runs,
            )
            .context("timing a ray set")?;
        Ok((bytemuck::pod_collect_to_vec::<u8, QueryHit>(&out), ms))
    }

    /// Samples the scene's textures on the device (`shaders/texels.comp`: the
    /// renderer's own `texture_lookup`, through the scene's Vulkan images and samplers),
    /// one RGBA result per query: the GPU side of the sampler tests.
    pub fn sample_textures(
        &self,
        scene: &FlatScene,
        queries: &[TextureQuery],
    ) -> Result<Vec<[f32; 4]>> {
        let out = self
            .run_queries(
                Kernel::Texels,
                scene,
                bytemuck::cast_slice(queries),
                queries.len(),
            )
            .context("sampling textures")?;
        Ok(bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&out))
    }

    /// Runs a query kernel (bindings 17: the queries, 18: one 16- or 32-byte result per
    /// query, as many bytes as the query) over `count` queries of `input`.
    fn run_queries(
        &self,
        kernel: Kernel,
        scene: &FlatScene,
        input: &[u8],
        count: usize,
    ) -> Result<Vec<u8>> {
        let (out, _) = self.run_queries_timed(kernel, scene, input, count, Spec::Full, 1)?;
        Ok(out)
    }

    /// [`Self::run_queries`] with a choice of pipeline, each chunk dispatched `runs`
    /// times (the results are the same each time): also returns each run's device time
    /// in milliseconds, summed over the chunks.
    fn run_queries_timed(
        &self,
        kernel: Kernel,
        scene: &FlatScene,
        input: &[u8],
        count: usize,
        which: Spec,
        runs: usize,
    ) -> Result<(Vec<u8>, Vec<f64>)> {
        let mut run_ms = vec![0.0; runs];
        if count == 0 {
            return Ok((Vec::new(), run_ms));
        }
        let ctx = &self.ctx;
        let s = RenderSettings {
            width: 1,
            height: 1,
            spp: 1,
            ..Default::default()
        };
        let pc = frame_constants(scene, &s)?;
        let spec = match which {
            Spec::Full => self.full_specialization(scene, &s),
            Spec::Scene {
                spawn_queries,
                parallel_rays,
            } => Specialization {
                spawn_queries,
                parallel_rays,
                ..self.specialization(scene, &s)
            },
        };
        let cmds = Commands::new(ctx)?;
        let timestamps = match ctx.info.timestamps {
            true => Some(Timestamps::new(ctx)?),
            false => None,
        };
        let (scene_buffers, _) = self.upload_scene(&cmds, scene, &spec)?;
        // trace.comp's output and counters are declared but unused here.
        let unused = Buffer::new(
            ctx,
            "unused output",
            32,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
        )?;
        let pipeline = self.kernel_pipeline(kernel, &spec)?;
        let no_frame = |fill| -> Resource<'_> { panic!("set 1 has no frame buffer ({fill:?})") };
        let detail_set = DescriptorSet::with_resources(
            &pipeline,
            1,
            &scene_buffers.resources(kernel, 1, &no_frame),
        )?;
        // One dispatch covers at most maxComputeWorkGroupCount[0] groups, and one
        // storage-buffer binding at most maxStorageBufferRange bytes: a larger set goes
        // in chunks, each with buffers of its own (the kernels take the query count from
        // the buffer's length).
        let group = self.group[0] * self.group[1];
        // rays.comp takes several rays per invocation, and its invocations share their
        // rays in blocks of RAYS_PER_INVOCATION invocations (the shader's `ray_of`):
        // a chunk holds whole blocks, and a dispatch covers every invocation of them.
        let (per_invocation, block) = match kernel {
            Kernel::Rays => {
                let rpi = interface::RAYS_PER_INVOCATION;
                (rpi, rpi * rpi)
            }
            _ => (1, 1),
        };
        let stride = input.len() / count;
        let info = &ctx.info;
        // rays.comp reads its rays through a texel view of their buffer where
        // TEXEL_SCENE (CPU devices: docs/driver-workarounds.md, section 2), and a view
        // holds at most maxTexelBufferElements texels.
        let texel_queries = spec.texel_scene && kernel == Kernel::Rays;
        let max_view = match texel_queries {
            true => info.max_texel_buffer_elements as usize * 16 / stride,
            false => usize::MAX,
        };
        let per_chunk = (info.max_storage_buffer_range as usize / stride)
            .min(info.max_workgroup_count[0] as usize * (group * per_invocation) as usize)
            .min(self.max_queries_per_dispatch)
            .min(max_view)
            .max(1);
        let per_chunk = (per_chunk / block as usize).max(1) * block as usize;
        let mut out = Vec::with_capacity(input.len());
        for chunk in input.chunks(per_chunk * stride) {
            let bytes = chunk.len() as u64;
            // Host-visible both ways: the queries are written once and the results read
            // once, so a staging copy would only add work.
            let mut usage = vk::BufferUsageFlags::STORAGE_BUFFER;
            if texel_queries {
                usage |= vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER;
            }
            let mut ray_buf = Buffer::new(ctx, "queries", bytes, usage, MemoryLocation::CpuToGpu)?;
            ray_buf.write(chunk);
            let ray_view = match texel_queries {
                true => Some(TexelView::new(ctx, &ray_buf, bytes / 16)?),
                false => None,
            };
            let hit_buf = Buffer::new(
                ctx,
                "query results",
                bytes,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::GpuToCpu,
            )?;
            let frame = |fill| match fill {
                Fill::Queries => Resource::Buffer(&ray_buf),
                Fill::QueryResults => Resource::Buffer(&hit_buf),
                Fill::QueryTexels => Resource::TexelView(
                    ray_view
                        .as_ref()
                        .unwrap_or(&scene_buffers.placeholder_view)
                        .raw,
                ),
                _ => Resource::Buffer(&unused),
            };
            let set = DescriptorSet::with_resources(
                &pipeline,
                0,
                &scene_buffers.resources(kernel, 0, &frame),
            )?;
            let queries = (chunk.len() / stride) as u32;
            let invocations = queries.div_ceil(block) * (block / per_invocation);
            let groups = invocations.div_ceil(group);
            for ms in run_ms.iter_mut() {
                let wall = std::time::Instant::now();
                cmds.run(|d, cmd| {
                    // SAFETY: recording into a command buffer in the recording state;
                    // every handle lives until `run` has waited for the submission's
                    // fence.
                    unsafe {
                        if let Some(ts) = &timestamps {
                            // Queries must be reset before they are written again.
                            d.cmd_reset_query_pool(cmd, ts.pool, 0, 2);
                            d.cmd_write_timestamp(
                                cmd,
                                vk::PipelineStageFlags::TOP_OF_PIPE,
                                ts.pool,
                                0,
                            );
                        }
                        // Shader writes → host reads of the results (made visible by the
                        // fence wait).
                        record_dispatch_for_host(
                            d,
                            cmd,
                            &pipeline,
                            &[set.set, detail_set.set],
                            bytemuck::bytes_of(&pc),
                            [groups, 1, 1],
                        );
                        if let Some(ts) = &timestamps {
                            d.cmd_write_timestamp(
                                cmd,
                                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                                ts.pool,
                                1,
                            );
                        }
                    };
                })?;
                *ms += match &timestamps {
                    Some(ts) => ts.elapsed_ns()? * 1e-6,
                    None => wall.elapsed().as_secs_f64() * 1e3,
                };
            }
            out.extend_from_slice(&hit_buf.read()[..chunk.len()]);
        }
        Ok((out, run_ms))
    }

    /// Uploads the scene buffers `spec` reads; returns them with the names of those left
    /// out (bound to the placeholder instead).
    fn upload_scene(
        &self,
        cmds: &Commands,
        scene: &FlatScene,
        spec: &Specialization,
    ) -> Result<(SceneBuffers, Vec<&'static str>)> {
        let ctx = &self.ctx;
        // A buffer the specialised shader never reads is not allocated or uploaded: its
        // binding gets one shared 16-byte placeholder (Vulkan needs every binding bound).
        let f = &scene.features;
        let any_prims = f.triangles || f.spheres;
        // A pipeline that interpolates vertex normals (the full one) on a scene that has
        // none reads zeros: the normals FlatScene left out.
        let zero_normals;
        let normals: &[u8] = if spec.vertex_normals && scene.normals.is_empty() {
            zero_normals = vec![PrimNormals::default(); scene.prims.len()];
            bytemuck::cast_slice(&zero_normals)
        } else {
            bytemuck::cast_slice(&scene.normals)
        };
        // Set 1's texture info: per texture ½·log₂(width·height). (Its sampler is a
        // specialization constant; see `Specialization::texture_samplers`.)
        let texture_info: Vec<f32> = scene.textures.iter().map(|t| t.half_log2_area()).collect();
        let textured = spec.textures > 0;
        let parts: [(ScenePart, &'static str, &[u8], bool); 13] = [
            (
                ScenePart::Nodes,
                "bvh nodes",
                node_bytes(scene),
                any_prims || spec.texel_nodes,
            ),
            (
                ScenePart::Prims,
                "prims",
                bytemuck::cast_slice(&scene.prims),
                any_prims || spec.texel_prims,
            ),
            (
                ScenePart::Normals,
                "prim normals",
                normals,
                spec.vertex_normals && any_prims,
            ),
            (
                ScenePart::Planes,
                "planes",
                bytemuck::cast_slice(&scene.planes),
                !scene.planes.is_empty(),
            ),
            (
                ScenePart::Materials,
                "materials",
                bytemuck::cast_slice(&scene.materials),
                !scene.materials.is_empty(),
            ),
            (
                ScenePart::Lights,
                "lights",
                bytemuck::cast_slice(&scene.lights),
                !scene.lights.is_empty(),
            ),
            (
                ScenePart::Instances,
                "instances",
                bytemuck::cast_slice(&scene.instances),
                !scene.instances.is_empty(),
            ),
            (
                ScenePart::AreaLights,
                "area lights",
                bytemuck::cast_slice(&scene.area_lights),
                !scene.area_lights.is_empty(),
            ),
            (
                ScenePart::TexCoords,
                "texture coordinates",
                bytemuck::cast_slice(&scene.texcoords),
                textured && !scene.texcoords.is_empty(),
            ),
            (
                ScenePart::VertexColors,
                "vertex colours",
                bytemuck::cast_slice(&scene.colors),
                spec.vertex_colors && !scene.colors.is_empty(),
            ),
            (
                ScenePart::Tangents,
                "tangents",
                bytemuck::cast_slice(&scene.tangents),
                spec.normal_maps && !scene.tangents.is_empty(),
            ),
            (
                ScenePart::MaterialMaps,
                "material maps",
                bytemuck::cast_slice(&scene.material_maps),
                spec.material_maps && !scene.material_maps.is_empty(),
            ),
            (
                ScenePart::TextureInfo,
                "texture info",
                bytemuck::cast_slice(&texture_info),
                textured,
            ),
        ];
        // A storage binding cannot exceed the device's maxStorageBufferRange.
        let limit = ctx.info.max_storage_buffer_range as usize;
        if let Some((_, name, bytes, _)) = parts.iter().find(|p| p.3 && p.2.len() > limit) {
            bail!(
                "the scene's {name} take {} MB, more than {} allows in one storage buffer ({} MB)",
                bytes.len() / 1_000_000,
                ctx.info.name,
                limit / 1_000_000
            );
        }
        // texture_lookup has a fixed number of texture sites (a `case` with constant
        // descriptor indices each): a scene with more textures cannot be sampled.
        if spec.textures as usize > TEXTURE_SITES {
            bail!(
                "the scene has {} textures; the shader samples at most {TEXTURE_SITES} \
                 (one texture site each in shaders/lib/textures.glsl)",
                spec.textures
            );
        }
        // Set 1's arrays count against the device's per-stage limits.
        let info = &ctx.info;
        // Plus the buffers of the largest layout (the query kernels').
        let resources =
            spec.textures.max(1) + spec.samplers.max(1) + interface::max_buffer_bindings();
        // Texel views count as sampled images.
        let views = interface::max_texel_bindings();
        if spec.textures.max(1) + views > info.max_sampled_images
            || spec.samplers > info.max_samplers
            || resources > info.max_stage_resources
        {
            bail!(
                "the scene has {} textures and {} samplers; {} allows {} sampled images ({views} of them taken by the renderer's texel views), {} samplers and {} resources per shader",
                spec.textures,
                spec.samplers,
                info.name,
                info.max_sampled_images,
                info.max_samplers,
                info.max_stage_resources
            );
        }
        let mut buffers_left_out: Vec<&'static str> =
            parts.iter().filter(|p| !p.3).map(|p| p.1).collect();
        let texel = [
            (ScenePart::Nodes, spec.texel_nodes),
            (ScenePart::Prims, spec.texel_prims),
            (ScenePart::Normals, spec.texel_scene),
            (ScenePart::Materials, spec.texel_scene),
            (ScenePart::Lights, spec.texel_scene),
            (ScenePart::Instances, spec.texel_scene),
            (ScenePart::AreaLights, spec.texel_scene),
            (ScenePart::Planes, spec.texel_scene),
        ];
        let texel = texel.into_iter().filter(|t| t.1).map(|t| t.0).collect();
        let mut scene_buffers = self.upload_parts(cmds, &parts, texel)?;
        if textured {
            scene_buffers.images = texture::upload_textures(ctx, cmds, &scene.textures)?;
            for (k, desc) in scene.samplers.iter().enumerate() {
                let levels = scene
                    .textures
                    .iter()
                    .filter(|t| t.sampler as usize == k)
                    .map(|t| t.levels.len())
                    .max()
                    .unwrap_or(1);
                scene_buffers
                    .samplers
                    .push(GpuSampler::new(ctx, desc, levels)?);
            }
        } else {
            buffers_left_out.push("textures");
            scene_buffers.images.push(texture::placeholder(ctx, cmds)?);
            scene_buffers.samplers.push(GpuSampler::new(
                ctx,
                &crate::scene::texture::SamplerDesc::default(),
                1,
            )?);
        }
        Ok((scene_buffers, buffers_left_out))
    }

    /// Renders with a given specialization. It must include every feature the scene
    /// uses (a superset, such as [`Specialization::full`], is always correct).
    pub fn render_with(
        &self,
        scene: &FlatScene,
        s: &RenderSettings,
        spec: Specialization,
    ) -> Result<(Image, RenderStats, GpuReport)> {
        // Check what is cheap to check before uploading anything.
        frame_constants(scene, s)?;
        super::check_host_memory(s, super::GPU_BYTES_PER_PIXEL, "the rendered image")?;
        let uploaded = self.upload_with(scene, s, spec)?;
        self.render_uploaded(scene, s, &uploaded)
    }

    /// Uploads `scene`'s buffers and textures for the pipeline specialised to it under
    /// `s`, once for many views: [`render_uploaded`](Self::render_uploaded) then renders
    /// any camera of the scene (the camera is a push constant) from them.
    pub fn upload(&self, scene: &FlatScene, s: &RenderSettings) -> Result<UploadedScene> {
        self.upload_with(scene, s, self.specialization(scene, s))
    }

    fn upload_with(
        &self,
        scene: &FlatScene,
        s: &RenderSettings,
        spec: Specialization,
    ) -> Result<UploadedScene> {
        self.cancel.check()?;
        let cmds = Commands::new(&self.ctx)?;
        let t0 = Instant::now();
        let (buffers, left_out) = self.upload_scene(&cmds, scene, &spec)?;
        let sizes = reposed_parts(scene)
            .into_iter()
            .map(|(part, bytes)| (part, bytes.len()))
            .collect();
        Ok(UploadedScene {
            sizes,
            buffers: Box::new(buffers),
            left_out,
            spec,
            spp: s.spp,
            max_depth: s.max_depth,
            upload_ms: t0.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// Renders `scene` (its current camera) from buffers [`upload`](Self::upload)ed
    /// before. Only the camera may differ from the scene that was uploaded: the
    /// specialization is the uploaded one, with the camera's projection.
    pub fn render_uploaded(
        &self,
        scene: &FlatScene,
        s: &RenderSettings,
        uploaded: &UploadedScene,
    ) -> Result<(Image, RenderStats, GpuReport)> {
        let (image, _, stats, report) = self.render_uploaded_with_aovs(scene, s, uploaded, None)?;
        Ok((image, stats, report))
    }

    /// Writes what [`FlatScene::repose`] changed (the BVH nodes, lights, instance
    /// records and area lights) into the buffers of `uploaded`, in place: the other
    /// buffers and the textures stay on the device, so a new animation frame costs a
    /// few small copies rather than a whole upload. The reposed scene has the same
    /// number of each as the uploaded one (`repose` asks for a rebuild otherwise);
    /// a size that differs is an error, and the caller uploads anew. Returns the
    /// milliseconds the update took.
    pub fn update_uploaded(&self, uploaded: &UploadedScene, scene: &FlatScene) -> Result<f64> {
        self.cancel.check()?;
        let t0 = Instant::now();
        let b = &uploaded.buffers;
        let mut copies = Vec::new();
        for (part, bytes) in reposed_parts(scene) {
            let Some(&i) = b.slots.get(&part) else {
                // Not uploaded: the specialised shader does not read it.
                continue;
            };
            let dst = &b.buffers[i];
            if bytes.len() as u64 > dst.size || uploaded.sizes.get(&part) != Some(&bytes.len()) {
                bail!("the reposed scene's buffer {part:?} changed size: upload it anew");
            }
            if bytes.is_empty() {
                continue;
            }
            let mut src = Buffer::new(
                &self.ctx,
                "repose staging",
                bytes.len() as u64,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            )?;
            src.write(bytes);
            copies.push((src, dst.raw, bytes.len() as u64));
        }
        let cmds = Commands::new(&self.ctx)?;
        let regions: Vec<(vk::Buffer, vk::Buffer, u64)> = copies
            .iter()
            .map(|(src, dst, n)| (src.raw, *dst, *n))
            .collect();
        cmds.run(|d, cmd| {
            // The renders that read these buffers before have finished (each waits for
            // its fence), so the copies may overwrite them; the barrier then makes the
            // new contents visible to the next dispatch, as after an upload.
            // SAFETY: recording into a command buffer in the recording state; both
            // buffers of each copy are live and long enough until `run` has waited.
            unsafe { record_copies_for_shaders(d, cmd, &regions) };
        })?;
        Ok(t0.elapsed().as_secs_f64() * 1e3)
    }

    /// Uploads and renders `scene` as [`render`](Self::render) does, with the
    /// auxiliary outputs `aovs` asks for (see [`super::aov`]; `None`: none, and the
    /// pipeline without the AOV code).
    pub fn render_with_aovs(
        &self,
        scene: &FlatScene,
        s: &RenderSettings,
        aovs: Option<&AovRequest>,
    ) -> Result<(Image, Option<Aovs>, RenderStats, GpuReport)> {
        frame_constants(scene, s)?;
        super::check_host_memory(s, super::GPU_BYTES_PER_PIXEL, "the rendered image")?;
        let uploaded = self.upload(scene, s)?;
        self.render_uploaded_with_aovs(scene, s, &uploaded, aovs)
    }

    /// As [`render_uploaded`](Self::render_uploaded), with the auxiliary outputs `aovs`
    /// asks for: the pipeline is the uploaded one with the `AOVS` constant on, and each
    /// tile's AOVs come back beside its pixels (they need no upload of their own: the
    /// object ids live in the scene's records). The AOV rays are not in the ray counts.
    pub fn render_uploaded_with_aovs(
        &self,
        scene: &FlatScene,
        s: &RenderSettings,
        uploaded: &UploadedScene,
        aovs: Option<&AovRequest>,
    ) -> Result<(Image, Option<Aovs>, RenderStats, GpuReport)> {
        // Check the view against the upload, and specialise the pipeline to it.
        let base = frame_constants(scene, s)?;
        super::check_host_memory(s, super::GPU_BYTES_PER_PIXEL, "the rendered image")?;
        self.cancel.check()?;
        let spec = view_specialization(scene, s, uploaded, aovs.is_some())?;

        // Allocate the frame's buffers: one tile's output and AOVs, their readbacks, the counters.
        let tiles = tiles(s, self.samples_per_tile);
        let mut buffers = FrameBuffers::new(&self.ctx, s, &tiles, aovs.is_some())?;

        // Find (or compile) the pipeline, and point its descriptor sets at the buffers.
        let t1 = Instant::now();
        let pipeline = self.pipeline(&spec)?;
        let pipeline_ms = t1.elapsed().as_secs_f64() * 1e3;
        let (set, detail_set) = buffers.descriptor_sets(&pipeline, &uploaded.buffers)?;
        let timestamps = match self.ctx.info.timestamps {
            true => Some(Timestamps::new(&self.ctx)?),
            false => None,
        };
        let frame = Frame {
            pipeline: &pipeline,
            set: &set,
            detail_set: &detail_set,
            group: self.group,
            timestamps: timestamps.as_ref(),
            output: &buffers.output,
            readback: &buffers.readback,
            aovs: buffers.aovs.as_ref().map(|(d, r)| (d, r)),
        };

        // Render the tiles in spread order, each into its place in the image.
        let mut image = FrameImage::new(scene, s, aovs)?;
        let progress = Progress::new(self.progress, "rendering", super::samples(s));
        let mut tally = TileTally {
            per_pass: self.samples_per_pass.clamp(1, s.spp),
            ..Default::default()
        };
        let cmds = Commands::new(&self.ctx)?;
        for index in spread_order(tiles.len()) {
            let tile = &tiles[index];
            let pc = PushConstants {
                tile: *tile,
                tile_index: 0,
                ..base
            };
            self.render_tile(&cmds, &frame, &mut buffers.counters, &pc, index, &mut tally)?;
            image.copy_tile(s, tile, &buffers);
            progress.advance(tile[2] as u64 * tile[3] as u64 * s.spp as u64);
        }
        progress.finish();

        // Report what the frame took.
        let stats = RenderStats {
            device: self.ctx.info.name.clone(),
            gpu_ms: tally.gpu_ns / 1e6,
            timing: if timestamps.is_some() {
                TimingSource::Timestamps
            } else {
                TimingSource::HostFallback
            },
            tiles: tiles.len() as u32,
            samples_per_pass: tally.per_pass,
            retries: tally.retries,
            rays: tally.rays,
        };
        let report = GpuReport {
            upload_ms: uploaded.upload_ms,
            pipeline_ms,
            specialization: spec,
            buffers_left_out: uploaded.left_out.clone(),
        };
        Ok((image.pixels, image.aovs, stats, report))
    }

    /// Renders one tile, again with fewer samples per pass (for this tile and the
    /// following ones) while the driver cuts the shader's loops short
    /// ([`workarounds::retry_with_fewer_samples`]); adds its ray counts and GPU time to
    /// `tally`.
    fn render_tile(
        &self,
        cmds: &Commands,
        frame: &Frame,
        counters: &mut Buffer,
        pc: &PushConstants,
        index: usize,
        tally: &mut TileTally,
    ) -> Result<()> {
        loop {
            // Stop between submissions: the last one has reached its fence, so
            // everything is torn down with the queue idle.
            self.cancel.check()?;
            let host_start = Instant::now();
            cmds.run(|d, cmd| frame.record_tile(d, cmd, pc, tally.per_pass))
                .with_context(|| format!("rendering tile {index} ({:?})", pc.tile))?;
            let slot: RayCounters = bytemuck::pod_read_unaligned(counters.read());
            if !workarounds::loops_were_cut(&slot) {
                let wide = |lo: u32, hi: u32| (hi as u64) << 32 | lo as u64;
                tally.rays.primary += wide(slot.primary, slot.high[0]);
                tally.rays.shadow += wide(slot.shadow, slot.high[1]);
                tally.rays.secondary += wide(slot.secondary, slot.high[2]);
                tally.rays.dropped += slot.dropped as u64;
                counters.write(bytemuck::bytes_of(&RayCounters::default()));
                tally.gpu_ns += match frame.timestamps {
                    Some(ts) => ts.elapsed_ns()?,
                    None => host_start.elapsed().as_secs_f64() * 1e9,
                };
                return Ok(());
            }
            // The driver cut loops short: this tile's image and counts are wrong.
            // Clear its counters (the GPU is idle after the fence; host writes
            // before the next submit are visible to it) and retry with fewer
            // samples per dispatch.
            tally.per_pass =
                workarounds::retry_with_fewer_samples(&self.ctx.info.name, tally.per_pass)?;
            tally.retries += 1;
            counters.write(bytemuck::bytes_of(&RayCounters::default()));
        }
    }
}

/// The specialization of one view of an uploaded scene. The projection is the one
/// choice a view makes (push constants carry the rest of the camera), and the AOVs one
/// of the frame. Jitter and the path stack were specialised to the upload's spp and
/// depth, which must therefore be these.
fn view_specialization(
    scene: &FlatScene,
    s: &RenderSettings,
    uploaded: &UploadedScene,
    aovs: bool,
) -> Result<Specialization> {
    let mut spec = uploaded.spec;
    spec.orthographic = scene.features.orthographic;
    spec.aovs = aovs;
    if (s.spp > 1, s.max_depth) != (uploaded.spp > 1, uploaded.max_depth) {
        bail!(
            "internal error: views of an uploaded scene must keep its spp and depth \
             (uploaded for {} spp, depth {}; asked for {} spp, depth {})",
            uploaded.spp,
            uploaded.max_depth,
            s.spp,
            s.max_depth
        );
    }
    Ok(spec)
}

/// What the tiles of a frame add up: ray counts, GPU time, and the samples per pass the
/// retries left.
#[derive(Default)]
struct TileTally {
    rays: RayCounts,
    gpu_ns: f64,
    per_pass: u32,
    retries: u32,
}

/// The buffers of one frame, each the size of its largest tile.
struct FrameBuffers {
    /// The shader writes device-local memory; a copy moves each tile to a host-visible
    /// buffer (on discrete GPUs, shader writes straight to host memory cross PCIe).
    output: Buffer,
    readback: Buffer,
    /// Counters are few and touched once per invocation: host-visible memory is fine,
    /// and the host zeroes them directly (host writes before a submit are visible to
    /// it without a barrier). One slot serves every tile: it is read and zeroed after
    /// each tile's fence.
    counters: Buffer,
    /// The AOVs (device-local, and their readback), when the frame asks for them: the
    /// same path as the pixels, for the same reasons.
    aovs: Option<(Buffer, Buffer)>,
}

impl FrameBuffers {
    fn new(
        ctx: &Arc<VulkanContext>,
        s: &RenderSettings,
        tiles: &[[u32; 4]],
        aovs: bool,
    ) -> Result<FrameBuffers> {
        let max_pixels = tiles
            .iter()
            .map(|t| t[2] as u64 * t[3] as u64)
            .max()
            .unwrap_or(1);
        let device_and_readback = |names: [&str; 2], bytes: u64| -> Result<(Buffer, Buffer)> {
            let device = Buffer::new(
                ctx,
                names[0],
                bytes,
                vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::GpuOnly,
            )?;
            let readback = Buffer::new(
                ctx,
                names[1],
                bytes,
                vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuToCpu,
            )?;
            Ok((device, readback))
        };
        let (output, readback) =
            device_and_readback(["tile output", "tile readback"], max_pixels * 16)?;
        let aovs = match aovs {
            false => None,
            true => {
                super::check_host_memory(s, super::aov::AOV_BYTES_PER_PIXEL, "the AOVs")?;
                let bytes = max_pixels * std::mem::size_of::<AovTexel>() as u64;
                Some(device_and_readback(
                    ["tile AOVs", "tile AOV readback"],
                    bytes,
                )?)
            }
        };
        let counter_bytes = std::mem::size_of::<RayCounters>() as u64;
        let mut counters = Buffer::new(
            ctx,
            "ray counters",
            counter_bytes,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        counters.write(&vec![0u8; counter_bytes as usize]);
        Ok(FrameBuffers {
            output,
            readback,
            counters,
            aovs,
        })
    }

    /// trace.comp's descriptor sets 0 and 1 for this frame on `scene`'s buffers.
    fn descriptor_sets(
        &self,
        pipeline: &ComputePipeline,
        scene: &SceneBuffers,
    ) -> Result<(DescriptorSet, DescriptorSet)> {
        let kernel = Kernel::Trace(0);
        let frame = |fill| {
            Resource::Buffer(match fill {
                Fill::TileOutput => &self.output,
                Fill::RayCounters => &self.counters,
                // Without AOVs the shader never writes their binding (the AOVS branch is
                // compiled out), but Vulkan wants every binding of the layout bound.
                Fill::TileAovs => self.aovs.as_ref().map_or(&scene.placeholder, |a| &a.0),
                other => panic!("trace.comp binds no {other:?}"),
            })
        };
        let set = DescriptorSet::with_resources(pipeline, 0, &scene.resources(kernel, 0, &frame))?;
        let detail =
            DescriptorSet::with_resources(pipeline, 1, &scene.resources(kernel, 1, &frame))?;
        Ok((set, detail))
    }
}

/// The image (and AOVs) a frame fills in, tile by tile.
struct FrameImage {
    pixels: Image,
    aovs: Option<Aovs>,
    /// How the AOV texels map to the files' values.
    to_file: Option<FileFrame>,
}

impl FrameImage {
    fn new(scene: &FlatScene, s: &RenderSettings, aovs: Option<&AovRequest>) -> Result<FrameImage> {
        let n_pixels = s.width as usize * s.height as usize;
        let mut pixels = Vec::new();
        pixels.try_reserve_exact(n_pixels).map_err(|_| {
            anyhow::anyhow!(
                "cannot allocate the {}x{} image in host memory",
                s.width,
                s.height
            )
        })?;
        pixels.resize(n_pixels, [0.0f32; 3]);
        Ok(FrameImage {
            pixels: Image {
                width: s.width,
                height: s.height,
                pixels,
            },
            aovs: match aovs {
                Some(req) => Some(Aovs::empty(s, req.channels)?),
                None => None,
            },
            to_file: aovs.map(|req| FileFrame::new(scene, req.frame)),
        })
    }

    /// Copies a rendered tile from the readback buffers into its place.
    fn copy_tile(&mut self, s: &RenderSettings, tile: &[u32; 4], buffers: &FrameBuffers) {
        let n = (tile[2] * tile[3]) as usize;
        let texels: &[[f32; 4]] = bytemuck::cast_slice(&buffers.readback.read()[..n * 16]);
        for ty in 0..tile[3] {
            for tx in 0..tile[2] {
                let t = texels[(ty * tile[2] + tx) as usize];
                self.pixels.pixels[((tile[1] + ty) * s.width + tile[0] + tx) as usize] =
                    [t[0], t[1], t[2]];
            }
        }
        if let (Some(out), Some((_, rb)), Some(to_file)) =
            (self.aovs.as_mut(), &buffers.aovs, &self.to_file)
        {
            let texels: &[AovTexel] =
                bytemuck::cast_slice(&rb.read()[..n * std::mem::size_of::<AovTexel>()]);
            for ty in 0..tile[3] {
                for tx in 0..tile[2] {
                    let t = &texels[(ty * tile[2] + tx) as usize];
                    out.pixels[((tile[1] + ty) * s.width + tile[0] + tx) as usize] =
                        to_file.pixel(t);
                }
            }
        }
    }
}

/// The parts [`FlatScene::repose`] changes (the BVH nodes, lights, instance records and
/// area lights), with their new bytes.
fn reposed_parts(scene: &FlatScene) -> [(ScenePart, &[u8]); 4] {
    [
        (ScenePart::Nodes, node_bytes(scene)),
        (ScenePart::Lights, bytemuck::cast_slice(&scene.lights)),
        (ScenePart::Instances, bytemuck::cast_slice(&scene.instances)),
        (
            ScenePart::AreaLights,
            bytemuck::cast_slice(&scene.area_lights),
        ),
    ]
}

/// A scene's buffers and textures on the device, uploaded once and rendered from for
/// every view of it (see [`GpuRenderer::upload`]).
pub struct UploadedScene {
    /// Boxed: an uploaded scene is moved around by value (held in an enum by the
    /// many-view loop), and its buffers are many handles and allocations.
    buffers: Box<SceneBuffers>,
    /// The byte sizes of the parts [`GpuRenderer::update_uploaded`] rewrites.
    sizes: HashMap<ScenePart, usize>,
    left_out: Vec<&'static str>,
    spec: Specialization,
    spp: u32,
    max_depth: u32,
    upload_ms: f64,
}

impl UploadedScene {
    /// How long the upload took.
    pub fn upload_ms(&self) -> f64 {
        self.upload_ms
    }
}

/// What every tile of a frame is recorded with.
struct Frame<'a> {
    pipeline: &'a ComputePipeline,
    set: &'a DescriptorSet,
    detail_set: &'a DescriptorSet,
    group: [u32; 2],
    timestamps: Option<&'a Timestamps>,
    output: &'a Buffer,
    readback: &'a Buffer,
    /// The tile's AOVs (binding 18) and their readback buffer, when asked for.
    aovs: Option<(&'a Buffer, &'a Buffer)>,
}

impl Frame<'_> {
    /// Records one tile: timestamps around its passes (one dispatch per `per_pass`
    /// samples), then the copy to the readback buffer.
    fn record_tile(
        &self,
        d: &ash::Device,
        cmd: vk::CommandBuffer,
        pc: &PushConstants,
        per_pass: u32,
    ) {
        let Frame {
            pipeline: p,
            set,
            detail_set,
            group,
            timestamps: ts,
            output,
            readback,
            aovs,
        } = *self;
        let bytes = pc.tile[2] as u64 * pc.tile[3] as u64 * 16;
        // SAFETY: recording into a command buffer in the recording state; every handle is
        // alive until the submission's fence has been waited on.
        unsafe {
            if let Some(ts) = ts {
                // Queries must be reset before they are written again.
                d.cmd_reset_query_pool(cmd, ts.pool, 0, 2);
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::TOP_OF_PIPE, ts.pool, 0);
            }
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, p.pipeline);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                p.layout,
                0,
                &[set.set, detail_set.set],
                &[],
            );
            for (first, count) in workarounds::passes(pc.spp, per_pass) {
                if first > 0 {
                    // Each pass reads the running sum the previous one wrote: order the
                    // passes' output accesses (compute write → compute read/write).
                    let between = [vk::MemoryBarrier::default()
                        .src_access_mask(vk::AccessFlags::SHADER_WRITE)
                        .dst_access_mask(
                            vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
                        )];
                    d.cmd_pipeline_barrier(
                        cmd,
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::DependencyFlags::empty(),
                        &between,
                        &[],
                        &[],
                    );
                }
                let pass = PushConstants {
                    sample_offset: first,
                    sample_count: count,
                    ..*pc
                };
                d.cmd_push_constants(
                    cmd,
                    p.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&pass),
                );
                d.cmd_dispatch(
                    cmd,
                    pc.tile[2].div_ceil(group[0]),
                    pc.tile[3].div_ceil(group[1]),
                    1,
                );
            }
            if let Some(ts) = ts {
                // BOTTOM_OF_PIPE: written once all prior work (the dispatch) has completed.
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, ts.pool, 1);
            }
            // Shader writes → transfer read of the output for the copy.
            let to_copy = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE)
                .dst_access_mask(vk::AccessFlags::TRANSFER_READ)];
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &to_copy,
                &[],
                &[],
            );
            d.cmd_copy_buffer(
                cmd,
                output.raw,
                readback.raw,
                &[vk::BufferCopy {
                    src_offset: 0,
                    dst_offset: 0,
                    size: bytes,
                }],
            );
            if let Some((aov, aov_readback)) = aovs {
                // The first pass wrote the AOVs; the barrier above (a global memory
                // barrier: every buffer's shader writes → transfer reads) covers them too.
                d.cmd_copy_buffer(
                    cmd,
                    aov.raw,
                    aov_readback.raw,
                    &[vk::BufferCopy {
                        src_offset: 0,
                        dst_offset: 0,
                        size: pc.tile[2] as u64
                            * pc.tile[3] as u64
                            * std::mem::size_of::<AovTexel>() as u64,
                    }],
                );
            }
            // Copy writes (pixels, AOVs) and the counters' atomics → host reads after the
            // fence. The fence wait alone does not make device writes visible to the host;
            // this barrier does.
            let to_host = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE | vk::AccessFlags::SHADER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ)];
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER | vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &to_host,
                &[],
                &[],
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spread_order_visits_every_tile_once_and_spreads_the_first_ones() {
        for n in [0, 1, 2, 3, 10, 64, 97, 1000, 4096] {
            let order: Vec<usize> = spread_order(n).collect();
            let mut sorted = order.clone();
            sorted.sort();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "n = {n}");
        }
        // The first tenth of 1000 tiles reaches into every tenth of the image.
        let first: Vec<usize> = spread_order(1000).take(100).collect();
        for decile in 0..10 {
            assert!(
                first.iter().any(|&i| i / 100 == decile),
                "decile {decile} unvisited"
            );
        }
    }

    #[test]
    fn tiles_cover_every_pixel_exactly_once() {
        for (w, h, spp, budget) in [
            (640, 480, 4, SAMPLES_PER_TILE),
            (1, 8192, 1, 1000),
            (8192, 1, 3, 5000),
            (37, 23, 7, 64),
            (1, 1, 1, 1),
        ] {
            let s = RenderSettings {
                width: w,
                height: h,
                spp,
                ..Default::default()
            };
            let mut covered = vec![0u8; (w * h) as usize];
            for t in tiles(&s, budget) {
                assert!(t[2] > 0 && t[3] > 0);
                for y in t[1]..t[1] + t[3] {
                    for x in t[0]..t[0] + t[2] {
                        covered[(y * w + x) as usize] += 1;
                    }
                }
            }
            assert!(covered.iter().all(|&c| c == 1), "{w}x{h} spp {spp}");
        }
    }
}
