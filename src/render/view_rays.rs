//! The *view ray set* of a scene, the rays that traversal benchmarks trace
//! (`ashray bench --compare-embree`, `cargo bench --bench traverse`):
//! - one camera ray through every pixel centre of the view, in 8×8 pixel tiles (the
//!   renderer's workgroup shape; eight rays of one tile row make an Embree packet);
//! - then one shadow ray from every hit's spawn point to the scene's first light, where
//!   that light is on the side the camera ray arrived from (a renderer traces no others).
use glam::Vec2;
use rayon::prelude::*;

use crate::gpu_types::{self as gt, PushConstants, QueryRay};
use crate::render::cpu::single::{camera_ray, intersect, shade, traverse};
use crate::scene::flatten::FlatScene;

/// The rays of one view: primaries first, then the shadow rays.
pub struct RaySet {
    pub rays: Vec<QueryRay>,
    pub primaries: usize,
}

const TILE: u32 = 8;

/// The view ray set of `flat` at the size of `pc` (see the module's comment).
pub fn view_rays(flat: &FlatScene, pc: &PushConstants) -> RaySet {
    let ortho = flat.camera.ortho_half_height.is_some();
    let (w, h) = (pc.width, pc.height);
    let mut rays = Vec::with_capacity((w * h) as usize);
    for ty in (0..h).step_by(TILE as usize) {
        for tx in (0..w).step_by(TILE as usize) {
            for y in ty..(ty + TILE).min(h) {
                for x in tx..(tx + TILE).min(w) {
                    let (o, d) = camera_ray(pc, ortho, Vec2::new(x as f32, y as f32) + 0.5);
                    rays.push(QueryRay {
                        origin: o.to_array(),
                        tmax: f32::MAX,
                        dir: d.to_array(),
                        flags: 0,
                    });
                }
            }
        }
    }
    let primaries = rays.len();
    let light = flat.lights.first();
    let shadows: Vec<QueryRay> = rays
        .par_iter()
        .filter_map(|r| {
            let (o, d) = (r.origin.into(), r.dir.into());
            let hit = traverse::trace_ray(flat, pc, o, d, r.tmax, false);
            if hit.index == traverse::NO_HIT {
                return None;
            }
            let s = shade::surface_point(flat, o, d, &hit);
            let p = intersect::offset_ray(s.p, s.ng, s.err);
            // Towards the first light; a scene without one gets rays back to the eye.
            let (dir, tmax) = match light {
                Some(l) if l.kind == gt::LIGHT_DIRECTIONAL => (l.position.into(), f32::MAX),
                Some(l) => {
                    let to = glam::Vec3::from(l.position) - p;
                    (to.normalize(), to.length())
                }
                None => {
                    let to = glam::Vec3::from(pc.eye) - p;
                    (to.normalize(), to.length())
                }
            };
            // Only towards a light on the side the ray arrived from (s.ng faces the
            // ray), as a renderer traces them: the rest shade to zero anyway.
            let lit = s.ng.dot(dir) > 0.0;
            (lit && dir.is_finite() && tmax > 0.0).then_some(QueryRay {
                origin: p.to_array(),
                tmax,
                dir: dir.to_array(),
                flags: gt::QUERY_ANY_HIT,
            })
        })
        .collect();
    rays.extend(shadows);
    RaySet { rays, primaries }
}
