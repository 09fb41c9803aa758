#version 460
// Ray sets for the stability report (src/stability/rays.rs) and the traversal
// benchmarks: the rays of a buffer, RAYS_PER_INVOCATION to an invocation, traced with
// the renderer's own traversal and intersection code (lib/bvh.glsl); optionally the
// renderer's spawn point at the hit, as a shadow or secondary ray from there would
// start. The scene bindings are trace.comp's.
#extension GL_GOOGLE_include_directive : require

// The bindings of rays.comp (the rays at 18, the hits at 19, the rays' texel view at
// 20) and the renderer's workgroup size (the rays are numbered linearly).
#define KERNEL_RAYS
#include "lib/interface.glsl"
#include "lib/buffers.glsl"
#include "lib/rng.glsl"
#include "lib/intersect.glsl"
#include "lib/textures.glsl"
#include "lib/bvh.glsl"
#include "lib/brdf.glsl"
#include "lib/area_lights.glsl"
#include "lib/shade.glsl"

// Ray i of the set: through the texel view of its buffer where TEXEL_SCENE (two
// texels of 16 bytes per ray), as the scene buffers are read on CPU devices
// (lib/buffers.glsl says why: a storage-buffer load is a loop over the lanes there).
QueryRay load_query_ray(uint i) {
    if (TEXEL_SCENE) {
        uvec4 a = texelFetch(query_ray_t, int(2u * i));
        uvec4 b = texelFetch(query_ray_t, int(2u * i + 1u));
        return QueryRay(uintBitsToFloat(a.xyz), uintBitsToFloat(a.w), uintBitsToFloat(b.xyz), b.w);
    }
    return query_rays[i];
}

// The result of ray i, `r`: its hit `h`, and where QUERY_SPAWN asks for it the
// renderer's spawn point there.
void write_hit(uint i, QueryRay r, Hit h) {
    QueryHit q = QueryHit(vec3(0.0), -1.0, vec3(0.0), h.index);
    if (h.index != NO_HIT) {
        q.t = h.t;
        if (SPAWN_QUERIES && (r.flags & QUERY_SPAWN) != 0u) {
            SurfacePoint s = surface_point(r.origin, r.dir, h);
            q.point = offset_ray(s.p, s.ng, s.err);
            q.normal = s.ng;
        }
    }
    // As two 16-byte rows rather than the struct's four members: a GPU writes each row
    // at once, and llvmpipe, which loops over the lanes for every storage-buffer write,
    // loops twice instead of four times.
    query_hit_rows[2u * i] = uvec4(floatBitsToUint(q.point), floatBitsToUint(q.t));
    query_hit_rows[2u * i + 1u] = uvec4(floatBitsToUint(q.normal), q.index);
}

// The ray in slot k of invocation q. RAYS_PER_INVOCATION invocations share a block of
// RAYS_PER_INVOCATION² consecutive rays (a tile of a view set, RAYS_PER_INVOCATION rows of
// as many), and invocation j of a block takes from row k the ray of column (j + k) mod
// RAYS_PER_INVOCATION: a diagonal, one ray of each row and of each column. The
// invocations of a SIMD group (8 on llvmpipe, a warp's 32 on a GPU) then trace the rays
// of one row side by side, neighbours, where a column's rays (every eighth of a
// compacted shadow-ray set) would lie eight apart; and wherever the model's silhouette
// cuts a tile, its rays that may hit are spread over the block's invocations instead of
// falling to a few of them.
uint ray_of(uint q, uint k) {
    uint block = q / RAYS_PER_INVOCATION * (RAYS_PER_INVOCATION * RAYS_PER_INVOCATION);
    return block + k * RAYS_PER_INVOCATION + (q + k) % RAYS_PER_INVOCATION;
}

// Each invocation takes its RAYS_PER_INVOCATION rays (ray_of) in two passes. The first
// answers the rays that miss the scene's box and notes the others; the second traces
// the noted rays one after the other. Without the first pass, a SIMD group of rays that
// all miss the scene would still run the traversal loop once: a GPU branches around
// code no lane needs, but llvmpipe runs every branch under a lane mask and leaves a loop
// only at the end of an iteration, so a group pays for one whole pass of the loop even
// when every lane is done before it (docs/throughput.md, "lavapipe: camera rays that
// miss the scene"). The second pass also packs each invocation's remaining rays
// together, so a SIMD group at the model's silhouette traces with fewer idle lanes. Each
// ray's hit is trace_ray's: which invocation traces it, and when, changes nothing. The
// host dispatches whole blocks; an invocation's slots past the end of the set are empty.
void main() {
    uint group = gl_WorkGroupSize.x * gl_WorkGroupSize.y;
    uint q = gl_WorkGroupID.x * group + gl_LocalInvocationIndex;
    uint count = uint(query_rays.length());
    RootTest root = root_test();
    uint pending = 0u;  // bit k: the ray of slot k is still to trace
    for (uint k = 0u; k < RAYS_PER_INVOCATION; k++) {
        uint i = ray_of(q, k);
        if (i >= count) continue;
        QueryRay r = load_query_ray(i);
        if (may_hit(root, r.origin, r.dir, r.tmax)) {
            pending |= 1u << k;
        } else {
            write_hit(i, r, Hit(r.tmax, NO_HIT, 0u, 0.0, 0.0, NO_INSTANCE));
        }
    }
    while (pending != 0u) {
        uint i = ray_of(q, uint(findLSB(pending)));
        pending &= pending - 1u;
        QueryRay r = load_query_ray(i);
        write_hit(i, r, trace_ray_rooted(root, r.origin, r.dir, r.tmax, (r.flags & QUERY_ANY_HIT) != 0u));
    }
}
