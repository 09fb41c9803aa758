// The shader interface, written once: the integer and float constants the host and the
// shaders share, the specialization constants, and the descriptor bindings of every
// kernel. Nothing but data (and the macros that carry it) lives here, because build.rs
// `include!`s this file too: it generates `shaders/lib/interface.glsl` from these tables
// (see `src/interface.rs` for the host's side and `tests/interface.rs` for the check of
// every compiled kernel against them). Adding a feature constant or a buffer touches one
// list below.
//
// (No inner `//!` docs here: an `include!`d file cannot carry them.)

/// Defines each constant as a Rust `pub const` and lists them all, by name, for the
/// GLSL generator. `u32` ones become `const uint`, `f32` ones `const float` (written so
/// that they read back to the same bits).
macro_rules! shared_constants {
    (
        u32 { $($(#[doc = $udoc:literal])* $uname:ident = $uvalue:expr;)* }
        f32 { $($(#[doc = $fdoc:literal])* $fname:ident = $fvalue:expr;)* }
    ) => {
        $($(#[doc = $udoc])* pub const $uname: u32 = $uvalue;)*
        $($(#[doc = $fdoc])* pub const $fname: f32 = $fvalue;)*
        /// Every shared `u32` constant, by its name in both languages.
        pub const UINT_CONSTANTS: &[(&str, u32)] = &[$((stringify!($uname), $uname)),*];
        /// Every shared `f32` constant, by its name in both languages.
        pub const FLOAT_CONSTANTS: &[(&str, f32)] = &[$((stringify!($fname), $fname)),*];
    };
}

shared_constants! {
    u32 {
        /// Primitive kinds stored in `Prim::kind`.
        PRIM_TRIANGLE = 0;
        PRIM_SPHERE = 1;
        /// A top-level BVH leaf entry standing for an instance: `material` holds the
        /// instance index into the instance buffer.
        PRIM_INSTANCE = 2;

        /// Material kinds stored in `Material::kind`.
        /// Diffuse + the material's specular lobe for direct light; no reflection ray.
        MAT_DIFFUSE = 0;
        /// Mirror: reflection weighted by `reflectance · base_color`; its lobe adds the
        /// highlights of point and directional lights. With a Fresnel mode the reflection is
        /// weighted by `reflectance · F(cos θ)` instead and `base_color` is a diffuse part
        /// under it (glTF's smooth metallic-roughness: `baseColor·(1 − metallic)`).
        MAT_METAL = 1;
        /// Diffuse base under a clear dielectric coat: reflection weighted by Fresnel(ior).
        MAT_COAT = 2;
        /// Glass: Fresnel splits reflection and refraction (tinted by `base_color`).
        MAT_GLASS = 3;

        /// Reflectance models for direct light, stored in `Material::model`. Every model is
        /// `f_r = k_d/π · (1 − F) + lobe`, the lobe weighted by `F` (see `Material::fresnel`;
        /// without a Fresnel mode `F = k_s` and the diffuse term is not reduced). The formulas
        /// are in `shaders/lib/brdf.glsl` and, in f64 with their checks, in `src/brdf.rs`.
        /// Blinn-Phong `k_s⟨n,h⟩ᵐ` (the unnormalised textbook form; the default model).
        MODEL_BLINN_PHONG = 0;
        /// Phong `k_s⟨v,r_l⟩ⁿ/⟨n,l⟩` (the asymmetric textbook form).
        MODEL_PHONG = 1;
        /// Cook–Torrance: Beckmann `D` (RMS slope `m = roughness`), V-cavity `G`, `/(4⟨n,l⟩⟨n,v⟩)`.
        MODEL_COOK_TORRANCE = 2;
        /// GGX / Trowbridge–Reitz `D` (`α = roughness`) with height-correlated Smith visibility.
        MODEL_GGX = 3;

        /// Fresnel modes stored in `Material::fresnel`.
        /// No Fresnel: the lobe is weighted by `specular` as given.
        FRESNEL_NONE = 0;
        /// Schlick's approximation with `F₀ = specular`.
        FRESNEL_SCHLICK = 1;
        /// Exact unpolarised dielectric Fresnel of `ior` (times `specular` as a tint).
        FRESNEL_DIELECTRIC = 2;
        /// Exact conductor Fresnel of the complex IOR `conductor_n + i·conductor_k` per RGB
        /// channel (times `specular` as a tint).
        FRESNEL_CONDUCTOR = 3;

        /// How a `MaterialMaps` record turns its inputs into the `Material` fields.
        /// glTF metallic-roughness: base, metallic and roughness build the Appendix-B
        /// material (`scene::gltf::material::metallic_roughness`, mirrored in the shader).
        MAPS_METALLIC_ROUGHNESS = 0;
        /// KHR_materials_unlit: the base colour is the emission.
        MAPS_UNLIT = 1;
        /// Glass (KHR_materials_transmission): the base colour tints the refraction.
        MAPS_GLASS = 2;

        /// Light kinds stored in `Light::kind`.
        LIGHT_POINT = 0;
        LIGHT_DIRECTIONAL = 1;
        LIGHT_SPOT = 2;

        /// Area-light shapes stored in `AreaLight::kind` (`kind & AREA_SHAPE`).
        AREA_SPHERE = 0;
        AREA_QUAD = 1;
        AREA_TRIANGLE = 2;
        AREA_SHAPE = 3;
        /// Flag in `AreaLight::kind` of a quad or triangle whose material is single-sided:
        /// only its front face (the side `e1 × e2` points to, glTF's counter-clockwise side)
        /// emits, as only its front is there for rays. Without it both faces emit. Spheres
        /// emit outwards: a point inside one is not lit by it.
        AREA_ONE_SIDED = 4;

        /// `QueryRay::flags`: stop at the first hit (a shadow ray).
        QUERY_ANY_HIT = 1;
        /// `QueryRay::flags`: also report the renderer's spawn point at the hit (the surface
        /// point moved past its error bound along the geometric normal facing the ray).
        QUERY_SPAWN = 2;
        /// Rays of a set each invocation of `shaders/rays.comp` takes (at most 32: one bit
        /// each in a word): it answers those that miss the scene's box first, then traces
        /// the others one after another. As many invocations share a block of its square
        /// of consecutive rays, one ray of each row and column each (`ray_of`). Eight: a
        /// block is then a view set's tile of 8 × 8.
        RAYS_PER_INVOCATION = 8;

        /// Entries of the BVH traversal stack (shaders/lib/bvh.glsl,
        /// src/render/cpu/traverse.rs). The builder caps leaves at depth
        /// `BVH_STACK_SIZE − 1` (`bvh::build::MAX_DEPTH` is this), and near-child-first
        /// traversal pushes at most one node per level, so the stack never overflows.
        BVH_STACK_SIZE = 64;
        /// A wide traversal's stack entry for a leaf (lib/bvh_wide_loop.glsl,
        /// `traverse_wide`): the leaf's primitive count shifted left by this, over the
        /// index of its first primitive; an interior node's entry is its index (count 0).
        /// A wide tree with a leaf that does not fit (16 or more primitives, or a first
        /// primitive from 2²⁸ on) is not used (`FlatScene::set_bvh`).
        WIDE_LEAF_SHIFT = 28;
        /// `Hit::index` (and `QueryHit::index`) of a ray that hit nothing.
        NO_HIT = 0xffff_ffff;
        /// `Hit::kind` of a plane hit (primitives use `PRIM_TRIANGLE` / `PRIM_SPHERE`).
        HIT_PLANE = 2;
        /// `Hit::instance` of a hit outside any instance.
        NO_INSTANCE = 0xffff_ffff;

        /// The path tracer's Russian roulette applies from this bounce on (the first
        /// bounces are always taken: most of the indirect light is there).
        ROULETTE_DEPTH = 3;
    }
    f32 {
        /// γₙ = nε/(1 − nε) for ε = 2⁻²⁴, times (1 + 2ε) to round up: the classic bound
        /// on n roundings, used by the intersection tests' error bounds
        /// (shaders/lib/intersect.glsl). The CPU reference derives its own from its float
        /// type (src/render/cpu/intersect.rs); in f32 they are these.
        GAMMA_2 = 1.1920932e-7;
        GAMMA_3 = 1.7881399e-7;
        GAMMA_5 = 2.9802334e-7;
        GAMMA_7 = 4.1723274e-7;
        /// 1 + 2γ₃ rounded up: 1 + 6ε/(1 − 3ε) = 1.00000036 (the next float above it),
        /// the slab test's margin on its exit distance (Ize 2013).
        ROBUST_EXIT = 1.0000004;

        /// The smallest microfacet width: below it `D` is a spike no point light can
        /// sample (at α = 10⁻³ its peak is already 1/(πα²) ≈ 3·10⁵ sr⁻¹, and α² = 10⁻⁶
        /// still keeps 2 digits of the `α²⟨n,h⟩² + |n×h|²` denominator in f32).
        /// Materials below are clamped on load, and smooth surfaces get their mirror
        /// image from a reflection ray instead.
        MIN_ROUGHNESS = 1e-3;
        /// glTF roughness below which a metallic-roughness surface also traces a
        /// Fresnel-weighted mirror ray; its weight fades from F at roughness 0 to 0 here,
        /// where the GGX lobe alone carries the reflection
        /// (`scene::gltf::material::metallic_roughness`, mirrored in shaders/lib/maps.glsl).
        SMOOTH_ROUGHNESS = 0.25;
        /// Texture coordinates are clamped to ±2²⁴: beyond it an f32 coordinate has no
        /// fractional bits left, so every texel of a repeating texture falls on the same
        /// spot, and coordinate × size stays finite.
        MAX_UV = 16777216.0;
    }
}

/// The number of texture sites of each build of trace.comp, fewest first; the last,
/// the most, is `trace.spv`, the others `trace_<n>_sites.spv` (build.rs compiles one
/// per entry, with `TEXTURE_SITES` defined, and lists them as
/// `render::gpu::TRACE_MODULES`). A texture site is one `case` of `texture_lookup`
/// (shaders/lib/textures.glsl) with constant descriptor indices: a driver workaround
/// (`render::workarounds::trace_module`). The most is lavapipe's
/// maxPerStageDescriptorSampledImages, 128: more would only make the shader larger.
pub const TEXTURE_SITE_BUILDS: [usize; 3] = [0, 16, 128];

/// The most textures a scene can have: the texture sites of the largest build.
pub const TEXTURE_SITES: usize = TEXTURE_SITE_BUILDS[TEXTURE_SITE_BUILDS.len() - 1];

/// The `constant_id` of `SAMPLER_OF_TEXTURE_0`, the sampler of texture 0; texture k's
/// is this + k, up to [`TEXTURE_SITES`]. A range of its own, clear of the feature
/// constants below so that those can grow.
pub const SAMPLER_OF_TEXTURE_ID: u32 = 64;

/// The `constant_id`s of the workgroup size (x, y) every kernel declares with
/// `local_size_x_id` / `local_size_y_id`.
pub const WORKGROUP_SIZE_IDS: [u32; 2] = [1, 2];

/// The specialization constants, one row each:
/// `id field: type = default, GLSL_NAME, "what 0 or false leaves out"` ("" when a 0 leaves
/// nothing out). `field` is the field of `render::specialize::Specialization`; the
/// default is the GLSL one (the "full" pipeline, correct for any scene). Calls
/// `$then!` with the rows, so each user turns them into what it needs: build.rs into
/// GLSL declarations, `render::specialize` into the `Specialization` struct, its
/// `constants` and its `left_out`.
macro_rules! spec_constants {
    ($then:ident) => {
        $then! {
            /// Path-stack entries: pending glass refractions. Only glass splits a path, so
            /// without glass no entry is ever pushed and the stack is compiled out.
            0 stack_size: u32 = 5, STACK_SIZE, "path stack";
            3 triangles: bool = true, HAS_TRIANGLES, "triangle intersection";
            4 spheres: bool = true, HAS_SPHERES, "sphere intersection";
            5 planes: bool = true, HAS_PLANES, "plane tests";
            6 vertex_normals: bool = true, HAS_VERTEX_NORMALS, "vertex-normal interpolation (and its buffer)";
            7 lambert: bool = true, HAS_LAMBERT, "Lambert term";
            8 blinn_phong: bool = true, HAS_BLINN_PHONG, "Blinn-Phong lobe";
            9 emission: bool = true, HAS_EMISSION, "emission";
            10 metal: bool = true, HAS_METAL, "metal reflection rays";
            11 coat: bool = true, HAS_COAT, "coat Fresnel reflection";
            12 glass: bool = true, HAS_GLASS, "glass refraction";
            /// Point or spot lights.
            13 point_lights: bool = true, HAS_POINT_LIGHTS, "point/spot-light loop";
            14 directional_lights: bool = true, HAS_DIRECTIONAL_LIGHTS, "directional-light loop";
            /// Jittered sample positions (spp > 1); one sample goes through the pixel centre.
            15 jitter: bool = true, JITTER, "sample jitter (1 spp: pixel centres)";
            /// Fetch BVH nodes / primitives through texel-buffer views (bindings 8, 9)
            /// instead of storage buffers: a device property (see
            /// `render::workarounds::texel_fetch`), not a scene feature.
            16 texel_nodes: bool = false, TEXEL_NODES, "";
            17 texel_prims: bool = false, TEXEL_PRIMS, "";
            /// Orthographic camera (parallel rays) rather than a pinhole: the camera model
            /// is chosen at compile time; `GpuRenderer` sets it from the scene for the full
            /// pipeline too.
            18 orthographic: bool = false, ORTHOGRAPHIC, "";
            /// Spot-cone falloff of positional lights.
            19 spot_lights: bool = true, HAS_SPOT_LIGHTS, "spot cones";
            /// Range windows of positional lights.
            20 light_range: bool = true, HAS_LIGHT_RANGE, "light range windows";
            /// Instanced meshes: the bottom-level traversal of a two-level BVH.
            21 instances: bool = true, HAS_INSTANCES, "instance (bottom-level BVH) traversal";
            /// Beer–Lambert absorption inside (coloured) glass.
            22 volume: bool = true, HAS_VOLUME, "glass absorption";
            /// The lobes of the direct-light models beyond Blinn-Phong (lib/brdf.glsl).
            23 phong: bool = true, HAS_PHONG, "Phong lobe";
            24 cook_torrance: bool = true, HAS_COOK_TORRANCE, "Cook-Torrance lobe";
            25 ggx: bool = true, HAS_GGX, "GGX lobe";
            /// The Fresnel modes of the lobe.
            26 fresnel_schlick: bool = true, HAS_FRESNEL_SCHLICK, "Schlick Fresnel";
            27 fresnel_dielectric: bool = true, HAS_FRESNEL_DIELECTRIC, "dielectric Fresnel of lobes";
            28 fresnel_conductor: bool = true, HAS_FRESNEL_CONDUCTOR, "conductor Fresnel";
            /// Lights with area (lib/area_lights.glsl).
            29 area_lights: bool = true, HAS_AREA_LIGHTS, "area-light sampling";
            /// Array sizes of set 1: the scene's textures and samplers. Sizes, not
            /// switches, so `GpuRenderer` sets them from the scene for the full pipeline
            /// too.
            30 textures: u32 = 0, TEXTURE_COUNT, "";
            31 samplers: u32 = 0, SAMPLER_COUNT, "";
            /// Per-hit material evaluation (lib/maps.glsl).
            32 material_maps: bool = true, HAS_MATERIAL_MAPS, "material maps (textures, vertex colours)";
            33 normal_maps: bool = true, HAS_NORMAL_MAPS, "normal mapping";
            /// Alpha cut-outs tested in traversal.
            34 alpha_mask: bool = true, HAS_ALPHA_MASK, "alpha cut-out tests";
            35 vertex_colors: bool = true, HAS_VERTEX_COLORS, "vertex colours";
            /// Back-face culling of single-sided materials in traversal (glTF doubleSided
            /// false).
            36 back_face_culling: bool = true, HAS_BACK_FACE_CULLING, "back-face culling";
            /// Auxiliary outputs (lib/aov.glsl; `render::aov`): the pixel-centre camera
            /// ray's first hit written to binding 18. A choice of the render, not of the
            /// scene, so off unless a render asks for AOVs.
            37 aovs: bool = false, AOVS, "auxiliary outputs (AOVs)";
            /// The integrator: path tracing (lib/path.glsl) rather than Whitted's tree
            /// (`trace_path` of lib/shade.glsl). A choice of the render, like `AOVS`.
            38 path_tracing: bool = false, PATH_TRACING, "";
            /// The node buffer holds the wide BVH (4-child `WideNode`s, traversed by
            /// `trace_wide` in lib/bvh.glsl) rather than the binary one: the flattened
            /// scene's layout (`FlatScene::bvh_layout`), which `GpuRenderer` sets for the
            /// full pipeline too.
            39 wide_bvh: bool = false, WIDE_BVH, "";
            /// Entries of the BVH traversal stack this scene's trees can need
            /// (`FlatScene::traversal_stack`; at most `BVH_STACK_SIZE`, which the full
            /// pipeline keeps). Drivers that lower a dynamically indexed private array to
            /// code whose cost grows with its length (llvmpipe) trace faster with the
            /// smaller stack; GPUs spend fewer registers or less local memory on it.
            40 bvh_stack: u32 = 64, BVH_STACK, "";
            /// Fetch the other scene buffers of set 0 (normals, materials, lights,
            /// instances, area lights, planes) through texel-buffer views (bindings
            /// 12–17), as `texel_nodes` does the nodes: `render::workarounds::texel_fetch`.
            /// rays.comp reads its ray set through one too (binding 20).
            41 texel_scene: bool = false, TEXEL_SCENE, "";
            /// Some ray of the set asks for its spawn point (`QUERY_SPAWN`): a property of
            /// the ray set `shaders/rays.comp` traces, set from its rays (renders ignore
            /// it). Without it the spawn point's code is compiled out, which llvmpipe
            /// would otherwise run, under a lane mask, after every ray it traces.
            42 spawn_queries: bool = true, SPAWN_QUERIES, "";
            /// Some ray of the set runs parallel to an axis (a direction component below
            /// 2^-80, where `safe_inverse` clamps): a property of the ray set
            /// `shaders/rays.comp` traces, set from its rays (renders keep it, as their
            /// rays are not known in advance). Only such a ray needs the slab test to ask
            /// whether its origin lies within a slab; without it those comparisons, six
            /// per box, are compiled out, and on llvmpipe they cost 4-6 % of a traversal.
            43 parallel_rays: bool = true, PARALLEL_RAYS, "";
        }
    };
}
pub(crate) use spec_constants;

/// The library functions `shaders/probe.comp` can call for the parity test
/// (tests/parity.rs), one row each: `Variant = number, GLSL_NAME;`. The host's
/// `render::probe::Func` and the kernel's `P_*` constants (generated into
/// interface.glsl under `PROBE_FUNCTIONS`) both come from here. Calls `$then!` with
/// the rows.
macro_rules! probe_functions {
    ($then:ident) => {
        $then! {
            PcgHash = 0, P_PCG_HASH;
            Random01 = 1, P_RANDOM01;
            FresnelDielectric = 2, P_FRESNEL_DIELECTRIC;
            FresnelSchlick = 3, P_FRESNEL_SCHLICK;
            FresnelConductor = 4, P_FRESNEL_CONDUCTOR;
            FresnelTerm = 5, P_FRESNEL_TERM;
            Power = 6, P_POWER;
            BeckmannD = 7, P_BECKMANN_D;
            GgxD = 8, P_GGX_D;
            GgxVisibility = 9, P_GGX_VISIBILITY;
            BrdfCos = 10, P_BRDF_COS;
            Basis = 11, P_BASIS;
            ChooseAreaLight = 12, P_CHOOSE_AREA_LIGHT;
            SampleAreaLight = 13, P_SAMPLE_AREA_LIGHT;
            PositionalIrradiance = 14, P_POSITIONAL_IRRADIANCE;
            OffsetRay = 15, P_OFFSET_RAY;
            CameraRay = 16, P_CAMERA_RAY;
            IntersectTriangle = 17, P_INTERSECT_TRIANGLE;
            IntersectSphere = 18, P_INTERSECT_SPHERE;
            SampleLobe = 19, P_SAMPLE_LOBE;
            LobePdf = 20, P_LOBE_PDF;
            PixelJitter = 21, P_PIXEL_JITTER;
        }
    };
}
pub(crate) use probe_functions;

/// What a scene can use, one row each: `field: type = value in SceneFeatures::all(),
/// "name"`. `field` is the field of `scene::features::SceneFeatures` (a `bool`: the
/// scene uses it; a `u32`: how many it has), the value is the one of the "full"
/// pipeline's feature set, and the name is what `describe` (`ashray info`, `--explain`)
/// calls it; a count is shown after the name. Detection (`SceneFeatures::detect_with`)
/// and the choice of specialization constants (`Specialization::for_scene`) read the
/// fields by name. Calls `$then!` with the rows, as `spec_constants!` does.
macro_rules! scene_features {
    ($then:ident) => {
        $then! {
            triangles: bool = true, "triangles";
            spheres: bool = true, "spheres";
            planes: bool = true, "planes";
            /// Instanced meshes (a two-level BVH).
            instances: bool = true, "instances";
            /// Triangles with per-vertex shading normals (else flat normals only).
            vertex_normals: bool = true, "vertex normals";
            /// A Lambert term: diffuse or coated materials with a non-black base colour.
            lambert: bool = true, "Lambert";
            /// A non-zero Blinn-Phong lobe on some material.
            blinn_phong: bool = true, "Blinn-Phong";
            /// Lobes of the other models of the reflectance ladder (docs/shading.md).
            phong: bool = true, "Phong";
            cook_torrance: bool = true, "Cook-Torrance (Beckmann)";
            ggx: bool = true, "GGX";
            /// Fresnel modes of the lobes and mirror reflections.
            fresnel_schlick: bool = true, "Schlick Fresnel";
            fresnel_dielectric: bool = true, "exact dielectric Fresnel";
            fresnel_conductor: bool = true, "conductor Fresnel";
            /// Emissive spheres or triangles: lights with area, sampled for soft shadows.
            area_lights: bool = true, "area lights";
            emission: bool = true, "emission";
            /// Mirror reflection of metals.
            metal: bool = true, "metal reflection";
            /// Fresnel-weighted reflection over a diffuse base.
            coat: bool = true, "coat (Fresnel reflection)";
            /// Reflection + refraction: the only material that splits a path in two.
            glass: bool = true, "glass (refraction)";
            /// Glass that absorbs (Beer–Lambert attenuation inside the volume).
            volume: bool = true, "absorbing glass volumes";
            point_lights: u32 = 1, "point lights";
            spot_lights: u32 = 1, "spot lights";
            directional_lights: u32 = 1, "directional lights";
            /// Some point or spot light has a range (a smooth cut-off distance).
            light_range: bool = true, "light ranges";
            /// The camera is orthographic (parallel rays) rather than a pinhole: not a
            /// feature the full pipeline can include, as the camera model is chosen at
            /// compile time.
            orthographic: bool = false, "orthographic camera";
            /// Materials with a per-hit evaluation (textures, vertex colours, alpha
            /// cut-outs).
            material_maps: bool = true, "material maps";
            /// Textures sampled (their number; each is a Vulkan sampled image). The full
            /// pipeline's array sizes are the scene's: 0 here.
            textures: u32 = 0, "textures";
            /// Distinct samplers among them.
            samplers: u32 = 0, "samplers";
            /// Normal maps (tangent frames per vertex).
            normal_maps: bool = true, "normal maps";
            /// Alpha MASK (or BLEND read as MASK): cut-outs tested during traversal.
            alpha_mask: bool = true, "alpha cut-outs";
            /// COLOR_0 vertex colours.
            vertex_colors: bool = true, "vertex colours";
            /// Single-sided triangle materials: back faces culled in traversal.
            back_face_culling: bool = true, "single-sided materials";
        }
    };
}
pub(crate) use scene_features;

/// The compute kernels that share this interface (`shaders/<name>.comp`). Each defines
/// `KERNEL_<NAME>` before it includes `lib/interface.glsl`, which declares the bindings
/// of that kernel; other modules (the test probes) get the constants and none of the
/// bindings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shader {
    /// The renderer (`trace.comp`, in several builds: see build.rs).
    Trace,
    /// The ray-set kernel of the stability report.
    Rays,
    /// Texture lookups, for the sampler tests.
    Texels,
}

impl Shader {
    pub const ALL: [Shader; 3] = [Shader::Trace, Shader::Rays, Shader::Texels];

    /// The name of its `.comp` file, without the extension.
    pub const fn name(self) -> &'static str {
        match self {
            Shader::Trace => "trace",
            Shader::Rays => "rays",
            Shader::Texels => "texels",
        }
    }

    /// The macro it defines to select its bindings.
    pub const fn macro_name(self) -> &'static str {
        match self {
            Shader::Trace => "KERNEL_TRACE",
            Shader::Rays => "KERNEL_RAYS",
            Shader::Texels => "KERNEL_TEXELS",
        }
    }
}

/// Read or written by the shader (a GLSL memory qualifier of a storage buffer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    ReadOnly,
    WriteOnly,
    ReadWrite,
}

/// What a binding is, as GLSL declares it and Vulkan types it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Descriptor {
    /// A std430 storage buffer with these members (GLSL).
    Storage {
        access: Access,
        members: &'static str,
    },
    /// A uniform texel buffer of unsigned 32-bit texels (`utextureBuffer`, read with
    /// `texelFetch`); the binding's name is the GLSL variable's.
    TexelBuffer,
    /// An array of sampled images (`texture2D`), one per the named specialization
    /// constant, at least one (Vulkan has no empty descriptor arrays).
    SampledImages { count: &'static str },
    /// An array of samplers, sized like [`Descriptor::SampledImages`].
    Samplers { count: &'static str },
}

/// The scene's buffers, uploaded once per scene by `render::gpu`. A buffer the
/// specialised shader never reads is left out and its binding gets a placeholder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ScenePart {
    Nodes,
    Prims,
    Normals,
    Planes,
    Materials,
    Lights,
    Instances,
    AreaLights,
    TexCoords,
    VertexColors,
    Tangents,
    MaterialMaps,
    TextureInfo,
}

/// What the host binds to a binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fill {
    /// A scene buffer, read as a storage buffer.
    Scene(ScenePart),
    /// A scene buffer read through a texel-buffer view (`R32G32B32A32_UINT`, one texel
    /// per vec4 row), or a placeholder view.
    TexelView(ScenePart),
    /// The running sums of the current tile's pixels (a query kernel gets an unused
    /// buffer: it declares the binding but never touches it).
    TileOutput,
    /// The ray counters, one slot for every tile.
    RayCounters,
    /// The current tile's auxiliary outputs, or a placeholder in a frame without them.
    TileAovs,
    /// A query kernel's input: one chunk of rays or texture lookups.
    Queries,
    /// The same chunk through a texel-buffer view (`R32G32B32A32_UINT`), or a
    /// placeholder view where the kernel reads it as a storage buffer.
    QueryTexels,
    /// A query kernel's output: one result per query.
    QueryResults,
    /// The scene's textures (or one 1×1 placeholder).
    Textures,
    /// The scene's samplers (or one default sampler).
    Samplers,
}

/// One descriptor binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BindingDef {
    pub set: u32,
    pub binding: u32,
    /// The GLSL name: a block's name (`Nodes`), or an array's (`images`). SPIR-V keeps
    /// it as the `OpName` of the block type or of the variable.
    pub name: &'static str,
    pub descriptor: Descriptor,
    pub fill: Fill,
    /// The kernels that declare it.
    pub kernels: &'static [Shader],
    /// A note for the GLSL declaration (the layout of its rows).
    pub note: &'static str,
}

const ALL: &[Shader] = &Shader::ALL;

/// A texel-buffer view of scene part `part`'s buffer, in set 0, for every kernel.
const fn texel_view(
    binding: u32,
    name: &'static str,
    part: ScenePart,
    note: &'static str,
) -> BindingDef {
    BindingDef {
        set: 0,
        binding,
        name,
        descriptor: Descriptor::TexelBuffer,
        fill: Fill::TexelView(part),
        kernels: ALL,
        note,
    }
}

/// A read-only storage buffer of vec4 rows of the scene, read by every kernel.
const fn scene(
    binding: u32,
    name: &'static str,
    members: &'static str,
    part: ScenePart,
    note: &'static str,
) -> BindingDef {
    BindingDef {
        set: 0,
        binding,
        name,
        descriptor: Descriptor::Storage {
            access: Access::ReadOnly,
            members,
        },
        fill: Fill::Scene(part),
        kernels: ALL,
        note,
    }
}

/// [`scene`] in set 1: what textured materials read.
const fn detail(
    binding: u32,
    name: &'static str,
    members: &'static str,
    part: ScenePart,
    note: &'static str,
) -> BindingDef {
    BindingDef {
        set: 1,
        ..scene(binding, name, members, part, note)
    }
}

const fn storage(
    binding: u32,
    name: &'static str,
    access: Access,
    members: &'static str,
    fill: Fill,
    kernels: &'static [Shader],
    note: &'static str,
) -> BindingDef {
    BindingDef {
        set: 0,
        binding,
        name,
        descriptor: Descriptor::Storage { access, members },
        fill,
        kernels,
        note,
    }
}

/// Every binding of every kernel. Set 0 holds the scene, the frame's buffers, the texel
/// views of scene buffers (12–17, beside 8 and 9) and each kernel's own (18 and 19, and
/// rays.comp's view of its rays, 20);
/// set 1 what textured materials read. Within a kernel, each
/// set's bindings are numbered 0, 1, 2, … without gaps (tests/interface.rs checks it).
///
/// The scene buffers are arrays of vec4, unpacked into the structs of
/// `shaders/lib/types.glsl` by the `load_*` functions of `shaders/lib/buffers.glsl`
/// (which says why).
pub const BINDINGS: &[BindingDef] = &[
    scene(0, "Nodes", "vec4 node_data[]", ScenePart::Nodes, "2 per node"),
    scene(1, "Prims", "vec4 prim_data[]", ScenePart::Prims, "3 per prim"),
    scene(2, "Normals", "vec4 normal_data[]", ScenePart::Normals, "3 per prim"),
    scene(3, "Planes", "vec4 plane_data[]", ScenePart::Planes, "2 per plane"),
    scene(4, "Materials", "vec4 material_data[]", ScenePart::Materials, "8 per material"),
    scene(5, "Lights", "vec4 light_data[]", ScenePart::Lights, "4 per light"),
    storage(
        6,
        "Output",
        Access::ReadWrite,
        "vec4 out_pixels[]",
        Fill::TileOutput,
        ALL,
        "one linear-RGB texel per pixel of the tile (alpha unused): the running sum of the samples so far",
    ),
    storage(7, "Counters", Access::ReadWrite, "RayCounters counters[]", Fill::RayCounters, ALL, "one slot"),
    BindingDef {
        set: 0,
        binding: 8,
        name: "node_t",
        descriptor: Descriptor::TexelBuffer,
        fill: Fill::TexelView(ScenePart::Nodes),
        kernels: ALL,
        note: "binding 0 through a texel view, where TEXEL_NODES",
    },
    BindingDef {
        set: 0,
        binding: 9,
        name: "prim_t",
        descriptor: Descriptor::TexelBuffer,
        fill: Fill::TexelView(ScenePart::Prims),
        kernels: ALL,
        note: "binding 1 through a texel view, where TEXEL_PRIMS",
    },
    scene(10, "Instances", "vec4 instance_data[]", ScenePart::Instances, "7 per instance"),
    scene(11, "AreaLights", "vec4 area_light_data[]", ScenePart::AreaLights, "4 per light"),
    texel_view(12, "normal_t", ScenePart::Normals, "binding 2 through a texel view, where TEXEL_SCENE"),
    texel_view(13, "material_t", ScenePart::Materials, "binding 4 through a texel view, where TEXEL_SCENE"),
    texel_view(14, "light_t", ScenePart::Lights, "binding 5 through a texel view, where TEXEL_SCENE"),
    texel_view(15, "instance_t", ScenePart::Instances, "binding 10 through a texel view, where TEXEL_SCENE"),
    texel_view(16, "area_light_t", ScenePart::AreaLights, "binding 11 through a texel view, where TEXEL_SCENE"),
    texel_view(17, "plane_t", ScenePart::Planes, "binding 3 through a texel view, where TEXEL_SCENE"),
    storage(
        18,
        "Aovs",
        Access::WriteOnly,
        "uvec4 aov_data[]",
        Fill::TileAovs,
        &[Shader::Trace],
        "one AovTexel per pixel of the tile, as 4 rows of words (lib/aov.glsl)",
    ),
    storage(18, "Rays", Access::ReadOnly, "QueryRay query_rays[]", Fill::Queries, &[Shader::Rays], ""),
    storage(
        19,
        "Hits",
        Access::WriteOnly,
        "uvec4 query_hit_rows[]",
        Fill::QueryResults,
        &[Shader::Rays],
        "2 per ray, a QueryHit's bytes: point and t, normal and index",
    ),
    BindingDef {
        set: 0,
        binding: 20,
        name: "query_ray_t",
        descriptor: Descriptor::TexelBuffer,
        fill: Fill::QueryTexels,
        kernels: &[Shader::Rays],
        note: "binding 18 through a texel view, 2 per ray, where TEXEL_SCENE",
    },
    storage(18, "Queries", Access::ReadOnly, "TextureQuery queries[]", Fill::Queries, &[Shader::Texels], ""),
    storage(19, "Results", Access::WriteOnly, "vec4 results[]", Fill::QueryResults, &[Shader::Texels], ""),
    detail(0, "TexCoords", "vec4 texcoord_data[]", ScenePart::TexCoords, "3 per prim: uv0.xy, uv1.xy"),
    detail(1, "VertexColors", "vec4 color_data[]", ScenePart::VertexColors, "3 per prim"),
    detail(2, "Tangents", "vec4 tangent_data[]", ScenePart::Tangents, "3 per prim"),
    detail(3, "Maps", "vec4 maps_data[]", ScenePart::MaterialMaps, "16 per record"),
    detail(
        4,
        "TextureInfo",
        "float texture_size_lod[]",
        ScenePart::TextureInfo,
        "per texture: 0.5 * log2(width * height), its size's part of the level of detail",
    ),
    // Images and samplers apart (not combined image samplers): a device allows far
    // fewer samplers per stage than sampled images (lavapipe: 32 and 128), and glTF
    // files share a handful of samplers between many images.
    BindingDef {
        set: 1,
        binding: 5,
        name: "images",
        descriptor: Descriptor::SampledImages { count: "TEXTURE_COUNT" },
        fill: Fill::Textures,
        kernels: ALL,
        note: "",
    },
    BindingDef {
        set: 1,
        binding: 6,
        name: "samplers",
        descriptor: Descriptor::Samplers { count: "SAMPLER_COUNT" },
        fill: Fill::Samplers,
        kernels: ALL,
        note: "",
    },
];
