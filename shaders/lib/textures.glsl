// Descriptor set 1 (lib/interface.glsl): what textured materials read (src/render/gpu.rs binds it; a scene
// without material maps gets 16-byte placeholder buffers and one 1x1 placeholder image,
// because Vulkan needs every declared binding bound, used or not). The CPU twin of
// everything here is src/render/cpu/maps.rs.
const uint TEXTURE_SLOTS = TEXTURE_COUNT > 0u ? TEXTURE_COUNT : 1u;
const uint SAMPLER_SLOTS = SAMPLER_COUNT > 0u ? SAMPLER_COUNT : 1u;

// Stands in for 0 inside log2 (the CPU uses the same).
const float TINY = 1e-30;

// The slot starting at vec4 row `row` of record `rec` (two rows each: 0, 2, 4, 6 for
// base colour, metallic-roughness, normal, emissive; 11, 13 for the specular pair).
TextureSlot load_slot(uint rec, uint row) {
    vec4 a = maps_data[16u * rec + row];
    vec4 b = maps_data[16u * rec + row + 1u];
    return TextureSlot(a.xyz, floatBitsToUint(a.w), b.xyz, floatBitsToUint(b.w));
}

MaterialMaps load_maps(uint rec) {
    vec4 f = maps_data[16u * rec + 8u];
    vec4 g = maps_data[16u * rec + 9u];
    vec4 h = maps_data[16u * rec + 10u];
    vec4 k = maps_data[16u * rec + 15u];
    return MaterialMaps(load_slot(rec, 0u), load_slot(rec, 2u), load_slot(rec, 4u), load_slot(rec, 6u),
                        f, g.xyz, g.w, h.x, h.y, h.z, floatBitsToUint(h.w),
                        load_slot(rec, 11u), load_slot(rec, 13u), k.x, uint[3](0u, 0u, 0u));
}

// Texture sites. Without the device feature shaderSampledImageArrayDynamicIndexing
// (lavapipe lacks it), Vulkan lets a shader index an array of sampled images or of
// samplers only with a constant integral expression: in SPIR-V, any constant
// instruction of integer type, OpConstant as well as OpSpecConstant and OpSpecConstantOp.
// Not with the texture index `t` of a hit, which differs from pixel to pixel, nor with a
// loop counter. So texture_lookup is a switch with one case per texture index (a
// "site"), each case naming its image and its sampler by constants, and a device needs
// no feature at all for textures.
//
// The sites are written with the preprocessor: FOR_EACH_TEXTURE_SITE(X), generated in
// lib/interface.glsl, expands X(k) for each literal k below TEXTURE_SITES (listed,
// since glslang cannot glue numbers from digits with ##). TEXTURE_SITES is 128 by
// default, as many as lavapipe allows sampled images per stage
// (maxPerStageDescriptorSampledImages). Every case is in the module whatever the scene,
// and the driver parses each before specialization lets it drop the dead ones:
// texture_lookup is inlined at 14 places in trace.comp, and 128 sites add about a
// second to every pipeline on lavapipe. So build.rs also compiles trace.comp with
// fewer sites (TEXTURE_SITE_BUILDS in src/interface_table.rs: 0 and 16), and the host
// takes the smallest module with a site for each of the scene's textures: untextured
// scenes pay nothing, most glTF files little (render::workarounds::trace_module
// chooses). tests/specialize.rs checks the builds' sites against the compiled SPIR-V.

// Which sampler texture k is read with: a specialization constant per site (ids
// SAMPLER_OF_TEXTURE_ID + k), set by the host from the scene. A runtime value (the
// sampler index read from a buffer) could not index `samplers`; a constant can. Sites
// beyond the scene's textures keep 0.
#define DECLARE_SAMPLER_OF_TEXTURE(k) \
    layout(constant_id = SAMPLER_OF_TEXTURE_ID + k) const uint SAMPLER_OF_TEXTURE_##k = 0u;
FOR_EACH_TEXTURE_SITE(DECLARE_SAMPLER_OF_TEXTURE)

// The case of site k. Specialization turns `k < TEXTURE_COUNT` into a literal true or
// false, so the driver keeps the cases of the scene's textures and drops the others as
// dead code before it compiles them. Even a dropped case indexes inside the arrays, so
// that no specialization hands the driver (or a validator of the specialised module)
// an out-of-bounds constant index: `images` has only TEXTURE_SLOTS elements, so each
// index is clamped to its array by a ternary of specialization constants, an
// OpSpecConstantOp and so itself a constant integral expression. In a live case the
// clamps change nothing.
#define TEXTURE_CASE(k)                                                                \
    case uint(k):                                                                      \
        if (uint(k) < TEXTURE_COUNT) {                                                 \
            const uint image = uint(k) < TEXTURE_SLOTS ? uint(k) : 0u;                 \
            const uint sampler_index =                                                 \
                SAMPLER_OF_TEXTURE_##k < SAMPLER_SLOTS ? SAMPLER_OF_TEXTURE_##k : 0u;  \
            r = textureLod(sampler2D(images[image], samplers[sampler_index]), uv, lod); \
        }                                                                              \
        break;

// textureLod on texture t (0-based, below TEXTURE_COUNT). One case per site, the live
// ones being the scene's textures. On SIMD hardware (and on lavapipe, which runs 8 lanes
// at a time) the invocations of a batch that need different textures take different
// cases: the batch pays once for each distinct texture its lanes need, as any divergent
// branch costs, and inside a case every lane uses the same, constant, descriptors.
vec4 texture_lookup(uint t, vec2 uv, float lod) {
    vec4 r = vec4(0.0);
    switch (t) {
        FOR_EACH_TEXTURE_SITE(TEXTURE_CASE)
        default:
            break;
    }
    return r;
}

// Texture coordinates are clamped to ±MAX_UV = 2^24 (lib/interface.glsl): beyond it an
// f32 coordinate has no fractional bits left, so nothing is lost by clamping there, and
// coordinate × size stays finite.

// A slot's texture coordinates for uv in its UV set: its KHR_texture_transform. Absurd
// inputs (UVs or offsets near FLT_MAX) can overflow to ±inf or NaN: those read (0, 0).
vec2 slot_uv(TextureSlot s, vec2 uv) {
    vec2 st = vec2(s.u_row.x * uv.x + s.u_row.y * uv.y + s.u_row.z,
                   s.v_row.x * uv.x + s.v_row.y * uv.y + s.v_row.z);
    st = mix(st, vec2(0.0), isnan(st));
    return clamp(st, vec2(-MAX_UV), vec2(MAX_UV));
}

// A slot's lookup at uv (in its UV set, before its transform), `lod` the geometric part
// of the level of detail: the transform scales UV areas by |det|, the texture's size by
// width * height.
vec4 slot_lookup(TextureSlot s, vec2 uv, float lod) {
    vec2 st = slot_uv(s, uv);
    float det = abs(s.u_row.x * s.v_row.y - s.u_row.y * s.v_row.x);
    // (An overflowing or NaN det reads the coarsest level rather than NaN.)
    det = isnan(det) ? 1.0 : min(det, 3.0e38);
    float level = lod + 0.5 * log2(max(det, TINY)) + texture_size_lod[s.texture - 1u];
    return texture_lookup(s.texture - 1u, st, level);
}

vec2 corner_uv(uint prim, uint corner, uint set) {
    vec4 c = texcoord_data[3u * prim + corner];
    return set == 0u ? c.xy : c.zw;
}

vec2 hit_uv(uint prim, uint set, float u, float v) {
    return (1.0 - u - v) * corner_uv(prim, 0u, set) + u * corner_uv(prim, 1u, set)
         + v * corner_uv(prim, 2u, set);
}

// The hit's vertex colour or tangent. A pipeline that reads them on a scene without
// them (the full pipeline) finds a 16-byte placeholder: white, or no tangent (no
// normal mapping), as the CPU reference's empty arrays mean.
vec4 hit_vec4(uint prim, float u, float v, bool colors) {
    uint b = 3u * prim;
    if (colors) {
        if (uint(color_data.length()) < b + 3u) return vec4(1.0);
        return (1.0 - u - v) * color_data[b] + u * color_data[b + 1u] + v * color_data[b + 2u];
    }
    if (uint(tangent_data.length()) < b + 3u) return vec4(0.0);
    return (1.0 - u - v) * tangent_data[b] + u * tangent_data[b + 1u] + v * tangent_data[b + 2u];
}

// Alpha cut-outs (glTF alphaMode MASK): does triangle `prim` with `material`, hit at
// barycentrics (u, v), stay? Tested at level 0 (lod exactly 0: the magnification filter)
// so that camera and shadow rays, which carry no cone, see the same cut-out.
bool alpha_passes(uint prim, uint material, float u, float v) {
    uint maps = material_maps_index(material);
    if (maps == 0u) return true;
    uint rec = maps - 1u;
    vec4 h = maps_data[16u * rec + 10u];
    float cutoff = h.z;
    if (cutoff <= 0.0) return true;
    float a = maps_data[16u * rec + 8u].w;
    TextureSlot slot = load_slot(rec, 0u);
    if (TEXTURE_COUNT > 0u && slot.texture != 0u) {
        a *= texture_lookup(slot.texture - 1u, slot_uv(slot, hit_uv(prim, slot.texcoord, u, v)), 0.0).a;
    }
    if (HAS_VERTEX_COLORS) a *= hit_vec4(prim, u, v, true).a;
    return a >= cutoff;
}
