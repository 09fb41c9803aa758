// The shader of examples/minimal_compute.rs: one invocation per pixel shoots a pinhole
// camera ray, finds the nearest sphere, and shades it with Lambert's law under one
// directional light (with a shadow ray) plus a constant ambient term. Misses get a sky
// gradient. The result is linear radiance; the host turns it into sRGB for the PNG.
//
// It is deliberately self-contained (no #include): the real kernel is shaders/trace.comp
// with the library in shaders/lib/.
#version 450

// 8×8 = 64 invocations per workgroup: a multiple of every common subgroup width (8 on
// lavapipe's AVX2 path, 32 on NVIDIA, 64 on AMD), and square so neighbouring rays that
// follow similar paths run together. The host dispatches ceil(width/8) × ceil(height/8).
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

// One sphere, as two vec4 "rows". A vec3 in a std430 array has 16-byte alignment but a
// 12-byte size, which is easy to get wrong on the Rust side; whole vec4s make the layout
// identical to a plain `[[f32; 4]; 2]` in Rust, with no hidden padding.
struct Sphere {
    vec4 center_radius;  // xyz: centre, w: radius
    vec4 albedo;         // rgb: diffuse reflectance in [0, 1], a: unused
};

// Descriptor set 0, binding 0: the scene, read-only. `std430` is the layout rule for
// storage buffers (tight arrays, unlike std140's 16-byte array stride).
layout(std430, set = 0, binding = 0) readonly buffer Spheres {
    Sphere spheres[];
};

// Descriptor set 0, binding 1: the image, one vec4 per pixel, row-major, top row first.
// A buffer rather than a storage image: no image layouts, no format to choose, and the
// host can read it directly once mapped.
layout(std430, set = 0, binding = 1) writeonly buffer Pixels {
    vec4 pixels[];
};

// Push constants: a few bytes written straight into the command buffer, no buffer or
// descriptor needed. Every Vulkan device offers at least 128 bytes of them.
layout(push_constant) uniform Params {
    uint width;
    uint height;
    uint sphere_count;
    float tan_half_fovy;  // tan(vertical field of view / 2)
    vec4 to_light;        // xyz: unit vector towards the light, w: its irradiance E
} params;

const float PI = 3.14159265358979;
const float AMBIENT = 0.1;          // constant ambient radiance, times albedo
const float SHADOW_OFFSET = 1e-3;   // how far along the normal shadow rays start
const float NO_HIT = 1e30;

// Ray–sphere: solve |o + t d - c|² = r² for t with |d| = 1. With f = o - c and
// b = <f, d>, the textbook discriminant b² - (|f|² - r²) cancels badly when the sphere is
// large or far away (the ground here has r = 100); r² - |f - b d|² is the same value
// computed without that cancellation (Haines et al., Ray Tracing Gems, ch. 7). The near
// root comes from q = -b - sign(b)·√disc as c/q, which again avoids subtracting two close
// numbers. ashray's own version with error bounds: intersect_sphere in
// shaders/lib/intersect.glsl.
float hit_sphere(vec3 o, vec3 d, Sphere s) {
    vec3 f = o - s.center_radius.xyz;
    float r = s.center_radius.w;
    float b = dot(f, d);
    vec3 l = f - b * d;
    float disc = r * r - dot(l, l);
    if (disc < 0.0) return NO_HIT;
    float c = dot(f, f) - r * r;
    float q = -b - (b >= 0.0 ? 1.0 : -1.0) * sqrt(disc);
    if (q == 0.0) return NO_HIT;
    float t0 = min(c / q, q);
    float t1 = max(c / q, q);
    if (t0 > 0.0) return t0;
    if (t1 > 0.0) return t1;
    return NO_HIT;
}

// The nearest sphere along the ray: its index, or -1, and the distance in `t`.
int nearest(vec3 o, vec3 d, out float t) {
    t = NO_HIT;
    int index = -1;
    for (uint i = 0u; i < params.sphere_count; i++) {
        float ti = hit_sphere(o, d, spheres[i]);
        if (ti < t) {
            t = ti;
            index = int(i);
        }
    }
    return index;
}

void main() {
    uvec2 pixel = gl_GlobalInvocationID.xy;
    // The dispatch is rounded up to whole workgroups, so some invocations fall outside
    // the image: they must not write (an out-of-bounds write is undefined behaviour).
    if (pixel.x >= params.width || pixel.y >= params.height) return;

    // Pinhole camera at the origin looking down -z, +y up, pixel rows growing downwards.
    // The ray goes through the pixel's centre (i + 0.5, j + 0.5) on an image plane at
    // distance 1 whose height is 2·tan(fovy/2).
    float aspect = float(params.width) / float(params.height);
    float x = (2.0 * (float(pixel.x) + 0.5) / float(params.width) - 1.0) * aspect * params.tan_half_fovy;
    float y = (1.0 - 2.0 * (float(pixel.y) + 0.5) / float(params.height)) * params.tan_half_fovy;
    vec3 origin = vec3(0.0);
    vec3 dir = normalize(vec3(x, y, -1.0));

    float t;
    int index = nearest(origin, dir, t);
    vec3 color;
    if (index < 0) {
        // Sky: white at the horizon to light blue overhead.
        color = mix(vec3(1.0), vec3(0.5, 0.7, 1.0), 0.5 * (dir.y + 1.0));
    } else {
        Sphere s = spheres[index];
        vec3 p = origin + t * dir;
        vec3 n = normalize(p - s.center_radius.xyz);
        vec3 l = params.to_light.xyz;
        float cos_theta = max(dot(n, l), 0.0);
        // Shadow ray: start a little above the surface, or rounding error in p puts the
        // origin just inside the sphere and the ray "hits" its own surface (shadow acne).
        float visibility = 1.0;
        if (cos_theta > 0.0) {
            float ts;
            if (nearest(p + SHADOW_OFFSET * n, l, ts) >= 0) visibility = 0.0;
        }
        // Lambert: f_r = albedo / π, so the reflected radiance of irradiance E arriving
        // at angle θ is (albedo / π) · E · cos θ.
        vec3 albedo = s.albedo.rgb;
        color = albedo / PI * params.to_light.w * cos_theta * visibility + albedo * AMBIENT;
    }
    pixels[pixel.y * params.width + pixel.x] = vec4(color, 1.0);
}
