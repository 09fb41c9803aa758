//! BVH build time on 10k, 100k and 1M random triangles, then on the triangles of each
//! benchmark model: median of 5 builds after one warm-up, with the time per triangle so
//! near-linear scaling is visible, and a hash of the tree (its nodes and primitive order)
//! so that a change meant to make the build faster without changing its trees can be
//! seen to keep them. A model's build is the one `ashray bench --compare-embree` sets
//! beside Embree's: its triangles' boxes in, the binary tree out.
//!
//! Run: `cargo bench --bench bvh_build [-- MODEL.glb ...]`. Without arguments the models
//! are the bunny and the conference room from the sample models (`ashray::sample_models`:
//! README, "Sample models"), skipped with a line when they are not there.
use std::path::Path;
use std::time::Instant;

use ashray::bvh::{build, Aabb, BuildOptions};
use ashray::gpu_types as gt;
use ashray::rng::random;
use ashray::scene::flatten::FlatScene;
use glam::Vec3;

fn triangles(n: u32) -> Vec<Aabb> {
    (0..n)
        .map(|i| {
            let r = |d| random(1, i, 0, d);
            let c = Vec3::new(r(0), r(1), r(2)) * 100.0;
            let pts: Vec<Vec3> = (0..3)
                .map(|k| c + (Vec3::new(r(3 + k), r(6 + k), r(9 + k)) - 0.5) * 2.0)
                .collect();
            Aabb::from_points(&pts)
        })
        .collect()
}

/// The model's triangles' boxes, in the order the flattened scene holds them.
fn model_triangles(model: &Path) -> Vec<Aabb> {
    let loaded = ashray::scene::gltf::load(model, &Default::default())
        .unwrap_or_else(|e| panic!("{}: {e:#}", model.display()));
    let flat = FlatScene::from_scene(&loaded.scene).expect("the model flattens");
    flat.prims
        .iter()
        .filter(|p| p.kind == gt::PRIM_TRIANGLE)
        .map(|p| Aabb::from_points(&[p.p0.into(), p.p1.into(), p.p2.into()]))
        .collect()
}

/// Times the build over `boxes` and prints its row.
fn row(name: &str, boxes: &[Aabb]) {
    let _ = build(boxes, BuildOptions::default()); // warm-up
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..5 {
        let t = Instant::now();
        let bvh = build(boxes, BuildOptions::default());
        times.push(t.elapsed().as_secs_f64() * 1e3);
        last = Some(bvh);
    }
    times.sort_by(f64::total_cmp);
    let med = times[2];
    let bvh = last.unwrap();
    let s = bvh.stats;
    println!(
        "{:>11} {:>9} {:>10.2} {:>12.1} {:>8} {:>9.2} {:>6} {:>16x}",
        name,
        boxes.len(),
        med,
        med * 1e6 / boxes.len() as f64,
        s.nodes,
        s.sah_cost,
        s.depth,
        tree_hash(&bvh)
    );
}

fn main() {
    let models = ashray::sample_models::bench_models();
    println!(
        "{:>11} {:>9} {:>10} {:>12} {:>8} {:>9} {:>6} {:>16}",
        "input", "triangles", "median ms", "ns/triangle", "nodes", "SAH cost", "depth", "tree hash"
    );
    for n in [10_000u32, 100_000, 1_000_000] {
        row("random", &triangles(n));
    }
    for model in models {
        if !model.exists() {
            println!("{}", ashray::sample_models::missing(&model));
            continue;
        }
        let name = model.file_stem().unwrap().to_string_lossy().to_string();
        row(&name, &model_triangles(&model));
    }
}

/// FNV-1a over the nodes' bytes and the primitive order.
fn tree_hash(bvh: &ashray::bvh::Bvh) -> u64 {
    let bytes = bytemuck::cast_slice::<_, u8>(&bvh.nodes)
        .iter()
        .chain(bytemuck::cast_slice::<_, u8>(&bvh.order));
    bytes.fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}
