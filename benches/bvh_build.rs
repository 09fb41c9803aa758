//! BVH build time on 10k, 100k and 1M random triangles: median of 5 builds after one
//! warm-up, with the time per triangle so near-linear scaling is visible, and a hash
//! of the tree (its nodes and primitive order) so that a change meant to make the build
//! faster without changing its trees can be seen to keep them.
//! Run: `cargo bench --bench bvh_build`.
use std::time::Instant;

use ashray::bvh::{build, Aabb, BuildOptions};
use ashray::rng::random;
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

fn main() {
    println!(
        "{:>9} {:>10} {:>12} {:>8} {:>9} {:>6} {:>16}",
        "triangles", "median ms", "ns/triangle", "nodes", "SAH cost", "depth", "tree hash"
    );
    for n in [10_000u32, 100_000, 1_000_000] {
        let boxes = triangles(n);
        let _ = build(&boxes, BuildOptions::default()); // warm-up
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..5 {
            let t = Instant::now();
            let bvh = build(&boxes, BuildOptions::default());
            times.push(t.elapsed().as_secs_f64() * 1e3);
            last = Some(bvh);
        }
        times.sort_by(f64::total_cmp);
        let med = times[2];
        let bvh = last.unwrap();
        let s = bvh.stats;
        println!(
            "{:>9} {:>10.2} {:>12.1} {:>8} {:>9.2} {:>6} {:>16x}",
            n,
            med,
            med * 1e6 / n as f64,
            s.nodes,
            s.sah_cost,
            s.depth,
            tree_hash(&bvh)
        );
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
