//! Scene → the flat buffers both renderers read.
//!
//! Triangles and spheres go into one BVH; the primitive array is permuted into leaf
//! order so a leaf's primitives are contiguous. Planes have no bounds and stay in a
//! small list tested outside the BVH.
use glam::Vec3;

use super::features::SceneFeatures;
use super::{Light, Scene, SceneError};
use crate::bvh::{self, Aabb, BuildOptions, BvhStats};
use crate::gpu_types as gt;

/// Everything a renderer needs, in exactly the layout the shader reads.
#[derive(Clone, Debug)]
pub struct FlatScene {
    pub name: String,
    pub camera: super::Camera,
    pub nodes: Vec<gt::BvhNode>,
    pub prims: Vec<gt::Prim>,
    pub normals: Vec<gt::PrimNormals>,
    pub planes: Vec<gt::Plane>,
    pub materials: Vec<gt::Material>,
    /// Point and spot lights first, then directional ones (each group has its own
    /// shader loop); `num_point_lights` counts the first group.
    pub lights: Vec<gt::Light>,
    pub num_point_lights: u32,
    pub background: [f32; 3],
    pub bvh_stats: BvhStats,
    /// What the scene uses; see [`SceneFeatures`].
    pub features: SceneFeatures,
}

impl FlatScene {
    pub fn from_scene(scene: &Scene) -> Result<FlatScene, SceneError> {
        scene.validate()?;
        let features = SceneFeatures::detect(scene);
        let mut prims = Vec::with_capacity(scene.triangle_count() + scene.spheres.len());
        let mut normals = Vec::with_capacity(prims.capacity());
        let mut bounds = Vec::with_capacity(prims.capacity());
        for mesh in &scene.meshes {
            for tri in &mesh.indices {
                let [a, b, c] = tri.map(|i| mesh.positions[i as usize]);
                prims.push(gt::Prim {
                    p0: a.to_array(),
                    p1: b.to_array(),
                    p2: c.to_array(),
                    material: mesh.material,
                    kind: gt::PRIM_TRIANGLE,
                    _pad: 0,
                });
                let n = match &mesh.normals {
                    Some(n) => tri.map(|i| n[i as usize].normalize_or_zero().to_array()),
                    None => [[0.0; 3]; 3],
                };
                normals.push(gt::PrimNormals {
                    n0: n[0],
                    n1: n[1],
                    n2: n[2],
                    ..Default::default()
                });
                bounds.push(Aabb::from_points(&[a, b, c]));
            }
        }
        for s in &scene.spheres {
            prims.push(gt::Prim {
                p0: s.center.to_array(),
                p1: [s.radius, 0.0, 0.0],
                material: s.material,
                kind: gt::PRIM_SPHERE,
                ..Default::default()
            });
            normals.push(gt::PrimNormals::default());
            bounds.push(Aabb {
                min: s.center - Vec3::splat(s.radius),
                max: s.center + Vec3::splat(s.radius),
            });
        }
        if prims.len() > (u32::MAX / 2) as usize {
            return Err(SceneError::InvalidGeometry(format!(
                "{} primitives is more than this renderer indexes",
                prims.len()
            )));
        }
        let bvh = bvh::build(&bounds, BuildOptions::default());
        let prims = bvh.order.iter().map(|&i| prims[i as usize]).collect();
        // Without vertex normals anywhere the buffer would be all zeros: leave it out.
        let normals = if features.vertex_normals {
            bvh.order.iter().map(|&i| normals[i as usize]).collect()
        } else {
            Vec::new()
        };

        let planes = scene
            .planes
            .iter()
            .map(|p| {
                let n = p.normal.normalize();
                gt::Plane {
                    normal: n.to_array(),
                    offset: n.dot(p.point),
                    material: p.material,
                    _pad: [0; 3],
                }
            })
            .collect();
        let mut lights: Vec<gt::Light> = scene
            .lights
            .iter()
            .map(|l| match *l {
                Light::Point {
                    position,
                    color,
                    intensity,
                    range,
                } => gt::Light {
                    position: position.to_array(),
                    kind: gt::LIGHT_POINT,
                    intensity: (color * intensity).to_array(),
                    range: range.unwrap_or(0.0),
                    ..Default::default()
                },
                Light::Spot {
                    position,
                    direction,
                    color,
                    intensity,
                    range,
                    inner_cone,
                    outer_cone,
                } => {
                    // KHR_lights_punctual's recommended falloff, precomputed per light.
                    let scale = 1.0 / (inner_cone.cos() - outer_cone.cos()).max(0.001);
                    gt::Light {
                        position: position.to_array(),
                        kind: gt::LIGHT_SPOT,
                        intensity: (color * intensity).to_array(),
                        range: range.unwrap_or(0.0),
                        direction: direction.normalize().to_array(),
                        angle_scale: scale,
                        angle_offset: -outer_cone.cos() * scale,
                        _pad: [0.0; 3],
                    }
                }
                Light::Directional {
                    direction,
                    color,
                    intensity,
                } => gt::Light {
                    // Stored as the direction *towards* the light: what shading needs.
                    position: (-direction.normalize()).to_array(),
                    kind: gt::LIGHT_DIRECTIONAL,
                    intensity: (color * intensity).to_array(),
                    ..Default::default()
                },
            })
            .collect();
        // Stable: positional lights (point and spot) keep their order, then directional
        // lights keep theirs; the shader loops over the two groups separately.
        lights.sort_by_key(|l| l.kind == gt::LIGHT_DIRECTIONAL);
        let num_point_lights = lights
            .iter()
            .filter(|l| l.kind != gt::LIGHT_DIRECTIONAL)
            .count() as u32;
        Ok(FlatScene {
            name: scene.name.clone(),
            camera: scene.camera,
            nodes: bvh.nodes,
            prims,
            normals,
            planes,
            materials: scene.materials.clone(),
            lights,
            num_point_lights,
            background: scene.background.to_array(),
            bvh_stats: bvh.stats,
            features,
        })
    }
}
