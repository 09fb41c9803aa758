//! Every glTF sample model in the sample-model folder (`ashray::sample_models`: README,
//! "Sample models") either renders — on the GPU (lavapipe,
//! validation layer on) and the CPU reference, without NaN, and in agreement by the
//! image-agreement metric — or is refused with the clear error its unsupported required
//! extension deserves. The resulting status table must equal docs/gltf-models.md.
mod common;

use std::path::{Path, PathBuf};

use ashray::render::gpu::GpuRenderer;
use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::gltf::{load, GltfOptions};
use common::*;

fn assets() -> PathBuf {
    let p = ashray::sample_models::dir();
    assert!(
        p.is_dir(),
        "{} is missing: see README, \"Sample models\"",
        p.display()
    );
    p
}

fn find_models(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            find_models(&p, out);
        } else if matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")) {
            out.push(p);
        }
    }
}

#[test]
fn every_sample_model_renders_or_is_refused_clearly() {
    let root = assets();
    let mut models = Vec::new();
    find_models(&root.join("gltf"), &mut models);
    find_models(&root.join("cornell"), &mut models);
    assert!(models.len() > 40, "found only {} models", models.len());
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let s = RenderSettings {
        width: 40,
        height: 30,
        spp: 1,
        max_depth: 3,
        ..Default::default()
    };
    let mut table = String::from("| model | triangles | status |\n|---|---|---|\n");
    for path in &models {
        let rel = path.strip_prefix(&root).unwrap().display().to_string();
        let status = match load(path, &GltfOptions::default()) {
            Ok(loaded) => {
                let flat =
                    FlatScene::from_scene(&loaded.scene).unwrap_or_else(|e| panic!("{rel}: {e}"));
                let (g, _, _) = gpu
                    .render(&flat, &s)
                    .unwrap_or_else(|e| panic!("{rel}: GPU: {e:#}"));
                let (c, _) = render_cpu(&flat, &s).unwrap();
                assert_agrees(&rel.replace('/', "_"), &g, &c);
                let tris = loaded.scene.triangle_count();
                let n = loaded.warnings.len();
                (
                    tris.to_string(),
                    if n == 0 {
                        "renders".to_string()
                    } else {
                        format!("renders, {n} warning(s)")
                    },
                )
            }
            Err(e) => {
                let msg = format!("{e:#}");
                let ext = msg
                    .split("requires the extension ")
                    .nth(1)
                    .and_then(|r| r.split(',').next())
                    .unwrap_or_else(|| {
                        panic!(
                            "{rel}: failed for a reason other than an unsupported extension: {msg}"
                        )
                    });
                assert!(
                    msg.contains(&rel.rsplit('/').next().unwrap().to_string()),
                    "{rel}: the error must name the file: {msg}"
                );
                ("-".to_string(), format!("refused: requires {ext}"))
            }
        };
        table.push_str(&format!("| {rel} | {} | {} |\n", status.0, status.1));
    }
    drop(gpu);
    assert_clean(&messages);
    let doc_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/gltf-models.md");
    let doc = std::fs::read_to_string(&doc_path).unwrap_or_default();
    let committed: String = doc
        .lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| format!("{l}\n"))
        .collect();
    if committed != table {
        let out = out_dir().join("gltf-models-table.md");
        std::fs::write(&out, &table).unwrap();
        panic!(
            "docs/gltf-models.md is out of date; the table this run produced is in {} — \
             copy it into the docs if the change is intended",
            out.display()
        );
    }
}

/// The named sample models (Duck, DamagedHelmet, …) and the texture test models, at a size where textures are
/// resolved (128×96, 2 jittered samples, depth 5): GPU and CPU agree by the metric.
#[test]
fn named_models_agree_with_the_cpu_reference_at_a_readable_size() {
    let root = assets().join("gltf");
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let s = RenderSettings {
        width: 128,
        height: 96,
        spp: 2,
        max_depth: 5,
        ..Default::default()
    };
    for rel in [
        "Box/glTF-Binary/Box.glb",
        "BoxTextured/glTF-Binary/BoxTextured.glb",
        "Duck/glTF-Binary/Duck.glb",
        "DamagedHelmet/glTF-Binary/DamagedHelmet.glb",
        "NegativeScaleTest/glTF-Binary/NegativeScaleTest.glb",
        "SimpleInstancing/glTF-Binary/SimpleInstancing.glb",
        "TransmissionTest/glTF-Binary/TransmissionTest.glb",
        "TextureSettingsTest/glTF-Binary/TextureSettingsTest.glb",
        "LightsPunctualLamp/glTF/LightsPunctualLamp.gltf",
        "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb",
        "NormalTangentMirrorTest/glTF-Binary/NormalTangentMirrorTest.glb",
        "TextureTransformTest/glTF/TextureTransformTest.gltf",
        "TextureCoordinateTest/glTF-Binary/TextureCoordinateTest.glb",
        "MultiUVTest/glTF-Binary/MultiUVTest.glb",
        "VertexColorTest/glTF-Binary/VertexColorTest.glb",
    ] {
        let loaded = load(&root.join(rel), &GltfOptions::default()).unwrap();
        let flat = FlatScene::from_scene(&loaded.scene).unwrap();
        let (g, _, _) = gpu.render(&flat, &s).unwrap();
        let (c, _) = render_cpu(&flat, &s).unwrap();
        assert_agrees(&format!("named_{}", rel.replace('/', "_")), &g, &c);
    }
    drop(gpu);
    assert_clean(&messages);
}
