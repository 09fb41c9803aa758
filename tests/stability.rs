//! The stability report's bounds, asserted (issue #6). The same cases and bounds as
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
