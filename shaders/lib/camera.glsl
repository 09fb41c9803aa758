// The camera ray, mirrored in src/render/cpu/render.rs (camera_ray). One function for
// trace.comp's samples, lib/aov.glsl's pixel centres and shaders/probe.comp, so the
// parity probes test the very code the renderer runs. Needs lib/interface.glsl
// (ORTHOGRAPHIC, pc).

// The ray through image position ij, in pixels from the top-left corner (a pixel's
// centre is its index + 0.5): (sx, sy) in [-1, 1] across the view, then the pinhole's
// sx·u + sy·v − w (u_scaled and v_scaled carry tan(fov/2), see src/gpu_types.rs).
void camera_ray(vec2 ij, out vec3 origin, out vec3 dir) {
    float half_w = float(pc.width) * 0.5;
    float half_h = float(pc.height) * 0.5;
    float sx = (ij.x - half_w) / half_w;
    float sy = (half_h - ij.y) / half_h;
    origin = pc.eye;
    if (ORTHOGRAPHIC) {
        // Parallel rays from the image plane through the eye (u_scaled, v_scaled hold
        // the view's half width and half height).
        origin = pc.eye + sx * pc.u_scaled + sy * pc.v_scaled;
        dir = -pc.w;
    } else {
        dir = normalize(sx * pc.u_scaled + sy * pc.v_scaled - pc.w);
    }
}
