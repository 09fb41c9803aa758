// Lights with area: emissive spheres, quad lights and emissive triangles, sampled for
// soft shadows. Mirrored in src/render/cpu/area.rs. Needs buffers, intersect.

// An orthonormal basis (b1, b2) perpendicular to the unit vector n, without the
// branch-and-normalise of the classic construction (Duff et al. 2017, "Building an
// Orthonormal Basis, Revisited", JCGT 6(1)).
void basis(vec3 n, out vec3 b1, out vec3 b2) {
    float sgn = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sgn + n.z);
    float b = n.x * n.y * a;
    b1 = vec3(1.0 + sgn * n.x * n.x * a, sgn * b, -sgn * n.x);
    b2 = vec3(b, sgn + n.y * n.y * a, -n.y);
}

// The light a sample u in [0, 1) chooses: the first i with u < cdf[i] (binary search;
// the host makes the last cdf exactly 1).
uint choose_area_light(float u, uint count) {
    uint lo = 0u;
    uint hi = count - 1u;
    while (lo < hi) {
        uint mid = lo + (hi - lo) / 2u;
        if (u < area_light_cdf(mid)) hi = mid; else lo = mid + 1u;
    }
    return lo;
}

// Whether a point at squared distance d2 from the centre c of a sphere of radius r is
// outside it, by more than a point computed on its surface can be off (4γ₅ of the
// coordinates): from on or inside a sphere, cone sampling sees nothing of it (a point on
// the surface would see only itself, at t = 0, and which side rounding puts it on is
// noise).
bool outside_sphere(vec3 c, float r, float d2) {
    float reach = r + 4.0 * GAMMA_5 * (max(abs(c.x), max(abs(c.y), abs(c.z))) + r);
    return d2 > reach * reach;
}

struct LightSample {
    vec3 q;        // the sampled point, moved off the light's surface towards p
    vec3 weight;   // radiance / pdf in solid angle at p
    float pdf;     // that pdf (for multiple importance sampling)
    bool valid;
};

// A point on light `a` as seen from p, for the two uniforms u.
//   Sphere: uniform over the cone of directions it subtends (pbrt-v4 §12.2.2): pdf
//     1/(2π(1 - cos θ_max)) in solid angle, sin²θ_max = r²/d². 1 - cos θ_max is
//     computed as sin²θ_max/(1 + cos θ_max), exact for tiny, distant spheres where
//     1 - cos θ_max would cancel to 0. A point inside or on the sphere gets nothing.
//   Quad, triangle: uniform over the area, pdf 1/A in area, d²/(A |cos θ_l|) in solid
//     angle (triangle: the square-root warp of Turk 1990).
LightSample sample_area_light(AreaLight a, vec3 p, vec2 u) {
    LightSample ls;
    ls.valid = false;
    ls.q = vec3(0.0);
    ls.weight = vec3(0.0);
    ls.pdf = 0.0;
    vec3 q;
    vec3 nq;
    vec3 err;
    if (a.kind == AREA_SPHERE) {
        vec3 to_c = a.p0 - p;
        float d2 = dot(to_c, to_c);
        float r2 = a.radius * a.radius;
        if (!outside_sphere(a.p0, a.radius, d2)) return ls;
        float d = sqrt(d2);
        vec3 w = to_c / d;
        float sin2_max = r2 / d2;
        float one_minus_cos_max = sin2_max / (1.0 + sqrt(max(0.0, 1.0 - sin2_max)));
        float one_minus_cos = u.x * one_minus_cos_max;
        float cos_t = 1.0 - one_minus_cos;
        float sin2_t = one_minus_cos * (2.0 - one_minus_cos);
        float sin_t = sqrt(max(0.0, sin2_t));
        float phi = 2.0 * PI * u.y;
        vec3 b1;
        vec3 b2;
        basis(w, b1, b2);
        vec3 l = cos_t * w + sin_t * (cos(phi) * b1 + sin(phi) * b2);
        // The near intersection with the sphere along l.
        float t = d * cos_t - sqrt(max(0.0, r2 - d2 * sin2_t));
        q = p + t * l;
        nq = normalize(q - a.p0);
        err = GAMMA_7 * (abs(p) + abs(t * l) + abs(a.p0) + a.radius);
        ls.weight = a.radiance * (2.0 * PI * one_minus_cos_max);
        ls.pdf = 1.0 / (2.0 * PI * one_minus_cos_max);
    } else {
        float s = u.x;
        float t = u.y;
        float area_scale = 1.0;
        if ((a.kind & AREA_SHAPE) == AREA_TRIANGLE) {
            float su = sqrt(u.x);
            s = su * (1.0 - u.y);
            t = su * u.y;
            area_scale = 0.5;
        }
        q = a.p0 + s * a.e1 + t * a.e2;
        err = GAMMA_5 * (abs(a.p0) + abs(s * a.e1) + abs(t * a.e2));
        vec3 c = cross(a.e1, a.e2);
        float len = length(c);
        vec3 to_q = q - p;
        float d2 = dot(to_q, to_q);
        if (len == 0.0 || d2 == 0.0) return ls;
        nq = c / len;
        float facing = dot(nq, to_q);
        // A single-sided emitter emits from its front only (the side e1 × e2 faces,
        // the triangle's counter-clockwise side): a point behind it gets nothing.
        if ((a.kind & AREA_ONE_SIDED) != 0u && facing >= 0.0) return ls;
        float cos_l = abs(facing) * inversesqrt(d2);
        if (cos_l == 0.0) return ls;  // seen edge-on
        ls.weight = a.radiance * (area_scale * len * cos_l / d2);
        ls.pdf = d2 / (area_scale * len * cos_l);
    }
    // Move q off the surface on p's side (the front of a one-sided light), so that a
    // shadow ray ending at q cannot hit the light itself (the same offset every spawned
    // ray uses).
    ls.q = offset_ray(q, dot(nq, p - q) >= 0.0 ? nq : -nq, err);
    ls.valid = true;
    return ls;
}
