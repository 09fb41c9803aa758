//! The path tracer (`--integrator path`), the same algorithm as
//! `shaders/lib/path.glsl`: one path per camera sample, next-event estimation at every
//! vertex, BSDF sampling to continue, the two combined by the power heuristic, Russian
//! roulette. docs/path-tracing.md gives the estimator and the conventions.
use super::float::{v3, R, V2, V3};
use glam::UVec4;

use super::brdf::{brdf_cos, fresnel_dielectric, fresnel_term, has_fresnel, has_lobe};
use super::intersect::{offset_ray, INF};
use super::sample;
use super::shade::{
    area_lobe_weight, diffuse_kd, direct_light, power_heuristic, reflect, surface_point, RngSite,
    SurfacePoint,
};
use super::traverse::{trace_ray, Hit, HIT_PLANE, NO_HIT};
use crate::gpu_types::{self as gt, Material, PushConstants};
use crate::rng::random;
use crate::scene::flatten::FlatScene;

/// What one vertex of a path can do next, and how likely the sampler picks each.
pub struct Lobes {
    /// The diffuse part `k_d/π` (as direct light sees it).
    pub kd: V3,
    /// The lobe's weight for lights with area and indirect light (the rest of the
    /// reflection is the mirror's).
    pub lobe_weight: R,
    /// Probabilities of sampling the diffuse term, the lobe, the mirror reflection and
    /// the refraction, in proportion to their estimated albedos; all zero when the
    /// surface reflects nothing.
    pub p: [R; 4],
    /// The mirror reflection's weight (reflectance times its tint or Fresnel term).
    pub mirror: V3,
    /// The refraction's weight: `(1 − F)·tint·η²`.
    pub refract: V3,
    /// `n₁/n₂` across the surface, in the direction of the incoming ray.
    pub eta: R,
}

fn max3(v: V3) -> R {
    v.x.max(v.y).max(v.z)
}

/// The lobes of `m` at `s` seen from `v` (at a vertex the path may bounce from).
pub fn lobes(m: &Material, s: &SurfacePoint, v: V3) -> Lobes {
    let kd = diffuse_kd(s, v, m);
    let lobe_weight = area_lobe_weight(m);
    let cos_i = s.ns.dot(v);
    let (mut mirror, mut refract, mut eta) = (V3::ZERO, V3::ZERO, 1.0);
    if m.kind == gt::MAT_METAL {
        let tint = if has_fresnel(m) {
            fresnel_term(m, cos_i)
        } else {
            v3(m.base_color)
        };
        mirror = m.reflectance as R * tint;
    } else if m.kind == gt::MAT_COAT || m.kind == gt::MAT_GLASS {
        let ior = m.ior as R;
        let (n1, n2) = if s.front { (1.0, ior) } else { (ior, 1.0) };
        let fr = fresnel_dielectric(cos_i, n1, n2);
        mirror = V3::splat(fr);
        if m.kind == gt::MAT_GLASS && fr < 1.0 {
            eta = n1 / n2;
            refract = (1.0 - fr) * v3(m.base_color) * (eta * eta);
        }
    }
    // The albedo of each part, roughly: the lobe's is its Fresnel tint times the
    // integral of its shape (1 for the microfacet models, whose D is normalised).
    let lobe = if lobe_weight > 0.0 && has_lobe(m) {
        let shape = match m.model {
            gt::MODEL_GGX | gt::MODEL_COOK_TORRANCE => 1.0,
            gt::MODEL_PHONG => 2.0 * super::float::PI / (m.shininess as R + 1.0),
            _ => 8.0 * super::float::PI / (m.shininess as R + 8.0),
        };
        lobe_weight * max3(fresnel_term(m, cos_i)) * shape
    } else {
        0.0
    };
    let a = [
        max3(kd) * super::float::PI,
        lobe,
        max3(mirror),
        max3(refract),
    ];
    let sum = a[0] + a[1] + a[2] + a[3];
    let p = if sum > 0.0 {
        a.map(|x| x / sum)
    } else {
        [0.0; 4]
    };
    Lobes {
        kd,
        lobe_weight,
        p,
        mirror,
        refract,
        eta,
    }
}

/// The density of the material's lobe sampler for direction `l` (`lobe_pdf` in sampling.glsl).
pub fn lobe_pdf(m: &Material, n: V3, l: V3, v: V3) -> R {
    match m.model {
        gt::MODEL_GGX => sample::ggx_pdf(n, l, v, m.roughness as R),
        gt::MODEL_COOK_TORRANCE => sample::beckmann_pdf(n, l, v, m.roughness as R),
        gt::MODEL_PHONG => sample::phong_pdf(n, l, v, m.shininess as R),
        _ => sample::blinn_phong_pdf(n, l, v, m.shininess as R),
    }
}

/// A direction from the material's lobe sampler (`sample_lobe` in sampling.glsl).
pub fn sample_lobe(m: &Material, n: V3, v: V3, u: V2) -> V3 {
    match m.model {
        gt::MODEL_GGX => sample::ggx(n, v, m.roughness as R, u),
        gt::MODEL_COOK_TORRANCE => sample::beckmann(n, v, m.roughness as R, u),
        gt::MODEL_PHONG => sample::phong(n, v, m.shininess as R, u),
        _ => sample::blinn_phong(n, v, m.shininess as R, u),
    }
}

/// The solid-angle density with which [`sample_bsdf`] picks direction `l` among the
/// non-delta parts: the mixture of the diffuse and the lobe sampler.
/// `n` is the shading normal the samplers work about.
pub fn bsdf_pdf(lb: &Lobes, m: &Material, n: V3, l: V3, v: V3) -> R {
    let mut pdf = 0.0;
    if lb.p[0] > 0.0 {
        pdf += lb.p[0] * sample::cosine_pdf(n, l);
    }
    if lb.p[1] > 0.0 {
        pdf += lb.p[1] * lobe_pdf(m, n, l, v);
    }
    pdf
}

/// A direction the BSDF chose.
pub struct BsdfSample {
    pub dir: V3,
    /// `f·cos/pdf` (delta parts: their weight over the probability of choosing them).
    pub weight: V3,
    /// The solid-angle density; 0 for a delta part (no light sampling can find it).
    pub pdf: R,
    /// Through the surface (refraction).
    pub transmit: bool,
}

/// Which part the uniform `c` picks: the first whose cumulative probability exceeds
/// it, or the last part with any probability (rounding can leave the sum below 1).
fn pick(p: &[R; 4], c: R) -> Option<usize> {
    let mut acc = 0.0;
    for (i, &pi) in p.iter().enumerate() {
        acc += pi;
        if pi > 0.0 && c < acc {
            return Some(i);
        }
    }
    p.iter().rposition(|&pi| pi > 0.0)
}

/// Samples the BSDF at `s` for the incoming ray direction `d` (`v = −d`): `c` picks
/// the part, `u` the direction within it. `None`: the path ends here (nothing
/// reflects, or the direction fell below the surface).
pub fn sample_bsdf(
    lb: &Lobes,
    m: &Material,
    s: &SurfacePoint,
    d: V3,
    c: R,
    u: V2,
) -> Option<BsdfSample> {
    let v = -d;
    match pick(&lb.p, c)? {
        part @ (0 | 1) => {
            let l = if part == 0 {
                sample::cosine(s.ns, u)
            } else {
                sample_lobe(m, s.ns, v, u)
            };
            // Light from below the shading or the geometric surface does not reflect
            // (as in `light_contribution`).
            if s.ns.dot(l) <= 0.0 || s.ng.dot(l) <= 0.0 {
                return None;
            }
            let pdf = bsdf_pdf(lb, m, s.ns, l, v);
            if pdf.is_nan() || pdf <= 0.0 {
                return None;
            }
            let f = brdf_cos(m, lb.kd, s.ns, l, v, lb.lobe_weight);
            Some(BsdfSample {
                dir: l,
                weight: f / pdf,
                pdf,
                transmit: false,
            })
        }
        2 => {
            let mut r = reflect(d, s.ns);
            if r.dot(s.ng) <= 0.0 {
                r = reflect(d, s.ng);
            }
            Some(BsdfSample {
                dir: r,
                weight: lb.mirror / lb.p[2],
                pdf: 0.0,
                transmit: false,
            })
        }
        _ => {
            let (eta, cos_i) = (lb.eta, s.ns.dot(v));
            let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
            let dir = (eta * d + (eta * cos_i - k.max(0.0).sqrt()) * s.ns).normalize();
            Some(BsdfSample {
                dir,
                weight: lb.refract / lb.p[3],
                pdf: 0.0,
                transmit: true,
            })
        }
    }
}

/// Rec. 709 luminance, as the host weighs lights by power (`scene::area_lights`).
fn luminance(c: V3) -> R {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// `1/Σ power` of the area lights, from the first light's power and probability: the
/// host picks lights in proportion to power, so a light's probability per unit of
/// emitting area is `luminance · faces / Σ power` whichever light it is, and a BSDF ray
/// that hits an emitter needs no table from primitives to lights.
pub fn power_scale(scene: &FlatScene) -> R {
    let Some(a) = scene.area_lights.first() else {
        return 0.0;
    };
    let area = if a.kind & gt::AREA_SHAPE == gt::AREA_SPHERE {
        4.0 * super::float::PI * a.radius as R * a.radius as R
    } else {
        let len = v3(a.e1).cross(v3(a.e2)).length();
        let faces = if a.kind & gt::AREA_ONE_SIDED != 0 {
            1.0
        } else {
            2.0
        };
        let shape = if a.kind & gt::AREA_SHAPE == gt::AREA_TRIANGLE {
            0.5
        } else {
            1.0
        };
        shape * len * faces
    };
    a.pmf as R / (luminance(v3(a.radiance)) * area)
}

/// The density, times the light samples per vertex, with which next-event estimation
/// from `from` would have found the emitter point `s` (hit along `dir`): 0 for what it
/// cannot sample (planes, textured or unlit emission, the inside of a sphere, the back
/// of a one-sided emitter).
#[allow(clippy::too_many_arguments)]
fn light_pdf(
    scene: &FlatScene,
    pc: &PushConstants,
    scale: R,
    from: V3,
    dir: V3,
    hit: &Hit,
    s: &SurfacePoint,
    m: &Material,
) -> R {
    if scale == 0.0
        || hit.kind == HIT_PLANE
        || !crate::scene::area_lights::emits(&scene.material_maps, m)
    {
        return 0.0;
    }
    let per_power = scale * luminance(v3(m.emission)) * pc.light_samples as R;
    let prim = &scene.prims[hit.index as usize];
    if hit.kind == gt::PRIM_SPHERE {
        let (c, r) = (v3(prim.p0), prim.p1[0] as R);
        let to_c = c - from;
        let (d2, r2) = (to_c.dot(to_c), r * r);
        if !super::area::outside_sphere(c, r, d2) {
            return 0.0;
        }
        let sin2_max = r2 / d2;
        let one_minus_cos_max = sin2_max / (1.0 + (1.0 - sin2_max).max(0.0).sqrt());
        let pmf = per_power * 4.0 * super::float::PI * r2;
        return pmf / (2.0 * super::float::PI * one_minus_cos_max);
    }
    let one_sided = m.single_sided != 0;
    if one_sided && !s.front {
        return 0.0;
    }
    let cos_l = s.ng.dot(dir).abs();
    let to_p = s.p - from;
    if cos_l == 0.0 {
        return 0.0;
    }
    let faces = if one_sided { 1.0 } else { 2.0 };
    per_power * faces * to_p.dot(to_p) / cos_l
}

/// Random dimensions a path vertex uses: `2n` for its light samples, then the part, two
/// for the direction and one for Russian roulette.
pub fn vertex_dimensions(light_samples: u32) -> u32 {
    2 * light_samples + 4
}

/// Radiance along one camera ray by path tracing (`trace_path_pt` in path.glsl).
/// `counts` = (primary, shadow, secondary, dropped). The camera ray comes as its origin,
/// direction and, when the caller has traced it already, its hit.
pub fn trace(
    scene: &FlatScene,
    pc: &PushConstants,
    (o, d, mut first): (V3, V3, Option<Hit>),
    pixel: u32,
    smp: u32,
    counts: &mut UVec4,
) -> V3 {
    let (mut origin, mut dir) = (o, d);
    let (mut cone, spread) = super::maps::camera_cone(scene, pc);
    let background = v3(pc.background);
    let scale = power_scale(scene);
    let mut beta = V3::ONE;
    // Undoes the η² of refraction in the roulette's throughput (pbrt-v4's etaScale): a
    // path inside glass is not dimmer, only its radiance is scaled.
    let mut eta_scale: R = 1.0;
    let mut radiance = V3::ZERO;
    // Where the last bounce came from and its BSDF density: `None` after the camera
    // and after delta bounces, whose emitters count whole.
    let mut prev: Option<(V3, R)> = None;
    let mut depth = 0u32;
    counts.x += 1;
    loop {
        let hit = first
            .take()
            .unwrap_or_else(|| trace_ray(scene, pc, origin, dir, INF, false));
        if hit.index == NO_HIT {
            radiance += beta * background;
            break;
        }
        let mut s = surface_point(scene, origin, dir, &hit);
        let raw = scene.materials[s.material as usize];
        let mut material = raw;
        let cone_here = cone + spread * hit.t;
        super::maps::apply_maps(scene, &mut s, &mut material, &hit, dir, cone_here);
        let m = &material;
        let v = -dir;
        if !s.front && m.kind == gt::MAT_GLASS {
            beta *= (-v3(m.attenuation) * hit.t).exp();
        }
        let emitted = v3(m.emission);
        let w_emit = match prev {
            Some((from, pdf)) if emitted != V3::ZERO => {
                power_heuristic(pdf, light_pdf(scene, pc, scale, from, dir, &hit, &s, &raw))
            }
            _ => 1.0,
        };
        // The last vertex a path may have gathers direct light only: no lobes to sample,
        // so no MIS weights either.
        let last = depth >= pc.max_depth;
        let lb = (!last).then(|| lobes(m, &s, v));
        let dim0 = 2 + depth * vertex_dimensions(pc.light_samples);
        let site = RngSite { pixel, smp, dim0 };
        let direct = direct_light(scene, pc, &s, v, m, site, lb.as_ref(), &mut counts.y);
        radiance += beta * (emitted * w_emit + direct);
        let Some(lb) = lb else {
            break;
        };
        let db = dim0 + 2 * pc.light_samples;
        let rnd = |k: u32| random(pc.seed, pixel, smp, db + k) as R;
        let Some(bs) = sample_bsdf(&lb, m, &s, dir, rnd(0), V2::new(rnd(1), rnd(2))) else {
            break;
        };
        beta *= bs.weight;
        if bs.transmit {
            eta_scale /= lb.eta * lb.eta;
        }
        if max3(beta) <= 0.0 || !beta.is_finite() {
            break;
        }
        // Russian roulette: past a few bounces a path survives with probability equal to
        // its throughput (at most 1), and a survivor's weight grows to make up for the
        // others: unbiased, and the expected path length stays finite.
        if depth + 1 >= crate::interface::ROULETTE_DEPTH {
            let q = max3(beta * eta_scale);
            if q < 1.0 {
                if rnd(3) >= q {
                    break;
                }
                beta /= q;
            }
        }
        prev = (bs.pdf > 0.0).then_some((s.p, bs.pdf));
        origin = offset_ray(s.p, if bs.transmit { -s.ng } else { s.ng }, s.err);
        dir = bs.dir;
        cone = cone_here;
        depth += 1;
        counts.z += 1;
    }
    radiance
}
