//! The scene feature set: what a scene actually uses, so the renderer can leave the rest
//! out (specialised shader code, unallocated buffers). Computed on load.
use serde::Serialize;

use super::{Light, Scene};
use crate::gpu_types as gt;

/// Defines [`SceneFeatures`] from the rows of `scene_features!`
/// (src/interface_table.rs): its fields with the table's docs, [`SceneFeatures::all`]
/// and [`SceneFeatures::describe`], so that a feature is added in one list.
macro_rules! define_scene_features {
    ($($(#[doc = $doc:literal])* $field:ident : $ty:ident = $all:literal, $name:literal;)*) => {
        /// Each flag is true iff the scene uses the feature, each count how many it has
        /// (materials count only when a primitive refers to them).
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
        pub struct SceneFeatures {
            $($(#[doc = $doc])* pub $field: $ty,)*
        }

        impl SceneFeatures {
            /// Every feature on: the "full" pipeline, correct for any scene.
            pub fn all() -> SceneFeatures {
                SceneFeatures { $($field: $all,)* }
            }

            /// Human-readable names of the features present and of those left out, in
            /// the table's order (a count after its name).
            pub fn describe(&self) -> (Vec<String>, Vec<String>) {
                let mut present = Vec::new();
                let mut absent = Vec::new();
                $(
                    let (on, text) = Described::described(self.$field, $name);
                    if on { present.push(text) } else { absent.push(text) }
                )*
                (present, absent)
            }
        }
    };
}
crate::interface::scene_features!(define_scene_features);

/// A feature's value in words: whether the scene has it, and its name (with the count,
/// for a count).
trait Described {
    fn described(self, name: &str) -> (bool, String);
}

impl Described for bool {
    fn described(self, name: &str) -> (bool, String) {
        (self, name.to_string())
    }
}

impl Described for u32 {
    fn described(self, name: &str) -> (bool, String) {
        (self > 0, format!("{name} ({self})"))
    }
}

impl SceneFeatures {
    pub fn detect(scene: &Scene) -> SceneFeatures {
        Self::detect_with(scene, &super::area_lights::collect(scene))
    }

    /// [`detect`](Self::detect) for a scene whose area lights are already collected
    /// (flattening needs them anyway: collecting them once serves both).
    pub fn detect_with(
        scene: &Scene,
        area_lights: &[crate::gpu_types::AreaLight],
    ) -> SceneFeatures {
        let mut f = SceneFeatures::default();
        let mut used = vec![false; scene.materials.len()];
        for inst in scene
            .instanced
            .iter()
            .filter(|i| !i.mesh.indices.is_empty() && !i.transforms.is_empty())
        {
            f.instances = true;
            f.triangles = true;
            f.vertex_normals |= inst.mesh.normals.is_some();
            f.vertex_colors |= inst.mesh.colors.is_some();
            used[inst.mesh.material as usize] = true;
        }
        for mesh in scene.meshes.iter().filter(|m| !m.indices.is_empty()) {
            f.triangles = true;
            f.vertex_normals |= mesh.normals.is_some();
            f.vertex_colors |= mesh.colors.is_some();
            used[mesh.material as usize] = true;
        }
        for s in &scene.spheres {
            f.spheres = true;
            used[s.material as usize] = true;
        }
        for p in &scene.planes {
            f.planes = true;
            used[p.material as usize] = true;
        }
        for (m, _) in scene.materials.iter().zip(&used).filter(|(_, &u)| u) {
            let nonzero = |c: &[f32; 3]| c.iter().any(|&x| x > 0.0);
            match m.kind {
                gt::MAT_DIFFUSE => f.lambert |= nonzero(&m.base_color),
                gt::MAT_METAL if m.fresnel != gt::FRESNEL_NONE => {
                    // The Fresnel-weighted mirror keeps a diffuse part (glTF's smooth
                    // metallic-roughness).
                    f.metal |= m.reflectance > 0.0;
                    f.lambert |= nonzero(&m.base_color);
                }
                gt::MAT_METAL => f.metal |= m.reflectance > 0.0 && nonzero(&m.base_color),
                gt::MAT_COAT => {
                    f.lambert |= nonzero(&m.base_color);
                    f.coat = true;
                }
                gt::MAT_GLASS => {
                    f.glass = true;
                    f.volume |= m.attenuation.iter().any(|&s| s > 0.0);
                }
                _ => {}
            }
            let lobe = nonzero(&m.specular) || m.fresnel != gt::FRESNEL_NONE;
            match m.model {
                gt::MODEL_PHONG => f.phong |= lobe,
                gt::MODEL_COOK_TORRANCE => f.cook_torrance |= lobe,
                gt::MODEL_GGX => f.ggx |= lobe,
                _ => f.blinn_phong |= lobe,
            }
            match m.fresnel {
                gt::FRESNEL_SCHLICK => f.fresnel_schlick = true,
                gt::FRESNEL_DIELECTRIC => f.fresnel_dielectric = true,
                gt::FRESNEL_CONDUCTOR => f.fresnel_conductor = true,
                _ => {}
            }
            f.emission |= nonzero(&m.emission);
            f.back_face_culling |= m.single_sided != 0;
            if let Some(mm) = m
                .maps
                .checked_sub(1)
                .map(|i| &scene.material_maps[i as usize])
            {
                f.material_maps = true;
                // The per-hit evaluation can change what the material's own fields say:
                // a texture can make a rough surface smooth (a mirror ray) and a metal
                // partly diffuse; an unlit surface shows its base colour.
                let base = [0, 1, 2].map(|i| mm.base_color_factor[i]);
                match mm.mapping {
                    gt::MAPS_UNLIT => f.emission |= nonzero(&base),
                    gt::MAPS_GLASS => {}
                    _ => {
                        let mr = mm.metallic_roughness.texture;
                        let metallic_lowered = mr != 0 || mm.metallic_factor < 1.0;
                        f.lambert |= nonzero(&base) && metallic_lowered;
                        let min_roughness = match mr {
                            0 => mm.roughness_factor,
                            t => {
                                mm.roughness_factor * scene.textures[t as usize - 1].min_channel(1)
                            }
                        };
                        if min_roughness < crate::interface::SMOOTH_ROUGHNESS {
                            f.metal = true;
                            f.fresnel_schlick = true;
                        }
                    }
                }
                f.normal_maps |= mm.normal.texture != 0;
                f.alpha_mask |= mm.alpha_cutoff > 0.0;
            }
        }
        // Every texture the scene holds is referenced by some record (the loader adds
        // them on use); a scene without records uses none.
        if f.material_maps {
            f.textures = scene.textures.len() as u32;
            f.samplers = scene.samplers.len() as u32;
        }
        // Emissive planes are visible but, unbounded, not sampled as lights.
        f.area_lights = !area_lights.is_empty();
        f.orthographic = scene.camera.ortho_half_height.is_some();
        for l in &scene.lights {
            match l {
                Light::Point { range, .. } => {
                    f.point_lights += 1;
                    f.light_range |= range.is_some();
                }
                Light::Spot { range, .. } => {
                    f.spot_lights += 1;
                    f.light_range |= range.is_some();
                }
                Light::Directional { .. } => f.directional_lights += 1,
            }
        }
        f
    }

    /// Some material spawns reflection or refraction rays.
    pub fn secondary_rays(&self) -> bool {
        self.metal || self.coat || self.glass
    }

    /// The deepest reflection/refraction chain the materials allow under `max_depth`:
    /// 0 without mirrors or glass (a chain of mirrors can be arbitrarily long).
    pub fn chain_depth(&self, max_depth: u32) -> u32 {
        if self.secondary_rays() {
            max_depth
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::builtin;

    #[test]
    fn builtin_scenes_are_detected_exactly() {
        let cornell = SceneFeatures {
            triangles: true,
            spheres: true,
            planes: false,
            instances: false,
            vertex_normals: false,
            lambert: true,
            blinn_phong: true, // metal, coat and glass carry a highlight
            emission: true,    // the lamp
            metal: true,
            coat: true,
            glass: true,
            volume: false,
            area_lights: true, // the lamp
            point_lights: 0,
            spot_lights: 0,
            directional_lights: 0,
            light_range: false,
            orthographic: false,
            ..Default::default()
        };
        assert_eq!(SceneFeatures::detect(&builtin::cornell()), cornell);
        let spheres = SceneFeatures {
            triangles: false,
            spheres: true,
            planes: true,
            instances: false,
            vertex_normals: false,
            lambert: true,
            blinn_phong: true,
            emission: false,
            metal: true,
            coat: true,
            glass: true,
            volume: false,
            point_lights: 1,
            spot_lights: 0,
            directional_lights: 1,
            light_range: false,
            orthographic: false,
            ..Default::default()
        };
        assert_eq!(SceneFeatures::detect(&builtin::spheres()), spheres);
        let ico = SceneFeatures {
            triangles: true,
            vertex_normals: true,
            lambert: true,
            point_lights: 1,
            ..Default::default()
        };
        assert_eq!(SceneFeatures::detect(&builtin::icosphere_scene()), ico);
    }

    #[test]
    fn each_flag_follows_exactly_what_the_scene_uses() {
        // Start from a scene that uses nothing but one diffuse triangle mesh and switch
        // features on one at a time: exactly that flag (and nothing else) must follow.
        let base = || {
            let mut s = builtin::icosphere_scene();
            s.meshes[0].normals = None;
            s.lights.clear();
            s
        };
        let f0 = SceneFeatures::detect(&base());
        assert_eq!(
            f0,
            SceneFeatures {
                triangles: true,
                lambert: true,
                ..Default::default()
            }
        );
        // An unused material changes nothing.
        let mut s = base();
        s.materials.push(builtin::glass([1.0; 3], 1.5));
        assert_eq!(SceneFeatures::detect(&s), f0);
        // Each used material kind sets exactly its flags.
        for (m, expect) in [
            (
                builtin::metal([1.0; 3], 0.9),
                SceneFeatures {
                    metal: true,
                    blinn_phong: true,
                    ..f0
                },
            ),
            (
                builtin::glass([1.0; 3], 1.5),
                SceneFeatures {
                    glass: true,
                    blinn_phong: true,
                    ..f0
                },
            ),
            (
                builtin::coat([0.5; 3], 1.5),
                SceneFeatures {
                    coat: true,
                    blinn_phong: true,
                    ..f0
                },
            ),
            (
                builtin::emissive([1.0; 3]),
                SceneFeatures {
                    emission: true,
                    area_lights: true, // an emissive sphere is a light
                    ..f0
                },
            ),
            (
                builtin::shiny([0.5; 3], 0.5, 10.0),
                SceneFeatures {
                    blinn_phong: true,
                    ..f0
                },
            ),
        ] {
            let mut s = base();
            s.materials.push(m);
            s.spheres.push(crate::scene::Sphere {
                center: glam::Vec3::ZERO,
                radius: 1.0,
                material: 1,
            });
            assert_eq!(
                SceneFeatures::detect(&s),
                SceneFeatures {
                    spheres: true,
                    ..expect
                },
                "{m:?}"
            );
        }
        let mut s = base();
        s.meshes[0].normals = Some(s.meshes[0].positions.clone());
        assert_eq!(
            SceneFeatures::detect(&s),
            SceneFeatures {
                vertex_normals: true,
                ..f0
            }
        );
        let mut s = base();
        s.lights.push(Light::Directional {
            direction: -glam::Vec3::Y,
            color: glam::Vec3::ONE,
            intensity: 1.0,
        });
        s.lights.push(Light::Directional {
            direction: -glam::Vec3::X,
            color: glam::Vec3::ONE,
            intensity: 1.0,
        });
        assert_eq!(
            SceneFeatures::detect(&s),
            SceneFeatures {
                directional_lights: 2,
                ..f0
            }
        );
        let mut s = base();
        s.lights.push(Light::Spot {
            position: glam::Vec3::Y,
            direction: -glam::Vec3::Y,
            color: glam::Vec3::ONE,
            intensity: 1.0,
            range: Some(3.0),
            inner_cone: 0.1,
            outer_cone: 0.5,
        });
        assert_eq!(
            SceneFeatures::detect(&s),
            SceneFeatures {
                spot_lights: 1,
                light_range: true,
                ..f0
            }
        );
        let mut s = base();
        s.camera.ortho_half_height = Some(1.0);
        assert_eq!(
            SceneFeatures::detect(&s),
            SceneFeatures {
                orthographic: true,
                ..f0
            }
        );
        let mut s = base();
        s.planes.push(crate::scene::Plane {
            point: glam::Vec3::ZERO,
            normal: glam::Vec3::Y,
            material: 0,
        });
        assert_eq!(
            SceneFeatures::detect(&s),
            SceneFeatures { planes: true, ..f0 }
        );
        // A mesh with no triangles is no triangles.
        let mut s = base();
        s.meshes[0].indices.clear();
        assert_eq!(
            SceneFeatures::detect(&s),
            SceneFeatures {
                lambert: false,
                ..SceneFeatures::default()
            }
        );
    }
}
