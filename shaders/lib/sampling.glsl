// Importance sampling of the shading ladder's lobes for the path tracer, mirrored in
// src/render/cpu/sample.rs (derivations: docs/path-tracing.md). Each sampler maps two
// uniforms in [0, 1) to a direction l about the unit normal n and has the matching
// solid-angle density: the path tracer needs it to weight a sample (f·cos/pdf) and, for
// multiple importance sampling, to ask how likely a direction found by light sampling
// would have been under the BSDF. Half-vector samplers pick a microfacet normal h and
// reflect v about it (l = 2<v,h>h - v), changing the density by dω_h/dω_l = 1/(4<v,h>).
// A microfacet facing away from v (<v,h> <= 0) reflects nothing: the sampler returns the
// zero vector, and the density, which counts only directions returned, integrates to
// less than 1 by that share. A direction below the surface is returned as it is; the
// caller gives it no weight.
// Needs brdf (the distributions) and area_lights (basis).

// What one vertex of a path can do next, and how likely the sampler picks each part
// (path.glsl builds it; direct_light reads it for its MIS weights).
struct Lobes {
    vec3 kd;            // the diffuse part k_d/π, as direct light sees it
    float lobe_weight;  // the lobe's share of area and indirect light (the mirror has the rest)
    vec4 p;             // probabilities of: diffuse, lobe, mirror reflection, refraction
    vec3 mirror;        // the mirror reflection's weight
    vec3 refract;       // the refraction's weight (1 - F)·tint·η²
    float eta;          // n1/n2 across the surface, along the incoming ray
};

// What a vertex without lobes to sample passes for `Lobes` (Whitted's, and the path's
// last).
Lobes no_lobes() {
    return Lobes(vec3(0.0), 0.0, vec4(0.0), vec3(0.0), vec3(0.0), 1.0);
}

// x in the frame (b1, b2, n) of the unit normal n, to world space.
vec3 frame_to_world(vec3 n, vec3 x) {
    vec3 b1;
    vec3 b2;
    basis(n, b1, b2);
    return x.x * b1 + x.y * b2 + x.z * n;
}

// A unit vector at polar angle θ (given by cos θ) and azimuth 2π·u about n.
vec3 around(vec3 n, float cos_t, float u) {
    float sin_t = sqrt(max(0.0, 1.0 - cos_t * cos_t));
    float phi = 2.0 * PI * u;
    return frame_to_world(n, vec3(sin_t * cos(phi), sin_t * sin(phi), cos_t));
}

vec3 reflect_about(vec3 v, vec3 h) {
    return 2.0 * dot(v, h) * h - v;
}

// v reflected about the microfacet normal h, or zero where h faces away from v.
vec3 reflect_facet(vec3 v, vec3 h) {
    return dot(v, h) > 0.0 ? reflect_about(v, h) : vec3(0.0);
}

// (l + v)/|l + v|, or zero when they cancel.
vec3 half_vector(vec3 l, vec3 v) {
    vec3 h = l + v;
    float len = length(h);
    return len > 0.0 ? h / len : vec3(0.0);
}

// Cosine-weighted hemisphere: pdf <n,l>/π, the Lambert term's own shape.
vec3 sample_cosine(vec3 n, vec2 u) {
    return around(n, sqrt(max(0.0, 1.0 - u.x)), u.y);
}

float cosine_pdf(vec3 n, vec3 l) {
    return max(dot(n, l), 0.0) / PI;
}

// Blinn-Phong: h with density (m+1)/(2π)·<n,h>^m.
vec3 sample_blinn_phong(vec3 n, vec3 v, float m, vec2 u) {
    return reflect_facet(v, around(n, pow(u.x, 1.0 / (m + 1.0)), u.y));
}

float blinn_phong_pdf(vec3 n, vec3 l, vec3 v, float m) {
    vec3 h = half_vector(l, v);
    float nh = dot(n, h);
    float vh = dot(v, h);
    if (nh <= 0.0 || vh <= 0.0) return 0.0;
    return (m + 1.0) / (2.0 * PI) * power(nh, m) / (4.0 * vh);
}

// Phong: l about the mirror direction r_v = 2<n,v>n - v with density (e+1)/(2π)·<l,r_v>^e.
vec3 sample_phong(vec3 n, vec3 v, float e, vec2 u) {
    return around(reflect_about(v, n), pow(u.x, 1.0 / (e + 1.0)), u.y);
}

float phong_pdf(vec3 n, vec3 l, vec3 v, float e) {
    float c = dot(l, reflect_about(v, n));
    if (c <= 0.0) return 0.0;
    return (e + 1.0) / (2.0 * PI) * power(c, e);
}

// Beckmann with RMS slope m: h with density D(h)<n,h> (tan²θ_h = -m² ln(1 - u)).
vec3 sample_beckmann(vec3 n, vec3 v, float m, vec2 u) {
    float tan2 = -m * m * log(1.0 - u.x);
    return reflect_facet(v, around(n, 1.0 / sqrt(1.0 + tan2), u.y));
}

float beckmann_pdf(vec3 n, vec3 l, vec3 v, float m) {
    vec3 h = half_vector(l, v);
    float nh = dot(n, h);
    float vh = dot(v, h);
    if (nh <= 0.0 || vh <= 0.0) return 0.0;
    vec3 c = cross(n, h);
    return beckmann_d(nh, dot(c, c), m) * nh / (4.0 * vh);
}

// Smith's masking G1(v) of GGX.
float ggx_g1(float nv, float alpha) {
    float a2 = alpha * alpha;
    return 2.0 * nv / (nv + sqrt(a2 + (1.0 - a2) * nv * nv));
}

// GGX visible normals (Heitz 2018, "Sampling the GGX Distribution of Visible Normals",
// JCGT 7(4)): h with density G1(v)·max(0,<v,h>)·D(h)/<n,v>, only normals v can see, so
// the weight is nearly constant. Needs <n,v> > 0.
vec3 sample_ggx(vec3 n, vec3 v, float alpha, vec2 u) {
    vec3 b1;
    vec3 b2;
    basis(n, b1, b2);
    vec3 vl = vec3(dot(v, b1), dot(v, b2), dot(v, n));
    // The view direction in the hemisphere configuration (α stretched to 1).
    vec3 vh = normalize(vec3(alpha * vl.x, alpha * vl.y, vl.z));
    float len2 = vh.x * vh.x + vh.y * vh.y;
    vec3 t1 = len2 > 0.0 ? vec3(-vh.y, vh.x, 0.0) / sqrt(len2) : vec3(1.0, 0.0, 0.0);
    vec3 t2 = cross(vh, t1);
    // A point on the projected disk, its far half squeezed by the projection.
    float r = sqrt(u.x);
    float phi = 2.0 * PI * u.y;
    float p1 = r * cos(phi);
    float s = 0.5 * (1.0 + vh.z);
    float p2 = (1.0 - s) * sqrt(max(0.0, 1.0 - p1 * p1)) + s * r * sin(phi);
    vec3 nh = p1 * t1 + p2 * t2 + sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
    // Back to the ellipsoid configuration.
    vec3 hl = normalize(vec3(alpha * nh.x, alpha * nh.y, max(nh.z, 0.0)));
    return reflect_about(v, hl.x * b1 + hl.y * b2 + hl.z * n);
}

float ggx_pdf(vec3 n, vec3 l, vec3 v, float alpha) {
    vec3 h = half_vector(l, v);
    float nh = dot(n, h);
    float vh = dot(v, h);
    float nv = dot(n, v);
    if (nh <= 0.0 || vh <= 0.0 || nv <= 0.0) return 0.0;
    vec3 c = cross(n, h);
    return ggx_g1(nv, alpha) * ggx_d(nh, dot(c, c), alpha) / (4.0 * nv);
}

// The density of the material's lobe sampler for direction l.
float lobe_pdf(Material m, vec3 n, vec3 l, vec3 v) {
    if (HAS_GGX && m.model == MODEL_GGX) return ggx_pdf(n, l, v, m.roughness);
    if (HAS_COOK_TORRANCE && m.model == MODEL_COOK_TORRANCE) return beckmann_pdf(n, l, v, m.roughness);
    if (HAS_PHONG && m.model == MODEL_PHONG) return phong_pdf(n, l, v, m.shininess);
    return blinn_phong_pdf(n, l, v, m.shininess);
}

vec3 sample_lobe(Material m, vec3 n, vec3 v, vec2 u) {
    if (HAS_GGX && m.model == MODEL_GGX) return sample_ggx(n, v, m.roughness, u);
    if (HAS_COOK_TORRANCE && m.model == MODEL_COOK_TORRANCE) return sample_beckmann(n, v, m.roughness, u);
    if (HAS_PHONG && m.model == MODEL_PHONG) return sample_phong(n, v, m.shininess, u);
    return sample_blinn_phong(n, v, m.shininess, u);
}

// The solid-angle density with which sample_bsdf (path.glsl) picks direction l among the
// non-delta parts: the mixture of the diffuse and the lobe sampler, about the shading
// normal n.
float bsdf_pdf(Lobes lb, Material m, vec3 n, vec3 l, vec3 v) {
    float pdf = 0.0;
    if (lb.p.x > 0.0) pdf += lb.p.x * cosine_pdf(n, l);
    if (lb.p.y > 0.0) pdf += lb.p.y * lobe_pdf(m, n, l, v);
    return pdf;
}

// The power heuristic (β = 2) for a sample of density a against another strategy's b
// (both times their sample counts): a²/(a² + b²), with neither overflow nor 0/0.
float power_heuristic(float a, float b) {
    if (a <= 0.0) return 0.0;
    float r = b / a;
    return 1.0 / (1.0 + r * r);
}
