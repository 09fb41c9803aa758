//! The stability report's bounds, asserted. The same cases and bounds as
//! `ashray stability` (which runs them at larger sizes); see src/stability/.
mod common;

use ashray::render::gpu::GpuRenderer;
use ashray::stability::{images, markdown, rays, Outcome};
use common::*;

fn assert_all_pass(outcomes: &[Outcome]) {
    let table = markdown(outcomes);
    println!("{table}");
    let failed: Vec<&Outcome> = outcomes.iter().filter(|o| !o.pass).collect();
    assert!(failed.is_empty(), "cases out of bounds:\n{table}");
}

#[test]
fn ray_sets_meet_their_bounds_on_gpu_and_cpu() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let outcomes = rays::all(Some(&gpu), true);
    drop(gpu);
    assert_clean(&messages);
    assert!(outcomes.iter().any(|o| o.name.contains("GPU")));
    assert_all_pass(&outcomes);
}

#[test]
fn scene_cases_meet_their_bounds_on_gpu_and_cpu() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let runner = images::Runner {
        gpu: Some(&gpu),
        quick: true,
        full: false,
    };
    let outcomes = images::all(&runner);
    drop(gpu);
    assert_clean(&messages);
    assert_all_pass(&outcomes);
}

#[test]
fn ray_sets_larger_than_one_dispatch_go_in_chunks_with_the_same_hits() {
    // The device's limits (group count, storage-buffer range) cap one dispatch; a set
    // beyond them is traced in chunks. Lowering the cap runs that path on a small set:
    // 1000 rays in chunks of 64 (a partial last chunk included) must hit exactly what
    // one dispatch hits, ray for ray.
    use ashray::gpu_types::QueryRay;
    use ashray::scene::{builtin, flatten::FlatScene};
    let (ctx, messages) = validated_context();
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    let flat = FlatScene::from_scene(&builtin::by_name("icosphere").unwrap()).unwrap();
    let cam = flat.camera.eye;
    let rays: Vec<QueryRay> = (0..1000)
        .map(|i| {
            let a = i as f32 * 0.0061;
            let target = glam::Vec3::new(
                a.cos() * 0.9,
                (i as f32 / 1000.0) * 2.0 - 1.0,
                a.sin() * 0.9,
            );
            QueryRay {
                origin: cam.to_array(),
                tmax: f32::INFINITY,
                dir: (target - cam).normalize().to_array(),
                flags: 0,
            }
        })
        .collect();
    let whole = gpu.trace_rays(&flat, &rays).unwrap();
    gpu.max_queries_per_dispatch = 64;
    let chunked = gpu.trace_rays(&flat, &rays).unwrap();
    drop(gpu);
    assert_clean(&messages);
    let hits = whole.iter().filter(|h| h.t >= 0.0).count();
    assert!(
        hits > 100 && hits < 1000,
        "{hits} of 1000 rays hit: not a mixed set"
    );
    assert_eq!(whole.len(), rays.len());
    assert_eq!(whole, chunked);
}

#[test]
fn gltf_scenes_moved_or_scaled_by_their_root_node_render_as_at_the_origin() {
    // Case 12: translations of 1e5 to 1e7 along every axis and scales of 1e-4 to 1e4
    // through the root node: relMSE < 1e-4 against the file at the origin, GPU and CPU.
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let outcomes = ashray::stability::far_gltf::all(Some(&gpu), true, &out_dir()).unwrap();
    drop(gpu);
    assert_clean(&messages);
    assert_eq!(outcomes.len(), ashray::stability::far_gltf::MOVES.len());
    assert_all_pass(&outcomes);
}
