//! The ray-set kernel (`shaders/rays.comp`) against the CPU reference's `trace_ray`, and
//! against itself with the same rays in other places of the set.
//!
//! rays.comp answers the rays that miss the scene's box before it traces the others,
//! and each invocation traces the rays it keeps one after another: neither may change
//! what a ray hits. Metrics:
//! - against the CPU: the same primitive (or the same miss) for ≥ 99.5 % of the rays,
//!   and where both hit the same primitive, t within 1e-5 relative. The budget is the
//!   GPU tests' usual one for rays that graze an edge or a silhouette, where the two
//!   paths may round differently (tests/gpu_vs_cpu.rs); a ray wrongly set aside as a miss
//!   is not near an edge, and a test of the first pass that erred would lose whole runs
//!   of rays.
//! - against itself: bit for bit. A ray's hit must not depend on which invocation traced
//!   it, with which neighbours, nor on whether the pipeline compiles in the spawn point
//!   (only where a ray asks for it) or every scene feature (the full pipeline).
//!
//! Validation layer on throughout.
mod common;

use ashray::bvh::BvhLayout;
use ashray::gpu_types::{QueryHit, QueryRay, QUERY_ANY_HIT, QUERY_SPAWN};
use ashray::render::cpu::traverse;
use ashray::render::gpu::GpuRenderer;
use ashray::render::{frame_constants, RenderSettings};
use ashray::scene::{builtin, flatten::FlatScene, Scene};
use common::*;
use glam::Vec3;

/// 1003 rays from the camera (no multiple of an invocation's share of rays nor of a
/// workgroup's): a fan a little wider than its view, so that rays miss the scene, every
/// seventh stopped short of the scene by its tmax, every fifth a shadow ray (any hit),
/// every third asking for its spawn point.
fn mixed_rays(flat: &FlatScene) -> Vec<QueryRay> {
    let eye = flat.camera.eye;
    let ahead = (flat.camera.center - eye).normalize();
    let side = ahead.cross(Vec3::Y).normalize();
    let up = side.cross(ahead);
    // A little wider than the camera's view.
    let spread = (flat.camera.fovy_deg.to_radians() / 2.0).tan() * 1.5;
    (0..1003u32)
        .map(|i| {
            let a = (i % 59) as f32 / 58.0 * 2.0 - 1.0;
            let b = (i / 59) as f32 / 16.0 * 2.0 - 1.0;
            let dir = (ahead + (side * (1.4 * a) + up * b) * spread).normalize();
            let mut flags = 0;
            if i % 5 == 0 {
                flags |= QUERY_ANY_HIT;
            }
            if i % 3 == 0 {
                flags |= QUERY_SPAWN;
            }
            let tmax = match i % 7 {
                0 => 1e-3,
                _ => f32::MAX,
            };
            QueryRay {
                origin: eye.to_array(),
                tmax,
                dir: dir.to_array(),
                flags,
            }
        })
        .collect()
}

fn bits(hits: &[QueryHit]) -> &[u8] {
    bytemuck::cast_slice(hits)
}

#[test]
fn ray_sets_hit_what_the_cpu_hits_whatever_their_order() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut culled = 0;
    // Triangles, spheres, instanced meshes, each without planes (the first pass sets
    // rays aside), and the spheres on their ground plane (every ray may hit the plane:
    // nothing is set aside).
    let without_planes = |name| {
        let mut s = builtin::by_name(name).unwrap();
        s.planes.clear();
        (format!("{name} without planes"), s)
    };
    let scenes = [
        without_planes("icosphere"),
        without_planes("spheres"),
        without_planes("instances"),
        ("spheres".to_string(), builtin::by_name("spheres").unwrap()),
    ];
    for (name, scene) in &scenes {
        for layout in [BvhLayout::Binary, BvhLayout::Wide] {
            let mut flat = FlatScene::from_scene(scene).unwrap();
            flat.set_bvh(layout);
            let tag = format!("{name} {layout:?}");
            let rays = mixed_rays(&flat);
            let pc = frame_constants(&flat, &RenderSettings::default()).unwrap();
            let cpu: Vec<traverse::Hit> = rays
                .iter()
                .map(|r| {
                    let any = r.flags & QUERY_ANY_HIT != 0;
                    traverse::trace_ray(&flat, &pc, r.origin.into(), r.dir.into(), r.tmax, any)
                })
                .collect();
            let hits = cpu.iter().filter(|h| h.index != traverse::NO_HIT).count();
            assert!(
                hits >= 50 && hits + 50 <= rays.len(),
                "{tag}: {hits} of {} rays hit: not a mixed set",
                rays.len()
            );
            if flat.planes.is_empty() {
                culled += rays.len() - hits;
            }

            // The full pipeline (every feature compiled in) and the timing path's (the
            // scene's own, spawn code only where a ray asks for it).
            let full = gpu.trace_rays(&flat, &rays).unwrap();
            let (timed, _) = gpu.time_rays(&flat, &rays, 1).unwrap();
            assert!(
                bits(&full) == bits(&timed),
                "{tag}: full and specialised pipelines differ"
            );

            let agree = full
                .iter()
                .zip(&cpu)
                .filter(|(g, c)| {
                    let g_hit = g.t >= 0.0;
                    let c_hit = c.index != traverse::NO_HIT;
                    g_hit == c_hit
                        && (!g_hit || (g.index == c.index && (g.t - c.t).abs() <= 1e-5 * c.t.abs()))
                })
                .count();
            assert!(
                agree * 1000 >= rays.len() * 995,
                "{tag}: {agree} of {} rays agree with the CPU reference",
                rays.len()
            );

            // Without any spawn request: the same hits, and zero points and normals.
            let plain: Vec<QueryRay> = rays
                .iter()
                .map(|r| QueryRay {
                    flags: r.flags & !QUERY_SPAWN,
                    ..*r
                })
                .collect();
            let (no_spawn, _) = gpu.time_rays(&flat, &plain, 1).unwrap();
            for (k, (a, b)) in full.iter().zip(&no_spawn).enumerate() {
                assert_eq!(
                    (a.t.to_bits(), a.index),
                    (b.t.to_bits(), b.index),
                    "{tag}: ray {k}"
                );
                assert_eq!((b.point, b.normal), ([0.0; 3], [0.0; 3]), "{tag}: ray {k}");
            }

            // The same rays in reverse order, and after 5 more rays (every ray then
            // falls to another invocation, among other neighbours).
            let mut reversed = rays.clone();
            reversed.reverse();
            let (mut back, _) = gpu.time_rays(&flat, &reversed, 1).unwrap();
            back.reverse();
            assert!(bits(&back) == bits(&timed), "{tag}: reversed set differs");
            let away = QueryRay {
                dir: (-(flat.camera.center - flat.camera.eye).normalize()).to_array(),
                ..rays[1]
            };
            let shifted: Vec<QueryRay> = std::iter::repeat_n(away, 5)
                .chain(rays.iter().copied())
                .collect();
            let (moved, _) = gpu.time_rays(&flat, &shifted, 1).unwrap();
            assert!(
                bits(&moved[5..]) == bits(&timed),
                "{tag}: shifted set differs"
            );
        }
    }
    drop(gpu);
    assert_clean(&messages);
    // The first pass had rays to set aside.
    assert!(
        culled > 500,
        "only {culled} rays missed a scene without planes"
    );
}

/// A floor of 4 × 4 quads in the plane z = 0, over x in [−1, 0] and y in [0, 1], so that
/// boxes of the tree end exactly at x = 0 and x = −1.
fn tiled_floor() -> Scene {
    let v = Vec3::new;
    let mut scene = builtin::by_name("icosphere").unwrap();
    scene.meshes = (0..16)
        .map(|k| {
            let (x, y) = ((k % 4) as f32 * 0.25 - 1.0, (k / 4) as f32 * 0.25);
            builtin::quad(
                v(x, y, 0.0),
                v(x + 0.25, y, 0.0),
                v(x + 0.25, y + 0.25, 0.0),
                v(x, y + 0.25, 0.0),
                0,
            )
        })
        .collect();
    scene
}

/// Rays straight down onto the tiled floor (x and y parallel to the axes: direction
/// components 0, and ±2^-100 below the slab test's 2^-80), from origins on the faces of
/// the tree's boxes and next to them: x = 0, −2^-100 (inside the boxes that end at 0,
/// 2^-100 from their face), −1 and just outside, and y on and between the tiles' edges.
/// The slab test must know each such ray is within the slab: the scaled distances to the
/// near face (2^-100 · 2^80) would otherwise end the slab at t = 2^-20, before the floor.
/// Some rays lean a little, so that not every ray of the set is parallel to an axis.
fn axis_parallel_rays() -> Vec<QueryRay> {
    let tiny = 2f32.powi(-100);
    let xs = [0.0, -tiny, -0.3, -0.5, -1.0, -1.0 - 1e-7, -2.0 * tiny, tiny];
    let ys = [0.0, tiny, 0.25, 0.4, 0.5, 1.0, 1.0 - 6e-8];
    let dirs = [[0.0, 0.0, -1.0], [-0.0, tiny, -1.0], [0.01, 0.02, -1.0]];
    let mut rays = Vec::new();
    for (k, dir) in dirs.iter().enumerate() {
        for &x in &xs {
            for &y in &ys {
                rays.push(QueryRay {
                    origin: [x, y, 5.0],
                    tmax: f32::MAX,
                    dir: *dir,
                    flags: if k == 1 { QUERY_ANY_HIT } else { 0 },
                });
            }
        }
    }
    rays
}

#[test]
fn rays_parallel_to_an_axis_hit_the_faces_of_boxes_they_run_along() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let rays = axis_parallel_rays();
    for layout in [BvhLayout::Binary, BvhLayout::Wide] {
        let mut flat = FlatScene::from_scene(&tiled_floor()).unwrap();
        flat.set_bvh(layout);
        assert!(flat.nodes.len() > 3, "{layout:?}: the floor is one leaf");
        let pc = frame_constants(&flat, &RenderSettings::default()).unwrap();
        let full = gpu.trace_rays(&flat, &rays).unwrap();
        let (timed, _) = gpu.time_rays(&flat, &rays, 1).unwrap();
        let mut hits = 0;
        for (k, (r, (g, t))) in rays.iter().zip(full.iter().zip(&timed)).enumerate() {
            let any = r.flags & QUERY_ANY_HIT != 0;
            let c = traverse::trace_ray(&flat, &pc, r.origin.into(), r.dir.into(), r.tmax, any);
            let what = format!("{layout:?}: ray {k} from {:?} along {:?}", r.origin, r.dir);
            // Every ray straight down from over the floor (its edges included) hits it.
            let over = (-1.0..=0.0).contains(&r.origin[0]) && (0.0..=1.0).contains(&r.origin[1]);
            if r.dir == [0.0, 0.0, -1.0] {
                assert_eq!(
                    c.index != traverse::NO_HIT,
                    over,
                    "{what}: the CPU reference"
                );
            }
            assert_eq!(
                (g.index, g.t >= 0.0),
                (c.index, c.index != traverse::NO_HIT),
                "{what}: the full pipeline against the CPU reference"
            );
            if g.t >= 0.0 {
                assert!(
                    (g.t - c.t).abs() <= 1e-5 * c.t,
                    "{what}: t {} against {}",
                    g.t,
                    c.t
                );
                hits += 1;
            }
            assert_eq!(
                (g.t.to_bits(), g.index),
                (t.t.to_bits(), t.index),
                "{what}: full and specialised pipelines differ"
            );
        }
        assert!(hits * 2 > rays.len(), "{layout:?}: only {hits} hits");
    }
    drop(gpu);
    assert_clean(&messages);
}

/// A ray with an infinite or NaN component, in its origin or its direction, ends and hits
/// nothing, in both layouts, in the full pipeline and the specialised one, on triangles and
/// on instanced meshes. Its slab tests compare NaNs: in the wide layout, on a GPU whose
/// `min` and `max` drop a NaN operand, it can enter a node's empty slots, whose child is
/// the root, and loop for ever; lavapipe's binary layout found such a ray a hit at t = 0
/// on the instanced scene. `trace_from` (lib/bvh.glsl) turns such rays away.
#[test]
fn rays_with_infinite_or_nan_components_end_and_hit_nothing() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    for name in ["icosphere", "instances"] {
        let mut scene = builtin::by_name(name).unwrap();
        scene.planes.clear();
        for layout in [BvhLayout::Binary, BvhLayout::Wide] {
            let mut flat = FlatScene::from_scene(&scene).unwrap();
            assert_eq!(flat.set_bvh(layout), layout);
            // Every fifth ray of the mixed set as it is (most of them hit), the others
            // with one component made infinite or NaN.
            let rays: Vec<QueryRay> = mixed_rays(&flat)
                .into_iter()
                .enumerate()
                .map(|(i, mut r)| {
                    let bad = [f32::INFINITY, f32::NEG_INFINITY, f32::NAN][i / 5 % 3];
                    match i % 5 {
                        0 => {}
                        1 | 2 => r.origin[i / 15 % 3] = bad,
                        _ => r.dir[i / 15 % 3] = bad,
                    }
                    r
                })
                .collect();
            let full = gpu.trace_rays(&flat, &rays).unwrap();
            let (timed, _) = gpu.time_rays(&flat, &rays, 1).unwrap();
            let mut hits = 0;
            for (k, (r, (g, t))) in rays.iter().zip(full.iter().zip(&timed)).enumerate() {
                let what = format!("{name} {layout:?}: ray {k} {r:?}");
                if k % 5 == 0 {
                    hits += (g.t >= 0.0) as usize;
                } else {
                    // A miss: t = −1 and no primitive.
                    let miss = |h: &QueryHit| h.t == -1.0 && h.index == traverse::NO_HIT;
                    assert!(miss(g), "{what}: the full pipeline hits {g:?}");
                    assert!(miss(t), "{what}: the specialised pipeline hits {t:?}");
                }
            }
            assert!(
                hits >= 20,
                "{name} {layout:?}: {hits} of the finite rays hit"
            );
        }
    }
    drop(gpu);
    assert_clean(&messages);
}
