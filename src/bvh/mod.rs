//! Bounding volume hierarchy: a binned-SAH binary BVH, built on the host and flattened
//! depth-first into 32-byte [`BvhNode`]s with the primitives reordered to match.
//!
//! [`wide`] collapses that tree into 4-wide nodes, the layout both renderers traverse
//! by default.
//!
//! `build` works on bounding boxes only, so it serves triangles and spheres alike;
//! `scene::flatten` feeds it and applies the resulting permutation.
mod aabb;
mod build;
pub mod spatial;
#[cfg(test)]
pub(crate) mod tests_support;
pub mod wide;

pub use aabb::Aabb;
pub use build::{build, BuildOptions, MAX_DEPTH, MAX_PRIMITIVES};

use crate::gpu_types::BvhNode;

/// The built tree: flattened nodes plus the primitive order its leaves index into.
#[derive(Clone, Debug)]
pub struct Bvh {
    pub nodes: Vec<BvhNode>,
    /// `order[k]` is the input index of the primitive stored at position `k`.
    pub order: Vec<u32>,
    pub stats: BvhStats,
}

/// Quality and cost figures of a built BVH.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct BvhStats {
    pub nodes: u32,
    pub leaves: u32,
    /// Levels below the root of the deepest leaf (a single leaf has depth 0).
    pub depth: u32,
    /// SAH cost with traversal = intersection = 1, normalised by the root's area:
    /// `Σ_interior A(n)/A(root) + Σ_leaf A(l)/A(root)·count(l)`.
    pub sah_cost: f64,
    pub build_ms: f64,
    pub primitives: u32,
    /// Leaf entries: `primitives`, plus the second and later pieces of primitives cut by
    /// spatial splits ([`spatial`]).
    pub references: u32,
    /// Nodes of the wide (4-child) tree collapsed from this one; 0 when the binary
    /// layout is traversed.
    pub wide_nodes: u32,
    /// Time to collapse the binary tree into the wide one (not part of `build_ms`).
    pub collapse_ms: f64,
}

/// Which BVH layout the renderers traverse (`--bvh`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BvhLayout {
    /// Two children per node, 32-byte nodes: the simplest to follow.
    Binary,
    /// Four children per node, collapsed from the binary tree ([`wide`]): fewer node
    /// visits, and four box tests per fetch.
    #[default]
    Wide,
}

impl Bvh {
    /// Computes leaves, depth and SAH cost of the flattened tree in one pass over its
    /// nodes, in their depth-first order: a node's depth is known before the node is
    /// reached, since its parent comes earlier (a walk with a stack, as the traversal
    /// does, was 4 % of the bunny's build).
    pub fn compute_stats(nodes: &[BvhNode]) -> (u32, u32, f64) {
        if nodes.is_empty() {
            return (0, 0, 0.0);
        }
        let area = |n: &BvhNode| {
            Aabb {
                min: n.bmin.into(),
                max: n.bmax.into(),
            }
            .area() as f64
        };
        let root_area = area(&nodes[0]).max(f64::MIN_POSITIVE);
        let (mut leaves, mut max_depth, mut cost) = (0u32, 0u32, 0.0f64);
        let mut depth = vec![0u32; nodes.len()];
        for (i, n) in nodes.iter().enumerate() {
            let d = depth[i];
            max_depth = max_depth.max(d);
            if n.count > 0 {
                leaves += 1;
                cost += area(n) / root_area * n.count as f64;
            } else {
                cost += area(n) / root_area;
                depth[i + 1] = d + 1;
                depth[n.right_or_first as usize] = d + 1;
            }
        }
        (leaves, max_depth, cost)
    }
}
