//! From a scene's feature set to the shader's specialization constants
//! (`shaders/lib/features.glsl`): what the driver compiles in, and what it leaves out.
use serde::{Serialize, Serializer};

use super::{RenderSettings, MAX_STACK};
use crate::scene::features::SceneFeatures;

/// The values of trace.comp's specialization constants, except the workgroup size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Specialization {
    /// Path-stack entries (constant 0): pending glass refractions. Only glass splits a
    /// path, so without glass no entry is ever pushed and the stack is compiled out.
    pub stack_size: u32,
    pub triangles: bool,
    pub spheres: bool,
    pub planes: bool,
    pub vertex_normals: bool,
    pub lambert: bool,
    pub blinn_phong: bool,
    pub emission: bool,
    pub metal: bool,
    pub coat: bool,
    pub glass: bool,
    pub point_lights: bool,
    pub directional_lights: bool,
    /// Jittered sample positions (spp > 1); one sample goes through the pixel centre.
    pub jitter: bool,
    /// Fetch BVH nodes / primitives through uniform-buffer views (constants 16, 17):
    /// a device property (see `render::gpu::uniform_fetch`), not a scene feature.
    pub uniform_nodes: bool,
    pub uniform_prims: bool,
    /// Orthographic camera (constant 18): the camera model is chosen at compile time;
    /// `GpuRenderer` sets it from the scene for the full pipeline too.
    pub orthographic: bool,
    /// Spot-cone falloff (19) and range windows (20) of positional lights.
    pub spot_lights: bool,
    pub light_range: bool,
    /// Instanced meshes: the bottom-level traversal (constant 21).
    pub instances: bool,
    /// Beer–Lambert absorption inside glass (constant 22).
    pub volume: bool,
    /// The lobes of the other direct-light models (23–25), the Fresnel modes (26–28)
    /// and lights with area (29).
    pub phong: bool,
    pub cook_torrance: bool,
    pub ggx: bool,
    pub fresnel_schlick: bool,
    pub fresnel_dielectric: bool,
    pub fresnel_conductor: bool,
    pub area_lights: bool,
    /// Array sizes of set 1 (constants 30, 31): the scene's textures and samplers.
    /// Sizes, not switches, so `GpuRenderer` sets them from the scene for the full
    /// pipeline too.
    pub textures: u32,
    pub samplers: u32,
    /// Which sampler each texture is read with (constants [`SAMPLER_OF_TEXTURE_ID`] + k):
    /// scene data like the array sizes, set by `GpuRenderer` for every pipeline.
    pub texture_samplers: TextureSamplers,
    /// Per-hit material evaluation (32), normal maps (33), alpha cut-outs in traversal
    /// (34), vertex colours (35).
    pub material_maps: bool,
    pub normal_maps: bool,
    pub alpha_mask: bool,
    pub vertex_colors: bool,
    /// Back-face culling of single-sided materials in traversal (36).
    pub back_face_culling: bool,
    /// Auxiliary outputs (37; `render::aov`): a choice of the render, not of the scene,
    /// so off in [`for_scene`](Self::for_scene) and [`full`](Self::full) alike; the
    /// renderer turns it on for a frame that asks for AOVs.
    pub aovs: bool,
}

/// Texture sites of `texture_lookup` (shaders/lib/textures.glsl, which has the same
/// number): one `case` per texture index, each with constant descriptor indices, because
/// without shaderSampledImageArrayDynamicIndexing (lavapipe lacks it) Vulkan allows
/// nothing else. A scene with more textures is refused. 128 is lavapipe's
/// maxPerStageDescriptorSampledImages; more sites would only make the shader larger.
/// (The renderer also has builds of trace.comp with fewer sites, faster to create a
/// pipeline from: `render::gpu::TRACE_MODULES`.)
pub const TEXTURE_SITES: usize = 128;

/// The `constant_id` of `SAMPLER_OF_TEXTURE_0`, the sampler of texture 0; texture k's
/// is this + k, up to [`TEXTURE_SITES`]. A range of its own, clear of the feature
/// constants (0..=36) so that those can grow.
pub const SAMPLER_OF_TEXTURE_ID: u32 = 64;

/// Per texture site, the index of the sampler its texture is read with (0 beyond the
/// scene's textures). A fixed array so that [`Specialization`] stays `Copy` and can key
/// the pipeline map; serialised as the list of the scene's textures only.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct TextureSamplers {
    len: usize,
    of: [u32; TEXTURE_SITES],
}

impl Default for TextureSamplers {
    fn default() -> Self {
        TextureSamplers {
            len: 0,
            of: [0; TEXTURE_SITES],
        }
    }
}

impl TextureSamplers {
    /// From each texture's sampler index, in texture order. Textures beyond
    /// [`TEXTURE_SITES`] have no site and are left out here (the renderer refuses such a
    /// scene before it builds a pipeline).
    pub fn new(samplers: impl IntoIterator<Item = u32>) -> TextureSamplers {
        let mut t = TextureSamplers::default();
        for (slot, s) in t.of.iter_mut().zip(samplers) {
            *slot = s;
            t.len += 1;
        }
        t
    }

    /// The sampler of each of the scene's textures, in order.
    pub fn as_slice(&self) -> &[u32] {
        &self.of[..self.len]
    }
}

impl std::fmt::Debug for TextureSamplers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.as_slice().fmt(f)
    }
}

impl Serialize for TextureSamplers {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

/// Path-stack entries for glass at `max_depth`: a depth-first walk keeps at most one
/// pending refraction per level.
pub fn stack_size(max_depth: u32) -> u32 {
    max_depth.min(MAX_STACK)
}

impl Specialization {
    /// The pipeline for exactly this scene and these settings.
    pub fn for_scene(f: &SceneFeatures, s: &RenderSettings) -> Specialization {
        // Secondary rays exist only below max_depth; at depth 0 the reflection code is dead.
        let bounces = f.chain_depth(s.max_depth) > 0;
        Specialization {
            stack_size: if f.glass && bounces {
                stack_size(s.max_depth)
            } else {
                0
            },
            triangles: f.triangles,
            spheres: f.spheres,
            planes: f.planes,
            vertex_normals: f.vertex_normals && f.triangles,
            lambert: f.lambert,
            blinn_phong: f.blinn_phong,
            emission: f.emission,
            metal: f.metal && bounces,
            // Coats also weight their diffuse base by 1 − F, at any depth.
            coat: f.coat,
            glass: f.glass && bounces,
            point_lights: f.point_lights + f.spot_lights > 0,
            directional_lights: f.directional_lights > 0,
            jitter: s.spp > 1,
            uniform_nodes: false,
            uniform_prims: false,
            orthographic: f.orthographic,
            spot_lights: f.spot_lights > 0,
            light_range: f.light_range,
            instances: f.instances,
            volume: f.volume,
            phong: f.phong,
            cook_torrance: f.cook_torrance,
            ggx: f.ggx,
            fresnel_schlick: f.fresnel_schlick,
            fresnel_dielectric: f.fresnel_dielectric,
            fresnel_conductor: f.fresnel_conductor,
            area_lights: f.area_lights,
            textures: f.textures,
            samplers: f.samplers,
            // Which sampler each texture uses is not a feature: `GpuRenderer` sets it
            // from the scene's textures.
            texture_samplers: TextureSamplers::default(),
            material_maps: f.material_maps,
            // (Normal maps also need textures: the shader tests TEXTURE_COUNT itself.)
            normal_maps: f.normal_maps,
            alpha_mask: f.alpha_mask,
            vertex_colors: f.vertex_colors && f.material_maps,
            back_face_culling: f.back_face_culling && f.triangles,
            aovs: false,
        }
    }

    /// Everything compiled in: correct for any scene.
    pub fn full(s: &RenderSettings) -> Specialization {
        let mut f = Self::for_scene(&SceneFeatures::all(), s);
        f.stack_size = stack_size(s.max_depth);
        f.jitter = true;
        f
    }

    /// The constants as (`constant_id`, value) pairs, with the workgroup size as ids 1
    /// and 2 and each texture site's sampler from [`SAMPLER_OF_TEXTURE_ID`] on. Every
    /// site gets a value, used or not, so the list has one length for all scenes.
    pub fn constants(&self, group: [u32; 2]) -> Vec<(u32, u32)> {
        let b = |x: bool| x as u32;
        let features = [
            self.stack_size,
            group[0],
            group[1],
            b(self.triangles),
            b(self.spheres),
            b(self.planes),
            b(self.vertex_normals),
            b(self.lambert),
            b(self.blinn_phong),
            b(self.emission),
            b(self.metal),
            b(self.coat),
            b(self.glass),
            b(self.point_lights),
            b(self.directional_lights),
            b(self.jitter),
            b(self.uniform_nodes),
            b(self.uniform_prims),
            b(self.orthographic),
            b(self.spot_lights),
            b(self.light_range),
            b(self.instances),
            b(self.volume),
            b(self.phong),
            b(self.cook_torrance),
            b(self.ggx),
            b(self.fresnel_schlick),
            b(self.fresnel_dielectric),
            b(self.fresnel_conductor),
            b(self.area_lights),
            self.textures,
            self.samplers,
            b(self.material_maps),
            b(self.normal_maps),
            b(self.alpha_mask),
            b(self.vertex_colors),
            b(self.back_face_culling),
            b(self.aovs),
        ];
        let samplers = self.texture_samplers.of.iter().enumerate();
        (0u32..)
            .zip(features)
            .chain(samplers.map(|(k, &s)| (SAMPLER_OF_TEXTURE_ID + k as u32, s)))
            .collect()
    }

    /// Code paths compiled out, in words.
    pub fn left_out(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut skip = |on: bool, what: &str| {
            if !on {
                out.push(what.to_string())
            }
        };
        skip(self.triangles, "triangle intersection");
        skip(self.instances, "instance (bottom-level BVH) traversal");
        skip(self.spheres, "sphere intersection");
        skip(self.planes, "plane tests");
        skip(
            self.vertex_normals,
            "vertex-normal interpolation (and its buffer)",
        );
        skip(self.lambert, "Lambert term");
        skip(self.blinn_phong, "Blinn-Phong lobe");
        skip(self.phong, "Phong lobe");
        skip(self.cook_torrance, "Cook-Torrance lobe");
        skip(self.ggx, "GGX lobe");
        skip(self.fresnel_schlick, "Schlick Fresnel");
        skip(self.fresnel_dielectric, "dielectric Fresnel of lobes");
        skip(self.fresnel_conductor, "conductor Fresnel");
        skip(self.area_lights, "area-light sampling");
        skip(self.emission, "emission");
        skip(self.metal, "metal reflection rays");
        skip(self.coat, "coat Fresnel reflection");
        skip(self.glass, "glass refraction");
        skip(self.volume, "glass absorption");
        skip(self.stack_size > 0, "path stack");
        skip(self.point_lights, "point/spot-light loop");
        skip(self.spot_lights, "spot cones");
        skip(self.light_range, "light range windows");
        skip(self.directional_lights, "directional-light loop");
        skip(self.jitter, "sample jitter (1 spp: pixel centres)");
        skip(
            self.material_maps,
            "material maps (textures, vertex colours)",
        );
        skip(self.normal_maps, "normal mapping");
        skip(self.alpha_mask, "alpha cut-out tests");
        skip(self.vertex_colors, "vertex colours");
        skip(self.back_face_culling, "back-face culling");
        skip(self.aovs, "auxiliary outputs (AOVs)");
        out
    }
}
