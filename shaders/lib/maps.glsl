// Material maps at a hit, mirrored in src/render/cpu/maps.rs: texture lookups with a
// ray-cone level of detail, vertex colours, glTF's metallic-roughness material rebuilt
// from its textured inputs, and normal maps. Needs lib/textures.glsl and shade.glsl's
// SurfacePoint (shade.glsl includes this file after it).

// SMOOTH_ROUGHNESS (the glTF roughness below which a surface also traces a
// Fresnel-weighted mirror ray) and MIN_ROUGHNESS come from lib/interface.glsl, shared
// with src/scene/gltf/material.rs.

// The camera's ray cone: (width at the eye, widening per unit distance), one pixel
// across. A pinhole's cone starts at the eye and widens by 2 tan(fovy/2) / height; an
// orthographic camera's stays one pixel (2 half_height / height) wide.
vec2 camera_cone() {
    float pixel = 2.0 * length(pc.v_scaled) / float(pc.height);
    return ORTHOGRAPHIC ? vec2(pixel, 0.0) : vec2(0.0, pixel);
}

// An instance's M (linear part) on a vector: object to world.
vec3 instance_vector(uint inst, vec3 x) {
    if (!HAS_INSTANCES || inst == NO_INSTANCE) return x;
    return vec3(dot(instance_row(7u * inst + 4u).xyz, x), dot(instance_row(7u * inst + 5u).xyz, x),
                dot(instance_row(7u * inst + 6u).xyz, x));
}

// Ray-cone level of detail (Akenine-Moller et al., "Texture Level of Detail Strategies
// for Real-Time Ray Tracing", Ray Tracing Gems, ch. 20), without the texture's own size:
// lambda = 0.5 log2(uv area / world area) + log2(cone width / |n.d|). Compute shaders
// have no screen-space derivatives; the cone is what a ray tracer has instead.
float geometric_lod(Hit hit, vec3 ng, vec3 d, float cone, uint set) {
    Prim p = load_prim(hit.index);
    vec3 e1 = instance_vector(hit.instance, p.p1 - p.p0);
    vec3 e2 = instance_vector(hit.instance, p.p2 - p.p0);
    float world = length(cross(e1, e2));
    vec2 c0 = corner_uv(hit.index, 0u, set);
    vec2 a = corner_uv(hit.index, 1u, set) - c0;
    vec2 b = corner_uv(hit.index, 2u, set) - c0;
    float uv = abs(a.x * b.y - a.y * b.x);
    return 0.5 * log2(max(uv, TINY) / max(world, TINY)) + log2(max(cone, TINY) / max(abs(dot(ng, d)), 1e-4));
}

// The hit's UV and geometric level of detail in each UV set, computed once per hit
// for the sets some textured slot reads (several slots share a set).
struct HitUvs {
    vec2 uv[2];
    float lod[2];
};

HitUvs hit_uvs(MaterialMaps mm, Hit hit, vec3 ng, vec3 d, float cone) {
    HitUvs h = HitUvs(vec2[2](vec2(0.0), vec2(0.0)), float[2](0.0, 0.0));
    TextureSlot slots[6] = TextureSlot[6](mm.base_color, mm.metallic_roughness, mm.normal, mm.emissive,
                                          mm.specular, mm.specular_color);
    for (uint set = 0u; set < 2u; set++) {
        bool used = false;
        for (uint k = 0u; k < 6u; k++) used = used || (slots[k].texture != 0u && slots[k].texcoord == set);
        if (used) {
            h.uv[set] = hit_uv(hit.index, set, hit.u, hit.v);
            h.lod[set] = geometric_lod(hit, ng, d, cone, set);
        }
    }
    return h;
}

vec4 map_lookup(TextureSlot slot, HitUvs h) {
    return slot_lookup(slot, h.uv[slot.texcoord], h.lod[slot.texcoord]);
}

// The material at this hit: textures, vertex colours and the normal map applied to `m`
// and `s.ns`. `cone` is the ray cone's width at the hit. Returns the base colour at the
// hit (factor, texture and vertex colour, before a metallic split; the albedo AOV of
// lib/aov.glsl); shading ignores it.
vec3 apply_maps(inout SurfacePoint s, inout Material m, Hit hit, vec3 d, float cone) {
    if (!HAS_MATERIAL_MAPS || m.maps == 0u || hit.kind != PRIM_TRIANGLE) return m.base_color;
    MaterialMaps mm = load_maps(m.maps - 1u);
    bool textured = TEXTURE_COUNT > 0u;
    HitUvs h = textured ? hit_uvs(mm, hit, s.ng, d, cone) : HitUvs(vec2[2](vec2(0.0), vec2(0.0)), float[2](0.0, 0.0));
    vec4 vc = HAS_VERTEX_COLORS ? hit_vec4(hit.index, hit.u, hit.v, true) : vec4(1.0);
    vec4 bt = textured && mm.base_color.texture != 0u ? map_lookup(mm.base_color, h) : vec4(1.0);
    vec3 base = mm.base_color_factor.rgb * bt.rgb * vc.rgb;
    bool has_emissive = textured && mm.emissive.texture != 0u;
    vec3 emissive = has_emissive ? map_lookup(mm.emissive, h).rgb : vec3(1.0);
    if (mm.mapping == MAPS_UNLIT) {
        m.emission = base;
    } else if (mm.mapping == MAPS_GLASS) {
        m.base_color = base;
        m.emission *= emissive;
    } else {
        // glTF Appendix B, as src/scene/gltf/material.rs builds it on the host.
        vec4 mr = textured && mm.metallic_roughness.texture != 0u
            ? map_lookup(mm.metallic_roughness, h) : vec4(1.0);
        float metallic = clamp(mm.metallic_factor * mr.b, 0.0, 1.0);
        float roughness = clamp(mm.roughness_factor * mr.g, 0.0, 1.0);
        bool smooth_surface = roughness < SMOOTH_ROUGHNESS;
        m.base_color = base * (1.0 - metallic);
        m.kind = smooth_surface ? MAT_METAL : MAT_DIFFUSE;
        m.reflectance = smooth_surface ? 1.0 - roughness / SMOOTH_ROUGHNESS : 0.0;
        // KHR_materials_specular: the dielectric F0 = min(F0(ior)·colour, 1)·weight and
        // F90 = weight, the weight being specularFactor · specularTexture.a.
        vec3 f0_d = mm.specular_f0;
        float weight = mm.specular_factor;
        if (textured && mm.specular_color.texture != 0u) f0_d *= map_lookup(mm.specular_color, h).rgb;
        if (textured && mm.specular.texture != 0u) weight *= map_lookup(mm.specular, h).a;
        f0_d = min(f0_d, vec3(1.0)) * weight;
        m.specular = f0_d * (1.0 - metallic) + base * metallic;
        m.f90 = weight * (1.0 - metallic) + metallic;
        m.roughness = max(roughness * roughness, MIN_ROUGHNESS);
        m.emission *= emissive;
    }
    if (HAS_NORMAL_MAPS && textured && mm.normal.texture != 0u) {
        vec3 n = map_lookup(mm.normal, h).rgb;
        vec4 t4 = hit_vec4(hit.index, hit.u, hit.v, false);
        // s.ns faces the viewer; the tangent frame is the surface's own (front side).
        float sigma = s.front ? 1.0 : -1.0;
        vec3 nn = sigma * s.ns;
        vec3 t = instance_vector(hit.instance, t4.xyz);
        // Gram-Schmidt: the interpolated tangent is not quite perpendicular to the
        // interpolated normal.
        t = t - nn * dot(nn, t);
        if (dot(t, t) > 0.0) {
            t = normalize(t);
            vec3 b = cross(nn, t) * (t4.w < 0.0 ? -1.0 : 1.0);
            vec3 tn = vec3((2.0 * n.x - 1.0) * mm.normal_scale, (2.0 * n.y - 1.0) * mm.normal_scale, 2.0 * n.z - 1.0);
            vec3 pn = t * tn.x + b * tn.y + nn * tn.z;
            if (dot(pn, pn) > 0.0) {
                vec3 pf = sigma * normalize(pn);
                // A mapped normal facing away from the viewer falls back to the
                // geometric one, as interpolated normals do.
                s.ns = dot(pf, d) < 0.0 ? pf : s.ng;
            }
        }
    }
    return base;
}
