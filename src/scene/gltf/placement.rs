//! Where things are: node transforms in double precision, and the rebasing of the world
//! on the camera.
//!
//! The renderers work in f32, whose spacing at 10⁷ is 1.0: a glTF file that places its
//! scene far from the origin (geospatial ECEF coordinates, ≈ 6.4·10⁶ m; CAD assemblies
//! in millimetres) would lose everything below that spacing, cameras included. So the
//! node transforms are read from the file's JSON as f64 (the `gltf` crate stores them
//! as f32), the hierarchy is composed in f64, and the world is moved so that the chosen
//! camera sits at the origin (without a camera: the centre of the geometry's bounds)
//! before anything becomes f32. Rendering is invariant under that translation; what
//! stays close to the camera keeps all its precision. Vertex positions themselves are
//! f32 in the file: a mesh whose own coordinates are far larger than its extent cannot
//! be rescued (the loader warns), only one placed far away by its node can.
use glam::{DMat4, DQuat, DVec3};
use serde_json::Value;

/// The file's JSON, parsed with serde_json (whose numbers are f64): the text of a
/// `.gltf`, or the JSON chunk of a `.glb`.
pub fn raw_json(bytes: &[u8]) -> Option<Value> {
    let text = if bytes.starts_with(b"glTF") {
        // GLB: 12-byte header, then the first chunk (length, type "JSON", data).
        let len = u32::from_le_bytes(bytes.get(12..16)?.try_into().ok()?) as usize;
        if bytes.get(16..20)? != b"JSON" {
            return None;
        }
        bytes.get(20..20usize.checked_add(len)?)?
    } else {
        bytes
    };
    serde_json::from_slice(text).ok()
}

/// Node transforms in f64, read from the raw JSON.
pub struct NodeTransforms {
    nodes: Vec<Value>,
}

fn numbers<const N: usize>(v: Option<&Value>) -> Option<[f64; N]> {
    let a = v?.as_array()?;
    if a.len() != N {
        return None;
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    Some(out)
}

impl NodeTransforms {
    pub fn new(json: Option<&Value>) -> NodeTransforms {
        let nodes = json
            .and_then(|j| j.get("nodes"))
            .and_then(|n| n.as_array())
            .cloned()
            .unwrap_or_default();
        NodeTransforms { nodes }
    }

    /// The local transform of `node` in f64: its `matrix` (column-major), or
    /// T·R·S from `translation`, `rotation` (a quaternion x, y, z, w) and `scale`. Where
    /// the JSON cannot be read (it can, once the document is valid), `fallback` (the
    /// crate's f32 matrix) is used.
    pub fn local(&self, node: usize, fallback: [[f32; 4]; 4]) -> DMat4 {
        let from_f32 = || DMat4::from_cols_array_2d(&fallback.map(|c| c.map(f64::from)));
        let Some(n) = self.nodes.get(node) else {
            return from_f32();
        };
        if let Some(m) = n.get("matrix") {
            return numbers::<16>(Some(m)).map_or_else(from_f32, |m| DMat4::from_cols_array(&m));
        }
        let t = match n.get("translation") {
            None => Some([0.0; 3]),
            v => numbers::<3>(v),
        };
        let r = match n.get("rotation") {
            None => Some([0.0, 0.0, 0.0, 1.0]),
            v => numbers::<4>(v),
        };
        let s = match n.get("scale") {
            None => Some([1.0; 3]),
            v => numbers::<3>(v),
        };
        match (t, r, s) {
            (Some(t), Some(r), Some(s)) => DMat4::from_scale_rotation_translation(
                DVec3::from_array(s),
                DQuat::from_array(r),
                DVec3::from_array(t),
            ),
            _ => from_f32(),
        }
    }
}

/// `world` moved by −`origin` and rounded to f32: what the renderers store.
pub fn rebased(world: &DMat4, origin: DVec3) -> glam::Mat4 {
    (DMat4::from_translation(-origin) * *world).as_mat4()
}

/// Whether a mesh's own coordinates are too far from its extent for f32 to resolve it:
/// beyond 2¹⁴ times its extent, f32 spacing exceeds 1/1000 of the mesh's size
/// (2⁻²³·2¹⁴ ≈ 2·10⁻³), a visible loss. Returns (largest coordinate, extent).
pub fn far_from_its_extent(positions: &[glam::Vec3]) -> Option<(f32, f32)> {
    let (lo, hi) = positions.iter().fold(
        (
            glam::Vec3::splat(f32::INFINITY),
            glam::Vec3::splat(f32::NEG_INFINITY),
        ),
        |(a, b), p| (a.min(*p), b.max(*p)),
    );
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let extent = (hi - lo).max_element();
    let largest = lo.abs().max(hi.abs()).max_element();
    (extent > 0.0 && largest > 16384.0 * extent).then_some((largest, extent))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transforms_keep_f64_digits_f32_would_lose() {
        let json: Value = serde_json::from_str(
            r#"{"nodes": [{"translation": [6378137.25, -0.5, 1e7]},
                          {"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 1234567.125,0,0,1]},
                          {"rotation": [0, 0.7071067811865476, 0, 0.7071067811865476], "scale": [2, 2, 2]}]}"#,
        )
        .unwrap();
        let t = NodeTransforms::new(Some(&json));
        let id = glam::Mat4::IDENTITY.to_cols_array_2d();
        assert_eq!(
            t.local(0, id).w_axis.truncate(),
            DVec3::new(6378137.25, -0.5, 1e7)
        );
        assert_eq!(t.local(1, id).w_axis.x, 1234567.125);
        let p = t.local(2, id).transform_point3(DVec3::X);
        assert!((p - DVec3::new(0.0, 0.0, -2.0)).length() < 1e-12, "{p}");
        // Rebasing on a far camera leaves small, exact offsets.
        let m = rebased(&t.local(0, id), DVec3::new(6378137.0, 0.0, 1e7));
        assert_eq!(m.w_axis.truncate(), glam::Vec3::new(0.25, -0.5, 0.0));
        // A node index the JSON lacks falls back to the crate's matrix.
        assert_eq!(t.local(9, id), DMat4::IDENTITY);
    }

    #[test]
    fn far_geometry_is_detected() {
        let near = [glam::Vec3::ZERO, glam::Vec3::ONE];
        assert_eq!(far_from_its_extent(&near), None);
        let far = [glam::Vec3::splat(1e7), glam::Vec3::splat(1e7 + 1.0)];
        assert_eq!(far_from_its_extent(&far), Some((1e7 + 1.0, 1.0)));
    }

    #[test]
    fn glb_json_chunk_is_found() {
        let json = br#"{"asset":{"version":"2.0"}}"#;
        let mut glb = b"glTF".to_vec();
        glb.extend(2u32.to_le_bytes());
        glb.extend((20 + json.len() as u32).to_le_bytes());
        glb.extend((json.len() as u32).to_le_bytes());
        glb.extend(b"JSON");
        glb.extend(json);
        assert_eq!(raw_json(&glb).unwrap()["asset"]["version"], "2.0");
        assert!(raw_json(&glb[..22]).is_none());
    }
}
