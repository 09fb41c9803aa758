//! The path tracer (`--integrator path`) against closed forms, against the Whitted
//! integrator where the two must agree, and the GPU (lavapipe, validation on) against the
//! CPU reference.
//!
//! Metrics:
//! - Depth 0 (direct light only): the path tracer draws the same random numbers as
//!   Whitted's first vertex and weighs nothing by MIS there, so the images must be
//!   bit-identical, on each path.
//! - The furnace: a closed diffuse sphere of albedo ρ emitting E inside, seen from
//!   within: every path sees `L = E Σ ρᵏ = E/(1 − ρ)`, or `E(1 − ρ^(D+1))/(1 − ρ)` when
//!   paths are cut after D bounces. Without roulette every path would
//!   return exactly that; Russian roulette (from bounce 3, survival = throughput) is the
//!   only noise. At 4 spp and depth 64, on the GPU and the CPU: the image mean within
//!   1 %, and the mean of every 16×16 block within 5σ of L, σ the block's noise from
//!   the spread of the image's pixels — no part of the view is off.
//! - GPU against CPU: the tests' common sRGB metric (≥ 99.5 % of pixels within 2/255,
//!   mean under 0.5/255) and ray counts within 1 %.
mod common;

use ashray::gpu_types::{self as gt, Material};
use ashray::render::{render_cpu, Image, Integrator, RenderSettings};
use ashray::scene::camera::Camera;
use ashray::scene::{builtin, flatten::FlatScene, Scene, Sphere};
use common::*;
use glam::Vec3;

fn path(s: RenderSettings) -> RenderSettings {
    RenderSettings {
        integrator: Integrator::Path,
        ..s
    }
}

#[test]
fn at_depth_zero_the_path_tracer_is_whitted_bit_for_bit() {
    let paths = Paths::new();
    let mut checked = 0;
    for (name, _, make) in builtin::BUILTINS {
        let scene = make();
        let s = RenderSettings {
            width: 48,
            height: 36,
            spp: 3,
            max_depth: 0,
            light_samples: 3,
            ..Default::default()
        };
        let whitted = paths.both(&scene, &s);
        let traced = paths.both(&scene, &path(s));
        for ((what, w), (_, p)) in whitted.iter().zip(&traced) {
            assert!(
                w.pixels.iter().any(|c| c.iter().any(|&x| x > 0.0)),
                "{name} {what}: black image"
            );
            if w.pixels != p.pixels {
                write_failure_images(&format!("depth0-{name}-{what}"), p, w);
                panic!("{name} {what}: the path tracer differs from Whitted at depth 0");
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 2 * builtin::BUILTINS.len());
    paths.finish();
}

/// A sphere of radius 1 about the origin, diffuse albedo `rho`, emitting `e`, seen from
/// inside.
fn furnace(rho: f32, e: f32) -> Scene {
    let camera = Camera {
        eye: Vec3::new(0.1, 0.2, 0.4),
        center: Vec3::new(-0.3, 0.0, -1.0),
        up: Vec3::Y,
        fovy_deg: 70.0,
        ortho_half_height: None,
    };
    let mut scene = Scene::empty("furnace", camera);
    scene.materials.push(Material {
        base_color: [rho; 3],
        kind: gt::MAT_DIFFUSE,
        emission: [e; 3],
        ior: 1.5,
        ..Default::default()
    });
    scene.spheres.push(Sphere {
        center: Vec3::ZERO,
        radius: 1.0,
        material: 0,
    });
    scene
}

/// The furnace's radiance with paths cut after `depth` bounces:
/// `E Σ_{k≤D} ρᵏ = E(1 − ρ^(D+1))/(1 − ρ)`.
fn furnace_radiance(rho: f32, e: f32, depth: u32) -> f64 {
    let rho = rho as f64;
    e as f64 * (1.0 - rho.powi(depth as i32 + 1)) / (1.0 - rho)
}

/// The furnace renders: 64×64 at 4 spp, depth 64, path traced.
fn furnace_settings() -> RenderSettings {
    path(RenderSettings {
        width: 64,
        height: 64,
        spp: 4,
        max_depth: 64,
        ..Default::default()
    })
}

fn mean(img: &Image) -> [f64; 3] {
    let n = img.pixels.len() as f64;
    [0, 1, 2].map(|c| img.pixels.iter().map(|p| p[c] as f64).sum::<f64>() / n)
}

#[test]
fn the_furnace_converges_to_e_over_one_minus_rho() {
    let paths = Paths::new();
    for (rho, e) in [(0.5f32, 1.0f32), (0.8, 0.2), (0.95, 0.05)] {
        // Up to the depth cap (at ρ = 0.95 and depth 64, 3.6 % below the infinite sum).
        let s = furnace_settings();
        let expected = furnace_radiance(rho, e, s.max_depth);
        for (what, img) in paths.both(&furnace(rho, e), &s) {
            let m = mean(&img);
            for c in m {
                assert!(
                    (c / expected - 1.0).abs() < 0.01,
                    "ρ {rho} E {e} {what}: mean {c}, expected {expected}"
                );
            }
            // The spread of single pixels (4 paths each) gives the noise of a block mean.
            let var = img
                .pixels
                .iter()
                .map(|p| (p[0] as f64 - m[0]).powi(2))
                .sum::<f64>()
                / (img.pixels.len() - 1) as f64;
            let sigma_block = var.sqrt() / 16.0;
            let mut worst: f64 = 0.0;
            for (bx, by) in (0..4).flat_map(|y| (0..4).map(move |x| (x, y))) {
                let mut sum = 0.0;
                for y in 16 * by..16 * by + 16 {
                    for x in 16 * bx..16 * bx + 16 {
                        sum += img.pixels[y * img.width as usize + x][0] as f64;
                    }
                }
                worst = worst.max((sum / 256.0 - expected).abs() / sigma_block);
            }
            eprintln!(
                "furnace ρ {rho} {what}: mean {m:?} (expected {expected}), pixel σ {:.4}, worst block {worst:.2}σ",
                var.sqrt()
            );
            assert!(worst < 5.0, "ρ {rho} {what}: a block is off by {worst}σ");
        }
        // Depth matters: cut at 2 bounces the furnace must come out darker, by the
        // missing terms E ρ³/(1 − ρ) (a check that depth counts bounces).
        let short = RenderSettings { max_depth: 2, ..s };
        let flat = FlatScene::from_scene(&furnace(rho, e)).unwrap();
        let img = render_cpu(&flat, &short).unwrap().0;
        let cut = e as f64 * (1.0 + rho as f64 + (rho as f64).powi(2));
        let got = mean(&img)[0];
        assert!(
            (got / cut - 1.0).abs() < 1e-3,
            "ρ {rho} depth 2: {got}, expected {cut}"
        );
    }
    paths.finish();
}

/// The furnace with a lossless object in it: clear glass (base colour 1, no absorption)
/// and a perfect mirror only redirect light, so the view must stay `E/(1 − ρ)` through
/// them, refraction's η² and total internal reflection included; an absorbing one
/// (a grey mirror) must darken what is seen through it.
#[test]
fn lossless_objects_vanish_in_the_furnace() {
    let paths = Paths::new();
    let (rho, e) = (0.5f32, 1.0f32);
    let s = furnace_settings();
    let expected = furnace_radiance(rho, e, s.max_depth);
    let glass = Material {
        base_color: [1.0; 3],
        kind: gt::MAT_GLASS,
        ior: 1.5,
        ..Default::default()
    };
    let mirror = Material {
        base_color: [1.0; 3],
        kind: gt::MAT_METAL,
        reflectance: 1.0,
        ior: 1.5,
        ..Default::default()
    };
    let grey = Material {
        base_color: [0.5; 3],
        ..mirror
    };
    for (what, m, lossless) in [
        ("glass", glass, true),
        ("mirror", mirror, true),
        ("grey mirror", grey, false),
    ] {
        let mut scene = furnace(rho, e);
        scene.materials.push(m);
        // A ball filling the middle of the view.
        scene.spheres.push(Sphere {
            center: Vec3::new(-0.18, 0.05, -0.55),
            radius: 0.3,
            material: 1,
        });
        for (who, img) in paths.both(&scene, &s) {
            let m = mean(&img)[0];
            eprintln!("furnace with a {what} ball, {who}: mean {m:.4} (empty furnace {expected})");
            if lossless {
                assert!(
                    (m / expected - 1.0).abs() < 0.01,
                    "{what} {who}: mean {m}, expected {expected}"
                );
            } else {
                assert!(
                    m < 0.9 * expected,
                    "{what} {who}: mean {m} should be darker than {expected}"
                );
            }
        }
    }
    paths.finish();
}

#[test]
fn gpu_and_cpu_path_trace_the_builtin_scenes_alike() {
    let paths = Paths::new();
    for (name, _, make) in builtin::BUILTINS {
        let scene = make();
        let s = path(RenderSettings {
            width: 48,
            height: 36,
            spp: 4,
            max_depth: 6,
            ..Default::default()
        });
        let flat = FlatScene::from_scene(&scene).unwrap();
        let (g, gst, _) = paths.gpu.render(&flat, &s).unwrap();
        let (c, cst) = render_cpu(&flat, &s).unwrap();
        assert_agrees(&format!("path-{name}"), &g, &c);
        assert_eq!(gst.rays.primary, cst.rays.primary, "{name}");
        for (gv, cv, kind) in [
            (gst.rays.shadow, cst.rays.shadow, "shadow"),
            (gst.rays.secondary, cst.rays.secondary, "secondary"),
        ] {
            let rel = (gv as f64 - cv as f64).abs() / (cv.max(1) as f64);
            assert!(rel < 0.01, "{name}: {kind} rays {gv} vs {cv}");
        }
    }
    paths.finish();
}
