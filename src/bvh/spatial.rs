//! Spatial splits (SBVH: Stich, Friedrich & Dietrich 2009, "Spatial splits in bounding
//! volume hierarchies"): near the top of the tree, a node may be split by a plane that
//! cuts primitives in two, each side keeping a reference bounded by its own part.
//!
//! The binned SAH splits a node's *primitives* into two groups, so a large triangle
//! (a floor, a wall) lands whole on one side and that side's box spans the whole of it,
//! overlapping everything near it. A spatial split cuts *space* instead: a triangle that
//! crosses the plane goes to both sides, bounded on each by the box of its part there.
//! Both kinds are priced by the same SAH, and the cheaper is taken.
//!
//! Spatial splits are weighed only where they can pay:
//! - in nodes of more than [`SPATIAL_MIN`] references (smaller ones are built by the
//!   object-split builder alone, `build::build_node`);
//! - where the best object split's two children overlap by more than [`ALPHA`] of the
//!   root's area (Stich et al.'s α), which in a mesh of small triangles they seldom do;
//! - while the budget of extra references lasts: the tree holds at most
//!   `(1 + budget) · n` references, whatever the input.
//!
//! A triangle's part on one side of a plane is bounded by clipping it ([`clip`]); any
//! other primitive (a sphere, an instance) is bounded by its box cut at the plane. A
//! leaf that ends up with two pieces of one primitive lists it once.
use std::time::Instant;

use glam::{Vec3, Vec3A};

use super::build::{self, empty_bins, Bins, Box3A, PrimRef, BINS};
use super::{Aabb, BuildOptions, Bvh, BvhStats, MAX_DEPTH};
use crate::gpu_types::BvhNode;

/// Nodes of at most this many references are left to the object-split builder.
const SPATIAL_MIN: usize = 64;

/// The extra references a scene's build may add, per primitive (the tree then holds at
/// most 1.3 n references). On the conference room the α test stops the splits at 6 %.
pub const BUDGET: f32 = 0.3;

/// Subtrees of more references than this are built on two threads (as in `build`).
const PARALLEL_THRESHOLD: usize = 16 * 1024;

/// Spatial splits are weighed where the best object split's children overlap by more
/// than this fraction of the root's surface area (Stich et al. use 10⁻⁵).
const ALPHA: f32 = 1e-5;

/// [`super::build`] with spatial splits: `triangle(i)` gives primitive `i`'s corners
/// (`None`: not a triangle, cut by its box). `budget`: extra references allowed, per
/// primitive. The leaves index primitives, as `build`'s do, and a primitive can sit in
/// several leaves.
pub fn build_spatial(
    bounds: &[Aabb],
    triangle: &(dyn Fn(usize) -> Option<[Vec3; 3]> + Sync),
    budget: f32,
    opts: BuildOptions,
) -> Bvh {
    let start = Instant::now();
    let refs = build::prim_refs(bounds);
    let root = bounds.iter().copied().fold(Aabb::EMPTY, Aabb::union);
    let mut b = Builder {
        triangle,
        opts,
        min_overlap: ALPHA * root.area(),
        budget: (budget.max(0.0) * bounds.len() as f32) as usize,
        bins: empty_bins(),
        nodes: Vec::with_capacity(2 * bounds.len() / opts.max_leaf_size.max(1) + 1),
        placed: Vec::with_capacity(bounds.len()),
    };
    if !bounds.is_empty() {
        b.node(refs, 0);
    }
    let mut bvh = Bvh {
        order: b.placed.iter().map(|r| r.index()).collect(),
        nodes: b.nodes,
        stats: BvhStats::default(),
    };
    list_once_per_leaf(&mut bvh);
    let (leaves, depth, sah_cost) = Bvh::compute_stats(&bvh.nodes);
    bvh.stats = BvhStats {
        nodes: bvh.nodes.len() as u32,
        leaves,
        depth,
        sah_cost,
        build_ms: start.elapsed().as_secs_f64() * 1e3,
        primitives: bounds.len() as u32,
        references: bvh.order.len() as u32,
        ..Default::default()
    };
    bvh
}

struct Builder<'a> {
    triangle: &'a (dyn Fn(usize) -> Option<[Vec3; 3]> + Sync),
    opts: BuildOptions,
    /// [`ALPHA`] times the root's area.
    min_overlap: f32,
    /// Extra references still allowed.
    budget: usize,
    bins: Bins,
    nodes: Vec<BvhNode>,
    /// The references in leaf order, as the leaves' ranges index them.
    placed: Vec<PrimRef>,
}

/// A spatial split: the plane `x[axis] = at`, and its SAH cost (as
/// [`build::ObjectSplit::cost`]) with the reference counts of both sides.
struct SpatialSplit {
    cost: f32,
    axis: usize,
    at: f32,
    left: usize,
    right: usize,
}

impl Builder<'_> {
    /// Builds the subtree over `refs`, appending its nodes depth-first and its references
    /// in leaf order.
    fn node(&mut self, mut refs: Vec<PrimRef>, depth: u32) {
        if refs.len() > SPATIAL_MIN && depth + 1 < MAX_DEPTH {
            if let Some((left, right, bounds)) = self.split(&refs) {
                let index = self.nodes.len();
                self.nodes.push(BvhNode {
                    bmin: bounds.min.to_array(),
                    bmax: bounds.max.to_array(),
                    right_or_first: 0,
                    count: 0,
                });
                drop(refs);
                if left.len() + right.len() > PARALLEL_THRESHOLD {
                    // Both sides on their own threads, each into its own builder, with
                    // the budget shared in proportion to their sizes (so that the tree
                    // does not depend on the number of threads), then spliced in.
                    let share = self.budget * left.len() / (left.len() + right.len());
                    let (mut l, mut r) = (self.fork(share), self.fork(self.budget - share));
                    rayon::join(|| l.node(left, depth + 1), || r.node(right, depth + 1));
                    self.budget = l.budget + r.budget;
                    self.splice(l);
                    self.nodes[index].right_or_first = self.nodes.len() as u32;
                    self.splice(r);
                } else {
                    self.node(left, depth + 1);
                    self.nodes[index].right_or_first = self.nodes.len() as u32;
                    self.node(right, depth + 1);
                }
                return;
            }
        }
        // The object-split builder, in place, on what is left.
        let first = self.placed.len();
        build::build_node(
            &mut refs,
            first,
            depth,
            &mut self.nodes,
            &self.opts,
            &mut self.bins,
        );
        self.placed.extend_from_slice(&refs);
    }

    /// An empty builder for a subtree, with `budget` extra references.
    fn fork(&self, budget: usize) -> Self {
        Builder {
            budget,
            bins: empty_bins(),
            nodes: Vec::new(),
            placed: Vec::new(),
            ..*self
        }
    }

    /// Appends a subtree built by a [`fork`](Self::fork): its node and reference indices
    /// were its own, and are shifted to where it lands.
    fn splice(&mut self, sub: Builder) {
        let (nodes, refs) = (self.nodes.len() as u32, self.placed.len() as u32);
        self.nodes.extend(sub.nodes.into_iter().map(|mut n| {
            n.right_or_first += if n.count == 0 { nodes } else { refs };
            n
        }));
        self.placed.extend(sub.placed);
    }

    /// The node's two sides, by a spatial split where one beats the best object split
    /// and by that object split otherwise, with the node's box. `None` leaves the node
    /// to the object-split builder: when the budget is spent (from then on no spatial
    /// split can be taken below it), or when no object split exists.
    fn split(&mut self, refs: &[PrimRef]) -> Option<(Vec<PrimRef>, Vec<PrimRef>, Aabb)> {
        if self.budget == 0 {
            return None;
        }
        let node = build::NodeBoxes::of(refs);
        let bounds = node.bounds;
        let object = build::object_split(refs, &node.centroids.aabb(), &mut self.bins)?;
        let (mut left, mut right) = (Vec::new(), Vec::new());
        let (mut l, mut r) = (Box3A::EMPTY, Box3A::EMPTY);
        for x in refs {
            if object.left(x) {
                l = l.union(x.bounds());
                left.push(*x);
            } else {
                r = r.union(x.bounds());
                right.push(*x);
            }
        }
        let spatial = (area(l.meet(r)) > self.min_overlap)
            .then(|| self.spatial_split(refs, &bounds))
            .flatten()
            .filter(|s| s.cost < object.cost && s.left + s.right - refs.len() <= self.budget);
        if let Some(s) = spatial {
            let (sl, sr) = self.cut(refs, &s);
            // The cut's duplicates are the estimate's up to rounding at the plane; the
            // budget is held to exactly.
            let extra = sl.len() + sr.len() - refs.len();
            if !sl.is_empty() && !sr.is_empty() && extra <= self.budget {
                self.budget -= extra;
                (left, right) = (sl, sr);
            }
        }
        (!left.is_empty() && !right.is_empty()).then(|| (left, right, bounds.aabb()))
    }

    /// The cheapest spatial split of a node with box `node`: on each axis, `BINS` slabs
    /// of equal width; each reference adds the box of its part in each slab it crosses,
    /// and counts as entering its first slab and leaving its last.
    fn spatial_split(&self, refs: &[PrimRef], node: &Box3A) -> Option<SpatialSplit> {
        let mut best: Option<SpatialSplit> = None;
        for axis in 0..3 {
            let (lo, extent) = (node.min[axis], node.max[axis] - node.min[axis]);
            // A flat node (or a NaN extent, which the comparison also refuses) has no
            // slabs on this axis.
            if extent.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                continue;
            }
            let edge = |k: usize| lo + extent * k as f32 / BINS as f32;
            let bin = |x: f32| (((x - lo) * (BINS as f32 / extent)) as usize).min(BINS - 1);
            let mut boxes = [Box3A::EMPTY; BINS];
            let (mut enter, mut leave) = ([0usize; BINS], [0usize; BINS]);
            for r in refs {
                let (b0, b1) = (bin(r.bounds().min[axis]), bin(r.bounds().max[axis]));
                enter[b0] += 1;
                leave[b1] += 1;
                let mut rest = r.bounds();
                // The primitive is fetched once for all the planes it crosses.
                let tri = if b0 < b1 {
                    (self.triangle)(r.index() as usize)
                } else {
                    None
                };
                for (k, slab) in boxes.iter_mut().enumerate().take(b1).skip(b0) {
                    let (below, above) = clip_prim(tri.as_ref(), r, axis, edge(k + 1));
                    *slab = slab.union(below.meet(rest));
                    rest = above.meet(rest);
                }
                boxes[b1] = boxes[b1].union(rest);
            }
            let mut right_box = [Box3A::EMPTY; BINS];
            let mut right_n = [0usize; BINS];
            let (mut acc, mut n) = (Box3A::EMPTY, 0);
            for k in (1..BINS).rev() {
                acc = acc.union(boxes[k]);
                n += leave[k];
                right_box[k] = acc;
                right_n[k] = n;
            }
            let (mut acc, mut n) = (Box3A::EMPTY, 0);
            for k in 1..BINS {
                acc = acc.union(boxes[k - 1]);
                n += enter[k - 1];
                let m = right_n[k];
                if n == 0 || m == 0 || n == refs.len() || m == refs.len() {
                    continue;
                }
                let cost = area(acc) * n as f32 + area(right_box[k]) * m as f32;
                if best.as_ref().is_none_or(|b| cost < b.cost) {
                    best = Some(SpatialSplit {
                        cost,
                        axis,
                        at: edge(k),
                        left: n,
                        right: m,
                    });
                }
            }
        }
        best
    }

    /// The two sides of a spatial split: a reference that crosses the plane goes to both,
    /// bounded on each by its part there.
    fn cut(&self, refs: &[PrimRef], s: &SpatialSplit) -> (Vec<PrimRef>, Vec<PrimRef>) {
        let (mut left, mut right) = (Vec::with_capacity(s.left), Vec::with_capacity(s.right));
        let piece = |r: &PrimRef, b: Box3A| PrimRef::new(b, r.index());
        for r in refs {
            if r.bounds().max[s.axis] <= s.at {
                left.push(*r);
            } else if r.bounds().min[s.axis] >= s.at {
                right.push(*r);
            } else {
                let (below, above) = self.clip(r, s.axis, s.at);
                let (below, above) = (below.meet(r.bounds()), above.meet(r.bounds()));
                match (below.is_empty(), above.is_empty()) {
                    (false, false) => {
                        left.push(piece(r, below));
                        right.push(piece(r, above));
                    }
                    (true, false) => right.push(piece(r, above)),
                    (false, true) => left.push(piece(r, below)),
                    // Clipping always leaves some part on a side the box crosses; should
                    // rounding ever say otherwise, the reference stays whole.
                    (true, true) => left.push(*r),
                }
            }
        }
        (left, right)
    }

    /// The boxes of reference `r`'s primitive below and above the plane `x[axis] = at`:
    /// a triangle's clipped parts, any other primitive's box cut at the plane.
    fn clip(&self, r: &PrimRef, axis: usize, at: f32) -> (Box3A, Box3A) {
        clip_prim((self.triangle)(r.index() as usize).as_ref(), r, axis, at)
    }
}

/// [`Builder::clip`] for a primitive already fetched: `tri`, its corners if a triangle.
fn clip_prim(tri: Option<&[Vec3; 3]>, r: &PrimRef, axis: usize, at: f32) -> (Box3A, Box3A) {
    match tri {
        Some(t) => clip(t, axis, at),
        None => {
            let (mut below, mut above) = (r.bounds(), r.bounds());
            below.max[axis] = below.max[axis].min(at);
            above.min[axis] = above.min[axis].max(at);
            (below, above)
        }
    }
}

/// The boxes of the parts of triangle `t` below and above the plane `x[axis] = at`
/// (empty where it has none).
///
/// A point where an edge crosses the plane is computed with rounding, and a box that
/// ended exactly on it could leave a sliver of the triangle (an ulp wide) outside both
/// parts, where a ray would then find no piece to enter. So the crossing points are
/// widened by 2⁻²⁰ of their magnitude (the interpolation's own error is under 2⁻²²):
/// the two boxes together always cover the triangle.
fn clip(t: &[Vec3; 3], axis: usize, at: f32) -> (Box3A, Box3A) {
    let (mut below, mut above) = (Box3A::EMPTY, Box3A::EMPTY);
    for k in 0..3 {
        let (p, q) = (Vec3A::from(t[k]), Vec3A::from(t[(k + 1) % 3]));
        if p[axis] <= at {
            below = below.grow(p);
        }
        if p[axis] >= at {
            above = above.grow(p);
        }
        if (p[axis] < at && q[axis] > at) || (p[axis] > at && q[axis] < at) {
            let s = (at - p[axis]) / (q[axis] - p[axis]);
            let x = p + (q - p) * s;
            let pad = x.abs() * 2f32.powi(-20) + Vec3A::splat(f32::MIN_POSITIVE);
            for mut c in [x - pad, x + pad] {
                c[axis] = at;
                below = below.grow(c);
                above = above.grow(c);
            }
        }
    }
    (below, above)
}

/// Surface area, 0 for the empty box (as [`Aabb::area`]).
fn area(b: Box3A) -> f32 {
    if b.is_empty() {
        0.0
    } else {
        b.area()
    }
}

/// Drops a primitive's second entry within one leaf (two of its pieces landing
/// together) and packs the leaves' ranges again, in node order, which is the order of
/// their ranges (the tree is depth-first, left before right).
fn list_once_per_leaf(bvh: &mut Bvh) {
    let mut order = Vec::with_capacity(bvh.order.len());
    for n in bvh.nodes.iter_mut().filter(|n| n.count > 0) {
        let (first, count) = (n.right_or_first as usize, n.count as usize);
        let start = order.len();
        for &p in &bvh.order[first..first + count] {
            if !order[start..].contains(&p) {
                order.push(p);
            }
        }
        n.right_or_first = start as u32;
        n.count = (order.len() - start) as u32;
    }
    bvh.order = order;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::build;

    /// Small triangles in a grid, and a few long slivers lying across it.
    fn scene() -> Vec<[Vec3; 3]> {
        let mut tris = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let o = Vec3::new(i as f32, j as f32, (i * j % 7) as f32 * 0.1);
                tris.push([o, o + Vec3::X * 0.5, o + Vec3::Y * 0.5]);
            }
        }
        for k in 0..5 {
            let z = 0.3 + k as f32 * 0.05;
            tris.push([
                Vec3::new(0.0, k as f32, z),
                Vec3::new(40.0, 40.0 - k as f32, z),
                Vec3::new(0.2, k as f32 + 0.3, z + 0.1),
            ]);
        }
        tris
    }

    /// The scene's triangles, its tree built with spatial splits (this `budget`) and
    /// without.
    fn trees(budget: f32) -> (Vec<[Vec3; 3]>, Bvh, Bvh) {
        let tris = scene();
        let bounds: Vec<Aabb> = tris.iter().map(|t| Aabb::from_points(t)).collect();
        let opts = BuildOptions::default();
        let bvh = build_spatial(&bounds, &|i| Some(tris[i]), budget, opts);
        (tris, bvh, build(&bounds, opts))
    }

    #[test]
    fn spatial_splits_lower_the_cost_and_every_point_of_a_triangle_is_in_one_of_its_leaves() {
        let (tris, bvh, plain) = trees(0.3);
        assert!(
            bvh.stats.sah_cost < 0.8 * plain.stats.sah_cost,
            "SAH {} with spatial splits against {}",
            bvh.stats.sah_cost,
            plain.stats.sah_cost
        );
        let n = tris.len();
        assert!(bvh.order.len() > n, "nothing was split");
        assert!(bvh.order.len() <= n + (0.3 * n as f32) as usize);
        crate::bvh::tests_support::check_flat_invariants(&bvh.nodes, bvh.order.len());
        // Each triangle's leaves: none lists it twice, and together they hold every
        // point of it (sampled over the triangle, edges and corners included).
        let mut leaves: Vec<Vec<Aabb>> = vec![Vec::new(); n];
        for node in bvh.nodes.iter().filter(|x| x.count > 0) {
            let range = node.right_or_first as usize..(node.right_or_first + node.count) as usize;
            let listed = &bvh.order[range];
            for (k, p) in listed.iter().enumerate() {
                assert!(!listed[..k].contains(p), "triangle {p} twice in one leaf");
                leaves[*p as usize].push(Aabb {
                    min: node.bmin.into(),
                    max: node.bmax.into(),
                });
            }
        }
        for (i, t) in tris.iter().enumerate() {
            for a in 0..=32 {
                for b in 0..=(32 - a) {
                    let (u, v) = (a as f32 / 32.0, b as f32 / 32.0);
                    let x = t[0] + (t[1] - t[0]) * u + (t[2] - t[0]) * v;
                    // The sample point is itself rounded (an ulp or two).
                    let slack = x.abs() * 1e-6 + Vec3::splat(1e-6);
                    let inside =
                        |b: &Aabb| (x + slack).cmpge(b.min).all() && (x - slack).cmple(b.max).all();
                    assert!(leaves[i].iter().any(inside), "triangle {i}: {x} in no leaf");
                }
            }
        }
    }

    #[test]
    fn without_budget_the_tree_is_the_object_split_one() {
        let (_, bvh, plain) = trees(0.0);
        assert_eq!(bvh.order, plain.order);
        assert_eq!(
            bytemuck::cast_slice::<_, u8>(&bvh.nodes),
            bytemuck::cast_slice::<_, u8>(&plain.nodes)
        );
    }

    #[test]
    fn clipped_parts_stay_within_the_triangle_and_meet_at_the_plane() {
        let t = [
            Vec3::ZERO,
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 1.0),
        ];
        let (below, above) = clip(&t, 0, 1.0);
        assert_eq!(below.max.x, 1.0);
        assert_eq!(above.min.x, 1.0);
        // Above x = 1 the triangle reaches y = 1.5 and z = 0.75 (at x = 1 on its edge
        // from (4,0,0) to (0,2,1)), not its full 2 and 1.
        assert!((above.max.y - 1.5).abs() < 1e-5 && (above.max.z - 0.75).abs() < 1e-5);
        // Below it, the whole height (the crossing point's padding reaches past y = 0).
        assert!(below.max.y == 2.0 && below.min.y <= 0.0 && below.min.y > -1e-6);
        let (none, all) = clip(&t, 0, -1.0);
        assert!(none.is_empty() && all.min.x == 0.0 && all.max.x == 4.0);
    }
}
