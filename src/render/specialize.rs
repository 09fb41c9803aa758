//! From a scene's feature set to the shader's specialization constants (the table in
//! `src/interface_table.rs`, declared in GLSL by the generated
//! `shaders/lib/interface.glsl`): what the driver compiles in, and what it leaves out.
use serde::{Serialize, Serializer};

use super::{Integrator, RenderSettings, MAX_STACK};
use crate::interface::WORKGROUP_SIZE_IDS;
use crate::scene::features::SceneFeatures;

/// Defines [`Specialization`] from the rows of `spec_constants!` (src/interface_table.rs):
/// one field per constant, with the table's docs, and the table's values in id order.
macro_rules! define_specialization {
    ($($(#[doc = $doc:literal])* $id:literal $field:ident : $ty:ident = $default:literal,
       $glsl:ident, $left_out:literal;)*) => {
        /// The values of the kernels' specialization constants, except the workgroup
        /// size: one field per row of the table in `src/interface_table.rs`.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
        pub struct Specialization {
            $($(#[doc = $doc])* #[doc = concat!("\n\nConstant ", $id, ", `", stringify!($glsl), "`.")] pub $field: $ty,)*
            /// Which sampler each texture is read with (constants [`SAMPLER_OF_TEXTURE_ID`] + k):
            /// scene data like the array sizes, set by `GpuRenderer` for every pipeline.
            pub texture_samplers: TextureSamplers,
        }

        /// Each constant of the table: (`constant_id`, GLSL name, what a 0 or false leaves
        /// out; "" for nothing).
        pub const SPEC_CONSTANTS: &[(u32, &str, &str)] = &[$(($id, stringify!($glsl), $left_out)),*];

        impl Specialization {
            /// The table's constants as (`constant_id`, value), in the table's order.
            fn table_values(&self) -> Vec<(u32, u32)> {
                vec![$(($id, u32::from(self.$field))),*]
            }
        }
    };
}
crate::interface::spec_constants!(define_specialization);

/// Texture sites of `texture_lookup` (shaders/lib/textures.glsl): one `case` per texture
/// index, each with constant descriptor indices, because without
/// shaderSampledImageArrayDynamicIndexing (lavapipe lacks it) Vulkan allows nothing
/// else. A scene with more textures is refused. (The renderer also has builds of
/// trace.comp with fewer sites, faster to create a pipeline from:
/// `render::gpu::TRACE_MODULES`.)
pub use crate::interface::TEXTURE_SITES;

pub use crate::interface::SAMPLER_OF_TEXTURE_ID;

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
        // A path tracer bounces off every surface, so it keeps the mirror and glass
        // code whenever it bounces at all, and needs no stack.
        let path = s.integrator == Integrator::Path;
        let bounces = if path {
            s.max_depth > 0
        } else {
            f.chain_depth(s.max_depth) > 0
        };
        Specialization {
            stack_size: if f.glass && bounces && !path {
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
            texel_nodes: false,
            texel_prims: false,
            texel_scene: false,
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
            path_tracing: path,
            // The scene's layout and its trees' stack need, not features: `GpuRenderer`
            // sets them.
            wide_bvh: false,
            bvh_stack: crate::interface::BVH_STACK_SIZE,
            // A property of a ray set, not of the scene: `GpuRenderer` sets it from the
            // rays where the ray-set kernel runs with the scene's specialisation.
            spawn_queries: true,
            parallel_rays: true,
        }
    }

    /// Everything compiled in: correct for any scene.
    pub fn full(s: &RenderSettings) -> Specialization {
        let mut f = Self::for_scene(&SceneFeatures::all(), s);
        if s.integrator == Integrator::Whitted {
            f.stack_size = stack_size(s.max_depth);
        }
        f.jitter = true;
        f
    }

    /// The constants as (`constant_id`, value) pairs: the table's, the workgroup size
    /// (ids [`WORKGROUP_SIZE_IDS`]) and each texture site's sampler from
    /// [`SAMPLER_OF_TEXTURE_ID`] on. Every site gets a value, used or not, so the list
    /// has one length for all scenes.
    pub fn constants(&self, group: [u32; 2]) -> Vec<(u32, u32)> {
        let mut c = self.table_values();
        c.extend(WORKGROUP_SIZE_IDS.into_iter().zip(group));
        c.sort_by_key(|&(id, _)| id);
        let samplers = self.texture_samplers.of.iter().enumerate();
        c.extend(samplers.map(|(k, &s)| (SAMPLER_OF_TEXTURE_ID + k as u32, s)));
        c
    }

    /// The value of the table's constant named `glsl_name` (`TEXTURE_COUNT`, …).
    pub fn value(&self, glsl_name: &str) -> Option<u32> {
        SPEC_CONSTANTS
            .iter()
            .zip(self.table_values())
            .find(|(c, _)| c.1 == glsl_name)
            .map(|(_, (_, value))| value)
    }

    /// Code paths compiled out, in words: the table's entries whose constant is 0 or
    /// false.
    pub fn left_out(&self) -> Vec<String> {
        SPEC_CONSTANTS
            .iter()
            .zip(self.table_values())
            .filter(|&(&(_, _, what), (_, value))| value == 0 && !what.is_empty())
            .map(|(&(_, _, what), _)| what.to_string())
            .collect()
    }
}
