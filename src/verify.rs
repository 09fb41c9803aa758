//! `ashray verify`: renders scenes on a Vulkan device and with the CPU reference and
//! checks that the two agree by the tests' metric (`ashray::compare::TOLERANCE`). This
//! is the test suite's GPU-vs-CPU check as a command, for a device the tests never saw:
//! a driver whose arithmetic, synchronisation or memory model differs from lavapipe's
//! shows up here as a scene that disagrees.
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;

use ashray::compare::{diff_image, srgb_diff, SrgbDiff, TOLERANCE};
use ashray::render::gpu::GpuRenderer;
use ashray::render::{self, Image, RenderSettings};
use ashray::scene::flatten::FlatScene;

use crate::DeviceArgs;

#[derive(Args)]
pub struct VerifyArgs {
    /// Comma-separated scenes: built-in names or glTF files (default: every built-in scene).
    #[arg(long, value_delimiter = ',')]
    scenes: Vec<String>,
    #[arg(long, default_value_t = 160)]
    width: u32,
    #[arg(long, default_value_t = 120)]
    height: u32,
    #[arg(long, default_value_t = 4)]
    spp: u32,
    #[arg(long, default_value_t = 5)]
    max_depth: u32,
    /// Folder for the images of scenes that disagree (GPU, CPU and ×8 difference).
    #[arg(long, default_value = "verify-out")]
    out: PathBuf,
    /// Write the results as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    #[command(flatten)]
    dev: DeviceArgs,
}

#[derive(Serialize)]
struct Row {
    scene: String,
    triangles: usize,
    gpu_ms: f64,
    cpu_ms: f64,
    diff: SrgbDiff,
    /// Pixels that are NaN or infinite, in either image.
    non_finite: usize,
    agrees: bool,
}

fn non_finite(img: &Image) -> usize {
    img.pixels
        .iter()
        .filter(|p| !p.iter().all(|c| c.is_finite()))
        .count()
}

pub fn run(a: &VerifyArgs) -> Result<()> {
    let settings = RenderSettings {
        width: a.width,
        height: a.height,
        spp: a.spp,
        max_depth: a.max_depth,
        ..Default::default()
    };
    settings.validate()?;
    let scenes = crate::bench::load(&a.scenes)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the output folder", a.out.display()))?;
    let ctx = crate::context_for(&a.dev)?;
    let messages = ctx.messages();
    let device = ctx.info.name.clone();
    let gpu = GpuRenderer::with_disk_cache(ctx)?;
    println!(
        "verify  {device} against the CPU reference, {}x{}, {} spp, max depth {}; \
         agreement: <= {:.1} % of pixels beyond {TOLERANCE}/255, mean < {}/255",
        a.width,
        a.height,
        a.spp,
        a.max_depth,
        100.0 * ashray::compare::MAX_OUTLIER_FRACTION,
        ashray::compare::MAX_MEAN
    );
    let mut rows = Vec::new();
    for (name, scene) in &scenes {
        let flat = FlatScene::from_scene(scene).with_context(|| name.clone())?;
        let (gimg, gst, _) = gpu.render(&flat, &settings).with_context(|| name.clone())?;
        let (cimg, cst) = render::render_cpu(&flat, &settings).with_context(|| name.clone())?;
        let diff = srgb_diff(&gimg, &cimg, TOLERANCE);
        let bad = non_finite(&gimg) + non_finite(&cimg);
        let agrees = diff.agrees() && bad == 0;
        println!(
            "{:<28} {}  {}{}",
            name,
            if agrees { "agrees   " } else { "DISAGREES" },
            diff.describe(),
            if bad > 0 {
                format!(", {bad} non-finite pixels")
            } else {
                String::new()
            }
        );
        if !agrees {
            for (img, what) in [(&gimg, "gpu"), (&cimg, "cpu")] {
                ashray::output::write_image(img, &a.out.join(format!("{name}-{what}.png")))?;
            }
            let p = a.out.join(format!("{name}-diff.png"));
            ashray::output::save_rgb8(&diff_image(&gimg, &cimg), &p)?;
        }
        rows.push(Row {
            scene: name.clone(),
            triangles: scene.triangle_count(),
            gpu_ms: gst.gpu_ms,
            cpu_ms: cst.gpu_ms,
            diff,
            non_finite: bad,
            agrees,
        });
    }
    drop(gpu);
    let validation = messages.lock().map(|m| m.len()).unwrap_or(0);
    if let Some(p) = &a.json {
        let v = serde_json::json!({
            "device": device,
            "width": a.width,
            "height": a.height,
            "spp": a.spp,
            "max_depth": a.max_depth,
            "validation": a.dev.validate,
            "validation_messages": validation,
            "scenes": rows,
        });
        ashray::output::write_file(p, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    let failed: Vec<&str> = rows
        .iter()
        .filter(|r| !r.agrees)
        .map(|r| r.scene.as_str())
        .collect();
    crate::check_validation(&messages, a.dev.validate)?;
    if !failed.is_empty() {
        bail!(
            "{} of {} scene(s) disagree with the CPU reference: {} (images in {})",
            failed.len(),
            rows.len(),
            failed.join(", "),
            a.out.display()
        );
    }
    println!("all {} scene(s) agree", rows.len());
    Ok(())
}
