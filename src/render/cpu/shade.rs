//! Shading and the explicit-stack path tree, the same algorithm as
//! `shaders/lib/shade.glsl` (comments there give the formulas and the reasons).
use std::f32::consts::PI;

use glam::{UVec4, Vec2, Vec3};

use super::brdf::{brdf_cos, fresnel_dielectric, fresnel_term, has_fresnel, has_lobe};
use super::intersect::offset_ray;
use super::traverse::{trace_ray, Hit, HIT_PLANE, NO_HIT, NO_INSTANCE};
use crate::gpu_types::{self as gt, Material, PushConstants};
use crate::scene::flatten::FlatScene;

use super::area;
use super::intersect::INF;
use crate::rng::random;

/// GLSL `reflect`: `d − 2⟨n,d⟩n`.
fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * n.dot(d) * n
}

struct SurfacePoint {
    p: Vec3,
    ng: Vec3,
    ns: Vec3,
    front: bool,
    material: u32,
}

fn surface_point(scene: &FlatScene, o: Vec3, d: Vec3, hit: &Hit) -> SurfacePoint {
    let p = o + hit.t * d;
    let (mut ng, mut ns, material);
    if hit.kind == HIT_PLANE {
        let pl = &scene.planes[hit.index as usize];
        ng = Vec3::from_array(pl.normal);
        ns = ng;
        material = pl.material;
    } else {
        let prim = &scene.prims[hit.index as usize];
        material = prim.material;
        let p0 = Vec3::from_array(prim.p0);
        if hit.kind == gt::PRIM_SPHERE {
            ng = (p - p0).normalize();
            ns = ng;
        } else {
            let mut g = (Vec3::from_array(prim.p1) - p0).cross(Vec3::from_array(prim.p2) - p0);
            // No normals buffer: the scene has no vertex normals (flat shading only).
            let mut interp = Vec3::ZERO;
            if let Some(pn) = scene.normals.get(hit.index as usize) {
                interp = (1.0 - hit.u - hit.v) * Vec3::from_array(pn.n0)
                    + hit.u * Vec3::from_array(pn.n1)
                    + hit.v * Vec3::from_array(pn.n2);
            }
            if hit.instance != NO_INSTANCE {
                // Object → world by M⁻ᵀ: r0·n.x + r1·n.y + r2·n.z for the rows r of M⁻¹.
                let ins = &scene.instances[hit.instance as usize];
                let r = |k: usize| Vec3::from_slice(&ins.world_to_object[k][..3]);
                let to_world = |n: Vec3| r(0) * n.x + r(1) * n.y + r(2) * n.z;
                g = to_world(g);
                interp = to_world(interp);
            }
            ng = g.normalize();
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
    v: Vec3,
    origin: Vec3,
    m: &Material,
    kd: Vec3,
    l: Vec3,
    dist: f32,
    irradiance: Vec3,
    lobe: bool,
    shadow_rays: &mut u32,
) -> Vec3 {
    if s.ns.dot(l) <= 0.0 || s.ng.dot(l) <= 0.0 {
        return Vec3::ZERO;
    }
    *shadow_rays += 1;
    if trace_ray(scene, pc, origin, l, dist, true).index != NO_HIT {
        return Vec3::ZERO;
    }
    brdf_cos(m, kd, s.ns, l, v, lobe) * irradiance
}

/// The largest f32 below 1.
const ONE_MINUS_EPS: f32 = 0.999_999_94;

/// Direction, distance and irradiance of a point or spot light at `p`: `I/d²` times
/// KHR_lights_punctual's range window `clamp(1 − (d/range)⁴, 0, 1)` and, for spots, its
/// cone falloff `clamp(cos·scale + offset, 0, 1)²`. `None` when no light arrives (the
/// light sits on `p`, or `p` is outside the cone or the range): no shadow ray is spent.
pub fn positional_irradiance(light: &gt::Light, p: Vec3) -> Option<(Vec3, f32, Vec3)> {
    let to_light = Vec3::from_array(light.position) - p;
    let d2 = to_light.dot(to_light);
    if d2 == 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    let l = to_light / dist;
    let mut e = Vec3::from_array(light.intensity) / d2;
    if light.range > 0.0 {
        let mut q = dist / light.range;
        q *= q;
        e *= (1.0 - q * q).clamp(0.0, 1.0);
    }
    if light.kind == gt::LIGHT_SPOT {
        let cos = Vec3::from_array(light.direction).dot(-l);
        let a = (cos * light.angle_scale + light.angle_offset).clamp(0.0, 1.0);
        e *= a * a;
    }
    (e != Vec3::ZERO).then_some((l, dist, e))
}

/// Which random numbers a shading point draws: (pixel, sample, surfaces hit before).
#[derive(Clone, Copy)]
struct RngSite {
    pixel: u32,
    smp: u32,
    vertex: u32,
}

fn direct_light(
    scene: &FlatScene,
    pc: &PushConstants,
    s: &SurfacePoint,
    v: Vec3,
    m: &Material,
    site: RngSite,
    shadow_rays: &mut u32,
) -> Vec3 {
    let base = Vec3::from_array(m.base_color);
    let kd = match m.kind {
        gt::MAT_DIFFUSE => base / PI,
        gt::MAT_COAT => base / PI * (1.0 - fresnel_dielectric(s.ns.dot(v), 1.0, m.ior)),
        gt::MAT_METAL if has_fresnel(m) => base / PI,
        _ => Vec3::ZERO,
    };
    let lobe = has_lobe(m);
    if kd == Vec3::ZERO && !lobe {
        return Vec3::ZERO;
    }
    let origin = offset_ray(s.p, s.ng);
    let mut sum = Vec3::ZERO;
    let (points, directionals) = scene.lights.split_at(pc.num_point_lights as usize);
    for light in points {
        if let Some((l, dist, e)) = positional_irradiance(light, s.p) {
            sum += light_contribution(
                scene,
                pc,
                s,
                v,
                origin,
                m,
                kd,
                l,
                dist,
                e,
                true,
                shadow_rays,
            );
        }
    }
    for light in directionals {
        let (l, e) = (
            Vec3::from_array(light.position),
            Vec3::from_array(light.intensity),
        );
        sum += light_contribution(scene, pc, s, v, origin, m, kd, l, INF, e, true, shadow_rays);
    }
    let area_lobe = lobe && m.kind == gt::MAT_DIFFUSE;
    if !scene.area_lights.is_empty() && (kd != Vec3::ZERO || area_lobe) {
        let n = pc.light_samples;
        let nx = (n as f32).sqrt() as u32;
        let grid = nx * nx == n;
        let mut area_sum = Vec3::ZERO;
        for j in 0..n {
            let dim = 2 + 2 * (site.vertex * n + j);
            let r = Vec2::new(
                random(pc.seed, site.pixel, site.smp, dim),
                random(pc.seed, site.pixel, site.smp, dim + 1),
            );
            let mut u = if grid {
                (Vec2::new((j % nx) as f32, (j / nx) as f32) + r) / nx as f32
            } else {
                Vec2::new((j as f32 + r.x) / n as f32, r.y)
            };
            let a = &scene.area_lights[area::choose(&scene.area_lights, u.x)];
            u.x = ((u.x - (a.cdf - a.pmf)) / a.pmf).clamp(0.0, ONE_MINUS_EPS);
            let Some((q, weight)) = area::sample(a, s.p, u) else {
                continue;
            };
            let to_q = q - origin;
            let dist = to_q.length();
            if dist == 0.0 {
                continue;
            }
            area_sum += light_contribution(
                scene,
                pc,
                s,
                v,
                origin,
                m,
                kd,
                to_q / dist,
                dist,
                weight / a.pmf,
                area_lobe,
                shadow_rays,
            );
        }
        sum += area_sum / n as f32;
    }
    sum
}

#[derive(Clone, Copy, Default)]
struct PathEntry {
    origin: Vec3,
    dir: Vec3,
    weight: Vec3,
    depth: u32,
}

/// A child is traced when its throughput is non-zero and at least `min_throughput`.
fn worth_tracing(w: Vec3, min_throughput: f32) -> bool {
    let m = w.max_element();
    m > 0.0 && m >= min_throughput
}

/// Radiance along one camera ray, `trace_path` of shade.glsl: follow the current ray,
/// continue with the reflection, push a glass refraction, pop when a ray ends.
/// `counts` = (primary, shadow, secondary, dropped).
pub fn trace_path(
    scene: &FlatScene,
    pc: &PushConstants,
    o: Vec3,
    d: Vec3,
    pixel: u32,
    smp: u32,
    counts: &mut UVec4,
) -> Vec3 {
    // The shader's stack is specialised to this many entries; the CPU bounds its Vec the
    // same way so the overflow rule behaves identically.
    let stack_size = crate::render::specialize::stack_size(pc.max_depth) as usize;
    let mut stack: Vec<PathEntry> = Vec::new();
    let mut e = PathEntry {
        origin: o,
        dir: d,
        weight: Vec3::ONE,
        depth: 0,
    };
    let background = Vec3::from_array(pc.background);
    let mut radiance = Vec3::ZERO;
    let mut vertex = 0;
    counts.x += 1;
    loop {
        let hit = trace_ray(scene, pc, e.origin, e.dir, INF, false);
        let mut next = None;
        if hit.index == NO_HIT {
            radiance += e.weight * background;
        } else {
            let s = surface_point(scene, e.origin, e.dir, &hit);
            let m = &scene.materials[s.material as usize];
            let v = -e.dir;
            if !s.front && m.kind == gt::MAT_GLASS {
                e.weight *= (-Vec3::from_array(m.attenuation) * hit.t).exp();
            }
            let site = RngSite { pixel, smp, vertex };
            radiance += e.weight
                * (Vec3::from_array(m.emission)
                    + direct_light(scene, pc, &s, v, m, site, &mut counts.y));
            vertex += 1;
            let mirror = m.kind == gt::MAT_METAL;
            let fresnel = m.kind == gt::MAT_COAT || m.kind == gt::MAT_GLASS;
            if e.depth < pc.max_depth && (mirror || fresnel) {
                let cos_i = s.ns.dot(v);
                let base = Vec3::from_array(m.base_color);
                let refl_weight;
                let mut refr_weight = Vec3::ZERO;
                let mut refr_dir = Vec3::ZERO;
                if mirror {
                    let tint = if has_fresnel(m) {
                        fresnel_term(m, cos_i)
                    } else {
                        base
                    };
                    refl_weight = e.weight * m.reflectance * tint;
                } else {
                    let (n1, n2) = if s.front { (1.0, m.ior) } else { (m.ior, 1.0) };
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
                let refl = worth_tracing(refl_weight, pc.min_throughput);
                let refr = worth_tracing(refr_weight, pc.min_throughput);
                let refr_entry = PathEntry {
                    origin: offset_ray(s.p, -s.ng),
                    dir: refr_dir,
                    weight: refr_weight,
                    depth: e.depth + 1,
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
                        origin: offset_ray(s.p, s.ng),
                        dir: r,
                        weight: refl_weight,
                        depth: e.depth + 1,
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
        let (l, d, e) = positional_irradiance(&point, Vec3::ZERO).unwrap();
        assert_eq!((l, d, e.x), (Vec3::Y, 2.0, 2.0));
        assert!(
            positional_irradiance(&point, Vec3::new(0.0, 2.0, 0.0)).is_none(),
            "light on the point"
        );
        // Range window: at d = range/2 the factor is 1 − 1/16; at d ≥ range nothing.
        let ranged = gt::Light {
            range: 4.0,
            ..point
        };
        let (_, _, e) = positional_irradiance(&ranged, Vec3::ZERO).unwrap();
        assert!((e.x - 2.0 * (1.0 - 1.0 / 16.0)).abs() < 1e-6);
        assert!(positional_irradiance(&ranged, Vec3::new(0.0, -2.0, 0.0)).is_none());
        // Spot pointing down with cones 20° / 40°.
        let (inner, outer) = (20f32.to_radians(), 40f32.to_radians());
        let scale = 1.0 / (inner.cos() - outer.cos());
        let spot = gt::Light {
            kind: gt::LIGHT_SPOT,
            direction: [0.0, -1.0, 0.0],
            angle_scale: scale,
            angle_offset: -outer.cos() * scale,
            ..point
        };
        let at = |deg: f32| {
            positional_irradiance(&spot, Vec3::new(2.0 * deg.to_radians().tan(), 0.0, 0.0))
                .map(|x| x.2.x)
        };
        // On the axis and inside the inner cone: full inverse-square irradiance.
        assert!((at(0.0).unwrap() - 2.0).abs() < 1e-6);
        assert!((at(15.0).unwrap() - 8.0 / (4.0 / 15f32.to_radians().cos().powi(2))).abs() < 1e-5);
        // Between the cones: the squared linear ramp in cos, strictly between 0 and full.
        let mid = at(30.0).unwrap();
        let full = 8.0 * 30f32.to_radians().cos().powi(2) / 4.0;
        let ramp = ((30f32.to_radians().cos() - outer.cos()) * scale).powi(2);
        assert!((mid - full * ramp).abs() < 1e-5 && mid > 0.0 && mid < full);
        // Outside the outer cone: no light.
        assert!(at(45.0).is_none());
    }

    #[test]
    fn fresnel_normal_incidence_and_total_internal_reflection() {
        let f0 = ((1.0f32 - 1.5) / (1.0 + 1.5)).powi(2);
        assert!((fresnel_dielectric(1.0, 1.0, 1.5) - f0).abs() < 1e-6);
        assert!((fresnel_dielectric(1.0, 1.5, 1.0) - f0).abs() < 1e-6);
        // Critical angle from glass: asin(1/1.5) ≈ 41.8°; beyond it F = 1.
        let crit = (1.0f32 / 1.5).asin();
        assert_eq!(fresnel_dielectric((crit + 0.01).cos(), 1.5, 1.0), 1.0);
        assert!(fresnel_dielectric((crit - 0.05).cos(), 1.5, 1.0) < 1.0);
        // Grazing incidence reflects everything.
        assert!(fresnel_dielectric(1e-4, 1.0, 1.5) > 0.99);
        // Index-matched interface reflects nothing.
        assert!(fresnel_dielectric(0.7, 1.3, 1.3).abs() < 1e-7);
    }
}
