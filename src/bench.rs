//! `ashray bench`: the GPU path against the CPU reference on the built-in scenes, in
//! one run: median of several timed runs after warm-up.
use anyhow::{ensure, Result};
use clap::Args;
use serde::Serialize;

use ashray::compare::srgb_diff;
use ashray::render::gpu::GpuRenderer;
use ashray::render::{self, RenderSettings};
use ashray::scene::{builtin, flatten::FlatScene};

use crate::DeviceArgs;

#[derive(Args)]
pub struct BenchArgs {
    /// Comma-separated built-in scene names (default: all).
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
    cpu_ms_median: Option<f64>,
    cpu_mrays_per_s: Option<f64>,
    gpu_over_cpu_speed: Option<f64>,
    bvh_build_ms: f64,
    sah_cost: f64,
    /// GPU vs CPU image: mean and max sRGB difference (1/255 steps).
    diff_mean: Option<f64>,
    diff_max: Option<u8>,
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
    let ctx = crate::context_for(&a.dev)?;
    let info = ctx.info.clone();
    let gpu = GpuRenderer::new(ctx);
    println!(
        "device: {} ({}, driver {} {}, Vulkan {}, subgroup {}, timestamps {})",
        info.name,
        info.device_type,
        info.driver_name,
        info.driver_info,
        info.api_version,
        info.subgroup_size,
        if info.timestamps {
            "yes"
        } else {
            "no: host timing"
        }
    );
    println!(
        "settings: {}x{}, {} spp, max depth {}, {} warm-up + {} timed runs, CPU threads {}",
        a.width,
        a.height,
        a.spp,
        a.max_depth,
        a.warmup,
        a.runs,
        rayon::current_num_threads()
    );
    println!(
        "{:<10} {:>10} {:>22} {:>10} {:>10} {:>10} {:>8} {:>10}",
        "scene",
        "rays",
        "GPU ms med [min,max]",
        "GPU Mr/s",
        "CPU ms",
        "CPU Mr/s",
        "GPU/CPU",
        "diff mean"
    );
    let mut rows = Vec::new();
    for name in &names {
        let scene = builtin::by_name(name)?;
        let flat = FlatScene::from_scene(&scene)?;
        let mut gpu_ms = Vec::new();
        let mut last = None;
        for i in 0..a.warmup + a.runs {
            let (img, st, _) = gpu.render(&flat, &settings)?;
            if i >= a.warmup {
                gpu_ms.push(st.gpu_ms);
            }
            last = Some((img, st));
        }
        let (gimg, gst) = last.expect("runs > 0");
        let rays = gst.rays.total();
        let (gmin, gmax) = (
            gpu_ms.iter().cloned().fold(f64::INFINITY, f64::min),
            gpu_ms.iter().cloned().fold(0.0, f64::max),
        );
        let gmed = median(&mut gpu_ms);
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
        let mr = |ms: f64| rays as f64 / (ms * 1e3);
        let row = Row {
            scene: name.clone(),
            rays,
            gpu_ms_median: gmed,
            gpu_ms_min: gmin,
            gpu_ms_max: gmax,
            gpu_mrays_per_s: mr(gmed),
            cpu_ms_median: cpu.as_ref().map(|c| c.0),
            cpu_mrays_per_s: cpu.as_ref().map(|c| mr(c.0)),
            gpu_over_cpu_speed: cpu.as_ref().map(|c| c.0 / gmed),
            bvh_build_ms: flat.bvh_stats.build_ms,
            sah_cost: flat.bvh_stats.sah_cost,
            diff_mean: cpu.as_ref().map(|c| c.1.mean),
            diff_max: cpu.as_ref().map(|c| c.1.max),
        };
        let opt = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
        println!(
            "{:<10} {:>10} {:>22} {:>10.2} {:>10} {:>10} {:>8} {:>10}",
            row.scene,
            row.rays,
            format!("{:.2} [{:.2},{:.2}]", gmed, gmin, gmax),
            row.gpu_mrays_per_s,
            opt(row.cpu_ms_median, 2),
            opt(row.cpu_mrays_per_s, 2),
            opt(row.gpu_over_cpu_speed, 2),
            opt(row.diff_mean, 3),
        );
        rows.push(row);
    }
    if let Some(path) = &a.json {
        let out = serde_json::json!({ "device": info, "width": a.width, "height": a.height, "spp": a.spp,
            "max_depth": a.max_depth, "runs": a.runs, "warmup": a.warmup, "results": rows });
        std::fs::write(path, serde_json::to_string_pretty(&out)?)
            .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))?;
    }
    Ok(())
}
