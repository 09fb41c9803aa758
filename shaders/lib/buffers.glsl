// The scene's storage buffers (bindings 0-5, 10, 11 of lib/interface.glsl), declared as
// arrays of vec4 and unpacked into the structs of lib/types.glsl by the load_* functions
// below.
//
// Why not `BvhNode nodes[]` directly? A driver workaround (docs/driver-workarounds.md,
// "Buffers as arrays of vec4 rows"). The bytes are the same (each struct is a whole
// number of 16-byte rows, see types.glsl), but drivers differ in how they fetch a struct
// member by member. llvmpipe (lavapipe) emits one loop over its 8 SIMD lanes per load
// instruction, with a bounds check per component: a BvhNode read as two vec4 is two
// such loops instead of four. GPUs coalesce either form the same way.
// The layout of each struct in its rows is checked by tests/layout.rs; the unpacking
// below is checked by every GPU-vs-CPU test.
// Light counts are the buffers' lengths (a scene without lights of a kind binds a
// 16-byte placeholder: length 1 vec4, i.e. 0 lights).
uint num_lights() { return uint(light_data.length()) / 4u; }
uint num_area_lights() { return uint(area_light_data.length()) / 4u; }

// Texel-buffer views of the nodes and primitives (bindings 8, 9): a driver workaround
// for devices where a texel fetch is much cheaper than a storage fetch; the host
// decides (render::workarounds::texel_fetch) and binds views of the same buffers. On
// llvmpipe (lavapipe) a storage load with per-lane addresses is a loop over the 8
// lanes with a bounds check and a branch per component; a texel fetch is one gather
// (measured on lavapipe: the bunny's view rays traced 4-5x faster, docs/throughput.md;
// ASHRAY_TEXEL_FETCH=0|1 compares). GPUs fetch both through the same caches, so there
// the host keeps storage buffers. The texels are R32G32B32A32_UINT, one per vec4 row,
// so every bit comes back as stored (a float format could flush the small integers
// kept in float lanes, which are denormals, to zero).
vec4 node_row(uint r) { return TEXEL_NODES ? uintBitsToFloat(texelFetch(node_t, int(r))) : node_data[r]; }
vec4 prim_row(uint r) { return TEXEL_PRIMS ? uintBitsToFloat(texelFetch(prim_t, int(r))) : prim_data[r]; }
// The other scene buffers of set 0 likewise, where TEXEL_SCENE (bindings 12-17). llvmpipe
// loops over the lanes for every storage load, even where all lanes read the same row
// (a light's, or a plane's, which every ray reads).
vec4 normal_row(uint r) { return TEXEL_SCENE ? uintBitsToFloat(texelFetch(normal_t, int(r))) : normal_data[r]; }
vec4 material_row(uint r) { return TEXEL_SCENE ? uintBitsToFloat(texelFetch(material_t, int(r))) : material_data[r]; }
vec4 light_row(uint r) { return TEXEL_SCENE ? uintBitsToFloat(texelFetch(light_t, int(r))) : light_data[r]; }
vec4 instance_row(uint r) { return TEXEL_SCENE ? uintBitsToFloat(texelFetch(instance_t, int(r))) : instance_data[r]; }
vec4 area_light_row(uint r) { return TEXEL_SCENE ? uintBitsToFloat(texelFetch(area_light_t, int(r))) : area_light_data[r]; }
vec4 plane_row(uint r) { return TEXEL_SCENE ? uintBitsToFloat(texelFetch(plane_t, int(r))) : plane_data[r]; }

BvhNode load_node(uint i) {
    vec4 a = node_row(2u * i);
    vec4 b = node_row(2u * i + 1u);
    return BvhNode(a.xyz, floatBitsToUint(a.w), b.xyz, floatBitsToUint(b.w));
}

// A wide node is eight rows of the same buffer (the host uploads one layout or the
// other: WIDE_BVH).
WideNode load_wide_node(uint i) {
    vec4 r[8];
    for (uint k = 0u; k < 8u; k++) r[k] = node_row(8u * i + k);
    return WideNode(r[0], r[1], r[2], r[3], r[4], r[5], floatBitsToUint(r[6]), floatBitsToUint(r[7]));
}

Prim load_prim(uint i) {
    vec4 a = prim_row(3u * i);
    vec4 b = prim_row(3u * i + 1u);
    // Spheres use only the first two rows.
    vec4 c = !HAS_TRIANGLES ? vec4(0.0) : prim_row(3u * i + 2u);
    return Prim(a.xyz, floatBitsToUint(a.w), b.xyz, floatBitsToUint(b.w), c.xyz, 0u);
}

PrimNormals load_normals(uint i) {
    vec4 a = normal_row(3u * i);
    vec4 b = normal_row(3u * i + 1u);
    vec4 c = normal_row(3u * i + 2u);
    return PrimNormals(a.xyz, 0.0, b.xyz, 0.0, c.xyz, 0.0);
}

Plane load_plane(uint i) {
    vec4 a = plane_row(2u * i);
    vec4 b = plane_row(2u * i + 1u);
    return Plane(a.xyz, a.w, floatBitsToUint(b.x), 0u, uint[2](0u, 0u));
}

Material load_material(uint i) {
    vec4 a = material_row(8u * i);
    vec4 b = material_row(8u * i + 1u);
    vec4 c = material_row(8u * i + 2u);
    vec4 d = material_row(8u * i + 3u);
    // The last three rows (model, Fresnel mode, conductor IOR, roughness) are read only
    // where a scene has materials beyond the default Blinn-Phong without Fresnel;
    // rows of zeros mean MODEL_BLINN_PHONG and FRESNEL_NONE.
    bool wide = HAS_PHONG || HAS_COOK_TORRANCE || HAS_GGX || HAS_FRESNEL_SCHLICK
             || HAS_FRESNEL_DIELECTRIC || HAS_FRESNEL_CONDUCTOR;
    vec4 e = wide ? material_row(8u * i + 4u) : vec4(0.0);
    vec4 f = wide ? material_row(8u * i + 5u) : vec4(0.0);
    vec4 g = HAS_COOK_TORRANCE || HAS_GGX || HAS_MATERIAL_MAPS || HAS_BACK_FACE_CULLING
        ? material_row(8u * i + 6u) : vec4(0.0);
    // F90 only matters to Schlick's Fresnel; elsewhere it keeps Schlick's own 1.
    float f90 = HAS_FRESNEL_SCHLICK ? material_row(8u * i + 7u).x : 1.0;
    return Material(a.xyz, floatBitsToUint(a.w), b.xyz, b.w, c.xyz, c.w, d.xyz, d.w,
                    e.xyz, floatBitsToUint(e.w), f.xyz, floatBitsToUint(f.w), g.x, 0u,
                    HAS_MATERIAL_MAPS ? floatBitsToUint(g.z) : 0u, HAS_BACK_FACE_CULLING ? floatBitsToUint(g.w) : 0u,
                    f90, uint[3](0u, 0u, 0u));
}

// Whether material i is single-sided (what back-face culling in traversal needs).
bool material_single_sided(uint i) {
    return HAS_BACK_FACE_CULLING && floatBitsToUint(material_row(8u * i + 6u).w) != 0u;
}

// Only the maps index of material i (what the alpha test in traversal needs).
uint material_maps_index(uint i) {
    return HAS_MATERIAL_MAPS ? floatBitsToUint(material_row(8u * i + 6u).z) : 0u;
}

AreaLight load_area_light(uint i) {
    vec4 a = area_light_row(4u * i);
    vec4 b = area_light_row(4u * i + 1u);
    vec4 c = area_light_row(4u * i + 2u);
    vec4 d = area_light_row(4u * i + 3u);
    return AreaLight(a.xyz, floatBitsToUint(a.w), b.xyz, b.w, c.xyz, c.w, d.xyz, d.w);
}

// Only the cdf of light i (the binary search reads nothing else).
float area_light_cdf(uint i) { return area_light_row(4u * i + 2u).w; }

// M^-1 and the BVH root (what traversal needs); the rows of M are read by
// instance_to_world only where a hit point is placed.
Instance load_instance(uint i) {
    vec4 d = instance_row(7u * i + 3u);
    return Instance(vec4[3](instance_row(7u * i), instance_row(7u * i + 1u), instance_row(7u * i + 2u)),
                    floatBitsToUint(d.x), d.y, 0u, floatBitsToUint(d.w),
                    vec4[3](vec4(0.0), vec4(0.0), vec4(0.0)));
}

// An object-space point of instance i in world space: M p. `err` (the point's error
// bound) goes along: |M| err plus the transform's own rounding, γ₃(|M| |p| + |t|)
// (pbrt-v4 §6.8.4).
vec3 instance_to_world(uint i, vec3 p, inout vec3 err) {
    vec4 r0 = instance_row(7u * i + 4u);
    vec4 r1 = instance_row(7u * i + 5u);
    vec4 r2 = instance_row(7u * i + 6u);
    precise float x = r0.x * p.x + r0.y * p.y + r0.z * p.z + r0.w;
    precise float y = r1.x * p.x + r1.y * p.y + r1.z * p.z + r1.w;
    precise float z = r2.x * p.x + r2.y * p.y + r2.z * p.z + r2.w;
    vec3 ap = abs(p);
    vec3 e = vec3(dot(abs(r0.xyz), err), dot(abs(r1.xyz), err), dot(abs(r2.xyz), err));
    vec3 mp = vec3(dot(abs(r0.xyz), ap), dot(abs(r1.xyz), ap), dot(abs(r2.xyz), ap))
            + abs(vec3(r0.w, r1.w, r2.w));
    // Plus the mismatch of M and the stored M^-1 that rays come back through: about
    // inverse_error relative to |M||p| + |t| and to the size of M (the 1 of p's w).
    float kappa = instance_row(7u * i + 3u).y;
    vec3 size = vec3(dot(abs(r0.xyz), vec3(1.0)), dot(abs(r1.xyz), vec3(1.0)), dot(abs(r2.xyz), vec3(1.0)));
    err = e + GAMMA_3 * mp + 3.0 * kappa * (mp + size);
    return vec3(x, y, z);
}

Light load_light(uint i) {
    vec4 a = light_row(4u * i);
    vec4 b = light_row(4u * i + 1u);
    // Only spot lights use the last two rows.
    vec4 c = HAS_SPOT_LIGHTS ? light_row(4u * i + 2u) : vec4(0.0);
    vec4 d = HAS_SPOT_LIGHTS ? light_row(4u * i + 3u) : vec4(0.0);
    return Light(a.xyz, floatBitsToUint(a.w), b.xyz, b.w, c.xyz, c.w, d.x, float[3](0.0, 0.0, 0.0));
}
