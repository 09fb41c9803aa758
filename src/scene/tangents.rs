//! Tangent generation for normal maps: MikkTSpace (the `mikktspace` crate), the
//! algorithm glTF names for files without a TANGENT attribute, so that maps baked by
//! the usual tools come out as they were baked.
use glam::{Vec2, Vec3, Vec4};

use super::Mesh;

struct Geometry<'a> {
    mesh: &'a Mesh,
    uv: &'a [Vec2],
    /// Per vertex: the accumulated tangent (MikkTSpace writes per face corner; corners
    /// sharing a glTF vertex share its UV and normal, so they agree except where
    /// MikkTSpace splits a vertex, and there the last corner wins).
    out: Vec<Vec4>,
}

impl Geometry<'_> {
    fn vertex(&self, face: usize, vert: usize) -> usize {
        self.mesh.indices[face][vert] as usize
    }

    fn face_normal(&self, face: usize) -> Vec3 {
        let [a, b, c] = self.mesh.indices[face].map(|i| self.mesh.positions[i as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    }
}

impl mikktspace::Geometry for Geometry<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.indices.len()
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
    let mut g = Geometry {
        mesh,
        uv,
        out: vec![Vec4::ZERO; mesh.positions.len()],
    };
    if mesh.indices.is_empty() || !mikktspace::generate_tangents(&mut g) {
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
}
