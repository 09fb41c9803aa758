#version 460
// The one ray-tracing kernel: one invocation per pixel of the current tile.
// Follow a ray: main() → trace_path (lib/shade.glsl) → trace_ray (lib/bvh.glsl)
// → intersect_* (lib/intersect.glsl); at each hit direct_light (lib/shade.glsl) →
// brdf_cos (lib/brdf.glsl), sample_area_light (lib/area_lights.glsl). The path tracer,
// trace_path_pt (lib/path.glsl), replaces trace_path when PATH_TRACING is set.
#extension GL_GOOGLE_include_directive : require

// The interface (lib/interface.glsl, generated) declares trace.comp's bindings and its
// workgroup size: 8x8 by default, and a square footprint keeps neighbouring, coherent
// rays together.
#define KERNEL_TRACE
#include "lib/interface.glsl"
#include "lib/buffers.glsl"
#include "lib/rng.glsl"
#include "lib/camera.glsl"
#include "lib/intersect.glsl"
#include "lib/textures.glsl"
#include "lib/bvh.glsl"
#include "lib/brdf.glsl"
#include "lib/area_lights.glsl"
#include "lib/shade.glsl"
#include "lib/path.glsl"
#include "lib/aov.glsl"
#include "lib/workarounds.glsl"

void main() {
    uvec2 local = gl_GlobalInvocationID.xy;
    // The dispatch is rounded up to whole workgroups: skip the overhang.
    if (local.x >= pc.tile.z || local.y >= pc.tile.w) return;
    uvec2 pixel = pc.tile.xy + local;
    uint pixel_index = pixel.y * pc.width + pixel.x;

    uvec4 counts = uvec4(0u);  // primary, shadow, secondary, dropped
    uint out_index = local.y * pc.tile.z + local.x;
    // Continue the running sum of earlier passes, so the additions happen in the same
    // order as in one pass (and in the CPU reference).
    vec3 sum = pc.sample_offset == 0u ? vec3(0.0) : out_pixels[out_index].rgb;
    uint end = min(pc.sample_offset + pc.sample_count, pc.spp);
    for (uint s = pc.sample_offset; s < end; s++) {
        // One sample: the pixel centre; several: spread over the pixel by a
        // low-discrepancy sequence (lib/rng.glsl).
        vec2 jitter = (!JITTER || pc.spp == 1u) ? vec2(0.5) : pixel_jitter(pc.seed, pixel_index, s);
        vec3 origin;
        vec3 dir;
        camera_ray(vec2(pixel) + jitter, origin, dir);
        sum += PATH_TRACING ? trace_path_pt(origin, dir, pixel_index, s, counts)
                            : trace_path(origin, dir, pixel_index, s, counts);
    }
    out_pixels[out_index] = vec4(end == pc.spp ? sum / float(pc.spp) : sum, 1.0);
    // The auxiliary outputs, once per pixel: in the tile's first pass (a tile rendered
    // again after a cut-short loop writes them again).
    if (AOVS && pc.sample_offset == 0u) write_aovs(pixel, out_index);

    // A driver workaround: did llvmpipe's loop cap cut this invocation's loops short?
    report_cut_loops();

    // One atomic per invocation and counter, not per ray.
    // The counters are 64-bit as (low, high) pairs: an add that wraps the low word
    // carries into the high one (atomicAdd returns the old value), so no count can
    // overflow silently, without needing 64-bit atomics on the device.
    uint old = atomicAdd(counters[pc.tile_index].primary, counts.x);
    if (old + counts.x < old) atomicAdd(counters[pc.tile_index].high[0], 1u);
    old = atomicAdd(counters[pc.tile_index].shadow, counts.y);
    if (old + counts.y < old) atomicAdd(counters[pc.tile_index].high[1], 1u);
    old = atomicAdd(counters[pc.tile_index].secondary, counts.z);
    if (old + counts.z < old) atomicAdd(counters[pc.tile_index].high[2], 1u);
    if (counts.w > 0u) atomicAdd(counters[pc.tile_index].dropped, counts.w);
}
