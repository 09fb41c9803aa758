// Auxiliary outputs (AOVs), mirrored in src/render/cpu/aov.rs: what the pixel-centre
// camera ray hits first, written once per pixel (in the first pass of a tile) when the
// AOVS specialization constant is on. The values are the hit's own, never filtered or
// averaged over samples: depth, distance, shading normal, base colour, position, and
// the object and material ids. src/render/aov.rs documents each (and maps positions and
// distances to the scene file's coordinates on the host). Needs camera.glsl and shade.glsl
// (and through it maps.glsl, bvh.glsl, buffers.glsl).

// Binding 12 (lib/interface.glsl) holds one AovTexel (lib/types.glsl) per pixel of the
// tile, as four rows of words: the floats go in by their bits, so the ids are stored as
// the integers they are (no float path can flush them as denormals).

const uint AOV_INF_BITS = 0x7f800000u;  // +inf: the depth and distance of a miss

// The camera ray through the centre of `pixel`: main()'s ray at jitter (0.5, 0.5).
void pixel_centre_ray(uvec2 pixel, out vec3 origin, out vec3 dir) {
    camera_ray(vec2(pixel) + vec2(0.5), origin, dir);
}

// The object id of a hit (src/gpu_types.rs Prim::object): planes and instances keep it
// in their records, world-space primitives in the last word of their third row.
uint hit_object(Hit hit) {
    if (HAS_PLANES && hit.kind == HIT_PLANE) return floatBitsToUint(plane_data[2u * hit.index + 1u].y);
    if (HAS_INSTANCES && hit.instance != NO_INSTANCE) return floatBitsToUint(instance_row(7u * hit.instance + 3u).z);
    vec4 c = prim_row(3u * hit.index + 2u);
    return floatBitsToUint(c.w);
}

void write_aovs(uvec2 pixel, uint out_index) {
    vec3 o, d;
    pixel_centre_ray(pixel, o, d);
    Hit hit = trace_ray(o, d, INF, false);
    uint base = 4u * out_index;
    if (hit.index == NO_HIT) {
        aov_data[base] = uvec4(0u, 0u, 0u, AOV_INF_BITS);
        aov_data[base + 1u] = uvec4(0u, 0u, 0u, AOV_INF_BITS);
        aov_data[base + 2u] = uvec4(0u);
        aov_data[base + 3u] = uvec4(0u);
        return;
    }
    SurfacePoint s = surface_point(o, d, hit);
    Material m = load_material(s.material);
    // The camera cone at the hit, as trace_path widens it for the first surface.
    vec2 cam_cone = camera_cone();
    vec3 albedo = apply_maps(s, m, hit, d, cam_cone.x + cam_cone.y * hit.t);
    // Along the viewing axis -w: an orthographic ray runs along it, a pinhole ray at
    // cos = <d, -w> to it.
    float depth = ORTHOGRAPHIC ? hit.t : hit.t * dot(d, -pc.w);
    aov_data[base] = uvec4(floatBitsToUint(s.p), floatBitsToUint(depth));
    aov_data[base + 1u] = uvec4(floatBitsToUint(s.ns), floatBitsToUint(hit.t));
    aov_data[base + 2u] = uvec4(floatBitsToUint(albedo), hit_object(hit));
    aov_data[base + 3u] = uvec4(s.material + 1u, 0u, 0u, 0u);
}
