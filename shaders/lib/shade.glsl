// Surface shading and the explicit-stack path tree, mirrored in src/render/cpu/shade.rs.
// Needs features, buffers, rng, intersect, bvh, brdf and area_lights.

#include "lib/lights.glsl"
#include "lib/sampling.glsl"

struct SurfacePoint {
    vec3 p;   // hit position
    vec3 err; // bound on the absolute rounding error of p, per component (offset_ray)
    vec3 ng;  // unit geometric normal, facing the incoming ray
    vec3 ns;  // unit shading normal, on the same side as ng
    bool front;  // the ray hit the side the geometric normal points to (entering a solid)
    uint material;
};

// The hit point is not o + t·d: the error of that grows with t (an ulp of t times |d|),
// and a shadow ray offset by a few ulps of the point's own coordinates (offset_ray)
// could start below the surface and hit it again (acne). Instead, as Wächter & Binder
// and pbrt-v4 do: a triangle's point is interpolated from its vertices by the
// barycentrics (an error of a few ulps of the vertex coordinates, per coordinate), a
// sphere's is projected onto the sphere, a plane's is moved onto the plane.
// v scaled so that its largest component is ±1: a triangle's edge cross product grows
// with the square of its size, and |v|² under normalize() overflows f32 for edges past
// about 1e9 (and underflows below about 1e-10). Dividing by the largest component first
// keeps normalize() in range at every scale the buffers can hold.
vec3 unit_max(vec3 v) {
    float m = max(abs(v.x), max(abs(v.y), abs(v.z)));
    return m > 0.0 ? v / m : v;
}

SurfacePoint surface_point(vec3 o, vec3 d, Hit hit) {
    SurfacePoint s;
    precise vec3 q = o + hit.t * d;
    s.p = q;
    s.err = vec3(0.0);
    vec3 ns;
    if (HAS_PLANES && hit.kind == HIT_PLANE) {
        Plane pl = load_plane(hit.index);
        s.ng = pl.normal;
        ns = s.ng;
        s.material = pl.material;
        precise float off = dot(pl.normal, q) - pl.offset;
        s.p = q - off * pl.normal;
        s.err = GAMMA_7 * (abs(q) + abs(pl.offset));
    } else {
        Prim p = load_prim(hit.index);
        s.material = p.material;
        if (HAS_SPHERES && (!HAS_TRIANGLES || hit.kind == PRIM_SPHERE)) {
            s.ng = normalize(q - p.p0);
            ns = s.ng;
            precise vec3 on = p.p0 + p.p1.x * s.ng;
            s.p = on;
            // pbrt-v4's bound for a reprojected sphere point, γ₅|p|, taken about the
            // centre (that is where the point was computed from).
            s.err = GAMMA_5 * (abs(p.p0) + p.p1.x);
        } else {
            precise vec3 bary = (1.0 - hit.u - hit.v) * p.p0 + hit.u * p.p1 + hit.v * p.p2;
            s.p = bary;
            // pbrt-v4 §6.8.5: the barycentric point is within γ₇ of |b0 p0| + |b1 p1| + |b2 p2|.
            s.err = GAMMA_7 * (abs((1.0 - hit.u - hit.v) * p.p0) + abs(hit.u * p.p1) + abs(hit.v * p.p2));
            if (HAS_INSTANCES && hit.instance != NO_INSTANCE) {
                s.p = instance_to_world(hit.instance, bary, s.err);
            }
            vec3 ng = unit_max(cross(p.p1 - p.p0, p.p2 - p.p0));
            vec3 interp = vec3(0.0);
            // Without vertex normals in the scene the normals buffer is a placeholder.
            if (HAS_VERTEX_NORMALS) {
                PrimNormals pn = load_normals(hit.index);
                interp = (1.0 - hit.u - hit.v) * pn.n0 + hit.u * pn.n1 + hit.v * pn.n2;
            }
            if (HAS_INSTANCES && hit.instance != NO_INSTANCE) {
                // Object-space normals go to world space by M^-T: with the rows r_i of
                // M^-1, M^-T n = r0 n.x + r1 n.y + r2 n.z. This also keeps normals
                // outward under mirroring transforms.
                Instance ins = load_instance(hit.instance);
                ng = ins.world_to_object[0].xyz * ng.x + ins.world_to_object[1].xyz * ng.y
                   + ins.world_to_object[2].xyz * ng.z;
                interp = ins.world_to_object[0].xyz * interp.x + ins.world_to_object[1].xyz * interp.y
                       + ins.world_to_object[2].xyz * interp.z;
            }
            // A sliver whose edges are parallel in f32 has no normal; the ray that hit
            // it (the shear test rounds differently) sees it face on instead of NaN.
            ng = unit_max(ng);
            s.ng = dot(ng, ng) > 0.0 ? normalize(ng) : -d;
            // All-zero vertex normals mean "flat"; a degenerate interpolation falls back too.
            ns = dot(interp, interp) > 0.0 ? normalize(interp) : s.ng;
        }
    }
    s.front = dot(s.ng, d) < 0.0;
    if (!s.front) {
        s.ng = -s.ng;
        ns = -ns;
    }
    // A shading normal pointing away from the viewer (interpolation across a silhouette)
    // would light the back side: use the geometric normal there instead.
    s.ns = dot(ns, d) < 0.0 ? ns : s.ng;
    return s;
}

#include "lib/maps.glsl"

// One light's contribution: f_r<n,l> · E · visibility, for a light in direction l at
// distance dist giving irradiance E (normal to l) at the surface.
vec3 light_contribution(SurfacePoint s, vec3 v, vec3 origin, Material m, vec3 kd, vec3 l,
                        float dist, vec3 irradiance, float lobe_weight, inout uint shadow_rays) {
    // Also require the light above the geometric surface, so that smooth shading
    // normals never let light through to the unlit side.
    if (dot(s.ns, l) <= 0.0 || dot(s.ng, l) <= 0.0) return vec3(0.0);
    shadow_rays++;
    // Hard shadows: any surface blocks, glass included.
    if (trace_ray(origin, l, dist, true).index != NO_HIT) return vec3(0.0);
    return brdf_cos(m, kd, s.ns, l, v, lobe_weight) * irradiance;
}

// The largest float below 1: remapped uniforms stay in [0, 1).
const float ONE_MINUS_EPS = 0.99999994;

// The diffuse part k_d/π that direct light sees: zero for metals without a Fresnel
// mode and for glass.
vec3 diffuse_kd(SurfacePoint s, vec3 v, Material m) {
    if (HAS_LAMBERT && m.kind == MAT_DIFFUSE) return m.base_color / PI;
    // The coat reflects F of the light before it reaches the diffuse base.
    if (HAS_LAMBERT && HAS_COAT && m.kind == MAT_COAT) {
        return m.base_color / PI * (1.0 - fresnel_dielectric(dot(s.ns, v), 1.0, m.ior));
    }
    // A mirror with a Fresnel mode (glTF's smooth metallic-roughness) keeps its diffuse
    // part under the reflection; brdf_cos scales it by 1 - F.
    if (HAS_LAMBERT && m.kind == MAT_METAL && has_fresnel(m)) return m.base_color / PI;
    return vec3(0.0);
}

// Materials that trace a mirror ray (metal, coat, glass) see area lights through that
// ray; their lobe in direct light would count the same light twice. A glTF smooth
// surface (a metal with a Fresnel mode) weights its mirror ray by its reflectance and
// the lobe by the rest, so the two share a lamp's reflection and it neither fades nor
// jumps as roughness crosses SMOOTH_ROUGHNESS; other mirrors, coats and glass leave the
// lobe to the ray. Point lights cannot be hit by a ray: the lobe stays whole for them.
// The path tracer gives indirect light the same share.
float area_lobe_weight(Material m) {
    if (!has_lobe(m)) return 0.0;
    if (m.kind == MAT_DIFFUSE) return 1.0;
    if (m.kind == MAT_METAL && has_fresnel(m)) return 1.0 - m.reflectance;
    return 0.0;
}

// Direct light. Point and spot lights: E = I/d² (times the range window and the cone
// falloff); directional: E = I. The host sorts point and spot lights before directional
// ones, so each group has its own loop, and a loop over a group the scene lacks is
// compiled out. Lights with area: pc.light_samples samples per shading point, each
// choosing a light by power and a point on it; the uniforms are stratified over the
// samples (a jittered √n×√n grid when n is a square, else n strata of the first
// coordinate), and the choice reuses the first coordinate rescaled within the chosen
// light's cdf interval, which keeps the strata. (pixel, smp) and the dimensions from
// dim0 on name the random numbers. With `mis` (the path tracer, which also finds lights
// by sampling the BSDF `lb`), each area-light sample is weighted by the power heuristic.
vec3 direct_light(SurfacePoint s, vec3 v, Material m, uint pixel, uint smp, uint dim0,
                  bool mis, Lobes lb, inout uint shadow_rays) {
    // The path tracer's lobes hold the diffuse part already.
    vec3 kd = (PATH_TRACING && mis) ? lb.kd : diffuse_kd(s, v, m);
    bool lobe = has_lobe(m);
    if (kd == vec3(0.0) && !lobe) return vec3(0.0);  // e.g. a pure emitter: no shadow rays
    vec3 origin = offset_ray(s.p, s.ng, s.err);
    vec3 sum = vec3(0.0);
    if (HAS_POINT_LIGHTS) {
        for (uint i = 0u; i < pc.num_point_lights; i++) {
            vec3 l;
            float dist;
            vec3 irradiance;
            // E, range window and cone falloff: lib/lights.glsl. Outside the cone or the
            // range: no light, and no shadow ray spent on it.
            if (!positional_irradiance(load_light(i), s.p, l, dist, irradiance)) continue;
            sum += light_contribution(s, v, origin, m, kd, l, dist, irradiance, 1.0, shadow_rays);
        }
    }
    if (HAS_DIRECTIONAL_LIGHTS) {
        for (uint i = pc.num_point_lights; i < num_lights(); i++) {
            Light light = load_light(i);
            sum += light_contribution(s, v, origin, m, kd, light.position, INF,
                                      light.intensity, 1.0, shadow_rays);
        }
    }
    float area_lobe = area_lobe_weight(m);
    // (The full pipeline runs this on scenes without area lights too: count is 0.)
    uint count = HAS_AREA_LIGHTS ? num_area_lights() : 0u;
    if (HAS_AREA_LIGHTS && count > 0u && (kd != vec3(0.0) || area_lobe > 0.0)) {
        uint n = pc.light_samples;
        uint nx = uint(sqrt(float(n)));
        bool grid = nx * nx == n;
        vec3 area_sum = vec3(0.0);
        for (uint j = 0u; j < n; j++) {
            uint dim = dim0 + 2u * j;
            vec2 r = vec2(random01(pc.seed, pixel, smp, dim), random01(pc.seed, pixel, smp, dim + 1u));
            vec2 u = grid ? (vec2(float(j % nx), float(j / nx)) + r) / float(nx)
                          : vec2((float(j) + r.x) / float(n), r.y);
            AreaLight a = load_area_light(choose_area_light(u.x, count));
            u.x = clamp((u.x - (a.cdf - a.pmf)) / a.pmf, 0.0, ONE_MINUS_EPS);
            LightSample ls = sample_area_light(a, s.p, u);
            if (!ls.valid) continue;
            vec3 to_q = ls.q - origin;
            float dist = length(to_q);
            if (dist == 0.0) continue;
            // The shadow ray ends at the light's own surface, whose intersection t has a
            // rounding error of its own (the triangle bound of intersect_triangle is
            // at most ~12γ₅ of the distances involved; spheres alike): stop short of it
            // by 16γ₇ of the distance plus the light's size, so the light never hides
            // itself and both paths round the same way.
            float size = a.kind == AREA_SPHERE ? 2.0 * a.radius : length(a.e1) + length(a.e2);
            vec3 l = to_q / dist;
            dist -= 16.0 * GAMMA_7 * (dist + size);
            vec3 e = ls.weight / a.pmf;
            if (PATH_TRACING && mis) e *= power_heuristic(float(n) * a.pmf * ls.pdf, bsdf_pdf(lb, m, s.ns, l, v));
            area_sum += light_contribution(s, v, origin, m, kd, l, dist, e, area_lobe, shadow_rays);
        }
        sum += area_sum / float(n);
    }
    return sum;
}

// A child is traced when its throughput is non-zero and at least min_throughput.
bool worth_tracing(vec3 w) {
    float m = max(w.x, max(w.y, w.z));
    return m > 0.0 && m >= pc.min_throughput;
}

struct PathEntry {
    vec3 origin;
    vec3 dir;
    vec3 weight;  // throughput from the camera to this ray
    uint depth;   // 0 = camera ray
    float cone;   // the ray cone's width at origin (texture level of detail, lib/maps.glsl)
};

// The path stack holds refraction rays waiting while the reflection side of a glass
// split is followed. Only glass splits a path, so scenes without glass specialise
// STACK_SIZE to 0 and the array and its code vanish (GLSL needs a size of at least 1).
const uint STACK_ALLOC = STACK_SIZE > 0u ? STACK_SIZE : 1u;

// Radiance along one camera ray (GLSL has no recursion): follow the current ray; a
// mirror or coat continues with its reflection, glass continues with its reflection
// and pushes its refraction; when a ray ends, pop the next. That is the depth-first
// order of the recursive tracer, needing at most max_depth pending entries: STACK_SIZE
// is specialised to that (capped at render::MAX_STACK); a child that finds the stack
// full is dropped and counted. counts = (primary, shadow, secondary, dropped).
vec3 trace_path(vec3 o, vec3 d, uint pixel, uint smp, inout uvec4 counts) {
    PathEntry stack[STACK_ALLOC];
    uint sp = 0u;
    vec2 cam_cone = camera_cone();
    PathEntry e = PathEntry(o, d, vec3(1.0), 0u, cam_cone.x);
    vec3 radiance = vec3(0.0);
    uint vertex = 0u;  // surfaces hit so far: names the light-sample random numbers
    counts.x++;
    while (true) {
        Hit hit = trace_ray(e.origin, e.dir, INF, false);
        bool next = false;  // set when `e` has become the next ray to trace
        if (hit.index == NO_HIT) {
            radiance += e.weight * pc.background;
        } else {
            SurfacePoint s = surface_point(e.origin, e.dir, hit);
            Material m = load_material(s.material);
            // The cone widens with the distance travelled (curvature is ignored).
            float cone = e.cone + cam_cone.y * hit.t;
            apply_maps(s, m, hit, e.dir, cone);
            vec3 v = -e.dir;
            // Leaving a glass volume (its surface hit from inside): Beer-Lambert over the
            // distance travelled inside, t (e.dir is a unit vector).
            if (HAS_VOLUME && !s.front && m.kind == MAT_GLASS) e.weight *= exp(-m.attenuation * hit.t);
            vec3 emitted = HAS_EMISSION ? m.emission : vec3(0.0);
            uint dim0 = 2u + 2u * vertex * pc.light_samples;
            radiance += e.weight * (emitted + direct_light(s, v, m, pixel, smp, dim0, false, no_lobes(), counts.y));
            vertex++;
            bool mirror = HAS_METAL && m.kind == MAT_METAL;
            bool fresnel = (HAS_COAT && m.kind == MAT_COAT) || (HAS_GLASS && m.kind == MAT_GLASS);
            if (e.depth < pc.max_depth && (mirror || fresnel)) {
                float cos_i = dot(s.ns, v);
                vec3 refl_weight;
                vec3 refr_weight = vec3(0.0);
                vec3 refr_dir = vec3(0.0);
                if (mirror) {
                    refl_weight = e.weight * m.reflectance
                                * (has_fresnel(m) ? fresnel_term(m, cos_i) : m.base_color);
                } else {
                    // Entering through the front face goes from air (1) into the material.
                    float n1 = s.front ? 1.0 : m.ior;
                    float n2 = s.front ? m.ior : 1.0;
                    float fr = fresnel_dielectric(cos_i, n1, n2);
                    refl_weight = e.weight * fr;
                    if (HAS_GLASS && m.kind == MAT_GLASS && fr < 1.0) {
                        float eta = n1 / n2;
                        float k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
                        refr_dir = normalize(eta * e.dir + (eta * cos_i - sqrt(max(k, 0.0))) * s.ns);
                        // Radiance crossing an interface scales by (eta_i/eta_t)² (pbrt, §16.1).
                        refr_weight = e.weight * (1.0 - fr) * m.base_color * (eta * eta);
                    }
                }
                bool refl = worth_tracing(refl_weight);
                bool refr = worth_tracing(refr_weight);
                PathEntry refr_entry = PathEntry(offset_ray(s.p, -s.ng, s.err), refr_dir, refr_weight, e.depth + 1u, cone);
                if (refl) {
                    vec3 r = reflect(e.dir, s.ns);
                    // A shading-normal reflection that dips below the geometric surface is
                    // reflected about the geometric normal instead.
                    if (dot(r, s.ng) <= 0.0) r = reflect(e.dir, s.ng);
                    if (HAS_GLASS && refr) {
                        if (sp < STACK_SIZE) {
                            stack[sp++] = refr_entry;
                        } else {
                            counts.w++;
                        }
                    }
                    e = PathEntry(offset_ray(s.p, s.ng, s.err), r, refl_weight, e.depth + 1u, cone);
                    next = true;
                } else if (HAS_GLASS && refr) {
                    e = refr_entry;
                    next = true;
                }
            }
        }
        if (!next) {
            if (STACK_SIZE == 0u || sp == 0u) break;
            e = stack[--sp];
        }
        counts.z++;
    }
    return radiance;
}
