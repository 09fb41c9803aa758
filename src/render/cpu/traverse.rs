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
    let mut stack_node = [0u32; BVH_STACK_SIZE];
    let mut stack_t = [0f32; BVH_STACK_SIZE];
    let mut sp = 0usize;
    if intersect::aabb(v3(nodes[0].bmin), v3(nodes[0].bmax), o, inv_d, hit.t).is_none() {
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
            let hl = intersect::aabb(v3(nl.bmin), v3(nl.bmax), o, inv_d, hit.t);
            let hr = intersect::aabb(v3(nr.bmin), v3(nr.bmax), o, inv_d, hit.t);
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
