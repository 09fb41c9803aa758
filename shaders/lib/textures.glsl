// Descriptor set 1: what textured materials read (src/render/gpu.rs binds it; a scene
// without material maps gets 16-byte placeholder buffers and one 1x1 placeholder image,
// because Vulkan needs every declared binding bound, used or not). The CPU twin of
// everything here is src/render/cpu/maps.rs.
const uint TEXTURE_SLOTS = TEXTURE_COUNT > 0u ? TEXTURE_COUNT : 1u;
const uint SAMPLER_SLOTS = SAMPLER_COUNT > 0u ? SAMPLER_COUNT : 1u;
layout(std430, set = 1, binding = 0) readonly buffer TexCoords { vec4 texcoord_data[]; };  // 3 per prim: uv0.xy, uv1.xy
layout(std430, set = 1, binding = 1) readonly buffer VertexColors { vec4 color_data[]; };  // 3 per prim
layout(std430, set = 1, binding = 2) readonly buffer Tangents { vec4 tangent_data[]; };    // 3 per prim
layout(std430, set = 1, binding = 3) readonly buffer Maps { vec4 maps_data[]; };           // 16 per record
// Per texture: x = its sampler's index (bits), y = 0.5 * log2(width * height).
layout(std430, set = 1, binding = 4) readonly buffer TextureInfo { vec4 texture_info[]; };
// Images and samplers apart (not combined image samplers): a device allows far fewer
// samplers per stage than sampled images (lavapipe: 32 and 128), and glTF files share
// a handful of samplers between many images.
layout(set = 1, binding = 5) uniform texture2D images[TEXTURE_SLOTS];
layout(set = 1, binding = 6) uniform sampler samplers[SAMPLER_SLOTS];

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

// textureLod on texture t (0-based). Without the descriptor-indexing features (lavapipe
// has none of them), Vulkan requires an index into an array of images to be the same
// for all invocations (dynamically uniform), and `t` differs from pixel to pixel. So the
// loop runs over every texture with a counter that is the same for all, and each
// invocation samples only at its own: a SIMD batch pays once for each distinct texture
// its lanes need, and the sampler index read at a uniform address is uniform too.
vec4 texture_lookup(uint t, vec2 uv, float lod) {
    vec4 r = vec4(0.0);
    for (uint i = 0u; i < TEXTURE_COUNT; i++) {
        if (i == t) {
            uint s = floatBitsToUint(texture_info[i].x);
            for (uint j = 0u; j < SAMPLER_COUNT; j++) {
                if (j == s) r = textureLod(sampler2D(images[i], samplers[j]), uv, lod);
            }
        }
    }
    return r;
}

// Beyond 2^24 an f32 texture coordinate has no fractional bits left: every texel of a
// repeating texture falls on the same spot, so nothing is lost by clamping there, and
// coordinate × size stays finite.
const float MAX_UV = 16777216.0;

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
    float level = lod + 0.5 * log2(max(det, TINY)) + texture_info[s.texture - 1u].y;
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
