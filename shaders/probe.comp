#version 460
// Per-function probes for the GPU/CPU parity test (tests/parity.rs, host side in
// src/render/probe.rs): one invocation per case of a buffer, each calling ONE function
// of the renderer's GLSL library on the case's arguments and writing what it returned.
// The library files are #included as they are, so the code under test is the code
// trace.comp runs; the test calls the twin in src/render/cpu/ on the same inputs and
// compares the results bit by bit (or within a stated ulp bound).
//
// Unlike rays.comp and texels.comp this kernel needs no scene: it includes only the
// libraries that are pure functions of their arguments (no scene buffers), and brings
// its own three bindings. The one scene read they make, area_light_cdf (the binary
// search of choose_area_light), is defined here on the probe's own cdf array.
#extension GL_GOOGLE_include_directive : require

layout(local_size_x_id = 1, local_size_y_id = 2, local_size_z = 1) in;

// No KERNEL_* macro: the constants, structs and push constants, none of the
// renderer's bindings (this kernel brings its own three); PROBE_FUNCTIONS adds the
// function numbers P_* (from the table in src/interface_table.rs, as the host's Func).
#define PROBE_FUNCTIONS
#include "lib/interface.glsl"

// One case: the function (head.x), up to three integer arguments (head.yzw), seven rows
// of float arguments (integers among them go by their bits) and a material. 256 bytes;
// src/render/probe.rs (ProbeCase) is the host's twin of this struct.
struct ProbeCase {
    uvec4 head;
    vec4 a[7];
    Material m;
};

layout(std430, set = 0, binding = 0) readonly buffer Cases { ProbeCase cases[]; };
// Four rows of results per case (ProbeResult on the host); integers by their bits.
layout(std430, set = 0, binding = 1) writeonly buffer Results { vec4 results[]; };
// The cumulative distribution choose_area_light searches (the scene's AreaLight::cdf).
layout(std430, set = 0, binding = 2) readonly buffer Cdf { float cdf_data[]; };

float area_light_cdf(uint i) { return cdf_data[i]; }

#include "lib/rng.glsl"
#include "lib/camera.glsl"
#include "lib/intersect.glsl"
#include "lib/brdf.glsl"
#include "lib/area_lights.glsl"
#include "lib/lights.glsl"
#include "lib/sampling.glsl"


// Four vec4 rows as the struct they hold (the same std430 bytes as the scene's).
AreaLight area_light_of(vec4 a, vec4 b, vec4 c, vec4 d) {
    return AreaLight(a.xyz, floatBitsToUint(a.w), b.xyz, b.w, c.xyz, c.w, d.xyz, d.w);
}

Light light_of(vec4 a, vec4 b, vec4 c, vec4 d) {
    return Light(a.xyz, floatBitsToUint(a.w), b.xyz, b.w, c.xyz, c.w, d.x, float[3](0.0, 0.0, 0.0));
}

float bits(bool b) { return uintBitsToFloat(b ? 1u : 0u); }

void main() {
    uint group = gl_WorkGroupSize.x * gl_WorkGroupSize.y;
    uint i = gl_WorkGroupID.x * group + gl_LocalInvocationIndex;
    if (i >= uint(cases.length())) return;
    ProbeCase c = cases[i];
    vec4 a0 = c.a[0];
    vec4 a1 = c.a[1];
    vec4 a2 = c.a[2];
    vec4 a3 = c.a[3];
    vec4 a4 = c.a[4];
    vec4 a5 = c.a[5];
    vec4 r[4] = vec4[4](vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0));
    switch (c.head.x) {
    case P_PCG_HASH:
        r[0].x = uintBitsToFloat(pcg_hash(c.head.y));
        break;
    case P_RANDOM01:
        r[0].x = random01(c.head.y, c.head.z, c.head.w, floatBitsToUint(a0.x));
        break;
    case P_PIXEL_JITTER:
        r[0].xy = pixel_jitter(c.head.y, c.head.z, c.head.w);
        break;
    case P_FRESNEL_DIELECTRIC:
        r[0].x = fresnel_dielectric(a0.x, a0.y, a0.z);
        break;
    case P_FRESNEL_SCHLICK:
        r[0].xyz = fresnel_schlick(a0.xyz, a0.w, a1.x);
        break;
    case P_FRESNEL_CONDUCTOR:
        r[0].x = fresnel_conductor(a0.x, a0.y, a0.z);
        break;
    case P_FRESNEL_TERM:
        r[0].xyz = fresnel_term(c.m, a0.x);
        break;
    case P_POWER:
        r[0].x = power(a0.x, a0.y);
        break;
    case P_BECKMANN_D:
        r[0].x = beckmann_d(a0.x, a0.y, a0.z);
        break;
    case P_GGX_D:
        r[0].x = ggx_d(a0.x, a0.y, a0.z);
        break;
    case P_GGX_VISIBILITY:
        r[0].x = ggx_visibility(a0.x, a0.y, a0.z);
        break;
    case P_BRDF_COS:
        // kd, lobe weight; n, l, v.
        r[0].xyz = brdf_cos(c.m, a0.xyz, a1.xyz, a2.xyz, a3.xyz, a0.w);
        break;
    case P_BASIS: {
        vec3 b1;
        vec3 b2;
        basis(a0.xyz, b1, b2);
        r[0].xyz = b1;
        r[1].xyz = b2;
        break;
    }
    case P_CHOOSE_AREA_LIGHT:
        r[0].x = uintBitsToFloat(choose_area_light(a0.x, c.head.y));
        break;
    case P_SAMPLE_AREA_LIGHT: {
        // The light in rows 0-3, p in row 4, u in row 5.
        LightSample ls = sample_area_light(area_light_of(a0, a1, a2, a3), a4.xyz, a5.xy);
        r[0] = vec4(ls.q, bits(ls.valid));
        r[1].xyz = ls.weight;
        break;
    }
    case P_POSITIONAL_IRRADIANCE: {
        vec3 l;
        float dist;
        vec3 e;
        bool lit = positional_irradiance(light_of(a0, a1, a2, a3), a4.xyz, l, dist, e);
        r[0] = vec4(l, dist);
        r[1] = vec4(e, bits(lit));
        break;
    }
    case P_OFFSET_RAY:
        r[0].xyz = offset_ray(a0.xyz, a1.xyz, a2.xyz);
        break;
    case P_CAMERA_RAY: {
        // The camera is the push constants' (one per dispatch).
        vec3 o;
        vec3 d;
        camera_ray(a0.xy, o, d);
        r[0].xyz = o;
        r[1].xyz = d;
        break;
    }
    case P_INTERSECT_TRIANGLE: {
        // o, d (tmax in its w), then the vertices a, b, c.
        float t;
        float u;
        float v;
        bool hit = intersect_triangle(a0.xyz, ray_shear(a1.xyz), a2.xyz, a3.xyz, a4.xyz, a1.w, t, u, v);
        r[0] = vec4(t, u, v, bits(hit));
        break;
    }
    case P_INTERSECT_SPHERE: {
        // o, d (tmax in its w), the centre (radius in its w).
        float t;
        bool hit = intersect_sphere(a0.xyz, a1.xyz, a2.xyz, a2.w, a1.w, t);
        r[0] = vec4(t, 0.0, 0.0, bits(hit));
        break;
    }
    case P_SAMPLE_LOBE:
        // n, v, u: the material's lobe sampler and the cosine sampler.
        r[0].xyz = sample_lobe(c.m, a0.xyz, a1.xyz, a2.xy);
        r[1].xyz = sample_cosine(a0.xyz, a2.xy);
        break;
    case P_LOBE_PDF:
        // n, l, v: the lobe's and the cosine sampler's densities.
        r[0].x = lobe_pdf(c.m, a0.xyz, a1.xyz, a2.xyz);
        r[0].y = cosine_pdf(a0.xyz, a1.xyz);
        break;
    default:
        break;
    }
    for (uint k = 0u; k < 4u; k++) results[4u * i + k] = r[k];
}
