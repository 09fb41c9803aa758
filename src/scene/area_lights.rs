//! Lights with area, collected from the scene's emissive geometry: every sphere and
//! every triangle whose material emits is also a light that shading samples for soft
//! shadows (`shaders/lib/area_lights.glsl`). Two consecutive triangles `[a, b, c]`,
//! `[a, c, d]` of one mesh that form a parallelogram (what [`super::builtin::quad`] and
//! most exporters write for a rectangle) become one quad light, sampled over the whole
//! rectangle. Triangles of instanced meshes are placed in world space, one light per
//! instance.
//!
//! Each light is chosen with probability proportional to its emitted power
//! `π · L_lum · area` (both faces of quads and triangles emit; a sphere's area is 4πr²),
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
/// them) but not sampled as lights (the loader says so).
fn emits(scene: &Scene, m: &gt::Material) -> bool {
    let textured = m.maps.checked_sub(1).is_some_and(|i| {
        scene
            .material_maps
            .get(i as usize)
            .is_some_and(|mm| mm.emissive.texture != 0)
    });
    m.unlit == 0 && !textured && m.emission.iter().any(|&x| x > 0.0)
}

/// Whether `[a, b, c]` followed by `[a, c, d]` is a parallelogram: `c = b + d − a` to
/// within f32 rounding of the coordinates (4 ulps of the largest one).
fn parallelogram(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> bool {
    let scale = a.abs().max(b.abs()).max(c.abs()).max(d.abs()).max_element();
    (b + d - a - c).abs().max_element() <= 4.0 * f32::EPSILON * scale
}

fn push_mesh(
    mesh: &Mesh,
    to_world: Option<Mat4>,
    radiance: [f32; 3],
    out: &mut Vec<gt::AreaLight>,
) {
    let place = |p: Vec3| to_world.map_or(p, |m| m.transform_point3(p));
    let pos = |i: u32| place(mesh.positions[i as usize]);
    let mut k = 0;
    while k < mesh.indices.len() {
        let [i0, i1, i2] = mesh.indices[k];
        let (a, b, c) = (pos(i0), pos(i1), pos(i2));
        if let Some(&[j0, j2, i3]) = mesh.indices.get(k + 1) {
            let d = pos(i3);
            if j0 == i0 && j2 == i2 && parallelogram(a, b, c, d) {
                out.push(gt::AreaLight {
                    p0: a.to_array(),
                    kind: gt::AREA_QUAD,
                    e1: (b - a).to_array(),
                    e2: (d - a).to_array(),
                    radiance,
                    ..Default::default()
                });
                k += 2;
                continue;
            }
        }
        out.push(gt::AreaLight {
            p0: a.to_array(),
            kind: gt::AREA_TRIANGLE,
            e1: (b - a).to_array(),
            e2: (c - a).to_array(),
            radiance,
            ..Default::default()
        });
        k += 1;
    }
}

/// Emitted power (up to the common factor π) of one light.
fn power(l: &gt::AreaLight) -> f64 {
    let area = match l.kind {
        gt::AREA_SPHERE => 4.0 * std::f64::consts::PI * (l.radius as f64).powi(2),
        kind => {
            let c = Vec3::from_array(l.e1)
                .cross(Vec3::from_array(l.e2))
                .length() as f64;
            // Two faces; a triangle is half its parallelogram.
            if kind == gt::AREA_TRIANGLE {
                c
            } else {
                2.0 * c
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
    let emits = |m: &gt::Material| emits(scene, m);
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
        push_mesh(mesh, None, material(mesh.material).emission, &mut out);
    }
    for inst in scene
        .instanced
        .iter()
        .filter(|i| emits(material(i.mesh.material)))
    {
        for m in &inst.transforms {
            push_mesh(
                &inst.mesh,
                Some(*m),
                material(inst.mesh.material).emission,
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
        push_mesh(&tri, None, [1.0; 3], &mut out);
        assert_eq!(
            out.iter().map(|l| l.kind).collect::<Vec<_>>(),
            [gt::AREA_TRIANGLE; 2]
        );
    }
}
