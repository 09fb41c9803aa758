//! Binned SAH builder (Wald 2007, "On fast construction of SAH-based bounding volume
//! hierarchies"): at each node the primitives' centroids are dropped into `BINS` bins
//! per axis, and the split between bins with the lowest surface-area cost is taken.
use std::time::Instant;

use glam::{Vec3, Vec3A, Vec4};

use super::{Aabb, Bvh, BvhStats};
use crate::gpu_types::BvhNode;

/// Cap on the tree's levels: leaves sit at depth ≤ `MAX_DEPTH − 1` = 63. The shader's
/// traversal stack holds `BVH_STACK_SIZE` = `MAX_DEPTH` entries (`shaders/lib/bvh.glsl`;
/// the one definition is the interface table's); near-child-first traversal pushes at
/// most one entry per level, so a tree of this depth can never overflow it. Past this
/// depth the builder makes a leaf, however many primitives remain.
pub const MAX_DEPTH: u32 = crate::interface::BVH_STACK_SIZE;

pub(super) const BINS: usize = 16;

/// Nodes of at most this many primitives find the same split by sorting them instead
/// of filling and sweeping bins: `sorted_sweep`. More than half the nodes are this
/// small (every leaf is: a leaf is made only after weighing the best split), and for
/// them the 3 × 2 × `BINS` steps of the bin sweep cost more than the sorting.
const SMALL_NODE: usize = 8;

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

/// A primitive as the builder sees it: its box, in 32 bytes. The builder partitions an
/// array of these in place (rather than an index list into the bounds), so every pass
/// over a node's primitives reads memory sequentially: on a million triangles that, and
/// building the two halves of the big nodes on different threads, is what makes the
/// build fast. Each level of the tree is a pass or two over all of them, so their size
/// is the build's memory traffic: the primitive's index rides in the fourth lane of the
/// box's corners, which SIMD registers have anyway, and the centroid is computed where
/// it is needed rather than stored (Embree packs its references the same way).
///
/// The index is stored as the bits of a float, tagged with [`INDEX_TAG`] so that the
/// float is a normal number (between 2 and 2⁶⁴): the lane takes part in the box
/// arithmetic (min, max, sums, differences) and is never read as a float, but a
/// subnormal there would make some processors take a slow path on every operation.
#[derive(Clone, Copy)]
pub(super) struct PrimRef {
    min: Vec4,
    max: Vec4,
}

/// Set in every stored index (see [`PrimRef`]): with it, and an index below
/// [`MAX_PRIMITIVES`], the float's exponent lies between 128 and 191.
const INDEX_TAG: u32 = 0x4000_0000;

/// The most primitives the builder indexes: an index below 2²⁹ leaves bit 29 clear, so
/// that with [`INDEX_TAG`] (bit 30) the float's exponent (bits 23–30) lies between 128
/// and 191, never the 255 of infinities and NaNs.
pub const MAX_PRIMITIVES: usize = 1 << 29;

impl PrimRef {
    pub(super) fn new(bounds: Box3A, index: u32) -> PrimRef {
        debug_assert!((index as usize) < MAX_PRIMITIVES);
        let w = f32::from_bits(index | INDEX_TAG);
        PrimRef {
            min: bounds.min.extend(w),
            max: bounds.max.extend(w),
        }
    }
    /// The box (its fourth lanes carry the tagged index, which box arithmetic ignores).
    #[inline(always)]
    pub(super) fn bounds(&self) -> Box3A {
        Box3A {
            min: Vec3A::from_vec4(self.min),
            max: Vec3A::from_vec4(self.max),
        }
    }
    /// The box's centre: the same arithmetic as [`Aabb::centroid`].
    #[inline(always)]
    pub(super) fn centroid(&self) -> Vec3A {
        (Vec3A::from_vec4(self.min) + Vec3A::from_vec4(self.max)) * 0.5
    }
    /// The primitive's index in the builder's input.
    pub(super) fn index(&self) -> u32 {
        self.min.w.to_bits() & !INDEX_TAG
    }
}

/// The builder's box: SIMD-aligned (`Vec3A`), so unions are single min/max instructions.
#[derive(Clone, Copy)]
pub(super) struct Box3A {
    pub(super) min: Vec3A,
    pub(super) max: Vec3A,
}

impl Box3A {
    pub(super) const EMPTY: Box3A = Box3A {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
    };
    pub(super) fn union(self, o: Box3A) -> Box3A {
        Box3A {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    pub(super) fn grow(self, p: Vec3A) -> Box3A {
        Box3A {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }
    /// Surface area of a box that is not empty, the same arithmetic as [`Aabb::area`]
    /// (which also answers for the empty box) without the round trip through `Aabb`.
    pub(super) fn area(self) -> f32 {
        let e = self.max - self.min;
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
    /// Empty on some axis (`min > max`), as [`Box3A::EMPTY`] is.
    pub(super) fn is_empty(self) -> bool {
        self.min.cmpgt(self.max).any()
    }
    /// The part of `self` inside `o` ([`Box3A::EMPTY`] when they do not overlap).
    pub(super) fn meet(self, o: Box3A) -> Box3A {
        let m = Box3A {
            min: self.min.max(o.min),
            max: self.max.min(o.max),
        };
        if m.is_empty() {
            Box3A::EMPTY
        } else {
            m
        }
    }
    pub(super) fn aabb(self) -> Aabb {
        Aabb {
            min: self.min.into(),
            max: self.max.into(),
        }
    }
}

/// Subtrees with more primitives than this are built in parallel (rayon) and spliced in,
/// when there is more than one thread to build on (on one, the separate vectors and the
/// splicing only cost: 19 % on 10 000 triangles). 4096 rather than 16 384: a build of
/// 10 000 triangles then runs on two threads, 1.7× faster, and the bunny's 5 % faster.
const PARALLEL_THRESHOLD: usize = 4 * 1024;

/// Builds a BVH over primitive bounding boxes. An empty input gives an empty tree.
/// The tree does not depend on the number of threads.
pub fn build(bounds: &[Aabb], opts: BuildOptions) -> Bvh {
    let start = Instant::now();
    let mut refs = prim_refs(bounds);
    let mut nodes = Vec::with_capacity(2 * bounds.len() / opts.max_leaf_size.max(1) + 1);
    if !bounds.is_empty() {
        build_node(&mut refs, 0, 0, &mut nodes, &opts, &mut empty_bins());
    }
    let order = refs.iter().map(|r| r.index()).collect();
    let (leaves, depth, sah_cost) = Bvh::compute_stats(&nodes);
    let stats = BvhStats {
        nodes: nodes.len() as u32,
        leaves,
        depth,
        sah_cost,
        build_ms: start.elapsed().as_secs_f64() * 1e3,
        primitives: bounds.len() as u32,
        references: bounds.len() as u32,
        ..Default::default()
    };
    Bvh {
        nodes,
        order,
        stats,
    }
}

/// The builder's view of the primitives, in input order.
pub(super) fn prim_refs(bounds: &[Aabb]) -> Vec<PrimRef> {
    // Scenes are held to this before they are built (`FlatScene::from_scene`).
    assert!(
        bounds.len() <= MAX_PRIMITIVES,
        "the BVH builder indexes at most {MAX_PRIMITIVES} primitives, not {}",
        bounds.len()
    );
    bounds
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let bounds = Box3A {
                min: b.min.into(),
                max: b.max.into(),
            };
            PrimRef::new(bounds, i as u32)
        })
        .collect()
}

#[derive(Clone, Copy)]
pub(super) struct Bin {
    bounds: Box3A,
    count: u32,
}

/// The bins of the three axes. One set serves every node a thread builds: `find_split`
/// leaves them empty again, emptying only the bins it filled, instead of a fresh set
/// (2.3 KB to fill) at each of the many small nodes near the leaves.
pub(super) type Bins = [[Bin; BINS]; 3];

pub(super) fn empty_bins() -> Bins {
    [[Bin {
        bounds: Box3A::EMPTY,
        count: 0,
    }; BINS]; 3]
}

/// A node's box and the box of its primitives' centroids, which its split is binned
/// over.
#[derive(Clone, Copy)]
pub(super) struct NodeBoxes {
    pub(super) bounds: Box3A,
    pub(super) centroids: Box3A,
}

impl NodeBoxes {
    const EMPTY: NodeBoxes = NodeBoxes {
        bounds: Box3A::EMPTY,
        centroids: Box3A::EMPTY,
    };
    /// One pass over the references.
    pub(super) fn of(refs: &[PrimRef]) -> NodeBoxes {
        let mut b = NodeBoxes::EMPTY;
        for r in refs {
            b.add(r, r.centroid());
        }
        b
    }
    /// Grows the boxes by `r`, whose centroid is `c`.
    #[inline(always)]
    fn add(&mut self, r: &PrimRef, c: Vec3A) {
        self.bounds = self.bounds.union(r.bounds());
        self.centroids = self.centroids.grow(c);
    }
}

/// Builds the subtree over `refs` (which start at position `first` of the final
/// primitive order), appending its nodes to `out` depth-first; returns its root index.
pub(super) fn build_node(
    refs: &mut [PrimRef],
    first: usize,
    depth: u32,
    out: &mut Vec<BvhNode>,
    opts: &BuildOptions,
    bins: &mut Bins,
) -> u32 {
    build_subtree(refs, first, depth, NodeBoxes::of(refs), out, opts, bins)
}

/// [`build_node`] for references whose boxes are known: a node's partition computes its
/// children's as it moves their references, which saves a pass over every node's
/// references (reading them is most of the build's time).
fn build_subtree(
    refs: &mut [PrimRef],
    first: usize,
    depth: u32,
    boxes: NodeBoxes,
    out: &mut Vec<BvhNode>,
    opts: &BuildOptions,
    bins: &mut Bins,
) -> u32 {
    let index = out.len();
    let count = refs.len();
    let (bounds, cbounds) = (boxes.bounds.aabb(), boxes.centroids.aabb());
    out.push(BvhNode {
        bmin: bounds.min.to_array(),
        bmax: bounds.max.to_array(),
        right_or_first: first as u32,
        count: count as u32,
    });
    if count <= 1 || depth + 1 >= MAX_DEPTH {
        return index as u32;
    }
    let (mid, left_boxes, right_boxes) = match find_split(refs, &bounds, &cbounds, opts, bins) {
        Some(split) => split,
        // All centroids coincide: no bin split separates them. Split the list in
        // half so that leaves stay small.
        None if count > opts.max_leaf_size => {
            let mid = count / 2;
            (
                mid,
                NodeBoxes::of(&refs[..mid]),
                NodeBoxes::of(&refs[mid..]),
            )
        }
        None => return index as u32,
    };
    let (left, right) = refs.split_at_mut(mid);
    let right_index = if count > PARALLEL_THRESHOLD && rayon::current_num_threads() > 1 {
        // The left half is built in place, on this thread; the right half, on another
        // if one is free, into a vector of its own, spliced in after the left half with
        // its (subtree-local) child indices shifted. Only the right halves are copied,
        // once per level of forking above them. The vector is reserved for 2n nodes,
        // more than a subtree of n primitives can have (2n − 1), so that it never grows
        // (pages reserved and never written cost nothing).
        let ((), r) = rayon::join(
            || {
                build_subtree(left, first, depth + 1, left_boxes, out, opts, bins);
            },
            || {
                let mut v = Vec::with_capacity(2 * right.len());
                let (first, bins) = (first + mid, &mut empty_bins());
                build_subtree(right, first, depth + 1, right_boxes, &mut v, opts, bins);
                v
            },
        );
        let r_base = out.len();
        splice(out, r);
        r_base as u32
    } else {
        let left_root = build_subtree(left, first, depth + 1, left_boxes, out, opts, bins);
        debug_assert_eq!(
            left_root as usize,
            index + 1,
            "depth-first: left child follows"
        );
        build_subtree(right, first + mid, depth + 1, right_boxes, out, opts, bins)
    };
    out[index].right_or_first = right_index;
    out[index].count = 0;
    index as u32
}

/// Appends a subtree built into its own vector (interior nodes' right-child indices are
/// relative to its start; leaves index primitives, which need no shift).
fn splice(out: &mut Vec<BvhNode>, sub: Vec<BvhNode>) {
    let base = out.len() as u32;
    out.extend(sub.into_iter().map(|mut n| {
        if n.count == 0 {
            n.right_or_first += base;
        }
        n
    }));
}

/// Binned SAH: returns the partition point and the two sides' boxes, or `None` to make a
/// leaf (or when no split exists because all centroids coincide). Partitions `refs` in
/// place. `bins` come in empty and are left empty.
fn find_split(
    refs: &mut [PrimRef],
    bounds: &Aabb,
    cbounds: &Aabb,
    opts: &BuildOptions,
    bins: &mut Bins,
) -> Option<(usize, NodeBoxes, NodeBoxes)> {
    if refs.len() == 2 {
        pair_split(refs, bounds, cbounds, opts)
    } else {
        swept_split(refs, bounds, cbounds, opts, bins)
    }
}

/// [`find_split`] by the sweep of [`object_split`], for any node.
fn swept_split(
    refs: &mut [PrimRef],
    bounds: &Aabb,
    cbounds: &Aabb,
    opts: &BuildOptions,
    bins: &mut Bins,
) -> Option<(usize, NodeBoxes, NodeBoxes)> {
    let count = refs.len();
    let split = object_split(refs, cbounds, bins)?;
    // Compare with making this node a leaf (costs in units of one intersection,
    // both divided by this node's area).
    let area = bounds.area().max(f32::MIN_POSITIVE);
    let split_cost = opts.traversal_cost + split.cost / area;
    let leaf_cost = count as f32;
    if count <= opts.max_leaf_size && leaf_cost <= split_cost {
        return None;
    }
    let (mut lo, mut left, mut right) = (0, NodeBoxes::EMPTY, NodeBoxes::EMPTY);
    for k in 0..count {
        let r = refs[k];
        let c = r.centroid();
        if split.left_of(c) {
            left.add(&r, c);
            refs.swap(lo, k);
            lo += 1;
        } else {
            right.add(&r, c);
        }
    }
    Some((lo, left, right))
}

/// [`find_split`] for a node of two primitives, in closed form. About a third of the
/// nodes the builder weighs hold two primitives, and for them the sweep has one answer:
/// on every axis where the two centroids differ they fall in different bins, and the one
/// candidate puts each primitive alone, at the cost `A₀ + A₁` whatever the axis, so the
/// first such axis wins (the sweep keeps the first of equal costs). The same split, the
/// same cost and the same leaf decision as [`object_split`]'s, without bins or sorting.
fn pair_split(
    refs: &mut [PrimRef],
    bounds: &Aabb,
    cbounds: &Aabb,
    opts: &BuildOptions,
) -> Option<(usize, NodeBoxes, NodeBoxes)> {
    let extent = cbounds.max - cbounds.min;
    let axis = (0..3).find(|&a| extent[a] > 0.0)?;
    let cost = refs[0].bounds().area() + refs[1].bounds().area();
    let area = bounds.area().max(f32::MIN_POSITIVE);
    if 2 <= opts.max_leaf_size && 2.0 <= opts.traversal_cost + cost / area {
        return None;
    }
    // The primitive in the lower bin goes left, as the partition puts it.
    if refs[1].centroid()[axis] < refs[0].centroid()[axis] {
        refs.swap(0, 1);
    }
    Some((1, NodeBoxes::of(&refs[..1]), NodeBoxes::of(&refs[1..])))
}

/// The binned SAH's best split of a node: its cost (the children's areas times their
/// counts, not yet divided by the node's area), and on which side a reference falls.
pub(super) struct ObjectSplit {
    pub(super) cost: f32,
    axis: usize,
    split: usize,
    origin: f32,
    scale: f32,
}

impl ObjectSplit {
    /// Whether `r` goes to the left child: its centroid's bin on the split's axis (the
    /// arithmetic of `bins_of` in [`object_split`], on that lane alone) lies below the
    /// split.
    pub(super) fn left(&self, r: &PrimRef) -> bool {
        self.left_of(r.centroid())
    }
    /// [`Self::left`] for a reference whose centroid is `c`.
    #[inline(always)]
    fn left_of(&self, c: Vec3A) -> bool {
        let bin = (((c[self.axis] - self.origin) * self.scale) as u32).min(BINS as u32 - 1);
        (bin as usize) < self.split
    }
}

/// The binned SAH's best split of the references of a node whose centroids span
/// `cbounds` (`None` when they all coincide). `bins` come in empty and are left empty.
pub(super) fn object_split(
    refs: &[PrimRef],
    cbounds: &Aabb,
    bins: &mut Bins,
) -> Option<ObjectSplit> {
    let count = refs.len();
    let extent = cbounds.max - cbounds.min;
    let scale = Vec3::new(
        if extent.x > 0.0 {
            BINS as f32 / extent.x
        } else {
            0.0
        },
        if extent.y > 0.0 {
            BINS as f32 / extent.y
        } else {
            0.0
        },
        if extent.z > 0.0 {
            BINS as f32 / extent.z
        } else {
            0.0
        },
    );
    // A centroid's bin on each of the three axes at once (subtract, scale, saturating
    // cast, clamp, lane by lane): used to fill the bins and, below, to partition.
    let (cmin, scale3) = (Vec3A::from(cbounds.min), Vec3A::from(scale));
    let last = glam::UVec3::splat(BINS as u32 - 1);
    let bins_of = |c: Vec3A| ((c - cmin) * scale3).as_uvec3().min(last);
    let best = if count <= SMALL_NODE {
        sorted_sweep(refs, bins_of, extent)
    } else {
        binned_sweep(refs, bins_of, extent, bins)
    };
    let (cost, axis, split) = best?;
    Some(ObjectSplit {
        cost,
        axis,
        split,
        origin: cmin[axis],
        scale: scale3[axis],
    })
}

/// The cheapest split of the bin sweep, as `(cost, axis, split bin)`: the primitives
/// are dropped into `bins` (which come in empty and are left empty), then each axis is
/// swept from both sides.
fn binned_sweep(
    refs: &[PrimRef],
    bins_of: impl Fn(Vec3A) -> glam::UVec3,
    extent: Vec3,
    bins: &mut Bins,
) -> Option<(f32, usize, usize)> {
    // One pass fills the bins of all three axes.
    for r in refs.iter() {
        let k = bins_of(r.centroid());
        for (axis, axis_bins) in bins.iter_mut().enumerate() {
            let b = &mut axis_bins[k[axis] as usize];
            b.bounds = b.bounds.union(r.bounds());
            b.count += 1;
        }
    }
    let mut best: Option<(f32, usize, usize)> = None; // (cost, axis, split bin)
    for (axis, bins) in bins.iter().enumerate() {
        if extent[axis] <= 0.0 {
            continue;
        }
        // Sweep from the right to get suffix areas/counts, then from the left. An empty
        // bin changes neither side: its suffix area is the one after it, and the split
        // after it costs exactly what the split before it costs, which the strict `<`
        // below never prefers. Both are skipped, which leaves the chosen split the
        // same and saves most of the sweep in the many small nodes near the leaves,
        // where most bins are empty.
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0u32; BINS];
        let mut acc = Box3A::EMPTY;
        let mut n = 0;
        let mut area = 0.0;
        for k in (1..BINS).rev() {
            if bins[k].count > 0 {
                acc = acc.union(bins[k].bounds);
                n += bins[k].count;
                area = acc.area();
            }
            right_area[k] = area;
            right_count[k] = n;
        }
        let mut acc = Box3A::EMPTY;
        let mut n = 0;
        for k in 1..BINS {
            if bins[k - 1].count == 0 {
                continue;
            }
            acc = acc.union(bins[k - 1].bounds);
            n += bins[k - 1].count;
            if right_count[k] == 0 {
                continue;
            }
            let cost = acc.area() * n as f32 + right_area[k] * right_count[k] as f32;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, k));
            }
        }
    }
    for b in bins.iter_mut().flatten().filter(|b| b.count > 0) {
        b.bounds = Box3A::EMPTY;
        b.count = 0;
    }
    best
}

/// The split [`binned_sweep`] would choose, for a node of at most [`SMALL_NODE`]
/// primitives, found without bins: on each axis the primitives are sorted by bin, and
/// the candidates are the places where the bin changes (the splits after a bin that is
/// not empty, with primitives on both sides, the only ones the bin sweep evaluates).
/// Each side's box is the union of the same primitives' boxes, in another order, which
/// min and max do not round: the same box, area and cost, evaluated in the same order
/// (axis, then split bin), so the same split wins.
fn sorted_sweep(
    refs: &[PrimRef],
    bins_of: impl Fn(Vec3A) -> glam::UVec3,
    extent: Vec3,
) -> Option<(f32, usize, usize)> {
    let count = refs.len();
    let mut bin = [glam::UVec3::ZERO; SMALL_NODE];
    for (b, r) in bin.iter_mut().zip(refs) {
        *b = bins_of(r.centroid());
    }
    let mut best: Option<(f32, usize, usize)> = None;
    for axis in 0..3 {
        if extent[axis] <= 0.0 {
            continue;
        }
        // The primitives in bin order (an insertion sort of a handful).
        let mut order = [0usize; SMALL_NODE];
        for i in 0..count {
            let mut j = i;
            while j > 0 && bin[order[j - 1]][axis] > bin[i][axis] {
                order[j] = order[j - 1];
                j -= 1;
            }
            order[j] = i;
        }
        // right[i]: the box of the primitives from the i-th on.
        let mut right = [Box3A::EMPTY; SMALL_NODE];
        let mut acc = Box3A::EMPTY;
        for i in (1..count).rev() {
            acc = acc.union(refs[order[i]].bounds());
            right[i] = acc;
        }
        let mut left = Box3A::EMPTY;
        for i in 1..count {
            left = left.union(refs[order[i - 1]].bounds());
            let (before, after) = (bin[order[i - 1]][axis], bin[order[i]][axis]);
            if before == after {
                continue;
            }
            let cost = left.area() * i as f32 + right[i].area() * (count - i) as f32;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, before as usize + 1));
            }
        }
    }
    best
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

    /// The split the textbook sweep finds: every bin of every axis, fresh bins, the
    /// area of each candidate computed through `Aabb`. `find_split` skips empty bins
    /// and reuses its bins; it must choose exactly this split, or trees would change.
    fn textbook_split(refs: &[PrimRef], cbounds: &Aabb) -> Option<(usize, usize)> {
        let extent = cbounds.max - cbounds.min;
        let mut best: Option<(f32, usize, usize)> = None;
        for axis in 0..3 {
            if extent[axis] <= 0.0 {
                continue;
            }
            let scale = BINS as f32 / extent[axis];
            let bin = |r: &PrimRef| {
                (((r.centroid()[axis] - cbounds.min[axis]) * scale) as u32).min(BINS as u32 - 1)
            };
            let side = |k: usize, left: bool| {
                let mut b = Box3A::EMPTY;
                let mut n = 0u32;
                for r in refs.iter().filter(|r| (bin(r) < k as u32) == left) {
                    b = b.union(r.bounds());
                    n += 1;
                }
                (b.aabb().area(), n)
            };
            for k in 1..BINS {
                let ((al, nl), (ar, nr)) = (side(k, true), side(k, false));
                if nl == 0 || nr == 0 {
                    continue;
                }
                let cost = al * nl as f32 + ar * nr as f32;
                if best.is_none_or(|(c, _, _)| cost < c) {
                    best = Some((cost, axis, k));
                }
            }
        }
        best.map(|(_, axis, k)| (axis, k))
    }

    #[test]
    fn the_sweep_chooses_the_textbook_split() {
        let mut bins = empty_bins();
        // Forced splits (no leaf): the chosen partition is compared at every size,
        // from nodes with mostly empty bins to nodes with every bin full.
        let opts = BuildOptions {
            max_leaf_size: 0,
            ..Default::default()
        };
        for (seed, n) in [2usize, 3, 5, 8, 9, 13, 17, 40, 200, 1000]
            .into_iter()
            .enumerate()
        {
            let mut refs = prim_refs(&random_boxes(n, 77 + seed as u32));
            let (bounds, cbounds) = refs.iter().fold((Box3A::EMPTY, Box3A::EMPTY), |(b, c), r| {
                (b.union(r.bounds()), c.grow(r.centroid()))
            });
            let (bounds, cbounds) = (bounds.aabb(), cbounds.aabb());
            let expected = textbook_split(&refs, &cbounds).expect("random centroids split");
            let split = find_split(&mut refs, &bounds, &cbounds, &opts, &mut bins);
            let mid = split.map(|(mid, _, _)| mid);
            let (axis, k) = expected;
            let scale = BINS as f32 / (cbounds.max[axis] - cbounds.min[axis]);
            let left = refs
                .iter()
                .filter(|r| {
                    let b = ((r.centroid()[axis] - cbounds.min[axis]) * scale) as u32;
                    (b.min(BINS as u32 - 1) as usize) < k
                })
                .count();
            assert_eq!(
                mid,
                Some(left),
                "{n} boxes: the textbook split is axis {axis}, bin {k}"
            );
            // The first `left` references are exactly those of the textbook's left side.
            assert!(refs[..left].iter().all(|r| {
                let b = ((r.centroid()[axis] - cbounds.min[axis]) * scale) as u32;
                (b.min(BINS as u32 - 1) as usize) < k
            }));
            // The sides' boxes are those of the references now on each side.
            let (mid, l, r) = split.unwrap();
            let same = |a: NodeBoxes, b: NodeBoxes| {
                let corners = |x: NodeBoxes| {
                    [x.bounds, x.centroids].map(|b| (Vec3::from(b.min), Vec3::from(b.max)))
                };
                corners(a) == corners(b)
            };
            assert!(same(l, NodeBoxes::of(&refs[..mid])), "{n} boxes: left");
            assert!(same(r, NodeBoxes::of(&refs[mid..])), "{n} boxes: right");
            // And the bins are left empty for the next node.
            assert!(bins.iter().flatten().all(|b| b.count == 0
                && b.bounds.min == Vec3A::INFINITY
                && b.bounds.max == Vec3A::NEG_INFINITY));
        }
    }

    /// Two-primitive nodes: the closed form decides as the sweep does (split or leaf,
    /// the same side for each primitive), on random pairs and on pairs whose centroids
    /// coincide on some or all axes, with the leaf rule on and off.
    #[test]
    fn the_pair_split_is_the_sweep() {
        let mut bins = empty_bins();
        let mut splits = 0;
        for i in 0..4000u32 {
            let mut boxes = random_boxes(2, 1000 + i);
            // Shift the second box so that centroids coincide on some axes: bit `a`
            // of `i % 8` set puts both centroids at the same place on axis `a`.
            let (c0, c1) = (boxes[0].centroid(), boxes[1].centroid());
            for a in 0..3 {
                if (i % 8) >> a & 1 == 1 {
                    boxes[1].min[a] += c0[a] - c1[a];
                    boxes[1].max[a] += c0[a] - c1[a];
                }
            }
            let opts = BuildOptions {
                max_leaf_size: if i % 3 == 0 { 1 } else { 4 },
                traversal_cost: [0.125, 1.0, 2.0][(i % 5 % 3) as usize],
            };
            let refs = prim_refs(&boxes);
            let node = NodeBoxes::of(&refs);
            let (bounds, cbounds) = (node.bounds.aabb(), node.centroids.aabb());
            let (mut a, mut b) = (refs.clone(), refs.clone());
            let pair = pair_split(&mut a, &bounds, &cbounds, &opts);
            let swept = swept_split(&mut b, &bounds, &cbounds, &opts, &mut bins);
            assert_eq!(pair.is_some(), swept.is_some(), "pair {i}");
            assert_eq!(pair.map(|s| s.0), swept.map(|s| s.0), "pair {i}");
            let order = |r: &[PrimRef]| r.iter().map(PrimRef::index).collect::<Vec<_>>();
            assert_eq!(order(&a), order(&b), "pair {i}");
            splits += pair.is_some() as u32;
        }
        // Both outcomes occur.
        assert!(splits > 500 && splits < 3500, "{splits} splits");
    }
}
