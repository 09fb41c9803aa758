#version 460
// Not a renderer kernel: it declares one storage block per shared struct of
// lib/types.glsl and touches each, so glslang emits their std430 Offset/ArrayStride
// decorations. tests/layout.rs reads those from this SPIR-V and compares them with
// src/gpu_types.rs. (trace.comp reads the same bytes through lib/buffers.glsl.)
#extension GL_GOOGLE_include_directive : require
layout(local_size_x = 1) in;

// No KERNEL_* macro: the structs and constants, none of the renderer's bindings.
#include "lib/interface.glsl"

layout(std430, set = 1, binding = 0) buffer ProbeNodes { BvhNode probe_nodes[]; };
layout(std430, set = 1, binding = 1) buffer ProbePrims { Prim probe_prims[]; };
layout(std430, set = 1, binding = 2) buffer ProbeNormals { PrimNormals probe_normals[]; };
layout(std430, set = 1, binding = 3) buffer ProbePlanes { Plane probe_planes[]; };
layout(std430, set = 1, binding = 4) buffer ProbeMaterials { Material probe_materials[]; };
layout(std430, set = 1, binding = 5) buffer ProbeLights { Light probe_lights[]; };
layout(std430, set = 1, binding = 6) buffer ProbeInstances { Instance probe_instances[]; };
layout(std430, set = 1, binding = 7) buffer ProbeAreaLights { AreaLight probe_area_lights[]; };
layout(std430, set = 1, binding = 8) buffer ProbeQueryRays { QueryRay probe_query_rays[]; };
layout(std430, set = 1, binding = 9) buffer ProbeQueryHits { QueryHit probe_query_hits[]; };
layout(std430, set = 1, binding = 10) buffer ProbeMaps { MaterialMaps probe_maps[]; };
layout(std430, set = 1, binding = 11) buffer ProbeVec4s { PrimVec4s probe_vec4s[]; };
layout(std430, set = 1, binding = 12) buffer ProbeTexQ { TextureQuery probe_texq[]; };
layout(std430, set = 1, binding = 13) buffer ProbeAovs { AovTexel probe_aovs[]; };
layout(std430, set = 1, binding = 14) buffer ProbeCounters { RayCounters probe_counters[]; };
layout(std430, set = 1, binding = 15) buffer ProbeWideNodes { WideNode probe_wide_nodes[]; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    probe_nodes[i + 1u] = probe_nodes[i];
    probe_prims[i + 1u] = probe_prims[i];
    probe_normals[i + 1u] = probe_normals[i];
    probe_planes[i + 1u] = probe_planes[i];
    probe_materials[i + 1u] = probe_materials[i];
    probe_lights[i + 1u] = probe_lights[i];
    probe_instances[i + 1u] = probe_instances[i];
    probe_area_lights[i + 1u] = probe_area_lights[i];
    probe_query_rays[i + 1u] = probe_query_rays[i];
    probe_query_hits[i + 1u] = probe_query_hits[i];
    probe_maps[i + 1u] = probe_maps[i];
    probe_vec4s[i + 1u] = probe_vec4s[i];
    probe_texq[i + 1u] = probe_texq[i];
    probe_aovs[i + 1u] = probe_aovs[i];
    probe_counters[i + 1u] = probe_counters[i];
    probe_wide_nodes[i + 1u] = probe_wide_nodes[i];
    probe_counters[i].primary = pc.width;
}
