//! The fuzzing seed corpus: valid glTF/GLB files from the repository and from the sample
//! models (`ashray::sample_models`: README, "Sample models"), each
//! with the files its URIs name (copied next to every mutated case so relative URIs
//! resolve), and GLB chunk framing.
use std::path::{Path, PathBuf};

use serde_json::Value;

pub struct Seed {
    /// Where it came from, relative to the repository (for the reports).
    pub id: String,
    /// The file name the case gets (`Box.gltf`).
    pub file_name: String,
    pub bytes: Vec<u8>,
    pub glb: bool,
    /// Files named by a seed file's URIs, relative to its folder, with their content.
    pub siblings: Vec<(String, Vec<u8>)>,
    /// The bytes of each buffer (file, data: URI or GLB BIN chunk): what a canary
    /// outside the scene folder holds, so that reading it silently makes the render work.
    pub buffers: Vec<Vec<u8>>,
    /// An image a seed file uses (or the checker PNG), for image canaries.
    pub image: Vec<u8>,
}

/// The JSON and BIN chunks of a GLB, if its framing is intact.
pub fn glb_split(b: &[u8]) -> Option<(Vec<u8>, Option<Vec<u8>>)> {
    let u32_at =
        |o: usize| -> Option<u32> { Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?)) };
    if b.get(0..4)? != b"glTF" {
        return None;
    }
    let mut off = 12;
    let mut json = None;
    let mut bin = None;
    while off + 8 <= b.len() {
        let len = u32_at(off)? as usize;
        let ty = u32_at(off + 4)?;
        let data = b.get(off + 8..off + 8 + len)?.to_vec();
        match ty {
            0x4E4F_534A if json.is_none() => json = Some(data),
            0x004E_4942 if bin.is_none() => bin = Some(data),
            _ => {}
        }
        off += 8 + len;
    }
    Some((json?, bin))
}

/// A GLB with valid framing around `json` (space-padded) and `bin` (zero-padded).
pub fn glb_build(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let mut j = json.to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&j);
    if let Some(bin) = bin {
        let mut b = bin.to_vec();
        while !b.len().is_multiple_of(4) {
            b.push(0);
        }
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
        out.extend_from_slice(&b);
    }
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    out
}

pub fn percent_decode(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push(h << 4 | l);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    out
}

fn decode_data_uri(uri: &str) -> Option<Vec<u8>> {
    let (_, b64) = uri.split_once(";base64,")?;
    base64::decode(b64).ok()
}

/// The glTF JSON of a seed's bytes.
pub fn json_of(bytes: &[u8], glb: bool) -> Option<Value> {
    if glb {
        serde_json::from_slice(&glb_split(bytes)?.0).ok()
    } else {
        serde_json::from_slice(bytes).ok()
    }
}

fn load_seed(root: &Path, path: &Path) -> Option<Seed> {
    let bytes = std::fs::read(path).ok()?;
    let glb = path.extension().is_some_and(|e| e == "glb");
    let doc = json_of(&bytes, glb)?;
    let dir = path.parent()?;
    let mut siblings: Vec<(String, Vec<u8>)> = Vec::new();
    let mut sibling = |uri: &str| -> Option<Vec<u8>> {
        if uri.starts_with("data:") {
            return decode_data_uri(uri);
        }
        let rel = String::from_utf8(percent_decode(uri)).ok()?;
        let content = std::fs::read(dir.join(&rel)).ok()?;
        if !siblings.iter().any(|(r, _)| *r == rel) {
            siblings.push((rel, content.clone()));
        }
        Some(content)
    };
    let mut buffers = Vec::new();
    for b in doc["buffers"].as_array().into_iter().flatten() {
        let content = match b["uri"].as_str() {
            Some(uri) => sibling(uri).unwrap_or_default(),
            None => glb_split(&bytes)
                .and_then(|(_, bin)| bin)
                .unwrap_or_default(),
        };
        buffers.push(content);
    }
    let mut image = None;
    for im in doc["images"].as_array().into_iter().flatten() {
        if let Some(uri) = im["uri"].as_str() {
            if let Some(c) = sibling(uri) {
                image.get_or_insert(c);
            }
        }
    }
    let image = image.unwrap_or_else(|| {
        std::fs::read(root.join("tests/data/oracle/checker.png")).unwrap_or_default()
    });
    // Relative to the repository, or to the sample-model folder.
    let models = ashray::sample_models::dir();
    let id = match (path.strip_prefix(root), path.strip_prefix(&models)) {
        (Ok(p), _) => p.display().to_string(),
        (_, Ok(p)) => format!("sample-models/{}", p.display()),
        _ => path.display().to_string(),
    };
    Some(Seed {
        id,
        file_name: path.file_name()?.to_string_lossy().into_owned(),
        bytes,
        glb,
        siblings,
        buffers,
        image,
    })
}

/// Small files from the sample models' `gltf` folder (the Khronos sample models) used as
/// seeds.
const SHARED: &[&str] = &[
    "Box/glTF/Box.gltf",
    "Box/glTF-Binary/Box.glb",
    "Box/glTF-Embedded/Box.gltf",
    "BoxTextured/glTF/BoxTextured.gltf",
    "BoxTextured/glTF-Binary/BoxTextured.glb",
    "BoxInterleaved/glTF-Binary/BoxInterleaved.glb",
    "BoxVertexColors/glTF-Binary/BoxVertexColors.glb",
    "Triangle/glTF/Triangle.gltf",
    "TriangleWithoutIndices/glTF/TriangleWithoutIndices.gltf",
    "Cameras/glTF/Cameras.gltf",
    "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf",
    "SimpleMeshes/glTF/SimpleMeshes.gltf",
    "MultipleScenes/glTF/MultipleScenes.gltf",
    "SimpleInstancing/glTF-Binary/SimpleInstancing.glb",
    "TextureTransformTest/glTF/TextureTransformTest.gltf",
];

/// Every seed found, and a note for each source that was missing.
pub fn load_seeds(root: &Path) -> (Vec<Seed>, Vec<String>) {
    let mut paths: Vec<PathBuf> = vec![root.join("tests/data/malformed/valid.glb")];
    let mut oracle: Vec<PathBuf> = std::fs::read_dir(root.join("tests/data/oracle"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "gltf"))
        .collect();
    oracle.sort();
    paths.extend(oracle);
    let mut notes = Vec::new();
    let shared = ashray::sample_models::path("gltf");
    if shared.is_dir() {
        for s in SHARED {
            let p = shared.join(s);
            if p.is_file() {
                paths.push(p);
            } else {
                notes.push(format!("skipped seed {} (missing)", p.display()));
            }
        }
    } else {
        notes.push(format!(
            "skipped the sample-model seeds: {} is missing",
            shared.display()
        ));
    }
    let mut seeds = Vec::new();
    for p in paths {
        match load_seed(root, &p) {
            Some(s) => seeds.push(s),
            None => notes.push(format!("skipped seed {}: not readable glTF", p.display())),
        }
    }
    (seeds, notes)
}
