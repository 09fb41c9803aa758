#version 460
// Texture lookups for the sampler tests (tests/textures.rs): one invocation per query,
// through the renderer's own texture_lookup (lib/textures.glsl), i.e. the scene's Vulkan
// images and samplers. The scene bindings are trace.comp's.
#extension GL_GOOGLE_include_directive : require

layout(local_size_x_id = 1, local_size_y_id = 2, local_size_z = 1) in;

#include "lib/features.glsl"
#include "lib/types.glsl"
#include "lib/buffers.glsl"
#include "lib/textures.glsl"

layout(std430, set = 0, binding = 12) readonly buffer Queries { TextureQuery queries[]; };
layout(std430, set = 0, binding = 13) writeonly buffer Results { vec4 results[]; };

void main() {
    uint group = gl_WorkGroupSize.x * gl_WorkGroupSize.y;
    uint i = gl_WorkGroupID.x * group + gl_LocalInvocationIndex;
    if (i >= uint(queries.length())) return;
    TextureQuery q = queries[i];
    results[i] = texture_lookup(q.texture, q.uv, q.lod);
}
