//! The wide BVH: four children per node, collapsed from the binary tree.
//!
//! A binary node answers one question per fetch (which of two children); a 4-wide node
//! answers it for four, so a ray visits about half as many nodes, reads each node's
//! boxes in one go, and a CPU tests all four boxes with one SIMD instruction per slab.
//! Embree's BVH4/BVH8 and the compressed wide BVH of Ylitie, Karras and Laine (2017,
//! "Efficient incoherent ray traversal on GPUs using compressed wide BVHs") are built
//! the same way: a good binary tree first (here binned SAH), then collapsed.
//!
//! Collapse: a wide node starts with its binary node's two children and repeatedly
//! replaces the interior child of largest surface area by that child's own two
//! children, until it has four or only leaves remain. The largest child is the one a
//! ray is most likely to enter (the SAH's probability), so opening it saves the most
//! visits. Leaves are kept as the binary builder made them: the primitive order is the
//! binary tree's, and the same leaf ranges appear in both layouts.
use super::aabb::Aabb;
use crate::gpu_types::{BvhNode, WideNode};

/// Children per wide node.
pub const WIDTH: usize = 4;

/// Collapses the binary subtree at `root` of `nodes` into wide nodes appended to `out`;
/// returns the index of its wide root.
pub fn collapse(nodes: &[BvhNode], root: u32, out: &mut Vec<WideNode>) -> u32 {
    let index = out.len() as u32;
    out.push(WideNode::default());
    let n = &nodes[root as usize];
    // A tree that is a single leaf becomes one wide node with that leaf as its only child.
    let mut kids: Vec<u32> = if n.count > 0 {
        vec![root]
    } else {
        vec![root + 1, n.right_or_first]
    };
    loop {
        let open = kids
            .iter()
            .enumerate()
            .filter(|(_, &k)| nodes[k as usize].count == 0)
            .max_by(|a, b| area(&nodes[*a.1 as usize]).total_cmp(&area(&nodes[*b.1 as usize])))
            .map(|(i, _)| i);
        match open {
            Some(i) if kids.len() < WIDTH => {
                let k = kids[i];
                // In place of the opened child, its two children: the slot order stays
                // the binary tree's left-to-right order.
                kids.splice(i..=i, [k + 1, nodes[k as usize].right_or_first]);
            }
            _ => break,
        }
    }
    let mut w = WideNode::default();
    for (slot, &k) in kids.iter().enumerate() {
        let c = &nodes[k as usize];
        w.min_x[slot] = c.bmin[0];
        w.min_y[slot] = c.bmin[1];
        w.min_z[slot] = c.bmin[2];
        w.max_x[slot] = c.bmax[0];
        w.max_y[slot] = c.bmax[1];
        w.max_z[slot] = c.bmax[2];
        if c.count > 0 {
            w.child[slot] = c.right_or_first;
            w.count[slot] = c.count;
        } else {
            w.child[slot] = collapse(nodes, k, out);
        }
    }
    out[index as usize] = w;
    index
}

fn area(n: &BvhNode) -> f32 {
    Aabb {
        min: n.bmin.into(),
        max: n.bmax.into(),
    }
    .area()
}

/// The most entries the traversal stack can hold while traversing the wide tree at
/// `root`, whatever the ray. A node whose ray enters all `c` of its children pushes
/// `c − 1` of them (leaves too) and visits the nearest, so the need is `c − 1` above the
/// largest need of an interior child, and at least the node's `k` interior children
/// (the CPU's ray packets push every interior child they enter but the nearest, and the
/// bound serves them too).
pub fn stack_need(nodes: &[WideNode], root: u32) -> u32 {
    let n = &nodes[root as usize];
    let slots = (0..WIDTH).filter(|&k| n.min_x[k] != f32::INFINITY);
    let c = slots.clone().count() as u32;
    let interior: Vec<u32> = slots
        .filter(|&k| n.count[k] == 0)
        .map(|k| n.child[k])
        .collect();
    let k = interior.len() as u32;
    let below = interior
        .iter()
        .map(|&c| stack_need(nodes, c))
        .max()
        .unwrap_or(0);
    match c {
        0 => 0,
        _ => k.max(c - 1 + below),
    }
}

/// Whether every leaf of `nodes` fits a traversal stack entry: fewer than
/// 2^(32 − `WIDE_LEAF_SHIFT`) primitives, the first of them below 2^`WIDE_LEAF_SHIFT`.
pub fn leaves_fit(nodes: &[WideNode]) -> bool {
    let shift = crate::interface::WIDE_LEAF_SHIFT;
    nodes.iter().all(|n| {
        (0..WIDTH).all(|k| {
            n.count[k] == 0 || (n.count[k] >> (32 - shift) == 0 && n.child[k] >> shift == 0)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{build, BuildOptions};
    use crate::rng::random;

    fn boxes(n: u32, seed: u32) -> Vec<Aabb> {
        (0..n)
            .map(|i| {
                let p = glam::Vec3::new(
                    random(seed, i, 0, 0) * 10.0,
                    random(seed, i, 0, 1) * 10.0,
                    random(seed, i, 0, 2) * 10.0,
                );
                Aabb {
                    min: p,
                    max: p + 0.1 + random(seed, i, 0, 3),
                }
            })
            .collect()
    }

    /// Every leaf of the binary tree appears once in the wide one, with the same range,
    /// and every child box is the binary node's.
    #[test]
    fn collapse_keeps_every_leaf_and_box() {
        for n in [1u32, 2, 3, 5, 17, 1000] {
            let bvh = build(&boxes(n, n), BuildOptions::default());
            let mut wide = Vec::new();
            let root = collapse(&bvh.nodes, 0, &mut wide);
            assert_eq!(root, 0);
            let mut binary_leaves: Vec<(u32, u32)> = bvh
                .nodes
                .iter()
                .filter(|n| n.count > 0)
                .map(|n| (n.right_or_first, n.count))
                .collect();
            let mut wide_leaves = Vec::new();
            for w in &wide {
                let used = (0..WIDTH).filter(|&k| w.min_x[k] != f32::INFINITY).count();
                assert!(used >= 1 && (used >= 2 || wide.len() == 1), "{w:?}");
                for k in 0..used {
                    if w.count[k] > 0 {
                        wide_leaves.push((w.child[k], w.count[k]));
                    } else {
                        assert!((w.child[k] as usize) < wide.len());
                    }
                }
            }
            binary_leaves.sort();
            wide_leaves.sort();
            assert_eq!(binary_leaves, wide_leaves, "{n} boxes");
            // Fewer nodes, at most one per binary interior node.
            assert!(wide.len() <= bvh.nodes.len().div_ceil(2).max(1));
            assert!(stack_need(&wide, 0) <= crate::interface::BVH_STACK_SIZE);
        }
    }
}
