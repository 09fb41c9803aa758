#version 460
// Texture lookups for the sampler tests (tests/textures.rs): one invocation per query,
// through the renderer's own texture_lookup (lib/textures.glsl), i.e. the scene's Vulkan
// images and samplers. The scene bindings are trace.comp's.
#extension GL_GOOGLE_include_directive : require

// The bindings of texels.comp (the queries at 12, the results at 13).
#define KERNEL_TEXELS
#include "lib/interface.glsl"
#include "lib/buffers.glsl"
#include "lib/textures.glsl"

void main() {
    uint group = gl_WorkGroupSize.x * gl_WorkGroupSize.y;
    uint i = gl_WorkGroupID.x * group + gl_LocalInvocationIndex;
    if (i >= uint(queries.length())) return;
    TextureQuery q = queries[i];
    results[i] = texture_lookup(q.texture, q.uv, q.lod);
}
