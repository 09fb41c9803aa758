// The shader halves of the driver workarounds that are not part of another library
// (docs/driver-workarounds.md; the host's halves are in src/render/workarounds.rs).
// The others live where the code they bend is: the uniform views in load_node and
// load_prim and the vec4 rows in lib/buffers.glsl, the texture sites in
// lib/textures.glsl, the division-free shear in intersect_triangle (lib/intersect.glsl).

// Loop-cap probe, run once at the end of an invocation, after all its other loops.
// llvmpipe (lavapipe) caps the loop iterations of one 8-lane batch at 65535, shared by
// all loops, and silently ends every loop once the cap is spent. A loop that should run
// twice (once for 1-pixel-wide images) but runs fewer shows that this invocation's
// loops were cut short: it adds one to the tile's `truncated` counter, and the host
// renders the tile again with fewer samples per pass
// (render::workarounds::retry_with_fewer_samples). On other drivers the probe always
// passes. The trip count comes from a push constant so that no compiler can fold the
// loop.
void report_cut_loops() {
    uint probe_n = min(pc.width, 2u);
    uint probe = 0u;
    for (uint k = 0u; k < probe_n; k++) probe++;
    if (probe != probe_n) atomicAdd(counters[pc.tile_index].truncated, 1u);
}
