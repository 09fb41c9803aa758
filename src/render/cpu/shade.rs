//! Shading and the explicit-stack path tree, the same algorithm as
//! `shaders/lib/shade.glsl` (comments there give the formulas and the reasons).

use glam::UVec4;

use super::float::{v3, ONE_MINUS_EPS, PI, R, V2, V3};

use super::brdf::{brdf_cos, fresnel_dielectric, fresnel_term, has_fresnel, has_lobe};
use super::intersect::{offset_ray, GAMMA_3, GAMMA_5, GAMMA_7};
use super::traverse::{trace_ray, Hit, HIT_PLANE, NO_HIT, NO_INSTANCE};
use crate::gpu_types::{self as gt, Material, PushConstants};
use crate::scene::flatten::FlatScene;

use super::area;
use super::intersect::INF;
use crate::rng::random;

/// GLSL `reflect`: `d − 2⟨n,d⟩n`.
pub fn reflect(d: V3, n: V3) -> V3 {
    d - 2.0 * n.dot(d) * n
}

/// `v` scaled so that its largest component is ±1, so that normalising it cannot
/// overflow or underflow (`unit_max` in shade.glsl).
fn unit_max(v: V3) -> V3 {
    let m = v.abs().max_element();
    if m > 0.0 {
        v / m
    } else {
        v
    }
}

/// A hit, ready for shading: position, unit normals facing the incoming ray, whether
/// the front face was hit, and the material.
pub struct SurfacePoint {
    pub p: V3,
    /// Bound on the absolute rounding error of `p`, per component.
    pub err: V3,
    pub ng: V3,
    pub ns: V3,
    pub front: bool,
    pub material: u32,
}

/// The hit point comes from the barycentrics, the sphere or the plane rather than from
/// `o + t·d` (see `surface_point` in shade.glsl).
pub fn surface_point(scene: &FlatScene, o: V3, d: V3, hit: &Hit) -> SurfacePoint {
    let q = o + hit.t * d;
    let (p, err);
    let (mut ng, mut ns, material);
    if hit.kind == HIT_PLANE {
        let pl = &scene.planes[hit.index as usize];
        ng = v3(pl.normal);
        ns = ng;
        material = pl.material;
        p = q - (ng.dot(q) - pl.offset as R) * ng;
        err = GAMMA_7 * (q.abs() + V3::splat((pl.offset as R).abs()));
    } else {
        let prim = &scene.prims[hit.index as usize];
        material = prim.material;
        let p0 = v3(prim.p0);
        if hit.kind == gt::PRIM_SPHERE {
            ng = (q - p0).normalize();
            ns = ng;
            p = p0 + prim.p1[0] as R * ng;
            err = GAMMA_5 * (p0.abs() + V3::splat(prim.p1[0] as R));
        } else {
            // The barycentric point, in world space (see shade.glsl).
            let (b0, b1, b2) = (
                (1.0 - hit.u - hit.v) * p0,
                hit.u * v3(prim.p1),
                hit.v * v3(prim.p2),
            );
            let bary = b0 + b1 + b2;
            let e = GAMMA_7 * (b0.abs() + b1.abs() + b2.abs());
            (p, err) = if hit.instance != NO_INSTANCE {
                let ins = &scene.instances[hit.instance as usize];
                let w = ins.object_to_world;
                let kappa = ins.inverse_error as R;
                let lin = |k: usize| v3([w[k][0], w[k][1], w[k][2]]);
                let row = |k: usize| {
                    w[k][0] as R * bary.x
                        + w[k][1] as R * bary.y
                        + w[k][2] as R * bary.z
                        + w[k][3] as R
                };
                let ap = bary.abs();
                // The point's error through M, M's own rounding, and the mismatch of
                // M and the stored M⁻¹ (see `instance_to_world` in buffers.glsl).
                let bound = |k: usize| {
                    let mp = lin(k).abs().dot(ap) + (w[k][3] as R).abs();
                    let size = lin(k).abs().dot(V3::ONE);
                    lin(k).abs().dot(e) + GAMMA_3 * mp + 3.0 * kappa * (mp + size)
                };
                (
                    V3::new(row(0), row(1), row(2)),
                    V3::new(bound(0), bound(1), bound(2)),
                )
            } else {
                (bary, e)
            };
            let mut g = unit_max((v3(prim.p1) - p0).cross(v3(prim.p2) - p0));
            // No normals buffer: the scene has no vertex normals (flat shading only).
            let mut interp = V3::ZERO;
            if let Some(pn) = scene.normals.get(hit.index as usize) {
                interp = (1.0 - hit.u - hit.v) * v3(pn.n0) + hit.u * v3(pn.n1) + hit.v * v3(pn.n2);
            }
            if hit.instance != NO_INSTANCE {
                // Object → world by M⁻ᵀ: r0·n.x + r1·n.y + r2·n.z for the rows r of M⁻¹.
                let ins = &scene.instances[hit.instance as usize];
                let r = |k: usize| {
                    let w = ins.world_to_object[k];
                    v3([w[0], w[1], w[2]])
                };
                let to_world = |n: V3| r(0) * n.x + r(1) * n.y + r(2) * n.z;
                g = to_world(g);
                interp = to_world(interp);
            }
            // A sliver with parallel edges in f32: face on to the ray (see shade.glsl).
            let g = unit_max(g);
            ng = if g.dot(g) > 0.0 { g.normalize() } else { -d };
            ns = if interp.dot(interp) > 0.0 {
                interp.normalize()
            } else {
                ng
            };
        }
    }
    let front = ng.dot(d) < 0.0;
    if !front {
        ng = -ng;
        ns = -ns;
    }
    let ns = if ns.dot(d) < 0.0 { ns } else { ng };
    SurfacePoint {
        p,
        err,
        ng,
        ns,
        front,
        material,
    }
}

/// One light's contribution (`light_contribution` in shade.glsl).
#[allow(clippy::too_many_arguments)]
fn light_contribution(
    scene: &FlatScene,
    pc: &PushConstants,
    s: &SurfacePoint,
    v: V3,
    origin: V3,
    m: &Material,
    kd: V3,
    l: V3,
    dist: R,
    irradiance: V3,
    lobe_weight: R,
    shadow_rays: &mut u32,
) -> V3 {
    if s.ns.dot(l) <= 0.0 || s.ng.dot(l) <= 0.0 {
        return V3::ZERO;
    }
    *shadow_rays += 1;
    if trace_ray(scene, pc, origin, l, dist, true).index != NO_HIT {
        return V3::ZERO;
    }
    brdf_cos(m, kd, s.ns, l, v, lobe_weight) * irradiance
}

/// Direction, distance and irradiance of a point or spot light at `p`: `I/d²` times
/// KHR_lights_punctual's range window `clamp(1 − (d/range)⁴, 0, 1)` and, for spots, its
/// cone falloff `clamp(cos·scale + offset, 0, 1)²`. `None` when no light arrives (the
/// light sits on `p`, or `p` is outside the cone or the range): no shadow ray is spent.
pub fn positional_irradiance(light: &gt::Light, p: V3) -> Option<(V3, R, V3)> {
    let to_light = v3(light.position) - p;
    let d2 = to_light.dot(to_light);
    if d2 == 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    let l = to_light / dist;
    let mut e = v3(light.intensity) / d2;
    if light.range > 0.0 {
        let mut q = dist / light.range as R;
        q *= q;
        e *= (1.0 - q * q).clamp(0.0, 1.0);
    }
    if light.kind == gt::LIGHT_SPOT {
        let cos = v3(light.direction).dot(-l);
        let a = (cos * light.angle_scale as R + light.angle_offset as R).clamp(0.0, 1.0);
        e *= a * a;
    }
    (e != V3::ZERO).then_some((l, dist, e))
}

/// Which random numbers a shading point draws: (pixel, sample) and the first of its
/// dimensions (`dim0`); light sample `j` reads dimensions `dim0 + 2j` and `dim0 + 2j + 1`.
#[derive(Clone, Copy)]
pub struct RngSite {
    pub pixel: u32,
    pub smp: u32,
    pub dim0: u32,
}

/// The diffuse part `k_d/π` that direct light sees (`diffuse_kd` in shade.glsl): zero
/// for metals without a Fresnel mode and for glass.
pub fn diffuse_kd(s: &SurfacePoint, v: V3, m: &Material) -> V3 {
    let base = v3(m.base_color);
    match m.kind {
        gt::MAT_DIFFUSE => base / PI,
        gt::MAT_COAT => base / PI * (1.0 - fresnel_dielectric(s.ns.dot(v), 1.0, m.ior as R)),
        gt::MAT_METAL if has_fresnel(m) => base / PI,
        _ => V3::ZERO,
    }
}

/// The lobe's share of the reflection of lights with area and of indirect light
/// (`area_lobe_weight` in shade.glsl); the mirror ray carries the rest.
pub fn area_lobe_weight(m: &Material) -> R {
    match m.kind {
        _ if !has_lobe(m) => 0.0,
        gt::MAT_DIFFUSE => 1.0,
        gt::MAT_METAL if has_fresnel(m) => 1.0 - m.reflectance as R,
        _ => 0.0,
    }
}

/// The power heuristic (β = 2) of multiple importance sampling for a sample drawn with
/// density `a` against another strategy's `b` (both already multiplied by their sample
/// counts): `a²/(a² + b²)`, written so that neither overflows nor divides 0 by 0.
pub fn power_heuristic(a: R, b: R) -> R {
    if a <= 0.0 {
        return 0.0;
    }
    let r = b / a;
    1.0 / (1.0 + r * r)
}

/// Direct light at `s` (`direct_light` in shade.glsl). With `mis` (the path tracer), each
/// area-light sample is weighted by the power heuristic against the BSDF sampling of
/// these lobes, which also finds the light.
#[allow(clippy::too_many_arguments)]
pub fn direct_light(
    scene: &FlatScene,
    pc: &PushConstants,
    s: &SurfacePoint,
    v: V3,
    m: &Material,
    site: RngSite,
    mis: Option<&super::path::Lobes>,
    shadow_rays: &mut u32,
) -> V3 {
    // The path tracer's lobes hold the diffuse part already.
    let kd = mis.map_or_else(|| diffuse_kd(s, v, m), |lb| lb.kd);
    let lobe = has_lobe(m);
    if kd == V3::ZERO && !lobe {
        return V3::ZERO;
    }
    let origin = offset_ray(s.p, s.ng, s.err);
    let mut sum = V3::ZERO;
    let (points, directionals) = scene.lights.split_at(pc.num_point_lights as usize);
    for light in points {
        if let Some((l, dist, e)) = positional_irradiance(light, s.p) {
            sum += light_contribution(scene, pc, s, v, origin, m, kd, l, dist, e, 1.0, shadow_rays);
        }
    }
    for light in directionals {
        let (l, e) = (v3(light.position), v3(light.intensity));
        sum += light_contribution(scene, pc, s, v, origin, m, kd, l, INF, e, 1.0, shadow_rays);
    }
    // The lobe's share of an area light's reflection (see shade.glsl).
    let area_lobe = area_lobe_weight(m);
    if !scene.area_lights.is_empty() && (kd != V3::ZERO || area_lobe > 0.0) {
        let n = pc.light_samples;
        let nx = (n as R).sqrt() as u32;
        let grid = nx * nx == n;
        let mut area_sum = V3::ZERO;
        for j in 0..n {
            let dim = site.dim0 + 2 * j;
            let r = V2::new(
                random(pc.seed, site.pixel, site.smp, dim) as R,
                random(pc.seed, site.pixel, site.smp, dim + 1) as R,
            );
            let mut u = if grid {
                (V2::new((j % nx) as R, (j / nx) as R) + r) / nx as R
            } else {
                V2::new((j as R + r.x) / n as R, r.y)
            };
            let a = &scene.area_lights[area::choose(&scene.area_lights, u.x)];
            u.x = ((u.x - (a.cdf - a.pmf) as R) / a.pmf as R).clamp(0.0, ONE_MINUS_EPS);
            let Some((q, weight, pdf)) = area::sample(a, s.p, u) else {
                continue;
            };
            let to_q = q - origin;
            let dist = to_q.length();
            if dist == 0.0 {
                continue;
            }
            // Stop short of the light's own surface (see shade.glsl).
            let size = if a.kind & gt::AREA_SHAPE == gt::AREA_SPHERE {
                2.0 * a.radius as R
            } else {
                v3(a.e1).length() + v3(a.e2).length()
            };
            let dir = to_q / dist;
            let dist = dist - 16.0 * GAMMA_7 * (dist + size);
            let mut e = weight / a.pmf as R;
            if let Some(lobes) = mis {
                let p_light = n as R * a.pmf as R * pdf;
                e *= power_heuristic(p_light, super::path::bsdf_pdf(lobes, m, s.ns, dir, v));
            }
            area_sum += light_contribution(
                scene,
                pc,
                s,
                v,
                origin,
                m,
                kd,
                dir,
                dist,
                e,
                area_lobe,
                shadow_rays,
            );
        }
        sum += area_sum / n as R;
    }
    sum
}

#[derive(Clone, Copy, Default)]
struct PathEntry {
    origin: V3,
    dir: V3,
    weight: V3,
    depth: u32,
    /// The ray cone's width at `origin` (texture level of detail, lib/maps.glsl).
    cone: R,
}

/// A child is traced when its throughput is non-zero and at least `min_throughput`.
fn worth_tracing(w: V3, min_throughput: R) -> bool {
    let m = w.max_element();
    m > 0.0 && m >= min_throughput
}

/// Radiance along one camera ray, `trace_path` of shade.glsl: follow the current ray,
/// continue with the reflection, push a glass refraction, pop when a ray ends.
/// `counts` = (primary, shadow, secondary, dropped). The camera ray comes as its origin,
/// direction and, when the caller has traced it already, its hit.
pub fn trace_path(
    scene: &FlatScene,
    pc: &PushConstants,
    (o, d, mut first): (V3, V3, Option<Hit>),
    pixel: u32,
    smp: u32,
    counts: &mut UVec4,
) -> V3 {
    // The shader's stack is specialised to this many entries; the CPU bounds its Vec the
    // same way so the overflow rule behaves identically.
    let stack_size = crate::render::specialize::stack_size(pc.max_depth) as usize;
    let mut stack: Vec<PathEntry> = Vec::new();
    let (cone0, spread) = super::maps::camera_cone(scene, pc);
    let mut e = PathEntry {
        origin: o,
        dir: d,
        weight: V3::ONE,
        depth: 0,
        cone: cone0,
    };
    let background = v3(pc.background);
    let mut radiance = V3::ZERO;
    let mut vertex = 0;
    counts.x += 1;
    loop {
        let hit = first
            .take()
            .unwrap_or_else(|| trace_ray(scene, pc, e.origin, e.dir, INF, false));
        let mut next = None;
        if hit.index == NO_HIT {
            radiance += e.weight * background;
        } else {
            let mut s = surface_point(scene, e.origin, e.dir, &hit);
            let mut material = scene.materials[s.material as usize];
            // The cone widens with the distance travelled (curvature is ignored).
            let cone = e.cone + spread * hit.t;
            super::maps::apply_maps(scene, &mut s, &mut material, &hit, e.dir, cone);
            let m = &material;
            let v = -e.dir;
            if !s.front && m.kind == gt::MAT_GLASS {
                e.weight *= (-v3(m.attenuation) * hit.t).exp();
            }
            let dim0 = 2 + 2 * vertex * pc.light_samples;
            let site = RngSite { pixel, smp, dim0 };
            radiance += e.weight
                * (v3(m.emission) + direct_light(scene, pc, &s, v, m, site, None, &mut counts.y));
            vertex += 1;
            let mirror = m.kind == gt::MAT_METAL;
            let fresnel = m.kind == gt::MAT_COAT || m.kind == gt::MAT_GLASS;
            if e.depth < pc.max_depth && (mirror || fresnel) {
                let cos_i = s.ns.dot(v);
                let base = v3(m.base_color);
                let refl_weight;
                let mut refr_weight = V3::ZERO;
                let mut refr_dir = V3::ZERO;
                if mirror {
                    let tint = if has_fresnel(m) {
                        fresnel_term(m, cos_i)
                    } else {
                        base
                    };
                    refl_weight = e.weight * m.reflectance as R * tint;
                } else {
                    let ior = m.ior as R;
                    let (n1, n2) = if s.front { (1.0, ior) } else { (ior, 1.0) };
                    let fr = fresnel_dielectric(cos_i, n1, n2);
                    refl_weight = e.weight * fr;
                    if m.kind == gt::MAT_GLASS && fr < 1.0 {
                        let eta = n1 / n2;
                        let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
                        refr_dir =
                            (eta * e.dir + (eta * cos_i - k.max(0.0).sqrt()) * s.ns).normalize();
                        refr_weight = e.weight * (1.0 - fr) * base * (eta * eta);
                    }
                }
                let refl = worth_tracing(refl_weight, pc.min_throughput as R);
                let refr = worth_tracing(refr_weight, pc.min_throughput as R);
                let refr_entry = PathEntry {
                    origin: offset_ray(s.p, -s.ng, s.err),
                    dir: refr_dir,
                    weight: refr_weight,
                    depth: e.depth + 1,
                    cone,
                };
                if refl {
                    let mut r = reflect(e.dir, s.ns);
                    if r.dot(s.ng) <= 0.0 {
                        r = reflect(e.dir, s.ng);
                    }
                    if refr {
                        if stack.len() < stack_size {
                            stack.push(refr_entry);
                        } else {
                            counts.w += 1;
                        }
                    }
                    next = Some(PathEntry {
                        origin: offset_ray(s.p, s.ng, s.err),
                        dir: r,
                        weight: refl_weight,
                        depth: e.depth + 1,
                        cone,
                    });
                } else if refr {
                    next = Some(refr_entry);
                }
            }
        }
        match next.or_else(|| stack.pop()) {
            Some(n) => e = n,
            None => break,
        }
        counts.z += 1;
    }
    radiance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_falloff_follows_the_khr_formulas() {
        let point = gt::Light {
            position: [0.0, 2.0, 0.0],
            kind: gt::LIGHT_POINT,
            intensity: [8.0; 3],
            ..Default::default()
        };
        // Inverse square: I/d² = 8/4.
        let (l, d, e) = positional_irradiance(&point, V3::ZERO).unwrap();
        assert_eq!((l, d, e.x), (V3::Y, 2.0, 2.0));
        assert!(
            positional_irradiance(&point, V3::new(0.0, 2.0, 0.0)).is_none(),
            "light on the point"
        );
        // Range window: at d = range/2 the factor is 1 − 1/16; at d ≥ range nothing.
        let ranged = gt::Light {
            range: 4.0,
            ..point
        };
        let (_, _, e) = positional_irradiance(&ranged, V3::ZERO).unwrap();
        assert!((e.x - 2.0 * (1.0 - 1.0 / 16.0)).abs() < 1e-6);
        assert!(positional_irradiance(&ranged, V3::new(0.0, -2.0, 0.0)).is_none());
        // Spot pointing down with cones 20° / 40°.
        let (inner, outer) = ((20.0 as R).to_radians(), (40.0 as R).to_radians());
        let scale = 1.0 / (inner.cos() - outer.cos());
        let spot = gt::Light {
            kind: gt::LIGHT_SPOT,
            direction: [0.0, -1.0, 0.0],
            angle_scale: scale as f32,
            angle_offset: (-outer.cos() * scale) as f32,
            ..point
        };
        let at = |deg: R| {
            positional_irradiance(&spot, V3::new(2.0 * deg.to_radians().tan(), 0.0, 0.0))
                .map(|x| x.2.x)
        };
        // On the axis and inside the inner cone: full inverse-square irradiance.
        assert!((at(0.0).unwrap() - 2.0).abs() < 1e-6);
        assert!(
            (at(15.0).unwrap() - 8.0 / (4.0 / (15.0 as R).to_radians().cos().powi(2))).abs() < 1e-5
        );
        // Between the cones: the squared linear ramp in cos, strictly between 0 and full.
        let mid = at(30.0).unwrap();
        let full = 8.0 * (30.0 as R).to_radians().cos().powi(2) / 4.0;
        let ramp = (((30.0 as R).to_radians().cos() - outer.cos()) * scale).powi(2);
        assert!((mid - full * ramp).abs() < 1e-5 && mid > 0.0 && mid < full);
        // Outside the outer cone: no light.
        assert!(at(45.0).is_none());
    }

    #[test]
    fn fresnel_normal_incidence_and_total_internal_reflection() {
        let f0 = (((1.0 as R) - 1.5) / (1.0 + 1.5)).powi(2);
        assert!((fresnel_dielectric(1.0, 1.0, 1.5) - f0).abs() < 1e-6);
        assert!((fresnel_dielectric(1.0, 1.5, 1.0) - f0).abs() < 1e-6);
        // Critical angle from glass: asin(1/1.5) ≈ 41.8°; beyond it F = 1.
        let crit = ((1.0 as R) / 1.5).asin();
        assert_eq!(fresnel_dielectric((crit + 0.01).cos(), 1.5, 1.0), 1.0);
        assert!(fresnel_dielectric((crit - 0.05).cos(), 1.5, 1.0) < 1.0);
        // Grazing incidence reflects everything.
        assert!(fresnel_dielectric(1e-4, 1.0, 1.5) > 0.99);
        // Index-matched interface reflects nothing.
        assert!(fresnel_dielectric(0.7, 1.3, 1.3).abs() < 1e-7);
    }
}
