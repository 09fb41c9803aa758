//! Malformed glTF input (tests/data/malformed/, written by scripts/make_malformed_gltf.py):
//! a clear error naming the file and the problem, or a documented skip — never a panic,
//! a hang, a huge allocation or a NaN image.
use std::path::Path;

use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::gltf::{load, GltfOptions};

fn path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/malformed")
        .join(name)
}

fn error_of(name: &str) -> String {
    match load(&path(name), &GltfOptions::default()) {
        Ok(_) => panic!("{name} loaded, but it is malformed"),
        Err(e) => {
            let msg = format!("{e:#}");
            assert!(msg.contains(name), "the error must name the file: {msg}");
            msg
        }
    }
}

#[test]
fn malformed_files_are_clear_errors() {
    for (name, needle) in [
        (
            "accessor-out-of-range.gltf",
            "needs 12000 bytes of buffer view 0 but it holds 36",
        ),
        (
            "index-out-of-range.gltf",
            "indexes vertex [0, 1, 99], but the mesh has 3",
        ),
        ("nan-position.gltf", "vertex 1 is not finite"),
        ("huge-bytelength.gltf", "byteLength is 2147483648"),
        ("missing-bin.gltf", "missing.bin does not exist"),
        ("cyclic-nodes.gltf", "node 0 is reached twice"),
        ("shared-child.gltf", "node 1 is reached twice"),
        (
            "requires-draco.gltf",
            "requires the extension KHR_draco_mesh_compression",
        ),
        ("truncated.glb", "not a valid glTF 2.0 file"),
        ("not-gltf.glb", "not a valid glTF 2.0 file"),
        (
            "texture-index-out-of-range.gltf",
            "baseColorTexture.index: Index out of bounds",
        ),
    ] {
        let msg = error_of(name);
        assert!(
            msg.contains(needle),
            "{name}: expected '{needle}' in: {msg}"
        );
    }
}

fn renders_finite(name: &str) -> Vec<String> {
    let loaded =
        load(&path(name), &GltfOptions::default()).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    let flat = FlatScene::from_scene(&loaded.scene).unwrap();
    let s = RenderSettings {
        width: 24,
        height: 16,
        spp: 2,
        ..Default::default()
    };
    let (img, _) = render_cpu(&flat, &s).unwrap();
    assert!(
        img.pixels.iter().flatten().all(|c| c.is_finite()),
        "{name}: non-finite pixels"
    );
    loaded.warnings
}

#[test]
fn degenerate_but_valid_input_renders_or_is_skipped_with_a_warning() {
    renders_finite("degenerate-triangles.gltf");
    renders_finite("valid.glb");
    let w = renders_finite("singular-matrix.gltf");
    assert!(
        w.iter()
            .any(|w| w.contains("node 0 has a singular transform: its mesh is skipped")),
        "{w:?}"
    );
    // Textures that cannot be read are ignored with a warning naming the problem; a
    // texture on a primitive without UVs is read at one point, with a warning.
    let w = renders_finite("missing-image.gltf");
    assert!(
        w.iter()
            .any(|w| w.contains("cannot be used") && w.contains("missing.png")),
        "{w:?}"
    );
    let w = renders_finite("corrupt-image.gltf");
    assert!(
        w.iter()
            .any(|w| w.contains("cannot be used") && w.contains("not a readable PNG or JPEG")),
        "{w:?}"
    );
    let w = renders_finite("no-texcoord.gltf");
    assert!(
        w.iter()
            .any(|w| w.contains("reads TEXCOORD_0, which the primitive lacks")),
        "{w:?}"
    );
    let loaded = load(&path("singular-matrix.gltf"), &GltfOptions::default()).unwrap();
    assert_eq!(
        loaded.scene.triangle_count(),
        1,
        "the other node's copy remains"
    );
}
