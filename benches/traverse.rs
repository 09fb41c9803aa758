//! CPU traversal alone: the view ray set of each benchmark model (one camera ray per
//! pixel of a 1024×768 view, then one shadow ray per hit; `render::view_rays`) traced by
//! the CPU reference in both BVH layouts, on one thread and on every core. Median of 5
//! runs after one warm-up, Mrays/s. This is the loop to profile when changing the CPU
//! traversal (`perf record cargo bench --bench traverse`); `ashray bench
//! --compare-embree` sets the same figures beside Embree's and the GPU path's.
//!
//! Run: `cargo bench --bench traverse [-- MODEL.glb|builtin:NAME ...]` (`ASHRAY_BVH=wide` or `binary`:
//! that layout alone; `ASHRAY_RAYS=one`: every ray traced on its own by `trace_ray`,
//! without the scene-box test of four rays at once and the packets of eight that
//! `trace_rays` makes, to measure what they gain). Without arguments it takes
//! the bunny and the conference room from the sample models (`ashray::sample_models`:
//! README, "Sample models"), and says so when they are not there.
use std::time::Instant;

use ashray::bvh::BvhLayout;
use ashray::gpu_types::QueryRay;
use ashray::render::cpu::single::traverse;
use ashray::render::view_rays::view_rays;
use ashray::render::{frame_constants, RenderSettings};
use ashray::scene::flatten::FlatScene;
use rayon::prelude::*;

const RUNS: usize = 5;

/// Both layouts, or the one `ASHRAY_BVH` names (`binary`, `wide`): profile one alone.
fn layouts() -> Vec<BvhLayout> {
    match std::env::var("ASHRAY_BVH").as_deref() {
        Ok("binary") => vec![BvhLayout::Binary],
        Ok("wide") => vec![BvhLayout::Wide],
        _ => vec![BvhLayout::Binary, BvhLayout::Wide],
    }
}

/// Median milliseconds of `RUNS` traces of `rays` after one warm-up, and the hits.
fn time(rays: &[QueryRay], trace: impl Fn(&[QueryRay]) -> usize) -> (f64, usize) {
    let hits = trace(rays);
    let mut ms: Vec<f64> = (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            assert_eq!(
                trace(rays),
                hits,
                "a trace found a different number of hits"
            );
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    (ms[RUNS / 2], hits)
}

fn main() {
    let models = ashray::sample_models::bench_models();
    println!(
        "{:<12} {:>7} {:>9} {:>10} {:>10} {:>10} {:>10}",
        "model", "layout", "rays", "1 thread", "prim/shad", "all cores", "prim/shad"
    );
    for model in models {
        // `builtin:NAME`: a built-in scene (spheres, planes and instances included).
        let builtin = model.to_str().and_then(|m| m.strip_prefix("builtin:"));
        let scene = match builtin {
            Some(name) => {
                ashray::scene::builtin::by_name(name).unwrap_or_else(|e| panic!("{name}: {e:#}"))
            }
            None if !model.exists() => {
                println!("{}", ashray::sample_models::missing(&model));
                continue;
            }
            None => {
                ashray::scene::gltf::load(&model, &Default::default())
                    .unwrap_or_else(|e| panic!("{}: {e:#}", model.display()))
                    .scene
            }
        };
        let mut flat = FlatScene::from_scene(&scene).expect("the scene flattens");
        let s = RenderSettings {
            width: 1024,
            height: 768,
            ..Default::default()
        };
        let pc = frame_constants(&flat, &s).expect("the view's constants");
        let set = view_rays(&flat, &pc);
        let name = model.file_stem().unwrap().to_string_lossy().to_string();
        for layout in layouts() {
            if flat.set_bvh(layout) != layout {
                println!("{name}: no {layout:?} BVH");
                continue;
            }
            let one_by_one = std::env::var("ASHRAY_RAYS").as_deref() == Ok("one");
            let hits = |rays: &[QueryRay]| {
                let mut hits = 0;
                if one_by_one {
                    for r in rays {
                        let r = traverse::AsRay::ray(r);
                        let h = traverse::trace_ray(&flat, &pc, r.origin, r.dir, r.tmax, r.any_hit);
                        hits += (h.index != traverse::NO_HIT) as usize;
                    }
                } else {
                    traverse::trace_rays(&flat, &pc, rays, |_, h| {
                        hits += (h.index != traverse::NO_HIT) as usize
                    });
                }
                hits
            };
            let serial = |rays: &[QueryRay]| hits(rays);
            let parallel = |rays: &[QueryRay]| rays.par_chunks(64).map(hits).sum();
            let (prim, shadow) = set.rays.split_at(set.primaries);
            let rate = |n: usize, ms: f64| n as f64 / ms / 1e3;
            let mut cols = Vec::new();
            for trace in [&serial as &dyn Fn(&[QueryRay]) -> usize, &parallel] {
                let (pm, _) = time(prim, trace);
                let (sm, _) = time(shadow, trace);
                cols.push(format!("{:>10.2}", rate(set.rays.len(), pm + sm)));
                cols.push(format!(
                    "{:>10}",
                    format!("{:.2}/{:.2}", rate(prim.len(), pm), rate(shadow.len(), sm))
                ));
            }
            println!(
                "{:<12} {:>7} {:>9} {}",
                name,
                format!("{layout:?}").to_lowercase(),
                set.rays.len(),
                cols.join(" ")
            );
        }
    }
}
