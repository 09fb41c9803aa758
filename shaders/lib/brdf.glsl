// The reflectance models of the shading ladder (docs/shading.md) and Fresnel terms, for direct
// light. Mirrored in src/render/cpu/brdf.rs; the f64 formulas and their checks against
// quadrature (energy, reciprocity, normalisation) are in src/brdf.rs.
//
// Notation: n the unit (shading) normal, l towards the light, v towards the viewer,
// h = (l + v)/|l + v|. Every model is
//     f_r = k_d/π · (1 − F) + F · lobe          (F = k_s and no (1 − F) without Fresnel)
// and the functions return f_r·<n,l>, the integrand of the reflection equation. That
// way Phong's 1/<n,l> and the microfacet 1/(4<n,l><n,v>) cancel against the cosine
// analytically rather than dividing by a grazing cosine in float.

const float PI = 3.14159265358979;

// Exact unpolarised Fresnel reflectance of a dielectric interface:
// r_s = (n1 cosi - n2 cost)/(n1 cosi + n2 cost), r_p = (n2 cosi - n1 cost)/(n2 cosi + n1 cost),
// F = (r_s² + r_p²)/2; F = 1 past the critical angle (total internal reflection).
float fresnel_dielectric(float cos_i, float n1, float n2) {
    // Callers pass <n,v> or <v,h>, never negative in exact arithmetic; rounding can make
    // them so (h from a nearly cancelling l + v), and then n1 cos_i + n2 cos_t passes
    // through 0 and F explodes. Clamped as Schlick and the conductor are (found by the
    // parity probes, tests/parity.rs).
    cos_i = clamp(cos_i, 0.0, 1.0);
    float eta = n1 / n2;
    float sin2_t = eta * eta * max(0.0, 1.0 - cos_i * cos_i);
    if (sin2_t >= 1.0) return 1.0;
    float cos_t = sqrt(max(0.0, 1.0 - sin2_t));  // clamp before the root: rounding can push 1 - sin² below 0
    float rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
    float rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t);
    return 0.5 * (rs * rs + rp * rp);
}

// Schlick (1994): F = F0 + (F90 - F0)(1 - cos θ)^5, with F90 = 1 in Schlick's own
// form; glTF's KHR_materials_specular lowers F90 for dielectrics.
vec3 fresnel_schlick(vec3 f0, float f90, float c) {
    float m = 1.0 - clamp(c, 0.0, 1.0);
    float m2 = m * m;
    return f0 + (vec3(f90) - f0) * (m2 * m2 * m);
}

// Exact unpolarised reflectance (|r_s|² + |r_p|²)/2 of a conductor with complex IOR
// n + ik seen from air, in closed real form (pbrt-v3's FrConductor; a² + b² =
// |η² - sin²θ|, a = Re √(η² - sin²θ)). src/render/cpu/brdf.rs checks it against the
// complex-arithmetic form of src/brdf.rs.
float fresnel_conductor(float c, float n, float k) {
    c = clamp(c, 0.0, 1.0);
    float c2 = c * c;
    float s2 = 1.0 - c2;
    float n2 = n * n;
    float k2 = k * k;
    float t0 = n2 - k2 - s2;
    float a2b2 = sqrt(max(t0 * t0 + 4.0 * n2 * k2, 0.0));
    float t1 = a2b2 + c2;
    float a = sqrt(max(0.5 * (a2b2 + t0), 0.0));
    float t2 = 2.0 * c * a;
    float rs = (t1 - t2) / (t1 + t2);
    float t3 = c2 * a2b2 + s2 * s2;
    float t4 = t2 * s2;
    float rp = rs * (t3 - t4) / (t3 + t4);
    return 0.5 * (rp + rs);
}

bool has_fresnel(Material m) {
    return (HAS_FRESNEL_SCHLICK || HAS_FRESNEL_DIELECTRIC || HAS_FRESNEL_CONDUCTOR)
        && m.fresnel != FRESNEL_NONE;
}

// The material's F at cos θ (per channel), or k_s itself without a Fresnel mode.
vec3 fresnel_term(Material m, float c) {
    if (HAS_FRESNEL_SCHLICK && m.fresnel == FRESNEL_SCHLICK) return fresnel_schlick(m.specular, m.f90, c);
    if (HAS_FRESNEL_DIELECTRIC && m.fresnel == FRESNEL_DIELECTRIC) {
        return m.specular * fresnel_dielectric(c, 1.0, m.ior);
    }
    if (HAS_FRESNEL_CONDUCTOR && m.fresnel == FRESNEL_CONDUCTOR) {
        return m.specular * vec3(fresnel_conductor(c, m.conductor_n.x, m.conductor_k.x),
                                 fresnel_conductor(c, m.conductor_n.y, m.conductor_k.y),
                                 fresnel_conductor(c, m.conductor_n.z, m.conductor_k.z));
    }
    return m.specular;
}

// x^e with x^0 = 1 (GLSL leaves pow(0, 0) undefined).
float power(float x, float e) {
    return e == 0.0 ? 1.0 : pow(max(x, 0.0), e);
}

// Blinn-Phong lobe <n,h>^m in the unnormalised form f_r = k_s <n,h>^m (no energy
// normalisation: k_s is the peak value).
float blinn_phong(float n_dot_h, float m) {
    return power(n_dot_h, m);
}

// Beckmann D with RMS slope m: exp(-tan²θ_h/m²)/(π m² cos⁴θ_h), with tan²θ_h written
// |n×h|²/<n,h>²: 1 - <n,h>² cancels in float near the peak, the cross product does not.
float beckmann_d(float nh, float s2, float m) {
    if (nh <= 0.0) return 0.0;
    float c2 = nh * nh;
    float m2 = m * m;
    return exp(-s2 / (m2 * c2)) / (PI * m2 * c2 * c2);
}

// GGX / Trowbridge-Reitz D = α²/(π(<n,h>²(α² - 1) + 1)²), the denominator rewritten as
// α²<n,h>² + |n×h|² for the same reason.
float ggx_d(float nh, float s2, float alpha) {
    if (nh <= 0.0) return 0.0;
    float a2 = alpha * alpha;
    float d = a2 * nh * nh + s2;
    return a2 / (PI * d * d);
}

// Height-correlated Smith visibility V = G2/(4<n,l><n,v>) (Heitz 2014; glTF Appendix B).
float ggx_visibility(float nl, float nv, float alpha) {
    float a2 = alpha * alpha;
    float gv = nl * sqrt(nv * nv * (1.0 - a2) + a2);
    float gl = nv * sqrt(nl * nl * (1.0 - a2) + a2);
    return gv + gl > 0.0 ? 0.5 / (gv + gl) : 0.0;
}

// The model's lobe times <n,l>, without F. Callers ensure <n,l> > 0 and <n,v> > 0.
float lobe_cos(Material m, vec3 n, vec3 l, vec3 v, vec3 h, float nl, float nv) {
    float nh = dot(n, h);
    if (HAS_GGX && m.model == MODEL_GGX) {
        vec3 c = cross(n, h);
        return ggx_d(nh, dot(c, c), m.roughness) * ggx_visibility(nl, nv, m.roughness) * nl;
    }
    if (HAS_COOK_TORRANCE && m.model == MODEL_COOK_TORRANCE) {
        // V-cavity G = min(1, 2<n,h><n,v>/<v,h>, 2<n,h><n,l>/<v,h>); D G/(4<n,l><n,v>) · <n,l>.
        vec3 c = cross(n, h);
        float vh = dot(v, h);
        float g = min(1.0, 2.0 * nh * min(nv, nl) / vh);
        return beckmann_d(nh, dot(c, c), m.roughness) * g / (4.0 * nv);
    }
    if (HAS_PHONG && m.model == MODEL_PHONG) {
        // <v, r_l>^n / <n,l> · <n,l>, r_l = 2<n,l>n - l the mirrored light direction.
        return power(dot(2.0 * nl * n - l, v), m.shininess);
    }
    if (HAS_BLINN_PHONG) return blinn_phong(nh, m.shininess) * nl;
    return 0.0;
}

// The material has a specular lobe for direct light.
bool has_lobe(Material m) {
    return (HAS_BLINN_PHONG || HAS_PHONG || HAS_COOK_TORRANCE || HAS_GGX)
        && (has_fresnel(m) || m.specular != vec3(0.0));
}

// f_r·<n,l> for a light in direction l with <n,l> > 0. kd is the diffuse part k_d/π
// (zero for metals and glass); the specular lobe is scaled by lobe_weight, 0 leaving it
// out (see direct_light: a mirror ray carries part or all of an area light's reflection).
vec3 brdf_cos(Material m, vec3 kd, vec3 n, vec3 l, vec3 v, float lobe_weight) {
    float nl = dot(n, l);
    float nv = dot(n, v);
    vec3 f = kd * nl;
    bool fres = has_fresnel(m);
    bool lobe = lobe_weight > 0.0 && has_lobe(m);
    if (nv <= 0.0 || !(fres || lobe)) return f;
    vec3 h = normalize(l + v);  // l + v != 0: <n,l> > 0 and <n,v> > 0
    // Fresnel of a microfacet reflection is evaluated at <v,h> (= <l,h>).
    vec3 F = fresnel_term(m, dot(v, h));
    if (fres) f *= vec3(1.0) - F;
    if (lobe) f += lobe_weight * F * lobe_cos(m, n, l, v, h, nl, nv);
    return f;
}
