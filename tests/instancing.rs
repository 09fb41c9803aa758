//! Instancing (two-level BVH): the same image as the flattened scene, memory that
//! scales with the unique geometry, and GPU == CPU (validation layer on).
mod common;

use ashray::render::gpu::GpuRenderer;
use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::{
    builtin,
    flatten::{FlatScene, Reposed},
};
use common::*;

/// The built-in instances scene cut down to its first `n` instances per group.
fn first_instances(n: usize) -> ashray::scene::Scene {
    let mut s = builtin::instances_scene();
    for g in &mut s.instanced {
        g.transforms.truncate(n);
    }
    s
}

#[test]
fn instanced_and_flattened_scenes_render_the_same() {
    // Metric: the image-agreement one (≥ 99.5 % of pixels within 2/255, mean < 0.5/255): the
    // object-space transform rounds differently from pre-transformed vertices, so
    // silhouette pixels may flip, but nothing else may change. Mirrored instances (every
    // third) check that normals stay outward under a negative determinant.
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let scene = first_instances(300);
    let inst = FlatScene::from_scene(&scene).unwrap();
    let flat = FlatScene::from_scene(&scene.without_instancing()).unwrap();
    assert!(inst.features.instances && !flat.features.instances);
    let s = RenderSettings {
        width: 96,
        height: 64,
        spp: 2,
        ..Default::default()
    };
    let (a, sa, ra) = gpu.render(&inst, &s).unwrap();
    let (b, sb, _) = gpu.render(&flat, &s).unwrap();
    assert!(ra.specialization.instances);
    assert_agrees("instanced-vs-flat", &a, &b);
    assert_eq!(sa.rays.primary, sb.rays.primary);
    // And the CPU reference agrees with the GPU on the instanced scene.
    let (c, _) = render_cpu(&inst, &s).unwrap();
    assert_agrees("instanced-gpu-vs-cpu", &a, &c);
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn memory_scales_with_unique_geometry_not_instances() {
    let full = FlatScene::from_scene(&builtin::instances_scene()).unwrap();
    let instances = full.instances.len();
    assert_eq!(instances, 10_000);
    let unique = 3 * 320; // three materials × one 320-triangle icosphere
                          // One top-level entry per instance plus each unique triangle once.
    assert_eq!(full.prims.len(), unique + instances);
    // Flattened, 3.2 M triangles at 96 bytes (prim + normals) would be ~307 MB.
    let flattened_estimate = 3_200_000 * 96;
    assert!(
        full.gpu_bytes() * 50 < flattened_estimate,
        "{} bytes",
        full.gpu_bytes()
    );
    // Doubling the instances doubles the top level only: the per-instance cost is a
    // constant (entry + record + ~2 nodes), independent of the mesh.
    let small = FlatScene::from_scene(&first_instances(1000)).unwrap();
    let per_instance =
        (full.gpu_bytes() - small.gpu_bytes()) as f64 / (instances - small.instances.len()) as f64;
    assert!(per_instance < 300.0, "{per_instance} bytes per instance");
}

/// `scene` with every instance turned about its own Y axis and moved by up to
/// `reach` along X and Z (a different amount each), and its light turned a little:
/// what an animation frame changes.
fn moved(scene: &ashray::scene::Scene, reach: f32) -> ashray::scene::Scene {
    let mut s = scene.clone();
    let mut k = 0u32;
    for g in &mut s.instanced {
        for m in &mut g.transforms {
            let r = |d: u32| ashray::rng::random(0xa11, k, 0, d) * 2.0 - 1.0;
            let shift = glam::Vec3::new(r(0), 0.0, r(1)) * reach;
            *m = glam::Mat4::from_translation(shift) * *m * glam::Mat4::from_rotation_y(0.5);
            k += 1;
        }
    }
    for l in &mut s.lights {
        if let ashray::scene::Light::Directional { direction, .. } = l {
            *direction = (*direction + glam::Vec3::new(0.2, 0.0, 0.1)).normalize();
        }
    }
    s
}

/// Walks the top level (from the root, not into the meshes' BVHs) and checks that
/// every child lies inside its parent and every leaf's box holds its primitives'.
fn check_top_level(flat: &FlatScene, i: usize) -> ashray::bvh::Aabb {
    use ashray::bvh::Aabb;
    let n = flat.nodes[i];
    let node = Aabb {
        min: n.bmin.into(),
        max: n.bmax.into(),
    };
    let inner = if n.count > 0 {
        let first = n.right_or_first as usize;
        let mut b = Aabb::EMPTY;
        for p in &flat.prims[first..first + n.count as usize] {
            let pb = match p.kind {
                ashray::gpu_types::PRIM_INSTANCE => {
                    let inst = &flat.instances[p.material as usize];
                    let root = flat.nodes[inst.blas_root as usize];
                    let r = inst.object_to_world;
                    let m =
                        glam::Mat4::from_cols_array_2d(&[r[0], r[1], r[2], [0.0, 0.0, 0.0, 1.0]])
                            .transpose();
                    let corners: Vec<glam::Vec3> = (0..8)
                        .map(|k| {
                            let pick =
                                |bit: u32, lo: f32, hi: f32| if k & bit == 0 { lo } else { hi };
                            m.transform_point3(glam::Vec3::new(
                                pick(1, root.bmin[0], root.bmax[0]),
                                pick(2, root.bmin[1], root.bmax[1]),
                                pick(4, root.bmin[2], root.bmax[2]),
                            ))
                        })
                        .collect();
                    Aabb::from_points(&corners)
                }
                ashray::gpu_types::PRIM_SPHERE => {
                    let c = glam::Vec3::from(p.p0);
                    Aabb {
                        min: c - p.p1[0],
                        max: c + p.p1[0],
                    }
                }
                _ => Aabb::from_points(&[p.p0.into(), p.p1.into(), p.p2.into()]),
            };
            b = b.union(pb);
        }
        b
    } else {
        check_top_level(flat, i + 1).union(check_top_level(flat, n.right_or_first as usize))
    };
    assert!(
        node.contains(&inner),
        "node {i} does not hold what is under it"
    );
    node
}

#[test]
fn a_reposed_scene_renders_as_the_same_pose_built_anew() {
    // An animation frame moves instances and lights: `repose` refits the top-level
    // BVH (same nodes, new boxes) and the device's copy is updated in place. Metric:
    // the image equals, pixel for pixel, the one rendered from the same pose flattened
    // and uploaded anew (the same primitives and matrices are intersected; only the
    // top-level tree's shape differs), on the GPU and on the CPU reference.
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut scene = first_instances(300);
    // A sphere: a top-level primitive that stays where it is.
    scene.spheres.push(ashray::scene::Sphere {
        center: glam::Vec3::new(2.0, 1.0, 5.0),
        radius: 1.0,
        material: 2,
    });
    let s = RenderSettings {
        width: 96,
        height: 64,
        spp: 2,
        ..Default::default()
    };
    let mut flat = FlatScene::from_scene(&scene).unwrap();
    let built = flat.nodes.clone();
    let uploaded = gpu.upload(&flat, &s).unwrap();
    let (before, _, _) = gpu.render_uploaded(&flat, &s, &uploaded).unwrap();

    let pose = moved(&scene, 0.3);
    assert_eq!(flat.repose(&pose).unwrap(), Reposed::Refitted);
    // The same tree (topology and bottom levels), new top-level boxes.
    assert_eq!(flat.nodes.len(), built.len());
    let blas = flat.instances[0].blas_root as usize;
    assert_eq!(
        flat.nodes[blas..],
        built[blas..],
        "a mesh's own BVH changed"
    );
    assert!(flat.nodes[..blas]
        .iter()
        .zip(&built)
        .all(|(a, b)| (a.count, a.right_or_first) == (b.count, b.right_or_first)));
    assert_ne!(flat.nodes[..blas], built[..blas], "no box moved");
    check_top_level(&flat, 0);
    gpu.update_uploaded(&uploaded, &flat).unwrap();
    let (after, _, _) = gpu.render_uploaded(&flat, &s, &uploaded).unwrap();

    let fresh = FlatScene::from_scene(&pose).unwrap();
    assert_eq!(
        (flat.nodes[0].bmin, flat.nodes[0].bmax),
        (fresh.nodes[0].bmin, fresh.nodes[0].bmax),
        "the refitted root box is not the rebuilt one"
    );
    let (expected, _, _) = gpu.render(&fresh, &s).unwrap();
    let same = |name: &str, a: &ashray::render::Image, b: &ashray::render::Image| {
        if a.pixels != b.pixels {
            let dir = write_failure_images(name, a, b);
            panic!("{name}: the images differ; see {}", dir.display());
        }
    };
    same("repose-gpu", &after, &expected);
    assert_ne!(before.pixels, after.pixels, "the new pose does not show");
    let (cpu_after, _) = render_cpu(&flat, &s).unwrap();
    let (cpu_expected, _) = render_cpu(&fresh, &s).unwrap();
    same("repose-cpu", &cpu_after, &cpu_expected);

    // What a refit cannot serve asks for a rebuild: instances scattered far (the
    // refitted boxes would overlap everywhere), other geometry, another light count.
    let far = moved(&scene, 40.0);
    let mut f = FlatScene::from_scene(&scene).unwrap();
    assert!(matches!(f.repose(&far).unwrap(), Reposed::Rebuild(_)));
    let mut other = scene.clone();
    other.instanced[0].mesh.positions[0].x += 0.01;
    let mut f = FlatScene::from_scene(&scene).unwrap();
    assert!(matches!(f.repose(&other).unwrap(), Reposed::Rebuild(_)));
    let mut lit = scene.clone();
    lit.lights.push(ashray::scene::Light::Point {
        position: glam::Vec3::Y,
        color: glam::Vec3::ONE,
        intensity: 1.0,
        range: None,
    });
    let mut f = FlatScene::from_scene(&scene).unwrap();
    assert!(matches!(f.repose(&lit).unwrap(), Reposed::Rebuild(_)));
    drop(uploaded);
    drop(gpu);
    assert_clean(&messages);
}
