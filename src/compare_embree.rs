//! `ashray bench --compare-embree`: ashray's traversal and Embree 3's, fed the same rays.
//!
//! A render times shading too; this times only what a ray tracer's core does, so that
//! it can be set beside an independent one:
//! 1. the *view ray set* of each scene (`render::view_rays`): one camera ray through
//!    every pixel centre of the bench view, in 8×8 tiles, then one shadow ray per hit;
//! 2. ashray traces it with the CPU reference (f32, rayon on every core) and with the
//!    GPU path (`shaders/rays.comp`, the scene's specialisation, device timestamps);
//! 3. `benches/embree_trace.c`, compiled here against `libembree3` on first use, builds
//!    an Embree scene of the same triangles (medium quality; high, which makes spatial
//!    splits too, beside `--spatial-splits`) and traces the same rays
//!    with its single-ray and 8-ray packet kernels on as many threads, once before
//!    ashray's timing and once after it (its times are the means of the two);
//! 4. the table gives Mrays/s, the ratios to Embree's faster kernel in this one run,
//!    and what each found (hits, shadowed rays), which must agree.
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, ensure, Context, Result};
use serde::Deserialize;

use ashray::bvh::spatial::BUDGET;
use ashray::bvh::{Aabb, BuildOptions, BvhLayout};
use ashray::gpu_types as gt;
use ashray::render::gpu::GpuRenderer;
use ashray::render::view_rays::{view_rays, RaySet};
use ashray::render::{frame_constants, RenderSettings};
use ashray::scene::flatten::FlatScene;

use crate::bench::Spread;
use crate::trace_timing::{found_list, rate_cell, rates, time_cpu, time_gpu, Found};

/// Times ashray's build of the scene's tree the way the harness times Embree's: the
/// median of `runs` builds after one warm-up (the first build of a process also pays
/// for page faults in memory that later builds reuse). Returns the binary build's
/// median and the wide collapse's, in ms: the wide layout needs both.
fn time_build(tris: &[gt::Prim], spatial_splits: bool, runs: usize) -> (f64, f64) {
    let corners = |p: &gt::Prim| [p.p0.into(), p.p1.into(), p.p2.into()];
    let bounds: Vec<Aabb> = tris
        .iter()
        .map(|p| Aabb::from_points(&corners(p)))
        .collect();
    let triangle = |i: usize| Some(corners(&tris[i]));
    let (mut build, mut collapse) = (Vec::new(), Vec::new());
    for i in 0..=runs {
        let t = std::time::Instant::now();
        let opts = BuildOptions::default();
        let bvh = if spatial_splits {
            ashray::bvh::spatial::build_spatial(&bounds, &triangle, BUDGET, opts)
        } else {
            ashray::bvh::build(&bounds, opts)
        };
        let b = t.elapsed().as_secs_f64() * 1e3;
        let t = std::time::Instant::now();
        let mut wide = Vec::with_capacity(bvh.nodes.len() / 2 + 1);
        ashray::bvh::wide::collapse(&bvh.nodes, 0, &mut wide);
        let c = t.elapsed().as_secs_f64() * 1e3;
        if i > 0 {
            build.push(b);
            collapse.push(c);
        }
    }
    (Spread::of(build).median, Spread::of(collapse).median)
}

/// The scene's triangles, each once: a tree built with spatial splits lists a cut
/// triangle once per leaf that holds a piece of it, and Embree is given the triangles
/// themselves.
fn triangles(flat: &FlatScene) -> Vec<gt::Prim> {
    let b = &flat.bvh_stats;
    if b.references == b.primitives {
        return flat.prims.clone();
    }
    let mut seen = std::collections::HashSet::new();
    flat.prims
        .iter()
        .filter(|p| seen.insert(bytemuck::cast::<gt::Prim, [u32; 12]>(**p)))
        .copied()
        .collect()
}

/// Writes the set and the scene's triangles (`compare_scene` refuses other scenes), in
/// the harness's format (the comment at the top of
/// benches/embree_trace.c).
fn write_input(path: &Path, tris: &[gt::Prim], set: &RaySet) -> Result<()> {
    let mut b = Vec::with_capacity(24 + tris.len() * 48 + set.rays.len() * 32);
    b.extend_from_slice(b"ASHRAYS1");
    for v in [
        tris.len() as u32 * 3,
        tris.len() as u32,
        set.rays.len() as u32,
        0,
    ] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    // Unindexed: three vertices per triangle, exactly the positions ashray traces.
    for p in tris {
        for v in [p.p0, p.p1, p.p2] {
            b.extend_from_slice(bytemuck::cast_slice(&v));
        }
    }
    for i in 0..tris.len() as u32 * 3 {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b.extend_from_slice(bytemuck::cast_slice(&set.rays));
    ashray::output::write_file(path, &b)
}

#[derive(Clone, Copy, Deserialize)]
struct EmbreeKind {
    rays: usize,
    hits: usize,
    packet_hits: usize,
    single_ms: f64,
    packet8_ms: f64,
}

#[derive(Deserialize)]
struct EmbreeReport {
    embree: String,
    quality: String,
    build_ms: f64,
    primary: EmbreeKind,
    shadow: EmbreeKind,
}

impl EmbreeKind {
    /// The mean of two runs' times; the hits must be the same.
    fn mean(&self, other: &EmbreeKind) -> Result<EmbreeKind> {
        ensure!(
            (self.rays, self.hits, self.packet_hits) == (other.rays, other.hits, other.packet_hits),
            "two runs of the Embree harness found different hits"
        );
        Ok(EmbreeKind {
            single_ms: (self.single_ms + other.single_ms) / 2.0,
            packet8_ms: (self.packet8_ms + other.packet8_ms) / 2.0,
            ..*self
        })
    }
}

impl EmbreeReport {
    /// The mean of two runs' times (build and traversal).
    fn mean(&self, other: &EmbreeReport) -> Result<EmbreeReport> {
        Ok(EmbreeReport {
            embree: self.embree.clone(),
            quality: self.quality.clone(),
            build_ms: (self.build_ms + other.build_ms) / 2.0,
            primary: self.primary.mean(&other.primary)?,
            shadow: self.shadow.mean(&other.shadow)?,
        })
    }
}

/// The harness binary, compiled into the target folder when missing or older than its
/// source.
fn harness() -> Result<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("benches/embree_trace.c");
    let exe = root.join("target/embree_trace");
    let stale = match (std::fs::metadata(&exe), std::fs::metadata(&src)) {
        (Ok(e), Ok(s)) => e.modified()? < s.modified()?,
        (Err(_), Ok(_)) => true,
        (_, Err(e)) => bail!("{}: {e} (the Embree harness's source)", src.display()),
    };
    if stale {
        eprintln!("compiling {} against Embree 3", src.display());
        let out = Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
            .args(["-O3", "-march=native", "-o"])
            .arg(&exe)
            .arg(&src)
            .args(["-lembree3", "-lpthread"])
            .output()
            .context("running the C compiler (`cc`) for the Embree harness")?;
        ensure!(
            out.status.success(),
            "compiling the Embree harness failed (is `libembree-dev` installed? \
             `apt-get install libembree-dev`):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(exe)
}

/// Runs the harness; `high`: Embree's high-quality builder (spatial splits) instead of
/// the medium one.
fn run_embree(
    exe: &Path,
    input: &Path,
    threads: usize,
    runs: usize,
    high: bool,
) -> Result<EmbreeReport> {
    let out = Command::new(exe)
        .arg(input)
        .arg(threads.to_string())
        .arg(runs.to_string())
        .arg(if high { "high" } else { "medium" })
        .output()
        .with_context(|| format!("running {}", exe.display()))?;
    ensure!(
        out.status.success(),
        "the Embree harness failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).context("reading the Embree harness's report")
}

/// One scene's row of the comparison.
pub struct Row {
    pub name: String,
    pub triangles: usize,
    pub primaries: usize,
    pub shadows: usize,
    /// Medians after a warm-up, as the harness times Embree: ashray's binary build,
    /// the collapse of that tree into the wide one, Embree's build.
    pub ashray_build_ms: f64,
    pub ashray_collapse_ms: f64,
    /// ashray's tree was built with spatial splits (`--spatial-splits`).
    pub spatial_splits: bool,
    pub embree_build_ms: f64,
    /// Embree's builder: `medium`, or `high` (spatial splits) beside `--spatial-splits`.
    pub embree_quality: String,
    pub embree: String,
    /// Mrays/s: Embree's single-ray and packet kernels, ashray's CPU and GPU paths;
    /// each (primary, shadow, all).
    pub embree_single: [f64; 3],
    pub embree_packet: [f64; 3],
    /// Per layout (binary, wide).
    pub cpu: [[f64; 3]; 2],
    pub gpu: [[f64; 3]; 2],
    pub binary_nodes: usize,
    pub wide_nodes: usize,
    pub embree_found: Found,
    /// The scene has single-sided materials (which ashray culls and Embree does not).
    pub single_sided: bool,
    /// CPU and GPU, binary then wide.
    pub found: Vec<Found>,
}

/// Compares one scene (triangles only: Embree is given no spheres, planes or
/// instances).
pub fn compare_scene(
    gpu: &GpuRenderer,
    name: &str,
    flat: &mut FlatScene,
    s: &RenderSettings,
    warmup: usize,
    runs: usize,
    spatial_splits: bool,
) -> Result<Row> {
    let f = &flat.features;
    ensure!(
        f.triangles && !f.spheres && !f.planes && !f.instances && !f.alpha_mask,
        "{name}: the Embree comparison traces plain triangle scenes (no spheres, planes, \
         instances or alpha masks)"
    );
    let pc = frame_constants(flat, s)?;
    let set = view_rays(flat, &pc);
    let shadows = set.rays.len() - set.primaries;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/embree");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let input = dir.join(format!("{name}.rays"));
    let tris = triangles(flat);
    write_input(&input, &tris, &set)?;
    let exe = harness()?;
    let threads = rayon::current_num_threads();
    // Spatial splits against Embree's builder that makes them too. Embree is timed
    // before ashray and again after it, and its times are the means of the two: this
    // machine's speed drifts within seconds, and a ratio of one tracer timed in a slow
    // phase to the other timed in a fast one says nothing about either.
    let before = run_embree(&exe, &input, threads, runs, spatial_splits)?;
    ensure!(
        before.primary.rays == set.primaries && before.shadow.rays == shadows,
        "the Embree harness read {} + {} rays, not {} + {shadows}",
        before.primary.rays,
        before.shadow.rays,
        set.primaries
    );
    let n = [set.primaries, shadows];
    let (mut cpu, mut gpu_rates, mut found) = ([[0.0; 3]; 2], [[0.0; 3]; 2], Vec::new());
    for (k, layout) in [BvhLayout::Binary, BvhLayout::Wide].into_iter().enumerate() {
        ensure!(
            flat.set_bvh(layout) == layout,
            "{name}: no wide BVH (its traversal stack could overflow, or a leaf does not fit a stack entry)"
        );
        let (cp, cs, cf) = time_cpu(flat, &pc, &set, warmup, runs);
        let (gp, gs, gf) = time_gpu(gpu, flat, &set, warmup, runs)?;
        cpu[k] = rates(n, [cp.median, cs.median]);
        gpu_rates[k] = rates(n, [gp.median, gs.median]);
        found.extend([cf, gf]);
    }
    let wide_nodes = flat.wide_nodes.len();
    let (ashray_build_ms, ashray_collapse_ms) = time_build(&tris, spatial_splits, runs);
    flat.set_bvh(BvhLayout::Binary);
    let e = before.mean(&run_embree(&exe, &input, threads, runs, spatial_splits)?)?;
    Ok(Row {
        name: name.to_string(),
        // Only triangles: `compare_scene` refuses the rest.
        triangles: tris.len(),
        primaries: set.primaries,
        shadows,
        ashray_build_ms,
        ashray_collapse_ms,
        spatial_splits,
        embree_build_ms: e.build_ms,
        embree_quality: e.quality.clone(),
        embree: e.embree.clone(),
        embree_single: rates(n, [e.primary.single_ms, e.shadow.single_ms]),
        embree_packet: rates(n, [e.primary.packet8_ms, e.shadow.packet8_ms]),
        cpu,
        gpu: gpu_rates,
        binary_nodes: flat.nodes.len(),
        wide_nodes,
        single_sided: flat.features.back_face_culling,
        embree_found: Found {
            hits: e.primary.hits.max(e.primary.packet_hits),
            shadowed: e.shadow.hits.max(e.shadow.packet_hits),
        },
        found,
    })
}

/// The comparison's Markdown table.
pub fn markdown(rows: &[Row], device: &str, threads: usize) -> String {
    let mut s = format!(
        "## Traversal against Embree ({threads} threads; GPU: {device})\n\n\
         Mrays/s, primary / shadow / all rays. Ratios: all rays, ashray's faster layout \
         to Embree's faster kernel, in this run; Embree's times are the means of a run \
         before ashray's and one after. Build: median ms after a warm-up, ashray's \
         binary tree (+ its collapse into the wide one) against Embree's, whose builder \
         quality is named (medium; high, with spatial splits, beside ashray's SBVH).\n\n\
         | scene | tris | rays (primary + shadow) | build ms ashray (+ wide) / Embree | nodes binary / wide | \
         Embree 1-ray | Embree 8-packet | CPU binary | CPU wide | GPU binary | GPU wide | \
         CPU / Embree | GPU / Embree | all agree (hits / shadowed) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    let f = rate_cell;
    for r in rows {
        let best = r.embree_single[2].max(r.embree_packet[2]);
        let build = format!(
            "{:.1} (+ {:.1}){} / {:.1} {}",
            r.ashray_build_ms,
            r.ashray_collapse_ms,
            if r.spatial_splits { " SBVH" } else { "" },
            r.embree_build_ms,
            r.embree_quality,
        );
        let agree = r.found.iter().all(|x| *x == r.embree_found);
        let hits_agree = r.found.iter().all(|x| x.hits == r.embree_found.hits);
        let verdict = match (agree, hits_agree && r.single_sided) {
            (true, _) => "yes",
            // docs/throughput.md: a shadow ray crossing a single-sided surface from
            // behind is blocked for Embree only.
            (false, true) => "hits yes; shadowed no (single-sided surfaces: culled by ashray only)",
            (false, false) => "NO",
        };
        s += &format!(
            "| {} | {} | {} + {} | {} | {} / {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {} ({} / {}) |\n",
            r.name,
            r.triangles,
            r.primaries,
            r.shadows,
            build,
            r.binary_nodes,
            r.wide_nodes,
            f(&r.embree_single),
            f(&r.embree_packet),
            f(&r.cpu[0]),
            f(&r.cpu[1]),
            f(&r.gpu[0]),
            f(&r.gpu[1]),
            r.cpu[0][2].max(r.cpu[1][2]) / best,
            r.gpu[0][2].max(r.gpu[1][2]) / best,
            verdict,
            r.embree_found.hits,
            r.embree_found.shadowed,
        );
        if !agree {
            s += &format!(
                "\n{}: ashray found (CPU binary, GPU binary, CPU wide, GPU wide) {}\n",
                r.name,
                found_list(&r.found)
            );
        }
    }
    if let Some(r) = rows.first() {
        s += &format!("\nEmbree {}.\n", r.embree);
    }
    s
}
