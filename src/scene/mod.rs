//! The host-side scene model: what a scene *is*, before it is flattened for the GPU.
//!
//! A [`Scene`] holds geometry (triangle meshes, spheres, infinite planes), materials,
//! lights, a camera and a background colour. [`flatten::FlatScene`] turns it into the
//! exact buffers the shader and the CPU reference read.
pub mod area_lights;
pub mod builtin;
pub mod camera;
pub mod features;
pub mod flatten;
pub mod gltf;
pub mod tangents;
pub mod texture;

pub use camera::{Camera, CameraBasis};

/// How a scene file's coordinates map to the loaded [`Scene`]'s: `scene = (file −
/// origin) · scale`. The glTF loader rebases the world on a point near the camera and
/// may rescale it by a power of two, both for f32 precision; views given in the file's
/// coordinates (`--views`) and camera poses written for other tools (`--transforms`)
/// go through this.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldFrame {
    pub origin: glam::DVec3,
    pub scale: f64,
}

impl Default for WorldFrame {
    fn default() -> Self {
        WorldFrame {
            origin: glam::DVec3::ZERO,
            scale: 1.0,
        }
    }
}

impl WorldFrame {
    /// A point of the file in the scene.
    pub fn to_scene(&self, p: glam::DVec3) -> glam::Vec3 {
        ((p - self.origin) * self.scale).as_vec3()
    }

    /// A point of the scene in the file.
    pub fn to_file(&self, p: glam::Vec3) -> glam::DVec3 {
        p.as_dvec3() / self.scale + self.origin
    }
}
use glam::Vec3;

use crate::gpu_types::Material;

/// Errors in scene data: always a clear message, never a panic or a NaN image.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("invalid camera: {0}")]
    InvalidCamera(String),
    #[error("invalid geometry: {0}")]
    InvalidGeometry(String),
    #[error("invalid material: {0}")]
    InvalidMaterial(String),
    #[error("invalid light: {0}")]
    InvalidLight(String),
    #[error("unknown built-in scene '{name}'; available: {available}")]
    UnknownBuiltin { name: String, available: String },
}

/// An indexed triangle mesh with one material.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals; `None` means flat (geometric) normals.
    pub normals: Option<Vec<Vec3>>,
    pub indices: Vec<[u32; 3]>,
    pub material: u32,
    /// Per-vertex texture coordinates: TEXCOORD_0 and TEXCOORD_1 (`None`: absent).
    pub uv: [Option<Vec<glam::Vec2>>; 2],
    /// Per-vertex linear RGBA colours (glTF COLOR_0), multiplying the base colour.
    pub colors: Option<Vec<glam::Vec4>>,
    /// Per-vertex tangents (xyz) with the bitangent's sign (w), for normal maps.
    pub tangents: Option<Vec<glam::Vec4>>,
}

impl Mesh {
    /// The geometry's own consistency: finite positions, normals, texture coordinates,
    /// colours and tangents, one of each per vertex, and indices within the vertices.
    /// (The error reads after "mesh N ".)
    pub fn check(&self) -> Result<(), String> {
        let mesh = self;
        if let Some(p) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!("vertex {p} is not finite: {:?}", mesh.positions[p]));
        }
        if let Some(n) = &mesh.normals {
            if n.len() != mesh.positions.len() {
                return Err(format!(
                    "has {} normals for {} vertices",
                    n.len(),
                    mesh.positions.len()
                ));
            }
            if let Some(k) = n.iter().position(|n| !n.is_finite()) {
                return Err(format!("normal {k} is not finite"));
            }
        }
        let n = mesh.positions.len();
        let lens = [
            ("TEXCOORD_0", mesh.uv[0].as_ref().map(|v| v.len())),
            ("TEXCOORD_1", mesh.uv[1].as_ref().map(|v| v.len())),
            ("COLOR_0", mesh.colors.as_ref().map(|v| v.len())),
            ("TANGENT", mesh.tangents.as_ref().map(|v| v.len())),
        ];
        for (what, len) in lens {
            if len.is_some_and(|l| l != n) {
                return Err(format!(
                    "has {} {what} values for {n} vertices",
                    len.unwrap_or(0)
                ));
            }
        }
        let finite = mesh.uv.iter().flatten().flatten().all(|v| v.is_finite())
            && mesh.colors.iter().flatten().all(|v| v.is_finite())
            && mesh.tangents.iter().flatten().all(|v| v.is_finite());
        if !finite {
            return Err("has a non-finite texture coordinate, colour or tangent".to_string());
        }
        let nv = mesh.positions.len() as u32;
        if let Some(t) = mesh.indices.iter().position(|t| t.iter().any(|&i| i >= nv)) {
            return Err(format!(
                "triangle {t} indexes vertex {:?}, but the mesh has {nv}",
                mesh.indices[t]
            ));
        }
        Ok(())
    }

    /// This mesh placed by `m`: positions by `M`, normals by `M⁻ᵀ` (renormalised), and
    /// under a negative determinant the winding swapped back to counter-clockwise, so
    /// that geometric normals still point out (glTF's rule).
    pub fn transformed_by(&self, m: glam::Mat4) -> Mesh {
        let nm = glam::Mat3::from_mat4(m).inverse().transpose();
        let mut mesh = self.clone();
        for p in &mut mesh.positions {
            *p = m.transform_point3(*p);
        }
        if let Some(n) = &mut mesh.normals {
            for v in n {
                *v = (nm * *v).normalize_or_zero();
            }
        }
        // Tangents are directions on the surface: they go by M. Under a mirroring M the
        // cross product N × T turns round, so the bitangent sign flips with it.
        let flip = if m.determinant() < 0.0 { -1.0 } else { 1.0 };
        if let Some(t) = &mut mesh.tangents {
            for v in t {
                let d = m.transform_vector3(v.truncate()).normalize_or_zero();
                *v = d.extend(v.w * flip);
            }
        }
        if m.determinant() < 0.0 {
            for t in &mut mesh.indices {
                t.swap(1, 2);
            }
        }
        mesh
    }
}

/// A triangle mesh in object space placed by several transforms (object → world): it
/// is stored and BVH-built once, and every placement is an instance in the top-level
/// BVH. Memory scales with the unique geometry, not with the number of instances.
#[derive(Clone, Debug, Default)]
pub struct InstancedMesh {
    pub mesh: Mesh,
    pub transforms: Vec<glam::Mat4>,
}

/// One placed object of a [`Scene`], by index (see [`Scene::object`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectRef {
    /// `Scene::meshes[i]`.
    Mesh(usize),
    /// `Scene::instanced[mesh]` placed by its `transforms[transform]`.
    Instance { mesh: usize, transform: usize },
    /// `Scene::spheres[i]`.
    Sphere(usize),
    /// `Scene::planes[i]`.
    Plane(usize),
}

#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
    pub material: u32,
}

/// The infinite plane through `point` with normal `normal`.
#[derive(Clone, Copy, Debug)]
pub struct Plane {
    pub point: Vec3,
    pub normal: Vec3,
    pub material: u32,
}

#[derive(Clone, Copy, Debug)]
pub enum Light {
    /// Irradiance `intensity·color / d²` at distance `d` (no photometric factor),
    /// times the KHR_lights_punctual range window `clamp(1 − (d/range)⁴, 0, 1)` when a
    /// range is given.
    Point {
        position: Vec3,
        color: Vec3,
        intensity: f32,
        range: Option<f32>,
    },
    /// A point light restricted to a cone around `direction` (the way it shines):
    /// full intensity inside `inner_cone`, none outside `outer_cone` (half-angles in
    /// radians), with the KHR_lights_punctual smooth falloff between.
    Spot {
        position: Vec3,
        direction: Vec3,
        color: Vec3,
        intensity: f32,
        range: Option<f32>,
        inner_cone: f32,
        outer_cone: f32,
    },
    /// Irradiance `intensity·color` on a surface facing it; `direction` points from
    /// the light into the scene.
    Directional {
        direction: Vec3,
        color: Vec3,
        intensity: f32,
    },
}

#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    pub camera: Camera,
    pub materials: Vec<Material>,
    /// World-space meshes.
    pub meshes: Vec<Mesh>,
    /// Object-space meshes with their instance transforms.
    pub instanced: Vec<InstancedMesh>,
    /// The id the `material` AOV reports for each of `materials` (empty: index + 1).
    /// A glTF file's materials are stored in the order its primitives first use them;
    /// the ids are the file's own indices + 1 (and one past them for glTF's default
    /// material), which is what a dataset's material table is keyed by.
    pub material_ids: Vec<u32>,
    pub spheres: Vec<Sphere>,
    pub planes: Vec<Plane>,
    pub lights: Vec<Light>,
    /// Radiance of rays that hit nothing (default black).
    pub background: Vec3,
    /// Textures, referenced by [`crate::gpu_types::TextureSlot::texture`] − 1; shared
    /// with the flattened scene, not copied (textures can be large).
    pub textures: std::sync::Arc<Vec<texture::Texture>>,
    /// Distinct samplers, referenced by [`texture::Texture::sampler`].
    pub samplers: Vec<texture::SamplerDesc>,
    /// Texture-modulated material inputs, referenced by [`Material::maps`] − 1.
    pub material_maps: Vec<crate::gpu_types::MaterialMaps>,
    /// The camera's own width/height ratio (glTF `aspectRatio`, or `xmag/ymag`): the
    /// image size follows it where the user leaves a side open.
    pub aspect_ratio: Option<f32>,
}

/// An empty scene seen from (0, 0, 1) towards the origin: what scenes are built from,
/// naming only the fields they fill (`Scene { meshes, lights, ..Default::default() }`).
impl Default for Scene {
    fn default() -> Scene {
        Scene {
            name: "scene".into(),
            camera: Camera {
                eye: Vec3::Z,
                center: Vec3::ZERO,
                up: Vec3::Y,
                fovy_deg: 45.0,
                ortho_half_height: None,
            },
            materials: Vec::new(),
            meshes: Vec::new(),
            instanced: Vec::new(),
            material_ids: Vec::new(),
            spheres: Vec::new(),
            planes: Vec::new(),
            lights: Vec::new(),
            background: Vec3::ZERO,
            textures: Default::default(),
            samplers: Vec::new(),
            material_maps: Vec::new(),
            aspect_ratio: None,
        }
    }
}

impl Scene {
    /// Triangles rendered (each instance counted).
    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum::<usize>()
            + self
                .instanced
                .iter()
                .map(|i| i.mesh.indices.len() * i.transforms.len())
                .sum::<usize>()
    }

    /// Triangles stored (each instanced mesh once).
    pub fn unique_triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum::<usize>()
            + self
                .instanced
                .iter()
                .map(|i| i.mesh.indices.len())
                .sum::<usize>()
    }

    /// The placement an object id names (the `instance` AOV, `render::aov`): ids count
    /// from 1 over the world-space meshes, then the placements of the instanced meshes
    /// (mesh by mesh, transform by transform), then the spheres, then the planes. 0
    /// and ids past the last object name nothing. [`Scene::without_instancing`] keeps
    /// every id.
    pub fn object(&self, id: u32) -> Option<ObjectRef> {
        let mut k = (id as usize).checked_sub(1)?;
        if k < self.meshes.len() {
            return Some(ObjectRef::Mesh(k));
        }
        k -= self.meshes.len();
        for (mesh, inst) in self.instanced.iter().enumerate() {
            if k < inst.transforms.len() {
                return Some(ObjectRef::Instance { mesh, transform: k });
            }
            k -= inst.transforms.len();
        }
        if k < self.spheres.len() {
            return Some(ObjectRef::Sphere(k));
        }
        k -= self.spheres.len();
        (k < self.planes.len()).then_some(ObjectRef::Plane(k))
    }

    /// The same scene with every instance transformed into a world-space mesh (what a
    /// renderer without instancing would store): positions by `M`, normals by `M⁻ᵀ`,
    /// winding swapped under a negative determinant so that faces keep their front.
    pub fn without_instancing(&self) -> Scene {
        let mut s = self.clone();
        for inst in s.instanced.drain(..) {
            for m in &inst.transforms {
                s.meshes.push(inst.mesh.transformed_by(*m));
            }
        }
        s
    }

    /// A scene with nothing in it yet but its camera (black background).
    pub fn empty(name: &str, camera: Camera) -> Scene {
        Scene {
            name: name.into(),
            camera,
            ..Default::default()
        }
    }

    /// `scene` under `p ↦ scale·p + offset`: geometry, instances, lights, camera and the
    /// absorption of volumes. Point and spot intensities are scaled by scale², so that
    /// irradiance, and the image, stay the same; radiances and directional irradiances
    /// are scale-free.
    pub fn transformed(&self, scale: f32, offset: glam::Vec3) -> Scene {
        let f = |p: glam::Vec3| p * scale + offset;
        let mut s = self.clone();
        for m in &mut s.meshes {
            m.positions.iter_mut().for_each(|p| *p = f(*p));
        }
        let m4 =
            glam::Mat4::from_translation(offset) * glam::Mat4::from_scale(glam::Vec3::splat(scale));
        for i in &mut s.instanced {
            i.transforms.iter_mut().for_each(|t| *t = m4 * *t);
        }
        for sp in &mut s.spheres {
            sp.center = f(sp.center);
            sp.radius *= scale;
        }
        for pl in &mut s.planes {
            pl.point = f(pl.point);
        }
        for l in &mut s.lights {
            match l {
                Light::Point {
                    position,
                    intensity,
                    range,
                    ..
                }
                | Light::Spot {
                    position,
                    intensity,
                    range,
                    ..
                } => {
                    *position = f(*position);
                    *intensity *= scale * scale;
                    *range = range.map(|r| r * scale);
                }
                Light::Directional { .. } => {}
            }
        }
        // Absorption is per unit length.
        for m in &mut s.materials {
            m.attenuation = m.attenuation.map(|a| a / scale);
        }
        s.camera.eye = f(s.camera.eye);
        s.camera.center = f(s.camera.center);
        s.camera.ortho_half_height = s.camera.ortho_half_height.map(|h| h * scale);
        s
    }

    /// Checks everything a renderer relies on: materials, texture records and
    /// textures, geometry (with each primitive's material index), lights and the
    /// background. The error names the element and the rule.
    pub fn validate(&self) -> Result<(), SceneError> {
        for (i, m) in self.materials.iter().enumerate() {
            check_material(i, m)?;
        }
        self.check_texturing()?;
        self.check_geometry()?;
        for (i, l) in self.lights.iter().enumerate() {
            check_light(i, l)?;
        }
        if !self.background.is_finite() || self.background.min_element() < 0.0 {
            return Err(SceneError::InvalidMaterial(
                "background colour must be finite and non-negative".into(),
            ));
        }
        Ok(())
    }

    /// Material → texture record → texture → sampler references, and the records'
    /// factors and transforms.
    fn check_texturing(&self) -> Result<(), SceneError> {
        for (i, m) in self.materials.iter().enumerate() {
            if m.maps as usize > self.material_maps.len() {
                return Err(SceneError::InvalidMaterial(format!(
                    "material {i} refers to texture record {}, but the scene has {}",
                    m.maps,
                    self.material_maps.len()
                )));
            }
        }
        for (i, mm) in self.material_maps.iter().enumerate() {
            let slots = mm.slots();
            if let Some(s) = slots
                .iter()
                .find(|s| s.texture as usize > self.textures.len() || s.texcoord > 1)
            {
                return Err(SceneError::InvalidMaterial(format!(
                    "texture record {i} refers to texture {} (of {}) and UV set {}",
                    s.texture as i64 - 1,
                    self.textures.len(),
                    s.texcoord
                )));
            }
            let finite = slots
                .iter()
                .flat_map(|s| s.u_row.iter().chain(&s.v_row))
                .chain(&mm.base_color_factor)
                .chain(&mm.specular_f0)
                .chain([
                    &mm.specular_factor,
                    &mm.metallic_factor,
                    &mm.roughness_factor,
                    &mm.normal_scale,
                    &mm.alpha_cutoff,
                ])
                .all(|x| x.is_finite());
            if !finite {
                return Err(SceneError::InvalidMaterial(format!(
                    "texture record {i} has a non-finite factor or transform"
                )));
            }
        }
        for (i, t) in self.textures.iter().enumerate() {
            if t.sampler as usize >= self.samplers.len() {
                return Err(SceneError::InvalidMaterial(format!(
                    "texture {i} ({}) uses sampler {} of {}",
                    t.name,
                    t.sampler,
                    self.samplers.len()
                )));
            }
        }
        Ok(())
    }

    /// Instance transforms, then every mesh, sphere and plane: its own values and its
    /// material index.
    fn check_geometry(&self) -> Result<(), SceneError> {
        let nmat = self.materials.len() as u32;
        let check_mat = |what: &str, m: u32| {
            if m >= nmat {
                Err(SceneError::InvalidMaterial(format!(
                    "{what} uses material {m}, but the scene has {nmat}"
                )))
            } else {
                Ok(())
            }
        };
        for (ii, inst) in self.instanced.iter().enumerate() {
            for (k, m) in inst.transforms.iter().enumerate() {
                let det = m.determinant();
                if !m.is_finite() || !det.is_finite() || det.abs() <= f32::MIN_POSITIVE {
                    return Err(SceneError::InvalidGeometry(format!(
                        "instanced mesh {ii}, instance {k}: the transform must be finite and invertible (determinant {det})"
                    )));
                }
            }
        }
        let all_meshes = self
            .meshes
            .iter()
            .chain(self.instanced.iter().map(|i| &i.mesh));
        for (mi, mesh) in all_meshes.enumerate() {
            check_mat(&format!("mesh {mi}"), mesh.material)?;
            mesh.check()
                .map_err(|e| SceneError::InvalidGeometry(format!("mesh {mi} {e}")))?;
        }
        for (i, s) in self.spheres.iter().enumerate() {
            check_mat(&format!("sphere {i}"), s.material)?;
            if !(s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0) {
                return Err(SceneError::InvalidGeometry(format!(
                    "sphere {i} needs a finite centre and a finite radius > 0 (got {:?}, {})",
                    s.center.to_array(),
                    s.radius
                )));
            }
        }
        for (i, p) in self.planes.iter().enumerate() {
            check_mat(&format!("plane {i}"), p.material)?;
            if !p.point.is_finite() || !p.normal.is_finite() || p.normal.length() == 0.0 {
                return Err(SceneError::InvalidGeometry(format!(
                    "plane {i} needs a finite point and a non-zero finite normal"
                )));
            }
        }
        Ok(())
    }
}

/// One material's parameters: finite, non-negative where physical, known kinds and
/// models, a microfacet roughness in range, a conductor's complex IOR non-zero.
fn check_material(i: usize, m: &Material) -> Result<(), SceneError> {
    let finite = m
        .base_color
        .iter()
        .chain(&m.specular)
        .chain(&m.emission)
        .chain(&m.attenuation)
        .chain(&m.conductor_n)
        .chain(&m.conductor_k)
        .chain([&m.shininess, &m.ior, &m.reflectance, &m.roughness])
        .all(|x| x.is_finite());
    if !finite {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} has a non-finite parameter"
        )));
    }
    if m.base_color
        .iter()
        .chain(&m.specular)
        .chain(&m.emission)
        .any(|&x| x < 0.0)
        || m.shininess < 0.0
        || m.reflectance < 0.0
        || m.attenuation.iter().any(|&x| x < 0.0)
        || m.conductor_n.iter().chain(&m.conductor_k).any(|&x| x < 0.0)
    {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} has a negative colour or parameter"
        )));
    }
    if m.kind > crate::gpu_types::MAT_GLASS {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} has unknown kind {}",
            m.kind
        )));
    }
    if m.model > crate::gpu_types::MODEL_GGX || m.fresnel > crate::gpu_types::FRESNEL_CONDUCTOR {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} has unknown model {} or Fresnel mode {}",
            m.model, m.fresnel
        )));
    }
    let microfacet = matches!(
        m.model,
        crate::gpu_types::MODEL_COOK_TORRANCE | crate::gpu_types::MODEL_GGX
    );
    if microfacet && !(crate::gpu_types::MIN_ROUGHNESS..=16.0).contains(&m.roughness) {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} has roughness {} (microfacet models need {} ..= 16)",
            m.roughness,
            crate::gpu_types::MIN_ROUGHNESS
        )));
    }
    if m.fresnel == crate::gpu_types::FRESNEL_CONDUCTOR
        && (0..3).any(|c| m.conductor_n[c] == 0.0 && m.conductor_k[c] == 0.0)
    {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} is a conductor with complex IOR 0 in some channel"
        )));
    }
    if m.ior <= 0.0 {
        return Err(SceneError::InvalidMaterial(format!(
            "material {i} has index of refraction {} (must be > 0)",
            m.ior
        )));
    }
    Ok(())
}

/// One light: finite values, non-negative colour and intensity, a direction where it
/// has one, a positive range, ordered spot cones.
fn check_light(i: usize, l: &Light) -> Result<(), SceneError> {
    let range_ok = |r: Option<f32>| r.is_none_or(|r| r.is_finite() && r > 0.0);
    let (v, c, k) = match *l {
        Light::Point {
            position,
            color,
            intensity,
            range,
        } => {
            if !range_ok(range) {
                return Err(SceneError::InvalidLight(format!(
                    "light {i}: range must be finite and > 0"
                )));
            }
            (position, color, intensity)
        }
        Light::Spot {
            position,
            direction,
            color,
            intensity,
            range,
            inner_cone,
            outer_cone,
        } => {
            if !range_ok(range) || !direction.is_finite() || direction.length() == 0.0 {
                return Err(SceneError::InvalidLight(format!(
                    "spot light {i} needs a non-zero direction and a finite range > 0"
                )));
            }
            if !(0.0 <= inner_cone
                && inner_cone < outer_cone
                && outer_cone <= std::f32::consts::FRAC_PI_2)
            {
                return Err(SceneError::InvalidLight(format!(
                        "spot light {i}: cones must satisfy 0 ≤ inner ({inner_cone}) < outer ({outer_cone}) ≤ π/2"
                    )));
            }
            (position, color, intensity)
        }
        Light::Directional {
            direction,
            color,
            intensity,
        } => {
            if direction.length() == 0.0 {
                return Err(SceneError::InvalidLight(format!(
                    "directional light {i} has a zero direction"
                )));
            }
            (direction, color, intensity)
        }
    };
    if !v.is_finite() || !c.is_finite() || !k.is_finite() || k < 0.0 || c.min_element() < 0.0 {
        return Err(SceneError::InvalidLight(format!(
            "light {i} needs finite values and non-negative colour and intensity"
        )));
    }
    Ok(())
}
