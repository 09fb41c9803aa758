//! Rays eight at a time through the wide BVH: a ray packet (Wald, Slusallek, Benthin &
//! Wagner 2001, "Interactive rendering with coherent ray tracing"; Embree's packet
//! kernels do the same with eight rays to an AVX register).
//!
//! Neighbouring camera rays meet mostly the same nodes. A lone ray pays for each node it
//! visits with a chain of dependent steps: load the node, test its four boxes, order the
//! entered children, push and pop. A packet makes that chain once for all of its rays:
//! each of a node's four child boxes is tested against the eight rays at once, one ray
//! to a lane, and the entered children are visited in one order for the packet. On the
//! bunny's view the camera rays that enter the scene made about 3.5× fewer node visits in
//! packets of four than one by one (docs/throughput.md, "Measured and not kept").
//!
//! Each lane does exactly what the lone ray does in `traverse_wide`, with the same
//! arithmetic (`intersect::aabb4`'s, lane by lane): a ray takes part in a node only where
//! it entered every box above it, each time before its own closest hit at that moment,
//! and its leaves are intersected with the lone ray's code. So a ray tests the same
//! primitives as alone, possibly in another order; its closest hit can differ only where
//! two primitives are hit at exactly the same distance, and then the packet's answer is
//! as close. A shadow ray (`any_hit`) drops out of the packet's further nodes at its
//! first hit; whether it is blocked does not depend on the order, though which primitive
//! blocks it first may. `trace_rays` takes packets only where this holds as stated: rays
//! of one kind, with finite components and no axis-parallel direction (the branch of
//! `aabb4` whose selects the lanes do not repeat).
//!
//! The eight lanes are plain arrays, which the compiler turns into SIMD instructions:
//! eight lanes in one AVX2 instruction, two SSE instructions where AVX2 is absent.
//! `multiversion` compiles the packet loop twice, for plain x86-64 and for AVX2, and
//! picks the copy the processor runs when first called. Both copies do the same IEEE
//! operations in the same order (Rust contracts no `a * b + c` into a fused multiply-add),
//! so the images are the same bit for bit whichever runs.
use multiversion::multiversion;

use super::float::v3;
use super::float::{R, V3};
use super::intersect::{self, RayShear, ShearedLanes};
use super::traverse::{
    intersect_leaf, intersect_prim, sphere_hit, surface_stays, triangle_hit, Hit, Ray, NO_HIT,
    NO_INSTANCE,
};
use crate::gpu_types as gt;
use crate::scene::flatten::FlatScene;

/// Rays in a packet.
pub const WIDTH: usize = 8;
// The loop's minimum over the lanes is written out for eight.
const _: () = assert!(WIDTH == 8);

/// How far a ray still looks: to its closest hit so far, or, for a shadow ray that has
/// found one, nowhere (below every entry distance, which is at least 0), so that it takes
/// part in no further node.
#[inline(always)]
fn limit(hit: &Hit, any_hit: bool) -> R {
    match any_hit && hit.index != NO_HIT {
        true => -1.0,
        false => hit.t,
    }
}

/// One value per ray of a packet.
type Lanes = [R; WIDTH];

/// Where a ray does not take part: no entry distance is this (an entered box's entry is
/// below the ray's closest hit, which is at most `INF`, `R::MAX`).
const OUT: R = R::INFINITY;

/// Whether `rays` can be traced as a packet with the lone ray's hits (see the module's
/// documentation): all closest-hit rays or all shadow rays, with finite components, and
/// no axis along which a direction is below `intersect::TINY`.
#[inline]
pub fn packable(rays: &[Ray; WIDTH]) -> bool {
    rays.iter().all(|r| {
        r.any_hit == rays[0].any_hit
            && r.origin.is_finite()
            && r.dir.is_finite()
            && !intersect::parallel_axes(r.dir).any()
    })
}

/// Traces the rays of `rays` whose bit is set in `takes_part` through the scene's wide
/// tree, each from the hit in `hits` (the planes' closest, or none), into `hits`. The
/// rays must be [`packable`] and the scene wide (`FlatScene::wide_nodes`).
pub fn trace(scene: &FlatScene, rays: &[Ray; WIDTH], takes_part: u32, hits: &mut [Hit; WIDTH]) {
    match rays[0].any_hit {
        false => trace_closest(scene, rays, takes_part, hits),
        true => trace_any(scene, rays, takes_part, hits),
    }
}

/// [`trace`] for closest-hit rays, compiled for each target.
#[multiversion(targets("x86_64+avx2"))]
fn trace_closest(scene: &FlatScene, rays: &[Ray; WIDTH], takes_part: u32, hits: &mut [Hit; WIDTH]) {
    walk::<false>(scene, rays, takes_part, hits)
}

/// [`trace`] for shadow rays, compiled for each target.
#[multiversion(targets("x86_64+avx2"))]
fn trace_any(scene: &FlatScene, rays: &[Ray; WIDTH], takes_part: u32, hits: &mut [Hit; WIDTH]) {
    walk::<true>(scene, rays, takes_part, hits)
}

/// The packet's loop, for closest-hit or for shadow rays (`ANY_HIT`): two copies, so
/// that a closest-hit packet does not check in every lane whether its ray is done.
// Always inlined, into each target's copy of its callers.
#[inline(always)]
fn walk<const ANY_HIT: bool>(
    scene: &FlatScene,
    rays: &[Ray; WIDTH],
    takes_part: u32,
    hits: &mut [Hit; WIDTH],
) {
    let inv: [V3; WIDTH] = std::array::from_fn(|r| intersect::safe_inverse(rays[r].dir));
    let shear: [RayShear; WIDTH] = std::array::from_fn(|r| intersect::ray_shear(rays[r].dir));
    let sheared = ShearedLanes::of(&shear);
    // The origins and inverse directions, one array per axis, one ray to a lane.
    let o: [Lanes; 3] = std::array::from_fn(|a| std::array::from_fn(|r| rays[r].origin[a]));
    let [ix, iy, iz]: [Lanes; 3] = std::array::from_fn(|a| std::array::from_fn(|r| inv[r][a]));
    let [ox, oy, oz] = &o;
    // `aabb4`'s compare-and-select minimum and maximum (no operand is NaN here).
    let min = |a: R, b: R| if a < b { a } else { b };
    let max = |a: R, b: R| if a > b { a } else { b };
    let nodes = &scene.wide_nodes;
    // The nodes still to visit, each with its entry distance for each ray that entered
    // it (`OUT` for the others). The tree's `stack_need` bounds the entries, as for a
    // lone ray: a node pushes at most one fewer than its interior children.
    let mut stack =
        arrayvec::ArrayVec::<(u32, Lanes), { crate::interface::BVH_STACK_SIZE as usize }>::new();
    let mut node = 0u32;
    // Each ray's entry distance of the node visited now, or `OUT`.
    let mut entry: Lanes = std::array::from_fn(|r| match takes_part >> r & 1 {
        1 => 0.0,
        _ => OUT,
    });
    // How far each ray still looks ([`limit`]), kept in lanes and refreshed after each
    // leaf: read from the hits (24 bytes apart) at every use, it was not vectorised.
    let limits =
        |hits: &[Hit; WIDTH]| -> Lanes { std::array::from_fn(|r| limit(&hits[r], ANY_HIT)) };
    let mut closest = limits(hits);
    loop {
        let n = &nodes[node as usize];
        // Each child's entry distance for each ray (`OUT` where the ray does not enter it
        // before its closest hit), and the nearest of them, which orders the children.
        let child = |k: usize| -> Lanes {
            let (lx, hx) = (n.min_x[k] as R, n.max_x[k] as R);
            let (ly, hy) = (n.min_y[k] as R, n.max_y[k] as R);
            let (lz, hz) = (n.min_z[k] as R, n.max_z[k] as R);
            let mut near = [OUT; WIDTH];
            for r in 0..WIDTH {
                let x = ((lx - ox[r]) * ix[r], (hx - ox[r]) * ix[r]);
                let y = ((ly - oy[r]) * iy[r], (hy - oy[r]) * iy[r]);
                let z = ((lz - oz[r]) * iz[r], (hz - oz[r]) * iz[r]);
                let t_near = max(max(min(x.0, x.1), min(y.0, y.1)), max(min(z.0, z.1), 0.0));
                let t_far = min(
                    min(min(max(x.0, x.1), max(y.0, y.1)), max(z.0, z.1))
                        * super::float::ROBUST_EXIT,
                    closest[r],
                );
                // `aabb4`'s `near <= far`, and the `t < hit.t` with which `traverse_wide`
                // keeps an entered child, for the rays that entered this node.
                let enters = t_near <= t_far && t_near < closest[r] && entry[r] < OUT;
                near[r] = if enters { t_near } else { OUT };
            }
            near
        };
        // The four children written out, so that each one's lanes stay in registers for
        // the minimum below (a loop over the slots kept them in memory).
        let near = [child(0), child(1), child(2), child(3)];
        // The nearest as a tree of minima, three steps deep (a fold over the lanes was a
        // chain of eight dependent steps, the loop's costliest instructions).
        let key = near.map(|v| {
            let half = [
                min(v[0], v[4]),
                min(v[1], v[5]),
                min(v[2], v[6]),
                min(v[3], v[7]),
            ];
            min(min(half[0], half[2]), min(half[1], half[3]))
        });
        let entered = key.map(|t| t < OUT);
        let mut order = [0u8; 4];
        let m = super::traverse::visit_order(&key, &entered, &mut order);
        // Leaves first, nearest first, by the rays that entered each before their closest
        // hit: their triangles tested against those rays at once where the rays share
        // the triangle test's axis permutation, else each ray's leaf on its own.
        for &k in &order[..m] {
            let k = k as usize & 3;
            if n.count[k] > 0 {
                let leaf = (n.child[k], n.count[k]);
                let mut lanes = 0u32;
                for r in 0..WIDTH {
                    lanes |= ((near[k][r] < closest[r]) as u32) << r;
                }
                match &sheared {
                    Some(sheared) => {
                        leaf_lanes::<ANY_HIT>(scene, leaf, rays, (&o, &shear, sheared), lanes, hits)
                    }
                    None => {
                        for r in (0..WIDTH).filter(|r| lanes >> r & 1 == 1) {
                            let (o, d) = (rays[r].origin, rays[r].dir);
                            let top = (NO_INSTANCE, 0.0);
                            intersect_leaf(
                                scene,
                                leaf,
                                o,
                                d,
                                &shear[r],
                                ANY_HIT,
                                top,
                                &mut hits[r],
                            );
                        }
                    }
                }
                closest = limits(hits);
            }
        }
        // Interior children, farthest first onto the stack; the nearest visited next,
        // by the rays that enter it before their closest hit found since.
        let mut nearest: Option<(u32, Lanes)> = None;
        for &k in order[..m].iter().rev() {
            let k = k as usize & 3;
            if n.count[k] == 0 {
                if let Some(e) = nearest {
                    stack.push(e);
                }
                nearest = Some((n.child[k], near[k]));
            }
        }
        (node, entry) = match nearest.and_then(|(c, t)| before(&t, &closest).map(|t| (c, t))) {
            Some(next) => next,
            None => loop {
                match stack.pop() {
                    Some((c, t)) => {
                        if let Some(t) = before(&t, &closest) {
                            break (c, t);
                        }
                    }
                    None => return,
                }
            },
        };
    }
}

/// The entry distances `t` of the rays that enter a node before `closest`, their
/// closest hits (`OUT` for the others), or `None` where no ray does.
#[inline(always)]
fn before(t: &Lanes, closest: &Lanes) -> Option<Lanes> {
    let mut kept = [OUT; WIDTH];
    let mut any = false;
    for r in 0..WIDTH {
        let keep = t[r] < closest[r];
        kept[r] = if keep { t[r] } else { OUT };
        any |= keep;
    }
    any.then_some(kept)
}

/// The primitives `first .. first + count` of a leaf against the rays of `lanes` (a bit
/// each), in order, each ray from its hit in `hits`: `intersect_leaf` for each ray, with
/// each triangle tested against all of them at once (`triangle_sheared_lanes`, the same
/// bits as the lone ray's test). A shadow ray's lane stops at its first hit, as the lone
/// ray's loop returns there.
#[inline(always)]
fn leaf_lanes<const ANY_HIT: bool>(
    scene: &FlatScene,
    (first, count): (u32, u32),
    rays: &[Ray; WIDTH],
    (o_lanes, shear, sheared): (&[Lanes; 3], &[RayShear; WIDTH], &ShearedLanes<WIDTH>),
    lanes: u32,
    hits: &mut [Hit; WIDTH],
) {
    let each = |mask: u32| (0..WIDTH).filter(move |r| mask >> r & 1 == 1);
    for i in first..first + count {
        let p = &scene.prims[i as usize];
        // A lane that takes no part, or a shadow ray that is done, looks nowhere.
        let tmax: Lanes = std::array::from_fn(|r| match lanes >> r & 1 {
            1 => limit(&hits[r], ANY_HIT),
            _ => -1.0,
        });
        if p.kind == gt::PRIM_SPHERE {
            for r in each(lanes) {
                if let Some(h) = sphere_hit(p, i, rays[r].origin, rays[r].dir, tmax[r]) {
                    hits[r] = h;
                }
            }
            continue;
        }
        if p.kind != gt::PRIM_TRIANGLE {
            // An instance: its bottom level, traversed ray by ray.
            for r in each(lanes).filter(|&r| tmax[r] >= 0.0) {
                let (o, d) = (rays[r].origin, rays[r].dir);
                intersect_prim(scene, i, o, d, &shear[r], ANY_HIT, &mut hits[r]);
            }
            continue;
        }
        let (a, b, c) = (v3(p.p0), v3(p.p1), v3(p.p2));
        let ([t, u, v], sure, unsure) =
            intersect::triangle_sheared_lanes(o_lanes, sheared, a, b, c, &tmax);
        for r in each(sure | unsure) {
            let (o, d) = (rays[r].origin, rays[r].dir);
            let found = match sure >> r & 1 {
                1 => Some((t[r], u[r], v[r])),
                _ => intersect::triangle_sheared(o, &shear[r], a, b, c, tmax[r]),
            };
            if let Some(h) = found.filter(|h| surface_stays(scene, i, p, d, h, ANY_HIT)) {
                hits[r] = triangle_hit(i, h, NO_INSTANCE);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{frame_constants, RenderSettings};
    use crate::rng::random;
    use crate::scene::builtin;
    use crate::scene::flatten::FlatScene;
    use glam::Vec3;

    use super::super::float::v3;
    use super::super::traverse::{
        intersect_planes, no_hit, tests as scenes, trace_ray, trace_rays, HIT_PLANE, NO_HIT,
    };

    /// A hit's every field, bit for bit.
    fn bits(h: &Hit) -> [u32; 6] {
        let b = |x: R| x.to_bits() as u32;
        [b(h.t), h.index, h.kind, b(h.u), b(h.v), h.instance]
    }

    /// The scenes: triangles and spheres over a plane; the Cornell box (axis-aligned walls,
    /// where slab tests meet faces exactly); spheres over a plane; instanced meshes.
    fn scenes() -> Vec<(&'static str, FlatScene)> {
        let flat = |s| FlatScene::from_scene(&s).unwrap();
        // The soup seen from beside its box, above its plane.
        let mut soup = scenes::soup(21);
        (soup.camera.eye, soup.camera.center) = (Vec3::new(5.0, 5.0, -12.0), Vec3::splat(5.0));
        vec![
            ("soup", soup),
            ("cornell", flat(builtin::cornell())),
            ("spheres", flat(builtin::spheres())),
            ("instances", flat(builtin::instances_scene())),
        ]
    }

    /// Compares `got` with each ray's lone hit. For a closest-hit ray the two may differ
    /// only between two primitives hit at the same distance (see the module's
    /// documentation), which must be rare; every other hit must be the lone ray's bit for
    /// bit. A shadow ray must be blocked where it is alone, by something before its
    /// `tmax`, and where it is not, find the lone ray's nothing. Returns the rays that hit
    /// something in the tree.
    fn check(
        name: &str,
        scene: &FlatScene,
        pc: &crate::gpu_types::PushConstants,
        rays: &[Ray],
        got: &[Hit],
    ) -> usize {
        let mut ties = 0;
        let mut hits = 0;
        for (i, (r, g)) in rays.iter().zip(got).enumerate() {
            let alone = trace_ray(scene, pc, r.origin, r.dir, r.tmax, r.any_hit);
            let found = alone.index != NO_HIT;
            if r.any_hit && found {
                assert!(
                    g.index != NO_HIT,
                    "{name}: shadow ray {i} not blocked: {g:?}"
                );
                assert!(g.t > 0.0 && g.t < r.tmax, "{name}: shadow ray {i}: {g:?}");
            } else if (g.index, g.instance) != (alone.index, alone.instance) && found {
                assert_eq!(
                    g.t.to_bits(),
                    alone.t.to_bits(),
                    "{name}: ray {i}: {g:?} alone {alone:?}"
                );
                ties += 1;
            } else {
                assert_eq!(
                    bits(g),
                    bits(&alone),
                    "{name}: ray {i}: {g:?} alone {alone:?}"
                );
            }
            hits += (found && alone.kind != HIT_PLANE) as usize;
        }
        assert!(
            ties * 1000 <= rays.len(),
            "{name}: {ties} equally distant hits differ"
        );
        hits
    }

    /// Packets of eight find each ray's lone hit: over the view rays of each scene
    /// (neighbouring camera rays, the rays packets are for), over incoherent ones, eight
    /// rays from one point in random directions and eight from random points, whose paths
    /// through the tree part at once, and over shadow rays from the view rays' hits
    /// towards a point above the scene. A ray left out of the packet keeps the hit it
    /// came with. Through `trace` itself and through `trace_rays`, which chooses packets.
    #[test]
    fn packets_find_what_lone_rays_find() {
        for (name, mut scene) in scenes() {
            let wide = crate::bvh::BvhLayout::Wide;
            assert_eq!(scene.set_bvh(wide), wide, "{name}: no wide tree");
            let settings = RenderSettings {
                width: 96,
                height: 64,
                ..Default::default()
            };
            let pc = frame_constants(&scene, &settings).unwrap();
            let ortho = scene.camera.ortho_half_height.is_some();
            let ray = |(origin, dir): (V3, V3)| Ray {
                origin,
                dir,
                tmax: intersect::INF,
                any_hit: false,
            };
            let view: Vec<Ray> = (0..pc.height)
                .flat_map(|y| (0..pc.width).map(move |x| (x, y)))
                .map(|(x, y)| ray(super::super::sample_ray(&pc, ortho, x, y, 0)))
                .collect();
            let b = &scene.nodes[0];
            let (lo, hi) = (Vec3::from(b.bmin), Vec3::from(b.bmax));
            let scattered: Vec<Ray> = (0..4000u32)
                .map(|i| {
                    let r = |d| random(53, i, 0, d);
                    // Eight from one point, then eight from eight points.
                    let p = if i % 16 < 8 { i / 8 } else { i };
                    let at = |d| random(54, p, 0, d);
                    let o = lo + (hi - lo) * (Vec3::new(at(0), at(1), at(2)) * 1.4 - 0.2);
                    let d = Vec3::new(r(3) - 0.5, r(4) - 0.5, r(5) - 0.5).normalize();
                    let mut q = ray((v3(o.to_array()), v3(d.to_array())));
                    if i % 11 == 0 {
                        q.tmax = (r(6) * (hi - lo).length()) as R;
                    }
                    q
                })
                .collect();
            // From just before each view ray's hit (the model's own surfaces, as a
            // shading point's shadow ray leaves them) towards a point above the scene.
            let light = v3(((lo + hi) * 0.5 + Vec3::Y * (hi - lo).length()).to_array());
            let shadow: Vec<Ray> = view
                .iter()
                .map(|r| {
                    let t = trace_ray(&scene, &pc, r.origin, r.dir, r.tmax, false).t;
                    let o = r.origin + r.dir * (t.min(50.0) * 0.999);
                    let to = light - o;
                    Ray {
                        origin: o,
                        dir: to.normalize(),
                        tmax: to.length(),
                        any_hit: true,
                    }
                })
                .collect();
            for (set, rays) in [
                ("view", &view),
                ("scattered", &scattered),
                ("shadow", &shadow),
            ] {
                let name = format!("{name}, {set} rays");
                let mut got = Vec::new();
                for (p, eight) in rays.chunks_exact(WIDTH).enumerate() {
                    let eight: &[Ray; WIDTH] = eight.try_into().unwrap();
                    assert!(packable(eight), "{name}: packet {p}");
                    // Every packet but one in five with all its rays.
                    let takes_part = match p % 5 {
                        0 => (random(55, p as u32, 0, 0) * 256.0) as u32,
                        _ => 0xff,
                    };
                    let mut hits = eight.map(|r| {
                        let mut hit = no_hit(r.tmax);
                        intersect_planes(&scene, &pc, r.origin, r.dir, r.any_hit, &mut hit);
                        hit
                    });
                    let before = hits;
                    trace(&scene, eight, takes_part, &mut hits);
                    for k in (0..WIDTH).filter(|k| takes_part >> k & 1 == 0) {
                        assert_eq!(bits(&hits[k]), bits(&before[k]), "{name}: left out");
                        let r = &eight[k];
                        hits[k] = trace_ray(&scene, &pc, r.origin, r.dir, r.tmax, r.any_hit);
                    }
                    got.extend(hits);
                }
                let rays = &rays[..got.len()];
                let hits = check(&name, &scene, &pc, rays, &got);
                // Enough rays must reach the tree's primitives, and not all of them.
                assert!(
                    hits > rays.len() / 20 && hits < rays.len(),
                    "{name}: {hits} hits"
                );
                let mut chosen = Vec::new();
                trace_rays(&scene, &pc, rays, |i, h| {
                    assert_eq!(i, chosen.len());
                    chosen.push(h)
                });
                check(&format!("{name}, trace_rays"), &scene, &pc, rays, &chosen);
            }
        }
    }
}
