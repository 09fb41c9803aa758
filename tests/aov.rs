//! Auxiliary outputs (`--aov`, `render::aov`): the GPU (lavapipe, validation layer on)
//! against the CPU reference, closed-form values on planes and spheres, object ids
//! against the scene's placements, and the OpenEXR files read back with the `exr`
//! crate. Each comparison states its bound; a failed image comparison writes false-
//! colour pictures of the AOVs to target/test-output/.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use ashray::render::aov::{self, AovPixel, AovRequest, AovSet, Aovs};
use ashray::render::control::Cancel;
use ashray::render::gpu::GpuRenderer;
use ashray::render::{frame_constants, Image, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::{builtin, Camera, ObjectRef, Plane, Scene, Sphere, WorldFrame};
use common::*;
use glam::{DVec3, Vec3};

fn all(frame: WorldFrame) -> AovRequest {
    AovRequest::new(AovSet::all(), frame)
}

fn settings(w: u32, h: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width: w,
        height: h,
        spp,
        max_depth: 2,
        ..Default::default()
    }
}

fn cpu_aovs(flat: &FlatScene, s: &RenderSettings, req: &AovRequest) -> Aovs {
    aov::render_cpu(flat, s, req, &Cancel::new()).unwrap()
}

/// False-colour pictures of AOVs, for failure artefacts: depth as 1/(1 + Z), normals
/// as n/2 + 1/2, albedo as is, ids hashed to colours.
fn pictures(a: &Aovs) -> Vec<(&'static str, Image)> {
    let img = |f: &dyn Fn(&AovPixel) -> [f32; 3]| Image {
        width: a.width,
        height: a.height,
        pixels: a.pixels.iter().map(f).collect(),
    };
    let hash = |id: u32| {
        let h = id.wrapping_mul(0x9e37_79b1);
        [0, 8, 16].map(|k| {
            if id == 0 {
                0.0
            } else {
                ((h >> k) & 255) as f32 / 255.0
            }
        })
    };
    vec![
        ("depth", img(&|p| [1.0 / (1.0 + p.depth); 3])),
        ("normal", img(&|p| p.normal.map(|c| c * 0.5 + 0.5))),
        ("albedo", img(&|p| p.albedo)),
        ("instance", img(&|p| hash(p.instance))),
        ("material", img(&|p| hash(p.material))),
    ]
}

fn write_aov_failure(name: &str, actual: &Aovs, expected: &Aovs) -> PathBuf {
    let mut dir = out_dir();
    for ((what, a), (_, e)) in pictures(actual).iter().zip(pictures(expected).iter()) {
        dir = write_failure_images(&format!("{name}-{what}"), a, e);
    }
    dir
}

/// How two frames of AOVs differ: pixels whose hit differs (instance, material or
/// mask), and over the others the largest error of each float AOV: depth and
/// distance relative, normal and albedo absolute (largest component), position
/// relative to max(1, |P|).
#[derive(Debug, Default)]
struct Diff {
    id_mismatches: usize,
    depth: f64,
    distance: f64,
    normal: f64,
    albedo: f64,
    position: f64,
}

fn diff(a: &Aovs, b: &Aovs) -> Diff {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut d = Diff::default();
    let rel = |x: f32, y: f32| {
        if x == y {
            0.0
        } else {
            ((x as f64 - y as f64) / (y as f64).abs().max(1e-30)).abs()
        }
    };
    let abs3 = |x: [f32; 3], y: [f32; 3]| {
        (0..3)
            .map(|i| (x[i] as f64 - y[i] as f64).abs())
            .fold(0.0, f64::max)
    };
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        if (p.instance, p.material, p.mask()) != (q.instance, q.material, q.mask()) {
            d.id_mismatches += 1;
            continue;
        }
        d.depth = d.depth.max(rel(p.depth, q.depth));
        d.distance = d.distance.max(rel(p.distance, q.distance));
        d.normal = d.normal.max(abs3(p.normal, q.normal));
        d.albedo = d.albedo.max(abs3(p.albedo, q.albedo));
        let size = DVec3::from(q.position.map(|c| c as f64)).length().max(1.0);
        d.position = d.position.max(abs3(p.position, q.position) / size);
    }
    // Every value is finite except the +inf depth and distance of misses.
    for p in a.pixels.iter().chain(&b.pixels) {
        let finite = p
            .normal
            .iter()
            .chain(&p.albedo)
            .chain(&p.position)
            .all(|c| c.is_finite());
        assert!(finite, "a non-finite AOV: {p:?}");
        assert_eq!(p.hit(), p.depth.is_finite(), "{p:?}");
        assert_eq!(p.hit(), p.distance.is_finite(), "{p:?}");
    }
    d
}

/// The GPU-vs-CPU bound: the same hit (ids, mask) at all but 0.5 % of the pixels (the
/// image metric's allowance for silhouettes: FMA contraction may round a grazing
/// ray's intersection differently), and at the others depth, distance and position to
/// 1e-5 relative (a few f32 ulps of the same arithmetic), the normal to 1e-4 and the
/// albedo to `albedo_tol` (texture filtering by the device's sampler against the CPU's:
/// within 1/255 for sRGB textures, see tests/textures.rs). The normal's bound: an ulp
/// of a hit point 70 units away (FMA contraction rounds the two paths apart there) is
/// 1e-4 of a small instanced triangle, and the interpolated normal moves by that
/// fraction of its turn across the triangle (seen: 6e-5 on the instances).
fn assert_aovs_agree(name: &str, gpu: &Aovs, cpu: &Aovs, albedo_tol: f64) {
    let d = diff(gpu, cpu);
    let n = gpu.pixels.len();
    let hits = cpu.pixels.iter().filter(|p| p.hit()).count();
    eprintln!("{name}: {hits}/{n} hits; {d:?}");
    let ok = d.id_mismatches * 200 <= n
        && d.depth <= 1e-5
        && d.distance <= 1e-5
        && d.position <= 1e-5
        && d.normal <= 1e-4
        && d.albedo <= albedo_tol;
    if !ok {
        let dir = write_aov_failure(name, gpu, cpu);
        panic!(
            "{name}: GPU and CPU AOVs differ: {d:?} (pictures in {})",
            dir.display()
        );
    }
}

fn gltf(rel: &str) -> (Scene, WorldFrame) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = if rel.starts_with("tests/") {
        root.join(rel)
    } else {
        ashray::sample_models::path("gltf").join(rel)
    };
    let loaded = ashray::scene::gltf::load(&path, &Default::default()).unwrap();
    (loaded.scene, loaded.frame)
}

#[test]
fn gpu_and_cpu_agree_on_every_aov_and_the_image_stays_the_same() {
    let paths = Paths::new();
    let mut scenes: Vec<(&str, Scene, WorldFrame, f64)> = vec![
        ("cornell", builtin::cornell(), WorldFrame::default(), 1e-6),
        (
            "instances",
            builtin::instances_scene(),
            WorldFrame::default(),
            1e-6,
        ),
        ("spheres", builtin::spheres(), WorldFrame::default(), 1e-6),
    ];
    for rel in [
        "tests/data/oracle/textured.gltf",
        "NormalTangentMirrorTest/glTF-Binary/NormalTangentMirrorTest.glb",
        "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb",
    ] {
        let (scene, frame) = gltf(rel);
        // sRGB textures: the device's filter and sRGB decoding against the CPU's.
        scenes.push((rel, scene, frame, 1.0 / 255.0 + 1e-6));
    }
    // Two samples a pixel: the image's rays are jittered, the AOVs' ray is not.
    let s = settings(40, 30, 2);
    for (name, scene, frame, albedo_tol) in &scenes {
        let name = name.rsplit('/').next().unwrap();
        let flat = FlatScene::from_scene(scene).unwrap();
        let req = all(*frame);
        let (img, gpu, st, report) = paths.gpu.render_with_aovs(&flat, &s, Some(&req)).unwrap();
        assert!(report.specialization.aovs);
        let cpu = cpu_aovs(&flat, &s, &req);
        assert_aovs_agree(
            &format!("aov-{name}"),
            gpu.as_ref().unwrap(),
            &cpu,
            *albedo_tol,
        );
        // The AOVs cost the image nothing: the same pixels, bit for bit, and the same
        // rays as the pipeline without them (the AOV ray is not counted).
        let (plain, st0, report0) = paths.gpu.render(&flat, &s).unwrap();
        assert!(!report0.specialization.aovs);
        assert_eq!(st.rays, st0.rays, "{name}: ray counts");
        if img.pixels != plain.pixels {
            let dir = write_failure_images(&format!("aov-image-{name}"), &img, &plain);
            panic!("{name}: the image changes with AOVs on ({})", dir.display());
        }
    }
    paths.finish();
}

#[test]
fn tiles_and_passes_keep_the_aovs_of_every_pixel() {
    // Many tiles (in spread order) and one sample per dispatch: the AOVs are written
    // in each tile's first pass and must survive the later ones and land at their
    // pixel. Bound: identical to the single-dispatch render, bit for bit. With the
    // layer's synchronisation validation on, so that a missing barrier around the AOV
    // buffer's writes and copies is reported.
    let ctx = ashray::vk::VulkanContext::new(&ashray::vk::ContextOptions {
        validate: true,
        sync_validation: true,
        ..Default::default()
    })
    .expect("a Vulkan device with the validation layer (run scripts/setup.sh)");
    let messages = ctx.messages();
    let flat = FlatScene::from_scene(&builtin::cornell()).unwrap();
    let s = settings(37, 23, 3);
    let req = all(WorldFrame::default());
    let gpu = GpuRenderer::new(ctx.clone()).unwrap();
    let whole = gpu
        .render_with_aovs(&flat, &s, Some(&req))
        .unwrap()
        .1
        .unwrap();
    let mut tiled = GpuRenderer::new(ctx).unwrap();
    tiled.samples_per_tile = 64 * 3;
    tiled.samples_per_pass = 1;
    let (_, parts, st, _) = tiled.render_with_aovs(&flat, &s, Some(&req)).unwrap();
    assert!(st.tiles > 10, "{} tiles", st.tiles);
    let parts = parts.unwrap();
    if parts != whole {
        let dir = write_aov_failure("aov-tiled", &parts, &whole);
        panic!("tiled AOVs differ from one dispatch's ({})", dir.display());
    }
    assert_aovs_agree("aov-tiled-cpu", &parts, &cpu_aovs(&flat, &s, &req), 1e-6);
    drop((gpu, tiled));
    assert_clean(&messages);
}

/// The pixel-centre camera ray of (x, y) in f64, as trace.comp forms it.
fn centre_ray(flat: &FlatScene, s: &RenderSettings) -> impl Fn(u32, u32) -> (DVec3, DVec3) {
    let pc = frame_constants(flat, s).unwrap();
    let ortho = flat.camera.ortho_half_height.is_some();
    let (w, h) = (s.width as f64 * 0.5, s.height as f64 * 0.5);
    let d = |a: [f32; 3]| DVec3::from(a.map(|c| c as f64));
    move |x, y| {
        let sx = (x as f64 + 0.5 - w) / w;
        let sy = (h - (y as f64 + 0.5)) / h;
        let offset = sx * d(pc.u_scaled) + sy * d(pc.v_scaled);
        if ortho {
            (d(pc.eye) + offset, -d(pc.w))
        } else {
            (d(pc.eye), (offset - d(pc.w)).normalize())
        }
    }
}

/// What a pixel's ray hits in closed form: (t, normal facing the ray, object id,
/// material id), or `None` for a miss; `Err` where the ray grazes a silhouette too
/// closely for an f32 renderer to be held to the answer.
type Analytic = Result<Option<(f64, DVec3, u32, u32)>, ()>;

/// Checks every pixel of `a` against the closed form `expect` of its centre ray in
/// the flattened scene, with `to_file` mapping flattened points and lengths to the
/// reported ones. Bounds: depth and distance 1e-5 relative; normal 1e-5 per
/// component; position 1e-5 relative to max(1, |P|) against o + t·d; ids exact;
/// misses: +inf, zeros and ids 0.
fn check_closed_form(
    name: &str,
    a: &Aovs,
    ray: &dyn Fn(u32, u32) -> (DVec3, DVec3),
    view: DVec3,
    expect: &dyn Fn(DVec3, DVec3) -> Analytic,
    to_file: &dyn Fn(DVec3) -> DVec3,
    scale: f64,
) -> usize {
    let mut checked = 0;
    for y in 0..a.height {
        for x in 0..a.width {
            let p = a.pixel(x, y);
            let (o, d) = ray(x, y);
            let at = format!("{name} ({x}, {y}): {p:?}");
            match expect(o, d) {
                Err(()) => continue,
                Ok(None) => {
                    assert_eq!(*p, AovPixel::MISS, "{at}: expected a miss");
                    assert_eq!(p.mask(), 0.0);
                }
                Ok(Some((t, n, object, material))) => {
                    let depth = t * d.dot(view) / scale;
                    let close = |got: f32, want: f64| {
                        ((got as f64 - want) / want.abs().max(1e-30)).abs() <= 1e-5
                    };
                    assert!(close(p.distance, t / scale), "{at}: distance {}", t / scale);
                    assert!(close(p.depth, depth), "{at}: depth {depth}");
                    let pn = DVec3::from(p.normal.map(|c| c as f64));
                    assert!((pn - n).abs().max_element() <= 1e-5, "{at}: normal {n}");
                    let want = to_file(o + t * d);
                    let got = DVec3::from(p.position.map(|c| c as f64));
                    let err = (got - want).length() / want.length().max(1.0);
                    assert!(err <= 1e-5, "{at}: position {want} (error {err:.1e})");
                    assert_eq!((p.instance, p.material), (object, material), "{at}: ids");
                    assert_eq!(p.mask(), 1.0);
                }
            }
            checked += 1;
        }
    }
    checked
}

/// Ray-sphere in f64: the nearer positive root, or `Err` within `margin` of the
/// silhouette (relative discriminant).
fn sphere_hit(o: DVec3, d: DVec3, c: DVec3, r: f64, margin: f64) -> Result<Option<f64>, ()> {
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    if disc.abs() <= margin * r * r {
        return Err(());
    }
    if disc < 0.0 {
        return Ok(None);
    }
    let t = -b - disc.sqrt();
    Ok((t > 0.0).then_some(t))
}

#[test]
fn closed_form_depth_distance_normal_position_and_ids() {
    let paths = Paths::new();
    let s = RenderSettings {
        spp: 1,
        max_depth: 0,
        ..settings(48, 36, 1)
    };
    // A sphere before a plane, seen by a pinhole camera from +z: material 0 the plane
    // (object 2: after the sphere, object 1), material 1 the sphere. The camera
    // tilts, so that the plane's depth varies across the image.
    let (c, r) = (Vec3::new(0.4, 0.2, -1.0), 0.9);
    let plane_z = -3.5;
    let camera = Camera {
        eye: Vec3::new(0.3, 0.5, 4.0),
        center: Vec3::new(0.0, 0.0, -1.0),
        up: Vec3::Y,
        fovy_deg: 50.0,
        ortho_half_height: None,
    };
    let mut scene = Scene::empty("aov-closed-form", camera);
    scene.materials.push(builtin::diffuse([0.2, 0.4, 0.6]));
    scene.materials.push(builtin::diffuse([0.9, 0.5, 0.1]));
    scene.spheres.push(Sphere {
        center: c,
        radius: r,
        material: 1,
    });
    scene.planes.push(Plane {
        point: Vec3::new(0.0, 0.0, plane_z),
        normal: Vec3::Z,
        material: 0,
    });
    assert_eq!(scene.object(1), Some(ObjectRef::Sphere(0)));
    assert_eq!(scene.object(2), Some(ObjectRef::Plane(0)));
    // The closed form of a scene of this shape, in the scene's coordinates (as stored:
    // the f32 values).
    let closed_form = |scene: &Scene| {
        let c = scene.spheres[0].center.as_dvec3();
        let r = scene.spheres[0].radius as f64;
        let plane_z = scene.planes[0].point.z as f64;
        move |o: DVec3, d: DVec3| -> Analytic {
            if let Some(t) = sphere_hit(o, d, c, r, 1e-3)? {
                return Ok(Some((t, (o + t * d - c) / r, 1, 2)));
            }
            let t = (plane_z - o.z) / d.z;
            Ok((t > 0.0).then_some((t, DVec3::Z, 2, 1)))
        }
    };
    let expect = closed_form(&scene);
    // The scene as loaded from a file with this frame: P = flat / scale + origin.
    let frame = WorldFrame {
        origin: DVec3::new(100.0, -7.0, 3.0),
        scale: 0.5,
    };
    for (label, frame) in [("scene", WorldFrame::default()), ("file", frame)] {
        let flat = FlatScene::from_scene(&scene).unwrap();
        let req = all(frame);
        let gpu = paths
            .gpu
            .render_with_aovs(&flat, &s, Some(&req))
            .unwrap()
            .1
            .unwrap();
        let cpu = cpu_aovs(&flat, &s, &req);
        let view = -DVec3::from(frame_constants(&flat, &s).unwrap().w.map(|c| c as f64));
        let to_file = |p: DVec3| p / frame.scale + frame.origin;
        for (who, a) in [("gpu", &gpu), ("cpu", &cpu)] {
            let n = check_closed_form(
                &format!("{label} {who}"),
                a,
                &centre_ray(&flat, &s),
                view,
                &expect,
                &to_file,
                frame.scale,
            );
            assert!(n * 100 >= 95 * a.pixels.len(), "{n} pixels checked");
        }
    }

    // Orthographic, looking straight at the plane from 6 above it, and a sphere off to
    // the side with misses around it: Z = distance = 6 on the plane.
    let camera = Camera {
        eye: Vec3::new(0.0, 6.0, 0.0),
        center: Vec3::ZERO,
        up: Vec3::Z,
        fovy_deg: 45.0,
        ortho_half_height: Some(2.0),
    };
    let mut ortho = Scene::empty("aov-ortho", camera);
    ortho.materials.push(builtin::diffuse([0.5; 3]));
    ortho.planes.push(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        material: 0,
    });
    let flat = FlatScene::from_scene(&ortho).unwrap();
    let req = all(WorldFrame::default());
    let gpu = paths
        .gpu
        .render_with_aovs(&flat, &s, Some(&req))
        .unwrap()
        .1
        .unwrap();
    let cpu = cpu_aovs(&flat, &s, &req);
    for a in [&gpu, &cpu] {
        assert!(
            a.pixels.iter().all(|p| p.depth == 6.0 && p.distance == 6.0),
            "{:?}",
            a.pixels[0]
        );
        assert!(a
            .pixels
            .iter()
            .all(|p| p.normal == [0.0, 1.0, 0.0] && p.instance == 1));
    }

    // Far from the origin: the flattened scene is placed camera-relative (an offset of
    // minus the eye); positions still come back in the scene's coordinates.
    let far = DVec3::new(5000.0, -3000.0, 250.0);
    let moved = scene.transformed(1.0, far.as_vec3());
    let flat = FlatScene::from_scene(&moved).unwrap();
    assert_ne!(
        flat.offset,
        Vec3::ZERO,
        "the far scene is placed camera-relative"
    );
    let gpu = paths
        .gpu
        .render_with_aovs(&flat, &s, Some(&req))
        .unwrap()
        .1
        .unwrap();
    let cpu = cpu_aovs(&flat, &s, &req);
    let view = -DVec3::from(frame_constants(&flat, &s).unwrap().w.map(|c| c as f64));
    let offset = flat.offset.as_dvec3();
    let far_form = closed_form(&moved);
    let expect_far = move |o: DVec3, d: DVec3| far_form(o - offset, d);
    let to_scene = |p: DVec3| p - offset;
    for (who, a) in [("gpu", &gpu), ("cpu", &cpu)] {
        let n = check_closed_form(
            &format!("far {who}"),
            a,
            &centre_ray(&flat, &s),
            view,
            &expect_far,
            &to_scene,
            1.0,
        );
        assert!(n * 100 >= 95 * a.pixels.len(), "{n} pixels checked");
    }
    paths.finish();
}

/// Three quads side by side along X (centres −2.5, 0, 2.5) in a glTF file with three
/// materials: the left quad uses material 2, the middle one none (glTF's default
/// material), the right one material 0, so the loader meets them in another order
/// than the file's.
fn three_quads(dir: &Path) -> PathBuf {
    let mut bin = Vec::new();
    for cx in [-2.5f32, 0.0, 2.5] {
        for (x, y) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            for v in [cx + x, y, 0.0] {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.join("quads.bin"), &bin).unwrap();
    let quad = |k: usize| {
        serde_json::json!({"bufferView": 0, "byteOffset": 48 * k, "componentType": 5126,
            "count": 4, "type": "VEC3",
            "min": [-3.5 + 2.5 * k as f64, -1.0, 0.0], "max": [-1.5 + 2.5 * k as f64, 1.0, 0.0]})
    };
    let prim = |k: usize, m: Option<usize>| {
        let mut p = serde_json::json!({"attributes": {"POSITION": k}, "indices": 3});
        if let Some(m) = m {
            p["material"] = m.into();
        }
        serde_json::json!({"primitives": [p]})
    };
    let mat = |c: [f64; 3]| {
        serde_json::json!({"pbrMetallicRoughness": {"baseColorFactor": [c[0], c[1], c[2], 1.0],
            "metallicFactor": 0.0}})
    };
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [{"mesh": 0}, {"mesh": 1}, {"mesh": 2}],
        "meshes": [prim(0, Some(2)), prim(1, None), prim(2, Some(0))],
        "materials": [mat([0.8, 0.1, 0.1]), mat([0.1, 0.8, 0.1]), mat([0.1, 0.1, 0.8])],
        "buffers": [{"uri": "quads.bin", "byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 144},
                        {"buffer": 0, "byteOffset": 144, "byteLength": 12}],
        "accessors": [quad(0), quad(1), quad(2),
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6, "znear": 0.1}}],
    });
    let mut doc = doc;
    // A camera on +Z looking down −Z at the row (X to the right in the image).
    doc["nodes"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"camera": 0, "translation": [0.0, 0.0, 12.0]}));
    doc["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(3.into());
    let path = dir.join("quads.gltf");
    std::fs::write(&path, doc.to_string()).unwrap();
    path
}

#[test]
fn material_ids_are_the_files_indices() {
    // The `material` AOV names the glTF file's material (index + 1), not the order the
    // loader stored them in, and glTF's default material one past the file's three:
    // left quad 3, middle 4, right 1. The centre pixel of each quad, GPU and CPU.
    let dir = tempfile::tempdir().unwrap();
    let loaded = ashray::scene::gltf::load(&three_quads(dir.path()), &Default::default()).unwrap();
    // Stored in the order first used: file material 2, the default, file material 0.
    assert_eq!(loaded.scene.material_ids, [3, 4, 1]);
    let flat = FlatScene::from_scene(&loaded.scene).unwrap();
    let s = settings(96, 24, 1);
    let req = all(loaded.frame);
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let (_, gpu_aovs, _, _) = gpu.render_with_aovs(&flat, &s, Some(&req)).unwrap();
    let gpu_aovs = gpu_aovs.unwrap();
    for (what, a) in [("gpu", &gpu_aovs), ("cpu", &cpu_aovs(&flat, &s, &req))] {
        // Columns of the quads' centres: x = −2.5, 0, 2.5 projected by the camera.
        let tan = (0.3f64).tan() * 96.0 / 24.0;
        let column = |x: f64| (48.0 + 48.0 * x / 12.0 / tan) as u32;
        let ids: Vec<u32> = [-2.5, 0.0, 2.5]
            .iter()
            .map(|&x| a.pixel(column(x), 12).material)
            .collect();
        assert_eq!(ids, [3, 4, 1], "{what}");
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn object_ids_name_the_placements_and_survive_unrolling_the_instances() {
    // CPU reference (the GPU agrees by the test above). Every hit's object id names a
    // placement whose material is the hit's; the instanced scene and the same scene
    // with its instances unrolled into world-space meshes give the same ids, pixel by
    // pixel (same object numbering by [`Scene::object`]'s rule).
    let s = settings(64, 48, 1);
    for (name, scene) in [
        ("instances", builtin::instances_scene()),
        ("cornell", builtin::cornell()),
        ("textured", gltf("tests/data/oracle/textured.gltf").0),
        (
            "SimpleInstancing",
            gltf("SimpleInstancing/glTF-Binary/SimpleInstancing.glb").0,
        ),
    ] {
        let req = all(WorldFrame::default());
        let a = cpu_aovs(&FlatScene::from_scene(&scene).unwrap(), &s, &req);
        let unrolled = scene.without_instancing();
        let b = cpu_aovs(&FlatScene::from_scene(&unrolled).unwrap(), &s, &req);
        let mut seen = std::collections::BTreeSet::new();
        for (p, q) in a.pixels.iter().zip(&b.pixels) {
            if !p.hit() {
                assert_eq!((p.instance, q.instance), (0, 0), "{name}");
                continue;
            }
            seen.insert(p.instance);
            let material = match scene.object(p.instance) {
                Some(ObjectRef::Mesh(i)) => scene.meshes[i].material,
                Some(ObjectRef::Instance { mesh, .. }) => scene.instanced[mesh].mesh.material,
                Some(ObjectRef::Sphere(i)) => scene.spheres[i].material,
                Some(ObjectRef::Plane(i)) => scene.planes[i].material,
                None => panic!("{name}: id {} names nothing", p.instance),
            };
            let id = scene
                .material_ids
                .get(material as usize)
                .copied()
                .unwrap_or(material + 1);
            assert_eq!(p.material, id, "{name}: {p:?}");
            // Unrolled, an instance is a world-space mesh of the same id.
            if q.hit() {
                assert_eq!(q.instance, p.instance, "{name}: {p:?} vs {q:?}");
                assert!(matches!(
                    unrolled.object(q.instance),
                    Some(ObjectRef::Mesh(_))
                        | Some(ObjectRef::Sphere(_))
                        | Some(ObjectRef::Plane(_))
                ));
            }
        }
        let differ = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(p, q)| p.instance != q.instance)
            .count();
        eprintln!(
            "{name}: {} objects seen, {differ} pixels differ unrolled",
            seen.len()
        );
        // Unrolling moves the triangles by M in f32: a silhouette pixel may flip.
        assert!(differ * 200 <= a.pixels.len(), "{name}: {differ} pixels");
        assert!(seen.len() > 1, "{name}: several objects in view");
    }
}

/// The channels of an OpenEXR file (name, sample type), and its samples by name.
fn read_exr(path: &Path) -> Vec<(String, exr::prelude::SampleType, exr::prelude::FlatSamples)> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .unwrap();
    assert_eq!(image.layer_data.len(), 1, "one part");
    image.layer_data[0]
        .channel_data
        .list
        .iter()
        .map(|c| {
            let ty = match c.sample_data {
                FlatSamples::F16(_) => SampleType::F16,
                FlatSamples::F32(_) => SampleType::F32,
                FlatSamples::U32(_) => SampleType::U32,
            };
            (c.name.to_string(), ty, c.sample_data.clone())
        })
        .collect()
}

#[test]
fn exr_files_hold_the_documented_channels_and_types() {
    use exr::prelude::{FlatSamples, SampleType};
    let scene = builtin::spheres();
    let flat = FlatScene::from_scene(&scene).unwrap();
    let s = settings(24, 18, 1);
    let req = all(WorldFrame::default());
    let aovs = cpu_aovs(&flat, &s, &req);
    let (image, _) = ashray::render::render_cpu(&flat, &s).unwrap();
    let dir = out_dir();
    // Everything, with the image's R, G, B: the file `-o NAME.exr --aov all` writes.
    let path = dir.join("aov-all.exr");
    ashray::output::write_aovs(&path, Some(&image), &aovs).unwrap();
    let channels = read_exr(&path);
    let names: Vec<&str> = channels.iter().map(|c| c.0.as_str()).collect();
    // (OpenEXR stores channels sorted by name.)
    assert_eq!(
        names,
        [
            "Albedo.B", "Albedo.G", "Albedo.R", "B", "G", "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z",
            "R", "Z", "distance", "instance", "mask", "material"
        ]
    );
    for (name, ty, samples) in &channels {
        let id = name == "instance" || name == "material";
        assert_eq!(
            *ty,
            if id { SampleType::U32 } else { SampleType::F32 },
            "{name}"
        );
        assert_eq!(samples.len(), aovs.pixels.len(), "{name}");
        let value = |k: usize| -> Option<f32> {
            let p = &aovs.pixels[k];
            Some(match name.as_str() {
                "R" => image.pixels[k][0],
                "G" => image.pixels[k][1],
                "B" => image.pixels[k][2],
                "Z" => p.depth,
                "distance" => p.distance,
                "mask" => p.mask(),
                "N.X" => p.normal[0],
                "N.Y" => p.normal[1],
                "N.Z" => p.normal[2],
                "Albedo.R" => p.albedo[0],
                "Albedo.G" => p.albedo[1],
                "Albedo.B" => p.albedo[2],
                "P.X" => p.position[0],
                "P.Y" => p.position[1],
                "P.Z" => p.position[2],
                _ => return None,
            })
        };
        match samples {
            FlatSamples::U32(v) => {
                let want: Vec<u32> = aovs
                    .pixels
                    .iter()
                    .map(|p| {
                        if name == "instance" {
                            p.instance
                        } else {
                            p.material
                        }
                    })
                    .collect();
                assert_eq!(v, &want, "{name}");
            }
            FlatSamples::F32(v) => {
                for (k, got) in v.iter().enumerate() {
                    assert_eq!(
                        got.to_bits(),
                        value(k).unwrap().to_bits(),
                        "{name} sample {k}"
                    );
                }
            }
            FlatSamples::F16(_) => panic!("{name}: f16"),
        }
    }
    // The scene has misses (sky) and hits: both kinds of value are in the file.
    assert!(aovs.pixels.iter().any(|p| p.hit()) && aovs.pixels.iter().any(|p| !p.hit()));

    // A subset, alone (the sidecar of a PNG).
    let subset = Aovs {
        channels: AovSet::parse("instance,depth").unwrap(),
        ..aovs.clone()
    };
    let path = dir.join("aov-subset.aov.exr");
    ashray::output::write_aovs(&path, None, &subset).unwrap();
    let names: Vec<String> = read_exr(&path).into_iter().map(|c| c.0).collect();
    assert_eq!(names, ["Z", "instance"]);
}

#[test]
fn the_name_rule_puts_aovs_beside_a_png_and_inside_an_exr() {
    use ashray::output::aov_path;
    assert_eq!(
        aov_path(Path::new("out/rgb_0001.png")),
        Some(PathBuf::from("out/rgb_0001.aov.exr"))
    );
    assert_eq!(
        aov_path(Path::new("a.b.PNG")),
        Some(PathBuf::from("a.b.aov.exr"))
    );
    assert_eq!(aov_path(Path::new("out/rgb.exr")), None);
}

fn ashray(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ashray"))
        .args(args)
        .output()
        .expect("runs the binary")
}

#[test]
fn the_command_line_writes_the_aov_files() {
    let dir = out_dir().join("aov-cli");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("rgb_0001.png");
    let sidecar = dir.join("rgb_0001.aov.exr");
    let common = [
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "1",
        "--no-cache",
    ];
    let run = |extra: &[&str]| {
        let mut args = vec!["render", "builtin:cornell"];
        args.extend_from_slice(&common);
        args.extend_from_slice(extra);
        ashray(&args)
    };
    let ok = |out: &std::process::Output| {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    // A PNG: the AOVs beside it; the JSON says which and where.
    let stdout = ok(&run(&[
        "-o",
        png.to_str().unwrap(),
        "--aov",
        "depth,instance",
        "--json",
        "--validate",
    ]));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["aov"]["channels"], serde_json::json!(["Z", "instance"]));
    assert_eq!(v["aov"]["file"], sidecar.to_str().unwrap());
    assert_eq!(v["specialization"]["aovs"], true);
    assert_eq!(v["validation_messages"], 0);
    assert!(png.exists());
    let gpu = read_exr(&sidecar);
    assert_eq!(
        gpu.iter().map(|c| c.0.as_str()).collect::<Vec<_>>(),
        ["Z", "instance"]
    );
    // The CPU reference writes the same ids.
    let cpu_png = dir.join("cpu.png");
    ok(&run(&[
        "-o",
        cpu_png.to_str().unwrap(),
        "--aov",
        "depth,instance",
        "--cpu",
    ]));
    let cpu = read_exr(&dir.join("cpu.aov.exr"));
    assert_eq!(gpu[1].2, cpu[1].2, "instance ids, GPU vs CPU");
    // An EXR: one file, R, G, B and the AOVs.
    let exr = dir.join("all.exr");
    ok(&run(&["-o", exr.to_str().unwrap(), "--aov", "all"]));
    assert!(!dir.join("all.aov.exr").exists());
    let names: Vec<String> = read_exr(&exr).into_iter().map(|c| c.0).collect();
    assert_eq!(names.len(), 17);
    assert!(["R", "G", "B", "Z", "mask", "material"]
        .iter()
        .all(|n| names.iter().any(|m| m == n)));
    // Without --aov nothing else is written, and the pipeline leaves the AOVs out.
    let plain = dir.join("plain.png");
    let stdout = ok(&run(&["-o", plain.to_str().unwrap(), "--json"]));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["specialization"]["aovs"], false);
    assert!(v["aov"].is_null());
    assert!(!dir.join("plain.aov.exr").exists());
    // An unknown name is an error, in one image and in many.
    let out = run(&["-o", plain.to_str().unwrap(), "--aov", "depth,colour"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown output 'colour'"));
    let orbit = dir.join("orbit_#.png");
    let out = run(&[
        "-o",
        orbit.to_str().unwrap(),
        "--aov",
        "colour",
        "--orbit",
        "2",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown output 'colour'"));
    assert!(!dir.join("orbit_0.png").exists());
    // Many views: each view's AOVs beside its image (tests/batch.rs checks them).
    ok(&run(&[
        "-o",
        orbit.to_str().unwrap(),
        "--aov",
        "depth",
        "--orbit",
        "2",
    ]));
    for v in 0..2 {
        let names: Vec<String> = read_exr(&dir.join(format!("orbit_{v}.aov.exr")))
            .into_iter()
            .map(|c| c.0)
            .collect();
        assert_eq!(names, ["Z"], "view {v}");
    }
}
