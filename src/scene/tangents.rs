//! Tangent generation for normal maps: MikkTSpace (the `mikktspace` crate), the
//! algorithm glTF names for files without a TANGENT attribute, so that maps baked by
//! the usual tools come out as they were baked.
use glam::{Vec2, Vec3, Vec4};

use super::Mesh;

struct Geometry<'a> {
    mesh: &'a Mesh,
    uv: &'a [Vec2],
    /// The triangles MikkTSpace sees: those with a finite, non-zero area in both
    /// position and UV space. The crate panics on some degenerate faces (three equal
    /// corners) and its vertex welding need not end on non-finite input, and such a
    /// face has no tangent to give anyway; its vertices keep a zero tangent, which the
    /// shaders read as "no normal map here".
    faces: Vec<usize>,
    /// Per vertex: the accumulated tangent (MikkTSpace writes per face corner; corners
    /// sharing a glTF vertex share its UV and normal, so they agree except where
    /// MikkTSpace splits a vertex, and there the last corner wins).
    out: Vec<Vec4>,
}

impl Geometry<'_> {
    fn vertex(&self, face: usize, vert: usize) -> usize {
        self.mesh.indices[self.faces[face]][vert] as usize
    }

    fn face_normal(&self, face: usize) -> Vec3 {
        let [a, b, c] =
            self.mesh.indices[self.faces[face]].map(|i| self.mesh.positions[i as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    }
}

impl mikktspace::Geometry for Geometry<'_> {
    fn num_faces(&self) -> usize {
        self.faces.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.vertex(face, vert)].to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        match &self.mesh.normals {
            Some(n) => n[self.vertex(face, vert)].to_array(),
            None => self.face_normal(face).to_array(),
        }
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        // glTF's v runs down the image, but its normal maps have +Y up the image (the
        // OpenGL convention the tools bake in): MikkTSpace gets v flipped, so that its
        // bitangent points up the image, as the map's green channel does.
        let uv = self.uv[self.vertex(face, vert)];
        [uv.x, 1.0 - uv.y]
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        let v = self.vertex(face, vert);
        self.out[v] = Vec4::from_array(tangent);
    }
}

/// Per-vertex tangents (xyz, bitangent sign in w) from UV set `set`, or `None` when the
/// mesh has no such UVs or MikkTSpace fails (degenerate input).
pub fn generate(mesh: &Mesh, set: usize) -> Option<Vec<Vec4>> {
    let uv = mesh.uv.get(set)?.as_ref()?;
    let n = mesh.positions.len();
    let faces: Vec<usize> = (0..mesh.indices.len())
        .filter(|&f| {
            let t = mesh.indices[f].map(|i| i as usize);
            if t.iter().any(|&i| i >= n || i >= uv.len()) {
                return false;
            }
            let [a, b, c] = t.map(|i| mesh.positions[i]);
            let [ua, ub, uc] = t.map(|i| uv[i]);
            let area = (b - a).cross(c - a).length_squared();
            let uv_area = (ub - ua).perp_dot(uc - ua);
            area.is_finite() && area > 0.0 && uv_area.is_finite() && uv_area != 0.0
        })
        .collect();
    if faces.is_empty() {
        return Some(vec![Vec4::ZERO; n]);
    }
    let mut g = Geometry {
        mesh,
        uv,
        faces,
        out: vec![Vec4::ZERO; n],
    };
    if !mikktspace::generate_tangents(&mut g) {
        return None;
    }
    Some(g.out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quad_gets_the_u_direction_as_tangent() {
        // A quad in the xy plane, u along +x and glTF's v along −y (v points down the
        // image): tangent +x, and the bitangent sign makes B = N × T · w point up the
        // image, +y.
        let mesh = Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
            normals: Some(vec![Vec3::Z; 4]),
            indices: vec![[0, 1, 2], [0, 2, 3]],
            material: 0,
            uv: [
                Some(vec![
                    Vec2::new(0.0, 1.0),
                    Vec2::new(1.0, 1.0),
                    Vec2::new(1.0, 0.0),
                    Vec2::new(0.0, 0.0),
                ]),
                None,
            ],
            colors: None,
            tangents: None,
        };
        let t = generate(&mesh, 0).expect("tangents");
        for v in &t {
            assert!((v.truncate() - Vec3::X).length() < 1e-5, "{v}");
            let b = Vec3::Z.cross(v.truncate()) * v.w;
            assert!((b - Vec3::Y).length() < 1e-5, "{b}");
        }
        assert!(generate(&mesh, 1).is_none());
    }

    #[test]
    fn degenerate_faces_get_no_tangent_and_no_panic() {
        // Three equal corners (which MikkTSpace itself panics on), a face with equal UVs,
        // and a good face: only the good face's corners get a tangent.
        let p = |x: f32, y: f32| Vec3::new(x, y, 0.0);
        let mesh = Mesh {
            positions: vec![
                p(0.0, 0.0),
                p(0.0, 0.0),
                p(0.0, 0.0),
                p(1.0, 0.0),
                p(0.0, 1.0),
                p(2.0, 0.0),
                p(3.0, 0.0),
                p(2.0, 1.0),
            ],
            normals: None,
            indices: vec![[0, 1, 2], [0, 3, 4], [5, 6, 7]],
            material: 0,
            uv: [
                Some(vec![
                    Vec2::ZERO,
                    Vec2::X,
                    Vec2::Y,
                    Vec2::ZERO,
                    Vec2::ZERO,
                    Vec2::new(0.0, 1.0),
                    Vec2::new(1.0, 1.0),
                    Vec2::new(0.0, 0.0),
                ]),
                None,
            ],
            colors: None,
            tangents: None,
        };
        let t = generate(&mesh, 0).expect("tangents");
        assert!(t[..5].iter().all(|v| *v == Vec4::ZERO), "{t:?}");
        assert!(
            t[5..]
                .iter()
                .all(|v| (v.truncate() - Vec3::X).length() < 1e-5),
            "{t:?}"
        );
    }
}
