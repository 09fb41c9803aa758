// The body of an ordered traversal of the wide BVH, included twice by lib/bvh.glsl:
// by trace_wide (top level) and trace_blas_wide (an instance's bottom level). GLSL has
// no recursion and the top level's leaves call the bottom level's traversal, so the one
// loop is stamped out into both. The including function provides `root`, the ray (`o`
// or `oo`, its `inv_d`, `par`), `hit`, and WIDE_LEAF(first, count), which intersects a
// leaf's primitives and returns from the function once an any-hit query is answered.
// The CPU twin is `traverse_wide` in src/render/cpu/traverse.rs.
//
// At each node the four child boxes are tested at once, and the entered children,
// leaves and interior nodes alike, are ordered by entry distance: the nearest is visited
// next and the others are pushed, farthest first. A stack entry names a leaf (its
// primitive count shifted by WIDE_LEAF_SHIFT over its first primitive) or an interior
// node (count 0). A popped entry whose distance lies beyond the closest hit found since
// is skipped. As in the binary loop (Aila & Laine's while-while), the loop descends
// through interior nodes until the next entry is a leaf, and only then intersects it:
// under SIMD execution (GPU subgroups, llvmpipe's 8 lanes under masks) a node visit then
// holds no leaf code, which the lanes would run for every node whichever of them needs it.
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
    uint next = root;  // the entry to visit: an interior node or a leaf
    while (true) {
        while ((next >> WIDE_LEAF_SHIFT) == 0u) {
            WideNode n = load_wide_node(next);
            vec4 t;
            bvec4 entered;
            wide_box_test(n, WIDE_RAY_ORIGIN, inv_d, par, hit.t, t, entered);
            uint m = uint(entered.x) + uint(entered.y) + uint(entered.z) + uint(entered.w);
            if (m == 0u) break;  // no child: pop below
            uvec4 rank = wide_ranks(t, entered);
            uvec4 entry = n.child | (n.count << WIDE_LEAF_SHIFT);
            // All but the nearest onto the stack, farthest first: one push per pass, so
            // that the push (a store at a per-lane index) is compiled once.
            for (uint j = 1u; j < m; j++) {
                uint e = 0u;
                float te = 0.0;
                for (int k = 0; k < 4; k++) {
                    if (entered[k] && rank[k] == m - j) {
                        e = entry[k];
                        te = t[k];
                    }
                }
                stack_node[sp] = e;
                stack_t[sp] = te;
                sp++;
            }
            // The nearest is visited next, as if pushed last and popped at once.
            for (int k = 0; k < 4; k++) {
                if (entered[k] && rank[k] == 0u) next = entry[k];
            }
        }
        if ((next >> WIDE_LEAF_SHIFT) != 0u) {
            uint first = next & ((1u << WIDE_LEAF_SHIFT) - 1u);
            uint count = next >> WIDE_LEAF_SHIFT;
            WIDE_LEAF(first, count);
        }
        // Pop, skipping entries whose entry lies beyond the closest hit found since.
        bool found = false;
        while (sp > 0u) {
            sp--;
            if (stack_t[sp] < hit.t) {
                next = stack_node[sp];
                found = true;
                break;
            }
        }
        if (!found) return;
    }
}
