// Point and spot lights at a surface point, mirrored in src/render/cpu/shade.rs
// (positional_irradiance). A function of its own, needing only features and types, so
// that shaders/probe.comp can call it without the scene's buffers.

// Direction l, distance and irradiance E of light `light` at p: E = I/d², times
// KHR_lights_punctual's range window clamp(1 − (d/range)⁴, 0, 1) and, for spots, its
// smooth cone falloff, squared. False when no light arrives (the light sits on p, or p
// is outside the cone or the range): then no shadow ray is spent on it.
bool positional_irradiance(Light light, vec3 p, out vec3 l, out float dist, out vec3 irradiance) {
    l = vec3(0.0);
    dist = 0.0;
    irradiance = vec3(0.0);
    vec3 to_light = light.position - p;
    float d2 = dot(to_light, to_light);
    if (d2 == 0.0) return false;  // light exactly on the surface: no defined direction
    dist = sqrt(d2);
    l = to_light / dist;
    irradiance = light.intensity / d2;
    if (HAS_LIGHT_RANGE && light.range > 0.0) {
        float q = dist / light.range;
        q *= q;
        irradiance *= clamp(1.0 - q * q, 0.0, 1.0);
    }
    if (HAS_SPOT_LIGHTS && light.kind == LIGHT_SPOT) {
        float a = clamp(dot(light.direction, -l) * light.angle_scale + light.angle_offset, 0.0, 1.0);
        irradiance *= a * a;
    }
    return irradiance != vec3(0.0);
}
