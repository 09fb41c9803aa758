//! The `ashray` command line: `render`, `scenes`, `devices`, `bench`, `converge`,
//! `stability` and `verify`.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use serde_json::json;

use ashray::render::aov::{AovRequest, AovSet};
use ashray::render::control::{Cancel, Interrupted};
use ashray::render::gpu::GpuRenderer;
use ashray::render::{self, Integrator, RenderSettings, RenderStats};
use ashray::scene::gltf::GltfOptions;
use ashray::scene::{builtin, flatten::FlatScene, Scene};
use ashray::vk::{ContextOptions, VulkanContext};

mod batch_cmd;
mod bench;
mod compare_embree;
mod converge;
mod stability_cmd;
mod trace_timing;
mod verify;
mod views_cmd;

#[derive(Parser)]
#[command(
    name = "ashray",
    version,
    about = "A headless ray tracer on raw Vulkan compute"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to an image, or many views and frames of it.
    Render(Box<RenderArgs>),
    /// List the built-in scenes.
    Scenes,
    /// List the Vulkan devices and the properties that matter for compute.
    Devices {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Benchmark the GPU path against the CPU reference on the built-in scenes.
    Bench(bench::BenchArgs),
    /// Error against run time: sweep spp and depth, compare with a reference, plot.
    Converge(converge::ConvergeArgs),
    /// Numerical stability on stiff and extreme cases: every case of the report, GPU
    /// and CPU f32 against the f64 reference, with its bound.
    Stability(stability_cmd::StabilityArgs),
    /// Check a Vulkan device against the CPU reference: render scenes on both and
    /// compare with the tests' image metric.
    Verify(verify::VerifyArgs),
    /// Run a job file: many scenes, each with its views, settings and outputs, on one
    /// device; a failed task is reported and the rest still run.
    Batch(batch_cmd::BatchArgs),
}

#[derive(Args, Clone)]
pub struct DeviceArgs {
    /// Vulkan device: index from `ashray devices` or a name substring. `ashray batch`
    /// and `ashray bench` also take `all`; `ashray batch` a list (`0,1`), one worker
    /// per entry.
    #[arg(long, env = "ASHRAY_DEVICE")]
    pub device: Option<String>,
    /// Enable the Khronos validation layer and report its messages.
    #[arg(long, env = "ASHRAY_VALIDATE", value_parser = clap::builder::FalseyValueParser::new())]
    pub validate: bool,
}

#[derive(Args, Clone)]
struct RenderArgs {
    /// Scene: a glTF 2.0 file (`.gltf` or `.glb`), or `builtin:NAME` for a built-in scene
    /// (`ashray scenes` lists them) [default: builtin:cornell]
    #[arg(value_name = "SCENE")]
    scene: Option<String>,
    /// Output image: `.png` (8-bit sRGB) or `.exr` (linear float32 RGB).
    #[arg(short, long, default_value = "render.png")]
    output: PathBuf,
    /// Image width [default: 640, or from --height and the camera's aspect ratio (4:3 without one)]
    #[arg(long)]
    width: Option<u32>,
    /// Image height [default: from the width and the camera's aspect ratio (glTF
    /// aspectRatio, or xmag/ymag of an orthographic camera; 4:3 without one)]
    #[arg(long)]
    height: Option<u32>,
    /// Samples per pixel (1 = pixel centres, more = jittered anti-aliasing).
    #[arg(long, default_value_t = 4)]
    spp: u32,
    /// Reflection/refraction bounces after the camera ray (0 = direct light only).
    #[arg(long, default_value_t = 5)]
    max_depth: u32,
    /// Stop following a path whose throughput falls below this (Whitted only: the path
    /// tracer ends paths by Russian roulette, without bias).
    #[arg(long, default_value_t = DEFAULT_MIN_THROUGHPUT)]
    min_throughput: f32,
    /// Light transport: `whitted` (direct light, mirrors and glass) or `path` (global
    /// illumination by path tracing; docs/path-tracing.md).
    #[arg(long, value_enum, default_value_t = Integrator::Whitted)]
    integrator: Integrator,
    /// Seed of the sample positions.
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Samples of each shading point's lights with area (emissive spheres, quads and
    /// triangles), per pixel sample: more gives smoother soft shadows.
    #[arg(long, default_value_t = 4)]
    light_samples: u32,
    /// Exposure in stops for the PNG: values are scaled by 2^EV before the sRGB curve
    /// (EXR output stays unscaled linear radiance).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Override the camera's vertical field of view, in degrees.
    #[arg(long)]
    fov: Option<f32>,
    /// glTF: which scene of the file to render (default: its default scene).
    #[arg(long)]
    scene_index: Option<usize>,
    /// glTF: which camera to use, counted from 0 over the scene's camera nodes
    /// (default: the first; without one the scene's bounds are framed); a list such as
    /// `0,2,3` or `all` renders one image per camera (name the outputs with # or {view}).
    #[arg(long, value_name = "N|N,M,...|all")]
    camera: Option<String>,
    /// Render N views on a circle around the scene's bounds (per --elevation ring),
    /// all looking at its centre, +Y up; the first from +Z.
    #[arg(long, value_name = "N", conflicts_with_all = ["camera", "views"])]
    orbit: Option<usize>,
    /// With --orbit: the rings' elevations in degrees above the horizontal [default: 20]
    #[arg(
        long,
        value_name = "DEG[,DEG...]",
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "orbit"
    )]
    elevation: Vec<f32>,
    /// With --orbit: the distance from the centre as a multiple of the bounding radius
    /// [default: the bounding sphere just fits the vertical field of view]
    #[arg(long, requires = "orbit")]
    distance: Option<f32>,
    /// Render the views of a JSON file, in the scene file's coordinates: ashray's own
    /// (`{"views": [{"eye", "center", "up", "fov"} or {"camera_to_world", "fov"}]}`),
    /// nerfstudio's camera_path.json or a transforms.json (docs/batch.md).
    #[arg(long, value_name = "FILE", conflicts_with = "camera")]
    views: Option<PathBuf>,
    /// glTF animation: sample the clip at F frames per second, from its first keyframe
    /// to its last (one image per frame; # in the output name is the frame number).
    #[arg(long, value_name = "F")]
    fps: Option<f32>,
    /// glTF animation: the frames START..END (both included) at --fps (default 24),
    /// frame 0 at the clip's first keyframe.
    #[arg(long, value_name = "START..END", conflicts_with = "times")]
    frames: Option<String>,
    /// glTF animation: sample at these times, in seconds.
    #[arg(
        long,
        value_name = "T[,T...]",
        value_delimiter = ',',
        conflicts_with = "fps"
    )]
    times: Vec<f32>,
    /// glTF animation: which animation to play (default: all of them together).
    #[arg(long, value_name = "N")]
    animation: Option<usize>,
    /// Also write the views' camera poses and intrinsics as a transforms.json
    /// (instant-ngp / nerfstudio convention) to this path.
    #[arg(long, value_name = "PATH")]
    transforms: Option<PathBuf>,
    /// Skip views whose output already exists (to resume a run that was stopped).
    #[arg(long, visible_alias = "resume")]
    skip_existing: bool,
    /// Render only every N-th view starting at I (0-based): shard I of N of a job split
    /// over processes. Without it, read from Slurm's SLURM_ARRAY_TASK_ID/COUNT or
    /// Kubernetes' JOB_COMPLETION_INDEX with ASHRAY_SHARD_COUNT.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Stop at the first view that fails (by default the others are still rendered and
    /// the exit status says that some failed).
    #[arg(long)]
    fail_fast: bool,
    /// Append one JSON line per finished view to this file (stderr gets them too when
    /// it is not a terminal).
    #[arg(long, value_name = "FILE.jsonl")]
    log: Option<PathBuf>,
    /// glTF: add a point light just above the camera even if the scene has lights (by
    /// default one is added only when the scene has no light that shading samples).
    #[arg(long)]
    headlight: bool,
    /// glTF: a folder besides the scene's own that its buffer and image URIs may name
    /// files in (repeatable). Without it, a URI that resolves outside the scene's folder
    /// (by `..`, an absolute path or a symlink) is refused.
    #[arg(long, value_name = "DIR")]
    asset_root: Vec<std::path::PathBuf>,
    /// Render with the CPU reference instead of Vulkan.
    #[arg(long)]
    cpu: bool,
    /// BVH layout to traverse: `binary` (2 children per node) or `wide` (4, collapsed
    /// from the binary tree) [default: wide with --cpu; binary on the GPU path, where
    /// the wide traversal measured slower on lavapipe (docs/throughput.md)]
    #[arg(long, value_enum, env = "ASHRAY_BVH")]
    bvh: Option<ashray::bvh::BvhLayout>,
    /// Build the BVH with spatial splits (SBVH): large triangles are cut where that
    /// lowers the tree's cost. Slower to build, faster to trace in scenes with large
    /// triangles among small ones (rooms, floors); see docs/throughput.md.
    #[arg(long, env = "ASHRAY_SPATIAL_SPLITS", value_parser = clap::builder::FalseyValueParser::new())]
    spatial_splits: bool,
    /// With --cpu: the reference in double precision (the ground truth of the
    /// stability report; the same scene, BVH and random numbers).
    #[arg(long, requires = "cpu")]
    f64: bool,
    #[command(flatten)]
    dev: DeviceArgs,
    /// Also write auxiliary outputs of each pixel's centre ray (its first hit): a comma
    /// list of depth, distance, normal, albedo, position, instance, material, mask, or
    /// `all`. They go to NAME.aov.exr beside a PNG, or into the image when -o is .exr
    /// (docs/aov.md).
    #[arg(long, value_name = "LIST")]
    aov: Option<String>,
    /// Print one JSON object on stdout instead of the human summary.
    #[arg(long)]
    json: bool,
    /// List the scene features detected and what the renderer left out for them.
    #[arg(long)]
    explain: bool,
    /// Use the full pipeline (every feature compiled in) instead of one specialised to
    /// the scene.
    #[arg(long)]
    full_pipeline: bool,
    /// Do not read or write the on-disk pipeline cache.
    #[arg(long)]
    no_cache: bool,
}

/// Resolves the SCENE argument: a built-in scene or a glTF file. Returns the scene
/// and the loader's warnings (what was ignored or approximated).
pub fn load_scene(arg: Option<&str>, opts: &GltfOptions) -> Result<(Scene, Vec<String>)> {
    let input = load_input(arg, opts)?;
    Ok((input.scene, input.warnings))
}

/// A loaded scene with what many-view renders need besides: the file's cameras and how
/// its coordinates map to the scene's.
pub struct Input {
    pub scene: Scene,
    pub warnings: Vec<String>,
    pub cameras: Vec<ashray::scene::gltf::FileCamera>,
    pub frame: ashray::scene::WorldFrame,
    /// The animations' time span (seconds), when the file has any.
    pub clip: Option<(f32, f32)>,
    /// The scene already flattened, its BVH built (by `ashray batch`'s loader thread,
    /// while the device renders the task before); `None`: not yet.
    pub flat: Option<ashray::scene::flatten::FlatScene>,
}

impl Input {
    fn builtin(scene: Scene) -> Input {
        Input {
            scene,
            warnings: Vec::new(),
            cameras: Vec::new(),
            frame: Default::default(),
            clip: None,
            flat: None,
        }
    }
}

/// As [`load_scene`], keeping the file's cameras and coordinate frame.
pub fn load_input(arg: Option<&str>, opts: &GltfOptions) -> Result<Input> {
    match arg {
        None => Ok(Input::builtin(builtin::by_name(builtin::DEFAULT)?)),
        Some(s) => match s.strip_prefix("builtin:") {
            Some(name) => Ok(Input::builtin(builtin::by_name(name)?)),
            None if builtin::BUILTINS.iter().any(|b| b.0 == s) => {
                bail!("'{s}' is a built-in scene: write it as builtin:{s}")
            }
            None if s.is_empty() => {
                bail!("no scene given: the SCENE argument is empty (a glTF file, or builtin:NAME)")
            }
            None => {
                let path = std::path::Path::new(s);
                if !path.exists() {
                    bail!("{s}: no such file (built-in scenes are named builtin:NAME; see `ashray scenes`)");
                }
                let ext = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase);
                match ext.as_deref() {
                    Some("gltf" | "glb") => {
                        let loaded = ashray::scene::gltf::load(path, opts)?;
                        Ok(Input {
                            scene: loaded.scene,
                            warnings: loaded.warnings,
                            cameras: loaded.cameras,
                            frame: loaded.frame,
                            clip: loaded.clip,
                            flat: None,
                        })
                    }
                    _ => bail!("{s}: unknown scene format; ashray reads glTF 2.0 (.gltf, .glb)"),
                }
            }
        },
    }
}

/// The image size from --width/--height and the camera's aspect ratio (width/height,
/// 4:3 when the scene has none): a side not given follows from the other and the
/// ratio; neither given: 640 wide.
fn image_size(width: Option<u32>, height: Option<u32>, aspect: Option<f32>) -> (u32, u32) {
    let r = aspect
        .filter(|r| r.is_finite() && *r > 0.0)
        .unwrap_or(4.0 / 3.0);
    let from = |x: u32, r: f32| ((x as f64 * r as f64).round() as u32).max(1);
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, from(w, 1.0 / r)),
        (None, Some(h)) => (from(h, r), h),
        (None, None) => (640, from(640, 1.0 / r)),
    }
}

/// The glTF loader's options from the render options (the rest pose: frames of an
/// animation set `time` themselves).
fn gltf_options(a: &RenderArgs, pick: &views_cmd::CameraPick) -> GltfOptions {
    GltfOptions {
        scene_index: a.scene_index,
        camera: pick.first(),
        headlight: a.headlight,
        asset_roots: a.asset_root.clone(),
        time: None,
        animation: a.animation,
        frames_follow: a.fps.is_some() || a.frames.is_some() || !a.times.is_empty(),
        world: None,
        reuse_textures: None,
    }
}

/// The options that only a glTF file has a use for are refused on a built-in scene.
fn check_gltf_only_flags(a: &RenderArgs) -> Result<()> {
    if a.scene.as_deref().is_none_or(|s| s.starts_with("builtin:"))
        && (a.scene_index.is_some()
            || a.camera.is_some()
            || a.headlight
            || !a.asset_root.is_empty())
    {
        bail!(
            "--scene-index, --camera, --headlight and --asset-root apply to glTF files, not to built-in scenes"
        );
    }
    Ok(())
}

/// `--aov LIST`, parsed (`None` without it): a bad name is refused before anything loads.
fn aov_set(a: &RenderArgs) -> Result<Option<AovSet>> {
    a.aov
        .as_deref()
        .map(AovSet::parse)
        .transpose()
        .map_err(anyhow::Error::msg)
}

/// `--exposure` is a finite number of stops in [-64, 64].
fn check_exposure(exposure: f32) -> Result<()> {
    if !exposure.is_finite() || exposure.abs() > 64.0 {
        bail!("--exposure {exposure} is invalid: use a finite number of stops in [-64, 64]");
    }
    Ok(())
}

/// Says which of the flags given mean nothing to the CPU reference, rather than drop
/// them silently.
fn warn_gpu_only_flags(a: &RenderArgs) {
    let gpu_only: Vec<&str> = [
        (a.dev.device.is_some(), "--device"),
        (a.dev.validate, "--validate"),
        (a.full_pipeline, "--full-pipeline"),
        (a.no_cache, "--no-cache"),
    ]
    .into_iter()
    .filter_map(|(set, name)| set.then_some(name))
    .collect();
    if !gpu_only.is_empty() {
        eprintln!(
            "warning: {} ignored: --cpu renders with the CPU reference",
            gpu_only.join(", ")
        );
    }
}

/// The default of `--min-throughput`.
const DEFAULT_MIN_THROUGHPUT: f32 = 1e-3;

/// Says which flags the chosen integrator does not use.
fn warn_integrator_flags(a: &RenderArgs) {
    if a.integrator == Integrator::Path && a.min_throughput != DEFAULT_MIN_THROUGHPUT {
        eprintln!(
            "warning: --min-throughput ignored: the path tracer ends paths by Russian roulette"
        );
    }
}

fn render_cmd(a: &RenderArgs) -> Result<()> {
    check_exposure(a.exposure)?;
    warn_integrator_flags(a);
    let camera_pick = views_cmd::CameraPick::parse(a.camera.as_deref())?;
    let aov_set = aov_set(a)?;
    let input = load_input(a.scene.as_deref(), &gltf_options(a, &camera_pick))?;
    if views_cmd::many_views(a, &camera_pick) {
        return views_cmd::render_views(a, input, &camera_pick);
    }
    let Input {
        mut scene,
        warnings,
        frame: world_frame,
        ..
    } = input;
    let aov_request = aov_set.map(|set| AovRequest::new(set, world_frame));
    check_gltf_only_flags(a)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if let Some(fov) = a.fov {
        if scene.camera.ortho_half_height.is_some() {
            bail!("--fov does not apply: the scene's camera is orthographic");
        }
        scene.camera.fovy_deg = fov;
    }
    if a.cpu {
        warn_gpu_only_flags(a);
    }
    let (width, height) = image_size(a.width, a.height, scene.aspect_ratio);
    if let (Some(w), Some(h), Some(r)) = (a.width, a.height, scene.aspect_ratio) {
        if ((w as f32 / h as f32) / r - 1.0).abs() > 0.01 {
            eprintln!(
                "warning: the camera's aspect ratio {r} differs from --width/--height ({w}x{h}): the vertical field of view is kept, the horizontal one follows the image"
            );
        }
    }
    let settings = RenderSettings {
        width,
        height,
        spp: a.spp,
        max_depth: a.max_depth,
        min_throughput: a.min_throughput,
        seed: a.seed,
        light_samples: a.light_samples,
        integrator: a.integrator,
    };
    settings.validate()?;
    // Check the camera before building anything.
    scene
        .camera
        .basis(settings.width, settings.height)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.scene.as_deref().unwrap_or(builtin::DEFAULT)))?;
    // Check the output before rendering, not after: its format, and that the target
    // can be written (kind of file, folder accepting a new file).
    let format = ashray::output::Format::of(&a.output)?;
    ashray::output::check_writable(&a.output)?;
    // The AOVs' own file, beside the image (or `None`: inside the EXR image).
    let aov_path = aov_request
        .as_ref()
        .and_then(|_| ashray::output::aov_path(&a.output));
    if let Some(p) = &aov_path {
        ashray::output::check_writable(p)?;
    }
    // The largest images hold gigabytes on the host: say so before allocating. Per
    // pixel: the renderer's image, the f64 reference's conversion to f32, and what the
    // encoder holds (the 8-bit copy for PNG; the float copy and the encoder's own
    // buffers for EXR).
    let frame = if a.cpu {
        render::cpu_bytes_per_pixel(a.f64) + if a.f64 { 12 } else { 0 }
    } else {
        render::GPU_BYTES_PER_PIXEL
    };
    let encode = match format {
        ashray::output::Format::Png => 3,
        ashray::output::Format::Exr => 24,
    };
    let aov_bytes = if aov_request.is_some() {
        render::aov::AOV_BYTES_PER_PIXEL
    } else {
        0
    };
    render::check_host_memory(
        &settings,
        frame + encode + aov_bytes,
        "the image and its encoding",
    )?;
    // The device first, so that a scene too large for it is refused before the BVH
    // build rather than after.
    let mut gpu_ctx = if a.cpu {
        None
    } else {
        let ctx = context_for(&a.dev)?;
        ashray::render::gpu::check_scene_fits(&ctx.info, &scene)?;
        Some(ctx)
    };
    let mut flat = FlatScene::from_scene_with(&scene, &flatten_options(a))?;
    use_bvh(&mut flat, a.bvh, a.cpu);

    // Ctrl-C (SIGINT), SIGTERM (what `kill`, `timeout` and batch schedulers send) and
    // SIGHUP stop the render between units of work (tiles on the GPU, pixels on the
    // CPU); the error path tears Vulkan down and writes nothing. A second signal exits
    // at once (the output is still never half-written: it is renamed into place whole).
    let cancel = interrupt_handler();

    // wall_ms covers upload, pipeline creation, dispatches and readback; not device
    // creation (about a second on some drivers, and not part of rendering a frame).
    let mut cpu_driver_only = false;
    let (image, aovs, stats, timings, messages, wall_ms) = if a.cpu {
        let wall = Instant::now();
        let (img, aovs, st) =
            render::render_cpu_image(&flat, &settings, a.f64, aov_request.as_ref(), &cancel, true)?;
        (
            img,
            aovs,
            st,
            None,
            None,
            wall.elapsed().as_secs_f64() * 1e3,
        )
    } else {
        let ctx = gpu_ctx.take().expect("created above for the GPU path");
        cpu_driver_only = ctx.only_cpu_devices;
        let messages = ctx.messages();
        let mut r = if a.no_cache {
            GpuRenderer::new(ctx)?
        } else {
            GpuRenderer::with_disk_cache(ctx)?
        };
        r.progress = true;
        r.cancel = cancel.clone();
        r.specialize = !a.full_pipeline;
        let wall = Instant::now();
        let (img, aovs, st, t) = r.render_with_aovs(&flat, &settings, aov_request.as_ref())?;
        let wall_ms = wall.elapsed().as_secs_f64() * 1e3;
        // Tear the context down before counting validation messages, so that messages
        // from destruction count too.
        drop(r);
        (
            img,
            aovs,
            st,
            Some(t),
            a.dev.validate.then_some(messages),
            wall_ms,
        )
    };
    if let Some(bad) = image
        .pixels
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        bail!(
            "{}: internal error: pixel {bad} is not finite; please report this scene and settings",
            a.scene.as_deref().unwrap_or(builtin::DEFAULT)
        );
    }
    // An interrupt that came after the last tile still means: no output.
    cancel.check()?;
    ashray::output::write_image_and_aovs(&image, aovs.as_ref(), &a.output, a.exposure)?;
    let validation = messages
        .as_ref()
        .map(|m| m.lock().map(|m| m.len()).unwrap_or(0));
    let summary = Summary {
        timings,
        wall_ms,
        validation,
        warnings: &warnings,
        cpu_driver_only,
        aovs: aov_request.map(|r| {
            let path = aov_path.clone().unwrap_or_else(|| a.output.clone());
            (r.channels, path)
        }),
    };
    print_summary(a, &scene, &flat, &settings, &stats, summary);
    match &messages {
        Some(m) => check_validation(m, true),
        None => Ok(()),
    }
}

fn mrays(stats: &RenderStats) -> f64 {
    stats.rays.total() as f64 / (stats.gpu_ms * 1e3).max(1e-9)
}

/// Printed once in the summary when the only Vulkan devices are CPU implementations:
/// measured with `ashray bench` and `ashray render` on a 2-core machine with lavapipe
/// (see the README's "Benchmarks").
const CPU_DRIVER_NOTE: &str = "the only Vulkan device here is a CPU driver: `--cpu` (the CPU \
     reference) renders the same image faster on these cores (measured with lavapipe on 2 \
     cores: 1.1-3.0x faster on every built-in scene in `ashray bench`, 1.5x on the default \
     render)";

/// What the render produced besides the image and its statistics.
struct Summary<'a> {
    timings: Option<render::gpu::GpuReport>,
    wall_ms: f64,
    validation: Option<usize>,
    warnings: &'a [String],
    /// Rendered through Vulkan, and every Vulkan device here is a CPU driver.
    cpu_driver_only: bool,
    /// The AOVs written, and where.
    aovs: Option<(AovSet, PathBuf)>,
}

fn print_summary(
    a: &RenderArgs,
    scene: &Scene,
    flat: &FlatScene,
    s: &RenderSettings,
    st: &RenderStats,
    sum: Summary,
) {
    if a.json {
        println!("{}", summary_json(a, scene, flat, s, st, &sum));
    } else {
        print_summary_text(a, scene, flat, s, st, &sum);
    }
}

/// The summary as one JSON object (`--json`).
fn summary_json(
    a: &RenderArgs,
    scene: &Scene,
    flat: &FlatScene,
    s: &RenderSettings,
    st: &RenderStats,
    sum: &Summary,
) -> serde_json::Value {
    let Summary {
        timings,
        wall_ms,
        validation,
        warnings,
        cpu_driver_only,
        aovs,
    } = sum;
    let b = &flat.bvh_stats;
    let (_, absent) = flat.features.describe();
    let left_out = timings.as_ref().map(|t| t.specialization.left_out());
    json!({
        "scene": scene.name,
        "output": a.output,
        "device": st.device,
        "backend": if a.f64 { "cpu-f64" } else if a.cpu { "cpu" } else { "vulkan" },
        "width": s.width,
        "height": s.height,
        "spp": s.spp,
        "max_depth": s.max_depth,
        "min_throughput": s.min_throughput,
        "integrator": s.integrator,
        "seed": s.seed,
        "light_samples": s.light_samples,
        "gpu_ms": st.gpu_ms,
        "gpu_timing": st.timing,
        "wall_ms": wall_ms,
        "upload_ms": timings.as_ref().map(|t| t.upload_ms),
        "pipeline_ms": timings.as_ref().map(|t| t.pipeline_ms),
        "features": flat.features,
        "features_absent": absent,
        "specialization": timings.as_ref().map(|t| t.specialization),
        "left_out": {
            "code": left_out,
            "buffers": timings.as_ref().map(|t| &t.buffers_left_out),
        },
        "tiles": st.tiles,
        "samples_per_pass": st.samples_per_pass,
        "tile_retries": st.retries,
        "rays": {
            "primary": st.rays.primary,
            "shadow": st.rays.shadow,
            "secondary": st.rays.secondary,
            "total": st.rays.total(),
            "dropped_children": st.rays.dropped,
        },
        "mrays_per_s": mrays(st),
        "scene_bytes": flat.gpu_bytes(),
        "instances": flat.instances.len(),
        "blas": flat.blas_stats,
        "bvh": {
            "nodes": b.nodes,
            "leaves": b.leaves,
            "depth": b.depth,
            "sah_cost": b.sah_cost,
            "build_ms": b.build_ms,
            "primitives": b.primitives,
            "references": b.references,
            "layout": flat.bvh_layout(),
            "wide_nodes": b.wide_nodes,
            "collapse_ms": b.collapse_ms,
            "traversal_stack": flat.traversal_stack(),
        },
        "validation_messages": validation,
        "warnings": warnings,
        "cpu_driver_only": cpu_driver_only,
        "aov": aovs.as_ref().map(|(set, path)| json!({
            "outputs": set.iter().map(|a| a.name()).collect::<Vec<_>>(),
            "channels": set.channels().map(|c| c.0).collect::<Vec<_>>(),
            "file": path,
        })),
    })
}

/// The summary for a person: a line per topic, `--explain` adding what the scene uses
/// and what the specialised pipeline leaves out.
fn print_summary_text(
    a: &RenderArgs,
    scene: &Scene,
    flat: &FlatScene,
    s: &RenderSettings,
    st: &RenderStats,
    sum: &Summary,
) {
    let Summary {
        timings,
        wall_ms,
        validation,
        cpu_driver_only,
        aovs,
        ..
    } = sum;
    let b = &flat.bvh_stats;
    println!(
        "scene   {} ({} triangles, {} spheres, {} planes, {} light(s))",
        scene.name,
        scene.triangle_count(),
        scene.spheres.len(),
        scene.planes.len(),
        scene.lights.len()
    );
    println!("device  {}", st.device);
    if *cpu_driver_only {
        println!("note    {CPU_DRIVER_NOTE}");
    }
    println!(
        "image   {}x{}, {} spp, max depth {} -> {}",
        s.width,
        s.height,
        s.spp,
        s.max_depth,
        a.output.display()
    );
    if let Some((set, path)) = &aovs {
        println!("aov     {set} -> {}", path.display());
    }
    println!(
        "bvh     {} nodes, {} leaves, depth {}, SAH cost {:.2}, built in {:.2} ms",
        b.nodes, b.leaves, b.depth, b.sah_cost, b.build_ms
    );
    if b.references > b.primitives {
        println!(
            "        spatial splits: {} leaf entries for {} primitives",
            b.references, b.primitives
        );
    }
    if flat.bvh_layout() == ashray::bvh::BvhLayout::Wide {
        println!(
            "        traversed as a wide BVH: {} 4-child nodes, collapsed in {:.2} ms; \
             traversal stack {}",
            b.wide_nodes,
            b.collapse_ms,
            flat.traversal_stack()
        );
    }
    if let Some(bl) = &flat.blas_stats {
        println!(
            "        {} instances of {} unique triangles ({} bottom-level nodes); scene data {:.2} MB",
            flat.instances.len(),
            bl.primitives,
            bl.nodes,
            flat.gpu_bytes() as f64 / 1e6
        );
    }
    let source = match st.timing {
        render::TimingSource::Timestamps => "GPU timestamps",
        render::TimingSource::HostFallback => "host timing: device has no compute timestamps",
        render::TimingSource::Cpu => "CPU reference",
    };
    println!(
        "time    {:.2} ms render ({source}, {} tile{}), {:.2} ms wall",
        st.gpu_ms,
        st.tiles,
        if st.tiles == 1 { "" } else { "s" },
        wall_ms
    );
    if let Some(t) = &timings {
        println!(
            "        upload {:.2} ms, pipeline creation {:.2} ms",
            t.upload_ms, t.pipeline_ms
        );
    }
    if a.explain {
        print_explain(flat, s, timings.as_ref());
    }
    println!(
        "rays    {} total: {} primary, {} shadow, {} secondary",
        st.rays.total(),
        st.rays.primary,
        st.rays.shadow,
        st.rays.secondary
    );
    if st.rays.dropped > 0 {
        println!(
            "warning {} reflection/refraction rays dropped: the path stack was full",
            st.rays.dropped
        );
    }
    println!("speed   {:.2} Mrays/s", mrays(st));
    if let Some(n) = validation {
        println!("valid.  {n} validation message(s)");
    }
}

/// `--explain`: the features the scene uses and lacks, and what the GPU pipeline left
/// out (code paths and buffers) for it.
fn print_explain(flat: &FlatScene, s: &RenderSettings, timings: Option<&render::gpu::GpuReport>) {
    let (features, absent) = flat.features.describe();
    println!("uses    {}", features.join(", "));
    println!(
        "absent  {}",
        if absent.is_empty() {
            "-".into()
        } else {
            absent.join(", ")
        }
    );
    if let Some(t) = timings {
        let code = t.specialization.left_out();
        println!(
            "left out (code)    {}",
            if code.is_empty() {
                "-".into()
            } else {
                code.join(", ")
            }
        );
        let bufs = &t.buffers_left_out;
        println!(
            "left out (buffers) {}",
            if bufs.is_empty() {
                "-".into()
            } else {
                bufs.join(", ")
            }
        );
        if t.specialization.stack_size > 0 {
            println!(
                "path stack         {} entries (glass at max depth {})",
                t.specialization.stack_size, s.max_depth
            );
        }
    } else {
        println!("(the CPU reference runs every code path; --explain lists what the GPU path leaves out)");
    }
}

fn devices_cmd(json_out: bool) -> Result<()> {
    let devices = VulkanContext::list_devices()?;
    if json_out {
        println!("{}", serde_json::to_string_pretty(&devices)?);
        return Ok(());
    }
    if devices.is_empty() {
        println!("no Vulkan devices. {}", ashray::vk::devices::INSTALL_HINT);
    }
    for d in &devices {
        println!("{}: {} ({})", d.index, d.name, d.device_type);
        println!("   driver       {} — {}", d.driver_name, d.driver_info);
        println!(
            "   Vulkan       {}   vendor {:#06x} device {:#06x}",
            d.api_version, d.vendor_id, d.device_id
        );
        println!("   subgroup     {} lanes", d.subgroup_size);
        println!(
            "   workgroups   ≤ {} invocations, ≤ {:?} groups",
            d.max_workgroup_invocations, d.max_workgroup_count
        );
        println!(
            "   buffers      storage range ≤ {} MiB, push constants ≤ {} B",
            d.max_storage_buffer_range / (1 << 20),
            d.max_push_constants_size
        );
        println!(
            "   memory       {} MiB device-local heap{}",
            d.device_local_bytes >> 20,
            match d.device_local_budget {
                Some(b) => format!(", {} MiB free by its budget", b >> 20),
                None => ", no VK_EXT_memory_budget".into(),
            }
        );
        println!(
            "   timestamps   {}",
            if d.timestamps {
                format!(
                    "yes, {} ns/tick, {} valid bits",
                    d.timestamp_period_ns, d.timestamp_valid_bits
                )
            } else {
                "no (GPU time falls back to host timing)".into()
            }
        );
        if let Err(e) = ashray::vk::devices::usable(d) {
            println!("   UNUSABLE     {e}");
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render_cmd(a),
        Command::Scenes => {
            for (name, desc, _) in builtin::BUILTINS {
                let mark = if *name == builtin::DEFAULT {
                    " (default)"
                } else {
                    ""
                };
                println!("builtin:{name:<10} {desc}{mark}");
            }
            Ok(())
        }
        Command::Devices { json } => devices_cmd(*json),
        Command::Bench(b) => bench::run(b),
        Command::Converge(c) => converge::run(c),
        Command::Stability(c) => stability_cmd::run(c),
        Command::Verify(v) => verify::run(v),
        Command::Batch(b) => batch_cmd::batch_cmd(b),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if interrupted(&e) => {
            eprintln!("error: {e:#}; no output was written");
            ExitCode::from(INTERRUPTED_EXIT as u8)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A [`Cancel`] set by the first Ctrl-C, SIGTERM or SIGHUP; a second one a moment
/// later exits at once.
pub fn interrupt_handler() -> Cancel {
    let cancel = Cancel::new();
    {
        let cancel = cancel.clone();
        let mut first: Option<Instant> = None;
        let handler = ctrlc::set_handler(move || match first {
            // One keypress can arrive twice (to the process and to its group, as
            // `timeout -s INT` sends it): only a second interrupt a moment later counts.
            Some(t) if t.elapsed().as_secs_f64() > 0.5 => {
                eprintln!("interrupted again: exiting now");
                std::process::exit(INTERRUPTED_EXIT);
            }
            Some(_) => {}
            None => {
                first = Some(Instant::now());
                eprintln!("interrupted: stopping the render (interrupt again to exit at once)");
                cancel.cancel();
            }
        });
        if let Err(e) = handler {
            eprintln!("warning: Ctrl-C and SIGTERM will not stop the render cleanly: {e}");
        }
    }
    cancel
}

/// The exit status of a run stopped by Ctrl-C, SIGTERM or SIGHUP: 128 + SIGINT, as
/// shells report Ctrl-C (the handler cannot tell the three signals apart).
const INTERRUPTED_EXIT: i32 = 130;

/// Whether `e` is (or wraps) a render stopped through its [`Cancel`].
fn interrupted(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<Interrupted>().is_some()
            || matches!(
                c.downcast_ref::<render::RenderError>(),
                Some(render::RenderError::Interrupted(_))
            )
    })
}

/// The BVH layout a path traverses unless `--bvh` names one: the wide BVH on the CPU
/// reference, the binary one on the GPU path (on lavapipe the two trace view rays about
/// as fast, and whole renders are no faster with the wide one; no GPU has measured it
/// yet; see docs/throughput.md).
pub fn default_bvh(cpu: bool) -> ashray::bvh::BvhLayout {
    match cpu {
        true => ashray::bvh::BvhLayout::Wide,
        false => ashray::bvh::BvhLayout::Binary,
    }
}

/// How `render` (and each view and batch task, which share its options) flattens a
/// scene.
pub(crate) fn flatten_options(a: &RenderArgs) -> ashray::scene::flatten::FlattenOptions {
    ashray::scene::flatten::FlattenOptions {
        spatial_splits: a.spatial_splits,
    }
}

/// Gives `flat` the requested layout (or the path's default), saying so when the wide
/// tree asked for is not possible.
pub fn use_bvh(flat: &mut FlatScene, asked: Option<ashray::bvh::BvhLayout>, cpu: bool) {
    let want = asked.unwrap_or(default_bvh(cpu));
    let got = flat.set_bvh(want);
    if got != want {
        eprintln!(
            "warning: --bvh wide: the wide tree of this scene could need more than {} \
             traversal-stack entries, or has a leaf too large for a stack entry (at least \
             {} primitives); the binary BVH is traversed instead",
            ashray::interface::BVH_STACK_SIZE,
            1u32 << (32 - ashray::interface::WIDE_LEAF_SHIFT)
        );
    }
}

/// Fails when validation was on and the layer reported anything (after teardown).
pub fn check_validation(messages: &ashray::vk::Messages, validate: bool) -> Result<()> {
    check_validation_since(messages, 0, validate).map(|_| ())
}

/// As [`check_validation`], counting only the messages after the first `seen`; returns
/// how many messages there are in all (the `seen` of the next check).
pub fn check_validation_since(
    messages: &ashray::vk::Messages,
    seen: usize,
    validate: bool,
) -> Result<usize> {
    let total = messages.lock().map(|m| m.len()).unwrap_or(0);
    let n = total.saturating_sub(seen);
    if validate && n > 0 {
        bail!("the validation layer reported {n} message(s) (printed above)");
    }
    Ok(total)
}

pub fn context_for(dev: &DeviceArgs) -> Result<std::sync::Arc<VulkanContext>> {
    if let Some(sel) = dev.device.as_deref() {
        if sel.trim().eq_ignore_ascii_case("all") || sel.contains(',') {
            bail!(
                "--device {sel}: several devices take the tasks of `ashray batch`; this command \
                 runs on one (give its index or name, or split the views with --shard, one \
                 process per device)"
            );
        }
    }
    VulkanContext::new(&ContextOptions {
        validate: dev.validate,
        device: dev.device.clone(),
        ..Default::default()
    })
    .context("creating the Vulkan context")
}
