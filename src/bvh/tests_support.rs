//! BVH invariant checks shared by the builder's and the traversal's tests.
use super::build::MAX_DEPTH;
use super::Aabb;
use crate::gpu_types::BvhNode;

fn node_box(n: &BvhNode) -> Aabb {
    Aabb {
        min: n.bmin.into(),
        max: n.bmax.into(),
    }
}

/// Walks the flattened tree: depth-first layout, every node reachable once, children
/// inside parents, depth below the cap. Returns how often each leaf slot is referenced.
pub fn check_flat_invariants(nodes: &[BvhNode], prims: usize) -> Vec<u32> {
    let mut seen = vec![0u32; prims];
    let mut node_seen = vec![false; nodes.len()];
    let mut stack = vec![(0usize, 0u32)];
    while let Some((i, depth)) = stack.pop() {
        assert!(!node_seen[i], "node {i} reached twice");
        node_seen[i] = true;
        let n = nodes[i];
        assert!(depth < MAX_DEPTH, "node {i} at depth {depth}");
        if n.count > 0 {
            for k in n.right_or_first..n.right_or_first + n.count {
                seen[k as usize] += 1;
            }
        } else {
            let (l, r) = (i + 1, n.right_or_first as usize);
            assert!(r > l && r < nodes.len(), "node {i}: children {l}, {r}");
            for c in [l, r] {
                assert!(
                    node_box(&n).contains(&node_box(&nodes[c])),
                    "child {c} outside parent {i}"
                );
                stack.push((c, depth + 1));
            }
        }
    }
    assert!(node_seen.iter().all(|&s| s), "unreachable nodes");
    assert!(
        seen.iter().all(|&s| s == 1),
        "a primitive slot is not in exactly one leaf"
    );
    seen
}

/// As above, plus: each primitive (through `order`) lies inside its leaf's box.
pub fn check_invariants(nodes: &[BvhNode], order: &[u32], bounds: &[Aabb]) {
    check_flat_invariants(nodes, bounds.len());
    let mut placed = vec![0u32; bounds.len()];
    for (i, n) in nodes.iter().enumerate().filter(|(_, n)| n.count > 0) {
        for k in n.right_or_first..n.right_or_first + n.count {
            let p = order[k as usize] as usize;
            placed[p] += 1;
            assert!(
                node_box(n).contains(&bounds[p]),
                "leaf {i} does not contain prim {p}"
            );
        }
    }
    assert!(placed.iter().all(|&c| c == 1), "order is not a permutation");
}
