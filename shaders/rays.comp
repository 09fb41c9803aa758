#version 460
// Ray sets for the stability report (src/stability/rays.rs): one invocation per ray of
// a buffer, traced with the renderer's own traversal and intersection code
// (lib/bvh.glsl); optionally the renderer's spawn point at the hit, as a shadow or
// secondary ray from there would start. The scene bindings are trace.comp's.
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

void main() {
    uint group = gl_WorkGroupSize.x * gl_WorkGroupSize.y;
    uint i = gl_WorkGroupID.x * group + gl_LocalInvocationIndex;
    if (i >= uint(query_rays.length())) return;
    QueryRay r = load_query_ray(i);
    Hit h = trace_ray(r.origin, r.dir, r.tmax, (r.flags & QUERY_ANY_HIT) != 0u);
    QueryHit q = QueryHit(vec3(0.0), -1.0, vec3(0.0), h.index);
    if (h.index != NO_HIT) {
        q.t = h.t;
        if ((r.flags & QUERY_SPAWN) != 0u) {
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
