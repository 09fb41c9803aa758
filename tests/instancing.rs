//! Instancing (two-level BVH): the same image as the flattened scene, memory that
//! scales with the unique geometry, and GPU == CPU (validation layer on).
mod common;

use ashray::render::gpu::GpuRenderer;
use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::{builtin, flatten::FlatScene};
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
    // Metric: the foundation's (≥ 99.5 % of pixels within 2/255, mean < 0.5/255): the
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
