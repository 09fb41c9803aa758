//! BVH traversal, the same algorithm as `shaders/lib/bvh.glsl`.
use super::float::{v3, INF, M4, R, ROBUST_EXIT, V3, V4};
use super::intersect;
use super::packet;
use crate::gpu_types::{self as gt, PushConstants};
use crate::scene::flatten::FlatScene;

pub use crate::interface::{HIT_PLANE, NO_HIT, NO_INSTANCE};
const BVH_STACK_SIZE: usize = crate::interface::BVH_STACK_SIZE as usize;
use crate::interface::WIDE_LEAF_SHIFT;

#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: R,
    pub index: u32,
    pub kind: u32,
    pub u: R,
    pub v: R,
    /// Instance of the hit triangle, or [`NO_INSTANCE`].
    pub instance: u32,
}

#[inline]
pub(super) fn intersect_prim(
    scene: &FlatScene,
    i: u32,
    o: V3,
    d: V3,
    shear: &intersect::RayShear,
    any_hit: bool,
    hit: &mut Hit,
) {
    let p = &scene.prims[i as usize];
    if p.kind == gt::PRIM_INSTANCE {
        // The bottom level: the ray in the instance's object space (M⁻¹ on the origin
        // as a point and on the direction as a vector, not renormalised: t is shared).
        let ins = &scene.instances[p.material as usize];
        let row = |k: usize| {
            let r = ins.world_to_object[k];
            (v3([r[0], r[1], r[2]]), r[3] as R)
        };
        let (r0, r1, r2) = (row(0), row(1), row(2));
        let oo = V3::new(r0.0.dot(o) + r0.1, r1.0.dot(o) + r1.1, r2.0.dot(o) + r2.1);
        let od = V3::new(r0.0.dot(d), r1.0.dot(d), r2.0.dot(d));
        // Hits closer than the transformed origin's rounding are rejected (bvh.glsl).
        let ao = o.abs();
        let oerr = intersect::GAMMA_3
            * V3::new(
                r0.0.abs().dot(ao) + r0.1.abs(),
                r1.0.abs().dot(ao) + r1.1.abs(),
                r2.0.abs().dot(ao) + r2.1.abs(),
            );
        let tmin = od.abs().dot(oerr) / od.dot(od);
        let roots = (ins.blas_root, ins.wide_root);
        traverse_tree(scene, roots, oo, od, any_hit, (p.material, tmin), hit);
        return;
    }
    if p.kind == gt::PRIM_TRIANGLE {
        if let Some((t, u, v)) =
            intersect::triangle_sheared(o, shear, v3(p.p0), v3(p.p1), v3(p.p2), hit.t)
                .filter(|h| surface_stays(scene, i, p, d, h, any_hit))
        {
            *hit = triangle_hit(i, (t, u, v), NO_INSTANCE);
        }
    } else if let Some(h) = sphere_hit(p, i, o, d, hit.t) {
        *hit = h;
    }
}

/// A hit at `t` on triangle `i` (barycentric `u`, `v`) of `instance` (or [`NO_INSTANCE`]).
#[inline(always)]
pub(super) fn triangle_hit(i: u32, (t, u, v): (R, R, R), instance: u32) -> Hit {
    Hit {
        t,
        index: i,
        kind: gt::PRIM_TRIANGLE,
        u,
        v,
        instance,
    }
}

/// The hit of ray `(o, d)` on sphere `p` (primitive `i`) before `tmax`.
#[inline(always)]
pub(super) fn sphere_hit(p: &gt::Prim, i: u32, o: V3, d: V3, tmax: R) -> Option<Hit> {
    intersect::sphere(o, d, v3(p.p0), p.p1[0] as R, tmax).map(|t| Hit {
        t,
        index: i,
        kind: gt::PRIM_SPHERE,
        u: 0.0,
        v: 0.0,
        instance: NO_INSTANCE,
    })
}

/// A triangle hit is no hit where the surface is not there for this ray: the back of a
/// single-sided material (for shadow rays, `any_hit`, as the light sees it) or an alpha
/// cut-out (`surface_stays` in bvh.glsl gives the reasons).
#[inline]
pub(super) fn surface_stays(
    scene: &FlatScene,
    prim: u32,
    p: &gt::Prim,
    d: V3,
    h: &(R, R, R),
    any_hit: bool,
) -> bool {
    let f = &scene.features;
    if f.back_face_culling && scene.materials[p.material as usize].single_sided != 0 {
        let (p0, p1, p2) = (v3(p.p0), v3(p.p1), v3(p.p2));
        let facing = (p1 - p0).cross(p2 - p0).dot(d);
        let culled = if any_hit { facing < 0.0 } else { facing > 0.0 };
        if culled {
            return false;
        }
    }
    !f.alpha_mask || super::maps::alpha_passes(scene, prim, p.material, h.1, h.2)
}

/// The planes' closest hit into `hit`; true when `any_hit` is satisfied.
pub(super) fn intersect_planes(
    scene: &FlatScene,
    pc: &PushConstants,
    o: V3,
    d: V3,
    any_hit: bool,
    hit: &mut Hit,
) -> bool {
    for (i, pl) in scene.planes.iter().enumerate().take(pc.num_planes as usize) {
        if let Some(t) = intersect::plane(o, d, v3(pl.normal), pl.offset as R, hit.t) {
            *hit = Hit {
                t,
                index: i as u32,
                kind: HIT_PLANE,
                u: 0.0,
                v: 0.0,
                instance: NO_INSTANCE,
            };
            if any_hit {
                return true;
            }
        }
    }
    false
}

/// What a ray that hits nothing before `tmax` finds.
pub(super) fn no_hit(tmax: R) -> Hit {
    Hit {
        t: tmax,
        index: NO_HIT,
        kind: 0,
        u: 0.0,
        v: 0.0,
        instance: NO_INSTANCE,
    }
}

/// Closest hit for `0 < t < tmax`; with `any_hit`, the first hit found.
pub fn trace_ray(
    scene: &FlatScene,
    pc: &PushConstants,
    o: V3,
    d: V3,
    tmax: R,
    any_hit: bool,
) -> Hit {
    let mut hit = no_hit(tmax);
    // A ray with an infinite or NaN component hits nothing (`trace_from` in bvh.glsl).
    if !(o.is_finite() && d.is_finite()) {
        return hit;
    }
    // Infinite planes have no bounds: tested outside the BVH.
    if intersect_planes(scene, pc, o, d, any_hit, &mut hit) || pc.num_prims == 0 {
        return hit;
    }
    traverse_tree(scene, (0, 0), o, d, any_hit, (NO_INSTANCE, 0.0), &mut hit);
    hit
}

/// A ray for [`trace_rays`]: the arguments of [`trace_ray`].
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: V3,
    pub dir: V3,
    pub tmax: R,
    pub any_hit: bool,
}

/// What [`trace_rays`] can trace: a [`Ray`], or a ray of a ray set in
/// `shaders/rays.comp`'s form. Each is read where it lies: copying a ray set into a
/// [`Ray`] array first would cost a store-forwarding stall per ray (the copy's narrow
/// stores read back by wider loads, which wait for them; docs/throughput.md).
pub trait AsRay {
    fn ray(&self) -> Ray;
}

impl AsRay for Ray {
    #[inline(always)]
    fn ray(&self) -> Ray {
        *self
    }
}

impl AsRay for gt::QueryRay {
    #[inline(always)]
    fn ray(&self) -> Ray {
        Ray {
            origin: v3(self.origin),
            dir: v3(self.dir),
            tmax: self.tmax as R,
            any_hit: self.flags & gt::QUERY_ANY_HIT != 0,
        }
    }
}

/// Traces a stream of rays, calling `found(i, hit)` for ray `i` in order, with the hit
/// [`trace_ray`] finds for it: bit for bit, but where a packet (below) meets two
/// primitives at exactly the same distance and keeps the other one, and for a shadow ray
/// (`any_hit`), where a packet may report another of the primitives that block it.
///
/// The rays are taken eight at a time. Each four are first tested against the box of
/// the whole tree, one ray to a SIMD lane ([`SceneBox::entered_by`]). A ray that misses
/// it can hit nothing in the tree and is answered there (a ray that misses the box is
/// still tested against the planes, which lie outside the tree). On its own, a ray that
/// misses the whole scene still pays for setting up its traversal and for the root
/// node's test, one dependent step after another (about 21 ns on the bunny's view, where
/// two camera rays in three miss the model's box); a quad tests its four side by side,
/// without a branch per ray. Neighbouring camera rays tend to miss together, which is
/// what the packets of Embree's kernels also exploit (docs/throughput.md, "Camera rays
/// that miss the scene").
///
/// Eight rays of one kind (all closest-hit or all shadow rays), of which at least
/// [`MIN_PACKET`] enter the box, are then traced together through the wide tree, sharing
/// each node's visit (`packet.rs`). Each ray tests the primitives it tests alone,
/// perhaps in another order; a shadow ray is blocked or not as alone. The others are
/// traced one by one.
pub fn trace_rays<T: AsRay>(
    scene: &FlatScene,
    pc: &PushConstants,
    rays: &[T],
    mut found: impl FnMut(usize, Hit),
) {
    let bounds = (pc.num_prims > 0).then(|| SceneBox::of(scene));
    // Packets traverse the wide tree only.
    let packets = pc.num_prims > 0 && !scene.wide_nodes.is_empty();
    // Rays that all enter the box (shadow rays leaving a surface, say) make the test a
    // loss: after a quad with no ray answered by it, the next quads skip it, twice as
    // many each time, up to `MAX_SKIP`. The hits are the same either way.
    const MAX_SKIP: u32 = 16;
    let (mut skip, mut backoff) = (0, 0);
    // A quad's rays that may enter the tree (bit `k` for ray `k`): all of them where the
    // test is skipped.
    let mut box_test = |quad: &[T]| match &bounds {
        Some(b) if skip == 0 => {
            let enters = b.entered_by(quad);
            if enters & 0xf == 0xf {
                backoff = (2 * backoff).clamp(1, MAX_SKIP);
                skip = backoff;
            } else {
                backoff = 0;
            }
            enters
        }
        _ => {
            skip = skip.saturating_sub(1);
            u32::MAX
        }
    };
    for (p, eight) in rays.chunks(packet::WIDTH).enumerate() {
        let first = packet::WIDTH * p;
        if let (true, Ok(eight)) = (packets, <&[T; packet::WIDTH]>::try_from(eight)) {
            let rs = eight.each_ref().map(T::ray);
            if packet::packable(&rs) {
                // A ray that misses the box but takes part (its test skipped) enters no
                // node, and keeps the planes' hit, as in `trace_ray`.
                let enters = box_test(&eight[..4]) & 0xf | (box_test(&eight[4..]) & 0xf) << 4;
                // The planes first, as `trace_ray` tests them (skipped where there are
                // none: a call per ray that does nothing, whose hit the caller then read
                // back with wider loads than its stores, a store-forwarding stall each).
                let mut hits = rs.map(|r| no_hit(r.tmax));
                if pc.num_planes > 0 {
                    for (hit, r) in hits.iter_mut().zip(&rs) {
                        intersect_planes(scene, pc, r.origin, r.dir, r.any_hit, hit);
                    }
                }
                if enters.count_ones() >= MIN_PACKET {
                    packet::trace(scene, &rs, enters, &mut hits);
                } else {
                    for (k, r) in rs.iter().enumerate().filter(|(k, _)| enters >> k & 1 == 1) {
                        hits[k] = trace_ray(scene, pc, r.origin, r.dir, r.tmax, r.any_hit);
                    }
                }
                for (k, hit) in hits.into_iter().enumerate() {
                    found(first + k, hit);
                }
                continue;
            }
        }
        for (q, quad) in eight.chunks(4).enumerate() {
            let enters = box_test(quad);
            for (k, r) in quad.iter().enumerate() {
                let r = r.ray();
                let hit = if enters >> k & 1 == 1 {
                    trace_ray(scene, pc, r.origin, r.dir, r.tmax, r.any_hit)
                } else {
                    // The planes are outside the tree, and `trace_ray` tests them first; the
                    // tree then finds nothing, since a ray that misses its box before `tmax`
                    // misses it before any nearer plane hit too.
                    let mut hit = no_hit(r.tmax);
                    intersect_planes(scene, pc, r.origin, r.dir, r.any_hit, &mut hit);
                    hit
                };
                found(first + 4 * q + k, hit);
            }
        }
    }
}

/// The fewest rays of eight that must enter the scene's box for [`trace_rays`] to trace
/// the eight as a packet: a packet's node visit tests four boxes against eight rays,
/// about four lone rays' arithmetic (docs/throughput.md, "Ray packets on the CPU").
pub const MIN_PACKET: u32 = 2;

/// The box of the top-level tree: its binary root's. It holds every child box of the
/// wide root too: the wide tree is collapsed from the binary one, which every layout
/// keeps, and each node's box lies inside its parent's (`check_flat_invariants`).
struct SceneBox {
    lo: [R; 3],
    hi: [R; 3],
}

impl SceneBox {
    fn of(scene: &FlatScene) -> SceneBox {
        let root = &scene.nodes[0];
        SceneBox {
            lo: root.bmin.map(|x| x as R),
            hi: root.bmax.map(|x| x as R),
        }
    }

    /// Bit `k` set unless ray `k` of `quad` (at most four) surely enters none of the
    /// root's child boxes before its `tmax`: it misses the box that holds them, tested
    /// with the slab arithmetic of [`intersect::aabb4`]. That test is monotone in the
    /// box. Rounded subtraction and multiplication are monotone in each operand, so on
    /// each axis the two plane distances of a larger bound come out no nearer (for
    /// `1/d > 0`) or no farther (for `1/d < 0`), and either way the slab's interval of
    /// the outer box contains the interval of every box inside it; the entry (a maximum
    /// of the intervals' starts) is then no later and the exit (a minimum of their ends,
    /// scaled and clamped by monotone steps) no earlier. So where the outer box's entry
    /// comes after its exit, every child's does too, as the traversal computes them.
    /// Rays this does not cover are left to the traversal (bit set): a ray parallel to
    /// an axis (`aabb4`'s other branch), and a ray with a NaN or infinite component,
    /// where the argument fails.
    fn entered_by<T: AsRay>(&self, quad: &[T]) -> u32 {
        // The quad's rays as the columns of two matrices, transposed so that each row
        // holds one coordinate of the four rays: `(origin, tmax)` and `dir`. A missing
        // ray is an ordinary one with a `tmax` of −1, below every entry distance (≥ 0).
        let row = |k: usize, dir: bool| match quad.get(k).map(T::ray) {
            Some(r) if dir => r.dir.extend(0.0),
            Some(r) => r.origin.extend(r.tmax),
            None if dir => V4::ONE,
            None => V4::new(0.0, 0.0, 0.0, -1.0),
        };
        let lanes = |dir| M4::from_cols(row(0, dir), row(1, dir), row(2, dir), row(3, dir));
        let (o, d) = (lanes(false).transpose(), lanes(true).transpose());
        let (o, tmax) = ([o.x_axis, o.y_axis, o.z_axis], o.w_axis);
        let d = [d.x_axis, d.y_axis, d.z_axis];
        let tiny = V4::splat(intersect::TINY);
        let finite = |v: V4| v.abs().cmplt(V4::splat(R::INFINITY));
        let mut covered = tmax.cmpeq(tmax);
        for a in 0..3 {
            covered &= finite(o[a]) & finite(d[a]) & d[a].abs().cmpge(tiny);
        }
        if !covered.any() {
            return u32::MAX;
        }
        // `min` and `max` as `aabb4` writes them (compare and select: `minps`/`maxps`).
        let min = |a: V4, b: V4| V4::select(a.cmplt(b), a, b);
        let max = |a: V4, b: V4| V4::select(a.cmpgt(b), a, b);
        let slab = |a: usize| {
            // `intersect::safe_inverse` where no axis is parallel: 1/d.
            let inv = V4::ONE / d[a];
            let t1 = (V4::splat(self.lo[a]) - o[a]) * inv;
            let t2 = (V4::splat(self.hi[a]) - o[a]) * inv;
            (min(t1, t2), max(t1, t2))
        };
        let ((nx, fx), (ny, fy), (nz, fz)) = (slab(0), slab(1), slab(2));
        let near = max(max(nx, ny), max(nz, V4::ZERO));
        let far = min(min(min(fx, fy), fz) * ROBUST_EXIT, tmax);
        let missed = covered & !near.cmple(far);
        !missed.bitmask()
    }
}

/// Traverses the tree rooted at `binary_root` or `wide_root`, in the layout the scene
/// was flattened with (the wide BVH when it has one), with a stack of the capacity the
/// scene's trees need (`FlatScene::traversal_stack`, the shader's `BVH_STACK`). The
/// stack is not initialised (see [`Stack`]), so its capacity costs nothing; it is the
/// shader's so that every CPU test also checks that the shader's stack is deep enough
/// (a push beyond it panics).
fn traverse_tree(
    scene: &FlatScene,
    (binary_root, wide_root): (u32, u32),
    o: V3,
    d: V3,
    any_hit: bool,
    leaf_of: (u32, R),
    hit: &mut Hit,
) {
    let need = scene.traversal_stack();
    match (scene.wide_nodes.is_empty(), need <= 32) {
        (true, true) => traverse::<32>(scene, binary_root, o, d, any_hit, leaf_of, hit),
        (true, false) => {
            traverse::<BVH_STACK_SIZE>(scene, binary_root, o, d, any_hit, leaf_of, hit)
        }
        (false, true) => traverse_wide::<32>(scene, wide_root, o, d, any_hit, leaf_of, hit),
        (false, false) => {
            traverse_wide::<BVH_STACK_SIZE>(scene, wide_root, o, d, any_hit, leaf_of, hit)
        }
    }
}

/// Intersects the primitives `first .. first + count` of a leaf; true when `any_hit`
/// is satisfied (stop).
#[inline]
#[allow(clippy::too_many_arguments)]
pub(super) fn intersect_leaf(
    scene: &FlatScene,
    (first, count): (u32, u32),
    o: V3,
    d: V3,
    shear: &intersect::RayShear,
    any_hit: bool,
    (instance, tmin): (u32, R),
    hit: &mut Hit,
) -> bool {
    for i in first..first + count {
        if instance == NO_INSTANCE {
            intersect_prim(scene, i, o, d, shear, any_hit, hit);
        } else {
            // Bottom level: triangles of the instanced mesh.
            let p = &scene.prims[i as usize];
            if let Some((t, u, v)) =
                intersect::triangle_sheared(o, shear, v3(p.p0), v3(p.p1), v3(p.p2), hit.t)
                    .filter(|h| h.0 > tmin && surface_stays(scene, i, p, d, h, any_hit))
            {
                *hit = triangle_hit(i, (t, u, v), instance);
            }
        }
        if any_hit && hit.index != NO_HIT {
            return true;
        }
    }
    false
}

/// The order in which a wide node's entered children are visited: `rank[k]` is the
/// number of entered children nearer than child `k` (by entry distance, ties by slot),
/// so the ranks of the `m` entered children are `0 .. m`. Written without sorting, as
/// 4 × 4 comparisons of fixed slots: `wide_ranks` in bvh.glsl. The CPU visits in the
/// same order by [`visit_order`]; this restatement of the shader's rule is what it is
/// tested against.
#[cfg(test)]
fn wide_ranks(t: &[R; 4], entered: &[bool; 4]) -> [u32; 4] {
    let mut rank = [0u32; 4];
    for k in 0..4 {
        for j in 0..4 {
            let before = entered[j] && (t[j] < t[k] || (t[j] == t[k] && j < k));
            rank[k] += before as u32;
        }
    }
    rank
}

/// The entered children in visiting order, written to `order`: `order[r]` is the child
/// of rank `r` in [`wide_ranks`]' sense (nearest first, ties by slot); returns how many
/// there are. An insertion sort of the few entered slots, which meets them in slot
/// order, so that an equal distance stays behind. (The shader finds the child of each
/// rank by comparing ranks instead: indexing a private array by a computed index is slow
/// on GPUs.)
///
/// The order is written into the caller's array rather than returned. Returned by value,
/// the four byte stores were read back as one 32-bit load to copy the array out; a load
/// wider than the stores it reads cannot be forwarded from the store buffer and waits for
/// them to reach the cache (a store-forwarding stall, some 12 cycles on x86). That stall
/// was the costliest instruction of the loop: the caller's array made the whole CPU
/// traversal about 1.3× faster (docs/throughput.md).
#[inline]
pub(super) fn visit_order(t: &[R; 4], entered: &[bool; 4], order: &mut [u8; 4]) -> usize {
    let mut m = 0;
    for k in 0..4 {
        if entered[k] {
            let mut j = m;
            while j > 0 && t[order[j - 1] as usize] > t[k] {
                order[j] = order[j - 1];
                j -= 1;
            }
            order[j] = k as u8;
            m += 1;
        }
    }
    m
}

/// Ordered traversal of the wide BVH rooted at wide node `root` (arguments as for
/// [`traverse`]). At each node all four child boxes are tested, and the entered
/// children, leaves and interior nodes alike, are ordered by entry distance: the nearest
/// is visited next and the others are pushed, farthest first (a leaf's stack entry is
/// its primitive count shifted by `WIDE_LEAF_SHIFT` over its first primitive). A popped
/// entry whose distance lies beyond the closest hit found since is skipped.
/// `trace_wide` and `trace_blas_wide` in bvh.glsl are the same loop, so both visit the
/// same nodes and leaves in the same order.
// Out of line: the four arms of `traverse_tree` would otherwise each inline a copy.
#[inline(never)]
fn traverse_wide<const N: usize>(
    scene: &FlatScene,
    root: u32,
    o: V3,
    d: V3,
    any_hit: bool,
    leaf_of: (u32, R),
    hit: &mut Hit,
) {
    const LEAF_MASK: u32 = (1 << WIDE_LEAF_SHIFT) - 1;
    let nodes = &scene.wide_nodes;
    let inv_d = intersect::safe_inverse(d);
    if !wide_traversable(o, inv_d) {
        return;
    }
    let par = intersect::parallel_axes(d);
    let shear = intersect::ray_shear(d);
    let mut stack = Stack::<N>::new();
    let mut node = root;
    loop {
        let n = &nodes[node as usize];
        let (t, entered) = intersect::aabb4(n, o, inv_d, par, hit.t);
        let mut order = [0u8; 4];
        let m = visit_order(&t, &entered, &mut order);
        // `& 3`: the compiler then knows the slot is in bounds.
        let entry = |k: u8| {
            let k = k as usize & 3;
            n.child[k] | n.count[k] << WIDE_LEAF_SHIFT
        };
        // The shader pushes every entered child but the nearest, visits the nearest, and
        // pops the rest nearest first, each if it is entered before the closest hit. The
        // leaves at the front of the order would come straight back off the stack, so
        // they are intersected here in that order, with the same test, without the trip
        // through the stack (the same visits; fewer stack operations on the CPU).
        let mut i = 0;
        while i < m && n.count[order[i] as usize & 3] > 0 {
            let k = order[i] as usize & 3;
            if i == 0 || t[k] < hit.t {
                let leaf = (n.child[k], n.count[k]);
                if intersect_leaf(scene, leaf, o, d, &shear, any_hit, leaf_of, hit) {
                    return;
                }
            }
            i += 1;
        }
        for &k in order[(i + 1).min(m)..m].iter().rev() {
            stack.push(entry(k), t[k as usize & 3]);
        }
        // The first interior child in the order, as if pushed last and popped at once.
        let mut next = None;
        if i < m {
            let k = order[i] as usize & 3;
            if i == 0 || t[k] < hit.t {
                node = n.child[k];
                continue;
            }
        }
        loop {
            match next {
                Some(e) if e >> WIDE_LEAF_SHIFT == 0 => {
                    node = e;
                    break;
                }
                Some(e) => {
                    let leaf = (e & LEAF_MASK, e >> WIDE_LEAF_SHIFT);
                    if intersect_leaf(scene, leaf, o, d, &shear, any_hit, leaf_of, hit) {
                        return;
                    }
                }
                None => {}
            }
            match stack.pop_before(hit.t) {
                Some(e) => next = Some(e),
                None => return,
            }
        }
    }
}

/// Whether a ray of origin `o` and inverse direction `inv_d` ([`intersect::safe_inverse`])
/// can traverse the wide tree: `o` finite and `1/d` non-zero (not NaN) on every axis.
/// A slot a node leaves empty has the box (+∞, +∞), which a ray enters only where
/// (∞ − o)·(1/d) is NaN on some axis; and an empty slot's child is node 0, so such a ray
/// would be sent back to the root until its stack overflowed. [`trace_ray`] turns away
/// rays with infinite or NaN components already; this also covers a bottom level's ray,
/// moved into object space, should that overflow. It hits nothing in the tree
/// (`bvh_wide_loop.glsl` returns the same way).
#[inline]
fn wide_traversable(o: V3, inv_d: V3) -> bool {
    o.abs().cmple(V3::splat(INF)).all() && inv_d.abs().cmpgt(V3::ZERO).all()
}

/// The traversal stack: nodes still to visit, with the distances at which the ray
/// enters them (`stack_node`, `stack_t` in bvh.glsl), `N` entries (see
/// [`traverse_tree`]; a push beyond them would be a wrong `traversal_stack`, and panics).
///
/// An `ArrayVec`: a fixed array whose entries are written before they are read, so it
/// is not zeroed when a ray starts. Zeroing a plain array of 32 entries cost a call to
/// `memset` per ray, about 8 % of the time of a ray that misses everything, and the
/// `ArrayVec` made the CPU traversal 1.05–1.07× faster on the bunny and the conference
/// room (docs/throughput.md). `SmallVec` measured slower: it also checks on every push
/// and pop whether it has spilled to the heap.
struct Stack<const N: usize> {
    entries: arrayvec::ArrayVec<(u32, R), N>,
}

impl<const N: usize> Stack<N> {
    fn new() -> Self {
        Stack {
            entries: arrayvec::ArrayVec::new(),
        }
    }

    fn push(&mut self, node: u32, t: R) {
        self.entries.push((node, t));
    }

    /// The most recently pushed node that the ray enters before `t_hit` (the closest
    /// hit found so far), skipping the others: nothing in them can be closer.
    fn pop_before(&mut self, t_hit: R) -> Option<u32> {
        while let Some((node, t)) = self.entries.pop() {
            if t < t_hit {
                return Some(node);
            }
        }
        None
    }
}

/// Near-child-first traversal of the BVH rooted at node `root` (the top level at 0, or
/// an instanced mesh's bottom level, where `instance` names the instance and the ray is
/// already in its object space). The shader has two copies of this loop (GLSL has no
/// recursion); the node visits are the same.
// Out of line, as `traverse_wide`.
#[inline(never)]
fn traverse<const N: usize>(
    scene: &FlatScene,
    root: u32,
    o: V3,
    d: V3,
    any_hit: bool,
    (instance, tmin): (u32, R),
    hit: &mut Hit,
) {
    let nodes = &scene.nodes;
    let inv_d = intersect::safe_inverse(d);
    let par = intersect::parallel_axes(d);
    let shear = intersect::ray_shear(d);
    let mut stack = Stack::<N>::new();
    let r = &nodes[root as usize];
    if intersect::aabb(v3(r.bmin), v3(r.bmax), o, inv_d, par, hit.t).is_none() {
        return;
    }
    let mut node = root;
    loop {
        let n = &nodes[node as usize];
        let mut descend = false;
        if n.count > 0 {
            let leaf = (n.right_or_first, n.count);
            if intersect_leaf(scene, leaf, o, d, &shear, any_hit, (instance, tmin), hit) {
                return;
            }
        } else {
            let (l, r) = (node + 1, n.right_or_first);
            let (nl, nr) = (&nodes[l as usize], &nodes[r as usize]);
            let hl = intersect::aabb(v3(nl.bmin), v3(nl.bmax), o, inv_d, par, hit.t);
            let hr = intersect::aabb(v3(nr.bmin), v3(nr.bmax), o, inv_d, par, hit.t);
            match (hl, hr) {
                (Some(tl), Some(tr)) => {
                    let left_first = tl <= tr;
                    node = if left_first { l } else { r };
                    let (far, t_far) = if left_first { (r, tr) } else { (l, tl) };
                    stack.push(far, t_far);
                    descend = true;
                }
                (Some(_), None) => {
                    node = l;
                    descend = true;
                }
                (None, Some(_)) => {
                    node = r;
                    descend = true;
                }
                (None, None) => {}
            }
        }
        if !descend {
            // Pop, skipping nodes whose entry lies beyond the closest hit found since.
            match stack.pop_before(hit.t) {
                Some(next) => node = next,
                None => break,
            }
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::render::{frame_constants, RenderSettings};
    use glam::Vec3;
    /// A test ray component in this precision.
    fn rv(v: Vec3) -> V3 {
        v3(v.to_array())
    }
    use crate::rng::random;
    use crate::scene::builtin::{diffuse, icosphere};
    use crate::scene::{Camera, Mesh, Plane, Scene, Sphere};

    /// One diffuse mesh, instanced under `transforms`, seen from z = 10.
    pub(crate) fn instanced(mesh: Mesh, transforms: Vec<glam::Mat4>) -> Scene {
        Scene {
            name: "instances".into(),
            camera: Camera {
                eye: Vec3::Z * 10.0,
                center: Vec3::ZERO,
                up: Vec3::Y,
                fovy_deg: 40.0,
                ortho_half_height: None,
            },
            materials: vec![diffuse([0.5; 3])],
            instanced: vec![crate::scene::InstancedMesh { mesh, transforms }],
            ..Default::default()
        }
    }

    /// Random triangles and spheres (plus a plane) in a 10³ box.
    pub(crate) fn soup(seed: u32) -> FlatScene {
        let r = |i: u32, d: u32| random(seed, i, 0, d);
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for i in 0..600u32 {
            let c = Vec3::new(r(i, 0), r(i, 1), r(i, 2)) * 10.0;
            for k in 0..3 {
                let j = i * 16 + k * 4;
                positions.push(c + (Vec3::new(r(j, 3), r(j, 4), r(j, 5)) - 0.5) * 1.5);
            }
            indices.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let spheres = (0..60u32)
            .map(|i| Sphere {
                center: Vec3::new(r(i, 10), r(i, 11), r(i, 12)) * 10.0,
                radius: 0.05 + r(i, 13) * 0.6,
                material: 0,
            })
            .collect();
        let mut meshes = vec![Mesh {
            uv: Default::default(),
            colors: None,
            tangents: None,
            positions,
            normals: None,
            indices,
            material: 0,
        }];
        meshes.push(icosphere(2, true, 0).transformed(
            glam::Mat3::from_diagonal(Vec3::splat(2.0)),
            Vec3::splat(5.0),
        ));
        let scene = Scene {
            name: "soup".into(),
            camera: Camera {
                eye: Vec3::splat(-5.0),
                center: Vec3::ZERO,
                up: Vec3::Y,
                fovy_deg: 40.0,
                ortho_half_height: None,
            },
            materials: vec![diffuse([0.5; 3])],
            meshes,
            spheres,
            planes: vec![Plane {
                point: Vec3::new(0.0, -3.0, 0.0),
                normal: Vec3::Y,
                material: 0,
            }],
            ..Default::default()
        };
        FlatScene::from_scene(&scene).unwrap()
    }

    /// A ray with an infinite or NaN component, in its origin or its direction, ends and
    /// hits nothing, in either layout, over triangles and spheres and over instanced
    /// meshes: through `trace_ray`, and through the tree's loop alone. In the wide layout
    /// such a ray's slab tests can enter a node's empty slots, whose child is the root
    /// (see `wide_traversable`).
    #[test]
    fn rays_with_infinite_or_nan_components_end_and_hit_nothing() {
        let mut soup = soup(3);
        soup.planes.clear();
        let row = (0..5).map(|i| glam::Mat4::from_translation(Vec3::X * 2.5 * i as f32));
        let instances =
            FlatScene::from_scene(&instanced(icosphere(2, true, 0), row.collect())).unwrap();
        for (name, mut scene) in [("soup", soup), ("instances", instances)] {
            let pc = frame_constants(&scene, &RenderSettings::default()).unwrap();
            let b = &scene.nodes[0];
            let (lo, hi) = (Vec3::from(b.bmin), Vec3::from(b.bmax));
            for layout in [crate::bvh::BvhLayout::Binary, crate::bvh::BvhLayout::Wide] {
                assert_eq!(scene.set_bvh(layout), layout);
                let mut hits = 0;
                for i in 0..40u32 {
                    let r = |d| random(5, i, 0, d);
                    let target = lo + (hi - lo) * Vec3::new(r(0), r(1), r(2));
                    let o = lo + (hi - lo) * (Vec3::new(r(3), r(4), r(5)) * 1.4 - 0.2);
                    let d = (target - o).normalize();
                    for any_hit in [false, true] {
                        hits += (trace_ray(&scene, &pc, rv(o), rv(d), INF, any_hit).index != NO_HIT)
                            as u32;
                    }
                    for bad in [R::INFINITY, R::NEG_INFINITY, R::NAN] {
                        for k in 0..6 {
                            let (mut o, mut d) = (rv(o), rv(d));
                            if k < 3 {
                                o[k] = bad;
                            } else {
                                d[k - 3] = bad;
                            }
                            for any_hit in [false, true] {
                                let h = trace_ray(&scene, &pc, o, d, INF, any_hit);
                                assert_eq!(h.index, NO_HIT, "{name} {layout:?}: {o} {d} {h:?}");
                                // The tree's own loop, past `trace_ray`'s check, as a
                                // bottom level's ray in object space reaches it.
                                let mut h = no_hit(INF);
                                let top = (NO_INSTANCE, 0.0);
                                traverse_tree(&scene, (0, 0), o, d, any_hit, top, &mut h);
                                assert_eq!(h.index, NO_HIT, "{name} {layout:?}: {o} {d} {h:?}");
                            }
                        }
                    }
                }
                // The same rays with finite components do hit.
                assert!(hits >= 20, "{name} {layout:?}: {hits} hits");
            }
        }
    }

    fn brute_force(scene: &FlatScene, pc: &PushConstants, o: V3, d: V3) -> Hit {
        let mut hit = no_hit(INF_T);
        intersect_planes(scene, pc, o, d, false, &mut hit);
        for i in 0..scene.prims.len() as u32 {
            intersect_prim(scene, i, o, d, &intersect::ray_shear(d), false, &mut hit);
        }
        hit
    }
    const INF_T: R = intersect::INF;

    #[test]
    fn traversal_equals_brute_force_on_random_rays() {
        let scene = soup(11);
        crate::bvh::tests_support::check_flat_invariants(&scene.nodes, scene.prims.len());
        let pc = frame_constants(&scene, &RenderSettings::default()).unwrap();
        let mut hits = 0;
        for i in 0..20_000u32 {
            let r = |d| random(99, i, 0, d);
            // Origins inside and around the soup, directions uniform-ish; every 7th ray
            // is axis-parallel (exact ±0 components) to exercise the slab edge cases.
            let mut o = (Vec3::new(r(0), r(1), r(2)) - 0.2) * 14.0;
            let mut d = Vec3::new(r(3) - 0.5, r(4) - 0.5, r(5) - 0.5).normalize();
            if i % 7 == 0 {
                // Axis-parallel, with +0 or −0 in the other components, and half of them
                // starting exactly on a slab plane of some BVH node.
                let axis = (i / 7) as usize % 3;
                d = Vec3::splat(if i % 3 == 0 { -0.0 } else { 0.0 });
                d[axis] = if i % 2 == 0 { 1.0 } else { -1.0 };
                if i % 4 < 2 {
                    let n = &scene.nodes[(r(6) * scene.nodes.len() as f32) as usize];
                    let other = (axis + 1) % 3;
                    o[other] = if i % 4 == 0 {
                        n.bmin[other]
                    } else {
                        n.bmax[other]
                    };
                }
            }
            let (o, d) = (rv(o), rv(d));
            let a = trace_ray(&scene, &pc, o, d, INF_T, false);
            let b = brute_force(&scene, &pc, o, d);
            assert_eq!((a.index, a.kind), (b.index, b.kind), "ray {i}: o {o} d {d}");
            assert_eq!(a.t, b.t, "ray {i}");
            if a.index != NO_HIT {
                hits += 1;
                // Any-hit agrees on occlusion for the segment up to just past the hit.
                assert!(trace_ray(&scene, &pc, o, d, a.t * 1.0001, true).index != NO_HIT);
            } else {
                assert_eq!(trace_ray(&scene, &pc, o, d, INF_T, true).index, NO_HIT);
            }
        }
        assert!(hits > 5_000, "the test must actually hit things: {hits}");
    }
}

#[cfg(test)]
mod instance_tests {
    use super::*;

    /// The CPU's visiting order is the shader's rule, for every pattern of entered slots and
    /// of equal distances.
    #[test]
    fn visit_order_is_the_rank_order() {
        let values: [R; 3] = [0.0, 1.0, 2.5];
        for mask in 0..16u32 {
            for code in 0..81u32 {
                let entered = [0, 1, 2, 3].map(|k| mask >> k & 1 == 1);
                let t = [0, 1, 2, 3].map(|k| values[(code / 3u32.pow(k) % 3) as usize]);
                let mut order = [0u8; 4];
                let m = visit_order(&t, &entered, &mut order);
                let rank = wide_ranks(&t, &entered);
                // Nearest first, ties by slot: a stable sort of the entered slots.
                let mut sorted: Vec<usize> = (0..4).filter(|&k| entered[k]).collect();
                sorted.sort_by(|&a, &b| t[a].total_cmp(&t[b]));
                let order: Vec<usize> = order[..m].iter().map(|&k| k as usize).collect();
                assert_eq!(order, sorted, "{t:?} {entered:?}");
                for (r, &k) in order.iter().enumerate() {
                    assert_eq!(rank[k], r as u32, "{t:?} {entered:?}: {order:?}");
                }
            }
        }
    }
    use crate::render::{frame_constants, RenderSettings};
    use glam::Vec3;
    /// A test ray component in this precision.
    fn rv(v: Vec3) -> V3 {
        v3(v.to_array())
    }
    use crate::rng::random;
    use crate::scene::builtin::icosphere;
    use glam::Mat4;

    #[test]
    fn instance_rays_hit_what_the_transformed_mesh_hits() {
        // One mesh under a rotating, non-uniformly scaling, mirroring, translating M:
        // tracing the instance (the ray moved by M⁻¹, direction not renormalised) must
        // hit where the mesh transformed by M on the host is hit, at the same t, to
        // rounding. (Normals by M⁻ᵀ are checked through shading in tests/instancing.rs.)
        let m = Mat4::from_scale_rotation_translation(
            Vec3::new(-1.5, 0.7, 2.0),
            glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, 1.1, -0.4),
            Vec3::new(3.0, -1.0, 2.0),
        );
        let mesh = icosphere(2, true, 0);
        let base = super::tests::instanced(mesh.clone(), vec![m]);
        let inst = FlatScene::from_scene(&base).unwrap();
        let flat = FlatScene::from_scene(&base.without_instancing()).unwrap();
        let pc = frame_constants(&inst, &RenderSettings::default()).unwrap();
        let pcf = frame_constants(&flat, &RenderSettings::default()).unwrap();
        let mut hits = 0;
        for i in 0..5000u32 {
            let r = |d| random(5, i, 0, d);
            let o = Vec3::new(3.0, -1.0, 2.0) + (Vec3::new(r(0), r(1), r(2)) - 0.5) * 12.0;
            let target = Vec3::new(3.0, -1.0, 2.0) + (Vec3::new(r(3), r(4), r(5)) - 0.5) * 2.0;
            let d = (target - o).normalize();
            let (o, d) = (rv(o), rv(d));
            let a = trace_ray(&inst, &pc, o, d, intersect::INF, false);
            let b = trace_ray(&flat, &pcf, o, d, intersect::INF, false);
            assert_eq!(
                a.index == NO_HIT,
                b.index == NO_HIT,
                "ray {i}: hit/miss differ"
            );
            if a.index != NO_HIT {
                hits += 1;
                assert_eq!(a.instance, 0);
                assert!(
                    (a.t - b.t).abs() <= 1e-4 * b.t,
                    "ray {i}: t {} vs {}",
                    a.t,
                    b.t
                );
            }
        }
        assert!(hits > 1000, "{hits} hits");
    }

    /// The wide layout finds what the binary one finds: the same closest distance for
    /// every ray (and the same primitive, unless two lie at exactly that distance), the
    /// same answer to every shadow query. Random rays through the soup (triangles,
    /// spheres, a plane, axis-parallel rays) and through instanced, mirrored and
    /// rotated placements of a mesh.
    #[test]
    fn the_wide_bvh_finds_what_the_binary_one_finds() {
        use crate::bvh::BvhLayout;
        let mesh = icosphere(3, true, 0);
        let transforms = (0..40)
            .map(|k| {
                let k = k as f32;
                glam::Mat4::from_scale_rotation_translation(
                    Vec3::new(if k % 3.0 == 0.0 { -1.0 } else { 1.0 }, 1.0, 0.5 + k * 0.02),
                    glam::Quat::from_euler(glam::EulerRot::XYZ, k * 0.3, k * 0.7, 0.1),
                    Vec3::new((k % 7.0) * 2.5, (k / 7.0).floor() * 2.5, k * 0.1),
                )
            })
            .collect();
        let mut instanced = super::tests::instanced(mesh, transforms);
        instanced.camera.eye = Vec3::Z * 30.0;
        for (name, mut scene) in [
            ("soup", super::tests::soup(3)),
            ("instances", FlatScene::from_scene(&instanced).unwrap()),
        ] {
            let pc = frame_constants(&scene, &RenderSettings::default()).unwrap();
            let rays: Vec<(V3, V3)> = (0..20_000u32)
                .map(|i| {
                    let r = |d| random(7, i, 0, d);
                    let o = (Vec3::new(r(0), r(1), r(2)) - 0.2) * 16.0;
                    let mut d = Vec3::new(r(3) - 0.5, r(4) - 0.5, r(5) - 0.5).normalize();
                    if i % 5 == 0 {
                        d = Vec3::ZERO;
                        d[(i / 5) as usize % 3] = if i % 2 == 0 { 1.0 } else { -1.0 };
                    }
                    (rv(o), rv(d))
                })
                .collect();
            let trace_all = |s: &FlatScene| -> Vec<(Hit, bool)> {
                rays.iter()
                    .map(|&(o, d)| {
                        let closest = trace_ray(s, &pc, o, d, intersect::INF, false);
                        let any = trace_ray(s, &pc, o, d, 8.0, true).index != NO_HIT;
                        (closest, any)
                    })
                    .collect()
            };
            assert_eq!(scene.set_bvh(BvhLayout::Binary), BvhLayout::Binary);
            let binary = trace_all(&scene);
            assert_eq!(scene.set_bvh(BvhLayout::Wide), BvhLayout::Wide, "{name}");
            assert!(
                scene.wide_nodes.len() * 2 < scene.nodes.len(),
                "{name}: not collapsed"
            );
            let wide = trace_all(&scene);
            let (mut hits, mut shadowed) = (0, 0);
            for (i, ((b, ba), (w, wa))) in binary.iter().zip(&wide).enumerate() {
                assert_eq!(
                    b.t.to_bits(),
                    w.t.to_bits(),
                    "{name}: ray {i}: {b:?} vs {w:?}"
                );
                assert!(b.index == w.index || b.t == w.t, "{name}: ray {i}");
                assert_eq!(b.instance == NO_INSTANCE, w.instance == NO_INSTANCE);
                assert_eq!(ba, wa, "{name}: shadow ray {i}");
                hits += (b.index != NO_HIT) as u32;
                shadowed += *ba as u32;
            }
            // The rays must exercise both outcomes.
            assert!(hits > 2000 && hits < 19_000, "{name}: {hits} hits");
            assert!(
                shadowed > 1000 && shadowed < 19_000,
                "{name}: {shadowed} shadowed"
            );
        }
    }
}

#[cfg(test)]
mod query_tests {
    use super::*;
    use crate::bvh::BvhLayout;
    use crate::render::{frame_constants, RenderSettings};
    use crate::rng::random;
    use glam::Vec3;

    /// `trace_rays` finds exactly what `trace_ray` finds, ray by ray, in both layouts:
    /// over a soup of triangles and spheres, without its plane and with it (a ray that
    /// misses the scene's box may still hit the plane, before or after `tmax`), for rays from
    /// outside and inside the scene, rays aimed at points on the box's faces and edges
    /// (the cases a wrong rounding would cull), short `tmax`, axis-parallel rays and rays
    /// with infinite or NaN components, in sets whose length is not a multiple of four.
    #[test]
    fn rays_traced_together_are_the_rays_traced_one_by_one() {
        for planes in [false, true] {
            let mut scene = super::tests::soup(21);
            if !planes {
                scene.planes.clear();
            }
            let pc = frame_constants(&scene, &RenderSettings::default()).unwrap();
            assert_eq!(pc.num_planes > 0, planes);
            let b = &scene.nodes[0];
            let (lo, hi) = (Vec3::from(b.bmin), Vec3::from(b.bmax));
            let rays: Vec<gt::QueryRay> = (0..20_003u32)
                .map(|i| {
                    let r = |d| random(41, i, 0, d);
                    let u = Vec3::new(r(0), r(1), r(2));
                    // A point on the box: a random face, or for every third ray an edge.
                    let mut target = lo + (hi - lo) * Vec3::new(r(3), r(4), r(5));
                    let axis = (i % 3) as usize;
                    target[axis] = if r(6) < 0.5 { lo[axis] } else { hi[axis] };
                    if i % 3 == 0 {
                        let other = (axis + 1) % 3;
                        target[other] = if r(7) < 0.5 { lo[other] } else { hi[other] };
                    }
                    let (origin, dir) = match i % 4 {
                        // From outside, at the box's surface or beside it.
                        0 | 1 => {
                            let o = (lo + hi) * 0.5 + (u - 0.5).normalize() * 30.0;
                            let aim = if i % 4 == 0 {
                                target
                            } else {
                                target + (u - 0.5)
                            };
                            (o, (aim - o).normalize())
                        }
                        // From inside or near the box, anywhere.
                        2 => (lo + (hi - lo) * (u * 1.4 - 0.2), (target - lo).normalize()),
                        // Axis-parallel, through the box's faces.
                        _ => {
                            let mut d = Vec3::ZERO;
                            d[axis] = if i % 8 == 3 { 1.0 } else { -1.0 };
                            let mut o = target - d * 20.0;
                            if i % 16 == 3 {
                                o[(axis + 1) % 3] = hi[(axis + 1) % 3] + 0.01;
                            }
                            (o, d)
                        }
                    };
                    let mut q = gt::QueryRay {
                        origin: origin.to_array(),
                        tmax: if i % 5 == 0 { r(8) * 30.0 } else { f32::MAX },
                        dir: dir.to_array(),
                        flags: (i % 7 == 0) as u32 * gt::QUERY_ANY_HIT,
                    };
                    match i % 997 {
                        1 => q.origin[1] = f32::NAN,
                        2 => q.dir[2] = f32::INFINITY,
                        3 => q.origin[0] = f32::NEG_INFINITY,
                        4 => q.tmax = f32::NAN,
                        _ => {}
                    }
                    q
                })
                .collect();
            for layout in [BvhLayout::Binary, BvhLayout::Wide] {
                assert_eq!(scene.set_bvh(layout), layout);
                let mut seen = 0;
                let (mut hits, mut misses) = (0, 0);
                trace_rays(&scene, &pc, &rays, |i, q| {
                    assert_eq!(i, seen, "rays answered out of order");
                    seen += 1;
                    let r = &rays[i];
                    let any = r.flags & gt::QUERY_ANY_HIT != 0;
                    let (o, d) = (v3(r.origin), v3(r.dir));
                    let h = trace_ray(&scene, &pc, o, d, r.tmax as R, any);
                    let bits = |h: &Hit| {
                        let f = |x: R| x.to_bits() as u64;
                        (f(h.t), h.index, h.kind, f(h.u), f(h.v), h.instance)
                    };
                    assert_eq!(
                        bits(&q),
                        bits(&h),
                        "{layout:?}, planes {planes}, ray {i}: {r:?}"
                    );
                    if h.index == NO_HIT {
                        misses += 1;
                    } else {
                        hits += 1;
                    }
                });
                assert_eq!(seen, rays.len());
                assert!(hits > 3000 && misses > 3000, "{hits} hits, {misses} misses");
            }
        }
    }
}
