//! Material maps with answers known in advance, on the GPU (lavapipe, validation on)
//! and the CPU reference alike: a normal map equals the geometry it imitates, alpha
//! cut-outs let camera and shadow rays through, single-sided surfaces vanish from
//! behind, and the ray-cone level of detail picks the mip level a pixel covers.
mod common;

use ashray::gpu_types::{self as gt, MaterialMaps, TextureSlot};
use ashray::render::{Image, RenderSettings};
use ashray::scene::gltf::material::metallic_roughness;
use ashray::scene::texture::{Filter, SamplerDesc, Texture};
use ashray::scene::{builtin, Camera, Light, Mesh, Scene};
use common::*;
use glam::{Vec2, Vec3};

/// Orthographic, from +z down onto the xy plane, 2·`half` high.
fn top_camera(half: f32) -> Camera {
    Camera {
        eye: Vec3::new(0.0, 0.0, 5.0),
        center: Vec3::ZERO,
        up: Vec3::Y,
        fovy_deg: 45.0,
        ortho_half_height: Some(half),
    }
}

/// A quad with UVs: u along a→b, v along a→d reversed (glTF: v = 0 at the top).
fn uv_quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3, material: u32) -> Mesh {
    let mut m = builtin::quad(a, b, c, d, material);
    m.uv[0] = Some(vec![
        Vec2::new(0.0, 1.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(0.0, 0.0),
    ]);
    m
}

/// A glTF-style dielectric (roughness 0.6, so no mirror ray) and its record.
fn mr_material(base: [f32; 3]) -> (gt::Material, MaterialMaps) {
    let m = metallic_roughness(base, 0.0, 0.6, [0.04; 3], 1.0);
    let maps = MaterialMaps {
        base_color_factor: [base[0], base[1], base[2], 1.0],
        specular_f0: [0.04; 3],
        metallic_factor: 0.0,
        roughness_factor: 0.6,
        normal_scale: 1.0,
        ..Default::default()
    };
    (m, maps)
}

/// Adds a material with its record; returns its index.
fn add_material(scene: &mut Scene, m: gt::Material, maps: MaterialMaps) -> u32 {
    scene.material_maps.push(maps);
    scene.materials.push(gt::Material {
        maps: scene.material_maps.len() as u32,
        ..m
    });
    scene.materials.len() as u32 - 1
}

fn add_texture(scene: &mut Scene, t: Texture, sampler: SamplerDesc) -> u32 {
    scene.samplers.push(sampler);
    std::sync::Arc::make_mut(&mut scene.textures).push(Texture {
        sampler: scene.samplers.len() as u32 - 1,
        ..t
    });
    scene.textures.len() as u32
}

fn slot(texture: u32) -> TextureSlot {
    TextureSlot {
        texture,
        ..Default::default()
    }
}

fn nearest() -> SamplerDesc {
    SamplerDesc {
        mag: Filter::Nearest,
        min: Filter::Nearest,
        mipmap: None,
        ..Default::default()
    }
}

fn settings(n: u32) -> RenderSettings {
    RenderSettings {
        width: n,
        height: n,
        spp: 1,
        max_depth: 2,
        light_samples: 1,
        ..Default::default()
    }
}

/// Largest channel difference over the pixels with `keep(x, y)`.
fn max_diff(a: &Image, b: &Image, keep: impl Fn(u32, u32) -> bool) -> f32 {
    let mut worst = 0.0f32;
    for y in 0..a.height {
        for x in 0..a.width {
            if keep(x, y) {
                let i = (y * a.width + x) as usize;
                for c in 0..3 {
                    worst = worst.max((a.pixels[i][c] - b.pixels[i][c]).abs());
                }
            }
        }
    }
    worst
}

#[test]
fn a_normal_map_shades_like_the_tilted_geometry_it_encodes() {
    // A flat quad whose normal map tilts every normal by θ towards +u (then towards the
    // top of the image, +v up) must shade exactly like a quad really tilted that way:
    // same n, v, l in every term of the BRDF (orthographic camera, directional light).
    // This checks the tangent frame: T along +u (+x here), B = N × T · w up the image
    // (+y), the map's +Y up convention, and the decoding 2c − 1.
    let paths = Paths::new();
    let s = settings(24);
    let light = Light::Directional {
        direction: Vec3::new(-0.3, -0.2, -1.0).normalize(),
        color: Vec3::ONE,
        intensity: 3.0,
    };
    for (axis, texel) in [
        (Vec3::X, [210u8, 128, 230, 255]),
        (Vec3::Y, [128, 210, 230, 255]),
    ] {
        // The normal the texel encodes, as both renderers decode it (8-bit UNORM).
        let dec = |c: u8| 2.0 * c as f32 / 255.0 - 1.0;
        let n = Vec3::new(dec(texel[0]), dec(texel[1]), dec(texel[2])).normalize();
        let (m, mut maps) = mr_material([0.7, 0.6, 0.5]);
        let mut mapped = Scene::empty("normal map", top_camera(1.0));
        let t = add_texture(
            &mut mapped,
            Texture::new("n".into(), 1, 1, vec![texel], false, 0, false),
            nearest(),
        );
        maps.normal = slot(t);
        let mat = add_material(&mut mapped, m, maps);
        let a = Vec3::new(-2.0, -2.0, 0.0);
        let mut q = uv_quad(
            a,
            Vec3::new(2.0, -2.0, 0.0),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(-2.0, 2.0, 0.0),
            mat,
        );
        q.normals = Some(vec![Vec3::Z; 4]);
        q.tangents = ashray::scene::tangents::generate(&q, 0);
        let tg = q.tangents.as_ref().unwrap()[0];
        assert!(
            (tg.truncate() - Vec3::X).length() < 1e-5 && tg.w == 1.0,
            "{tg}"
        );
        mapped.meshes.push(q);
        mapped.lights.push(light);

        // The same surface, really tilted: the quad's plane has normal n.
        let mut tilted = Scene::empty("tilted", top_camera(1.0));
        let (m2, _) = mr_material([0.7, 0.6, 0.5]);
        tilted.materials.push(m2);
        // Edges perpendicular to n, counter-clockwise about it (e1 × e2 = n).
        let e1 = (axis - n * n.dot(axis)).normalize();
        let e2 = n.cross(e1);
        let p = |x: f32, y: f32| 3.0 * (x * e1 + y * e2) - Vec3::Z;
        tilted.meshes.push(builtin::quad(
            p(-1.0, -1.0),
            p(1.0, -1.0),
            p(1.0, 1.0),
            p(-1.0, 1.0),
            0,
        ));
        tilted.lights.push(light);

        for ((path, img), (_, want)) in paths
            .both(&mapped, &s)
            .iter()
            .zip(paths.both(&tilted, &s).iter())
        {
            let d = max_diff(img, want, |_, _| true);
            let v = img.pixels[0][0];
            assert!(v > 0.01, "{path}: the quad is unlit ({v:?})");
            assert!(
                d < 2e-4,
                "{path}, tilt towards {axis}: normal-mapped vs tilted differ by {d}"
            );
        }
    }
    paths.finish();
}

/// A quad in front of a white floor; the front quad's material is set by `front`.
fn layered(front: impl FnOnce(&mut Scene) -> u32, facing_away: bool) -> Scene {
    let mut s = Scene::empty("layers", top_camera(1.0));
    let (white, _) = mr_material([0.8, 0.8, 0.8]);
    s.materials.push(white);
    let mat = front(&mut s);
    let (a, b, c, d) = (
        Vec3::new(-0.8, -0.8, 0.5),
        Vec3::new(0.8, -0.8, 0.5),
        Vec3::new(0.8, 0.8, 0.5),
        Vec3::new(-0.8, 0.8, 0.5),
    );
    let q = if facing_away {
        let mut q = uv_quad(a, d, c, b, mat);
        q.uv[0] = Some(vec![
            Vec2::new(0.0, 1.0),
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
        ]);
        q
    } else {
        uv_quad(a, b, c, d, mat)
    };
    s.meshes.push(q);
    s.meshes.push(builtin::quad(
        Vec3::new(-3.0, -3.0, 0.0),
        Vec3::new(3.0, -3.0, 0.0),
        Vec3::new(3.0, 3.0, 0.0),
        Vec3::new(-3.0, 3.0, 0.0),
        0,
    ));
    s.lights.push(Light::Directional {
        direction: -Vec3::Z,
        color: Vec3::ONE,
        intensity: 3.0,
    });
    s
}

fn floor_only() -> Scene {
    let mut s = layered(|_| 0, false);
    s.meshes.remove(0);
    s
}

#[test]
fn alpha_cut_outs_let_camera_and_shadow_rays_through() {
    // The front quad's left half has alpha 0 (cut out), its right half alpha 1. Looking
    // and lighting straight down: through the left half the floor shows, lit exactly as
    // without the quad (camera and shadow rays both pass); the right half is red.
    let paths = Paths::new();
    let s = settings(20);
    let scene = layered(
        |s| {
            let (m, mut maps) = mr_material([0.9, 0.1, 0.1]);
            let t = add_texture(
                s,
                Texture::new(
                    "a".into(),
                    2,
                    1,
                    vec![[255, 255, 255, 0], [255, 255, 255, 255]],
                    true,
                    0,
                    false,
                ),
                nearest(),
            );
            maps.base_color = slot(t);
            maps.alpha_cutoff = 0.5;
            add_material(s, m, maps)
        },
        false,
    );
    let bare = paths.both(&floor_only(), &s);
    for ((path, img), (_, want)) in paths.both(&scene, &s).iter().zip(bare.iter()) {
        // Pixels 2..9 lie over the left half of the quad (x in −0.8..0), 11..17 the right.
        let left = max_diff(img, want, |x, y| {
            (3..9).contains(&x) && (3..17).contains(&y)
        });
        assert!(
            left < 1e-6,
            "{path}: the cut-out half differs from the bare floor by {left}"
        );
        let p = img.pixels[(10 * 20 + 14) as usize];
        assert!(
            p[0] > 4.0 * p[1],
            "{path}: the opaque half is not red: {p:?}"
        );
    }
    // Without the cut-out the left half would hide the floor: the test can fail.
    let opaque = layered(
        |s| {
            let (m, maps) = mr_material([0.9, 0.1, 0.1]);
            add_material(s, m, maps)
        },
        false,
    );
    let [(_, g), _] = paths.both(&opaque, &s);
    assert!(
        max_diff(&g, &bare[0].1, |x, y| (3..9).contains(&x)
            && (3..17).contains(&y))
            > 0.05
    );
    paths.finish();
}

#[test]
fn single_sided_surfaces_vanish_from_behind_and_double_sided_ones_do_not() {
    // A red quad facing away from the camera and the light. Single-sided: the camera
    // looks through its back; the light, coming down, would meet its back too, so the
    // floor's shadow rays pass and the floor is lit as if the quad were absent.
    // Double-sided: the quad is seen and shadows the floor.
    let paths = Paths::new();
    let s = settings(20);
    let red = |single: bool| {
        move |sc: &mut Scene| {
            let (m, maps) = mr_material([0.9, 0.1, 0.1]);
            add_material(
                sc,
                gt::Material {
                    single_sided: single as u32,
                    ..m
                },
                maps,
            )
        }
    };
    let bare = paths.both(&floor_only(), &s);
    let inside = |x: u32, y: u32| (3..17).contains(&x) && (3..17).contains(&y);
    for ((path, img), (_, want)) in paths
        .both(&layered(red(true), true), &s)
        .iter()
        .zip(bare.iter())
    {
        let d = max_diff(img, want, inside);
        assert!(
            d < 1e-6,
            "{path}: a single-sided quad seen from behind is visible ({d})"
        );
    }
    for ((path, img), (_, want)) in paths
        .both(&layered(red(false), true), &s)
        .iter()
        .zip(bare.iter())
    {
        let d = max_diff(img, want, inside);
        assert!(d > 0.05, "{path}: a double-sided quad is invisible ({d})");
    }
    // Facing the camera and the light, a single-sided quad is there (and casts shadow).
    for (path, img) in paths.both(&layered(red(true), false), &s).iter() {
        let p = img.pixels[(10 * 20 + 10) as usize];
        assert!(
            p[0] > 4.0 * p[1],
            "{path}: a single-sided quad seen from the front is missing: {p:?}"
        );
    }
    paths.finish();
}

#[test]
fn the_ray_cone_picks_the_mip_level_a_pixel_covers() {
    // An unlit quad with a 256² checkerboard of single texels, seen orthographically
    // with 16 texels per pixel: λ = log₂ 16 = 4, whose level is uniform grey (half the
    // light: the box filter averages in linear light). Sampling level 0 instead would
    // give pure black or white at every pixel centre (they all fall on the same parity).
    let paths = Paths::new();
    let n = 256u32;
    let texels = (0..n * n)
        .map(|i| {
            let v = if (i % n + i / n).is_multiple_of(2) {
                255
            } else {
                0
            };
            [v, v, v, 255]
        })
        .collect();
    let mut scene = Scene::empty("checker", top_camera(1.0));
    let t = add_texture(
        &mut scene,
        Texture::new("checker".into(), n, n, texels, true, 0, true),
        SamplerDesc::default(),
    );
    let maps = MaterialMaps {
        base_color: slot(t),
        base_color_factor: [1.0; 4],
        mapping: gt::MAPS_UNLIT,
        ..Default::default()
    };
    let m = gt::Material {
        emission: [1.0; 3],
        unlit: 1,
        ior: 1.5,
        ..Default::default()
    };
    let mat = add_material(&mut scene, m, maps);
    scene.meshes.push(uv_quad(
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
        mat,
    ));
    let s = settings(16);
    // The 16×16 level's texels: linear_to_srgb(0.5) = 188, decoded 0.5029.
    let grey = ashray::scene::texture::srgb_to_linear(188);
    for (path, img) in paths.both(&scene, &s).iter() {
        for p in &img.pixels {
            assert!(
                (p[0] - grey).abs() < 2e-3,
                "{path}: {p:?} is not the level-4 grey {grey}"
            );
        }
    }
    // At 256 pixels (one texel each) the checks are resolved: level 0.
    let s = settings(256);
    for (path, img) in paths.both(&scene, &s).iter() {
        let (lo, hi) = img
            .pixels
            .iter()
            .fold((1f32, 0f32), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
        assert!(
            lo < 0.01 && hi > 0.99,
            "{path}: checks not resolved at one texel per pixel ({lo}, {hi})"
        );
    }
    paths.finish();
}

#[test]
fn specular_textures_shade_like_the_factors_they_encode() {
    // KHR_materials_specular: a quad whose specularTexture (strength in A, linear) and
    // specularColorTexture (F₀ colour in RGB, sRGB) hold one texel each must shade
    // exactly like the same quad with those values as factors: dielectric
    // F₀ = min(F₀(ior)·colour, 1)·strength and F90 = strength. The colour texel uses
    // 0 and 255, exact in sRGB; the strength 128/255 is exact in both UNORM formats.
    let paths = Paths::new();
    let s = settings(16);
    let light = Light::Directional {
        direction: Vec3::new(-0.8, 0.1, -0.5).normalize(),
        color: Vec3::ONE,
        intensity: 3.0,
    };
    let base = [0.5, 0.4, 0.3];
    let strength = 128.0 / 255.0;
    let colour = [1.0, 1.0, 0.0];
    let quad = |mat| {
        uv_quad(
            Vec3::new(-2.0, -2.0, 0.0),
            Vec3::new(2.0, -2.0, 0.0),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(-2.0, 2.0, 0.0),
            mat,
        )
    };
    let mut mapped = Scene::empty("specular maps", top_camera(1.0));
    let (m, mut maps) = {
        let m = metallic_roughness(base, 0.0, 0.4, [0.04; 3], 1.0);
        let maps = MaterialMaps {
            base_color_factor: [base[0], base[1], base[2], 1.0],
            specular_f0: [0.04; 3],
            specular_factor: 1.0,
            roughness_factor: 0.4,
            normal_scale: 1.0,
            ..Default::default()
        };
        (m, maps)
    };
    let strength_tex = add_texture(
        &mut mapped,
        Texture::new(
            "strength".into(),
            1,
            1,
            vec![[7, 99, 200, 128]],
            false,
            0,
            false,
        ),
        nearest(),
    );
    let colour_tex = add_texture(
        &mut mapped,
        Texture::new(
            "colour".into(),
            1,
            1,
            vec![[255, 255, 0, 255]],
            true,
            0,
            false,
        ),
        nearest(),
    );
    maps.specular = slot(strength_tex);
    maps.specular_color = slot(colour_tex);
    let mat = add_material(&mut mapped, m, maps);
    mapped.meshes.push(quad(mat));
    mapped.lights.push(light);

    let factors = |f0: [f32; 3], f90: f32| {
        let mut sc = Scene::empty("specular factors", top_camera(1.0));
        sc.materials
            .push(metallic_roughness(base, 0.0, 0.4, f0, f90));
        sc.meshes.push(quad(0));
        sc.lights.push(light);
        sc
    };
    let f0 = colour.map(|c: f32| (0.04f32 * c).min(1.0) * strength);
    let want = factors(f0, strength);
    let plain = factors([0.04; 3], 1.0);
    for (((path, img), (_, want)), (_, plain)) in paths
        .both(&mapped, &s)
        .iter()
        .zip(paths.both(&want, &s).iter())
        .zip(paths.both(&plain, &s).iter())
    {
        let d = max_diff(img, want, |_, _| true);
        assert!(d < 2e-4, "{path}: textured vs factors differ by {d}");
        let changed = max_diff(img, plain, |_, _| true);
        assert!(
            changed > 1e-3,
            "{path}: the specular textures changed nothing ({changed})"
        );
    }
    paths.finish();
}
