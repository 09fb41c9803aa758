//! Shading and the explicit-stack path tree, the same algorithm as
//! `shaders/lib/shade.glsl` (comments there give the formulas and the reasons).
use std::f32::consts::PI;

use glam::{UVec4, Vec3};

use super::intersect::offset_ray;
use super::traverse::{trace_ray, Hit, HIT_PLANE, NO_HIT};
use crate::gpu_types::{self as gt, Material, PushConstants};
use crate::scene::flatten::FlatScene;

use super::intersect::INF;

pub fn fresnel_dielectric(cos_i: f32, n1: f32, n2: f32) -> f32 {
    let eta = n1 / n2;
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
    let rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t);
    0.5 * (rs * rs + rp * rp)
}

pub fn blinn_phong(n_dot_h: f32, m: f32) -> f32 {
    if m == 0.0 {
        1.0
    } else {
        n_dot_h.max(0.0).powf(m)
    }
}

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
            ng = (Vec3::from_array(prim.p1) - p0)
                .cross(Vec3::from_array(prim.p2) - p0)
                .normalize();
            let pn = &scene.normals[hit.index as usize];
            let interp = (1.0 - hit.u - hit.v) * Vec3::from_array(pn.n0)
                + hit.u * Vec3::from_array(pn.n1)
                + hit.v * Vec3::from_array(pn.n2);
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

fn direct_light(
    scene: &FlatScene,
    pc: &PushConstants,
    s: &SurfacePoint,
    v: Vec3,
    m: &Material,
    shadow_rays: &mut u32,
) -> Vec3 {
    let base = Vec3::from_array(m.base_color);
    let kd = match m.kind {
        gt::MAT_DIFFUSE => base / PI,
        gt::MAT_COAT => base / PI * (1.0 - fresnel_dielectric(s.ns.dot(v), 1.0, m.ior)),
        _ => Vec3::ZERO,
    };
    let spec = Vec3::from_array(m.specular);
    let has_spec = spec != Vec3::ZERO;
    if kd == Vec3::ZERO && !has_spec {
        return Vec3::ZERO;
    }
    let origin = offset_ray(s.p, s.ng);
    let mut sum = Vec3::ZERO;
    for light in scene.lights.iter().take(pc.num_lights as usize) {
        let (l, dist, irradiance);
        let intensity = Vec3::from_array(light.intensity);
        if light.kind == gt::LIGHT_POINT {
            let to_light = Vec3::from_array(light.position) - s.p;
            let d2 = to_light.dot(to_light);
            if d2 == 0.0 {
                continue;
            }
            dist = d2.sqrt();
            l = to_light / dist;
            irradiance = intensity / d2;
        } else {
            l = Vec3::from_array(light.position);
            dist = INF;
            irradiance = intensity;
        }
        let n_dot_l = s.ns.dot(l);
        if n_dot_l <= 0.0 || s.ng.dot(l) <= 0.0 {
            continue;
        }
        *shadow_rays += 1;
        if trace_ray(scene, pc, origin, l, dist, true).index != NO_HIT {
            continue;
        }
        let mut f = kd;
        if has_spec {
            f += spec * blinn_phong(s.ns.dot((l + v).normalize()), m.shininess);
        }
        sum += f * irradiance * n_dot_l;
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

/// Radiance along one camera ray. `counts` = (primary, shadow, secondary, dropped).
pub fn trace_path(
    scene: &FlatScene,
    pc: &PushConstants,
    o: Vec3,
    d: Vec3,
    counts: &mut UVec4,
) -> Vec3 {
    // The shader's stack is specialised to this many entries; the CPU bounds its Vec the
    // same way so the overflow guard behaves identically.
    let stack_size = crate::render::stack_size(pc.max_depth) as usize;
    let mut stack: Vec<PathEntry> = Vec::with_capacity(stack_size);
    stack.push(PathEntry {
        origin: o,
        dir: d,
        weight: Vec3::ONE,
        depth: 0,
    });
    let background = Vec3::from_array(pc.background);
    let mut radiance = Vec3::ZERO;
    while let Some(e) = stack.pop() {
        if e.depth == 0 {
            counts.x += 1;
        } else {
            counts.z += 1;
        }
        let hit = trace_ray(scene, pc, e.origin, e.dir, INF, false);
        if hit.index == NO_HIT {
            radiance += e.weight * background;
            continue;
        }
        let s = surface_point(scene, e.origin, e.dir, &hit);
        let m = &scene.materials[s.material as usize];
        let v = -e.dir;
        radiance += e.weight
            * (Vec3::from_array(m.emission) + direct_light(scene, pc, &s, v, m, &mut counts.y));
        if e.depth >= pc.max_depth || m.kind == gt::MAT_DIFFUSE {
            continue;
        }
        let cos_i = s.ns.dot(v);
        let base = Vec3::from_array(m.base_color);
        let refl_weight;
        let mut refr_weight = Vec3::ZERO;
        let mut refr_dir = Vec3::ZERO;
        if m.kind == gt::MAT_METAL {
            refl_weight = e.weight * m.reflectance * base;
        } else {
            let (n1, n2) = if s.front { (1.0, m.ior) } else { (m.ior, 1.0) };
            let fr = fresnel_dielectric(cos_i, n1, n2);
            refl_weight = e.weight * fr;
            if m.kind == gt::MAT_GLASS && fr < 1.0 {
                let eta = n1 / n2;
                let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
                refr_dir = (eta * e.dir + (eta * cos_i - k.max(0.0).sqrt()) * s.ns).normalize();
                refr_weight = e.weight * (1.0 - fr) * base * (eta * eta);
            }
        }
        let mut push = |entry: PathEntry, counts: &mut UVec4| {
            if stack.len() < stack_size {
                stack.push(entry);
            } else {
                counts.w += 1;
            }
        };
        if refr_weight.max_element() >= pc.min_throughput {
            push(
                PathEntry {
                    origin: offset_ray(s.p, -s.ng),
                    dir: refr_dir,
                    weight: refr_weight,
                    depth: e.depth + 1,
                },
                counts,
            );
        }
        if refl_weight.max_element() >= pc.min_throughput {
            let mut r = reflect(e.dir, s.ns);
            if r.dot(s.ng) <= 0.0 {
                r = reflect(e.dir, s.ng);
            }
            push(
                PathEntry {
                    origin: offset_ray(s.p, s.ng),
                    dir: r,
                    weight: refl_weight,
                    depth: e.depth + 1,
                },
                counts,
            );
        }
    }
    radiance
}

#[cfg(test)]
mod tests {
    use super::*;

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
