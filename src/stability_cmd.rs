//! `ashray stability`: runs every case of the numerical-stability report
//! (`ashray::stability`) and prints, and writes as JSON and Markdown, one row per case.
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

use ashray::render::gpu::GpuRenderer;
use ashray::stability::{far_gltf, images, markdown, rays};

use crate::DeviceArgs;

#[derive(Args)]
pub struct StabilityArgs {
    /// Output folder for stability.json and stability.md.
    #[arg(long, default_value = "stability-out")]
    out: PathBuf,
    /// Smaller images and ray sets (what the test suite runs).
    #[arg(long)]
    quick: bool,
    /// Also the 16384×16384 image of case 10 (minutes on lavapipe).
    #[arg(long)]
    full: bool,
    /// Measure the CPU f32 path only (no Vulkan device needed).
    #[arg(long)]
    no_gpu: bool,
    #[command(flatten)]
    dev: DeviceArgs,
}

pub fn run(a: &StabilityArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the output folder", a.out.display()))?;
    let mut messages = None;
    let gpu = if a.no_gpu {
        None
    } else {
        let ctx = crate::context_for(&a.dev)?;
        messages = Some(ctx.messages());
        Some(GpuRenderer::new(ctx)?)
    };
    eprintln!("ray sets (GPU, CPU reference in f32 and f64) ...");
    let mut outcomes = rays::all(gpu.as_ref(), a.quick);
    eprintln!(
        "scenes ({}, CPU f32 and the f64 reference) ...",
        gpu.as_ref()
            .map_or("no GPU".to_string(), |g| g.context().info.name.clone())
    );
    let runner = images::Runner {
        gpu: gpu.as_ref(),
        quick: a.quick,
        full: a.full,
    };
    outcomes.extend(images::all(&runner));
    eprintln!("glTF scenes placed far away and scaled through their root node ...");
    outcomes.extend(far_gltf::all(gpu.as_ref(), a.quick, &a.out)?);
    // Teardown first, so that messages about destroying objects count too.
    drop(gpu);
    let table = markdown(&outcomes);
    println!("{table}");
    let md = a.out.join("stability.md");
    ashray::output::write_file(&md, table.as_bytes())?;
    let json = a.out.join("stability.json");
    ashray::output::write_file(&json, serde_json::to_string_pretty(&outcomes)?.as_bytes())?;
    let failed = outcomes.iter().filter(|o| !o.pass).count();
    eprintln!(
        "{} cases, {failed} out of bounds; wrote {} and {}",
        outcomes.len(),
        md.display(),
        json.display()
    );
    if let Some(m) = &messages {
        crate::check_validation(m, a.dev.validate)?;
    }
    if failed > 0 {
        bail!("{failed} stability case(s) out of bounds");
    }
    Ok(())
}
