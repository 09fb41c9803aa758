//! The wide BVH on the GPU path (`WIDE_BVH`, lib/bvh.glsl and lib/bvh_wide_loop.glsl)
//! against its CPU twin (`traverse_wide`) and against the binary layout, through real
//! Vulkan with the validation layer on.
mod common;

use ashray::bvh::BvhLayout;
use ashray::render::cpu::camera_ray;
use ashray::render::gpu::GpuRenderer;
use ashray::render::{frame_constants, render_cpu, RenderSettings};
use ashray::scene::{builtin, flatten::FlatScene, Camera, InstancedMesh, Scene};
use ashray::stability::rays::{CpuF32, Found, Gpu, Ray, Tracer};
use common::*;
use glam::{Vec2, Vec3};

/// The built-in scenes plus 60 mirrored, rotated and squashed placements of one mesh
/// (the two-level traversal's wide bottom levels).
fn scenes() -> Vec<(String, Scene)> {
    let mut v: Vec<(String, Scene)> = builtin::BUILTINS
        .iter()
        .map(|(name, _, make)| (name.to_string(), make()))
        .collect();
    let transforms = (0..60)
        .map(|k| {
            let k = k as f32;
            glam::Mat4::from_scale_rotation_translation(
                Vec3::new(if k % 3.0 == 0.0 { -1.0 } else { 1.0 }, 1.0, 0.4 + k * 0.02),
                glam::Quat::from_euler(glam::EulerRot::XYZ, k * 0.3, k * 0.7, 0.1),
                Vec3::new(
                    (k % 8.0) * 2.2 - 8.0,
                    (k / 8.0).floor() * 2.2 - 8.0,
                    -k * 0.05,
                ),
            )
        })
        .collect();
    let mut base = builtin::BUILTINS[0].2();
    base.meshes.clear();
    base.spheres.clear();
    base.camera = Camera {
        eye: Vec3::new(0.0, 0.0, 25.0),
        center: Vec3::ZERO,
        up: Vec3::Y,
        fovy_deg: 45.0,
        ortho_half_height: None,
    };
    v.push((
        "instances".into(),
        Scene {
            instanced: vec![InstancedMesh {
                mesh: builtin::icosphere(3, true, 0),
                transforms,
            }],
            ..base
        },
    ));
    v
}

/// Camera rays through every pixel of a 64×48 view, as (index, t bits) of their hits.
fn view_rays(flat: &FlatScene) -> (Vec<Ray>, ashray::gpu_types::PushConstants) {
    let s = RenderSettings {
        width: 64,
        height: 48,
        ..Default::default()
    };
    let pc = frame_constants(flat, &s).unwrap();
    let ortho = flat.camera.ortho_half_height.is_some();
    let mut rays = Vec::new();
    for y in 0..48 {
        for x in 0..64 {
            let (o, d) = camera_ray(&pc, ortho, Vec2::new(x as f32, y as f32) + 0.37);
            for any_hit in [false, true] {
                rays.push(Ray {
                    o: o.as_dvec3(),
                    d: d.as_dvec3(),
                    tmax: if any_hit { 6.0 } else { f64::MAX },
                    any_hit,
                    spawn: false,
                });
            }
        }
    }
    (rays, pc)
}

fn key(f: &Option<Found>) -> Option<(u32, u32)> {
    f.map(|f| (f.index, (f.t as f32).to_bits()))
}

/// Metric: every ray of the view (closest hit and shadow query) finds the same
/// primitive at the same f32 distance on the GPU's wide traversal as on the CPU's; each
/// closest hit lies at the same distance as in the binary layout, and each shadow query
/// gets the same answer. Renders of each scene on the wide GPU path
/// meet the common GPU-vs-CPU image metric (`assert_agrees`) against the CPU's wide
/// render, and are pixel-identical to the GPU's binary render.
#[test]
fn the_wide_bvh_traces_as_its_cpu_twin_and_as_the_binary_tree() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut compared = 0;
    let list = scenes();
    let count = list.len();
    for (name, scene) in list {
        let mut flat = FlatScene::from_scene(&scene).unwrap();
        let (rays, pc) = view_rays(&flat);
        let binary = CpuF32.trace(&flat, &pc, &rays);
        let s = RenderSettings {
            width: 48,
            height: 36,
            spp: 2,
            ..Default::default()
        };
        let (binary_img, _, _) = gpu.render(&flat, &s).unwrap();
        assert_eq!(flat.set_bvh(BvhLayout::Wide), BvhLayout::Wide, "{name}");
        let on_gpu = Gpu(&gpu).trace(&flat, &pc, &rays);
        let on_cpu = CpuF32.trace(&flat, &pc, &rays);
        let mut hits = 0;
        for (i, ((g, c), b)) in on_gpu.iter().zip(&on_cpu).zip(&binary).enumerate() {
            let r = &rays[i];
            assert_eq!(
                key(g),
                key(c),
                "{name}: ray {i} {:?} {:?} GPU vs CPU",
                r.o,
                r.d
            );
            // A shadow query reports the first hit it finds, which depends on the order
            // of the visits: only whether there is one is the layouts' common answer.
            let t = |f: &Option<Found>| f.map(|f| (f.t as f32).to_bits());
            if r.any_hit {
                assert_eq!(
                    c.is_some(),
                    b.is_some(),
                    "{name}: shadow ray {i}: wide vs binary"
                );
            } else {
                assert_eq!(t(c), t(b), "{name}: ray {i}: wide vs binary distance");
            }
            hits += c.is_some() as usize;
            compared += 1;
        }
        assert!(hits > 0, "{name}: no ray hit anything");
        let (wide_img, _, _) = gpu.render(&flat, &s).unwrap();
        let (cpu_img, _) = render_cpu(&flat, &s).unwrap();
        assert_agrees(&format!("wide-{name}"), &wide_img, &cpu_img);
        if wide_img.pixels != binary_img.pixels {
            let p = write_failure_images(&format!("wide-vs-binary-{name}"), &wide_img, &binary_img);
            panic!(
                "{name}: the wide GPU render differs from the binary one ({})",
                p.display()
            );
        }
    }
    assert_eq!(compared, count * 64 * 48 * 2);
    drop(gpu);
    assert_clean(&messages);
}

/// Metric: with spatial splits (`FlattenOptions::spatial_splits`) every ray of the view
/// finds the same primitive at the same f32 distance on the GPU as on the CPU, in both
/// layouts; each closest hit lies at the same distance as in the tree without them,
/// and each shadow query gets the same answer; the GPU renders meet the common
/// GPU-vs-CPU image metric (`assert_agrees`) against the CPU's render and against the
/// GPU's render of the tree without spatial splits. At least one scene (the Cornell
/// box's walls) must be cut, or the test would show nothing.
#[test]
fn spatial_splits_trace_as_their_cpu_twin_and_as_the_tree_without_them() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let opts = ashray::scene::flatten::FlattenOptions {
        spatial_splits: true,
    };
    // The built-in scenes are too small to be cut (a node of 64 references or fewer is
    // never split in space). Sixteen small spheres spread over a floor and before a wall,
    // both far larger than the spheres' triangles, are: no object split can keep the
    // floor's box from overlapping the spheres.
    let mut list = scenes();
    let mut floored = builtin::icosphere_scene();
    floored.camera.eye = Vec3::new(0.0, 12.0, 30.0);
    floored.camera.fovy_deg = 60.0;
    floored.meshes = (0..16)
        .map(|k| {
            let at = Vec3::new(
                (k % 4) as f32 * 10.0 - 15.0,
                -0.5,
                (k / 4) as f32 * 10.0 - 15.0,
            );
            builtin::icosphere(1, true, 0)
                .transformed(glam::Mat3::from_diagonal(Vec3::splat(0.5)), at)
        })
        .collect();
    let v = Vec3::new;
    floored.meshes.push(ashray::scene::Mesh {
        positions: vec![
            v(-20.0, -1.0, -20.0),
            v(20.0, -1.0, -20.0),
            v(20.0, -1.0, 20.0),
            v(-20.0, -1.0, 20.0),
            v(-20.0, -1.0, -3.0),
            v(20.0, -1.0, -3.0),
            v(20.0, 9.0, -3.0),
            v(-20.0, 9.0, -3.0),
        ],
        indices: vec![[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]],
        material: 0,
        normals: None,
        uv: Default::default(),
        colors: None,
        tangents: None,
    });
    list.push(("spheres-on-a-floor".into(), floored));
    let mut cut = 0;
    for (name, scene) in list {
        let mut plain = FlatScene::from_scene(&scene).unwrap();
        let mut flat = FlatScene::from_scene_with(&scene, &opts).unwrap();
        let b = flat.bvh_stats;
        cut += (b.references > b.primitives) as usize;
        let (rays, pc) = view_rays(&flat);
        let s = RenderSettings {
            width: 48,
            height: 36,
            spp: 2,
            ..Default::default()
        };
        for layout in [BvhLayout::Binary, BvhLayout::Wide] {
            assert_eq!(flat.set_bvh(layout), layout, "{name}");
            assert_eq!(plain.set_bvh(layout), layout, "{name}");
            let without = CpuF32.trace(&plain, &pc, &rays);
            let on_gpu = Gpu(&gpu).trace(&flat, &pc, &rays);
            let on_cpu = CpuF32.trace(&flat, &pc, &rays);
            for (i, ((g, c), w)) in on_gpu.iter().zip(&on_cpu).zip(&without).enumerate() {
                assert_eq!(key(g), key(c), "{name} {layout:?}: ray {i} GPU vs CPU");
                let t = |f: &Option<Found>| f.map(|f| (f.t as f32).to_bits());
                if rays[i].any_hit {
                    assert_eq!(c.is_some(), w.is_some(), "{name}: shadow ray {i}");
                } else {
                    assert_eq!(t(c), t(w), "{name} {layout:?}: ray {i}: distance");
                }
            }
            let tag = format!("sbvh-{name}-{layout:?}");
            let (img, _, _) = gpu.render(&flat, &s).unwrap();
            let (cpu_img, _) = render_cpu(&flat, &s).unwrap();
            let (plain_img, _, _) = gpu.render(&plain, &s).unwrap();
            assert_agrees(&tag, &img, &cpu_img);
            assert_agrees(&format!("{tag}-vs-plain"), &img, &plain_img);
        }
    }
    assert!(cut > 0, "no scene was cut by a spatial split");
    drop(gpu);
    assert_clean(&messages);
}
