//! `ashray bench`: a compute-throughput benchmark. A fixed, versioned suite (the
//! built-in scenes; glTF files can be added by path) rendered on each chosen device and
//! with the CPU reference in the same run, medians over timed runs after warm-up; the
//! specialised pipeline against the full one; and scaling in pixels and triangles.
use std::path::PathBuf;

use anyhow::{bail, ensure, Result};
use clap::Args;
use serde::Serialize;

use ashray::compare::srgb_diff;
use ashray::render::gpu::GpuRenderer;
use ashray::render::specialize::Specialization;
use ashray::render::{self, RenderSettings, TimingSource};
use ashray::scene::{builtin, flatten::FlatScene, Scene};
use ashray::vk::{devices::DeviceInfo, ContextOptions, PipelineCache, VulkanContext};

/// Version of the default suite: scenes, settings and columns. Bump it when any of them
/// changes, so that numbers from different machines are only compared like for like.
/// /3: the Cornell box is lit by its lamp (an area light), the ladder and glass scenes
/// joined the suite, 4 light samples per shading point.
pub const SUITE_VERSION: &str = "ashray-bench/3";

#[derive(Args)]
pub struct BenchArgs {
    /// Comma-separated scenes: built-in names (`cornell` or `builtin:cornell`) or glTF
    /// files, e.g. models/bunny.glb (default: every built-in scene).
    #[arg(long, value_delimiter = ',')]
    scenes: Vec<String>,
    #[arg(long, default_value_t = 320)]
    width: u32,
    #[arg(long, default_value_t = 240)]
    height: u32,
    #[arg(long, default_value_t = 1)]
    spp: u32,
    #[arg(long, default_value_t = 5)]
    max_depth: u32,
    /// Area-light samples per shading point.
    #[arg(long, default_value_t = 4)]
    light_samples: u32,
    /// Timed runs per scene and path (median and spread are reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Untimed warm-up runs before the timed ones.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Vulkan device: index, name substring, or `all` (default: the best one).
    #[arg(long, env = "ASHRAY_DEVICE")]
    device: Option<String>,
    /// Enable the Khronos validation layer.
    #[arg(long, env = "ASHRAY_VALIDATE", value_parser = clap::builder::FalseyValueParser::new())]
    validate: bool,
    /// Skip the CPU reference.
    #[arg(long)]
    no_cpu: bool,
    /// Skip the pixel and triangle scaling runs.
    #[arg(long)]
    no_scaling: bool,
    /// Also measure, per scene, the cost of compiling each left-out feature back in.
    #[arg(long)]
    features: bool,
    /// Write the full results as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the tables as Markdown.
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Instead of the suite: time traversal alone on each scene's view rays (camera
    /// rays plus one shadow ray per hit) on the CPU and GPU paths, and Embree 3 on the
    /// same rays (compiles benches/embree_trace.c; needs `libembree-dev` and `cc`).
    #[arg(long, conflicts_with = "view_rays")]
    compare_embree: bool,
    /// Instead of the suite: time traversal alone on each scene's view rays, as
    /// `--compare-embree` does on ashray's side, without Embree: the CPU reference
    /// (unless `--no-cpu`) and the GPU path, both BVH layouts, Mrays/s of primary and
    /// shadow rays. Any scene (spheres, planes and instances too).
    #[arg(long)]
    view_rays: bool,
    /// BVH layout for both paths [default: each path's own, as for `render`: binary on
    /// the GPU, wide on the CPU reference].
    #[arg(long, value_enum)]
    bvh: Option<ashray::bvh::BvhLayout>,
    /// Build the scenes' BVHs with spatial splits, as `render --spatial-splits`.
    #[arg(long)]
    spatial_splits: bool,
}

#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub(crate) fn of(mut v: Vec<f64>) -> Spread {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Spread {
            median,
            min: v[0],
            max: v[n - 1],
        }
    }
}

#[derive(Serialize)]
struct SceneRow {
    scene: String,
    triangles: usize,
    bvh: ashray::bvh::BvhStats,
    /// The layout each path traversed.
    gpu_bvh: ashray::bvh::BvhLayout,
    cpu_bvh: Option<ashray::bvh::BvhLayout>,
    upload_ms: Spread,
    gpu_ms: Spread,
    timing: TimingSource,
    rays: render::RayCounts,
    gpu_mrays_per_s: f64,
    full_pipeline_gpu_ms: Spread,
    /// full / specialised GPU time: > 1 means specialisation pays.
    specialization_speedup: f64,
    /// Pipeline creation + first frame with an empty and with a warm VkPipelineCache.
    first_frame_cold_ms: f64,
    first_frame_warm_ms: f64,
    pipeline_cache_bytes: usize,
    cpu_ms: Option<Spread>,
    cpu_mrays_per_s: Option<f64>,
    /// CPU time / GPU time: > 1 means the GPU path is faster.
    gpu_speedup_over_cpu: Option<f64>,
    /// GPU vs CPU image, in 8-bit sRGB (the image-agreement metric of `stability::meets_image_bound`).
    diff_mean: Option<f64>,
    diff_max: Option<u8>,
    diff_outlier_fraction: Option<f64>,
    /// Per left-out feature (with --features): GPU ms with it compiled back in.
    feature_costs: Vec<(String, f64)>,
}

#[derive(Serialize)]
struct ScalingRow {
    what: String,
    factor: f64,
    gpu_ms: f64,
    bvh_build_ms: f64,
    rays: u64,
}

#[derive(Serialize)]
struct DeviceReport {
    device: DeviceInfo,
    scenes: Vec<SceneRow>,
    scaling: Vec<ScalingRow>,
}

/// Median-timed renders with one specialisation.
fn time_gpu(
    gpu: &GpuRenderer,
    flat: &FlatScene,
    s: &RenderSettings,
    spec: Specialization,
    a: &BenchArgs,
) -> Result<(Spread, Spread, render::Image, render::RenderStats)> {
    let (mut ms, mut up) = (Vec::new(), Vec::new());
    let mut last = None;
    for i in 0..a.warmup + a.runs {
        let (img, st, rep) = gpu.render_with(flat, s, spec)?;
        if i >= a.warmup {
            ms.push(st.gpu_ms);
            up.push(rep.upload_ms);
        }
        last = Some((img, st));
    }
    let (img, st) = last.expect("runs > 0");
    Ok((Spread::of(ms), Spread::of(up), img, st))
}

/// Wall time of "create the pipeline, render one frame" on a fresh renderer.
fn first_frame_ms(
    ctx: &std::sync::Arc<VulkanContext>,
    cache: PipelineCache,
    flat: &FlatScene,
    s: &RenderSettings,
) -> Result<(f64, Vec<u8>)> {
    let gpu = GpuRenderer::with_cache(ctx.clone(), cache);
    let t = std::time::Instant::now();
    gpu.render(flat, s)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    Ok((ms, gpu.pipeline_cache().data()?))
}

/// The specialisation with one more feature compiled in, for each feature it lacks.
fn with_feature(spec: Specialization, s: &RenderSettings) -> Vec<(String, Specialization)> {
    let full = Specialization::full(s);
    let mut out = Vec::new();
    let mut add = |name: &str, on: bool, f: &dyn Fn(&mut Specialization)| {
        if !on {
            let mut x = spec;
            f(&mut x);
            out.push((name.to_string(), x));
        }
    };
    add("triangles", spec.triangles, &|x| x.triangles = true);
    add("spheres", spec.spheres, &|x| x.spheres = true);
    add("planes", spec.planes, &|x| x.planes = true);
    add("vertex normals", spec.vertex_normals, &|x| {
        x.vertex_normals = true
    });
    add("lambert", spec.lambert, &|x| x.lambert = true);
    add("blinn-phong", spec.blinn_phong, &|x| x.blinn_phong = true);
    add("emission", spec.emission, &|x| x.emission = true);
    add("metal", spec.metal || !full.metal, &|x| x.metal = true);
    add("coat", spec.coat, &|x| x.coat = true);
    add("glass+stack", spec.glass || !full.glass, &|x| {
        x.glass = true;
        x.stack_size = full.stack_size;
    });
    add("point lights", spec.point_lights, &|x| {
        x.point_lights = true
    });
    add("directional lights", spec.directional_lights, &|x| {
        x.directional_lights = true
    });
    add("spot cones", spec.spot_lights, &|x| x.spot_lights = true);
    add("light ranges", spec.light_range, &|x| x.light_range = true);
    add("jitter", spec.jitter, &|x| x.jitter = true);
    add("instances", spec.instances, &|x| x.instances = true);
    add("volume", spec.volume, &|x| x.volume = true);
    add("phong", spec.phong, &|x| x.phong = true);
    add("cook-torrance", spec.cook_torrance, &|x| {
        x.cook_torrance = true
    });
    add("ggx", spec.ggx, &|x| x.ggx = true);
    add("schlick", spec.fresnel_schlick, &|x| {
        x.fresnel_schlick = true
    });
    add("dielectric fresnel", spec.fresnel_dielectric, &|x| {
        x.fresnel_dielectric = true
    });
    add("conductor fresnel", spec.fresnel_conductor, &|x| {
        x.fresnel_conductor = true
    });
    add("area lights", spec.area_lights, &|x| x.area_lights = true);
    add("material maps", spec.material_maps, &|x| {
        x.material_maps = true
    });
    add("normal maps", spec.normal_maps, &|x| x.normal_maps = true);
    add("alpha cut-outs", spec.alpha_mask, &|x| x.alpha_mask = true);
    add("vertex colours", spec.vertex_colors, &|x| {
        x.vertex_colors = true
    });
    add("back-face culling", spec.back_face_culling, &|x| {
        x.back_face_culling = true
    });
    out
}

/// Loads the named scenes (built-in names or glTF files); no names: every built-in scene.
pub(crate) fn load(names: &[String]) -> Result<Vec<(String, Scene)>> {
    let all: Vec<String>;
    let names = if names.is_empty() {
        all = builtin::BUILTINS.iter().map(|b| b.0.to_string()).collect();
        &all[..]
    } else {
        names
    };
    let mut scenes = Vec::new();
    for n in names {
        let arg = if builtin::BUILTINS.iter().any(|b| b.0 == n) {
            format!("builtin:{n}")
        } else {
            n.clone()
        };
        let (scene, warnings) = crate::load_scene(Some(&arg), &Default::default())?;
        if !warnings.is_empty() {
            eprintln!(
                "{n}: {} loader warning(s) (see `ashray render {n}`)",
                warnings.len()
            );
        }
        let label = std::path::Path::new(n)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(n)
            .to_string();
        scenes.push((label, scene));
    }
    Ok(scenes)
}

/// Checks that an output file can be written before spending minutes on the benchmark
/// (without touching an existing one: it is replaced only once the results are in).
fn check_writable(p: &Option<PathBuf>) -> Result<()> {
    if let Some(p) = p {
        ashray::output::check_writable(p)?;
    }
    Ok(())
}

/// The scaling runs: pixel counts relative to `--width`×`--height`, and the sizes of the
/// random-triangle clouds.
const PIXEL_FACTORS: [f64; 3] = [0.25, 1.0, 4.0];
const SOUP_SIZES: [u32; 3] = [10_000, 100_000, 1_000_000];

pub fn run(a: &BenchArgs) -> Result<()> {
    ensure!(
        a.runs > 0,
        "--runs must be at least 1 (got 0): a median needs a timed run"
    );
    check_writable(&a.json)?;
    check_writable(&a.markdown)?;
    let settings = RenderSettings {
        width: a.width,
        height: a.height,
        spp: a.spp,
        max_depth: a.max_depth,
        light_samples: a.light_samples,
        ..Default::default()
    };
    settings.validate()?;
    let scenes = load(&a.scenes)?;
    if a.compare_embree || a.view_rays {
        return trace_alone(a, &scenes, &settings);
    }
    let devices = VulkanContext::list_devices()?;
    let chosen: Vec<Option<String>> = match a.device.as_deref() {
        Some("all") => {
            let usable: Vec<_> = devices
                .iter()
                .filter(|d| ashray::vk::devices::usable(d).is_ok())
                .map(|d| Some(d.index.to_string()))
                .collect();
            if usable.is_empty() {
                bail!("--device all: no usable Vulkan device");
            }
            usable
        }
        other => vec![other.map(str::to_string)],
    };
    let per_scene = 2 + usize::from(!a.no_cpu) + 2;
    let total = chosen.len()
        * (scenes.len() * per_scene
            + if a.no_scaling {
                0
            } else {
                SOUP_SIZES.len() + PIXEL_FACTORS.len()
            });
    let bar = indicatif::ProgressBar::new(total as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>24} {bar:40} {pos}/{len} [{elapsed} < {eta}]",
        )
        .expect("valid template"),
    );
    let mut reports = Vec::new();
    for sel in &chosen {
        let ctx = VulkanContext::new(&ContextOptions {
            validate: a.validate,
            device: sel.clone(),
            ..Default::default()
        })?;
        let messages = ctx.messages();
        let info = ctx.info.clone();
        let gpu = GpuRenderer::new(ctx.clone())?;
        let mut rows = Vec::new();
        for (name, scene) in &scenes {
            rows.push(bench_scene(a, &ctx, &gpu, name, scene, &settings, &bar)?);
        }
        let scaling = if a.no_scaling {
            Vec::new()
        } else {
            scaling_rows(a, &gpu, &scenes, &settings, &bar)?
        };
        drop(gpu);
        drop(ctx);
        crate::check_validation(&messages, a.validate)?;
        reports.push(DeviceReport {
            device: info,
            scenes: rows,
            scaling,
        });
    }
    bar.finish_and_clear();
    let md = markdown(a, &settings, &reports);
    println!("{md}");
    if let Some(p) = &a.markdown {
        ashray::output::write_file(p, md.as_bytes())?;
    }
    if let Some(p) = &a.json {
        let out = serde_json::json!({
            "suite": SUITE_VERSION,
            "ashray": env!("CARGO_PKG_VERSION"),
            "settings": { "width": a.width, "height": a.height, "spp": a.spp, "max_depth": a.max_depth,
                          "light_samples": a.light_samples,
                          "runs": a.runs, "warmup": a.warmup, "cpu_threads": rayon::current_num_threads(),
                          "mesa_shader_cache_disable": std::env::var("MESA_SHADER_CACHE_DISABLE").ok() },
            "devices": reports,
        });
        ashray::output::write_file(p, serde_json::to_string_pretty(&out)?.as_bytes())?;
    }
    Ok(())
}

/// `--compare-embree` and `--view-rays`: traversal alone on each scene's view rays, on
/// one device, against Embree or not.
fn trace_alone(a: &BenchArgs, scenes: &[(String, Scene)], s: &RenderSettings) -> Result<()> {
    let option = if a.compare_embree {
        "--compare-embree"
    } else {
        "--view-rays"
    };
    ensure!(
        a.device.as_deref() != Some("all"),
        "{option} runs on one device: name it with --device"
    );
    let ctx = VulkanContext::new(&ContextOptions {
        validate: a.validate,
        device: a.device.clone(),
        ..Default::default()
    })?;
    let messages = ctx.messages();
    let device = ctx.info.name.clone();
    let gpu = GpuRenderer::new(ctx.clone())?;
    if a.view_rays {
        let mut rows = Vec::new();
        for (name, scene) in scenes {
            eprintln!("{name}: tracing its view rays");
            let mut flat = FlatScene::from_scene_with(scene, &flatten_options(a))?;
            rows.push(crate::trace_timing::view_rays_scene(
                &gpu, name, &mut flat, s, a.warmup, a.runs, a.no_cpu,
            )?);
        }
        drop(gpu);
        drop(ctx);
        crate::check_validation(&messages, a.validate)?;
        let md = crate::trace_timing::markdown(&rows, &device, rayon::current_num_threads());
        return print_markdown(&md, &a.markdown);
    }
    let mut rows = Vec::new();
    for (name, scene) in scenes {
        eprintln!("{name}: tracing its view rays with ashray and Embree");
        let mut flat = FlatScene::from_scene_with(scene, &flatten_options(a))?;
        rows.push(crate::compare_embree::compare_scene(
            &gpu,
            name,
            &mut flat,
            s,
            a.warmup,
            a.runs,
            a.spatial_splits,
        )?);
    }
    drop(gpu);
    drop(ctx);
    crate::check_validation(&messages, a.validate)?;
    let md = crate::compare_embree::markdown(&rows, &device, rayon::current_num_threads());
    print_markdown(&md, &a.markdown)
}

/// Prints a table, and writes it where `--markdown` asks.
fn print_markdown(md: &str, to: &Option<PathBuf>) -> Result<()> {
    println!("{md}");
    if let Some(p) = to {
        ashray::output::write_file(p, md.as_bytes())?;
    }
    Ok(())
}

fn flatten_options(a: &BenchArgs) -> ashray::scene::flatten::FlattenOptions {
    ashray::scene::flatten::FlattenOptions {
        spatial_splits: a.spatial_splits,
    }
}

/// One scene on one device: the specialised and the full pipeline's frame times, the
/// first frame cold and with a warm pipeline cache, the CPU reference's time and
/// image difference, and (`--features`) what each feature costs.
fn bench_scene(
    a: &BenchArgs,
    ctx: &std::sync::Arc<VulkanContext>,
    gpu: &GpuRenderer,
    name: &str,
    scene: &Scene,
    settings: &RenderSettings,
    bar: &indicatif::ProgressBar,
) -> Result<SceneRow> {
    let settings = *settings;
    bar.set_message(name.to_string());
    let mut flat = FlatScene::from_scene_with(scene, &flatten_options(a))?;
    crate::use_bvh(&mut flat, a.bvh, false);
    let gpu_bvh = flat.bvh_layout();
    let spec = gpu.specialization(&flat, &settings);
    let (gpu_ms, upload_ms, gimg, gst) = time_gpu(gpu, &flat, &settings, spec, a)?;
    bar.inc(1);
    let (full_ms, _, _, _) = time_gpu(
        gpu,
        &flat,
        &settings,
        gpu.full_specialization(&flat, &settings),
        a,
    )?;
    bar.inc(1);
    let (cold, data) = first_frame_ms(ctx, PipelineCache::in_memory(ctx)?, &flat, &settings)?;
    let (warm, _) = first_frame_ms(
        ctx,
        PipelineCache::with_data(ctx, &data, None)?,
        &flat,
        &settings,
    )?;
    bar.inc(2);
    let mut cpu = None;
    let mut cpu_bvh = None;
    if !a.no_cpu {
        crate::use_bvh(&mut flat, a.bvh, true);
        cpu_bvh = Some(flat.bvh_layout());
        let mut ms = Vec::new();
        let mut cimg = None;
        for i in 0..a.warmup + a.runs {
            let (img, st) = render::render_cpu(&flat, &settings)?;
            if i >= a.warmup {
                ms.push(st.gpu_ms);
            }
            cimg = Some(img);
        }
        cpu = Some((
            Spread::of(ms),
            srgb_diff(&gimg, &cimg.expect("runs > 0"), 2),
        ));
        bar.inc(1);
    }
    crate::use_bvh(&mut flat, a.bvh, false);
    let mut feature_costs = Vec::new();
    if a.features {
        for (f, fspec) in with_feature(spec, &settings) {
            feature_costs.push((f, time_gpu(gpu, &flat, &settings, fspec, a)?.0.median));
        }
    }
    let rays = gst.rays.total();
    let mr = |ms: f64| rays as f64 / (ms * 1e3);
    Ok(SceneRow {
        scene: name.to_string(),
        triangles: scene.triangle_count(),
        bvh: flat.bvh_stats,
        gpu_bvh,
        cpu_bvh,
        upload_ms,
        gpu_ms,
        timing: gst.timing,
        rays: gst.rays,
        gpu_mrays_per_s: mr(gpu_ms.median),
        full_pipeline_gpu_ms: full_ms,
        specialization_speedup: full_ms.median / gpu_ms.median,
        first_frame_cold_ms: cold,
        first_frame_warm_ms: warm,
        pipeline_cache_bytes: data.len(),
        cpu_ms: cpu.as_ref().map(|c| c.0),
        cpu_mrays_per_s: cpu.as_ref().map(|c| mr(c.0.median)),
        gpu_speedup_over_cpu: cpu.as_ref().map(|c| c.0.median / gpu_ms.median),
        diff_mean: cpu.as_ref().map(|c| c.1.mean),
        diff_max: cpu.as_ref().map(|c| c.1.max),
        diff_outlier_fraction: cpu.as_ref().map(|c| c.1.outlier_fraction()),
        feature_costs,
    })
}

/// Pixel scaling (the first scene at 0.25×, 1× and 4× the pixel count) and triangle
/// scaling (random-triangle clouds of 10k, 100k and 1M at the base resolution).
fn scaling_rows(
    a: &BenchArgs,
    gpu: &GpuRenderer,
    scenes: &[(String, Scene)],
    settings: &RenderSettings,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<ScalingRow>> {
    let settings = *settings;
    let mut scaling = Vec::new();
    // Pixels: the first scene at 0.25×, 1× and 4× the pixel count.
    let (_, first) = &scenes[0];
    let flat = FlatScene::from_scene_with(first, &flatten_options(a))?;
    for f in PIXEL_FACTORS {
        bar.set_message(format!("pixels ×{f}"));
        let k = f.sqrt();
        let s = RenderSettings {
            width: ((a.width as f64 * k) as u32).max(1),
            height: ((a.height as f64 * k) as u32).max(1),
            ..settings
        };
        let (ms, _, _, st) = time_gpu(gpu, &flat, &s, gpu.specialization(&flat, &s), a)?;
        scaling.push(ScalingRow {
            what: format!("pixels ({}x{}, {})", s.width, s.height, scenes[0].0),
            factor: f,
            gpu_ms: ms.median,
            bvh_build_ms: flat.bvh_stats.build_ms,
            rays: st.rays.total(),
        });
        bar.inc(1);
    }
    // Triangles: a random-triangle cloud of 10k, 100k, 1M at the base resolution.
    for n in SOUP_SIZES {
        bar.set_message(format!("{n} triangles"));
        let flat = FlatScene::from_scene_with(&builtin::triangle_soup(n), &flatten_options(a))?;
        let (ms, _, _, st) = time_gpu(
            gpu,
            &flat,
            &settings,
            gpu.specialization(&flat, &settings),
            a,
        )?;
        scaling.push(ScalingRow {
            what: format!("triangles ({n})"),
            factor: n as f64 / SOUP_SIZES[0] as f64,
            gpu_ms: ms.median,
            bvh_build_ms: flat.bvh_stats.build_ms,
            rays: st.rays.total(),
        });
        bar.inc(1);
    }
    Ok(scaling)
}

fn opt(v: Option<f64>, p: usize) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.p$}"))
}

/// The report as Markdown (also what is printed).
fn markdown(a: &BenchArgs, s: &RenderSettings, reports: &[DeviceReport]) -> String {
    let mut o = String::new();
    let mut line = |l: String| {
        o.push_str(&l);
        o.push('\n');
    };
    line(format!(
        "# {SUITE_VERSION} (ashray {})",
        env!("CARGO_PKG_VERSION")
    ));
    line(String::new());
    line(format!(
        "Settings: {}x{}, {} spp, max depth {}, {} light samples, {} warm-up + {} timed runs (median [min, max]), CPU reference on {} threads, MESA_SHADER_CACHE_DISABLE={}.",
        s.width, s.height, s.spp, s.max_depth, s.light_samples, a.warmup, a.runs, rayon::current_num_threads(),
        std::env::var("MESA_SHADER_CACHE_DISABLE").unwrap_or_else(|_| "unset".into())
    ));
    for r in reports {
        let d = &r.device;
        line(String::new());
        line(format!("## {} ({})", d.name, d.device_type));
        line(String::new());
        line(format!(
            "Driver {} ({}), Vulkan {}, subgroup {}, timestamps: {}; scene buffers read {}.",
            d.driver_name,
            d.driver_info,
            d.api_version,
            d.subgroup_size,
            if d.timestamps {
                format!("{} ns/tick", d.timestamp_period_ns)
            } else {
                "none — GPU times are host timing (labelled `host`)".into()
            },
            // The device's choice, or ASHRAY_TEXEL_FETCH's (render::workarounds).
            if ashray::render::workarounds::texel_fetch(d) {
                "through texel views"
            } else {
                "as storage buffers"
            }
        ));
        line(String::new());
        line("| scene | tris | BVH nodes / depth / SAH | build ms | upload ms | GPU ms | GPU Mrays/s | full ms | spec× | CPU ms | CPU Mrays/s | GPU/CPU | 1st frame cold/warm ms | sRGB diff mean/max |".into());
        line("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|".into());
        let layouts: std::collections::BTreeSet<String> = r
            .scenes
            .iter()
            .map(|x| {
                let name = |l: ashray::bvh::BvhLayout| format!("{l:?}").to_lowercase();
                let cpu = x.cpu_bvh.map_or("-".into(), name);
                format!("GPU {}, CPU {cpu}", name(x.gpu_bvh))
            })
            .collect();
        for x in &r.scenes {
            let t = if x.timing == TimingSource::Timestamps {
                ""
            } else {
                " (host)"
            };
            line(format!(
                "| {} | {} | {} / {} / {:.1} | {:.1} | {:.2} | {:.2} [{:.2}, {:.2}]{t} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {:.0} / {:.0} | {} / {} |",
                x.scene, x.triangles, x.bvh.nodes, x.bvh.depth, x.bvh.sah_cost, x.bvh.build_ms, x.upload_ms.median,
                x.gpu_ms.median, x.gpu_ms.min, x.gpu_ms.max, x.gpu_mrays_per_s, x.full_pipeline_gpu_ms.median,
                x.specialization_speedup, opt(x.cpu_ms.map(|c| c.median), 2), opt(x.cpu_mrays_per_s, 2),
                opt(x.gpu_speedup_over_cpu, 2), x.first_frame_cold_ms, x.first_frame_warm_ms,
                opt(x.diff_mean, 3), x.diff_max.map_or("-".into(), |m| m.to_string()),
            ));
        }
        line(String::new());
        line(format!(
            "BVH layouts traversed: {}.",
            layouts.into_iter().collect::<Vec<_>>().join("; ")
        ));
        line(format!(
            "Rays by kind (primary / shadow / secondary): {}.",
            r.scenes
                .iter()
                .map(|x| format!(
                    "{} {}/{}/{}",
                    x.scene, x.rays.primary, x.rays.shadow, x.rays.secondary
                ))
                .collect::<Vec<_>>()
                .join("; ")
        ));
        for x in r.scenes.iter().filter(|x| !x.feature_costs.is_empty()) {
            line(format!(
                "Left-out features of {} compiled back in (GPU ms, specialised {:.2}): {}.",
                x.scene,
                x.gpu_ms.median,
                x.feature_costs
                    .iter()
                    .map(|(f, ms)| format!(
                        "{f} {ms:.2} ({:+.0} %)",
                        100.0 * (ms / x.gpu_ms.median - 1.0)
                    ))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if !r.scaling.is_empty() {
            line(String::new());
            line("| scaling | factor | GPU ms | time ratio | BVH build ms | rays |".into());
            line("|---|---|---|---|---|---|".into());
            for group in ["pixels", "triangles"] {
                let rows: Vec<_> = r
                    .scaling
                    .iter()
                    .filter(|x| x.what.starts_with(group))
                    .collect();
                let base = rows
                    .iter()
                    .find(|x| x.factor == 1.0)
                    .or(rows.first())
                    .map_or(1.0, |x| x.gpu_ms);
                for x in rows {
                    line(format!(
                        "| {} | {}× | {:.2} | {:.2} | {:.1} | {} |",
                        x.what,
                        x.factor,
                        x.gpu_ms,
                        x.gpu_ms / base,
                        x.bvh_build_ms,
                        x.rays
                    ));
                }
            }
            line("(Linear in pixels means time ratio ≈ factor; a good BVH makes time grow about logarithmically in triangles.)".into());
        }
    }
    o
}
