//! The GPU path (Vulkan on lavapipe, validation layer on) against the CPU reference.
//!
//! Metric, per image, in 8-bit sRGB (what a viewer sees): the largest channel
//! difference per pixel. A pass needs
//! - ≥ 99.5 % of pixels within 2/255 (the outlier budget: ≤ 0.5 % may differ more —
//!   silhouette and shadow-terminator pixels can flip between hit and miss when the GPU's
//!   arithmetic rounds differently, e.g. fused multiply-adds), and
//! - a mean difference under 0.5/255, and
//! - no NaN or Inf anywhere, and ray counts within 1 % of the CPU's.
//!
//! On failure the GPU (actual), CPU (expected) and ×8 diff images go to target/test-output/.
mod common;

use ashray::compare::srgb_diff;
use ashray::render::gpu::GpuRenderer;
use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::{builtin, flatten::FlatScene};
use common::*;

#[test]
fn every_builtin_scene_matches_the_cpu_reference() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let configs = [
        (64, 48, 1, 5),
        (96, 72, 4, 5),
        (50, 30, 2, 0),
        (40, 40, 3, 12),
    ];
    for (scene_name, _, make) in builtin::BUILTINS {
        let flat = FlatScene::from_scene(&make()).unwrap();
        for (w, h, spp, depth) in configs {
            let s = RenderSettings {
                width: w,
                height: h,
                spp,
                max_depth: depth,
                ..Default::default()
            };
            let (gimg, gst, _) = gpu.render(&flat, &s).unwrap();
            let (cimg, cst) = render_cpu(&flat, &s).unwrap();
            let name = format!("{scene_name}-{w}x{h}-spp{spp}-d{depth}");
            assert_agrees(&name, &gimg, &cimg);
            // Guard against a vacuous pass (say, two black images): the scene must
            // actually show structure.
            let distinct: std::collections::HashSet<_> = ashray::output::to_srgb8_image(&gimg)
                .pixels()
                .map(|p| p.0)
                .collect();
            assert!(
                distinct.len() > 20,
                "{name}: only {} distinct colours",
                distinct.len()
            );
            // Primary rays are exact; the others may differ only where a hit flips.
            assert_eq!(gst.rays.primary, (w * h * spp) as u64, "{name}");
            assert_eq!(gst.rays.primary, cst.rays.primary, "{name}");
            for (g, c, kind) in [
                (gst.rays.shadow, cst.rays.shadow, "shadow"),
                (gst.rays.secondary, cst.rays.secondary, "secondary"),
            ] {
                let tol = (c as f64 * 0.01).max(2.0);
                assert!(
                    (g as f64 - c as f64).abs() <= tol,
                    "{name}: {kind} rays GPU {g} vs CPU {c}"
                );
            }
            if depth == 0 {
                assert_eq!(
                    gst.rays.secondary, 0,
                    "{name}: depth 0 traces no secondary rays"
                );
            }
        }
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn tiled_render_equals_single_dispatch_and_is_deterministic() {
    let (ctx, messages) = validated_context();
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    let flat = FlatScene::from_scene(&builtin::spheres()).unwrap();
    let s = RenderSettings {
        width: 70,
        height: 45,
        spp: 2,
        ..Default::default()
    };
    let (one, st1, _) = gpu.render(&flat, &s).unwrap();
    assert_eq!(st1.tiles, 1);
    let (again, _, _) = gpu.render(&flat, &s).unwrap();
    assert_eq!(
        one.pixels, again.pixels,
        "same inputs must give the same image"
    );
    // Tiles of 64..~200 pixels with ragged edges: every pixel computes the same
    // arithmetic whichever dispatch it is in, so the images are bit-identical.
    gpu.samples_per_tile = 300;
    let (tiled, st2, _) = gpu.render(&flat, &s).unwrap();
    assert!(st2.tiles > 10, "{} tiles", st2.tiles);
    assert_eq!(st1.rays, st2.rays);
    if one.pixels != tiled.pixels {
        let dir = write_failure_images("tiled-vs-single", &tiled, &one);
        panic!(
            "tiled render differs from the single dispatch (images in {})",
            dir.display()
        );
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn extreme_image_shapes_render_without_nan() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let flat = FlatScene::from_scene(&builtin::cornell()).unwrap();
    for (w, h) in [(1, 1), (1, 300), (300, 1)] {
        let s = RenderSettings {
            width: w,
            height: h,
            spp: 1,
            ..Default::default()
        };
        let (g, _, _) = gpu.render(&flat, &s).unwrap();
        let (c, _) = render_cpu(&flat, &s).unwrap();
        assert_agrees(&format!("shape-{w}x{h}"), &g, &c);
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn high_spp_survives_the_driver_loop_limit() {
    // llvmpipe ends every loop of an 8-lane batch after 65535 iterations in all. Ask
    // for far more samples per dispatch than that allows: the shader's probe must see
    // the cut, the renderer must retry with fewer samples per pass, and the result
    // must equal the CPU reference, counts included.
    let (ctx, messages) = validated_context();
    let is_llvmpipe = ctx.info.name.contains("llvmpipe");
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    gpu.samples_per_pass = 4096;
    let flat = FlatScene::from_scene(&builtin::cornell()).unwrap();
    let s = RenderSettings {
        width: 16,
        height: 12,
        spp: 600,
        ..Default::default()
    };
    let (g, gst, _) = gpu.render(&flat, &s).unwrap();
    let (c, cst) = render_cpu(&flat, &s).unwrap();
    assert_eq!(gst.rays, cst.rays, "every ray traced, as on the CPU");
    if is_llvmpipe {
        assert!(
            gst.retries > 0,
            "600 samples in one dispatch exceed llvmpipe's loop budget"
        );
        assert!(gst.samples_per_pass < 600);
    }
    assert_agrees("high-spp", &g, &c);
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn orthographic_camera_matches_the_cpu_reference() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    for mut scene in [builtin::cornell(), builtin::spheres()] {
        scene.camera.ortho_half_height = Some(1.3);
        let flat = FlatScene::from_scene(&scene).unwrap();
        let s = RenderSettings {
            width: 48,
            height: 36,
            spp: 2,
            ..Default::default()
        };
        let (g, gst, rep) = gpu.render(&flat, &s).unwrap();
        assert!(rep.specialization.orthographic);
        let (c, cst) = render_cpu(&flat, &s).unwrap();
        assert_eq!(gst.rays.primary, cst.rays.primary);
        assert_agrees(&format!("ortho-{}", scene.name), &g, &c);
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn spot_lights_and_ranges_match_the_cpu_reference() {
    use ashray::scene::Light;
    use glam::Vec3;
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut scene = builtin::spheres();
    scene.lights = vec![
        Light::Spot {
            position: Vec3::new(0.0, 4.0, 2.0),
            direction: Vec3::new(0.0, -1.0, -0.4),
            color: Vec3::ONE,
            intensity: 30.0,
            range: Some(9.0),
            inner_cone: 0.2,
            outer_cone: 0.45,
        },
        Light::Point {
            position: Vec3::new(-3.0, 1.0, 1.0),
            color: Vec3::new(1.0, 0.5, 0.2),
            intensity: 6.0,
            range: Some(4.0),
        },
    ];
    let flat = FlatScene::from_scene(&scene).unwrap();
    let s = RenderSettings {
        width: 64,
        height: 48,
        spp: 2,
        ..Default::default()
    };
    let (g, _, rep) = gpu.render(&flat, &s).unwrap();
    assert!(
        rep.specialization.spot_lights
            && rep.specialization.light_range
            && !rep.specialization.directional_lights
    );
    let (c, _) = render_cpu(&flat, &s).unwrap();
    assert_agrees("spot-and-range", &g, &c);
    // The cone matters: widening it to a hemisphere lights many more pixels.
    if let Light::Spot {
        outer_cone,
        inner_cone,
        ..
    } = &mut scene.lights[0]
    {
        *inner_cone = 1.5;
        *outer_cone = std::f32::consts::FRAC_PI_2;
    }
    let wide = FlatScene::from_scene(&scene).unwrap();
    let (w, _, _) = gpu.render(&wide, &s).unwrap();
    let d = srgb_diff(&g, &w, 2);
    assert!(
        d.outlier_fraction() > 0.05,
        "the cone changed only {} pixels",
        d.outliers
    );
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn absorbing_glass_follows_beer_lambert() {
    // An emitting wall (radiance 1) seen at normal incidence through a unit glass cube
    // with σ = 1 per unit length, against the same cube with σ = 0: the ratio is
    // e^{−σ}·(1 − F²)/(1 − F²e^{−2σ}) (all internal bounces; the (η_i/η_t)² factors of
    // entering and leaving cancel), F = ((1−1.5)/(1+1.5))². Checked on GPU and CPU.
    use ashray::scene::{Camera, Mesh, Scene};
    use glam::Vec3;
    let cube = |sigma: f32| {
        let mut glass = builtin::glass([1.0; 3], 1.5);
        glass.attenuation = [sigma; 3];
        glass.specular = [0.0; 3];
        let c = [
            (-0.5f32, -0.5f32, -0.5f32),
            (0.5, -0.5, -0.5),
            (0.5, 0.5, -0.5),
            (-0.5, 0.5, -0.5),
            (-0.5, -0.5, 0.5),
            (0.5, -0.5, 0.5),
            (0.5, 0.5, 0.5),
            (-0.5, 0.5, 0.5),
        ];
        let positions = c.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
        let indices = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [3, 7, 6],
            [3, 6, 2],
            [0, 4, 7],
            [0, 7, 3],
            [1, 2, 6],
            [1, 6, 5],
        ];
        let wall = builtin::quad(
            Vec3::new(-5.0, -5.0, -3.0),
            Vec3::new(5.0, -5.0, -3.0),
            Vec3::new(5.0, 5.0, -3.0),
            Vec3::new(-5.0, 5.0, -3.0),
            1,
        );
        Scene {
            name: "slab".into(),
            camera: Camera {
                eye: Vec3::new(0.0, 0.0, 5.0),
                center: Vec3::ZERO,
                up: Vec3::Y,
                fovy_deg: 30.0,
                ortho_half_height: Some(0.2),
            },
            materials: vec![glass, builtin::emissive([1.0; 3])],
            meshes: vec![
                Mesh {
                    uv: Default::default(),
                    colors: None,
                    tangents: None,
                    positions,
                    normals: None,
                    indices,
                    material: 0,
                },
                wall,
            ],
            ..Default::default()
        }
    };
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let s = RenderSettings {
        width: 8,
        height: 8,
        spp: 1,
        max_depth: 12,
        min_throughput: 1e-6,
        ..Default::default()
    };
    let f = ((1.0f64 - 1.5) / (1.0 + 1.5)).powi(2);
    let expect = (-1.0f64).exp() * (1.0 - f * f) / (1.0 - f * f * (-2.0f64).exp());
    let centre = |img: &ashray::render::Image| img.pixels[(4 * 8 + 4) as usize][1] as f64;
    let clear = FlatScene::from_scene(&cube(0.0)).unwrap();
    let dark = FlatScene::from_scene(&cube(1.0)).unwrap();
    assert!(dark.features.volume && !clear.features.volume);
    let g = (
        centre(&gpu.render(&dark, &s).unwrap().0) / centre(&gpu.render(&clear, &s).unwrap().0),
        "GPU",
    );
    let c = (
        centre(&render_cpu(&dark, &s).unwrap().0) / centre(&render_cpu(&clear, &s).unwrap().0),
        "CPU",
    );
    for (ratio, what) in [g, c] {
        assert!(
            (ratio - expect).abs() < 1e-3,
            "{what}: transmitted ratio {ratio}, Beer–Lambert says {expect}"
        );
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn gltf_materials_agree_at_every_depth() {
    // glTF's metallic-roughness materials (smooth ones: a Fresnel-weighted mirror over a
    // diffuse part) on spheres under a point light, at depth 0 (the specialised pipeline
    // then compiles the mirror ray out, but not the diffuse part) and depth 3.
    use ashray::scene::gltf::material::metallic_roughness;
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut scene = builtin::spheres();
    for (k, m) in scene.materials.iter_mut().enumerate().skip(1) {
        *m = metallic_roughness(
            [0.8, 0.5, 0.3],
            (k % 3) as f32 * 0.5,
            0.1 * k as f32,
            [0.04; 3],
            1.0,
        );
    }
    let flat = FlatScene::from_scene(&scene).unwrap();
    for depth in [0, 3] {
        let s = RenderSettings {
            width: 64,
            height: 48,
            spp: 1,
            max_depth: depth,
            ..Default::default()
        };
        let (g, _, _) = gpu.render(&flat, &s).unwrap();
        let (c, _) = render_cpu(&flat, &s).unwrap();
        assert_agrees(&format!("gltf-materials-depth{depth}"), &g, &c);
    }
    drop(gpu);
    assert_clean(&messages);
}
