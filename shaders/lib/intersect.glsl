// Ray-primitive intersections, mirrored line by line in src/render/cpu/intersect.rs.
// A ray is o + t*d; every test accepts only 0 < t < tmax (the nearest hit in front of the origin).

// The largest finite float stands for "no limit" (tmax of camera rays, distance of a
// directional light): GLSL has no constant infinity, and FLT_MAX compares the same way.
const float INF = 3.402823466e38;

// Watertight ray/triangle intersection (Woop, Benthin & Wald, "Watertight Ray/Triangle
// Intersection", JCGT 2(1), 2013). Departs from the textbook Möller–Trumbore, whose edge
// tests each triangle computes from its own vertices, so that a ray aimed at the edge
// two triangles share can pass between them (a leak: `ashray stability` counts them).
// Here a per-ray permutation and shear make the ray the +z axis; each edge test is then
// the 2D cross product of two vertices in that frame, and the two triangles of an edge
// evaluate the same products with the operands swapped, which IEEE arithmetic negates
// exactly: a ray is on one side of every edge or on it (and then hits both triangles).
// `precise` forbids fusing products into FMAs, which would break that symmetry; the
// CPU reference (src/render/cpu/intersect.rs) rounds the same way. No epsilon anywhere:
// only a zero determinant (the ray in the triangle's plane, or a zero-area triangle)
// is a miss.
// One departure from the paper: the shear x - (d_x/d_z) z is multiplied through by d_z
// (x·d_z - d_x·z), which scales every edge function by d_z² > 0 and keeps its sign, so
// the edge tests need no division: devices whose 1/x is not correctly rounded (llvmpipe
// uses a reciprocal estimate) then take exactly the CPU reference's edge decisions.
// GAMMA_n = γₙ = nε/(1 − nε) for ε = 2⁻²⁴, rounded up: the classic bound on n roundings
// (lib/interface.glsl; the same f32 values as src/render/cpu/intersect.rs).

struct RayShear {
    uvec3 k;  // (kx, ky, kz): kz the axis of d's largest component
    vec3 s;   // (d[kx], d[ky], d[kz])
    vec3 d;   // d itself, for the plane test below
};

RayShear ray_shear(vec3 d) {
    vec3 ad = abs(d);
    uint kz = ad.x > ad.y ? (ad.x > ad.z ? 0u : 2u) : (ad.y > ad.z ? 1u : 2u);
    uint kx = kz == 2u ? 0u : kz + 1u;
    uint ky = kx == 2u ? 0u : kx + 1u;
    if (d[kz] < 0.0) {  // keep the winding of the sheared triangle
        uint tmp = kx;
        kx = ky;
        ky = tmp;
    }
    return RayShear(uvec3(kx, ky, kz), vec3(d[kx], d[ky], d[kz]), d);
}

bool intersect_triangle(vec3 o, RayShear r, vec3 a, vec3 b, vec3 c, float tmax,
                        out float t, out float u, out float v) {
    t = 0.0; u = 0.0; v = 0.0;
    vec3 pa = a - o;
    vec3 pb = b - o;
    vec3 pc = c - o;
    precise float ax = pa[r.k.x] * r.s.z - r.s.x * pa[r.k.z];
    precise float ay = pa[r.k.y] * r.s.z - r.s.y * pa[r.k.z];
    precise float bx = pb[r.k.x] * r.s.z - r.s.x * pb[r.k.z];
    precise float by = pb[r.k.y] * r.s.z - r.s.y * pb[r.k.z];
    precise float cx = pc[r.k.x] * r.s.z - r.s.x * pc[r.k.z];
    precise float cy = pc[r.k.y] * r.s.z - r.s.y * pc[r.k.z];
    precise float eu = cx * by - cy * bx;  // weight of a
    precise float ev = ax * cy - ay * cx;  // weight of b
    precise float ew = bx * ay - by * ax;  // weight of c
    // Both sides are accepted (two-sided triangles); mixed signs are a miss.
    if ((eu < 0.0 || ev < 0.0 || ew < 0.0) && (eu > 0.0 || ev > 0.0 || ew > 0.0)) return false;
    float det = eu + ev + ew;
    if (det == 0.0) return false;
    // The edge functions carry d_z², the sum below d_z³: t = T / (det·d_z).
    precise float tt = eu * pa[r.k.z] + ev * pb[r.k.z] + ew * pc[r.k.z];
    float inv_det = 1.0 / det;
    t = tt / (det * r.s.z);
    u = ev * inv_det;
    v = ew * inv_det;
    if (!(t > 0.0 && t < tmax)) return false;
    // T sums three products of the size of the whole triangle, so near the ray origin
    // its rounding can flip the sign of t: a ray leaving a big triangle would hit it
    // again at a tiny t (acne the ray offset cannot prevent, as the offset scales with
    // the hit point, not with the far vertices). pbrt-v4's bound on that rounding
    // (Pharr, Jakob & Humphreys, §6.8.4) rejects every t inside it, adapted to the
    // scaled shear above: γₙ = nε/(1 − nε).
    float max_z = max(max(abs(pa[r.k.z]), abs(pb[r.k.z])), abs(pc[r.k.z]));
    float max_x = max(max(abs(ax), abs(bx)), abs(cx));
    float max_y = max(max(abs(ay), abs(by)), abs(cy));
    float shear_x = abs(r.s.z) * max(max(abs(pa[r.k.x]), abs(pb[r.k.x])), abs(pc[r.k.x]))
                  + abs(r.s.x) * max_z;
    float shear_y = abs(r.s.z) * max(max(abs(pa[r.k.y]), abs(pb[r.k.y])), abs(pc[r.k.y]))
                  + abs(r.s.y) * max_z;
    float delta_x = GAMMA_5 * shear_x;
    float delta_y = GAMMA_5 * shear_y;
    float delta_z = GAMMA_3 * max_z;
    float delta_e = 2.0 * (GAMMA_2 * max_x * max_y + delta_y * max_x + delta_x * max_y);
    float max_e = max(max(abs(eu), abs(ev)), abs(ew));
    float delta_t = 3.0 * (GAMMA_3 * max_e * max_z + delta_e * max_z + delta_z * max_e)
                  * abs(inv_det / r.s.z);
    if (t > delta_t) return true;
    // That bound is loose for small triangles far from the origin seen at grazing
    // angles (the sheared coordinates carry the rounding of the whole distance): a
    // true hit could be thrown away, and a ray would leak between two triangles. So
    // before rejecting, ask the plane through the triangle, whose distance along the
    // ray t_p = <n, a - o>/<n, d> has a much smaller error: |n| from rounded edges,
    // each sum with its own γ (bounds of the same kind, pbrt-v4 §6.8).
    vec3 e1 = pb - pa;
    vec3 e2 = pc - pa;
    vec3 n = cross(e1, e2);
    vec3 a1 = abs(e1);
    vec3 a2 = abs(e2);
    vec3 n_abs = vec3(a1.y * a2.z + a1.z * a2.y, a1.z * a2.x + a1.x * a2.z, a1.x * a2.y + a1.y * a2.x);
    float nd = dot(n, r.d);
    float tp = dot(n, pa) / nd;
    float err_num = GAMMA_7 * dot(n_abs + abs(n), abs(pa));
    float err_nd = GAMMA_7 * dot(n_abs + abs(n), abs(r.d));
    return tp > (err_num + abs(tp) * err_nd) / abs(nd);
}

// Sphere: <d,d>t² + 2<d,f>t + <f,f> - r² = 0 with f = o - c. Departs from the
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
    // A root closer to 0 than its rounding error (the ray leaving the sphere's surface)
    // is not trusted, as for triangles: c = |f|² - r² carries γ₃(|f|² + r²), so c/q
    // carries that over |q|; q/a only a few ulps of itself.
    float e0 = GAMMA_7 * ((dot(f, f) + radius * radius) / abs(q) + abs(t0));
    float e1 = GAMMA_7 * abs(t1);
    bool first = t0 <= t1;
    float near = first ? t0 : t1;
    float far = first ? t1 : t0;
    float en = first ? e0 : e1;
    float ef = first ? e1 : e0;
    if (near > en && near < tmax) { t = near; return true; }
    if (far > ef && far < tmax) { t = far; return true; }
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

// Whether every component of v is finite: not infinite, not NaN (NaN fails the test).
bool finite3(vec3 v) {
    return all(lessThanEqual(abs(v), vec3(INF)));
}

// 1/d with zero (and denormal-small) components replaced by ±2^-80, keeping the sign bit.
// The textbook slab test divides by d_x; for d_x = ±0 that is ±inf, and (a_x - o_x)·inf is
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

// ROBUST_EXIT (lib/interface.glsl): 1 + 2γ₃ rounded up, 1 + 6ε/(1 − 3ε) = 1.00000036
// (the next float above it).

// Slab test (Kay & Kajiya 1986), branch-free. Returns the entry distance in `tnear`.
// On a parallel axis the textbook rule applies exactly: the slab is the whole line when
// a_x <= o_x <= b_x (inclusive, so a ray running along a face is not lost), else the
// ±2^80-scaled bounds already have equal signs and reject it.
bool intersect_box(vec3 bmin, vec3 bmax, vec3 o, vec3 inv_d, bvec3 parallel, float tmax,
                   out float tnear) {
    vec3 t1 = (bmin - o) * inv_d;
    vec3 t2 = (bmax - o) * inv_d;
    vec3 lo = min(t1, t2);
    vec3 hi = max(t1, t2);
    // Compiled out (PARALLEL_RAYS) for a ray set in which no ray runs parallel to an
    // axis: `parallel` is false for all of them.
    bvec3 inside = PARALLEL_RAYS
        ? bvec3(uvec3(parallel) * uvec3(greaterThanEqual(o, bmin)) * uvec3(lessThanEqual(o, bmax)))
        : bvec3(false);
    lo = mix(lo, vec3(-INF), inside);
    hi = mix(hi, vec3(INF), inside);
    tnear = max(max(lo.x, lo.y), max(lo.z, 0.0));
    // Robust traversal (Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013): each slab
    // distance carries at most 3 roundings (subtract, multiply, and the box's own f32
    // bounds are exact), so scaling the exit by 1 + 2γ₃ (γₙ = nε/(1 − nε), ε = 2⁻²⁴)
    // keeps a box that the ray truly touches from being missed by rounding.
    float tfar = min(min(hi.x, hi.y), hi.z) * ROBUST_EXIT;
    tfar = min(tfar, tmax);
    return tnear <= tfar;
}

// Error-bound ray offsets (pbrt-v4 §6.8.6; Wächter & Binder, Ray Tracing Gems ch. 6,
// offset by the same idea with a fixed count of ulps). A spawned ray starts at the
// computed hit point p, which is within `err` (per component) of the true surface
// point. Moving p along the normal by d = <|n|, err> puts it beyond that box, and
// rounding the result once more away from p (next float) keeps the addition's own
// rounding from undoing it. The offset scales with the actual error: for a scene at
// 1e-4 it is ~1e-11, not the 2^-16 a fixed absolute step near the origin would be.
float next_float_up(float x) {
    if (isinf(x) && x > 0.0) return x;
    if (x == 0.0) x = 0.0;  // -0 becomes +0
    uint b = floatBitsToUint(x);
    return uintBitsToFloat(x >= 0.0 ? b + 1u : b - 1u);
}

float next_float_down(float x) {
    if (isinf(x) && x < 0.0) return x;
    if (x == 0.0) x = -0.0;
    uint b = floatBitsToUint(x);
    return uintBitsToFloat(x > 0.0 ? b - 1u : b + 1u);
}

vec3 offset_ray(vec3 p, vec3 n, vec3 err) {
    float d = dot(abs(n), err);
    precise vec3 off = d * n;
    precise vec3 po = p + off;
    for (int i = 0; i < 3; i++) {
        if (off[i] > 0.0) po[i] = next_float_up(po[i]);
        else if (off[i] < 0.0) po[i] = next_float_down(po[i]);
    }
    return po;
}
