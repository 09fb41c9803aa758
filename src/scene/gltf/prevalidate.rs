//! Checks on the raw JSON that must come before the `gltf` crate sees the document.
//!
//! The crate's structural validation indexes the accessor array with a primitive's
//! POSITION attribute before checking that index, and its typed accessors unwrap a few
//! fields the schema makes conditional (a camera's projection object, an image's
//! `mimeType`, a spot light's cone). Those are checked here, with errors that name
//! the object. The size of every top-level array is capped too: the typed parse
//! allocates a few hundred bytes per element, so a small file of empty objects could
//! otherwise take gigabytes.
use anyhow::{bail, Result};
use serde_json::Value;

/// The most elements read in any top-level array (nodes, meshes, accessors, ...).
pub const MAX_ITEMS: usize = 1 << 20;

fn array<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

pub fn check(root: &Value) -> Result<()> {
    if let Some(obj) = root.as_object() {
        for (key, v) in obj {
            if let Some(a) = v.as_array() {
                if a.len() > MAX_ITEMS {
                    bail!(
                        "the file has {} {key}; ashray reads at most {MAX_ITEMS} of each kind",
                        a.len()
                    );
                }
            }
        }
    }
    let accessors = array(root, "accessors").len();
    for (m, mesh) in array(root, "meshes").iter().enumerate() {
        for (p, prim) in array(mesh, "primitives").iter().enumerate() {
            let maps = std::iter::once(prim.get("attributes"))
                .chain(array(prim, "targets").iter().map(Some))
                .flatten()
                .filter_map(Value::as_object);
            for map in maps {
                for (name, index) in map {
                    if let Some(i) = index.as_u64() {
                        if i as usize >= accessors {
                            bail!(
                                "mesh {m} primitive {p}: attribute {name} refers to accessor {i}, \
                                 but the file has {accessors}"
                            );
                        }
                    }
                }
            }
        }
    }
    for (i, cam) in array(root, "cameras").iter().enumerate() {
        if let Some(kind) = cam.get("type").and_then(Value::as_str) {
            if matches!(kind, "perspective" | "orthographic") && cam.get(kind).is_none() {
                bail!("camera {i} is of type \"{kind}\" but has no \"{kind}\" object");
            }
        }
    }
    for (i, img) in array(root, "images").iter().enumerate() {
        let view = img.get("bufferView").is_some();
        if view && img.get("mimeType").is_none() {
            bail!("image {i} has a bufferView but no mimeType (the glTF schema requires one)");
        }
        if !view && img.get("uri").is_none() {
            bail!("image {i} has neither a uri nor a bufferView");
        }
    }
    let lights = root
        .get("extensions")
        .and_then(|e| e.get("KHR_lights_punctual"))
        .map_or(&[][..], |l| array(l, "lights"));
    for (i, light) in lights.iter().enumerate() {
        if light.get("type").and_then(Value::as_str) == Some("spot") && light.get("spot").is_none()
        {
            bail!("KHR_lights_punctual light {i} is a spot light without a \"spot\" object");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn err(v: Value) -> String {
        check(&v).unwrap_err().to_string()
    }

    #[test]
    fn what_the_crate_would_unwrap_is_an_error() {
        let e = err(json!({"accessors": [{}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 99}}]}]}));
        assert!(
            e.contains("POSITION refers to accessor 99, but the file has 1"),
            "{e}"
        );
        let e = err(json!({"cameras": [{"type": "perspective", "orthographic": {}}]}));
        assert!(e.contains("camera 0 is of type \"perspective\""), "{e}");
        let e = err(json!({"images": [{"bufferView": 0}]}));
        assert!(e.contains("no mimeType"), "{e}");
        let e = err(json!({"images": [{}]}));
        assert!(e.contains("neither a uri nor a bufferView"), "{e}");
        let e = err(json!({"extensions": {"KHR_lights_punctual": {"lights": [{"type": "spot"}]}}}));
        assert!(e.contains("spot light without"), "{e}");
        let many = Value::Array(vec![json!({}); MAX_ITEMS + 1]);
        let e = err(json!({ "nodes": many }));
        assert!(e.contains("ashray reads at most"), "{e}");
        check(&json!({"accessors": [{}], "images": [{"uri": "a.png"}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}]}))
        .unwrap();
    }
}
