// The path tracer (--integrator path), mirrored in src/render/cpu/path.rs: one path per
// camera sample, next-event estimation at every vertex, BSDF sampling to continue, the
// two combined by the power heuristic, Russian roulette. The path's state lives in
// registers: unlike Whitted's tree it never splits, so it needs no stack. The estimator
// and the conventions are in docs/path-tracing.md. Needs shade.glsl (and sampling.glsl).

float max3(vec3 v) {
    return max(v.x, max(v.y, v.z));
}

// The lobes of m at s seen from v (at a vertex the path may bounce from).
Lobes lobes(Material m, SurfacePoint s, vec3 v) {
    Lobes lb;
    lb.kd = diffuse_kd(s, v, m);
    lb.lobe_weight = area_lobe_weight(m);
    lb.mirror = vec3(0.0);
    lb.refract = vec3(0.0);
    lb.eta = 1.0;
    float cos_i = dot(s.ns, v);
    if (HAS_METAL && m.kind == MAT_METAL) {
        lb.mirror = m.reflectance * (has_fresnel(m) ? fresnel_term(m, cos_i) : m.base_color);
    } else if ((HAS_COAT && m.kind == MAT_COAT) || (HAS_GLASS && m.kind == MAT_GLASS)) {
        float n1 = s.front ? 1.0 : m.ior;
        float n2 = s.front ? m.ior : 1.0;
        float fr = fresnel_dielectric(cos_i, n1, n2);
        lb.mirror = vec3(fr);
        if (HAS_GLASS && m.kind == MAT_GLASS && fr < 1.0) {
            lb.eta = n1 / n2;
            lb.refract = (1.0 - fr) * m.base_color * (lb.eta * lb.eta);
        }
    }
    // The albedo of each part, roughly: the lobe's is its Fresnel tint times the
    // integral of its shape (1 for the microfacet models, whose D is normalised).
    float lobe = 0.0;
    if (lb.lobe_weight > 0.0 && has_lobe(m)) {
        float shape = (m.model == MODEL_GGX || m.model == MODEL_COOK_TORRANCE) ? 1.0
                    : m.model == MODEL_PHONG ? 2.0 * PI / (m.shininess + 1.0)
                    : 8.0 * PI / (m.shininess + 8.0);
        lobe = lb.lobe_weight * max3(fresnel_term(m, cos_i)) * shape;
    }
    vec4 a = vec4(max3(lb.kd) * PI, lobe, max3(lb.mirror), max3(lb.refract));
    float sum = a.x + a.y + a.z + a.w;
    lb.p = sum > 0.0 ? a / sum : vec4(0.0);
    return lb;
}

struct BsdfSample {
    vec3 dir;
    vec3 weight;    // f·cos/pdf (delta parts: their weight over the probability of choosing them)
    float pdf;      // solid-angle density; 0 for a delta part (no light sampling can find it)
    bool transmit;  // through the surface
    bool valid;
};

// Which part the uniform c picks: the first whose cumulative probability exceeds it, or
// the last part with any probability (rounding can leave the sum below 1); 4: none.
uint pick_part(vec4 p, float c) {
    float acc = 0.0;
    for (uint i = 0u; i < 4u; i++) {
        acc += p[i];
        if (p[i] > 0.0 && c < acc) return i;
    }
    for (int i = 3; i >= 0; i--) {
        if (p[i] > 0.0) return uint(i);
    }
    return 4u;
}

// Samples the BSDF at s for the incoming direction d (v = -d): c picks the part, u the
// direction within it. Not valid: the path ends here.
BsdfSample sample_bsdf(Lobes lb, Material m, SurfacePoint s, vec3 d, float c, vec2 u) {
    BsdfSample bs = BsdfSample(vec3(0.0), vec3(0.0), 0.0, false, false);
    vec3 v = -d;
    uint part = pick_part(lb.p, c);
    if (part <= 1u) {
        vec3 l = part == 0u ? sample_cosine(s.ns, u) : sample_lobe(m, s.ns, v, u);
        // Light from below the shading or the geometric surface does not reflect (as in
        // light_contribution).
        if (dot(s.ns, l) <= 0.0 || dot(s.ng, l) <= 0.0) return bs;
        float pdf = bsdf_pdf(lb, m, s.ns, l, v);
        if (!(pdf > 0.0)) return bs;
        bs = BsdfSample(l, brdf_cos(m, lb.kd, s.ns, l, v, lb.lobe_weight) / pdf, pdf, false, true);
    } else if (part == 2u) {
        vec3 r = reflect(d, s.ns);
        if (dot(r, s.ng) <= 0.0) r = reflect(d, s.ng);
        bs = BsdfSample(r, lb.mirror / lb.p.z, 0.0, false, true);
    } else if (part == 3u) {
        float cos_i = dot(s.ns, v);
        float k = 1.0 - lb.eta * lb.eta * (1.0 - cos_i * cos_i);
        vec3 t = normalize(lb.eta * d + (lb.eta * cos_i - sqrt(max(k, 0.0))) * s.ns);
        bs = BsdfSample(t, lb.refract / lb.p.w, 0.0, true, true);
    }
    return bs;
}

// Rec. 709 luminance, as the host weighs lights by power (src/scene/area_lights.rs).
float luminance(vec3 c) {
    return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
}

// 1/Σ power of the area lights, from the first light's power and probability: lights are
// picked in proportion to power, so a light's probability per unit of emitting area is
// luminance·faces/Σ power whichever light it is, and a BSDF ray that hits an emitter
// needs no table from primitives to lights.
float power_scale() {
    if (!HAS_AREA_LIGHTS || num_area_lights() == 0u) return 0.0;
    AreaLight a = load_area_light(0u);
    float area;
    if (a.kind == AREA_SPHERE) {
        area = 4.0 * PI * a.radius * a.radius;
    } else {
        float faces = (a.kind & AREA_ONE_SIDED) != 0u ? 1.0 : 2.0;
        float shape = (a.kind & AREA_SHAPE) == AREA_TRIANGLE ? 0.5 : 1.0;
        area = shape * length(cross(a.e1, a.e2)) * faces;
    }
    return a.pmf / (luminance(a.radiance) * area);
}

// Whether a material is one of the area lights (src/scene/area_lights.rs): it emits, is
// not unlit, and its emission has no texture.
bool sampled_emitter(Material m) {
    bool textured = HAS_MATERIAL_MAPS && m.maps != 0u && load_maps(m.maps - 1u).emissive.texture != 0u;
    return m.unlit == 0u && !textured && max3(m.emission) > 0.0;
}

// The density, times the light samples per vertex, with which next-event estimation from
// `from` would have found the emitter point s (hit along dir): 0 for what it cannot
// sample (planes, textured or unlit emission, the inside of a sphere, the back of a
// one-sided emitter). `raw` is the hit's material before its maps.
float light_pdf(float scale, vec3 from, vec3 dir, Hit hit, SurfacePoint s, Material raw) {
    if (scale == 0.0 || hit.kind == HIT_PLANE || !sampled_emitter(raw)) return 0.0;
    float per_power = scale * luminance(raw.emission) * float(pc.light_samples);
    Prim p = load_prim(hit.index);
    if (HAS_SPHERES && hit.kind == PRIM_SPHERE) {
        vec3 to_c = p.p0 - from;
        float d2 = dot(to_c, to_c);
        float r2 = p.p1.x * p.p1.x;
        if (!outside_sphere(p.p0, p.p1.x, d2)) return 0.0;
        float sin2_max = r2 / d2;
        float one_minus_cos_max = sin2_max / (1.0 + sqrt(max(0.0, 1.0 - sin2_max)));
        return per_power * 4.0 * PI * r2 / (2.0 * PI * one_minus_cos_max);
    }
    bool one_sided = raw.single_sided != 0u;
    if (one_sided && !s.front) return 0.0;
    float cos_l = abs(dot(s.ng, dir));
    if (cos_l == 0.0) return 0.0;
    vec3 to_p = s.p - from;
    return per_power * (one_sided ? 1.0 : 2.0) * dot(to_p, to_p) / cos_l;
}

// Random dimensions a path vertex uses: 2n for its light samples, then the part, two
// for the direction and one for Russian roulette.
uint vertex_dimensions() {
    return 2u * pc.light_samples + 4u;
}

// Radiance along one camera ray by path tracing. counts = (primary, shadow, secondary,
// dropped).
vec3 trace_path_pt(vec3 o, vec3 d, uint pixel, uint smp, inout uvec4 counts) {
    vec3 origin = o;
    vec3 dir = d;
    vec2 cam_cone = camera_cone();
    float cone = cam_cone.x;
    float scale = power_scale();
    vec3 beta = vec3(1.0);
    // Undoes the η² of refraction in the roulette's throughput (pbrt-v4's etaScale): a
    // path inside glass is not dimmer, only its radiance is scaled.
    float eta_scale = 1.0;
    vec3 radiance = vec3(0.0);
    // Where the last bounce came from and its BSDF density; 0 after the camera and after
    // delta bounces, whose emitters count whole.
    vec3 prev_p = vec3(0.0);
    float prev_pdf = 0.0;
    uint depth = 0u;
    counts.x++;
    while (true) {
        Hit hit = trace_ray(origin, dir, INF, false);
        if (hit.index == NO_HIT) {
            radiance += beta * pc.background;
            break;
        }
        SurfacePoint s = surface_point(origin, dir, hit);
        Material raw = load_material(s.material);
        Material m = raw;
        float cone_here = cone + cam_cone.y * hit.t;
        apply_maps(s, m, hit, dir, cone_here);
        vec3 v = -dir;
        if (HAS_VOLUME && !s.front && m.kind == MAT_GLASS) beta *= exp(-m.attenuation * hit.t);
        vec3 emitted = HAS_EMISSION ? m.emission : vec3(0.0);
        float w_emit = 1.0;
        if (HAS_AREA_LIGHTS && prev_pdf > 0.0 && emitted != vec3(0.0)) {
            w_emit = power_heuristic(prev_pdf, light_pdf(scale, prev_p, dir, hit, s, raw));
        }
        // The last vertex a path may have gathers direct light only: no lobes to sample,
        // so no MIS weights either.
        bool last = depth >= pc.max_depth;
        Lobes lb = no_lobes();
        if (!last) lb = lobes(m, s, v);
        uint dim0 = 2u + depth * vertex_dimensions();
        vec3 direct = direct_light(s, v, m, pixel, smp, dim0, !last, lb, counts.y);
        radiance += beta * (emitted * w_emit + direct);
        if (last) break;
        uint db = dim0 + 2u * pc.light_samples;
        BsdfSample bs = sample_bsdf(lb, m, s, dir, random01(pc.seed, pixel, smp, db),
                                    vec2(random01(pc.seed, pixel, smp, db + 1u),
                                         random01(pc.seed, pixel, smp, db + 2u)));
        if (!bs.valid) break;
        beta *= bs.weight;
        if (bs.transmit) eta_scale /= lb.eta * lb.eta;
        if (!(max3(beta) > 0.0) || any(isinf(beta)) || any(isnan(beta))) break;
        // Russian roulette: past a few bounces a path survives with probability equal to
        // its throughput (at most 1), and a survivor's weight grows to make up for the
        // others: unbiased, and the expected path length stays finite.
        if (depth + 1u >= ROULETTE_DEPTH) {
            float q = max3(beta * eta_scale);
            if (q < 1.0) {
                if (random01(pc.seed, pixel, smp, db + 3u) >= q) break;
                beta /= q;
            }
        }
        prev_p = s.p;
        prev_pdf = bs.pdf;
        origin = offset_ray(s.p, bs.transmit ? -s.ng : s.ng, s.err);
        dir = bs.dir;
        cone = cone_here;
        depth++;
        counts.z++;
    }
    return radiance;
}
