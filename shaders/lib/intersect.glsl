// Ray-primitive intersections, mirrored line by line in src/render/cpu/intersect.rs.
// A ray is o + t*d; every test accepts only 0 < t < tmax (seed-notes: "smallest t > 0").

// The largest finite float stands for "no limit" (tmax of camera rays, distance of a
// directional light): GLSL has no constant infinity, and FLT_MAX compares the same way.
const float INF = 3.402823466e38;

// Möller–Trumbore (1997), exactly the seed's form: ab = b-a, ac = c-a, ap = o-a,
// f = d x ac, g = ap x ab, [t,u,v] = [<g,ac>, <f,ap>, <g,d>] / <f,ab>.
// No epsilon on the determinant: an absolute cut rejects small triangles of real meshes
// (lessons-from-peers); only an exactly parallel ray (det == 0) is a miss.
bool intersect_triangle(vec3 o, vec3 d, vec3 a, vec3 b, vec3 c, float tmax,
                        out float t, out float u, out float v) {
    vec3 ab = b - a;
    vec3 ac = c - a;
    vec3 ap = o - a;
    vec3 f = cross(d, ac);
    vec3 g = cross(ap, ab);
    float det = dot(f, ab);
    t = 0.0; u = 0.0; v = 0.0;
    if (det == 0.0) return false;
    float inv_det = 1.0 / det;
    t = dot(g, ac) * inv_det;
    u = dot(f, ap) * inv_det;
    v = dot(g, d) * inv_det;
    return u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < tmax;
}

// Sphere: <d,d>t² + 2<d,f>t + <f,f> - r² = 0 with f = o - c. Departs from the seed's
// textbook discriminant b² - ac, which cancels catastrophically for large or distant
// spheres: b² - ac = a·(r² - |f - (b/a)d|²) (Haines et al., Ray Tracing Gems ch. 7),
// and the roots come from q = -b - sign(b)√disc as t0 = c/q, t1 = q/a (no cancellation).
bool intersect_sphere(vec3 o, vec3 d, vec3 center, float radius, float tmax, out float t) {
    vec3 f = o - center;
    float a = dot(d, d);
    float b = dot(f, d);
    float c = dot(f, f) - radius * radius;
    vec3 l = f - (b / a) * d;
    float disc = a * (radius * radius - dot(l, l));
    t = 0.0;
    if (disc < 0.0) return false;
    float q = -b - (b >= 0.0 ? 1.0 : -1.0) * sqrt(disc);
    if (q == 0.0) return false;  // b = 0 and tangent: the origin is on the surface
    float t0 = c / q;
    float t1 = q / a;
    float near = min(t0, t1);
    float far = max(t0, t1);
    if (near > 0.0 && near < tmax) { t = near; return true; }
    if (far > 0.0 && far < tmax) { t = far; return true; }
    return false;
}

// Plane <n,x> = offset: t = (offset - <n,o>) / <n,d>; <n,d> == 0 is parallel (miss).
bool intersect_plane(vec3 o, vec3 d, vec3 n, float offset, float tmax, out float t) {
    float denom = dot(n, d);
    t = 0.0;
    if (denom == 0.0) return false;
    t = (offset - dot(n, o)) / denom;
    return t > 0.0 && t < tmax;
}

// 1/d with zero (and denormal-small) components replaced by ±2^-80, keeping the sign bit.
// The seed's slab test divides by d_x; for d_x = ±0 that is ±inf, and (a_x - o_x)·inf is
// NaN when the origin lies on the slab plane. With |1/d| ≤ 2^80 every product stays
// finite for scene coordinates < 2^48, and the sign still picks the right slab side.
vec3 safe_inverse(vec3 d) {
    float tiny = uintBitsToFloat(0x17800000u);  // 2^-80 (not a GLSL constant expression)
    vec3 signed_tiny = uintBitsToFloat((floatBitsToUint(d) & 0x80000000u) | 0x17800000u);
    return 1.0 / mix(d, signed_tiny, lessThan(abs(d), vec3(tiny)));
}

// Axes along which the ray is parallel (|d| below the 2^-80 of safe_inverse).
bvec3 parallel_axes(vec3 d) {
    return lessThan(abs(d), vec3(uintBitsToFloat(0x17800000u)));
}

// Slab test (seed-notes), branch-free. Returns the entry distance in `tnear`.
// On a parallel axis the seed's rule applies exactly: the slab is the whole line when
// a_x <= o_x <= b_x (inclusive, so a ray running along a face is not lost), else the
// ±2^80-scaled bounds already have equal signs and reject it.
bool intersect_box(vec3 bmin, vec3 bmax, vec3 o, vec3 inv_d, bvec3 parallel, float tmax,
                   out float tnear) {
    vec3 t1 = (bmin - o) * inv_d;
    vec3 t2 = (bmax - o) * inv_d;
    vec3 lo = min(t1, t2);
    vec3 hi = max(t1, t2);
    bvec3 inside = bvec3(uvec3(parallel) * uvec3(greaterThanEqual(o, bmin)) * uvec3(lessThanEqual(o, bmax)));
    lo = mix(lo, vec3(-INF), inside);
    hi = mix(hi, vec3(INF), inside);
    tnear = max(max(lo.x, lo.y), max(lo.z, 0.0));
    float tfar = min(min(hi.x, hi.y), min(hi.z, tmax));
    return tnear <= tfar;
}

// Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
// Gems ch. 6): move the origin off the surface along the normal by a fixed number of ulps
// (scale-aware, unlike a fixed epsilon), or by a tiny absolute step near the origin where
// ulps are denormal-small.
vec3 offset_ray(vec3 p, vec3 n) {
    const float origin = 1.0 / 32.0;
    const float float_scale = 1.0 / 65536.0;
    const float int_scale = 256.0;
    ivec3 of_i = ivec3(int_scale * n);
    vec3 p_i = intBitsToFloat(floatBitsToInt(p) + ivec3(
        p.x < 0.0 ? -of_i.x : of_i.x,
        p.y < 0.0 ? -of_i.y : of_i.y,
        p.z < 0.0 ? -of_i.z : of_i.z));
    return vec3(abs(p.x) < origin ? p.x + float_scale * n.x : p_i.x,
                abs(p.y) < origin ? p.y + float_scale * n.y : p_i.y,
                abs(p.z) < origin ? p.z + float_scale * n.z : p_i.z);
}
