// BVH traversal: closest hit and any hit (shadow rays), mirrored in src/render/cpu/traverse.rs.
// Needs lib/types.glsl and lib/intersect.glsl.

// The builder caps leaves at depth 63 (src/bvh/build.rs MAX_DEPTH); near-child-first
// traversal pushes at most one node per level, so 64 entries never overflow.
const uint BVH_STACK_SIZE = 64u;
const uint NO_HIT = 0xffffffffu;
const uint HIT_PLANE = 2u;  // Hit.kind for planes (prims use PRIM_TRIANGLE / PRIM_SPHERE)

struct Hit {
    float t;
    uint index;  // prim index, or plane index when kind == HIT_PLANE; NO_HIT on a miss
    uint kind;
    float u;     // triangle barycentrics of the hit
    float v;
};

// Intersects prim `i`; on a hit closer than hit.t, records it.
void intersect_prim(uint i, vec3 o, vec3 d, inout Hit hit) {
    Prim p = prims[i];
    float t, u, v;
    if (p.kind == PRIM_TRIANGLE) {
        if (intersect_triangle(o, d, p.p0, p.p1, p.p2, hit.t, t, u, v)) {
            hit = Hit(t, i, PRIM_TRIANGLE, u, v);
        }
    } else if (intersect_sphere(o, d, p.p0, p.p1.x, hit.t, t)) {
        hit = Hit(t, i, PRIM_SPHERE, 0.0, 0.0);
    }
}

// Closest hit along o + t*d for 0 < t < tmax. `any_hit` stops at the first hit found.
Hit trace_ray(vec3 o, vec3 d, float tmax, bool any_hit) {
    Hit hit = Hit(tmax, NO_HIT, 0u, 0.0, 0.0);
    // Infinite planes have no bounds: tested outside the BVH.
    for (uint i = 0u; i < pc.num_planes; i++) {
        float t;
        if (intersect_plane(o, d, planes[i].normal, planes[i].offset, hit.t, t)) {
            hit = Hit(t, i, HIT_PLANE, 0.0, 0.0);
            if (any_hit) return hit;
        }
    }
    if (pc.num_prims == 0u) return hit;

    vec3 inv_d = safe_inverse(d);
    bvec3 par = parallel_axes(d);
    uint stack_node[BVH_STACK_SIZE];
    float stack_t[BVH_STACK_SIZE];
    uint sp = 0u;
    float tnear;
    if (!intersect_box(nodes[0].bmin, nodes[0].bmax, o, inv_d, par, hit.t, tnear)) return hit;
    uint node = 0u;
    while (true) {
        BvhNode n = nodes[node];
        bool descend = false;
        if (n.count > 0u) {
            for (uint i = n.right_or_first; i < n.right_or_first + n.count; i++) {
                intersect_prim(i, o, d, hit);
                if (any_hit && hit.index != NO_HIT) return hit;
            }
        } else {
            uint l = node + 1u;
            uint r = n.right_or_first;
            float tl, tr;
            bool hl = intersect_box(nodes[l].bmin, nodes[l].bmax, o, inv_d, par, hit.t, tl);
            bool hr = intersect_box(nodes[r].bmin, nodes[r].bmax, o, inv_d, par, hit.t, tr);
            if (hl && hr) {
                // Near child first, far child on the stack with its entry distance.
                bool left_first = tl <= tr;
                node = left_first ? l : r;
                stack_node[sp] = left_first ? r : l;
                stack_t[sp] = left_first ? tr : tl;
                sp++;
                descend = true;
            } else if (hl || hr) {
                node = hl ? l : r;
                descend = true;
            }
        }
        if (!descend) {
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
        }
    }
    return hit;
}
