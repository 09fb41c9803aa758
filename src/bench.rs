//! `ashray bench`: the GPU path against the CPU reference, and the specialised pipeline
//! against the full one, on the built-in scenes, in one run: medians of several timed
//! runs after warm-up.
use anyhow::{ensure, Result};
use clap::Args;
use serde::Serialize;

use ashray::compare::srgb_diff;
use ashray::render::gpu::GpuRenderer;
use ashray::render::specialize::Specialization;
use ashray::render::{self, RenderSettings};
use ashray::scene::{builtin, flatten::FlatScene};
use ashray::vk::PipelineCache;

use crate::DeviceArgs;

#[derive(Args)]
pub struct BenchArgs {
    /// Comma-separated scenes: built-in names (`cornell` or `builtin:cornell`) or glTF
    /// files (default: every built-in scene).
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
    /// Timed runs per scene and path (the median is reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Untimed warm-up runs before the timed ones.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Skip the CPU reference.
    #[arg(long)]
    no_cpu: bool,
    /// Also measure, for each feature a scene's specialised pipeline leaves out, the
    /// cost of compiling it back in (one extra pipeline per feature).
    #[arg(long)]
    features: bool,
    #[command(flatten)]
    dev: DeviceArgs,
    /// Also write the results as JSON to this file.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

#[derive(Serialize)]
struct Row {
    scene: String,
    rays: u64,
    gpu_ms_median: f64,
    gpu_ms_min: f64,
    gpu_ms_max: f64,
    gpu_mrays_per_s: f64,
    /// The full pipeline (every feature compiled in) on the same scene.
    full_gpu_ms_median: f64,
    /// full / specialised GPU time: > 1 means specialisation pays.
    specialization_speedup: f64,
    /// Pipeline creation plus first frame with an empty pipeline cache, and with a
    /// cache holding the first creation's data.
    first_frame_cold_ms: f64,
    first_frame_warm_ms: f64,
    pipeline_cache_bytes: usize,
    cpu_ms_median: Option<f64>,
    cpu_mrays_per_s: Option<f64>,
    gpu_over_cpu_speed: Option<f64>,
    bvh_build_ms: f64,
    sah_cost: f64,
    /// GPU vs CPU image: mean and max sRGB difference (1/255 steps).
    diff_mean: Option<f64>,
    diff_max: Option<u8>,
    /// Per left-out feature: GPU ms median with just that feature compiled back in.
    feature_costs: Vec<(String, f64)>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median GPU ms (and the last run's image and stats) over `runs` after `warmup`.
fn time_gpu(
    gpu: &GpuRenderer,
    flat: &FlatScene,
    s: &RenderSettings,
    spec: Specialization,
    a: &BenchArgs,
) -> Result<(Vec<f64>, render::Image, render::RenderStats)> {
    let mut ms = Vec::new();
    let mut last = None;
    for i in 0..a.warmup + a.runs {
        let (img, st, _) = gpu.render_with(flat, s, spec)?;
        if i >= a.warmup {
            ms.push(st.gpu_ms);
        }
        last = Some((img, st));
    }
    let (img, st) = last.expect("runs > 0");
    Ok((ms, img, st))
}

/// Wall time of "create the pipeline, render one frame" with a given cache, on a fresh
/// renderer (so no pipeline is reused from memory).
fn first_frame_ms(
    ctx: &std::sync::Arc<ashray::vk::VulkanContext>,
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

/// The specialisation with one more feature switched on, by name.
fn with_feature(spec: Specialization, s: &RenderSettings) -> Vec<(String, Specialization)> {
    let full = Specialization::full(s);
    let mut out = Vec::new();
    let mut add = |name: &str, on: bool, full_on: bool, f: &dyn Fn(&mut Specialization)| {
        if !on && full_on {
            let mut x = spec;
            f(&mut x);
            out.push((name.to_string(), x));
        }
    };
    add("triangles", spec.triangles, full.triangles, &|x| {
        x.triangles = true
    });
    add("spheres", spec.spheres, full.spheres, &|x| x.spheres = true);
    add("planes", spec.planes, full.planes, &|x| x.planes = true);
    add(
        "vertex normals",
        spec.vertex_normals,
        full.vertex_normals,
        &|x| x.vertex_normals = true,
    );
    add("lambert", spec.lambert, full.lambert, &|x| x.lambert = true);
    add("blinn-phong", spec.blinn_phong, full.blinn_phong, &|x| {
        x.blinn_phong = true
    });
    add("emission", spec.emission, full.emission, &|x| {
        x.emission = true
    });
    add("metal", spec.metal, full.metal, &|x| x.metal = true);
    add("coat", spec.coat, full.coat, &|x| x.coat = true);
    add("glass+stack", spec.glass, full.glass, &|x| {
        x.glass = true;
        x.stack_size = full.stack_size;
    });
    add("point lights", spec.point_lights, full.point_lights, &|x| {
        x.point_lights = true
    });
    add(
        "directional lights",
        spec.directional_lights,
        full.directional_lights,
        &|x| x.directional_lights = true,
    );
    add("jitter", spec.jitter, full.jitter, &|x| x.jitter = true);
    out
}

pub fn run(a: &BenchArgs) -> Result<()> {
    ensure!(a.runs > 0, "--runs must be at least 1");
    let names: Vec<String> = if a.scenes.is_empty() {
        builtin::BUILTINS.iter().map(|b| b.0.to_string()).collect()
    } else {
        a.scenes.clone()
    };
    let settings = RenderSettings {
        width: a.width,
        height: a.height,
        spp: a.spp,
        max_depth: a.max_depth,
        ..Default::default()
    };
    settings.validate()?;
    let mut scenes = Vec::new();
    for n in &names {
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
    let ctx = crate::context_for(&a.dev)?;
    let info = ctx.info.clone();
    let gpu = GpuRenderer::new(ctx.clone())?;
    println!(
        "device: {} ({}, driver {} {}, Vulkan {}, subgroup {}, timestamps {})",
        info.name,
        info.device_type,
        info.driver_name,
        info.driver_info,
        info.api_version,
        info.subgroup_size,
        if info.timestamps {
            format!("yes, {} ns/tick", info.timestamp_period_ns)
        } else {
            "no: host timing".into()
        }
    );
    println!(
        "settings: {}x{}, {} spp, max depth {}, {} warm-up + {} timed runs, CPU threads {}, \
         MESA_SHADER_CACHE_DISABLE={}",
        a.width,
        a.height,
        a.spp,
        a.max_depth,
        a.warmup,
        a.runs,
        rayon::current_num_threads(),
        std::env::var("MESA_SHADER_CACHE_DISABLE").unwrap_or_else(|_| "unset".into())
    );
    println!(
        "{:<10} {:>9} {:>21} {:>8} {:>8} {:>6} {:>8} {:>8} {:>7} {:>13} {:>7}",
        "scene",
        "rays",
        "GPU ms med [min,max]",
        "GPU Mr/s",
        "full ms",
        "spec×",
        "CPU ms",
        "CPU Mr/s",
        "GPU/CPU",
        "1st frame c/w",
        "diff"
    );
    let mut rows = Vec::new();
    for (name, scene) in &scenes {
        let flat = FlatScene::from_scene(scene)?;
        let spec = gpu.specialization(&flat, &settings);
        let (mut gpu_ms, gimg, gst) = time_gpu(&gpu, &flat, &settings, spec, a)?;
        let rays = gst.rays.total();
        let gmin = gpu_ms.iter().cloned().fold(f64::INFINITY, f64::min);
        let gmax = gpu_ms.iter().cloned().fold(0.0, f64::max);
        let gmed = median(&mut gpu_ms);
        let (mut full_ms, _, _) =
            time_gpu(&gpu, &flat, &settings, Specialization::full(&settings), a)?;
        let full_med = median(&mut full_ms);
        let (cold, data) = first_frame_ms(&ctx, PipelineCache::in_memory(&ctx)?, &flat, &settings)?;
        let (warm, _) = first_frame_ms(
            &ctx,
            PipelineCache::with_data(&ctx, &data, None)?,
            &flat,
            &settings,
        )?;
        let mut cpu = None;
        if !a.no_cpu {
            let mut cpu_ms = Vec::new();
            let mut cimg = None;
            for i in 0..a.warmup + a.runs {
                let (img, st) = render::render_cpu(&flat, &settings)?;
                if i >= a.warmup {
                    cpu_ms.push(st.gpu_ms);
                }
                cimg = Some(img);
            }
            cpu = Some((
                median(&mut cpu_ms),
                srgb_diff(&gimg, &cimg.expect("runs > 0"), 2),
            ));
        }
        let mut feature_costs = Vec::new();
        if a.features {
            for (fname, fspec) in with_feature(spec, &settings) {
                let (mut ms, _, _) = time_gpu(&gpu, &flat, &settings, fspec, a)?;
                feature_costs.push((fname, median(&mut ms)));
            }
        }
        let mr = |ms: f64| rays as f64 / (ms * 1e3);
        let row = Row {
            scene: name.clone(),
            rays,
            gpu_ms_median: gmed,
            gpu_ms_min: gmin,
            gpu_ms_max: gmax,
            gpu_mrays_per_s: mr(gmed),
            full_gpu_ms_median: full_med,
            specialization_speedup: full_med / gmed,
            first_frame_cold_ms: cold,
            first_frame_warm_ms: warm,
            pipeline_cache_bytes: data.len(),
            cpu_ms_median: cpu.as_ref().map(|c| c.0),
            cpu_mrays_per_s: cpu.as_ref().map(|c| mr(c.0)),
            gpu_over_cpu_speed: cpu.as_ref().map(|c| c.0 / gmed),
            bvh_build_ms: flat.bvh_stats.build_ms,
            sah_cost: flat.bvh_stats.sah_cost,
            diff_mean: cpu.as_ref().map(|c| c.1.mean),
            diff_max: cpu.as_ref().map(|c| c.1.max),
            feature_costs,
        };
        let opt = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
        println!(
            "{:<10} {:>9} {:>21} {:>8.2} {:>8.2} {:>6.2} {:>8} {:>8} {:>7} {:>13} {:>7}",
            row.scene,
            row.rays,
            format!("{:.2} [{:.2},{:.2}]", gmed, gmin, gmax),
            row.gpu_mrays_per_s,
            row.full_gpu_ms_median,
            row.specialization_speedup,
            opt(row.cpu_ms_median, 2),
            opt(row.cpu_mrays_per_s, 2),
            opt(row.gpu_over_cpu_speed, 2),
            format!("{cold:.0}/{warm:.0}"),
            opt(row.diff_mean, 3),
        );
        for (f, ms) in &row.feature_costs {
            println!(
                "    + {f:<20} {ms:>8.2} ms  ({:+.1} % vs specialised)",
                100.0 * (ms / gmed - 1.0)
            );
        }
        rows.push(row);
    }
    println!(
        "(spec× = full-pipeline ms / specialised ms; 1st frame c/w = pipeline creation + first \
         frame, ms, with an empty / a warm VkPipelineCache; pipeline cache blob {} bytes)",
        rows.last().map_or(0, |r| r.pipeline_cache_bytes)
    );
    if let Some(path) = &a.json {
        let out = serde_json::json!({ "device": info, "width": a.width, "height": a.height, "spp": a.spp,
            "max_depth": a.max_depth, "runs": a.runs, "warmup": a.warmup, "results": rows });
        std::fs::write(path, serde_json::to_string_pretty(&out)?)
            .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))?;
    }
    Ok(())
}
