//! BVH traversal, the same algorithm as `shaders/lib/bvh.glsl`.
use glam::Vec3;

use super::intersect;
use crate::gpu_types::{self as gt, PushConstants};
use crate::scene::flatten::FlatScene;

pub const NO_HIT: u32 = u32::MAX;
pub const HIT_PLANE: u32 = 2;
const BVH_STACK_SIZE: usize = crate::bvh::MAX_DEPTH as usize;

#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub index: u32,
    pub kind: u32,
    pub u: f32,
    pub v: f32,
}

#[inline]
fn v3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

#[inline]
fn intersect_prim(scene: &FlatScene, i: u32, o: Vec3, d: Vec3, hit: &mut Hit) {
    let p = &scene.prims[i as usize];
    if p.kind == gt::PRIM_TRIANGLE {
        if let Some((t, u, v)) = intersect::triangle(o, d, v3(p.p0), v3(p.p1), v3(p.p2), hit.t) {
            *hit = Hit {
                t,
                index: i,
                kind: gt::PRIM_TRIANGLE,
                u,
                v,
            };
        }
    } else if let Some(t) = intersect::sphere(o, d, v3(p.p0), p.p1[0], hit.t) {
        *hit = Hit {
            t,
            index: i,
            kind: gt::PRIM_SPHERE,
            u: 0.0,
            v: 0.0,
        };
    }
}

/// Closest hit for `0 < t < tmax`; with `any_hit`, the first hit found.
pub fn trace_ray(
    scene: &FlatScene,
    pc: &PushConstants,
    o: Vec3,
    d: Vec3,
    tmax: f32,
    any_hit: bool,
) -> Hit {
    let mut hit = Hit {
        t: tmax,
        index: NO_HIT,
        kind: 0,
        u: 0.0,
        v: 0.0,
    };
    for (i, pl) in scene.planes.iter().enumerate().take(pc.num_planes as usize) {
        if let Some(t) = intersect::plane(o, d, v3(pl.normal), pl.offset, hit.t) {
            hit = Hit {
                t,
                index: i as u32,
                kind: HIT_PLANE,
                u: 0.0,
                v: 0.0,
            };
            if any_hit {
                return hit;
            }
        }
    }
    if pc.num_prims == 0 {
        return hit;
    }
    let nodes = &scene.nodes;
    let inv_d = intersect::safe_inverse(d);
    let par = intersect::parallel_axes(d);
    let mut stack_node = [0u32; BVH_STACK_SIZE];
    let mut stack_t = [0f32; BVH_STACK_SIZE];
    let mut sp = 0usize;
    if intersect::aabb(v3(nodes[0].bmin), v3(nodes[0].bmax), o, inv_d, par, hit.t).is_none() {
        return hit;
    }
    let mut node = 0u32;
    loop {
        let n = &nodes[node as usize];
        let mut descend = false;
        if n.count > 0 {
            for i in n.right_or_first..n.right_or_first + n.count {
                intersect_prim(scene, i, o, d, &mut hit);
                if any_hit && hit.index != NO_HIT {
                    return hit;
                }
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
                    stack_node[sp] = if left_first { r } else { l };
                    stack_t[sp] = if left_first { tr } else { tl };
                    sp += 1;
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
            let mut found = false;
            while sp > 0 {
                sp -= 1;
                if stack_t[sp] < hit.t {
                    node = stack_node[sp];
                    found = true;
                    break;
                }
            }
            if !found {
                break;
            }
        }
    }
    hit
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{frame_constants, RenderSettings};
    use crate::rng::random;
    use crate::scene::builtin::{diffuse, icosphere};
    use crate::scene::{Camera, Mesh, Plane, Scene, Sphere};

    /// Random triangles and spheres (plus a plane) in a 10³ box.
    fn soup(seed: u32) -> FlatScene {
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
            lights: vec![],
            background: Vec3::ZERO,
        };
        FlatScene::from_scene(&scene).unwrap()
    }

    fn brute_force(scene: &FlatScene, pc: &PushConstants, o: Vec3, d: Vec3) -> Hit {
        let mut hit = Hit {
            t: INF_T,
            index: NO_HIT,
            kind: 0,
            u: 0.0,
            v: 0.0,
        };
        for (i, pl) in scene.planes.iter().enumerate().take(pc.num_planes as usize) {
            if let Some(t) = intersect::plane(o, d, v3(pl.normal), pl.offset, hit.t) {
                hit = Hit {
                    t,
                    index: i as u32,
                    kind: HIT_PLANE,
                    u: 0.0,
                    v: 0.0,
                };
            }
        }
        for i in 0..scene.prims.len() as u32 {
            intersect_prim(scene, i, o, d, &mut hit);
        }
        hit
    }
    const INF_T: f32 = intersect::INF;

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
