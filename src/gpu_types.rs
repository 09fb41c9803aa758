//! Data shared between the host, the GLSL shaders and the CPU reference renderer.
//!
//! This file is the single source of truth for every buffer layout. Each struct is
//! `#[repr(C)]`, `Pod` (so it can be uploaded as bytes with `bytemuck`) and mirrors a
//! struct in `shaders/lib/types.glsl` under std430 rules. The rule that keeps them
//! simple: every `vec3` is followed by a 4-byte scalar, so each 16-byte row is exactly
//! one `vec3` + one scalar and no implicit padding exists on either side.
//! `tests/layout.rs` reads the compiled SPIR-V's `Offset`/`ArrayStride` decorations and
//! checks them against `std::mem::offset_of!` here.
//!
//! The constants stored in their fields (material kinds, light kinds, …) are defined
//! once in [`crate::interface`], with the GLSL's, and re-exported here.
use bytemuck::{Pod, Zeroable};

pub use crate::interface::MIN_ROUGHNESS;
pub use crate::interface::{
    AREA_ONE_SIDED, AREA_QUAD, AREA_SHAPE, AREA_SPHERE, AREA_TRIANGLE, FRESNEL_CONDUCTOR,
    FRESNEL_DIELECTRIC, FRESNEL_NONE, FRESNEL_SCHLICK, LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT,
    MAPS_GLASS, MAPS_METALLIC_ROUGHNESS, MAPS_UNLIT, MAT_COAT, MAT_DIFFUSE, MAT_GLASS, MAT_METAL,
    MODEL_BLINN_PHONG, MODEL_COOK_TORRANCE, MODEL_GGX, MODEL_PHONG, PRIM_INSTANCE, PRIM_SPHERE,
    PRIM_TRIANGLE, QUERY_ANY_HIT, QUERY_SPAWN,
};

/// One node of the flattened BVH, 32 bytes.
///
/// Nodes are stored depth-first: an interior node's left child is the next node in
/// the array, so only the right child's index needs storing.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BvhNode {
    pub bmin: [f32; 3],
    /// Interior (`count == 0`): index of the right child. Leaf: index of the first primitive.
    pub right_or_first: u32,
    pub bmax: [f32; 3],
    /// Number of primitives in a leaf; 0 marks an interior node.
    pub count: u32,
}

/// One node of the wide (4-child) BVH, 128 bytes: the boxes of all four children, as
/// six rows of four (structure of arrays: one SIMD register per row on the CPU, four
/// vec4 loads' worth on a GPU), so that one fetch decides which children a ray enters
/// and in what order.
///
/// Child `k` is an interior node when `count[k] == 0` (`child[k]` is its index among the
/// wide nodes), a leaf when `count[k] > 0` (`child[k]` is its first primitive). A slot
/// without a child has the box `[+∞, +∞]` on every axis, which no ray enters (the
/// slab test gives `t_near = +∞` or `t_far = −∞`), so traversal needs no test for it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct WideNode {
    pub min_x: [f32; 4],
    pub max_x: [f32; 4],
    pub min_y: [f32; 4],
    pub max_y: [f32; 4],
    pub min_z: [f32; 4],
    pub max_z: [f32; 4],
    pub child: [u32; 4],
    pub count: [u32; 4],
}

impl Default for WideNode {
    /// A node with no children: every slot empty.
    fn default() -> WideNode {
        let inf = [f32::INFINITY; 4];
        WideNode {
            min_x: inf,
            max_x: inf,
            min_y: inf,
            max_y: inf,
            min_z: inf,
            max_z: inf,
            child: [0; 4],
            count: [0; 4],
        }
    }
}

/// One instance of an instanced mesh, 112 bytes. Rays are moved into object space by
/// `M⁻¹` (direction not renormalised, so `t` is the same in both spaces) and normals
/// back by `M⁻ᵀ`, both read from the three rows of `M⁻¹` stored here; hit points go
/// back to world space by `M` (from their barycentrics, for accuracy).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Instance {
    /// Rows of the 3×4 world → object matrix `M⁻¹` (xyz: linear part, w: translation).
    pub world_to_object: [[f32; 4]; 3],
    /// Root node of the mesh's bottom-level BVH in the node buffer.
    pub blas_root: u32,
    /// How far the two stored (f32) matrices are from exact inverses: the largest
    /// entry of |M⁻¹M − I|, computed in f64. A hit point placed by M and a ray moved back
    /// by M⁻¹ disagree by about this relative amount, so hit-point error bounds add it.
    pub inverse_error: f32,
    /// The placement's object id (see [`Prim::object`]): what the `instance` AOV
    /// reports for a hit on this instance.
    pub object: u32,
    /// Root of the mesh's bottom level among the wide BVH's nodes ([`WideNode`]).
    pub wide_root: u32,
    /// Rows of the 3×4 object → world matrix `M`.
    pub object_to_world: [[f32; 4]; 3],
}

/// One BVH primitive (triangle or sphere), 48 bytes, stored in BVH leaf order.
///
/// Triangle: `p0, p1, p2` are its vertices. Sphere: `p0` is the centre and `p1[0]` the radius.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Prim {
    pub p0: [f32; 3],
    pub material: u32,
    pub p1: [f32; 3],
    pub kind: u32,
    pub p2: [f32; 3],
    /// Object id, 1-based, of the placement this primitive belongs to: what the
    /// `instance` AOV reports (`render::aov`). Read only by the AOV code, in the row's
    /// otherwise unused last word; 0 in the bottom-level primitives of instanced
    /// meshes, which are shared by their placements (the [`Instance`] holds theirs).
    pub object: u32,
}

/// Per-vertex shading normals of a triangle, parallel to the `Prim` array (fetched only
/// on a closest hit, so traversal does not drag them through the cache). All-zero
/// normals mean "use the flat geometric normal"; spheres leave their slot zero.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PrimNormals {
    pub n0: [f32; 3],
    pub _pad0: f32,
    pub n1: [f32; 3],
    pub _pad1: f32,
    pub n2: [f32; 3],
    pub _pad2: f32,
}

/// An infinite plane `{x : ⟨normal, x⟩ = offset}`, tested outside the BVH (it has no bounds).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Plane {
    pub normal: [f32; 3],
    pub offset: f32,
    pub material: u32,
    /// Object id, 1-based (see [`Prim::object`]).
    pub object: u32,
    pub _pad: [u32; 2],
}

/// A material, 128 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Material {
    /// Diffuse albedo `k_d` (Lambert `k_d/π`), metal tint, or glass transmission tint.
    pub base_color: [f32; 3],
    pub kind: u32,
    /// Specular colour `k_s` of the direct-light lobe; `F₀` under Schlick; a tint
    /// under the exact Fresnel modes.
    pub specular: [f32; 3],
    /// Phong / Blinn-Phong exponent.
    pub shininess: f32,
    /// Emitted radiance.
    pub emission: [f32; 3],
    /// Index of refraction (coat, glass, and the dielectric Fresnel mode).
    pub ior: f32,
    /// Glass: Beer–Lambert absorption coefficient σ per unit length (RGB); light that
    /// travels a distance `t` inside is scaled by `exp(−σ t)`. Zero: clear glass.
    pub attenuation: [f32; 3],
    /// Metal mirror reflectance (scalar, multiplied by `base_color` without a Fresnel
    /// mode, by `F(cos θ)` with one).
    pub reflectance: f32,
    /// Conductor Fresnel: real part `n` of the complex IOR, per RGB channel.
    pub conductor_n: [f32; 3],
    /// The direct-light model (`MODEL_*`).
    pub model: u32,
    /// Conductor Fresnel: extinction `k`, per RGB channel.
    pub conductor_k: [f32; 3],
    /// The Fresnel mode (`FRESNEL_*`).
    pub fresnel: u32,
    /// Microfacet width: Beckmann RMS slope `m` or GGX `α` (glTF: roughness²), at
    /// least [`MIN_ROUGHNESS`].
    pub roughness: f32,
    /// Non-zero: the emission is shown but lights nothing (KHR_materials_unlit): the
    /// surface is not collected as an area light. Read by the host only.
    pub unlit: u32,
    /// Index + 1 of this material's [`MaterialMaps`] record (textures, vertex colours,
    /// and the glTF factors they modulate); 0: none, the fields above are final.
    pub maps: u32,
    /// Non-zero: single-sided (glTF `doubleSided: false`): rays pass through the back
    /// of its triangles, as a rasteriser culls back faces. Glass is always two-sided.
    pub single_sided: u32,
    /// Schlick: the reflectance at grazing incidence, `F = F₀ + (F90 − F₀)(1 − cos θ)⁵`.
    /// 1 in Schlick's own formula; glTF's KHR_materials_specular lowers it for the
    /// dielectric part (`specularFactor`: 0 means no specular reflection at all).
    pub f90: f32,
    pub _pad: [u32; 3],
}

impl Default for Material {
    /// All zeros (black, diffuse, Blinn-Phong without Fresnel) but `f90 = 1`.
    fn default() -> Self {
        Material {
            f90: 1.0,
            ..bytemuck::Zeroable::zeroed()
        }
    }
}

/// One texture slot of a [`MaterialMaps`] record, 32 bytes: which texture, which UV
/// set, and the KHR_texture_transform as a 2×3 matrix (uv' = (⟨u_row.xy, uv⟩ + u_row.z,
/// ⟨v_row.xy, uv⟩ + v_row.z)).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct TextureSlot {
    pub u_row: [f32; 3],
    /// Texture index + 1 (into the scene's textures); 0: no texture in this slot.
    pub texture: u32,
    pub v_row: [f32; 3],
    /// The UV set (TEXCOORD_0 or TEXCOORD_1).
    pub texcoord: u32,
}

impl Default for TextureSlot {
    /// No texture, identity transform.
    fn default() -> Self {
        TextureSlot {
            u_row: [1.0, 0.0, 0.0],
            texture: 0,
            v_row: [0.0, 1.0, 0.0],
            texcoord: 0,
        }
    }
}

/// The texture-modulated inputs of a glTF material, 256 bytes, evaluated per hit on
/// both paths (`apply_maps` in shaders/lib/maps.glsl and src/render/cpu/maps.rs).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct MaterialMaps {
    pub base_color: TextureSlot,
    /// Metallic in B, roughness in G (glTF).
    pub metallic_roughness: TextureSlot,
    /// Tangent-space normals (glTF: +Y up, OpenGL convention).
    pub normal: TextureSlot,
    pub emissive: TextureSlot,
    /// baseColorFactor (linear RGBA).
    pub base_color_factor: [f32; 4],
    /// F₀ of the non-metal part from the IOR, times KHR_materials_specular's
    /// specularColorFactor: `((ior − 1)/(ior + 1))²·specularColorFactor`. Per hit the
    /// dielectric `F₀ = min(specular_f0 · specularColorTexture, 1) · specular_factor ·
    /// specularTexture.a` and `F90 = specular_factor · specularTexture.a`.
    pub specular_f0: [f32; 3],
    pub metallic_factor: f32,
    pub roughness_factor: f32,
    /// normalTexture.scale: scales the map's X and Y.
    pub normal_scale: f32,
    /// alphaMode MASK (and BLEND, read as MASK at 0.5): the cutoff; 0 = opaque.
    pub alpha_cutoff: f32,
    /// `MAPS_*`.
    pub mapping: u32,
    /// KHR_materials_specular specularTexture: the strength of the dielectric specular
    /// reflection in A (linear).
    pub specular: TextureSlot,
    /// KHR_materials_specular specularColorTexture: the dielectric F₀ colour in RGB (sRGB).
    pub specular_color: TextureSlot,
    /// KHR_materials_specular specularFactor (1 without the extension).
    pub specular_factor: f32,
    pub _pad: [u32; 3],
}

impl MaterialMaps {
    /// Every texture slot of the record (the list the per-hit evaluation, the UV-set
    /// choice and the scene's validation go over).
    pub fn slots(&self) -> [TextureSlot; 6] {
        [
            self.base_color,
            self.metallic_roughness,
            self.normal,
            self.emissive,
            self.specular,
            self.specular_color,
        ]
    }
}

impl Default for MaterialMaps {
    /// No textures (identity transforms), zero factors, but `specular_factor = 1`.
    fn default() -> Self {
        MaterialMaps {
            base_color: TextureSlot::default(),
            metallic_roughness: TextureSlot::default(),
            normal: TextureSlot::default(),
            emissive: TextureSlot::default(),
            base_color_factor: [0.0; 4],
            specular_f0: [0.0; 3],
            metallic_factor: 0.0,
            roughness_factor: 0.0,
            normal_scale: 0.0,
            alpha_cutoff: 0.0,
            mapping: MAPS_METALLIC_ROUGHNESS,
            specular: TextureSlot::default(),
            specular_color: TextureSlot::default(),
            specular_factor: 1.0,
            _pad: [0; 3],
        }
    }
}

/// One lookup of the sampler tests (`GpuRenderer::sample_textures`, shaders/texels.comp):
/// `textureLod` of texture `texture` at `uv` with level of detail `lod`, 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TextureQuery {
    pub uv: [f32; 2],
    pub lod: f32,
    pub texture: u32,
}

/// Per-vertex attributes of a triangle, parallel to the `Prim` array (48 bytes): UV0 in
/// `xy`, UV1 in `zw` (texture coordinates), or a linear RGBA colour (COLOR_0), or a
/// tangent with its bitangent sign in `w`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PrimVec4s {
    pub v: [[f32; 4]; 3],
}

/// A light, 64 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Light {
    /// Point and spot lights: the position. Directional: the unit direction *towards*
    /// the light.
    pub position: [f32; 3],
    pub kind: u32,
    /// Colour × intensity. Point/spot: irradiance at distance d is `intensity / d²` (W/sr
    /// in render units). Directional: irradiance on a surface facing it.
    pub intensity: [f32; 3],
    /// Point/spot range (KHR_lights_punctual window); 0 = unlimited.
    pub range: f32,
    /// Spot: the unit direction the spot shines along.
    pub direction: [f32; 3],
    /// Spot: KHR_lights_punctual's `1 / max(0.001, cos(inner) − cos(outer))`.
    pub angle_scale: f32,
    /// Spot: `−cos(outer) · angle_scale`.
    pub angle_offset: f32,
    pub _pad: [f32; 3],
}

/// A light with area (soft shadows), 64 bytes: an emissive sphere, a quad light, or one
/// emissive triangle of a mesh (instanced ones in world space). Each is also geometry
/// in the BVH, so camera and mirror rays see it. One is chosen per light sample with
/// probability `pmf` (∝ its power), by binary search over the inclusive `cdf`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct AreaLight {
    /// Sphere: the centre. Quad, triangle: the corner `p0`.
    pub p0: [f32; 3],
    pub kind: u32,
    /// Quad, triangle: the edge `e1` (points `p0 + s·e1 + t·e2`).
    pub e1: [f32; 3],
    /// Sphere: the radius.
    pub radius: f32,
    /// Quad, triangle: the edge `e2`.
    pub e2: [f32; 3],
    /// Σ of `pmf` over this light and those before it (the last one is 1).
    pub cdf: f32,
    /// Emitted radiance (from both faces of quads and triangles, or from the front
    /// only with [`AREA_ONE_SIDED`]).
    pub radiance: [f32; 3],
    /// Probability of choosing this light for a sample.
    pub pmf: f32,
}

/// One ray of a ray set traced by `shaders/rays.comp` (the stability report), 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct QueryRay {
    pub origin: [f32; 3],
    pub tmax: f32,
    pub dir: [f32; 3],
    pub flags: u32,
}

/// What `shaders/rays.comp` found for a [`QueryRay`], 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct QueryHit {
    /// With [`QUERY_SPAWN`]: the spawn point; else zero.
    pub point: [f32; 3],
    /// Hit distance, or −1 for a miss.
    pub t: f32,
    /// With [`QUERY_SPAWN`]: the unit geometric normal facing the ray.
    pub normal: [f32; 3],
    /// The hit primitive (or plane), `u32::MAX` for a miss.
    pub index: u32,
}

/// Push constants of `trace.comp`: 128 bytes, exactly the minimum Vulkan guarantees.
///
/// The camera basis is pre-scaled on the host: `u_scaled = tan(fovx/2)·u`,
/// `v_scaled = tan(fovy/2)·v`, so the pinhole formula `α u + β v − w` becomes
/// `sx·u_scaled + sy·v_scaled − w` with `sx, sy ∈ [-1, 1]` (same product, done once).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PushConstants {
    pub eye: [f32; 3],
    pub width: u32,
    pub u_scaled: [f32; 3],
    pub height: u32,
    pub v_scaled: [f32; 3],
    pub spp: u32,
    pub w: [f32; 3],
    pub max_depth: u32,
    pub background: [f32; 3],
    /// Paths whose throughput (max channel) falls below this are not continued.
    pub min_throughput: f32,
    /// Tile rectangle in pixels: x, y, width, height.
    pub tile: [u32; 4],
    pub num_planes: u32,
    /// Area-light samples per shading point (`--light-samples`). The number of lights
    /// of each buffer is its length (`.length()` in GLSL): no push-constant room needed.
    pub light_samples: u32,
    /// Primitives in the BVH; 0 means "no BVH" (the node buffer is a placeholder).
    pub num_prims: u32,
    pub seed: u32,
    /// Slot of this tile in the ray-counter buffer.
    pub tile_index: u32,
    /// This dispatch traces samples `sample_offset .. sample_offset + sample_count` of
    /// each pixel (of `spp`), adding to what earlier passes left in the output.
    pub sample_offset: u32,
    pub sample_count: u32,
    /// `lights[..num_point_lights]` are point lights, the rest directional.
    pub num_point_lights: u32,
}

/// The auxiliary outputs of one pixel as `trace.comp` writes them (`shaders/lib/aov.glsl`,
/// its CPU twin `render::cpu::aov`), 64 bytes: what the pixel-centre camera ray's first
/// hit is. Positions and distances are in the flattened scene's coordinates;
/// `render::aov` maps them to the scene file's.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct AovTexel {
    /// The hit point (zero on a miss).
    pub position: [f32; 3],
    /// Distance of the hit along the camera's viewing axis, −w (+∞ on a miss).
    pub depth: f32,
    /// The unit shading normal (interpolated, normal-mapped), facing the ray (zero on
    /// a miss).
    pub normal: [f32; 3],
    /// Distance of the hit along the ray (+∞ on a miss).
    pub distance: f32,
    /// The material's base colour at the hit (textures, vertex colours; zero on a miss).
    pub albedo: [f32; 3],
    /// The hit's object id (see [`Prim::object`]); 0 on a miss.
    pub instance: u32,
    /// Material index + 1; 0 on a miss.
    pub material: u32,
    pub _pad: [u32; 3],
}

/// Ray counters the shader accumulates (one atomic add per invocation), 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct RayCounters {
    pub primary: u32,
    pub shadow: u32,
    pub secondary: u32,
    /// Reflection/refraction children dropped because the path stack was full (only
    /// possible when `max_depth` exceeds the stack cap of 64; see `render::MAX_STACK`).
    pub dropped: u32,
    /// Invocations whose loop-limit probe came up short: their loops were cut off by
    /// the driver (see `render::gpu`), so the tile must be rendered again.
    pub truncated: u32,
    /// High 32 bits of `primary`, `shadow`, `secondary`: the shader carries into them
    /// when a low word wraps, so counts are exact to 2⁶⁴.
    pub high: [u32; 3],
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn sizes_are_the_documented_ones() {
        assert_eq!(std::mem::size_of::<BvhNode>(), 32);
        assert_eq!(std::mem::size_of::<WideNode>(), 128);
        assert_eq!(std::mem::size_of::<Prim>(), 48);
        assert_eq!(std::mem::size_of::<PrimNormals>(), 48);
        assert_eq!(std::mem::size_of::<Plane>(), 32);
        assert_eq!(std::mem::size_of::<Material>(), 128);
        assert_eq!(std::mem::size_of::<MaterialMaps>(), 256);
        assert_eq!(std::mem::size_of::<AreaLight>(), 64);
        assert_eq!(std::mem::size_of::<QueryRay>(), 32);
        assert_eq!(std::mem::size_of::<QueryHit>(), 32);
        assert_eq!(std::mem::size_of::<Light>(), 64);
        assert_eq!(std::mem::size_of::<Instance>(), 112);
        assert_eq!(std::mem::size_of::<PushConstants>(), 128);
        assert_eq!(std::mem::size_of::<RayCounters>(), 32);
        assert_eq!(std::mem::size_of::<AovTexel>(), 64);
    }
}
