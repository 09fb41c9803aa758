//! The auxiliary outputs of one pixel, `write_aovs` of `shaders/lib/aov.glsl` (comments
//! there and in `render::aov` give the conventions): the pixel-centre camera ray's
//! first hit, in the flattened scene's coordinates. Compiled in the f32 reference
//! only: AOVs are the f32 renderer's values.
use super::float::{v3, R, V2, V3};
use super::intersect::INF;
use super::maps::{apply_maps, camera_cone};
use super::render::camera_ray;
use super::shade::surface_point;
use super::traverse::{trace_ray, Hit, HIT_PLANE, NO_HIT, NO_INSTANCE};
use crate::gpu_types::{AovTexel, PushConstants};
use crate::scene::flatten::FlatScene;

/// The camera ray through the centre of pixel (x, y): `sample_ray`'s ray at jitter
/// (0.5, 0.5).
pub fn pixel_centre_ray(scene: &FlatScene, pc: &PushConstants, x: u32, y: u32) -> (V3, V3) {
    let ortho = scene.camera.ortho_half_height.is_some();
    camera_ray(pc, ortho, V2::new(x as R, y as R) + V2::splat(0.5))
}

/// The object id of a hit (`hit_object` in aov.glsl).
pub fn hit_object(scene: &FlatScene, hit: &Hit) -> u32 {
    if hit.kind == HIT_PLANE {
        scene.planes[hit.index as usize].object
    } else if hit.instance != NO_INSTANCE {
        scene.instances[hit.instance as usize].object
    } else {
        scene.prims[hit.index as usize].object
    }
}

/// Pixel (x, y)'s auxiliary outputs.
pub fn pixel_aovs(scene: &FlatScene, pc: &PushConstants, x: u32, y: u32) -> AovTexel {
    let (o, d) = pixel_centre_ray(scene, pc, x, y);
    let hit = trace_ray(scene, pc, o, d, INF, false);
    if hit.index == NO_HIT {
        return AovTexel {
            depth: f32::INFINITY,
            distance: f32::INFINITY,
            ..Default::default()
        };
    }
    let mut s = surface_point(scene, o, d, &hit);
    let mut m = scene.materials[s.material as usize];
    let (cone0, spread) = camera_cone(scene, pc);
    let albedo = apply_maps(scene, &mut s, &mut m, &hit, d, cone0 + spread * hit.t);
    let depth = if scene.camera.ortho_half_height.is_some() {
        hit.t
    } else {
        hit.t * d.dot(-v3(pc.w))
    };
    AovTexel {
        position: s.p.to_array(),
        depth,
        normal: s.ns.to_array(),
        distance: hit.t,
        albedo,
        instance: hit_object(scene, &hit),
        material: s.material + 1,
        _pad: [0; 3],
    }
}
