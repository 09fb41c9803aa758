//! Hostile and careless glTF input, each case built here in a fresh folder: a clear
//! error naming the file and the problem (or a render with a warning), never a panic,
//! a hang, gigabytes of memory, or a file read from outside the scene's folder.
mod common;

use std::path::{Path, PathBuf};

use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::gltf::{load, GltfOptions, Loaded};
use serde_json::{json, Value};

/// One triangle (z = 0, UVs at its corners), a camera looking at it, a point light, and
/// whatever `edit` changes; written as `scene.gltf` with its geometry in `tri.bin`.
fn write_scene(dir: &Path, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut bin = Vec::new();
    for v in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        v.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for v in [[0.0f32, 1.0], [1.0, 1.0], [0.0, 0.0]] {
        v.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend(i.to_le_bytes());
    }
    std::fs::write(dir.join("tri.bin"), &bin).unwrap();
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0.3, 0.3, 3.0]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6, "znear": 0.01}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}],
        "buffers": [{"byteLength": bin.len(), "uri": "tri.bin"}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 24},
            {"buffer": 0, "byteOffset": 60, "byteLength": 6}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ]
    });
    edit(&mut doc);
    let path = dir.join("scene.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

/// A 2×2 PNG (flat normal-map blue) beside the scene, as `name`.
fn write_png(dir: &Path, name: &str) {
    image::RgbaImage::from_pixel(2, 2, image::Rgba([128, 128, 255, 255]))
        .save(dir.join(name))
        .unwrap();
}

/// A material with a normal map read from `uri`.
fn normal_mapped(doc: &mut Value, uri: &str) {
    doc["images"] = json!([{ "uri": uri }]);
    doc["textures"] = json!([{ "source": 0 }]);
    doc["materials"] = json!([{ "normalTexture": { "index": 0 } }]);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
}

fn load_with(path: &Path, opts: &GltfOptions) -> anyhow::Result<Loaded> {
    load(path, opts)
}

/// The load's error, which must name the scene file and contain `needle`.
fn refused(path: &Path, needle: &str) -> String {
    match load_with(path, &GltfOptions::default()) {
        Ok(_) => panic!(
            "{} loaded; expected an error with '{needle}'",
            path.display()
        ),
        Err(e) => {
            let msg = format!("{e:#}");
            assert!(
                msg.contains(&path.display().to_string()),
                "the error must name the file: {msg}"
            );
            assert!(msg.contains(needle), "expected '{needle}' in: {msg}");
            msg
        }
    }
}

fn renders(loaded: &Loaded) {
    let flat = FlatScene::from_scene(&loaded.scene).unwrap();
    let s = RenderSettings {
        width: 16,
        height: 12,
        spp: 1,
        ..Default::default()
    };
    let (img, _) = render_cpu(&flat, &s).unwrap();
    assert!(img.pixels.iter().flatten().all(|c| c.is_finite()));
}

#[test]
fn what_the_gltf_crate_would_panic_on_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = write_scene(d, |doc| {
        doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)
    });
    refused(
        &p,
        "attribute POSITION refers to accessor 99, but the file has 3",
    );
    let p = write_scene(
        d,
        |doc| doc["cameras"][0] = json!({"type": "perspective", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0, "zfar": 1}}),
    );
    refused(
        &p,
        "camera 0 is of type \"perspective\" but has no \"perspective\" object",
    );
    let p = write_scene(d, |doc| {
        doc["images"] = json!([{"bufferView": 0}]);
    });
    refused(&p, "image 0 has a bufferView but no mimeType");
    let p = write_scene(d, |doc| doc["images"] = json!([{}]));
    refused(&p, "image 0 has neither a uri nor a bufferView");
    let p = write_scene(d, |doc| doc["buffers"][0]["uri"] = json!("%FF.bin"));
    refused(&p, "does not decode to UTF-8");
}

#[test]
fn normal_mapped_geometry_is_checked_before_tangent_generation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_png(d, "n.png");
    // Indices past the vertex count.
    let p = write_scene(d, |doc| {
        normal_mapped(doc, "n.png");
    });
    std::fs::write(d.join("tri.bin"), {
        let mut b = std::fs::read(d.join("tri.bin")).unwrap();
        b[60..66].copy_from_slice(&[0, 0, 1, 0, 99, 0]);
        b
    })
    .unwrap();
    refused(&p, "indexes vertex [0, 1, 99], but the mesh has 3");
    // A non-finite position (which would make MikkTSpace's welding loop forever).
    for (bad, what) in [(f32::NAN, "NaN"), (f32::INFINITY, "Inf")] {
        let p = write_scene(d, |doc| normal_mapped(doc, "n.png"));
        let mut b = std::fs::read(d.join("tri.bin")).unwrap();
        b[12..16].copy_from_slice(&bad.to_le_bytes());
        std::fs::write(d.join("tri.bin"), b).unwrap();
        let msg = refused(&p, "vertex 1 is not finite");
        assert!(msg.contains("primitive 0"), "{what}: {msg}");
    }
    // Three equal corners: valid glTF; it renders (the face gets no tangent).
    let p = write_scene(d, |doc| normal_mapped(doc, "n.png"));
    let mut b = std::fs::read(d.join("tri.bin")).unwrap();
    b[12..36].copy_from_slice(&[0u8; 24]);
    std::fs::write(d.join("tri.bin"), b).unwrap();
    renders(&load_with(&p, &GltfOptions::default()).unwrap());
}

#[test]
fn uris_resolve_inside_the_scene_folder_only() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene");
    std::fs::create_dir(&scene).unwrap();
    // A file beside the scene's folder that no URI may reach without --asset-root.
    let outside = dir.path().join("outside");
    std::fs::create_dir(&outside).unwrap();
    let bin = {
        write_scene(&scene, |_| {});
        std::fs::read(scene.join("tri.bin")).unwrap()
    };
    std::fs::write(outside.join("tri.bin"), &bin).unwrap();
    write_png(&outside, "n.png");
    std::os::unix::fs::symlink(outside.join("tri.bin"), scene.join("link.bin")).unwrap();
    // A decoy named by the literal percent-encoded string: the decoded URI is the one
    // resolved (and refused), not this file.
    std::fs::write(scene.join("%2e%2e%2Foutside%2Ftri.bin"), &bin).unwrap();
    for uri in [
        "../outside/tri.bin",
        "%2e%2e/outside/tri.bin",
        "%2e%2e%2Foutside%2Ftri.bin",
        "link.bin",
        "../../../../../../etc/passwd",
    ] {
        let p = write_scene(&scene, |doc| doc["buffers"][0]["uri"] = json!(uri));
        refused(&p, "outside the scene's folder");
    }
    for uri in [
        "/etc/shadow",
        "/proc/self/environ",
        "/dev/zero",
        "/dev/stdin",
        "file:///etc/passwd",
    ] {
        let p = write_scene(&scene, |doc| doc["buffers"][0]["uri"] = json!(uri));
        refused(&p, "relative to its own folder");
    }
    // Images follow the same policy, and a refusal is an error, not a skipped texture.
    let p = write_scene(&scene, |doc| normal_mapped(doc, "../outside/n.png"));
    refused(&p, "outside the scene's folder");
    // --asset-root widens it.
    let wide = GltfOptions {
        asset_roots: vec![outside.clone()],
        ..Default::default()
    };
    let p = write_scene(&scene, |doc| {
        doc["buffers"][0]["uri"] = json!("../outside/tri.bin");
        normal_mapped(doc, "../outside/n.png");
    });
    let loaded = load_with(&p, &wide).unwrap();
    assert_eq!(loaded.scene.textures.len(), 1, "{:?}", loaded.warnings);
    // A legitimate percent-encoded name.
    std::fs::write(scene.join("my model.bin"), &bin).unwrap();
    let p = write_scene(&scene, |doc| {
        doc["buffers"][0]["uri"] = json!("my%20model.bin")
    });
    renders(&load_with(&p, &GltfOptions::default()).unwrap());
}

#[test]
fn special_and_oversized_files_are_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A FIFO: opening it for reading would block until a writer came.
    let fifo = d.join("fifo.bin");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let p = write_scene(d, |doc| doc["buffers"][0]["uri"] = json!("fifo.bin"));
    refused(&p, "is not a regular file");
    // A scene file that is a symlink to /dev/zero, or a FIFO itself.
    let zero = d.join("zero.gltf");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    refused(&zero, "is not a regular file");
    refused(&fifo, "is not a regular file");
    // A scene file above the size limit (sparse: nothing is written to disk).
    let big = d.join("big.glb");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(ashray::scene::gltf::files::MAX_SCENE_FILE + 1)
        .unwrap();
    refused(&big, "ashray reads scene files of at most");
    // A huge .bin named by three buffers of byteLength 1: one byte is read of each,
    // so this loads (the buffers are unused) without reading gigabytes.
    let huge = d.join("huge.bin");
    let f = std::fs::File::create(&huge).unwrap();
    f.set_len(3 << 30).unwrap();
    let p = write_scene(d, |doc| {
        let b = doc["buffers"][0].clone();
        doc["buffers"] = json!([b, {"byteLength": 1, "uri": "huge.bin"},
            {"byteLength": 1, "uri": "huge.bin"}, {"byteLength": 1, "uri": "huge.bin"}]);
    });
    load_with(&p, &GltfOptions::default()).unwrap();
    // A byteLength larger than the file.
    let p = write_scene(d, |doc| doc["buffers"][0]["byteLength"] = json!(1000));
    refused(
        &p,
        "holds 68 bytes, but the buffer declares byteLength 1000",
    );
}

#[test]
fn tiny_files_cannot_claim_huge_memory_or_time() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A sparse POSITION accessor of 89,478,485 vertices and no buffer view: 1 GiB of
    // zeros from a few hundred bytes.
    let p = write_scene(d, |doc| {
        doc["accessors"][0] = json!({"componentType": 5126, "count": 89_478_485u64, "type": "VEC3",
            "min": [0, 0, 0], "max": [1, 1, 0],
            "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5123},
                       "values": {"bufferView": 0}}});
        doc["meshes"][0]["primitives"][0]
            .as_object_mut()
            .unwrap()
            .remove("indices");
        doc["meshes"][0]["primitives"][0]["attributes"]
            .as_object_mut()
            .unwrap()
            .remove("TEXCOORD_0");
    });
    refused(&p, "past this file's budget");
    // A million EXT_mesh_gpu_instancing instances from a sparse accessor.
    let p = write_scene(d, |doc| {
        doc["extensionsUsed"] = json!(["EXT_mesh_gpu_instancing"]);
        doc["accessors"].as_array_mut().unwrap().push(
            json!({"componentType": 5126, "count": 1_000_000, "type": "VEC3",
                "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5123},
                           "values": {"bufferView": 0}}}),
        );
        doc["nodes"][0]["extensions"] =
            json!({"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": 3}}});
    });
    refused(&p, "places 1000000 instances");
    // More punctual lights than the loader takes.
    let n = ashray::scene::gltf::MAX_PUNCTUAL_LIGHTS + 1;
    let p = write_scene(d, |doc| {
        doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
        doc["extensions"] =
            json!({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 1.0}]}});
        let nodes = doc["nodes"].as_array_mut().unwrap();
        let first = nodes.len();
        for _ in 0..n {
            nodes.push(json!({"extensions": {"KHR_lights_punctual": {"light": 0}}}));
        }
        doc["scenes"][0]["nodes"] = json!((0..first + n).collect::<Vec<_>>());
    });
    refused(&p, &format!("places {n} punctual lights"));
    // An image (8192², 256 MiB as RGBA8) used in four slots through four images with the same URI is
    // decoded once, and counts once against the texel budget.
    image::GrayImage::new(8192, 8192)
        .save(d.join("grey.png"))
        .unwrap();
    let p = write_scene(d, |doc| {
        doc["images"] = json!([{"uri": "grey.png"}, {"uri": "grey.png"}, {"uri": "./grey.png"}, {"uri": "grey.png"}]);
        doc["textures"] = json!([{"source": 0}, {"source": 1}, {"source": 2}, {"source": 3}]);
        doc["materials"] = json!([{"pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0}, "metallicRoughnessTexture": {"index": 1}},
            "occlusionTexture": {"index": 2}, "emissiveTexture": {"index": 3}}]);
        doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    });
    let loaded = load_with(&p, &GltfOptions::default()).unwrap();
    // Base colour and emissive are sRGB, metallic-roughness linear: two textures.
    assert_eq!(loaded.scene.textures.len(), 2, "{:?}", loaded.warnings);
}

/// The triangle scene with a point light, everything scaled by `k` through the nodes.
fn scaled_scene(dir: &Path, k: f64) -> PathBuf {
    write_scene(dir, |doc| {
        doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
        doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [
            {"type": "point", "intensity": 10.0 * k * k}]}});
        doc["nodes"] = json!([
            {"mesh": 0, "scale": [k, k, k]},
            {"camera": 0, "translation": [0.3 * k, 0.3 * k, 3.0 * k]},
            {"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0.3 * k, 0.3 * k, 2.0 * k]}
        ]);
        doc["scenes"][0]["nodes"] = json!([0, 1, 2]);
        doc["cameras"][0]["perspective"]["znear"] = json!(0.01 * k);
    })
}

#[test]
fn the_unit_of_length_does_not_change_the_image() {
    // A scene's size far from 1 overflows or underflows f32 in the renderers' squared
    // lengths and triple products (black at 1e10 before the world was rescaled by a
    // power of two); rescaled, every scale gives the same image, to the last bit on
    // the CPU path (a power of two changes no mantissa).
    let dir = tempfile::tempdir().unwrap();
    let s = RenderSettings {
        width: 24,
        height: 16,
        spp: 2,
        ..Default::default()
    };
    let image = |k: f64| {
        let loaded = load_with(&scaled_scene(dir.path(), k), &GltfOptions::default()).unwrap();
        let flat = FlatScene::from_scene(&loaded.scene).unwrap();
        render_cpu(&flat, &s).unwrap().0.pixels
    };
    let reference = image(1.0);
    assert!(
        reference.iter().flatten().any(|&c| c > 0.1),
        "the reference is lit"
    );
    // Scales that are powers of two: bit for bit. Others round each vertex once (the
    // f64 node transform to f32): relMSE = mean((a − b)²/(b² + 10⁻²)) below 10⁻⁴, the
    // bound of `ashray stability`'s placement case.
    for k in [2f64.powi(-50), 2f64.powi(40), 2f64.powi(60)] {
        assert!(
            image(k) == reference,
            "scale {k:e}: the image differs from scale 1"
        );
    }
    for k in [1e-15, 1e-9, 1e10, 1e12, 1e18] {
        let img = image(k);
        let rel: f64 = img
            .iter()
            .flatten()
            .zip(reference.iter().flatten())
            .map(|(&a, &b)| ((a - b) as f64).powi(2) / ((b as f64).powi(2) + 1e-2))
            .sum::<f64>()
            / (3 * img.len()) as f64;
        assert!(rel < 1e-4, "scale {k:e}: relMSE {rel:.2e} against scale 1");
    }
}

#[test]
fn absurd_texture_coordinates_give_finite_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_png(d, "c.png");
    let base = |doc: &mut Value| {
        doc["images"] = json!([{ "uri": "c.png" }]);
        doc["textures"] = json!([{ "source": 0 }]);
        doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
        doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    };
    let p = write_scene(d, |doc| {
        base(doc);
        doc["extensionsUsed"] = json!(["KHR_texture_transform"]);
        doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] =
            json!({"KHR_texture_transform": {"offset": [1e38, -1e38], "scale": [1e38, 1e38]}});
    });
    renders(&load_with(&p, &GltfOptions::default()).unwrap());
    let p = write_scene(d, base);
    let mut b = std::fs::read(d.join("tri.bin")).unwrap();
    for k in 0..6 {
        b[36 + 4 * k..40 + 4 * k]
            .copy_from_slice(&(3e38f32 * if k % 2 == 0 { 1.0 } else { -1.0 }).to_le_bytes());
    }
    std::fs::write(d.join("tri.bin"), b).unwrap();
    renders(&load_with(&p, &GltfOptions::default()).unwrap());
}

#[test]
fn inputs_the_fuzzer_found_are_clear_errors_or_render() {
    // tests/data/fuzz-found/ (README there): each through the real binary, as a user
    // would run it. An error exits 1, names the file and leaves no image; a render
    // exits 0 with a complete image.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz-found");
    let out_dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, Option<&str>)] = &[
        (
            "attribute-accessor-past-the-end.gltf",
            Some("attribute POSITION refers to accessor 7, but the file has 2"),
        ),
        ("bounds-min-3e38-no-camera.gltf", Some("invalid camera")),
        (
            "buffer-uri-dev-urandom.gltf",
            Some("relative to its own folder"),
        ),
        (
            "buffer-uri-dev-zero.gltf",
            Some("relative to its own folder"),
        ),
        (
            "camera-orthographic-without-orthographic.gltf",
            Some("camera 0 is of type \"orthographic\" but has no \"orthographic\" object"),
        ),
        (
            "camera-perspective-without-perspective.gltf",
            Some("camera 0 is of type \"perspective\" but has no \"perspective\" object"),
        ),
        ("camera-yfov-negative.gltf", Some("vertical field of view")),
        (
            "image-bufferview-without-mimetype.gltf",
            Some("image 0 has a bufferView but no mimeType"),
        ),
        ("normal-map-on-degenerate-triangle.gltf", None),
        (
            "normal-map-on-inf-scalar-positions.glb",
            Some("is not finite"),
        ),
        (
            "normal-map-on-nan-vertices.glb",
            Some("vertex 0 is not finite"),
        ),
        (
            "outside/buffer-uri-etc-passwd.gltf",
            Some("outside the scene's folder"),
        ),
        (
            "outside/buffer-uri-parent.gltf",
            Some("outside the scene's folder"),
        ),
        (
            "outside/buffer-uri-percent-parent.gltf",
            Some("outside the scene's folder"),
        ),
        (
            "outside/image-uri-parent.gltf",
            Some("outside the scene's folder"),
        ),
    ];
    for (i, (name, expected)) in cases.iter().enumerate() {
        let file = root.join(name);
        let out = out_dir.path().join(format!("{i}.png"));
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_ashray"))
            .args(["render", file.to_str().unwrap(), "--cpu", "--width", "16"])
            .args(["--height", "12", "--spp", "1", "-o", out.to_str().unwrap()])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        match expected {
            Some(needle) => {
                assert_eq!(run.status.code(), Some(1), "{name}: {stderr}");
                let line = stderr
                    .lines()
                    .find(|l| l.starts_with("error:"))
                    .unwrap_or("");
                assert!(
                    line.contains(name.rsplit('/').next().unwrap()) && line.contains(needle),
                    "{name}: expected the file and '{needle}' in: {stderr}"
                );
                assert!(!out.exists(), "{name}: an image was written");
            }
            None => {
                assert!(run.status.success(), "{name}: {stderr}");
                image::open(&out).unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
    }
}

#[test]
fn a_scene_too_large_for_the_device_is_refused_before_the_bvh_build() {
    // The device's own limit passes the one-triangle scene; the same device with a
    // storage-buffer range of 40 bytes (less than one primitive) refuses it, naming what
    // does not fit.
    let (ctx, messages) = common::validated_context();
    let dir = tempfile::tempdir().unwrap();
    let loaded = load_with(&write_scene(dir.path(), |_| {}), &GltfOptions::default()).unwrap();
    ashray::render::gpu::check_scene_fits(&ctx.info, &loaded.scene).unwrap();
    let mut small = ctx.info.clone();
    small.max_storage_buffer_range = 40;
    let e = ashray::render::gpu::check_scene_fits(&small, &loaded.scene)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("in one storage buffer") && e.contains("--cpu"),
        "{e}"
    );
    // And the same device with a heap (or memory budget) smaller than the scene's
    // buffers together: refused by the total, before anything is allocated.
    let mut tiny_heap = ctx.info.clone();
    tiny_heap.device_local_bytes = 64;
    tiny_heap.device_local_budget = tiny_heap.device_local_budget.map(|_| 64);
    let e = ashray::render::gpu::check_scene_fits(&tiny_heap, &loaded.scene)
        .unwrap_err()
        .to_string();
    assert!(e.contains("of device memory") && e.contains("--cpu"), "{e}");
    drop(ctx);
    common::assert_clean(&messages);
}

#[test]
fn out_of_range_factors_and_stretched_nodes_render_finite_with_a_warning() {
    // Found by the fuzzer: a baseColorFactor of FLT_MAX overflowed the image, and a node
    // scaled by FLT_MAX along one axis swamped the f32 error bounds of its mesh.
    let dir = tempfile::tempdir().unwrap();
    let p = write_scene(dir.path(), |doc| {
        doc["materials"] =
            json!([{"pbrMetallicRoughness": {"baseColorFactor": [3.4028235e38, 0.5, 0.5, 1.0]}}]);
        doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    });
    let loaded = load_with(&p, &GltfOptions::default()).unwrap();
    assert!(
        loaded
            .warnings
            .iter()
            .any(|w| w.contains("baseColorFactor") && w.contains("clamped to 1")),
        "{:?}",
        loaded.warnings
    );
    renders(&loaded);
    let p = write_scene(dir.path(), |doc| {
        doc["nodes"][0]["scale"] = json!([1.0, 1.0, 3.4028235e38]);
    });
    let loaded = load_with(&p, &GltfOptions::default()).unwrap();
    assert!(
        loaded
            .warnings
            .iter()
            .any(|w| w.contains("node 0 has a singular transform")),
        "{:?}",
        loaded.warnings
    );
}
