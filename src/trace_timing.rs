//! Timing ashray's traversal alone on a scene's view ray set (`render::view_rays`: one
//! camera ray through every pixel centre of the bench view, in 8×8 tiles, then one
//! shadow ray per hit), on the CPU reference and on the GPU path, in both BVH layouts.
//!
//! `ashray bench --compare-embree` sets these figures beside Embree's;
//! `ashray bench --view-rays` reports them alone, where Embree cannot be built (a GPU
//! machine without a compiler, say) or is not wanted, and for scenes Embree is not given
//! (spheres, planes, instances).
use anyhow::Result;
use rayon::prelude::*;

use ashray::bvh::BvhLayout;
use ashray::gpu_types::{PushConstants, QueryRay};
use ashray::render::cpu::single::traverse;
use ashray::render::gpu::GpuRenderer;
use ashray::render::view_rays::{view_rays, RaySet};
use ashray::render::{frame_constants, RenderSettings};
use ashray::scene::flatten::FlatScene;

use crate::bench::Spread;

/// What a tracer found: hits among the primaries, shadowed among the shadow rays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Found {
    pub hits: usize,
    pub shadowed: usize,
}

/// Times `runs` traces (after `warmup`) of the set on the CPU reference.
pub fn time_cpu(
    flat: &FlatScene,
    pc: &PushConstants,
    set: &RaySet,
    warmup: usize,
    runs: usize,
) -> (Spread, Spread, Found) {
    let trace = |rays: &[QueryRay]| -> usize {
        rays.par_chunks(64)
            .map(|chunk| {
                let mut hits = 0;
                traverse::trace_rays(flat, pc, chunk, |_, h| {
                    hits += (h.index != traverse::NO_HIT) as usize
                });
                hits
            })
            .sum()
    };
    let (prim, shadow) = set.rays.split_at(set.primaries);
    let (mut pm, mut sm) = (Vec::new(), Vec::new());
    let mut found = Found {
        hits: 0,
        shadowed: 0,
    };
    for i in 0..warmup + runs {
        let t = std::time::Instant::now();
        found.hits = trace(prim);
        let p = t.elapsed().as_secs_f64() * 1e3;
        let t = std::time::Instant::now();
        found.shadowed = trace(shadow);
        let s = t.elapsed().as_secs_f64() * 1e3;
        if i >= warmup {
            pm.push(p);
            sm.push(s);
        }
    }
    (Spread::of(pm), Spread::of(sm), found)
}

/// Times the set on the GPU path, primaries and shadow rays as separate dispatches.
pub fn time_gpu(
    gpu: &GpuRenderer,
    flat: &FlatScene,
    set: &RaySet,
    warmup: usize,
    runs: usize,
) -> Result<(Spread, Spread, Found)> {
    let (prim, shadow) = set.rays.split_at(set.primaries);
    let (ph, pm) = gpu.time_rays(flat, prim, warmup + runs)?;
    let (sh, sm) = gpu.time_rays(flat, shadow, warmup + runs)?;
    let found = Found {
        hits: ph.iter().filter(|h| h.t >= 0.0).count(),
        shadowed: sh.iter().filter(|h| h.t >= 0.0).count(),
    };
    Ok((
        Spread::of(pm[warmup..].to_vec()),
        Spread::of(sm[warmup..].to_vec()),
        found,
    ))
}

/// Mrays/s of `n` = (primary, shadow) rays traced in `ms` = (primary, shadow): each,
/// and all together.
pub fn rates(n: [usize; 2], ms: [f64; 2]) -> [f64; 3] {
    // An empty set (a view whose camera rays hit nothing has no shadow rays) has no rate.
    let r = |n: usize, ms: f64| match n {
        0 => f64::NAN,
        _ => n as f64 / (ms * 1e3),
    };
    [
        r(n[0], ms[0]),
        r(n[1], ms[1]),
        r(n[0] + n[1], ms[0] + ms[1]),
    ]
}

/// One scene's view rays, traced by ashray alone (`--view-rays`).
pub struct Row {
    pub name: String,
    pub primitives: usize,
    pub primaries: usize,
    pub shadows: usize,
    pub binary_nodes: usize,
    /// 0 where the scene has no wide tree (`FlatScene::set_bvh` says why).
    pub wide_nodes: usize,
    /// Mrays/s (primary, shadow, all) per layout, binary then wide: `None` for a path
    /// not run (`--no-cpu`) or a layout the scene does not have.
    pub cpu: [Option<[f64; 3]>; 2],
    pub gpu: [Option<[f64; 3]>; 2],
    /// What each run found, in the order run (per layout: CPU, then GPU).
    pub found: Vec<Found>,
}

/// Times the view ray set of `flat` at the size of `s` on the GPU path and, unless
/// `no_cpu`, on the CPU reference, in each layout the scene has. Leaves the scene on
/// its binary layout.
pub fn view_rays_scene(
    gpu: &GpuRenderer,
    name: &str,
    flat: &mut FlatScene,
    s: &RenderSettings,
    warmup: usize,
    runs: usize,
    no_cpu: bool,
) -> Result<Row> {
    let pc = frame_constants(flat, s)?;
    let set = view_rays(flat, &pc);
    let n = [set.primaries, set.rays.len() - set.primaries];
    let (mut cpu, mut gpu_rates, mut found) = ([None; 2], [None; 2], Vec::new());
    let mut wide_nodes = 0;
    for (k, layout) in [BvhLayout::Binary, BvhLayout::Wide].into_iter().enumerate() {
        if flat.set_bvh(layout) != layout {
            continue;
        }
        if layout == BvhLayout::Wide {
            wide_nodes = flat.wide_nodes.len();
        }
        if !no_cpu {
            let (p, sh, f) = time_cpu(flat, &pc, &set, warmup, runs);
            cpu[k] = Some(rates(n, [p.median, sh.median]));
            found.push(f);
        }
        let (p, sh, f) = time_gpu(gpu, flat, &set, warmup, runs)?;
        gpu_rates[k] = Some(rates(n, [p.median, sh.median]));
        found.push(f);
    }
    flat.set_bvh(BvhLayout::Binary);
    Ok(Row {
        name: name.to_string(),
        primitives: flat.prims.len(),
        primaries: n[0],
        shadows: n[1],
        binary_nodes: flat.nodes.len(),
        wide_nodes,
        cpu,
        gpu: gpu_rates,
        found,
    })
}

/// The `--view-rays` table.
pub fn markdown(rows: &[Row], device: &str, threads: usize) -> String {
    let mut s = format!(
        "## View rays: traversal alone ({threads} CPU threads; GPU: {device})\n\n\
         Mrays/s, primary / shadow / all rays, the median of the timed runs (GPU: device \
         timestamps around the dispatches). The primary rays are one camera ray per pixel \
         centre; the shadow rays, one from each hit towards the first light (back to the \
         eye in a scene without one). \
         \"agree\": every path and layout found the same hits and shadowed rays.\n\n\
         | scene | primitives | rays (primary + shadow) | nodes binary / wide | CPU binary | \
         CPU wide | GPU binary | GPU wide | agree (hits / shadowed) |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    let f = |r: &Option<[f64; 3]>| match r {
        Some(r) => rate_cell(r),
        None => "—".to_string(),
    };
    for r in rows {
        let first = r.found[0];
        let agree = r.found.iter().all(|x| *x == first);
        let wide = match r.wide_nodes {
            0 => "none".to_string(),
            w => w.to_string(),
        };
        s += &format!(
            "| {} | {} | {} + {} | {} / {} | {} | {} | {} | {} | {} ({} / {}) |\n",
            r.name,
            r.primitives,
            r.primaries,
            r.shadows,
            r.binary_nodes,
            wide,
            f(&r.cpu[0]),
            f(&r.cpu[1]),
            f(&r.gpu[0]),
            f(&r.gpu[1]),
            if agree { "yes" } else { "NO" },
            first.hits,
            first.shadowed,
        );
        if !agree {
            s += &format!(
                "\n{}: found, in the order run, {}\n",
                r.name,
                found_list(&r.found)
            );
        }
    }
    s
}

/// A table cell of Mrays/s (primary / shadow / all, from [`rates`]), the rate of an
/// empty set as "—".
pub fn rate_cell(r: &[f64; 3]) -> String {
    let x = |v: f64| match v.is_finite() {
        true => format!("{v:.2}"),
        false => "—".to_string(),
    };
    format!("{} / {} / {}", x(r[0]), x(r[1]), x(r[2]))
}

/// What each run found, "hits / shadowed", in order: the line under a table row whose
/// runs disagree.
pub fn found_list(found: &[Found]) -> String {
    let each: Vec<String> = found
        .iter()
        .map(|x| format!("{} / {}", x.hits, x.shadowed))
        .collect();
    each.join("; ")
}
