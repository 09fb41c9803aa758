//! Structure-aware mutations of glTF JSON, GLB framing and raw bytes, and the case they
//! make: the scene file, the files beside it and outside its folder, and the command.
use std::path::Path;

use serde_json::{json, Map, Value};

use crate::corpus::{glb_build, glb_split, json_of, percent_decode, Seed};
use crate::rng::Rng;

#[derive(Clone, Debug, PartialEq)]
pub enum Seg {
    K(String),
    I(usize),
}

/// One fuzz case: everything needed to run it and judge the outcome.
pub struct Case {
    pub n: u64,
    pub seed_id: String,
    /// The scene argument, relative to the case folder (`scene/Box.gltf`).
    pub scene_rel: String,
    pub scene_bytes: Vec<u8>,
    /// Other files, relative to the case folder (siblings under `scene/`, canaries at
    /// the top, outside the scene folder).
    pub files: Vec<(String, Vec<u8>)>,
    pub fifos: Vec<String>,
    pub dirs: Vec<String>,
    /// Arguments after the binary.
    pub args: Vec<String>,
    /// The output image the command asks for, relative to the case folder.
    pub out: Option<String>,
    /// What each mutation did, in order.
    pub notes: Vec<String>,
    /// A clean error must contain one of these (the scene file's name, the argument).
    pub needles: Vec<String>,
    /// URIs that point outside the scene folder: (uri, is an image).
    pub outside: Vec<(String, bool)>,
    pub expect_size: Option<(u32, u32)>,
}

// ---------------------------------------------------------------- JSON paths

fn all_paths(v: &Value) -> Vec<Vec<Seg>> {
    fn rec(v: &Value, cur: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
        match v {
            Value::Object(m) => {
                for (k, c) in m {
                    cur.push(Seg::K(k.clone()));
                    out.push(cur.clone());
                    rec(c, cur, out);
                    cur.pop();
                }
            }
            Value::Array(a) => {
                for (i, c) in a.iter().enumerate() {
                    cur.push(Seg::I(i));
                    out.push(cur.clone());
                    rec(c, cur, out);
                    cur.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    rec(v, &mut Vec::new(), &mut out);
    out
}

fn at<'a>(v: &'a mut Value, p: &[Seg]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in p {
        cur = match (s, cur) {
            (Seg::K(k), Value::Object(m)) => m.get_mut(k)?,
            (Seg::I(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn get<'a>(v: &'a Value, p: &[Seg]) -> Option<&'a Value> {
    let mut cur = v;
    for s in p {
        cur = match (s, cur) {
            (Seg::K(k), Value::Object(m)) => m.get(k)?,
            (Seg::I(i), Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn show(p: &[Seg]) -> String {
    let mut s = String::new();
    for seg in p {
        match seg {
            Seg::K(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::I(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The object key a path ends in, or the key of the array it indexes.
fn last_key(p: &[Seg]) -> Option<&str> {
    p.iter().rev().find_map(|s| match s {
        Seg::K(k) => Some(k.as_str()),
        Seg::I(_) => None,
    })
}

fn ends_in_key(p: &[Seg]) -> Option<&str> {
    match p.last()? {
        Seg::K(k) => Some(k),
        Seg::I(_) => None,
    }
}

/// A number written verbatim into the JSON text (NaN, 1e999, integers past u64...).
fn raw(tok: &str) -> Value {
    Value::String(format!("@@RAW@@{tok}@@"))
}

pub fn to_text(v: &Value) -> String {
    let s = serde_json::to_string(v).unwrap();
    let mut out = String::with_capacity(s.len());
    let mut rest = s.as_str();
    while let Some(i) = rest.find("\"@@RAW@@") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 8..];
        let end = after.find("@@\"").unwrap();
        out.push_str(&after[..end]);
        rest = &after[end + 3..];
    }
    out.push_str(rest);
    out
}

fn arr_len(doc: &Value, key: &str) -> usize {
    doc[key].as_array().map_or(0, |a| a.len())
}

fn arr_mut<'a>(doc: &'a mut Value, key: &str) -> &'a mut Vec<Value> {
    if !doc[key].is_array() {
        doc[key] = json!([]);
    }
    doc[key].as_array_mut().unwrap()
}

/// The scene whose roots render (the default scene, or the first), created if absent.
fn roots(doc: &mut Value) -> &mut Vec<Value> {
    let s = doc["scene"].as_u64().unwrap_or(0) as usize;
    let scenes = arr_mut(doc, "scenes");
    if scenes.is_empty() {
        scenes.push(json!({"nodes": []}));
    }
    let s = s.min(scenes.len() - 1);
    if !scenes[s]["nodes"].is_array() {
        scenes[s]["nodes"] = json!([]);
    }
    scenes[s]["nodes"].as_array_mut().unwrap()
}

fn pick_path(rng: &mut Rng, paths: &[Vec<Seg>]) -> Option<Vec<Seg>> {
    (!paths.is_empty()).then(|| rng.pick(paths).clone())
}

// ---------------------------------------------------------------- value pools

const SPECIAL_FLOATS: &[&str] = &[
    "1e39",
    "-1e39",
    "3.4028235e38",
    "1e38",
    "-1e38",
    "1e308",
    "-0.0",
    "0",
    "1e-45",
    "1e-310",
    "-1",
    "1e20",
    "-1e20",
];
/// Not JSON at all: a parser must reject them, never read them as numbers.
const NON_JSON_FLOATS: &[&str] = &["NaN", "Infinity", "-Infinity", "1e999", "-1e999"];

fn special_float(rng: &mut Rng) -> (Value, String) {
    let t = if rng.chance(0.15) {
        rng.pick(NON_JSON_FLOATS)
    } else {
        rng.pick(SPECIAL_FLOATS)
    };
    (raw(t), t.to_string())
}

fn bad_index(rng: &mut Rng, len: usize) -> (Value, String) {
    let l = len as u64;
    let v = match rng.below(12) {
        0 => json!(l),
        1 => json!(l + 1),
        2 => json!(-1),
        3 => json!(2147483647u64),
        4 => json!(2147483648u64),
        5 => json!(4294967295u64),
        6 => json!(4294967296u64),
        7 => json!(u64::MAX),
        8 => raw("1e300"),
        9 => raw("0.5"),
        10 => json!("0"),
        _ => Value::Null,
    };
    let s = to_text(&v);
    (v, s)
}

fn index_target(key: &str, p: &[Seg]) -> &'static str {
    let n = p.len();
    if n >= 2 && p[n - 2] == Seg::K("attributes".into()) {
        return "accessors";
    }
    if n >= 3 && p[n - 3] == Seg::K("targets".into()) {
        return "accessors";
    }
    match key {
        "scene" => "scenes",
        "mesh" => "meshes",
        "camera" => "cameras",
        "skin" => "skins",
        "material" => "materials",
        "indices" | "inverseBindMatrices" | "input" | "output" => "accessors",
        "bufferView" => "bufferViews",
        "buffer" => "buffers",
        "source" => "images",
        "sampler" => "samplers",
        "index" => "textures",
        _ => "nodes",
    }
}

const IDX_KEYS: &[&str] = &[
    "scene",
    "mesh",
    "camera",
    "skin",
    "material",
    "indices",
    "bufferView",
    "buffer",
    "source",
    "sampler",
    "index",
    "light",
    "inverseBindMatrices",
    "skeleton",
    "node",
];

fn index_paths(doc: &Value) -> Vec<Vec<Seg>> {
    all_paths(doc)
        .into_iter()
        .filter(|p| {
            let Some(v) = get(doc, p) else { return false };
            if !v.is_u64() {
                return false;
            }
            let n = p.len();
            match &p[n - 1] {
                Seg::K(k) => {
                    IDX_KEYS.contains(&k.as_str())
                        || (n >= 2 && p[n - 2] == Seg::K("attributes".into()))
                        || (n >= 3 && p[n - 3] == Seg::K("targets".into()))
                }
                Seg::I(_) => matches!(last_key(p), Some("children" | "nodes" | "joints")),
            }
        })
        .collect()
}

// ---------------------------------------------------------------- JSON operators

struct Ctx<'a> {
    seed: &'a Seed,
    canary_dir: &'a Path,
    files: Vec<(String, Vec<u8>)>,
    fifos: Vec<String>,
}

fn op_index(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let p = pick_path(rng, &index_paths(doc))?;
    let key = last_key(&p).unwrap_or("nodes").to_string();
    let target = index_target(&key, &p);
    let len = if key == "light" {
        doc["extensions"]["KHR_lights_punctual"]["lights"]
            .as_array()
            .map_or(0, |a| a.len())
    } else {
        arr_len(doc, target)
    };
    let (v, s) = bad_index(rng, len);
    *at(doc, &p)? = v;
    Some(format!("index {} = {s} ({target} has {len})", show(&p)))
}

const FLOAT_KEYS: &[&str] = &[
    "matrix",
    "translation",
    "rotation",
    "scale",
    "baseColorFactor",
    "emissiveFactor",
    "metallicFactor",
    "roughnessFactor",
    "alphaCutoff",
    "yfov",
    "znear",
    "zfar",
    "aspectRatio",
    "xmag",
    "ymag",
    "intensity",
    "range",
    "innerConeAngle",
    "outerConeAngle",
    "color",
    "ior",
    "transmissionFactor",
    "emissiveStrength",
    "offset",
    "thicknessFactor",
    "attenuationDistance",
    "attenuationColor",
    "specularFactor",
    "specularColorFactor",
    "strength",
    "min",
    "max",
    "weights",
];

fn op_float(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let cands: Vec<Vec<Seg>> = all_paths(doc)
        .into_iter()
        .filter(|p| {
            get(doc, p).is_some_and(|v| v.is_number())
                && p.iter()
                    .any(|s| matches!(s, Seg::K(k) if FLOAT_KEYS.contains(&k.as_str())))
        })
        .collect();
    if cands.is_empty() || rng.chance(0.25) {
        // A transform with special numbers on a node that holds something.
        let nn = arr_len(doc, "nodes");
        if nn == 0 {
            return None;
        }
        let i = rng.below(nn);
        let (key, len) = *rng.pick(&[
            ("matrix", 16usize),
            ("translation", 3),
            ("rotation", 4),
            ("scale", 3),
        ]);
        let (v, s) = special_float(rng);
        let mut arr: Vec<Value> = match key {
            "matrix" => [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
                .iter()
                .map(|&x| json!(x))
                .collect(),
            "rotation" => vec![json!(0), json!(0), json!(0), json!(1)],
            "scale" => vec![json!(1); 3],
            _ => vec![json!(0); 3],
        };
        let all = rng.chance(0.3);
        let k = rng.below(len);
        for (j, x) in arr.iter_mut().enumerate() {
            if all || j == k {
                *x = v.clone();
            }
        }
        let node = doc["nodes"][i].as_object_mut()?;
        if key == "matrix" {
            for k in ["translation", "rotation", "scale"] {
                node.remove(k);
            }
        } else {
            node.remove("matrix");
        }
        node.insert(key.into(), Value::Array(arr));
        return Some(format!(
            "nodes[{i}].{key}: {} = {s}",
            if all { "every element" } else { "one element" }
        ));
    }
    let p = rng.pick(&cands).clone();
    let (v, s) = special_float(rng);
    *at(doc, &p)? = v;
    Some(format!("number {} = {s}", show(&p)))
}

const REQUIRED: &[&str] = &[
    "asset",
    "version",
    "byteLength",
    "componentType",
    "count",
    "type",
    "attributes",
    "POSITION",
    "buffer",
    "primitives",
    "yfov",
    "znear",
    "xmag",
    "ymag",
    "zfar",
    "perspective",
    "orthographic",
    "source",
    "index",
    "uri",
    "mimeType",
    "bufferView",
    "scenes",
    "nodes",
    "accessors",
    "bufferViews",
    "buffers",
    "meshes",
    "indices",
    "values",
    "sparse",
    "images",
    "textures",
];

fn op_drop(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let paths = all_paths(doc);
    if rng.chance(0.2) {
        // Remove one element of a top-level collection: every later index shifts.
        let cols: Vec<&str> = [
            "nodes",
            "meshes",
            "accessors",
            "bufferViews",
            "buffers",
            "materials",
            "textures",
            "images",
            "cameras",
            "scenes",
        ]
        .into_iter()
        .filter(|k| arr_len(doc, k) > 0)
        .collect();
        if !cols.is_empty() {
            let c = *rng.pick(&cols);
            let i = rng.below(arr_len(doc, c));
            doc[c].as_array_mut()?.remove(i);
            return Some(format!("removed {c}[{i}]"));
        }
    }
    let req: Vec<Vec<Seg>> = paths
        .iter()
        .filter(|p| ends_in_key(p).is_some_and(|k| REQUIRED.contains(&k)))
        .cloned()
        .collect();
    let keyed: Vec<Vec<Seg>> = paths
        .iter()
        .filter(|p| ends_in_key(p).is_some())
        .cloned()
        .collect();
    let p = if !req.is_empty() && rng.chance(0.75) {
        rng.pick(&req).clone()
    } else {
        pick_path(rng, &keyed)?
    };
    let Some(Seg::K(k)) = p.last().cloned() else {
        return None;
    };
    at(doc, &p[..p.len() - 1])?.as_object_mut()?.remove(&k);
    Some(format!("dropped {}", show(&p)))
}

fn op_duplicate(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let arrays: Vec<Vec<Seg>> = all_paths(doc)
        .into_iter()
        .filter(|p| {
            get(doc, p)
                .and_then(|v| v.as_array())
                .is_some_and(|a| !a.is_empty())
        })
        .collect();
    let refs: Vec<Vec<Seg>> = arrays
        .iter()
        .filter(|p| matches!(ends_in_key(p), Some("children" | "nodes")) && p.len() > 1)
        .cloned()
        .collect();
    let p = if !refs.is_empty() && rng.chance(0.6) {
        rng.pick(&refs).clone()
    } else {
        pick_path(rng, &arrays)?
    };
    let a = at(doc, &p)?.as_array_mut()?;
    let i = rng.below(a.len());
    let copy = a[i].clone();
    let j = rng.below(a.len() + 1);
    a.insert(j, copy);
    Some(format!("duplicated {}[{i}] at [{j}]", show(&p)))
}

fn op_swap_type(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let p = pick_path(rng, &all_paths(doc))?;
    let cur = get(doc, &p)?.clone();
    let pool = [
        json!("x"),
        json!(""),
        json!(7),
        json!(-1),
        json!(1.5),
        json!({}),
        json!({"a": [1]}),
        json!([]),
        json!([0, 0]),
        json!(true),
        Value::Null,
    ];
    let same = |a: &Value, b: &Value| std::mem::discriminant(a) == std::mem::discriminant(b);
    let others: Vec<&Value> = pool.iter().filter(|v| !same(v, &cur)).collect();
    let v = (*rng.pick(&others)).clone();
    let s = to_text(&v);
    *at(doc, &p)? = v;
    Some(format!("type swap {} = {s}", show(&p)))
}

fn op_counts(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let cands: Vec<Vec<Seg>> = all_paths(doc)
        .into_iter()
        .filter(|p| {
            matches!(
                ends_in_key(p),
                Some("count" | "byteLength" | "byteOffset" | "byteStride")
            ) && get(doc, p).is_some_and(|v| v.is_number())
        })
        .collect();
    if cands.is_empty() || rng.chance(0.25) {
        let n = arr_len(doc, "bufferViews");
        if n == 0 {
            return None;
        }
        let i = rng.below(n);
        let v = *rng.pick(&[0u64, 1, 2, 3, 4, 5, 11, 12, 13, 252, 256, 4096, 4294967295]);
        doc["bufferViews"][i]["byteStride"] = json!(v);
        return Some(format!("bufferViews[{i}].byteStride = {v}"));
    }
    let p = rng.pick(&cands).clone();
    let cur = get(doc, &p)?.as_u64().unwrap_or(0);
    let v = match rng.below(20) {
        0 => json!(0),
        1 => json!(1),
        2 => json!(3),
        3 => json!(4),
        4 => json!(cur as i64 - 1),
        5 => json!(cur + 1),
        6 => json!(cur * 2),
        7 => json!(cur + 4),
        8 => json!(252),
        9 => json!(253),
        10 => json!(2147483647u64),
        11 => json!(2147483648u64),
        12 => json!(4294967295u64),
        13 => json!(4294967296u64),
        14 => json!(9007199254740993u64),
        15 => raw("1e20"),
        16 => json!(-1),
        17 => json!(-4),
        18 => raw("0.5"),
        _ => json!(1000000000u64),
    };
    let s = to_text(&v);
    *at(doc, &p)? = v;
    Some(format!("{} = {s} (was {cur})", show(&p)))
}

fn op_sparse(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let na = arr_len(doc, "accessors");
    if na == 0 {
        return None;
    }
    let i = rng.below(na);
    let nbv = arr_len(doc, "bufferViews").max(1);
    let count = doc["accessors"][i]["count"].as_u64().unwrap_or(1);
    let acc = doc["accessors"][i].as_object_mut()?;
    if rng.chance(0.4) {
        // A zero-filled accessor of enormous size: no bufferView, a huge count.
        acc.remove("bufferView");
        let c = *rng.pick(&[200_000_000u64, 1_000_000_000, 2147483647, 4294967295]);
        acc.insert("count".into(), json!(c));
        let with_sparse = rng.chance(0.5);
        if with_sparse {
            acc.insert(
                "sparse".into(),
                json!({"count": 1, "indices": {"bufferView": 0, "componentType": 5125}, "values": {"bufferView": 0}}),
            );
        }
        return Some(format!(
            "accessors[{i}]: no bufferView, count {c}{}",
            if with_sparse { ", sparse count 1" } else { "" }
        ));
    }
    let c = *rng.pick(&[1u64, count + 1, 1_000_000, 2147483647, 4294967295, 0]);
    let ct = *rng.pick(&[5121u64, 5123, 5125, 5126, 0]);
    let ibv = rng.below(nbv + 1);
    let vbv = rng.below(nbv + 1);
    let off = *rng.pick(&[0u64, 0, 3, 4294967295]);
    acc.insert(
        "sparse".into(),
        json!({"count": c, "indices": {"bufferView": ibv, "byteOffset": off, "componentType": ct},
               "values": {"bufferView": vbv}}),
    );
    Some(format!(
        "accessors[{i}].sparse: count {c}, indices bufferView {ibv} offset {off} componentType {ct}, values bufferView {vbv}"
    ))
}

fn op_type_strings(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    const KEYS: &[&str] = &[
        "type",
        "componentType",
        "mode",
        "alphaMode",
        "mimeType",
        "magFilter",
        "minFilter",
        "wrapS",
        "wrapT",
    ];
    let cands: Vec<Vec<Seg>> = all_paths(doc)
        .into_iter()
        .filter(|p| ends_in_key(p).is_some_and(|k| KEYS.contains(&k)))
        .collect();
    if cands.is_empty() || rng.chance(0.1) {
        let na = arr_len(doc, "accessors");
        if na == 0 {
            return None;
        }
        let i = rng.below(na);
        doc["accessors"][i]["normalized"] = json!(true);
        return Some(format!("accessors[{i}].normalized = true"));
    }
    let p = rng.pick(&cands).clone();
    let v = match ends_in_key(&p)? {
        "type" => json!(*rng.pick(&[
            "SCALAR",
            "VEC2",
            "VEC3",
            "VEC4",
            "MAT2",
            "MAT3",
            "MAT4",
            "vec3",
            "VEC5",
            "",
            "perspective",
            "orthographic",
            "fisheye",
            "point",
            "spot",
            "directional",
            "area",
        ])),
        "componentType" => {
            json!(*rng.pick(&[5120i64, 5121, 5122, 5123, 5124, 5125, 5126, 5130, 0, -1]))
        }
        "mode" => json!(*rng.pick(&[0i64, 1, 2, 3, 4, 5, 6, 7, -1, 255])),
        "alphaMode" => json!(*rng.pick(&["OPAQUE", "MASK", "BLEND", "blend", "garbage"])),
        "mimeType" => json!(*rng.pick(&[
            "image/png",
            "image/jpeg",
            "image/gif",
            "text/plain",
            "",
            "image/ktx2"
        ])),
        _ => json!(*rng.pick(&[9728i64, 9729, 9984, 9987, 33071, 33648, 10497, 0, -1, 70000])),
    };
    let s = to_text(&v);
    *at(doc, &p)? = v;
    Some(format!("{} = {s}", show(&p)))
}

fn slug(id: &str) -> String {
    id.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The canary files outside every case folder, by absolute path: one per seed buffer,
/// and one image.
pub fn canary_abs(canary_dir: &Path, seed: &Seed, buffer: Option<usize>) -> std::path::PathBuf {
    match buffer {
        Some(i) => canary_dir.join(format!("{}-b{i}.bin", slug(&seed.id))),
        None => canary_dir.join(format!("{}-img.png", slug(&seed.id))),
    }
}

fn hostile_uri(ctx: &mut Ctx, rng: &mut Rng, buffer: Option<usize>) -> String {
    let (name, content) = match buffer {
        Some(i) => (
            format!("canary-b{i}.bin"),
            ctx.seed.buffers.get(i).cloned().unwrap_or_default(),
        ),
        None => ("canary-img.png".to_string(), ctx.seed.image.clone()),
    };
    let ext = if buffer.is_some() { "bin" } else { "png" };
    let abs = canary_abs(ctx.canary_dir, ctx.seed, buffer)
        .display()
        .to_string();
    let canary = |ctx: &mut Ctx| ctx.files.push((name.clone(), content.clone()));
    match rng.below(34) {
        0..=2 => {
            canary(ctx);
            format!("../{name}")
        }
        3 | 4 => abs,
        5 => {
            canary(ctx);
            format!("%2e%2e/{name}")
        }
        6 => {
            canary(ctx);
            format!("..%2F{name}")
        }
        7 => {
            canary(ctx);
            format!("%2E%2E%2F{name}")
        }
        8 => abs.replace('/', "%2F"),
        9 => format!("file://{abs}"),
        10 => {
            canary(ctx);
            format!("sub/../../{name}")
        }
        11 => "../../../../../../../../../../etc/passwd".into(),
        12 => "../../etc/passwd".into(),
        13 => "/etc/hostname".into(),
        14 => "/dev/zero".into(),
        15 => "/dev/stdin".into(),
        16 => "/dev/null".into(),
        17 => "/proc/self/environ".into(),
        18 => "/dev/urandom".into(),
        19 => format!("%FF.{ext}"),
        20 => {
            canary(ctx);
            format!("%C0%AE%C0%AE/{name}")
        }
        21 => format!("a%00b.{ext}"),
        22 => (*rng.pick(&["%", "%zz.bin", "%2", ".", "", "./", "sub/"])).to_string(),
        23 => format!("{}.{ext}", "a".repeat(5000)),
        24 => {
            ctx.fifos.push(format!("scene/fifo.{ext}"));
            format!("fifo.{ext}")
        }
        25 => "data:application/octet-stream;base64,!!!!".into(),
        26 => "data:application/octet-stream;base64,QUJD".into(),
        27 => "data:application/octet-stream;base64,QQ".into(),
        28 => "data:application/octet-stream;base64,".into(),
        29 => (*rng.pick(&[
            "data:,hello",
            "data:",
            "data:application/octet-stream,plain",
        ]))
        .into(),
        30 => "data:image/png;base64,iVBORw0KGgo=".into(),
        31 => {
            let mut b = base64::encode(&content);
            let k = b.len() / 2;
            b.insert(k, '*');
            format!("data:application/octet-stream;base64,{b}")
        }
        32 => format!("missing.{ext}"),
        _ => {
            canary(ctx);
            format!("./../{name}")
        }
    }
}

fn op_uri(doc: &mut Value, ctx: &mut Ctx, rng: &mut Rng) -> Option<String> {
    let nb = arr_len(doc, "buffers");
    let ni = arr_len(doc, "images");
    if nb + ni == 0 {
        return None;
    }
    let k = rng.below(nb + ni);
    if k < nb {
        let uri = hostile_uri(ctx, rng, Some(k));
        doc["buffers"][k]["uri"] = json!(uri);
        Some(format!("buffers[{k}].uri = {}", short(&uri)))
    } else {
        let j = k - nb;
        let uri = hostile_uri(ctx, rng, None);
        let im = doc["images"][j].as_object_mut()?;
        im.remove("bufferView");
        im.remove("mimeType");
        im.insert("uri".into(), json!(uri));
        Some(format!("images[{j}].uri = {}", short(&uri)))
    }
}

fn short(s: &str) -> String {
    if s.len() > 80 {
        format!("{}...({} chars)", &s[..60], s.len())
    } else {
        s.to_string()
    }
}

fn node_children(doc: &mut Value, i: usize) -> Option<&mut Vec<Value>> {
    let n = doc["nodes"].get_mut(i)?;
    if !n["children"].is_array() {
        n["children"] = json!([]);
    }
    n["children"].as_array_mut()
}

fn op_graph(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let nn = arr_len(doc, "nodes");
    if nn == 0 {
        return None;
    }
    let i = rng.below(nn);
    let j = rng.below(nn);
    match rng.below(6) {
        0 => {
            node_children(doc, i)?.push(json!(i));
            Some(format!("nodes[{i}] is its own child"))
        }
        1 => {
            node_children(doc, i)?.push(json!(j));
            node_children(doc, j)?.push(json!(i));
            Some(format!("cycle: nodes[{i}] <-> nodes[{j}]"))
        }
        2 => {
            doc["nodes"].as_array_mut()?.push(json!({"children": [i]}));
            doc["nodes"].as_array_mut()?.push(json!({"children": [i]}));
            roots(doc).push(json!(nn));
            roots(doc).push(json!(nn + 1));
            Some(format!("nodes[{i}] shared by two new parents"))
        }
        3 => {
            roots(doc).push(json!(i));
            roots(doc).push(json!(i));
            Some(format!("scene roots list nodes[{i}] twice more"))
        }
        4 => {
            node_children(doc, j)?.push(json!(i));
            roots(doc).push(json!(i));
            Some(format!("nodes[{i}] is a root and a child of nodes[{j}]"))
        }
        _ => {
            node_children(doc, i)?.push(json!(i));
            node_children(doc, i)?.push(json!(nn + 5));
            Some(format!(
                "nodes[{i}] children: itself and nodes[{}] (absent)",
                nn + 5
            ))
        }
    }
}

fn op_deep(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let depth = *rng.pick(&[1000usize, 10_000, 100_000]);
    let has_mesh = arr_len(doc, "meshes") > 0;
    let shrink = rng.chance(0.4);
    let base = arr_len(doc, "nodes");
    let nodes = arr_mut(doc, "nodes");
    for k in 0..depth {
        let mut n = Map::new();
        if k + 1 < depth {
            n.insert("children".into(), json!([base + k + 1]));
        } else if has_mesh {
            n.insert("mesh".into(), json!(0));
        }
        if shrink {
            n.insert("scale".into(), json!([0.5, 0.5, 0.5]));
        }
        nodes.push(Value::Object(n));
    }
    roots(doc).push(json!(base));
    Some(format!(
        "a chain of {depth} nested nodes{}",
        if shrink { ", each scaled by 0.5" } else { "" }
    ))
}

fn op_many(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let base = arr_len(doc, "nodes");
    if rng.chance(0.5) {
        let n = *rng.pick(&[64usize, 1000, 20_000]);
        let ty = *rng.pick(&["point", "spot", "directional"]);
        let lights: Vec<Value> = (0..n)
            .map(|_| json!({"type": ty, "intensity": 1.0, "spot": {"outerConeAngle": 0.5}}))
            .collect();
        doc["extensions"]["KHR_lights_punctual"] = json!({ "lights": lights });
        arr_mut(doc, "extensionsUsed").push(json!("KHR_lights_punctual"));
        let nodes = arr_mut(doc, "nodes");
        for k in 0..n {
            nodes.push(json!({"translation": [(k % 7) as f64, 2.0, (k % 5) as f64],
                "extensions": {"KHR_lights_punctual": {"light": k}}}));
        }
        let r = roots(doc);
        for k in 0..n {
            r.push(json!(base + k));
        }
        Some(format!("{n} {ty} lights"))
    } else {
        if arr_len(doc, "meshes") == 0 {
            return None;
        }
        let n = *rng.pick(&[100usize, 2000, 20_000]);
        let nodes = arr_mut(doc, "nodes");
        for k in 0..n {
            nodes.push(json!({"mesh": 0, "translation": [(k % 100) as f64 * 0.01, (k / 100) as f64 * 0.01, 0.0]}));
        }
        let r = roots(doc);
        for k in 0..n {
            r.push(json!(base + k));
        }
        Some(format!("{n} instances of mesh 0"))
    }
}

fn op_extensions(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    if rng.chance(0.25) {
        let key = *rng.pick(&["extensionsRequired", "extensionsUsed"]);
        let v = rng
            .pick(&[
                json!(["KHR_draco_mesh_compression"]),
                json!(["EXT_meshopt_compression"]),
                json!(["KHR_materials_volume"]),
                json!([5]),
                json!("x"),
                json!([""]),
                json!(["KHR_lights_punctual", "KHR_lights_punctual"]),
                json!({}),
            ])
            .clone();
        let s = to_text(&v);
        doc[key] = v;
        return Some(format!("{key} = {s}"));
    }
    let garbage = [
        json!("x"),
        json!(5),
        json!([]),
        Value::Null,
        json!({"KHR_lights_punctual": "x"}),
        json!({"KHR_lights_punctual": {"light": 4294967296u64}}),
        json!({"KHR_lights_punctual": {"light": 0}}),
        json!({"KHR_lights_punctual": {"lights": [
            {"type": "spot", "spot": {"innerConeAngle": 2.0, "outerConeAngle": 1.0}},
            {"type": "point", "intensity": -1.0, "color": [1e39, 0.0, -1.0]},
            {"type": "directional", "range": -5.0},
            {"type": "spot"},
            {"type": "area"},
            {"intensity": 1e39}]}}),
        json!({"KHR_materials_ior": {"ior": 0}}),
        json!({"KHR_materials_ior": {"ior": -1}}),
        json!({"KHR_materials_ior": {"ior": 1e39}}),
        json!({"KHR_materials_transmission": {"transmissionFactor": 5, "transmissionTexture": {"index": 99}}}),
        json!({"KHR_materials_volume": {"thicknessFactor": -1, "attenuationDistance": 0, "attenuationColor": [-1, 2, 1e39]}}),
        json!({"KHR_materials_emissive_strength": {"emissiveStrength": -1e39}}),
        json!({"KHR_materials_emissive_strength": {"emissiveStrength": 1e39}}),
        json!({"KHR_materials_specular": {"specularFactor": 1e39, "specularColorFactor": [-1, "x", 2], "specularColorTexture": {"index": 4294967295u64}}}),
        json!({"KHR_texture_transform": {"offset": [1e39, 0], "scale": [0, 0], "rotation": 1e39, "texCoord": 99}}),
        json!({"KHR_materials_unlit": 5}),
        json!({"EXT_unknown": {"deep": [[[[[]]]]]}}),
        json!({"KHR_draco_mesh_compression": {"bufferView": 99, "attributes": {"POSITION": 0}}}),
    ];
    // Where: the root, a node, a material, a primitive, a texture reference.
    let mut targets: Vec<Vec<Seg>> = vec![vec![]];
    for (col, w) in [
        ("nodes", 1),
        ("materials", 2),
        ("textures", 1),
        ("samplers", 1),
    ] {
        for i in 0..arr_len(doc, col) {
            for _ in 0..w {
                targets.push(vec![Seg::K(col.into()), Seg::I(i)]);
            }
        }
    }
    for p in all_paths(doc) {
        if matches!(
            ends_in_key(&p),
            Some(
                "baseColorTexture"
                    | "normalTexture"
                    | "emissiveTexture"
                    | "metallicRoughnessTexture"
            )
        ) || (matches!(p.last(), Some(Seg::I(_))) && last_key(&p) == Some("primitives"))
        {
            targets.push(p);
        }
    }
    let t = rng.pick(&targets).clone();
    let g = rng.pick(&garbage).clone();
    let s = short(&to_text(&g));
    let obj = at(doc, &t)?;
    if !obj.is_object() {
        return None;
    }
    match g {
        Value::Object(m) if obj["extensions"].is_object() => {
            for (k, v) in m {
                obj["extensions"][k] = v;
            }
        }
        g => obj["extensions"] = g,
    }
    Some(format!(
        "{}.extensions <- {s}",
        if t.is_empty() {
            "<root>".into()
        } else {
            show(&t)
        }
    ))
}

fn op_camera(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let yfov = *rng.pick(&["0.8", "0", "-1", "3.2", "3.14159265", "1e39", "1e-45"]);
    let znear = *rng.pick(&["0.1", "0", "-1", "1e39", "1e-45"]);
    let zfar = *rng.pick(&["100", "0.01", "0", "-1", "1e39"]);
    let aspect = *rng.pick(&["1.5", "0", "-1", "1e39", "1e-45", "1e30"]);
    let mag = *rng.pick(&["1", "0", "-1", "1e39", "1e-45"]);
    let persp = json!({"yfov": raw(yfov), "znear": raw(znear), "zfar": raw(zfar), "aspectRatio": raw(aspect)});
    let ortho = json!({"xmag": raw(mag), "ymag": raw(mag), "znear": raw(znear), "zfar": raw(zfar)});
    let (cam, what) = match rng.below(7) {
        0 => (
            json!({"type": "orthographic", "perspective": persp}),
            "orthographic with only a perspective object",
        ),
        1 => (
            json!({"type": "perspective", "orthographic": ortho}),
            "perspective with only an orthographic object",
        ),
        2 => (
            json!({"type": "perspective", "perspective": persp, "orthographic": ortho}),
            "perspective with both objects",
        ),
        3 => (
            json!({"type": "fisheye", "perspective": persp}),
            "type fisheye",
        ),
        4 => (
            json!({"type": "perspective"}),
            "perspective without its object",
        ),
        5 => (
            json!({"type": "orthographic", "orthographic": ortho}),
            "orthographic",
        ),
        _ => (
            json!({"type": "perspective", "perspective": persp}),
            "perspective",
        ),
    };
    let desc = format!(
        "camera {what} (yfov {yfov}, znear {znear}, zfar {zfar}, aspect {aspect}, mag {mag})"
    );
    let nc = arr_len(doc, "cameras");
    if nc > 0 && rng.chance(0.4) {
        let i = rng.below(nc);
        doc["cameras"][i] = cam;
        return Some(format!("cameras[{i}] = {desc}"));
    }
    arr_mut(doc, "cameras").push(cam);
    let xf = match rng.below(5) {
        0 => json!({"translation": [0, 0, 0]}),
        1 => json!({"translation": [0, 0, 5], "scale": [0, 0, 0]}),
        2 => json!({"translation": [0, 0, 5], "rotation": [0, 0, 0, 0]}),
        3 => json!({"matrix": [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 5, 1]}),
        _ => json!({"translation": [0, 0, 5]}),
    };
    let mut node = xf.clone();
    node["camera"] = json!(nc);
    let ni = arr_len(doc, "nodes");
    arr_mut(doc, "nodes").push(node);
    roots(doc).insert(0, json!(ni));
    Some(format!("new {desc} on a node {}", to_text(&xf)))
}

fn op_image_mime(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let nbv = arr_len(doc, "bufferViews");
    let with_bv: Vec<usize> = (0..arr_len(doc, "images"))
        .filter(|&j| doc["images"][j]["bufferView"].is_u64())
        .collect();
    if !with_bv.is_empty() && rng.chance(0.6) {
        let j = *rng.pick(&with_bv);
        let im = doc["images"][j].as_object_mut()?;
        if rng.chance(0.7) {
            im.remove("mimeType");
            return Some(format!("images[{j}] (a bufferView image) without mimeType"));
        }
        let m = *rng.pick(&["image/gif", "text/plain", "image/ktx2", ""]);
        im.insert("mimeType".into(), json!(m));
        return Some(format!("images[{j}].mimeType = {m:?}"));
    }
    if nbv == 0 || arr_len(doc, "meshes") == 0 {
        return None;
    }
    // An image read from a geometry bufferView, with no mimeType, on every material.
    let bv = rng.below(nbv);
    let im = arr_len(doc, "images");
    arr_mut(doc, "images").push(json!({"bufferView": bv}));
    let t = arr_len(doc, "textures");
    arr_mut(doc, "textures").push(json!({"source": im}));
    if arr_len(doc, "materials") == 0 {
        arr_mut(doc, "materials").push(json!({}));
    }
    for m in arr_mut(doc, "materials") {
        m["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": t});
    }
    for m in doc["meshes"].as_array_mut()? {
        for p in m["primitives"].as_array_mut().into_iter().flatten() {
            p["material"] = json!(0);
        }
    }
    Some(format!(
        "images[{im}] from bufferView {bv} (geometry) without mimeType, used as base colour"
    ))
}

fn f32s(xs: &[f32]) -> Vec<u8> {
    xs.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn add_data_accessor(doc: &mut Value, bytes: &[u8], count: usize, ty: &str) -> usize {
    let b = arr_len(doc, "buffers");
    arr_mut(doc, "buffers").push(json!({"byteLength": bytes.len(),
        "uri": format!("data:application/octet-stream;base64,{}", base64::encode(bytes))}));
    let bv = arr_len(doc, "bufferViews");
    arr_mut(doc, "bufferViews").push(json!({"buffer": b, "byteLength": bytes.len()}));
    let a = arr_len(doc, "accessors");
    let mut acc = json!({"bufferView": bv, "componentType": 5126, "count": count, "type": ty});
    if ty == "VEC3" {
        acc["min"] = json!([-1, -1, -1]);
        acc["max"] = json!([1, 1, 1]);
    }
    arr_mut(doc, "accessors").push(acc);
    a
}

fn op_poison_geometry(doc: &mut Value, ctx: &mut Ctx, rng: &mut Rng) -> Option<String> {
    let mut prims = Vec::new();
    for (m, mesh) in doc["meshes"].as_array()?.iter().enumerate() {
        for (p, prim) in mesh["primitives"]
            .as_array()
            .into_iter()
            .flatten()
            .enumerate()
        {
            if let Some(a) = prim["attributes"]["POSITION"].as_u64() {
                prims.push((m, p, a as usize));
            }
        }
    }
    if prims.is_empty() {
        return None;
    }
    let &(m, p, a) = rng.pick(&prims);
    let count = doc["accessors"][a]["count"]
        .as_u64()
        .unwrap_or(3)
        .clamp(3, 100_000) as usize;
    let kind = *rng.pick(&[
        "nan",
        "inf",
        "huge",
        "degenerate",
        "collinear",
        "tiny",
        "mixed",
    ]);
    let mut pos: Vec<f32> = (0..count * 3)
        .map(|_| (rng.next_u64() % 2000) as f32 / 1000.0 - 1.0)
        .collect();
    for (k, x) in pos.iter_mut().enumerate() {
        let v = k / 3;
        *x = match kind {
            "nan" if rng.chance(0.2) => f32::NAN,
            "inf" if rng.chance(0.2) => f32::INFINITY,
            "huge" => *x * 3e38,
            "degenerate" => 0.25,
            "collinear" => v as f32 * 0.1,
            "tiny" => *x * 1e-30,
            "mixed" => *rng.pick(&[f32::NAN, 0.0, 1e38, -1e38, f32::MIN_POSITIVE, *x]),
            _ => *x,
        };
    }
    let acc = add_data_accessor(doc, &f32s(&pos), count, "VEC3");
    let prim = &mut doc["meshes"][m]["primitives"][p];
    prim["attributes"]["POSITION"] = json!(acc);
    let mut note = format!("meshes[{m}].primitives[{p}] POSITION: {count} {kind} vertices");
    if rng.chance(0.6) {
        // A normal map with no TANGENT: tangents are generated (mikktspace) on it.
        let uv: Vec<f32> = (0..count * 2)
            .map(|_| match kind {
                "nan" | "mixed" if rng.chance(0.2) => f32::NAN,
                "degenerate" => 0.5,
                _ => (rng.next_u64() % 1000) as f32 / 1000.0,
            })
            .collect();
        let nrm: Vec<f32> = (0..count * 3)
            .map(|k| {
                if kind == "degenerate" {
                    0.0
                } else if k % 3 == 2 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let uva = add_data_accessor(doc, &f32s(&uv), count, "VEC2");
        let na = add_data_accessor(doc, &f32s(&nrm), count, "VEC3");
        let img = arr_len(doc, "images");
        arr_mut(doc, "images").push(json!({"uri": "normal-map.png"}));
        ctx.files
            .push(("scene/normal-map.png".into(), ctx.seed.image.clone()));
        let tex = arr_len(doc, "textures");
        arr_mut(doc, "textures").push(json!({"source": img}));
        let mat = arr_len(doc, "materials");
        arr_mut(doc, "materials").push(json!({"normalTexture": {"index": tex}}));
        let prim = &mut doc["meshes"][m]["primitives"][p];
        prim["attributes"]["TEXCOORD_0"] = json!(uva);
        prim["attributes"]["NORMAL"] = json!(na);
        prim["attributes"].as_object_mut()?.remove("TANGENT");
        prim["material"] = json!(mat);
        note.push_str(", with a normal map and no TANGENT");
    }
    Some(note)
}

fn op_reinterpret(doc: &mut Value, rng: &mut Rng) -> Option<String> {
    let na = arr_len(doc, "accessors");
    let nbv = arr_len(doc, "bufferViews");
    if na == 0 || nbv == 0 {
        return None;
    }
    let i = rng.below(na);
    let acc = &mut doc["accessors"][i];
    match rng.below(3) {
        0 => {
            let d = rng.range(1, 3);
            let o = acc["byteOffset"].as_u64().unwrap_or(0) + d;
            acc["byteOffset"] = json!(o);
            Some(format!("accessors[{i}].byteOffset = {o} (misaligned)"))
        }
        1 => {
            let bv = rng.below(nbv);
            acc["bufferView"] = json!(bv);
            Some(format!("accessors[{i}] reads bufferView {bv}"))
        }
        _ => {
            let t = *rng.pick(&["SCALAR", "VEC2", "VEC4", "MAT4"]);
            acc["type"] = json!(t);
            Some(format!("accessors[{i}].type = {t}"))
        }
    }
}

thread_local!(static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });

/// Silences the panics of operators that hit a value of the wrong type (caught and
/// skipped); every other panic is reported as before.
pub fn install_quiet_hook() {
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !QUIET.with(|q| q.get()) {
            prev(info)
        }
    }));
}

const JSON_OPS: &[(&str, u32)] = &[
    ("index", 14),
    ("float", 12),
    ("drop", 8),
    ("duplicate", 5),
    ("swap-type", 8),
    ("counts", 10),
    ("sparse", 5),
    ("type-strings", 8),
    ("uri", 14),
    ("graph", 6),
    ("deep", 3),
    ("many", 3),
    ("extensions", 6),
    ("camera", 7),
    ("image-mime", 3),
    ("poison-geometry", 6),
    ("reinterpret", 4),
];

fn mutate_json(doc: &mut Value, ctx: &mut Ctx, rng: &mut Rng, notes: &mut Vec<String>) {
    let n_ops = match rng.below(20) {
        0..=11 => 1,
        12..=16 => 2,
        _ => 3,
    };
    let weights: Vec<u32> = JSON_OPS.iter().map(|o| o.1).collect();
    let mut done = 0;
    let mut tries = 0;
    let mut big = false;
    while done < n_ops && tries < 30 {
        tries += 1;
        let name = JSON_OPS[rng.weighted(&weights)].0;
        // The large documents (deep chains, thousands of lights) come last and once.
        if matches!(name, "deep" | "many") && (big || done + 1 < n_ops) {
            continue;
        }
        // serde_json's IndexMut panics on a value of the wrong type, which an earlier
        // mutation may have left: such an operator is skipped, the document restored.
        let backup = doc.clone();
        QUIET.with(|q| q.set(true));
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match name {
            "index" => op_index(doc, rng),
            "float" => op_float(doc, rng),
            "drop" => op_drop(doc, rng),
            "duplicate" => op_duplicate(doc, rng),
            "swap-type" => op_swap_type(doc, rng),
            "counts" => op_counts(doc, rng),
            "sparse" => op_sparse(doc, rng),
            "type-strings" => op_type_strings(doc, rng),
            "uri" => op_uri(doc, ctx, rng),
            "graph" => op_graph(doc, rng),
            "deep" => op_deep(doc, rng),
            "many" => op_many(doc, rng),
            "extensions" => op_extensions(doc, rng),
            "camera" => op_camera(doc, rng),
            "image-mime" => op_image_mime(doc, rng),
            "poison-geometry" => op_poison_geometry(doc, ctx, rng),
            _ => op_reinterpret(doc, rng),
        }));
        QUIET.with(|q| q.set(false));
        let r = r.unwrap_or_else(|_| {
            *doc = backup;
            None
        });
        if let Some(note) = r {
            big |= matches!(name, "deep" | "many");
            notes.push(format!("json/{name}: {note}"));
            done += 1;
        }
    }
}

// ---------------------------------------------------------------- GLB framing, bytes

fn set_u32(b: &mut [u8], off: usize, v: u32) {
    if off + 4 <= b.len() {
        b[off..off + 4].copy_from_slice(&v.to_le_bytes());
    }
}

fn mutate_glb_framing(bytes: &mut Vec<u8>, rng: &mut Rng) -> String {
    let len = bytes.len() as u32;
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap());
    let bin_off = 20 + json_len as usize;
    match rng.below(12) {
        0 => {
            let m = *rng.pick(&[b"gltf", b"GLTF", b"glTf", b"\0\0\0\0"]);
            bytes[0..4].copy_from_slice(m);
            format!("magic {:?}", String::from_utf8_lossy(m))
        }
        1 => {
            let v = *rng.pick(&[0u32, 1, 3, u32::MAX]);
            set_u32(bytes, 4, v);
            format!("version {v}")
        }
        2 => {
            let v = *rng.pick(&[
                0u32,
                12,
                20,
                len.wrapping_sub(1),
                len + 1,
                len + 4096,
                u32::MAX,
            ]);
            set_u32(bytes, 8, v);
            format!("header length {v} (file {len})")
        }
        3 => {
            let v = *rng.pick(&[
                0u32,
                json_len.wrapping_sub(1),
                json_len.wrapping_add(1),
                json_len.wrapping_add(4),
                len,
                u32::MAX,
                u32::MAX - 3,
            ]);
            set_u32(bytes, 12, v);
            format!("JSON chunk length {v} (was {json_len})")
        }
        4 => {
            let t = *rng.pick(&[0x004E_4942u32, 0, 0x584F_534A, u32::MAX]);
            set_u32(bytes, 16, t);
            format!("JSON chunk type {t:#x}")
        }
        5 if bin_off + 8 <= bytes.len() => {
            let v = *rng.pick(&[0u32, 1, 4, u32::MAX, u32::MAX - 3, len]);
            set_u32(bytes, bin_off, v);
            format!("BIN chunk length {v}")
        }
        6 if bin_off + 8 <= bytes.len() => {
            let t = *rng.pick(&[0x4E4F_534Au32, 0, 0x12345678]);
            set_u32(bytes, bin_off + 4, t);
            format!("BIN chunk type {t:#x}")
        }
        7 if bin_off < bytes.len() => {
            bytes.truncate(bin_off);
            set_u32(bytes, 8, bin_off as u32);
            "BIN chunk removed (header length fixed)".into()
        }
        8 => {
            let extra = [
                8u32.to_le_bytes(),
                0x5A5A_5A5Au32.to_le_bytes(),
                [1; 4],
                [2; 4],
            ]
            .concat();
            bytes.extend_from_slice(&extra);
            let l = bytes.len() as u32;
            set_u32(bytes, 8, l);
            "an extra unknown chunk appended".into()
        }
        9 => {
            let json = bytes[20..bin_off.min(bytes.len())].to_vec();
            let chunk = [
                json_len.to_le_bytes().to_vec(),
                0x4E4F_534Au32.to_le_bytes().to_vec(),
                json,
            ]
            .concat();
            bytes.splice(12..12, chunk);
            let l = bytes.len() as u32;
            set_u32(bytes, 8, l);
            "JSON chunk duplicated".into()
        }
        10 => {
            let at = rng.below(bytes.len());
            bytes.truncate(at);
            format!("truncated to {at} of {len} bytes (header unchanged)")
        }
        _ => {
            // JSON padded with NULs rather than spaces, or a non-UTF-8 byte in it.
            let end = bin_off.min(bytes.len());
            if rng.chance(0.5) && end > 24 {
                let k = 20 + rng.below(end - 20);
                bytes[k] = 0xFF;
                format!("byte {k} of the JSON chunk = 0xFF")
            } else {
                let k = end - 1;
                bytes[k] = 0;
                "JSON chunk padded with NUL".into()
            }
        }
    }
}

fn mutate_bytes(bytes: &mut Vec<u8>, other: &[u8], rng: &mut Rng) -> String {
    if bytes.is_empty() {
        bytes.push(b'{');
    }
    let len = bytes.len();
    match rng.below(7) {
        0 | 1 => {
            let n = rng.range(1, 16) as usize;
            for _ in 0..n {
                let k = rng.below(len);
                bytes[k] ^= 1 << rng.below(8);
            }
            format!("{n} bit flips")
        }
        2 => {
            let k = rng.below(len);
            bytes.truncate(k);
            format!("truncated to {k} of {len} bytes")
        }
        3 => {
            let k = rng.below(len);
            let j = rng.below(other.len().max(1));
            bytes.truncate(k);
            bytes.extend_from_slice(other.get(j..).unwrap_or(&[]));
            format!("spliced: first {k} bytes + another seed from byte {j}")
        }
        4 => {
            let k = rng.below(len);
            let n = rng.range(1, 64) as usize;
            let junk: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            bytes.splice(k..k, junk);
            format!("{n} random bytes inserted at {k}")
        }
        5 => {
            let k = rng.below(len);
            let n = rng.range(1, 256).min((len - k) as u64) as usize;
            let chunk = bytes[k..k + n].to_vec();
            bytes.splice(k..k, chunk);
            format!("bytes {k}..{} duplicated", k + n)
        }
        _ => {
            let t = *rng.pick(&["bom", "trailing", "nested"]);
            match t {
                "bom" => {
                    bytes.splice(0..0, [0xEF, 0xBB, 0xBF]);
                }
                "trailing" => bytes.extend_from_slice(b"}}]]garbage\0"),
                _ => {
                    *bytes = [
                        b"{\"asset\":{\"version\":\"2.0\"},\"extras\":".to_vec(),
                        vec![b'['; 100_000],
                    ]
                    .concat();
                }
            }
            format!("text: {t}")
        }
    }
}

// ---------------------------------------------------------------- URIs outside

/// Whether a URI names a file outside the scene folder (after percent-decoding):
/// absolute, a scheme other than data:, or `..` past the folder.
pub fn is_outside(uri: &str) -> bool {
    if uri.starts_with("data:") {
        return false;
    }
    let d = String::from_utf8_lossy(&percent_decode(uri)).into_owned();
    if d.starts_with('/') || d.starts_with("file:") || d.contains(":\\") {
        return true;
    }
    let mut depth: i64 = 0;
    for c in d.split('/') {
        match c {
            ".." => depth -= 1,
            "" | "." => {}
            _ => depth += 1,
        }
        if depth < 0 {
            return true;
        }
    }
    false
}

fn outside_uris(doc: &Value) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    for (col, image) in [("buffers", false), ("images", true)] {
        for x in doc[col].as_array().into_iter().flatten() {
            if let Some(u) = x["uri"].as_str() {
                if is_outside(u) {
                    out.push((u.to_string(), image));
                }
            }
        }
    }
    out
}

// ---------------------------------------------------------------- cases

pub const BASE_ARGS: &[&str] = &[
    "--cpu", "--width", "16", "--height", "12", "--spp", "1", "-o", "out.png",
];

pub fn make_case(seeds: &[Seed], campaign: u64, n: u64, canary_dir: &Path) -> Case {
    let mut rng = Rng::for_case(campaign, n);
    // json mutations, GLB framing, raw bytes, command line.
    let category = rng.weighted(&[60, 10, 12, 18]);
    let glbs: Vec<&Seed> = seeds.iter().filter(|s| s.glb).collect();
    let seed = if category == 1 && !glbs.is_empty() {
        *rng.pick(&glbs)
    } else {
        rng.pick(seeds)
    };
    let mut case = Case {
        n,
        seed_id: seed.id.clone(),
        scene_rel: format!("scene/{}", seed.file_name),
        scene_bytes: seed.bytes.clone(),
        files: seed
            .siblings
            .iter()
            .map(|(r, c)| (format!("scene/{r}"), c.clone()))
            .collect(),
        fifos: Vec::new(),
        dirs: Vec::new(),
        args: Vec::new(),
        out: Some("out.png".into()),
        notes: Vec::new(),
        needles: vec![seed.file_name.clone()],
        outside: Vec::new(),
        expect_size: Some((16, 12)),
    };
    let mut ctx = Ctx {
        seed,
        canary_dir,
        files: Vec::new(),
        fifos: Vec::new(),
    };
    let json_too = category == 0 || (category == 3 && rng.chance(0.2));
    if json_too {
        if let Some(mut doc) = json_of(&seed.bytes, seed.glb) {
            mutate_json(&mut doc, &mut ctx, &mut rng, &mut case.notes);
            let text = to_text(&doc);
            case.scene_bytes = if seed.glb {
                let bin = glb_split(&seed.bytes).and_then(|(_, b)| b);
                glb_build(text.as_bytes(), bin.as_deref())
            } else {
                text.into_bytes()
            };
            case.outside = outside_uris(&doc);
        }
    }
    match category {
        1 if seed.glb => {
            let note = mutate_glb_framing(&mut case.scene_bytes, &mut rng);
            case.notes.push(format!("glb: {note}"));
        }
        1 | 2 => {
            let other = &rng.pick(seeds).bytes;
            let note = mutate_bytes(&mut case.scene_bytes, other, &mut rng);
            case.notes.push(format!("bytes: {note}"));
            // Whatever still parses is checked for URIs outside the folder too.
            if let Some(doc) = json_of(&case.scene_bytes, seed.glb) {
                case.outside = outside_uris(&doc);
            }
        }
        _ => {}
    }
    let mut args: Vec<String> = vec!["render".into(), case.scene_rel.clone()];
    args.extend(BASE_ARGS.iter().map(|s| s.to_string()));
    case.args = args;
    if category == 3 {
        crate::cli::mutate_cli(&mut case, &mut rng);
    }
    case.files.extend(ctx.files);
    case.fifos.extend(ctx.fifos);
    case
}
