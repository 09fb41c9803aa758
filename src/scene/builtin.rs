//! Built-in scenes, built in code (no files needed): `ashray scenes` lists them.
use glam::{Mat3, Vec3};

use super::{Camera, Light, Mesh, Plane, Scene, SceneError, Sphere};
use crate::gpu_types::{self as gt, Material};

/// (name, one-line description, constructor).
type Entry = (&'static str, &'static str, fn() -> Scene);

pub const BUILTINS: &[Entry] = &[
    (
        "cornell",
        "Cornell-style box lit by its lamp (an area light): mirror, glass, coated icosahedron (default)",
        cornell,
    ),
    (
        "spheres",
        "spheres of every material on an infinite plane, sun + point light, sky background",
        spheres,
    ),
    (
        "icosphere",
        "one smooth-shaded triangle-mesh icosphere under a point light (diffuse only)",
        icosphere_scene,
    ),
    (
        "instances",
        "10,000 instances of one icosphere mesh (a two-level BVH), some mirrored",
        instances_scene,
    ),
    (
        "ladder",
        "the classic reflectance models side by side: a row per model, roughness across",
        ladder,
    ),
    (
        "glass",
        "glass spheres of IOR 1.33, 1.5 and 2.42 on a checkerboard under a quad light",
        glass_scene,
    ),
];

pub const DEFAULT: &str = "cornell";

/// Looks a built-in scene up by name.
pub fn by_name(name: &str) -> Result<Scene, SceneError> {
    BUILTINS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, _, f)| f())
        .ok_or_else(|| SceneError::UnknownBuiltin {
            name: name.to_string(),
            available: BUILTINS.iter().map(|e| e.0).collect::<Vec<_>>().join(", "),
        })
}

pub fn diffuse(rgb: [f32; 3]) -> Material {
    Material {
        base_color: rgb,
        kind: gt::MAT_DIFFUSE,
        ior: 1.5,
        ..Default::default()
    }
}

pub fn shiny(rgb: [f32; 3], ks: f32, exponent: f32) -> Material {
    Material {
        specular: [ks; 3],
        shininess: exponent,
        ..diffuse(rgb)
    }
}

pub fn metal(rgb: [f32; 3], reflectance: f32) -> Material {
    Material {
        base_color: rgb,
        kind: gt::MAT_METAL,
        reflectance,
        specular: rgb,
        shininess: 200.0,
        ior: 1.5,
        ..Default::default()
    }
}

pub fn coat(rgb: [f32; 3], ior: f32) -> Material {
    Material {
        kind: gt::MAT_COAT,
        ior,
        ..shiny(rgb, 0.3, 80.0)
    }
}

pub fn glass(tint: [f32; 3], ior: f32) -> Material {
    Material {
        base_color: tint,
        kind: gt::MAT_GLASS,
        ior,
        specular: [0.5; 3],
        shininess: 400.0,
        ..Default::default()
    }
}

pub fn emissive(radiance: [f32; 3]) -> Material {
    Material {
        emission: radiance,
        ..diffuse([0.0; 3])
    }
}

/// A material of one of the reflectance ladder's models for direct light, with no mirror ray:
/// diffuse `kd` under the lobe `model` of colour/F₀ `ks`, width `roughness` (Beckmann
/// `m`, GGX `α`) or exponent `shininess`, weighted by the Fresnel mode `fresnel`.
pub fn model(kd: [f32; 3], ks: [f32; 3], model: u32, fresnel: u32, width: f32) -> Material {
    let microfacet = matches!(model, gt::MODEL_COOK_TORRANCE | gt::MODEL_GGX);
    Material {
        specular: ks,
        model,
        fresnel,
        shininess: if microfacet { 0.0 } else { width },
        roughness: if microfacet {
            width.max(gt::MIN_ROUGHNESS)
        } else {
            0.0
        },
        ..diffuse(kd)
    }
}

/// A rough conductor: GGX lobe of width `alpha` weighted by the exact conductor Fresnel
/// of `(n, k)` per channel (see [`crate::brdf::conductors`]); no diffuse term.
pub fn conductor(nk: ([f64; 3], [f64; 3]), alpha: f32) -> Material {
    Material {
        conductor_n: nk.0.map(|x| x as f32),
        conductor_k: nk.1.map(|x| x as f32),
        ..model(
            [0.0; 3],
            [1.0; 3],
            gt::MODEL_GGX,
            gt::FRESNEL_CONDUCTOR,
            alpha,
        )
    }
}

/// A quad `a, b, c, d` (counter-clockwise seen from the front) as two triangles.
pub fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3, material: u32) -> Mesh {
    Mesh {
        uv: Default::default(),
        colors: None,
        tangents: None,
        positions: vec![a, b, c, d],
        normals: None,
        indices: vec![[0, 1, 2], [0, 2, 3]],
        material,
    }
}

/// An icosahedron subdivided `levels` times and projected onto the unit sphere.
/// `smooth` gives per-vertex normals; otherwise the facets are flat-shaded.
pub fn icosphere(levels: u32, smooth: bool, material: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let mut indices: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut midpoint = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(indices.len() * 4);
        for [a, b, c] in indices {
            let ab = mid(a, b, &mut positions);
            let bc = mid(b, c, &mut positions);
            let ca = mid(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        indices = next;
    }
    Mesh {
        uv: Default::default(),
        colors: None,
        tangents: None,
        normals: smooth.then(|| positions.clone()),
        positions,
        indices,
        material,
    }
}

impl Mesh {
    /// Applies `p ↦ m·p + offset` (see [`Mesh::transformed_by`]: normals by `m⁻ᵀ`,
    /// winding kept counter-clockwise under a mirroring `m`).
    pub fn transformed(self, m: Mat3, offset: Vec3) -> Mesh {
        let mut mat = glam::Mat4::from_mat3(m);
        mat.w_axis = offset.extend(1.0);
        self.transformed_by(mat)
    }
}

/// The default scene: a closed box (red left wall, green right wall) lit by a small
/// square lamp under the ceiling (a quad area light: soft shadows), a mirror sphere, a
/// glass sphere and a flat-shaded coated icosahedron.
pub fn cornell() -> Scene {
    let materials = vec![
        diffuse([0.73, 0.73, 0.73]),    // 0 white
        diffuse([0.65, 0.05, 0.05]),    // 1 red
        diffuse([0.12, 0.45, 0.15]),    // 2 green
        emissive([12.0, 10.8, 9.0]),    // 3 lamp
        metal([0.95, 0.95, 0.95], 0.9), // 4 mirror
        glass([1.0, 1.0, 1.0], 1.5),    // 5 glass
        coat([0.15, 0.25, 0.75], 1.5),  // 6 coated blue
    ];
    let v = Vec3::new;
    let mut meshes = vec![
        quad(
            v(-1., -1., 1.),
            v(1., -1., 1.),
            v(1., -1., -1.),
            v(-1., -1., -1.),
            0,
        ), // floor
        quad(
            v(-1., 1., -1.),
            v(1., 1., -1.),
            v(1., 1., 1.),
            v(-1., 1., 1.),
            0,
        ), // ceiling
        quad(
            v(-1., -1., -1.),
            v(1., -1., -1.),
            v(1., 1., -1.),
            v(-1., 1., -1.),
            0,
        ), // back
        quad(
            v(-1., -1., 1.),
            v(-1., -1., -1.),
            v(-1., 1., -1.),
            v(-1., 1., 1.),
            1,
        ), // left
        quad(
            v(1., -1., -1.),
            v(1., -1., 1.),
            v(1., 1., 1.),
            v(1., 1., -1.),
            2,
        ), // right
        // Lamp, facing down, a hair below the ceiling.
        quad(
            v(-0.25, 0.999, -0.25),
            v(0.25, 0.999, -0.25),
            v(0.25, 0.999, 0.25),
            v(-0.25, 0.999, 0.25),
            3,
        ),
    ];
    let rot = Mat3::from_rotation_y(0.6) * Mat3::from_rotation_x(0.4);
    meshes.push(icosphere(1, false, 6).transformed(rot * 0.28, v(0.2, -0.72, -0.6)));
    Scene {
        name: "cornell".into(),
        camera: Camera {
            eye: v(0.0, 0.0, 3.9),
            center: v(0.0, 0.0, 0.0),
            up: Vec3::Y,
            fovy_deg: 38.0,
            ortho_half_height: None,
        },
        materials,
        meshes,
        spheres: vec![
            Sphere {
                center: v(-0.45, -0.62, -0.2),
                radius: 0.38,
                material: 4,
            },
            Sphere {
                center: v(0.5, -0.65, 0.35),
                radius: 0.35,
                material: 5,
            },
        ],
        ..Default::default()
    }
}

/// Spheres of each material on an infinite ground plane.
pub fn spheres() -> Scene {
    let materials = vec![
        diffuse([0.5, 0.5, 0.5]),           // 0 ground
        shiny([0.8, 0.15, 0.1], 0.5, 60.0), // 1 red plastic
        metal([1.0, 0.78, 0.34], 0.95),     // 2 gold-ish metal
        coat([0.1, 0.3, 0.8], 1.5),         // 3 coated blue
        glass([0.95, 1.0, 0.97], 1.5),      // 4 glass
        diffuse([0.2, 0.7, 0.3]),           // 5 green matte
    ];
    let v = Vec3::new;
    Scene {
        name: "spheres".into(),
        camera: Camera {
            eye: v(0.0, 1.6, 6.0),
            center: v(0.0, 0.6, 0.0),
            up: Vec3::Y,
            fovy_deg: 40.0,
            ortho_half_height: None,
        },
        materials,
        spheres: vec![
            Sphere {
                center: v(-2.2, 0.7, 0.0),
                radius: 0.7,
                material: 1,
            },
            Sphere {
                center: v(-0.75, 0.7, -0.6),
                radius: 0.7,
                material: 2,
            },
            Sphere {
                center: v(0.75, 0.7, 0.0),
                radius: 0.7,
                material: 3,
            },
            Sphere {
                center: v(2.2, 0.7, -0.4),
                radius: 0.7,
                material: 4,
            },
            Sphere {
                center: v(0.0, 0.3, 1.6),
                radius: 0.3,
                material: 5,
            },
        ],
        planes: vec![Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
            material: 0,
        }],
        lights: vec![
            Light::Directional {
                direction: v(-0.4, -1.0, -0.5),
                color: v(1.0, 0.95, 0.85),
                intensity: 2.0,
            },
            Light::Point {
                position: v(3.0, 3.0, 4.0),
                color: v(0.6, 0.7, 1.0),
                intensity: 12.0,
                range: None,
            },
        ],
        background: v(0.45, 0.6, 0.85),
        ..Default::default()
    }
}

/// A smooth icosphere (1280 triangles, per-vertex normals) lit by one point light.
pub fn icosphere_scene() -> Scene {
    let v = Vec3::new;
    Scene {
        name: "icosphere".into(),
        camera: Camera {
            eye: v(0.0, 0.5, 3.2),
            center: Vec3::ZERO,
            up: Vec3::Y,
            fovy_deg: 45.0,
            ortho_half_height: None,
        },
        materials: vec![diffuse([0.8, 0.55, 0.3])],
        meshes: vec![icosphere(3, true, 0)],
        lights: vec![Light::Point {
            position: v(2.0, 3.0, 3.0),
            color: Vec3::ONE,
            intensity: 20.0,
            range: None,
        }],
        background: v(0.05, 0.05, 0.08),
        ..Default::default()
    }
}

/// `n` random triangles filling the cube [−1, 1]³ (sized so the cloud stays equally
/// dense for every `n`), diffuse, under one point light: the triangle-count scaling
/// scene of `ashray bench`. Deterministic for a given `n`.
pub fn triangle_soup(n: u32) -> Scene {
    let r = |i: u32, d: u32| crate::rng::random(0x50c0, i, 0, d);
    let size = 2.0 * 2.0 / (n.max(1) as f32).cbrt();
    let mut positions = Vec::with_capacity(3 * n as usize);
    for i in 0..n {
        let c = Vec3::new(r(i, 0), r(i, 1), r(i, 2)) * 2.0 - 1.0;
        for k in 0..3 {
            positions.push(c + (Vec3::new(r(i, 3 + k), r(i, 6 + k), r(i, 9 + k)) - 0.5) * size);
        }
    }
    let v = Vec3::new;
    Scene {
        textures: Default::default(),
        samplers: vec![],
        material_maps: vec![],
        aspect_ratio: None,
        name: format!("soup-{n}"),
        camera: Camera {
            eye: v(0.0, 0.5, 4.0),
            center: Vec3::ZERO,
            up: Vec3::Y,
            fovy_deg: 40.0,
            ortho_half_height: None,
        },
        materials: vec![diffuse([0.7, 0.7, 0.7])],
        meshes: vec![Mesh {
            uv: Default::default(),
            colors: None,
            tangents: None,
            positions,
            normals: None,
            indices: (0..n).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect(),
            material: 0,
        }],
        spheres: vec![],
        material_ids: Vec::new(),
        instanced: Vec::new(),
        planes: vec![],
        lights: vec![Light::Point {
            position: v(2.0, 3.0, 4.0),
            color: Vec3::ONE,
            intensity: 25.0,
            range: None,
        }],
        background: v(0.1, 0.1, 0.12),
    }
}

/// A 100 × 100 grid of instances of one smooth icosphere (320 triangles stored once):
/// random rotation and size, every third one mirrored (negative determinant), in three
/// materials (three instanced meshes sharing the geometry), on a ground plane.
pub fn instances_scene() -> Scene {
    use super::InstancedMesh;
    let r = |i: u32, d: u32| crate::rng::random(0x1257, i, 0, d);
    let mesh = icosphere(2, true, 0);
    let mut groups: Vec<InstancedMesh> = (0..3u32)
        .map(|m| InstancedMesh {
            mesh: Mesh {
                material: m + 1,
                ..mesh.clone()
            },
            transforms: Vec::new(),
        })
        .collect();
    for i in 0..10_000u32 {
        let (gx, gz) = ((i % 100) as f32, (i / 100) as f32);
        let scale = 0.2 + 0.2 * r(i, 0);
        let pos = Vec3::new(gx - 49.5, scale, gz - 49.5) * Vec3::new(1.0, 1.0, 1.0);
        let rot = glam::Quat::from_euler(
            glam::EulerRot::YXZ,
            r(i, 1) * std::f32::consts::TAU,
            r(i, 2) * 0.5,
            0.0,
        );
        let mirror = if i % 3 == 0 {
            Vec3::new(-1.0, 1.0, 1.0)
        } else {
            Vec3::ONE
        };
        let m = glam::Mat4::from_scale_rotation_translation(
            mirror * Vec3::new(scale, scale * 0.8, scale),
            rot,
            pos,
        );
        groups[(i % 3) as usize].transforms.push(m);
    }
    let v = Vec3::new;
    Scene {
        name: "instances".into(),
        camera: Camera {
            eye: v(0.0, 14.0, 60.0),
            center: v(0.0, 0.0, 10.0),
            up: Vec3::Y,
            fovy_deg: 40.0,
            ortho_half_height: None,
        },
        materials: vec![
            diffuse([0.45, 0.45, 0.45]),
            diffuse([0.8, 0.3, 0.2]),
            shiny([0.2, 0.5, 0.8], 0.4, 40.0),
            coat([0.9, 0.8, 0.3], 1.5),
        ],
        instanced: groups,
        planes: vec![Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
            material: 0,
        }],
        lights: vec![
            Light::Directional {
                direction: v(-0.5, -1.0, -0.3),
                color: v(1.0, 0.95, 0.9),
                intensity: 2.5,
            },
            Light::Point {
                position: v(0.0, 6.0, 40.0),
                color: v(0.7, 0.8, 1.0),
                intensity: 60.0,
                range: None,
            },
        ],
        background: v(0.5, 0.65, 0.9),
        ..Default::default()
    }
}

/// The reflectance ladder (docs/shading.md): one sphere per cell, a row per model (top to
/// bottom: Lambert, Phong, Blinn-Phong, Cook–Torrance with exact dielectric Fresnel,
/// GGX with Schlick F₀ = 0.04, GGX gold with conductor Fresnel), the lobe narrowing
/// from left to right. Lit by a sphere light (its reflection shows in the lobes) and
/// a point light (the highlight every model has).
pub fn ladder() -> Scene {
    let red = [0.6, 0.12, 0.08];
    let widths_exp = [8.0, 32.0, 128.0, 512.0];
    let widths_micro = [0.5, 0.25, 0.12, 0.04];
    let mut materials = vec![diffuse([0.5, 0.5, 0.5]), emissive([40.0, 38.0, 34.0])];
    let mut spheres = Vec::new();
    let rows: [&dyn Fn(usize) -> Material; 6] = [
        &|_| diffuse(red),
        &|c| {
            model(
                red,
                [0.4; 3],
                gt::MODEL_PHONG,
                gt::FRESNEL_NONE,
                widths_exp[c],
            )
        },
        &|c| {
            model(
                red,
                [0.4; 3],
                gt::MODEL_BLINN_PHONG,
                gt::FRESNEL_NONE,
                4.0 * widths_exp[c],
            )
        },
        &|c| Material {
            ior: 1.5,
            ..model(
                red,
                [1.0; 3],
                gt::MODEL_COOK_TORRANCE,
                gt::FRESNEL_DIELECTRIC,
                widths_micro[c],
            )
        },
        &|c| {
            model(
                red,
                [0.04; 3],
                gt::MODEL_GGX,
                gt::FRESNEL_SCHLICK,
                widths_micro[c],
            )
        },
        &|c| conductor(crate::brdf::conductors::GOLD, widths_micro[c]),
    ];
    for (r, make) in rows.iter().enumerate() {
        for c in 0..4 {
            spheres.push(Sphere {
                center: Vec3::new(c as f32 - 1.5, 2.5 - r as f32, 0.0),
                radius: 0.42,
                material: materials.len() as u32,
            });
            materials.push(make(c));
        }
    }
    // The sphere light, up and to the left in front.
    spheres.push(Sphere {
        center: Vec3::new(-3.0, 3.5, 4.0),
        radius: 0.6,
        material: 1,
    });
    let v = Vec3::new;
    Scene {
        name: "ladder".into(),
        camera: Camera {
            eye: v(0.0, 0.0, 9.0),
            center: v(0.0, 0.0, 0.0),
            up: Vec3::Y,
            fovy_deg: 42.0,
            ortho_half_height: None,
        },
        materials,
        spheres,
        planes: vec![Plane {
            point: v(0.0, 0.0, -0.6),
            normal: Vec3::Z,
            material: 0,
        }],
        lights: vec![Light::Point {
            position: v(3.0, 2.0, 6.0),
            color: Vec3::ONE,
            intensity: 30.0,
            range: None,
        }],
        ..Default::default()
    }
}

/// Glass over a checkerboard under a quad light: soft shadows and refraction, the
/// convergence scene for glass (`ashray converge --scene glass`).
pub fn glass_scene() -> Scene {
    let materials = vec![
        diffuse([0.8, 0.8, 0.8]),
        diffuse([0.15, 0.2, 0.35]),
        emissive([14.0, 13.0, 12.0]),
        glass([1.0, 1.0, 1.0], 1.33),
        glass([1.0, 1.0, 1.0], 1.5),
        glass([1.0, 1.0, 1.0], 2.42),
    ];
    let v = Vec3::new;
    let mut meshes = Vec::new();
    let n = 8;
    for i in 0..n {
        for j in 0..n {
            let (x, z) = (-4.0 + i as f32, -4.0 + j as f32);
            meshes.push(quad(
                v(x, 0.0, z + 1.0),
                v(x + 1.0, 0.0, z + 1.0),
                v(x + 1.0, 0.0, z),
                v(x, 0.0, z),
                ((i + j) % 2) as u32,
            ));
        }
    }
    // The light faces down from 3 units up.
    meshes.push(quad(
        v(-0.75, 3.0, -0.75),
        v(0.75, 3.0, -0.75),
        v(0.75, 3.0, 0.75),
        v(-0.75, 3.0, 0.75),
        2,
    ));
    let sphere = |x: f32, material| Sphere {
        center: v(x, 0.6, 0.0),
        radius: 0.6,
        material,
    };
    Scene {
        name: "glass".into(),
        camera: Camera {
            eye: v(0.0, 2.2, 5.5),
            center: v(0.0, 0.4, 0.0),
            up: Vec3::Y,
            fovy_deg: 40.0,
            ortho_half_height: None,
        },
        materials,
        meshes,
        spheres: vec![sphere(-1.5, 3), sphere(0.0, 4), sphere(1.5, 5)],
        background: v(0.05, 0.05, 0.07),
        ..Default::default()
    }
}

/// Analytic test scene (tests/analytic.rs, `ashray stability`): a clear glass slab
/// between z = ±0.1 (two planes facing out) in front of an emissive plane of radiance 1
/// at z = −1, seen head-on by an orthographic camera. At normal incidence it transmits
/// `(1 − F)²·Σ F²ᵏ`, one term per internal round trip (two more bounces each).
pub fn glass_slab(ior: f32) -> Scene {
    let plane = |z: f32, normal: Vec3, material| Plane {
        point: Vec3::new(0.0, 0.0, z),
        normal,
        material,
    };
    Scene {
        textures: Default::default(),
        samplers: vec![],
        material_maps: vec![],
        aspect_ratio: None,
        name: format!("glass-slab-{ior}"),
        camera: Camera {
            eye: Vec3::new(0.0, 0.0, 2.0),
            center: Vec3::ZERO,
            up: Vec3::Y,
            fovy_deg: 45.0,
            ortho_half_height: Some(1.0),
        },
        materials: vec![
            Material {
                specular: [0.0; 3],
                ..glass([1.0; 3], ior)
            },
            emissive([1.0; 3]),
        ],
        meshes: vec![],
        material_ids: Vec::new(),
        instanced: Vec::new(),
        spheres: vec![],
        planes: vec![
            plane(0.1, Vec3::Z, 0),
            plane(-0.1, -Vec3::Z, 0),
            plane(-1.0, Vec3::Z, 1),
        ],
        lights: vec![],
        background: Vec3::ZERO,
    }
}

/// Analytic test scene: two facing emissive mirrors of reflectance `rho` at z = ±1 and
/// an orthographic camera between them looking at one. Each hit adds `Le·ρᵏ` (k its
/// depth), so the image is `Σ_{k≤d} ρᵏ` at max depth d — a stiff case for ρ near 1.
pub fn mirror_corridor(rho: f32) -> Scene {
    let plane = |z: f32, normal: Vec3| Plane {
        point: Vec3::new(0.0, 0.0, z),
        normal,
        material: 0,
    };
    Scene {
        textures: Default::default(),
        samplers: vec![],
        material_maps: vec![],
        aspect_ratio: None,
        name: format!("mirror-corridor-{rho}"),
        camera: Camera {
            eye: Vec3::ZERO,
            center: -Vec3::Z,
            up: Vec3::Y,
            fovy_deg: 45.0,
            ortho_half_height: Some(1.0),
        },
        materials: vec![Material {
            base_color: [1.0; 3],
            kind: gt::MAT_METAL,
            reflectance: rho,
            emission: [1.0; 3],
            ior: 1.5,
            ..Default::default()
        }],
        meshes: vec![],
        material_ids: Vec::new(),
        instanced: Vec::new(),
        spheres: vec![],
        planes: vec![plane(-1.0, Vec3::Z), plane(1.0, -Vec3::Z)],
        lights: vec![],
        background: Vec3::ZERO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_validates_and_unknown_names_are_errors() {
        for (name, _, f) in BUILTINS {
            let s = f();
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&s.name, name);
        }
        let e = by_name("nope").unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("cornell"), "{e}");
    }

    #[test]
    fn cornell_has_what_the_issue_asks_for() {
        let s = cornell();
        let kinds: Vec<u32> = s
            .spheres
            .iter()
            .map(|sp| s.materials[sp.material as usize].kind)
            .collect();
        assert!(kinds.contains(&gt::MAT_METAL) && kinds.contains(&gt::MAT_GLASS));
        assert!(s.triangle_count() > 12, "walls plus a mesh object");
    }

    #[test]
    fn icosphere_is_closed_and_on_the_unit_sphere() {
        let m = icosphere(2, true, 0);
        assert_eq!(m.indices.len(), 20 * 16);
        // Euler characteristic of a closed genus-0 mesh: V − E + F = 2.
        let (v, f) = (m.positions.len() as i64, m.indices.len() as i64);
        assert_eq!(v - f * 3 / 2 + f, 2);
        assert!(m.positions.iter().all(|p| (p.length() - 1.0).abs() < 1e-6));
    }
}
