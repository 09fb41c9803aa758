//! Lights with area, collected from the scene's emissive geometry: every sphere and
//! every triangle whose material emits is also a light that shading samples for soft
//! shadows (`shaders/lib/area_lights.glsl`). Two consecutive triangles `[a, b, c]`,
//! `[a, c, d]` of one mesh that form a parallelogram (what [`super::builtin::quad`] and
//! most exporters write for a rectangle) become one quad light, sampled over the whole
//! rectangle. Triangles of instanced meshes are placed in world space, one light per
//! instance.
//!
//! A quad or triangle of a single-sided material emits from its front face only (the
//! counter-clockwise side, where rays can see it), one of a double-sided material from
//! both ([`gt::AREA_ONE_SIDED`]); a sphere emits outwards.
//!
//! Each light is chosen with probability proportional to its emitted power
//! `π · L_lum · area` (area counted once per emitting face; a sphere's is 4πr²),
//! stored as `pmf` and an inclusive `cdf` whose last entry is exactly 1.
use glam::{Mat4, Vec3};

use super::{Mesh, Scene};
use crate::gpu_types as gt;

/// Rec. 709 luminance: the weight of a radiance in the power-proportional choice.
fn luminance(c: [f32; 3]) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Emits light that shading samples (unlit materials only show their colour).
/// Emission under an emissive texture varies over the surface; a light's radiance here
/// is one colour, so such surfaces are shown (the texture is applied where a ray hits
/// them) but not sampled as lights (the loader says so). `material_maps` is the
/// scene's (or the flattened scene's) list; the path tracer asks the same of a hit.
pub fn emits(material_maps: &[gt::MaterialMaps], m: &gt::Material) -> bool {
    let textured = m.maps.checked_sub(1).is_some_and(|i| {
        material_maps
            .get(i as usize)
            .is_some_and(|mm| mm.emissive.texture != 0)
    });
    m.unlit == 0 && !textured && m.emission.iter().any(|&x| x > 0.0)
}

/// Whether any geometry emits light: an emissive material (textured or not, but not
/// unlit) on a sphere, a mesh or an instanced mesh with at least one instance. A scene
/// lit only by its emitters needs no other light.
pub fn anything_emits(scene: &Scene) -> bool {
    let emissive = |i: u32| {
        let m = &scene.materials[i as usize];
        m.unlit == 0 && m.emission.iter().any(|&x| x > 0.0)
    };
    scene.spheres.iter().any(|s| emissive(s.material))
        || scene
            .meshes
            .iter()
            .any(|m| !m.indices.is_empty() && emissive(m.material))
        || scene.instanced.iter().any(|i| {
            !i.transforms.is_empty() && !i.mesh.indices.is_empty() && emissive(i.mesh.material)
        })
}

/// Whether `[a, b, c]` followed by `[a, c, d]` is a parallelogram: `c = b + d − a` to
/// within f32 rounding of the coordinates (4 ulps of the largest one).
fn parallelogram(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> bool {
    let scale = a.abs().max(b.abs()).max(c.abs()).max(d.abs()).max_element();
    (b + d - a - c).abs().max_element() <= 4.0 * f32::EPSILON * scale
}

/// The lights of one mesh (placed by `to_world` if instanced). `one_sided`: its
/// material is single-sided, so each light emits from its front only.
fn push_mesh(
    mesh: &Mesh,
    to_world: Option<Mat4>,
    radiance: [f32; 3],
    one_sided: bool,
    out: &mut Vec<gt::AreaLight>,
) {
    let place = |p: Vec3| to_world.map_or(p, |m| m.transform_point3(p));
    let pos = |i: u32| place(mesh.positions[i as usize]);
    // The front is the counter-clockwise side in the mesh's own space. A mirroring
    // instance transform (negative determinant) turns it clockwise in world space
    // (cross(Ma, Mb) = det(M)·M⁻ᵀ·cross(a, b)), so the edges swap there to keep
    // e1 × e2 on the front.
    let mirrored = to_world.is_some_and(|m| m.determinant() < 0.0);
    let flag = if one_sided { gt::AREA_ONE_SIDED } else { 0 };
    let edges = |e1: Vec3, e2: Vec3| {
        if mirrored {
            (e2.to_array(), e1.to_array())
        } else {
            (e1.to_array(), e2.to_array())
        }
    };
    let mut k = 0;
    while k < mesh.indices.len() {
        let [i0, i1, i2] = mesh.indices[k];
        let (a, b, c) = (pos(i0), pos(i1), pos(i2));
        if let Some(&[j0, j2, i3]) = mesh.indices.get(k + 1) {
            let d = pos(i3);
            if j0 == i0 && j2 == i2 && parallelogram(a, b, c, d) {
                let (e1, e2) = edges(b - a, d - a);
                out.push(gt::AreaLight {
                    p0: a.to_array(),
                    kind: gt::AREA_QUAD | flag,
                    e1,
                    e2,
                    radiance,
                    ..Default::default()
                });
                k += 2;
                continue;
            }
        }
        let (e1, e2) = edges(b - a, c - a);
        out.push(gt::AreaLight {
            p0: a.to_array(),
            kind: gt::AREA_TRIANGLE | flag,
            e1,
            e2,
            radiance,
            ..Default::default()
        });
        k += 1;
    }
}

/// Emitted power (up to the common factor π) of one light.
fn power(l: &gt::AreaLight) -> f64 {
    let area = match l.kind & gt::AREA_SHAPE {
        gt::AREA_SPHERE => 4.0 * std::f64::consts::PI * (l.radius as f64).powi(2),
        shape => {
            let c = Vec3::from_array(l.e1)
                .cross(Vec3::from_array(l.e2))
                .length() as f64;
            // A triangle is half its parallelogram; a double-sided light has two faces.
            let faces = if l.kind & gt::AREA_ONE_SIDED != 0 {
                1.0
            } else {
                2.0
            };
            if shape == gt::AREA_TRIANGLE {
                0.5 * c * faces
            } else {
                c * faces
            }
        }
    };
    luminance(l.radiance) as f64 * area
}

/// The scene's area lights with their selection probabilities. Lights with no power
/// (zero area, or an emission of zero luminance) are left out.
pub fn collect(scene: &Scene) -> Vec<gt::AreaLight> {
    let mut out = Vec::new();
    let material = |i: u32| &scene.materials[i as usize];
    let emits = |m: &gt::Material| emits(&scene.material_maps, m);
    for s in scene.spheres.iter().filter(|s| emits(material(s.material))) {
        out.push(gt::AreaLight {
            p0: s.center.to_array(),
            kind: gt::AREA_SPHERE,
            radius: s.radius,
            radiance: material(s.material).emission,
            ..Default::default()
        });
    }
    for mesh in scene.meshes.iter().filter(|m| emits(material(m.material))) {
        let m = material(mesh.material);
        push_mesh(mesh, None, m.emission, m.single_sided != 0, &mut out);
    }
    for inst in scene
        .instanced
        .iter()
        .filter(|i| emits(material(i.mesh.material)))
    {
        for m in &inst.transforms {
            let mat = material(inst.mesh.material);
            push_mesh(
                &inst.mesh,
                Some(*m),
                mat.emission,
                mat.single_sided != 0,
                &mut out,
            );
        }
    }
    let powers: Vec<f64> = out.iter().map(power).collect();
    let mut lights: Vec<gt::AreaLight> = out
        .into_iter()
        .zip(&powers)
        .filter(|(_, &p)| p > 0.0 && p.is_finite())
        .map(|(l, _)| l)
        .collect();
    let total: f64 = powers.iter().filter(|&&p| p > 0.0 && p.is_finite()).sum();
    let mut acc = 0.0f64;
    for l in lights.iter_mut() {
        let p = power(l);
        acc += p;
        l.pmf = (p / total) as f32;
        l.cdf = (acc / total) as f32;
    }
    if let Some(last) = lights.last_mut() {
        last.cdf = 1.0;
    }
    lights
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::builtin;

    #[test]
    fn quads_are_one_light_and_the_choice_follows_power() {
        let mut s = builtin::cornell();
        // The lamp is one quad light.
        let lights = collect(&s);
        assert_eq!(lights.len(), 1);
        assert_eq!(lights[0].kind, gt::AREA_QUAD);
        assert_eq!((lights[0].pmf, lights[0].cdf), (1.0, 1.0));
        // A sphere light of four times the lamp's power gets 4/5 of the samples.
        let lamp = power(&lights[0]);
        let r = (4.0 * lamp
            / (4.0 * std::f64::consts::PI * luminance(s.materials[3].emission) as f64))
            .sqrt();
        s.spheres.push(crate::scene::Sphere {
            center: Vec3::ZERO,
            radius: r as f32,
            material: 3,
        });
        let lights = collect(&s);
        assert_eq!(lights.len(), 2);
        assert_eq!(lights[0].kind, gt::AREA_SPHERE);
        assert!((lights[0].pmf - 0.8).abs() < 1e-6, "{:?}", lights[0]);
        assert!((lights[0].cdf - 0.8).abs() < 1e-6);
        assert_eq!(lights[1].cdf, 1.0);
        // A triangle that does not complete a parallelogram stays a triangle.
        let tri = Mesh {
            uv: Default::default(),
            colors: None,
            tangents: None,
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(-1.0, 2.0, 0.0)],
            normals: None,
            indices: vec![[0, 1, 2], [0, 2, 3]],
            material: 3,
        };
        let mut out = Vec::new();
        push_mesh(&tri, None, [1.0; 3], false, &mut out);
        assert_eq!(
            out.iter().map(|l| l.kind).collect::<Vec<_>>(),
            [gt::AREA_TRIANGLE; 2]
        );
    }
}
