//! `ashray converge`: error against run time. Renders a sweep of samples per pixel and
//! of maximum depths on the GPU and with the CPU reference, measures each image against
//! a reference, and writes `converge.csv` and a log–log plot.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use ashray::compare::{error_metrics, loglog_slope, ErrorMetrics};
use ashray::plot::{loglog, Series};
use ashray::render::gpu::GpuRenderer;
use ashray::render::{self, Image, Integrator, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::gltf::GltfOptions;

use crate::DeviceArgs;

#[derive(Args)]
pub struct ConvergeArgs {
    /// Scene: builtin:NAME or a glTF file (default: the built-in default scene).
    scene: Option<String>,
    /// Reference image (linear EXR of the same size). Default: rendered once at
    /// --ref-spp and the deepest --depth-list entry, and cached in the output folder.
    #[arg(long = "ref")]
    reference: Option<PathBuf>,
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8,16,32,64")]
    spp_list: Vec<u32>,
    #[arg(long, value_delimiter = ',', default_value = "0,1,2,3,5,8")]
    depth_list: Vec<u32>,
    /// Samples per pixel of the depth sweep.
    #[arg(long, default_value_t = 16)]
    depth_spp: u32,
    /// Area-light samples per shading point (soft shadows), the same for every point of
    /// the sweeps and the reference.
    #[arg(long, default_value_t = 1)]
    light_samples: u32,
    /// Samples per pixel of the rendered reference.
    #[arg(long, default_value_t = 1024)]
    ref_spp: u32,
    /// Light transport: `whitted` or `path` (the reference is rendered with the same).
    #[arg(long, value_enum, default_value_t = Integrator::Whitted)]
    integrator: Integrator,
    #[arg(long, default_value_t = 160)]
    width: u32,
    #[arg(long, default_value_t = 120)]
    height: u32,
    /// Timed runs per point (the median time is used; the image is the same each run).
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Output folder for converge.csv, converge.png, converge.svg and the cached reference.
    #[arg(long, default_value = "converge-out")]
    out: PathBuf,
    /// Skip the CPU reference curves.
    #[arg(long)]
    no_cpu: bool,
    /// Another renderer's measurements of the same scene against the same reference, as
    /// NAME=FILE.csv with the columns spp,seconds,rmse (e.g. from
    /// scripts/make_path_refs.py --converge): drawn beside ashray's curves, with the
    /// ratio of times to equal error. Repeatable.
    #[arg(long, value_name = "NAME=FILE.csv")]
    compare: Vec<String>,
    /// BVH layout for both paths [default: each path's own, as for `render`: binary on
    /// the GPU, wide on the CPU reference].
    #[arg(long, value_enum)]
    bvh: Option<ashray::bvh::BvhLayout>,
    #[command(flatten)]
    dev: DeviceArgs,
}

struct Point {
    path: &'static str,
    sweep: &'static str,
    spp: u32,
    depth: u32,
    ms: f64,
    wall_ms: f64,
    err: ErrorMetrics,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Seed of the reference's samples: different from the sweep's (seed 0), so that the
/// reference's noise is independent of the images measured against it.
const REFERENCE_SEED: u32 = 0x5eed;

pub fn run(a: &ConvergeArgs) -> Result<()> {
    if a.spp_list.is_empty() || a.depth_list.is_empty() || a.runs == 0 {
        bail!("--spp-list, --depth-list and --runs must not be empty or zero");
    }
    let (scene, warnings) = crate::load_scene(a.scene.as_deref(), &GltfOptions::default())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    // Each path traverses its own default layout (or the one `--bvh` names), as `render`
    // would: the CPU curve is then the CPU reference at its fastest.
    let mut flat = FlatScene::from_scene(&scene)?;
    let mut cpu_flat = flat.clone();
    crate::use_bvh(&mut flat, a.bvh, false);
    crate::use_bvh(&mut cpu_flat, a.bvh, true);
    let deepest = *a.depth_list.iter().max().unwrap();
    let base = RenderSettings {
        width: a.width,
        height: a.height,
        spp: a.ref_spp,
        max_depth: deepest,
        light_samples: a.light_samples,
        integrator: a.integrator,
        ..Default::default()
    };
    base.validate()?;
    for &spp in a.spp_list.iter().chain([&a.depth_spp]) {
        RenderSettings { spp, ..base }.validate()?;
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the output folder", a.out.display()))?;
    let ctx = crate::context_for(&a.dev)?;
    let messages = ctx.messages();
    let gpu = GpuRenderer::new(ctx)?;
    let device = gpu.context().info.name.clone();

    let reference = reference(a, &gpu, &flat, base, &device)?;
    let points = measure(a, &gpu, (&flat, &cpu_flat), base, &reference)?;
    let csv_path = write_csv(a, &points)?;
    report(a, &scene.name, &device, deepest, &points, &csv_path)?;
    drop(gpu);
    crate::check_validation(&messages, a.dev.validate)
}

/// The reference image: `--ref FILE.exr`, or rendered at `--ref-spp` with the deepest
/// depth (cached in the output folder under a name holding every setting that changes
/// it).
fn reference(
    a: &ConvergeArgs,
    gpu: &GpuRenderer,
    flat: &FlatScene,
    base: RenderSettings,
    device: &str,
) -> Result<Image> {
    let deepest = base.max_depth;
    Ok(match &a.reference {
        Some(p) => {
            if !p.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
                bail!("{}: the reference must be a linear .exr image (a PNG holds sRGB, not radiance)", p.display());
            }
            read_exr(p, a.width, a.height)?
        }
        None => {
            // Keyed by the scene argument itself (not just the file stem, so that
            // Box.gltf and Box.glb differ) and every setting that changes the image.
            let key: String = a
                .scene
                .as_deref()
                .unwrap_or("builtin:default")
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            let cached = a.out.join(format!(
                "reference-{key}-{}-{}x{}-spp{}-d{}-ls{}.exr",
                a.integrator.name(),
                a.width,
                a.height,
                a.ref_spp,
                deepest,
                a.light_samples
            ));
            if cached.exists() {
                eprintln!("reference: {} (cached)", cached.display());
                read_exr(&cached, a.width, a.height)?
            } else {
                eprintln!(
                    "reference: rendering {}x{} at {} spp, depth {} on {device} ...",
                    a.width, a.height, a.ref_spp, deepest
                );
                let s = RenderSettings {
                    seed: REFERENCE_SEED,
                    ..base
                };
                let (img, _, _) = gpu.render(flat, &s)?;
                ashray::output::write_image(&img, &cached)?;
                img
            }
        }
    })
}

/// Each point of the two sweeps (spp at the deepest depth; depth at `--depth-spp`):
/// the median time of `--runs` renders and the last one's error against `reference`,
/// on the GPU and (unless `--no-cpu`) the CPU reference, each with its scene (`flat`,
/// `cpu_flat`: the same scene, each path's BVH layout).
fn measure(
    a: &ConvergeArgs,
    gpu: &GpuRenderer,
    (flat, cpu_flat): (&FlatScene, &FlatScene),
    base: RenderSettings,
    reference: &Image,
) -> Result<Vec<Point>> {
    let mut points = Vec::new();
    let sweeps: Vec<(&'static str, RenderSettings)> = a
        .spp_list
        .iter()
        .map(|&spp| {
            (
                "spp",
                RenderSettings {
                    spp,
                    seed: 0,
                    ..base
                },
            )
        })
        .chain(a.depth_list.iter().map(|&d| {
            (
                "depth",
                RenderSettings {
                    spp: a.depth_spp,
                    max_depth: d,
                    seed: 0,
                    ..base
                },
            )
        }))
        .collect();
    // One untimed render first, so that no point pays for compiling the pipeline.
    gpu.render(flat, &RenderSettings { spp: 1, ..base })?;
    let bar = indicatif::ProgressBar::new((sweeps.len() * if a.no_cpu { 1 } else { 2 }) as u64);
    for (sweep, s) in &sweeps {
        let (mut ms, mut wall) = (Vec::new(), Vec::new());
        let mut img = None;
        for _ in 0..a.runs {
            let t = std::time::Instant::now();
            let (i, st, _) = gpu.render(flat, s)?;
            wall.push(t.elapsed().as_secs_f64() * 1e3);
            ms.push(st.gpu_ms);
            img = Some(i);
        }
        let err = error_metrics(&img.unwrap(), reference);
        points.push(Point {
            path: "gpu",
            sweep,
            spp: s.spp,
            depth: s.max_depth,
            ms: median(ms),
            wall_ms: median(wall),
            err,
        });
        bar.inc(1);
        if !a.no_cpu {
            let mut ms = Vec::new();
            let mut img = None;
            for _ in 0..a.runs {
                let (i, st) = render::render_cpu(cpu_flat, s)?;
                ms.push(st.gpu_ms);
                img = Some(i);
            }
            let err = error_metrics(&img.unwrap(), reference);
            let t = median(ms);
            points.push(Point {
                path: "cpu",
                sweep,
                spp: s.spp,
                depth: s.max_depth,
                ms: t,
                wall_ms: t,
                err,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();

    Ok(points)
}

/// The points as `converge.csv` in the output folder; returns its path.
fn write_csv(a: &ConvergeArgs, points: &[Point]) -> Result<PathBuf> {
    let mut csv =
        String::from("path,sweep,spp,max_depth,gpu_ms,wall_ms,rmse,rel_mse,psnr,max_err\n");
    for p in points {
        writeln!(
            csv,
            "{},{},{},{},{:.4},{:.4},{:.6e},{:.6e},{:.3},{:.6e}",
            p.path,
            p.sweep,
            p.spp,
            p.depth,
            p.ms,
            p.wall_ms,
            p.err.rmse,
            p.err.rel_mse,
            p.err.psnr,
            p.err.max_err
        )
        .unwrap();
    }
    let csv_path = a.out.join("converge.csv");
    ashray::output::write_file(&csv_path, csv.as_bytes())?;

    Ok(csv_path)
}

/// The table, the log-log slopes and the plot (`converge.png`, `converge.svg`).
fn report(
    a: &ConvergeArgs,
    scene: &str,
    device: &str,
    deepest: u32,
    points: &[Point],
    csv_path: &Path,
) -> Result<()> {
    println!(
        "scene {} on {device}, {}x{}, reference {}",
        scene,
        a.width,
        a.height,
        a.reference
            .as_ref()
            .map_or(format!("{} spp, depth {deepest}", a.ref_spp), |p| p
                .display()
                .to_string())
    );
    println!(
        "{:<4} {:<6} {:>5} {:>6} {:>10} {:>11} {:>11} {:>8} {:>10}",
        "path", "sweep", "spp", "depth", "ms", "RMSE", "relMSE", "PSNR", "max err"
    );
    for p in points {
        println!(
            "{:<4} {:<6} {:>5} {:>6} {:>10.2} {:>11.4e} {:>11.4e} {:>8.2} {:>10.4}",
            p.path,
            p.sweep,
            p.spp,
            p.depth,
            p.ms,
            p.err.rmse,
            p.err.rel_mse,
            p.err.psnr,
            p.err.max_err
        );
    }
    let mut series = Vec::new();
    for path in ["gpu", "cpu"] {
        for sweep in ["spp", "depth"] {
            let pts: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.path == path && p.sweep == sweep)
                .map(|p| (p.ms, p.err.rmse))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let slope = loglog_slope(&pts);
            let slope_txt = slope.map_or("n/a".to_string(), |s| format!("{s:.2}"));
            println!("slope of log RMSE vs log time, {path} {sweep} sweep: {slope_txt}");
            let label = if path == "gpu" { "GPU" } else { "CPU ref" };
            series.push(Series {
                name: format!("{label}, {sweep} sweep (slope {slope_txt})"),
                points: pts,
                dashed: path == "cpu",
            });
        }
    }
    for (name, pts) in external_curves(&a.compare)? {
        for path in ["gpu", "cpu"] {
            let ours: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.path == path && p.sweep == "spp")
                .map(|p| (p.ms, p.err.rmse))
                .collect();
            if let Some((median, (rmse, low))) = time_ratio_at_equal_error(&ours, &pts) {
                println!(
                    "{path} spp sweep / {name}: {low:.2}× the time to equal RMSE at {rmse:.3e}, the lowest both reach ({median:.2}× the median over all)"
                );
            } else {
                println!("{path} spp sweep / {name}: no RMSE that both curves reach");
            }
        }
        series.push(Series {
            name,
            points: pts,
            dashed: true,
        });
    }
    let title = format!("{}: RMSE vs render time ({}x{})", scene, a.width, a.height);
    for ext in ["png", "svg"] {
        let p = a.out.join(format!("converge.{ext}"));
        loglog(
            &p,
            &title,
            "render time [ms] (GPU: timestamps; CPU: wall)",
            "RMSE vs reference (linear)",
            &series,
        )?;
    }
    println!(
        "wrote {}, converge.png and converge.svg in {}",
        csv_path.display(),
        a.out.display()
    );
    Ok(())
}

/// One measured curve: its name and (milliseconds, RMSE) points.
type Curve = (String, Vec<(f64, f64)>);

/// The curves of `--compare NAME=FILE.csv`.
fn external_curves(args: &[String]) -> Result<Vec<Curve>> {
    let mut out = Vec::new();
    for arg in args {
        let (name, file) = arg
            .split_once('=')
            .with_context(|| format!("--compare {arg}: expected NAME=FILE.csv"))?;
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("--compare {arg}: cannot read {file}"))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines
            .next()
            .unwrap_or("")
            .split(',')
            .map(str::trim)
            .collect();
        let col = |c: &str| {
            header
                .iter()
                .position(|h| *h == c)
                .with_context(|| format!("{file}: no `{c}` column (need spp,seconds,rmse)"))
        };
        let (sec, rmse) = (col("seconds")?, col("rmse")?);
        let mut pts = Vec::new();
        for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let num = |k: usize| -> Result<f64> {
                let v: f64 = f
                    .get(k)
                    .and_then(|x| x.parse().ok())
                    .with_context(|| format!("{file}: line {}: not a number", i + 2))?;
                if !(v.is_finite() && v > 0.0) {
                    bail!("{file}: line {}: {v} must be positive", i + 2);
                }
                Ok(v)
            };
            pts.push((num(sec)? * 1e3, num(rmse)?));
        }
        if pts.is_empty() {
            bail!("{file}: no measurements");
        }
        out.push((name.to_string(), pts));
    }
    Ok(out)
}

/// (our time at their RMSE) / (their time) for each of `theirs`' points whose RMSE lies
/// within our range, our time interpolated linearly in log–log between the two
/// measurements that bracket it: the median ratio, and (RMSE, ratio) at the lowest such
/// RMSE (where fixed costs matter least). `None` when no RMSE of theirs is in range.
fn time_ratio_at_equal_error(
    ours: &[(f64, f64)],
    theirs: &[(f64, f64)],
) -> Option<(f64, (f64, f64))> {
    let mut ratios = Vec::new();
    let mut lowest: Option<(f64, f64)> = None;
    for &(t, e) in theirs {
        for w in ours.windows(2) {
            let ((t0, e0), (t1, e1)) = (w[0], w[1]);
            if (e0 - e) * (e1 - e) <= 0.0 && e0 != e1 {
                let f = (e.ln() - e0.ln()) / (e1.ln() - e0.ln());
                let ours_t = (t0.ln() + f * (t1.ln() - t0.ln())).exp();
                ratios.push(ours_t / t);
                if lowest.is_none_or(|(le, _)| e < le) {
                    lowest = Some((e, ours_t / t));
                }
                break;
            }
        }
    }
    let lowest = lowest?;
    Some((median(ratios), lowest))
}

fn read_exr(p: &Path, w: u32, h: u32) -> Result<Image> {
    let img = image::open(p)
        .with_context(|| format!("{}: cannot read the reference image", p.display()))?
        .to_rgb32f();
    if img.dimensions() != (w, h) {
        bail!(
            "{}: the reference is {}x{}, the sweep renders {w}x{h}",
            p.display(),
            img.width(),
            img.height()
        );
    }
    Ok(Image {
        width: w,
        height: h,
        pixels: img.pixels().map(|p| p.0).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::time_ratio_at_equal_error;

    /// Ours at 10 ms and 40 ms reach RMSE 0.1 and 0.05; theirs reach 0.07 in 5 ms.
    #[test]
    fn the_time_ratio_interpolates_in_log_log() {
        let ours = [(10.0, 0.1), (40.0, 0.05)];
        let (median, (rmse, ratio)) = time_ratio_at_equal_error(&ours, &[(5.0, 0.07)]).unwrap();
        // log t is linear in log e between the two points: t = 10·4^(ln(0.1/0.07)/ln 2).
        let t: f64 = 10.0 * 4f64.powf((0.1f64 / 0.07).ln() / 2f64.ln());
        assert!(
            (ratio - t / 5.0).abs() < 1e-9,
            "{ratio} against {}",
            t / 5.0
        );
        assert_eq!((median, rmse), (ratio, 0.07));
    }

    /// No RMSE of theirs within our range: no ratio, and no panic.
    #[test]
    fn curves_that_never_meet_give_no_ratio() {
        let ours = [(10.0, 0.1), (40.0, 0.05)];
        assert!(time_ratio_at_equal_error(&ours, &[(5.0, 0.01), (9.0, 0.2)]).is_none());
        assert!(time_ratio_at_equal_error(&ours, &[]).is_none());
    }
}
