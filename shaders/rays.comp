#version 460
// Ray sets for the stability report (src/stability/rays.rs): one invocation per ray of
// a buffer, traced with the renderer's own traversal and intersection code
// (lib/bvh.glsl); optionally the renderer's spawn point at the hit, as a shadow or
// secondary ray from there would start. The scene bindings are trace.comp's.
#extension GL_GOOGLE_include_directive : require

// The bindings of rays.comp (the rays at 12, the hits at 13) and the renderer's
// workgroup size (the rays are numbered linearly).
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

void main() {
    uint group = gl_WorkGroupSize.x * gl_WorkGroupSize.y;
    uint i = gl_WorkGroupID.x * group + gl_LocalInvocationIndex;
    if (i >= uint(query_rays.length())) return;
    QueryRay r = query_rays[i];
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
    query_hits[i] = q;
}
