//! Binned SAH builder (Wald 2007, "On fast construction of SAH-based bounding volume
//! hierarchies"): at each node the primitives' centroids are dropped into `BINS` bins
//! per axis, and the split between bins with the lowest surface-area cost is taken.
use std::time::Instant;

use glam::Vec3;

use super::{Aabb, Bvh, BvhStats};
use crate::gpu_types::BvhNode;

/// Deepest level a leaf may sit at. The shader's traversal stack holds `MAX_DEPTH`
/// entries (`shaders/lib/bvh.glsl`); near-child-first traversal pushes at most one
/// entry per level, so a tree of this depth can never overflow it. Past this depth
/// the builder makes a leaf, however many primitives remain.
pub const MAX_DEPTH: u32 = 64;

const BINS: usize = 16;

#[derive(Clone, Copy, Debug)]
pub struct BuildOptions {
    /// Leaves hold at most this many primitives (unless the depth cap forces more).
    pub max_leaf_size: usize,
    /// SAH traversal cost relative to one primitive intersection.
    pub traversal_cost: f32,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            max_leaf_size: 4,
            traversal_cost: 1.0,
        }
    }
}

struct Builder<'a> {
    bounds: &'a [Aabb],
    centroids: Vec<Vec3>,
    order: Vec<u32>,
    nodes: Vec<BvhNode>,
    opts: BuildOptions,
}

/// Builds a BVH over primitive bounding boxes. An empty input gives an empty tree.
pub fn build(bounds: &[Aabb], opts: BuildOptions) -> Bvh {
    let start = Instant::now();
    let mut b = Builder {
        bounds,
        centroids: bounds.iter().map(|b| b.centroid()).collect(),
        order: (0..bounds.len() as u32).collect(),
        nodes: Vec::with_capacity(2 * bounds.len() / opts.max_leaf_size.max(1) + 1),
        opts,
    };
    if !bounds.is_empty() {
        b.build_node(0, bounds.len(), 0);
    }
    let (leaves, depth, sah_cost) = Bvh::compute_stats(&b.nodes);
    let stats = BvhStats {
        nodes: b.nodes.len() as u32,
        leaves,
        depth,
        sah_cost,
        build_ms: start.elapsed().as_secs_f64() * 1e3,
        primitives: bounds.len() as u32,
    };
    Bvh {
        nodes: b.nodes,
        order: b.order,
        stats,
    }
}

#[derive(Clone, Copy)]
struct Bin {
    bounds: Aabb,
    count: u32,
}

impl Builder<'_> {
    /// Builds the subtree over `order[first..first+count]`; returns its node index.
    fn build_node(&mut self, first: usize, count: usize, depth: u32) -> u32 {
        let index = self.nodes.len();
        let range = &self.order[first..first + count];
        let bounds = range
            .iter()
            .fold(Aabb::EMPTY, |a, &i| a.union(self.bounds[i as usize]));
        self.nodes.push(BvhNode {
            bmin: bounds.min.to_array(),
            bmax: bounds.max.to_array(),
            right_or_first: first as u32,
            count: count as u32,
        });
        if count <= 1 || depth + 1 >= MAX_DEPTH {
            return index as u32;
        }
        let mid = match self.find_split(first, count, &bounds) {
            Some(mid) => mid,
            // All centroids coincide: no bin split separates them. Split the list in
            // half so that leaves stay small.
            None if count > self.opts.max_leaf_size => first + count / 2,
            None => return index as u32,
        };
        let left_count = mid - first;
        let left = self.build_node(first, left_count, depth + 1);
        debug_assert_eq!(left as usize, index + 1, "depth-first: left child follows");
        let right = self.build_node(mid, count - left_count, depth + 1);
        self.nodes[index].right_or_first = right;
        self.nodes[index].count = 0;
        index as u32
    }

    /// Binned SAH: returns the partition point, or `None` to make a leaf (or when no
    /// split exists because all centroids coincide).
    fn find_split(&mut self, first: usize, count: usize, bounds: &Aabb) -> Option<usize> {
        let range = &self.order[first..first + count];
        let cbounds = range
            .iter()
            .fold(Aabb::EMPTY, |a, &i| a.grow(self.centroids[i as usize]));
        let extent = cbounds.max - cbounds.min;
        let mut best: Option<(f32, usize, usize)> = None; // (cost, axis, split bin)
        for axis in 0..3 {
            if extent[axis] <= 0.0 {
                continue;
            }
            let scale = BINS as f32 / extent[axis];
            let bin_of = |c: Vec3| (((c[axis] - cbounds.min[axis]) * scale) as usize).min(BINS - 1);
            let mut bins = [Bin {
                bounds: Aabb::EMPTY,
                count: 0,
            }; BINS];
            for &i in range {
                let b = &mut bins[bin_of(self.centroids[i as usize])];
                b.bounds = b.bounds.union(self.bounds[i as usize]);
                b.count += 1;
            }
            // Sweep from the right to get suffix areas/counts, then from the left.
            let mut right_area = [0.0f32; BINS];
            let mut right_count = [0u32; BINS];
            let mut acc = Aabb::EMPTY;
            let mut n = 0;
            for k in (1..BINS).rev() {
                acc = acc.union(bins[k].bounds);
                n += bins[k].count;
                right_area[k] = acc.area();
                right_count[k] = n;
            }
            let mut acc = Aabb::EMPTY;
            let mut n = 0;
            for k in 1..BINS {
                acc = acc.union(bins[k - 1].bounds);
                n += bins[k - 1].count;
                if n == 0 || right_count[k] == 0 {
                    continue;
                }
                let cost = acc.area() * n as f32 + right_area[k] * right_count[k] as f32;
                if best.is_none_or(|(c, _, _)| cost < c) {
                    best = Some((cost, axis, k));
                }
            }
        }
        let (cost, axis, split) = best?;
        // Compare with making this node a leaf (costs in units of one intersection,
        // both divided by this node's area).
        let area = bounds.area().max(f32::MIN_POSITIVE);
        let split_cost = self.opts.traversal_cost + cost / area;
        let leaf_cost = count as f32;
        if count <= self.opts.max_leaf_size && leaf_cost <= split_cost {
            return None;
        }
        let scale = BINS as f32 / extent[axis];
        let min = cbounds.min[axis];
        let centroids = &self.centroids;
        let slice = &mut self.order[first..first + count];
        let mut lo = 0;
        for k in 0..slice.len() {
            let c = centroids[slice[k] as usize][axis];
            if ((((c - min) * scale) as usize).min(BINS - 1)) < split {
                slice.swap(lo, k);
                lo += 1;
            }
        }
        Some(first + lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_boxes(n: usize, seed: u32) -> Vec<Aabb> {
        (0..n as u32)
            .map(|i| {
                let r = |d| crate::rng::random(seed, i, 0, d);
                let c = Vec3::new(r(0), r(1), r(2)) * 10.0;
                let e = Vec3::new(r(3), r(4), r(5)) * 0.2;
                Aabb {
                    min: c - e,
                    max: c + e,
                }
            })
            .collect()
    }

    fn check_invariants(bvh: &Bvh, bounds: &[Aabb]) {
        crate::bvh::tests_support::check_invariants(&bvh.nodes, &bvh.order, bounds);
    }

    #[test]
    fn invariants_hold_on_random_input() {
        for n in [1, 2, 3, 5, 17, 1000, 5000] {
            let boxes = random_boxes(n, n as u32);
            let bvh = build(&boxes, BuildOptions::default());
            check_invariants(&bvh, &boxes);
            assert_eq!(bvh.stats.nodes as usize, bvh.nodes.len());
            assert_eq!(bvh.stats.leaves as usize, bvh.nodes.len().div_ceil(2));
        }
    }

    #[test]
    fn leaves_are_small_and_sah_beats_a_single_leaf() {
        let boxes = random_boxes(4000, 3);
        let bvh = build(&boxes, BuildOptions::default());
        let max_leaf = bvh.nodes.iter().map(|n| n.count).max().unwrap();
        assert!(max_leaf <= 4, "largest leaf {max_leaf}");
        // A single leaf costs n = 4000; a decent tree over uniform boxes costs far less.
        assert!(
            bvh.stats.sah_cost < 100.0,
            "SAH cost {}",
            bvh.stats.sah_cost
        );
        assert!(bvh.stats.depth < 30);
    }

    #[test]
    fn coincident_centroids_still_give_small_leaves_and_bounded_depth() {
        let boxes = vec![
            Aabb {
                min: Vec3::ZERO,
                max: Vec3::ONE
            };
            1000
        ];
        let bvh = build(&boxes, BuildOptions::default());
        check_invariants(&bvh, &boxes);
        assert!(bvh.nodes.iter().all(|n| n.count <= 4));
    }

    #[test]
    fn depth_cap_holds_on_pathological_input() {
        // Exponentially spaced boxes make the SAH peel one primitive per level:
        // without the cap the tree would be ~n deep.
        let boxes: Vec<Aabb> = (0..200)
            .map(|i| {
                let x = 2f32.powi(i / 2) * if i % 2 == 0 { 1.0 } else { 1.5 };
                Aabb {
                    min: Vec3::new(x, 0.0, 0.0),
                    max: Vec3::new(x * 1.0001, 1.0, 1.0),
                }
            })
            .collect();
        let bvh = build(&boxes, BuildOptions::default());
        check_invariants(&bvh, &boxes);
        assert!(bvh.stats.depth < MAX_DEPTH);
    }

    #[test]
    fn empty_input_gives_empty_tree() {
        let bvh = build(&[], BuildOptions::default());
        assert!(bvh.nodes.is_empty());
        assert_eq!(bvh.stats.nodes, 0);
    }
}
