// The body of an ordered traversal of the wide BVH, included twice by lib/bvh.glsl:
// by trace_wide (top level) and trace_blas_wide (an instance's bottom level). GLSL has
// no recursion and the top level's leaves call the bottom level's traversal, so the one
// loop is stamped out into both. The including function provides `root`, the ray (`o`
// or `oo`, its `inv_d`, `par`), `hit`, and WIDE_LEAF(first, count), which intersects a
// leaf's primitives and returns from the function once an any-hit query is answered.
// The CPU twin is `traverse_wide` in src/render/cpu/traverse.rs.
//
// At each node the four child boxes are tested at once. The entered leaves are
// intersected first, nearest first. Then the nearest entered interior child is visited
// next and the others are pushed, farthest first. A popped node whose entry distance lies
// beyond the closest hit found since is skipped. (Aila & Laine's while-while loop of the
// binary traversal matters less here: a node's four box tests are the bulk of a visit.)
{
    // A slot a node leaves empty has the box (+INF, +INF), which a ray enters only where
    // (INF - o) * inv_d is NaN on some axis: where the origin is infinite or NaN, or 1/d
    // is zero or NaN (an infinite or NaN direction component, or one so large that its
    // inverse is flushed to zero). There the slab tests' NaNs can enter every slot (GPUs'
    // min and max drop a NaN operand), and an empty slot's child is node 0: the ray would
    // be sent back to the root until the stack overflows, for ever. trace_ray turns away
    // rays with infinite or NaN components; this also covers the rest, and a bottom
    // level's ray in object space. Such a ray hits nothing in the tree; the CPU twin
    // returns the same way.
    if (!(finite3(WIDE_RAY_ORIGIN) && all(greaterThan(abs(inv_d), vec3(0.0))))) return;
    uint stack_node[BVH_STACK];
    float stack_t[BVH_STACK];
    uint sp = 0u;
    uint node = root;
    while (true) {
        WideNode n = load_wide_node(node);
        vec4 t;
        bvec4 entered;
        wide_box_test(n, WIDE_RAY_ORIGIN, inv_d, par, hit.t, t, entered);
        uvec4 rank = wide_ranks(t, entered);
        uint m = uint(entered.x) + uint(entered.y) + uint(entered.z) + uint(entered.w);
        // Leaves, nearest first. Each rank's child is selected first, so that the leaf
        // code (with, at the top level, the whole bottom-level traversal inlined) is
        // compiled once rather than once per slot.
        for (uint r = 0u; r < m; r++) {
            uint first = 0u, count = 0u;
            for (int k = 0; k < 4; k++) {
                if (entered[k] && rank[k] == r && n.count[k] > 0u && t[k] < hit.t) {
                    first = n.child[k];
                    count = n.count[k];
                }
            }
            if (count > 0u) WIDE_LEAF(first, count);
        }
        // Interior children, farthest first onto the stack, except the nearest: it is
        // visited next without the trip through the stack (a private array, which a
        // GPU keeps in slow local memory when it is indexed dynamically), as if it had
        // been pushed last and popped at once; it is entered before the closest hit, the
        // test the pop would make.
        bool descend = false;
        uint next = 0u;
        float t_next = 0.0;
        for (uint r = m; r > 0u; r--) {
            bool push = false;
            uint child = 0u;
            float tc = 0.0;
            for (int k = 0; k < 4; k++) {
                if (entered[k] && rank[k] == r - 1u && n.count[k] == 0u && t[k] < hit.t) {
                    push = true;
                    child = n.child[k];
                    tc = t[k];
                }
            }
            if (push) {
                if (descend) {
                    stack_node[sp] = next;
                    stack_t[sp] = t_next;
                    sp++;
                }
                descend = true;
                next = child;
                t_next = tc;
            }
        }
        if (descend) {
            node = next;
            continue;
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
        if (!found) return;
    }
}
