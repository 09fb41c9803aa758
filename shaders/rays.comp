#version 460
// Ray sets for the stability report (src/stability/rays.rs): one invocation per ray of
// a buffer, traced with the renderer's own traversal and intersection code
// (lib/bvh.glsl); optionally the renderer's spawn point at the hit, as a shadow or
// secondary ray from there would start. The scene bindings are trace.comp's.
#extension GL_GOOGLE_include_directive : require

// The renderer's workgroup-size constants (ids 1, 2); the rays are numbered linearly.
layout(local_size_x_id = 1, local_size_y_id = 2, local_size_z = 1) in;

#include "lib/features.glsl"
#include "lib/types.glsl"
#include "lib/buffers.glsl"
#include "lib/rng.glsl"
#include "lib/intersect.glsl"
#include "lib/textures.glsl"
#include "lib/bvh.glsl"
#include "lib/brdf.glsl"
#include "lib/area_lights.glsl"
#include "lib/shade.glsl"

layout(std430, set = 0, binding = 12) readonly buffer Rays { QueryRay query_rays[]; };
layout(std430, set = 0, binding = 13) writeonly buffer Hits { QueryHit query_hits[]; };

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
