//! Case 12: a glTF scene placed far from the origin, or scaled, through its root node's
//! transform, renders the image it renders at the origin. The loader reads node
//! transforms in f64 and rebases the world on the camera before anything becomes f32
//! (`scene::gltf::placement`); this case checks it end to end on the GPU and the CPU
//! reference, from a glTF file written here.
//!
//! The scene is lit only by a single-sided emissive quad (an area light): area lights
//! keep their effect under scaling (radiance in, radiance out), where a point light's
//! `I/d²` would change with the scale.
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::json;

use super::Outcome;
use crate::render::gpu::GpuRenderer;
use crate::render::{render_cpu, Image, RenderSettings};
use crate::scene::flatten::FlatScene;

/// The moves of the case: (label, root translation, root uniform scale).
pub const MOVES: [(&str, [f64; 3], f64); 6] = [
    ("moved by 1e5 along x, y, z", [1e5, -1e5, 1e5], 1.0),
    ("moved by (−1e6, 2.5e6, 1e6)", [-1e6, 2.5e6, 1e6], 1.0),
    (
        "moved to ECEF-like (6378137.3, −1e7, 6.4e6)",
        [6378137.3, -1e7, 6.4e6],
        1.0,
    ),
    ("scaled by 1e-4", [0.0; 3], 1e-4),
    ("scaled by 1e4", [0.0; 3], 1e4),
    ("scaled by 1e-3 and moved by 1e6", [1e6, 0.0, -1e6], 1e-3),
];

/// Relative mean squared error, mean over pixels and channels of
/// `(a − b)² / (b² + 10⁻²)`: relative where the reference is bright, absolute (×100)
/// in the dark.
pub fn rel_mse(a: &Image, b: &Image) -> f64 {
    let mut sum = 0.0f64;
    for (pa, pb) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let (x, y) = (pa[c] as f64, pb[c] as f64);
            sum += (x - y).powi(2) / (y * y + 1e-2);
        }
    }
    sum / (3 * a.pixels.len().max(1)) as f64
}

/// A small room as glTF JSON (buffer embedded): a floor, a back wall, a box and an
/// emissive single-sided lamp facing down, and a camera, all under one root node
/// carrying `translation` and `scale`.
pub fn scene_json(translation: [f64; 3], scale: f64) -> String {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut meshes = Vec::new();
    // (positions, triangles, material)
    let quad = |a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3]| {
        (vec![a, b, c, d], vec![[0u16, 1, 2], [0, 2, 3]])
    };
    let floor = quad([-2., 0., 2.], [2., 0., 2.], [2., 0., -2.], [-2., 0., -2.]);
    let wall = quad(
        [-2., 0., -2.],
        [2., 0., -2.],
        [2., 2.5, -2.],
        [-2., 2.5, -2.],
    );
    // The lamp faces down: (b − a) × (c − a) = −y.
    let lamp = quad(
        [-0.4, 2.0, -0.4],
        [0.4, 2.0, -0.4],
        [0.4, 2.0, 0.4],
        [-0.4, 2.0, 0.4],
    );
    let (lo, hi) = ([-0.5f32, 0.0, -0.9], [0.3f32, 0.8, -0.1]);
    let corner = |k: usize| {
        [
            if k & 1 != 0 { hi[0] } else { lo[0] },
            if k & 2 != 0 { hi[1] } else { lo[1] },
            if k & 4 != 0 { hi[2] } else { lo[2] },
        ]
    };
    let box_pos: Vec<[f32; 3]> = (0..8).map(corner).collect();
    // Outward counter-clockwise faces of the box.
    let box_tris: Vec<[u16; 3]> = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    let parts = [
        (floor.0, floor.1, 0),
        (wall.0, wall.1, 0),
        ((box_pos), box_tris, 1),
        (lamp.0, lamp.1, 2),
    ];
    for (pos, tris, material) in parts {
        let mut add = |bytes: &[u8]| {
            while !bin.len().is_multiple_of(4) {
                bin.push(0);
            }
            let offset = bin.len();
            bin.extend_from_slice(bytes);
            views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()}));
            views.len() - 1
        };
        let pv = add(bytemuck::cast_slice(&pos));
        let iv = add(bytemuck::cast_slice(&tris));
        let (mut mn, mut mx) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in &pos {
            for k in 0..3 {
                mn[k] = mn[k].min(p[k]);
                mx[k] = mx[k].max(p[k]);
            }
        }
        accessors.push(
            json!({"bufferView": pv, "componentType": 5126, "count": pos.len(),
                              "type": "VEC3", "min": mn, "max": mx}),
        );
        accessors.push(
            json!({"bufferView": iv, "componentType": 5123, "count": tris.len() * 3,
                              "type": "SCALAR"}),
        );
        meshes.push(
            json!({"primitives": [{"attributes": {"POSITION": accessors.len() - 2},
                                           "indices": accessors.len() - 1, "material": material}]}),
        );
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::encode(&bin)
    );
    // The camera looks down −Z, pitched down by 12°.
    let pitch = -12f64.to_radians() / 2.0;
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"translation": translation, "scale": [scale, scale, scale],
             "children": [1, 2, 3, 4, 5]},
            {"mesh": 0}, {"mesh": 1}, {"mesh": 2}, {"mesh": 3},
            {"camera": 0, "translation": [0.1, 1.1, 3.2],
             "rotation": [pitch.sin(), 0.0, 0.0, pitch.cos()]}
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
        "meshes": meshes,
        "materials": [
            {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.75, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.7}},
            {"pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.2, 0.15, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.4}},
            {"emissiveFactor": [1.0, 1.0, 1.0],
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 6.0}},
             "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0]}}
        ],
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
    });
    doc.to_string()
}

/// Writes the scene for one move into `dir` and returns its path.
pub fn write_scene(dir: &Path, name: &str, translation: [f64; 3], scale: f64) -> Result<PathBuf> {
    let p = dir.join(format!("{name}.gltf"));
    std::fs::write(&p, scene_json(translation, scale))
        .with_context(|| format!("writing the case scene {}", p.display()))?;
    Ok(p)
}

/// The settings the case renders at.
pub fn settings(quick: bool) -> RenderSettings {
    let k = if quick { 2 } else { 1 };
    RenderSettings {
        width: 96 / k,
        height: 72 / k,
        spp: 2,
        max_depth: 2,
        light_samples: 4,
        ..Default::default()
    }
}

/// Renders `path` on the GPU (if given) and the CPU reference.
pub fn render(
    path: &Path,
    gpu: Option<&GpuRenderer>,
    s: &RenderSettings,
) -> Result<(Option<Image>, Image)> {
    let loaded = crate::scene::gltf::load(path, &Default::default())?;
    let flat = FlatScene::from_scene(&loaded.scene)?;
    let g = gpu.map(|g| g.render(&flat, s)).transpose()?.map(|r| r.0);
    let c = render_cpu(&flat, s)?.0;
    Ok((g, c))
}

/// The bound of the case: relMSE against the scene rendered at the origin.
pub const BOUND: f64 = 1e-4;

/// Case 12, every move: relMSE of the moved render against the origin render on each
/// path, which must stay below [`BOUND`].
pub fn all(gpu: Option<&GpuRenderer>, quick: bool, dir: &Path) -> Result<Vec<Outcome>> {
    let s = settings(quick);
    let origin = write_scene(dir, "far-origin", [0.0; 3], 1.0)?;
    let (g0, c0) = render(&origin, gpu, &s)?;
    // The comparison means something only if the origin image shows the room lit.
    let mean = c0.pixels.iter().map(|p| p[0] as f64).sum::<f64>() / c0.pixels.len() as f64;
    let lit = mean > 0.05;
    let mut out = Vec::new();
    for (i, (label, t, scale)) in MOVES.iter().enumerate() {
        let path = write_scene(dir, &format!("far-{i}"), *t, *scale)?;
        let (g, c) = render(&path, gpu, &s)?;
        let gpu_err = g.as_ref().zip(g0.as_ref()).map(|(a, b)| rel_mse(a, b));
        let cpu_err = rel_mse(&c, &c0);
        let nan_inf = super::non_finite(&c) + g.as_ref().map_or(0, super::non_finite);
        let pass = lit && nan_inf == 0 && cpu_err < BOUND && gpu_err.is_none_or(|e| e < BOUND);
        out.push(Outcome {
            case: 12,
            name: format!("glTF root node {label}"),
            reference: "the same file at the origin".into(),
            rays: 0,
            gpu: None,
            cpu: None,
            nan_inf,
            leaks: None,
            acne: None,
            bound: format!("relMSE < {BOUND:e} on each path"),
            pass,
            note: format!(
                "relMSE GPU {}, CPU {cpu_err:.2e} (origin image mean red {mean:.3})",
                gpu_err.map_or("—".into(), |e| format!("{e:.2e}"))
            ),
        });
    }
    Ok(out)
}
