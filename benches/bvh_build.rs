//! BVH build time on 10k, 100k and 1M random triangles: median of 5 builds after one
//! warm-up, with the time per triangle so near-linear scaling is visible.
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
        "{:>9} {:>10} {:>12} {:>8} {:>9} {:>6}",
        "triangles", "median ms", "ns/triangle", "nodes", "SAH cost", "depth"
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
        let s = last.unwrap().stats;
        println!(
            "{:>9} {:>10.2} {:>12.1} {:>8} {:>9.2} {:>6}",
            n,
            med,
            med * 1e6 / n as f64,
            s.nodes,
            s.sah_cost,
            s.depth
        );
    }
}
