// BVH traversal: closest hit and any hit (shadow rays), mirrored in src/render/cpu/traverse.rs.
// Two layouts of one tree (the host uploads one, WIDE_BVH says which): the binary BVH
// (trace_ray's own loop, trace_blas) and the 4-wide one (trace_wide, trace_blas_wide).
// Needs lib/buffers.glsl and lib/intersect.glsl.

// BVH_STACK (the traversal stack's entries: a specialisation constant, the scene's need,
// at most BVH_STACK_SIZE), NO_HIT, HIT_PLANE and NO_INSTANCE come from
// lib/interface.glsl, shared with the CPU reference.

struct Hit {
    float t;
    uint index;     // prim index, or plane index when kind == HIT_PLANE; NO_HIT on a miss
    uint kind;
    float u;        // triangle barycentrics of the hit
    float v;
    uint instance;  // instance of the hit triangle, or NO_INSTANCE (world-space geometry)
};

// The ray o + t*d in the object space of an instance: M^-1 applied to the origin (a
// point) and the direction (a vector, not renormalised, so t means the same in both).
// `tmin`: the transformed origin carries rounding γ₃(|M⁻¹||o| + |t|) per component
// (pbrt-v4 §6.8.4), so a hit closer than that along od may be the very surface the ray
// left: pbrt-v4 moves the origin past it; here hits before it are rejected instead,
// which keeps t shared between world and object space.
void to_object(Instance ins, vec3 o, vec3 d, out vec3 oo, out vec3 od, out float tmin) {
    // Written out and `precise` (no FMA contraction), in the CPU reference's order, so
    // both paths trace the very same object-space ray: the watertight edge tests are
    // exact, and so the ray is all that could make the two disagree at an edge.
    vec4 r0 = ins.world_to_object[0];
    vec4 r1 = ins.world_to_object[1];
    vec4 r2 = ins.world_to_object[2];
    precise float ox = r0.x * o.x + r0.y * o.y + r0.z * o.z + r0.w;
    precise float oy = r1.x * o.x + r1.y * o.y + r1.z * o.z + r1.w;
    precise float oz = r2.x * o.x + r2.y * o.y + r2.z * o.z + r2.w;
    precise float dx = r0.x * d.x + r0.y * d.y + r0.z * d.z;
    precise float dy = r1.x * d.x + r1.y * d.y + r1.z * d.z;
    precise float dz = r2.x * d.x + r2.y * d.y + r2.z * d.z;
    oo = vec3(ox, oy, oz);
    od = vec3(dx, dy, dz);
    vec3 ao = abs(o);
    vec3 oerr = GAMMA_3 * vec3(dot(abs(r0.xyz), ao) + abs(r0.w), dot(abs(r1.xyz), ao) + abs(r1.w),
                               dot(abs(r2.xyz), ao) + abs(r2.w));
    tmin = dot(abs(od), oerr) / dot(od, od);
}

// A triangle hit is no hit where the surface is not there for this ray: an alpha
// cut-out, or the back of a single-sided material. A single-sided surface exists for
// light arriving at its front: a camera or secondary ray (light travels along -d) sees
// it from the front only, dot(n, d) < 0; a shadow ray (`any_hit`; light travels from
// the light, along -d too, but the ray runs from the surface towards the light) is
// blocked by it only when the light would meet its front: dot(n, d) > 0. Closed meshes
// still cast shadows (the ray leaves through a face it sees from behind). d is in the
// triangle's own space: the winding test has the same sign in object and world space.
bool surface_stays(uint i, Prim p, vec3 d, float u, float v, bool any_hit) {
    if (HAS_BACK_FACE_CULLING && material_single_sided(p.material)) {
        float facing = dot(cross(p.p1 - p.p0, p.p2 - p.p0), d);
        if (any_hit ? facing < 0.0 : facing > 0.0) return false;
    }
    return !HAS_ALPHA_MASK || alpha_passes(i, p.material, u, v);
}

// A bottom-level leaf (of either layout): the instanced mesh's triangles, in its object
// space. True when an any-hit query is answered.
bool blas_leaf(uint first, uint count, uint inst, vec3 oo, vec3 od, RayShear shear, float tmin,
               bool any_hit, inout Hit hit) {
    for (uint i = first; i < first + count; i++) {
        Prim p = load_prim(i);
        float t, u, v;
        if (intersect_triangle(oo, shear, p.p0, p.p1, p.p2, hit.t, t, u, v) && t > tmin
            && surface_stays(i, p, od, u, v, any_hit)) {
            hit = Hit(t, i, PRIM_TRIANGLE, u, v, inst);
            if (any_hit) return true;
        }
    }
    return false;
}

// The bottom level: the same near-child-first traversal as trace_ray below, over one
// instanced mesh's BVH, in its object space (triangles only). A separate copy because
// GLSL forbids recursion, and trace_ray's leaves call this.
void trace_blas(uint inst, vec3 o, vec3 d, bool any_hit, inout Hit hit) {
    Instance ins = load_instance(inst);
    vec3 oo, od;
    float tmin;
    to_object(ins, o, d, oo, od, tmin);
    vec3 inv_d = safe_inverse(od);
    bvec3 par = parallel_axes(od);
    RayShear shear = ray_shear(od);
    uint stack_node[BVH_STACK];
    float stack_t[BVH_STACK];
    uint sp = 0u;
    float tnear;
    uint node = ins.blas_root;
    BvhNode n = load_node(node);
    if (!intersect_box(n.bmin, n.bmax, oo, inv_d, par, hit.t, tnear)) return;
    while (true) {
        while (n.count == 0u) {
            uint l = node + 1u;
            uint r = n.right_or_first;
            BvhNode nl = load_node(l);
            BvhNode nr = load_node(r);
            float tl, tr;
            bool hl = intersect_box(nl.bmin, nl.bmax, oo, inv_d, par, hit.t, tl);
            bool hr = intersect_box(nr.bmin, nr.bmax, oo, inv_d, par, hit.t, tr);
            if (hl && hr) {
                bool left_first = tl <= tr;
                node = left_first ? l : r;
                n = left_first ? nl : nr;
                stack_node[sp] = left_first ? r : l;
                stack_t[sp] = left_first ? tr : tl;
                sp++;
            } else if (hl || hr) {
                node = hl ? l : r;
                n = hl ? nl : nr;
            } else {
                break;
            }
        }
        if (n.count > 0u
            && blas_leaf(n.right_or_first, n.count, inst, oo, od, shear, tmin, any_hit, hit)) {
            return;
        }
        bool found = false;
        while (sp > 0u) {
            sp--;
            if (stack_t[sp] < hit.t) {
                node = stack_node[sp];
                found = true;
                break;
            }
        }
        if (!found) break;
        n = load_node(node);
    }
}

// ---- The wide BVH (WIDE_BVH): four children per node, src/bvh/wide.rs ----

// The slab test of intersect_box on a wide node's four child boxes at once, one vec4
// lane per child, the same arithmetic lane by lane (intersect::aabb4 on the CPU).
void wide_box_test(WideNode n, vec3 o, vec3 inv_d, bvec3 par, float tmax, out vec4 tnear,
                   out bvec4 entered) {
    vec4 x1 = (n.min_x - o.x) * inv_d.x, x2 = (n.max_x - o.x) * inv_d.x;
    vec4 y1 = (n.min_y - o.y) * inv_d.y, y2 = (n.max_y - o.y) * inv_d.y;
    vec4 z1 = (n.min_z - o.z) * inv_d.z, z2 = (n.max_z - o.z) * inv_d.z;
    // A parallel axis: the slab is the whole line when the origin lies within it (compiled
    // out where no ray of the set runs parallel to an axis: PARALLEL_RAYS).
    bvec4 in_x = bvec4(false), in_y = bvec4(false), in_z = bvec4(false);
    if (PARALLEL_RAYS) {
        in_x = bvec4(uvec4(par.x) * uvec4(greaterThanEqual(vec4(o.x), n.min_x)) * uvec4(lessThanEqual(vec4(o.x), n.max_x)));
        in_y = bvec4(uvec4(par.y) * uvec4(greaterThanEqual(vec4(o.y), n.min_y)) * uvec4(lessThanEqual(vec4(o.y), n.max_y)));
        in_z = bvec4(uvec4(par.z) * uvec4(greaterThanEqual(vec4(o.z), n.min_z)) * uvec4(lessThanEqual(vec4(o.z), n.max_z)));
    }
    vec4 nx = mix(min(x1, x2), vec4(-INF), in_x), fx = mix(max(x1, x2), vec4(INF), in_x);
    vec4 ny = mix(min(y1, y2), vec4(-INF), in_y), fy = mix(max(y1, y2), vec4(INF), in_y);
    vec4 nz = mix(min(z1, z2), vec4(-INF), in_z), fz = mix(max(z1, z2), vec4(INF), in_z);
    tnear = max(max(nx, ny), max(nz, vec4(0.0)));
    vec4 tfar = min(min(min(fx, fy), fz) * ROBUST_EXIT, vec4(tmax));
    entered = lessThanEqual(tnear, tfar);
}

// The visiting order of a wide node's entered children: rank[k] is the number of
// entered children nearer than child k (ties by slot), so the m entered children have
// ranks 0 .. m-1. Fixed-slot comparisons rather than a sort: a private array indexed by
// a computed index is slow on GPUs (local memory) and on llvmpipe (per-lane gathers).
uvec4 wide_ranks(vec4 t, bvec4 entered) {
    uvec4 rank = uvec4(0u);
    for (int k = 0; k < 4; k++) {
        for (int j = 0; j < 4; j++) {
            if (entered[j] && (t[j] < t[k] || (t[j] == t[k] && j < k))) rank[k]++;
        }
    }
    return rank;
}

// The bottom level over the wide BVH (trace_blas's counterpart): the loop of
// lib/bvh_wide_loop.glsl, whose leaves are the mesh's triangles.
void trace_blas_wide(uint inst, vec3 o, vec3 d, bool any_hit, inout Hit hit) {
    Instance ins = load_instance(inst);
    vec3 oo, od;
    float tmin;
    to_object(ins, o, d, oo, od, tmin);
    vec3 inv_d = safe_inverse(od);
    bvec3 par = parallel_axes(od);
    RayShear shear = ray_shear(od);
    uint root = ins.wide_root;
#define WIDE_RAY_ORIGIN oo
#define WIDE_LEAF(first, count) if (blas_leaf(first, count, inst, oo, od, shear, tmin, any_hit, hit)) return
#include "lib/bvh_wide_loop.glsl"
#undef WIDE_LEAF
#undef WIDE_RAY_ORIGIN
}

// Intersects prim `i`; on a hit closer than hit.t, records it.
void intersect_prim(uint i, vec3 o, vec3 d, RayShear shear, bool any_hit, inout Hit hit) {
    Prim p = load_prim(i);
    float t, u, v;
    if (HAS_INSTANCES && p.kind == PRIM_INSTANCE) {
        if (WIDE_BVH) {
            trace_blas_wide(p.material, o, d, any_hit, hit);
        } else {
            trace_blas(p.material, o, d, any_hit, hit);
        }
        return;
    }
    // Specialised: a scene with one primitive kind tests only that kind.
    if (HAS_TRIANGLES && (!HAS_SPHERES || p.kind == PRIM_TRIANGLE)) {
        // surface_stays: alpha cut-outs and the backs of single-sided surfaces.
        if (intersect_triangle(o, shear, p.p0, p.p1, p.p2, hit.t, t, u, v)
            && surface_stays(i, p, d, u, v, any_hit)) {
            hit = Hit(t, i, PRIM_TRIANGLE, u, v, NO_INSTANCE);
        }
    } else if (HAS_SPHERES && intersect_sphere(o, d, p.p0, p.p1.x, hit.t, t)) {
        hit = Hit(t, i, PRIM_SPHERE, 0.0, 0.0, NO_INSTANCE);
    }
}

// A top-level leaf (of either layout): its primitives (triangles, spheres, instances).
// True when an any-hit query is answered.
bool top_leaf(uint first, uint count, vec3 o, vec3 d, RayShear shear, bool any_hit, inout Hit hit) {
    for (uint i = first; i < first + count; i++) {
        intersect_prim(i, o, d, shear, any_hit, hit);
        if (any_hit && hit.index != NO_HIT) return true;
    }
    return false;
}

// The top level over the wide BVH (src/render/cpu/traverse.rs `traverse_wide`).
void trace_wide(vec3 o, vec3 d, bool any_hit, inout Hit hit) {
    vec3 inv_d = safe_inverse(d);
    bvec3 par = parallel_axes(d);
    RayShear shear = ray_shear(d);
    uint root = 0u;
#define WIDE_RAY_ORIGIN o
#define WIDE_LEAF(first, count) if (top_leaf(first, count, o, d, shear, any_hit, hit)) return
#include "lib/bvh_wide_loop.glsl"
#undef WIDE_LEAF
#undef WIDE_RAY_ORIGIN
}

// The tree's first test, the one trace_ray makes before any other: the root's box in
// the binary layout; in the wide one, the boxes of the root's children. Loaded once for
// many rays by the callers of may_hit and trace_ray_rooted; not at all for a scene
// without primitives, whose node buffer holds no node (neither function reads it then).
struct RootTest {
    BvhNode node;
    WideNode wide;
};

// A RootTest with nothing loaded (zeros).
RootTest no_root() {
    vec4 z = vec4(0.0);
    return RootTest(BvhNode(z.xyz, 0u, z.xyz, 0u), WideNode(z, z, z, z, z, z, uvec4(0u), uvec4(0u)));
}

RootTest root_test() {
    RootTest r = no_root();
    if (pc.num_prims > 0u) {
        if (WIDE_BVH) {
            r.wide = load_wide_node(0u);
        } else {
            r.node = load_node(0u);
        }
    }
    return r;
}

// The traversal of trace_ray and trace_ray_rooted (below), from the root a caller has
// loaded already where `root_loaded`.
Hit trace_from(RootTest root, bool root_loaded, vec3 o, vec3 d, float tmax, bool any_hit) {
    Hit hit = Hit(tmax, NO_HIT, 0u, 0.0, 0.0, NO_INSTANCE);
    // A ray with an infinite or NaN component hits nothing. Its tests would compare NaNs,
    // whose order GPUs and the CPU reference do not agree on (a GPU's min and max drop a
    // NaN operand), and find hits at t = 0 or none.
    if (!(finite3(o) && finite3(d))) return hit;
    // Infinite planes have no bounds: tested outside the BVH.
    for (uint i = 0u; HAS_PLANES && i < pc.num_planes; i++) {
        float t;
        Plane pl = load_plane(i);
        if (intersect_plane(o, d, pl.normal, pl.offset, hit.t, t)) {
            hit = Hit(t, i, HIT_PLANE, 0.0, 0.0, NO_INSTANCE);
            if (any_hit) return hit;
        }
    }
    if (!(HAS_TRIANGLES || HAS_SPHERES) || pc.num_prims == 0u) return hit;
    if (WIDE_BVH) {
        trace_wide(o, d, any_hit, hit);
        return hit;
    }

    vec3 inv_d = safe_inverse(d);
    bvec3 par = parallel_axes(d);
    RayShear shear = ray_shear(d);
    uint stack_node[BVH_STACK];
    float stack_t[BVH_STACK];
    uint sp = 0u;
    float tnear;
    uint node = 0u;
    BvhNode n = root_loaded ? root.node : load_node(0u);
    if (!intersect_box(n.bmin, n.bmax, o, inv_d, par, hit.t, tnear)) return hit;
    while (true) {
        // "While-while" (Aila & Laine 2009): descend through interior nodes until a leaf
        // is reached, then intersect it. Under SIMD execution (GPU subgroups, lavapipe's
        // 8-wide lanes) lanes then step interior nodes together and test leaves together
        // instead of each loop iteration paying for both kinds. A child's data is kept
        // from the box test, so a node is fetched once per visit.
        while (n.count == 0u) {
            uint l = node + 1u;
            uint r = n.right_or_first;
            BvhNode nl = load_node(l);
            BvhNode nr = load_node(r);
            float tl, tr;
            bool hl = intersect_box(nl.bmin, nl.bmax, o, inv_d, par, hit.t, tl);
            bool hr = intersect_box(nr.bmin, nr.bmax, o, inv_d, par, hit.t, tr);
            if (hl && hr) {
                // Near child first, far child on the stack with its entry distance.
                bool left_first = tl <= tr;
                node = left_first ? l : r;
                n = left_first ? nl : nr;
                stack_node[sp] = left_first ? r : l;
                stack_t[sp] = left_first ? tr : tl;
                sp++;
            } else if (hl || hr) {
                node = hl ? l : r;
                n = hl ? nl : nr;
            } else {
                break;  // neither child: pop below
            }
        }
        if (n.count > 0u && top_leaf(n.right_or_first, n.count, o, d, shear, any_hit, hit)) {
            return hit;
        }
        // Pop, skipping nodes whose entry lies beyond the closest hit found since.
        bool found = false;
        while (sp > 0u) {
            sp--;
            if (stack_t[sp] < hit.t) {
                node = stack_node[sp];
                found = true;
                break;
            }
        }
        if (!found) break;
        n = load_node(node);
    }
    return hit;
}

// Closest hit along o + t*d for 0 < t < tmax. `any_hit` stops at the first hit found.
Hit trace_ray(vec3 o, vec3 d, float tmax, bool any_hit) {
    return trace_from(no_root(), false, o, d, tmax, any_hit);
}

// trace_ray, for a caller that has loaded the root already (root_test): rays.comp loads
// it once for all the rays of an invocation, which saves each ray the binary root's two
// fetches. (The wide loop loads its root itself.)
Hit trace_ray_rooted(RootTest root, vec3 o, vec3 d, float tmax, bool any_hit) {
    return trace_from(root, true, o, d, tmax, any_hit);
}

// False only where trace_ray(o, d, tmax, ...) is sure to find nothing: the scene has no
// plane, and the ray fails the tree's first test (`root`: in the wide layout, none of
// the root's child boxes is entered before tmax). The same tests in the same
// arithmetic, so a ray this rejects is one trace_ray would answer with no hit.
// shaders/rays.comp answers such rays without tracing them.
bool may_hit(RootTest root, vec3 o, vec3 d, float tmax) {
    if (HAS_PLANES && pc.num_planes > 0u) return true;
    if (!(HAS_TRIANGLES || HAS_SPHERES) || pc.num_prims == 0u) return false;
    vec3 inv_d = safe_inverse(d);
    bvec3 par = parallel_axes(d);
    if (WIDE_BVH) {
        vec4 t;
        bvec4 entered;
        wide_box_test(root.wide, o, inv_d, par, tmax, t, entered);
        return any(bvec4(uvec4(entered) * uvec4(lessThan(t, vec4(tmax)))));
    }
    float tnear;
    return intersect_box(root.node.bmin, root.node.bmax, o, inv_d, par, tmax, tnear);
}
