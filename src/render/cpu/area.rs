//! Area-light sampling of `shaders/lib/area_lights.glsl`, line for line (comments there
//! give the derivations).

use super::float::{v3, PI, R, V2, V3};

use super::intersect::{offset_ray, GAMMA_5, GAMMA_7};
use crate::gpu_types::{self as gt, AreaLight};

pub fn basis(n: V3) -> (V3, V3) {
    let sgn = if n.z >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (sgn + n.z);
    let b = n.x * n.y * a;
    (
        V3::new(1.0 + sgn * n.x * n.x * a, sgn * b, -sgn * n.x),
        V3::new(b, sgn + n.y * n.y * a, -n.y),
    )
}

/// The first light whose inclusive cdf exceeds `u` (binary search, as the shader).
pub fn choose(lights: &[AreaLight], u: R) -> usize {
    let (mut lo, mut hi) = (0usize, lights.len() - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if u < lights[mid].cdf as R {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    lo
}

/// Whether a point at squared distance `d2` from the centre `c` of a sphere of radius
/// `r` is outside it, by more than a point computed on its surface can be off (4γ₅ of
/// the coordinates): from on or inside a sphere, cone sampling sees nothing of it
/// (`outside_sphere` in area_lights.glsl).
pub fn outside_sphere(c: V3, r: R, d2: R) -> bool {
    let reach = r + 4.0 * GAMMA_5 * (c.abs().max_element() + r);
    d2 > reach * reach
}

/// `(q, weight, pdf)`: the point (moved off the light towards `p`), radiance/pdf, and
/// the pdf itself, in solid angle at `p` (for multiple importance sampling).
pub fn sample(a: &AreaLight, p: V3, u: V2) -> Option<(V3, V3, R)> {
    let radiance = v3(a.radiance);
    let p0 = v3(a.p0);
    let (q, nq, weight, err, pdf);
    if a.kind == gt::AREA_SPHERE {
        let to_c = p0 - p;
        let d2 = to_c.dot(to_c);
        let r2 = a.radius as R * a.radius as R;
        if !outside_sphere(p0, a.radius as R, d2) {
            return None;
        }
        let d = d2.sqrt();
        let w = to_c / d;
        let sin2_max = r2 / d2;
        let one_minus_cos_max = sin2_max / (1.0 + (1.0 - sin2_max).max(0.0).sqrt());
        let one_minus_cos = u.x * one_minus_cos_max;
        let cos_t = 1.0 - one_minus_cos;
        let sin2_t = one_minus_cos * (2.0 - one_minus_cos);
        let sin_t = sin2_t.max(0.0).sqrt();
        let phi = 2.0 * PI * u.y;
        let (b1, b2) = basis(w);
        let l = cos_t * w + sin_t * (phi.cos() * b1 + phi.sin() * b2);
        let t = d * cos_t - (r2 - d2 * sin2_t).max(0.0).sqrt();
        q = p + t * l;
        nq = (q - p0).normalize();
        err = GAMMA_7 * (p.abs() + (t * l).abs() + p0.abs() + V3::splat(a.radius as R));
        weight = radiance * (2.0 * PI * one_minus_cos_max);
        pdf = 1.0 / (2.0 * PI * one_minus_cos_max);
    } else {
        let (e1, e2) = (v3(a.e1), v3(a.e2));
        let (mut s, mut t, mut area_scale) = (u.x, u.y, 1.0);
        if a.kind & gt::AREA_SHAPE == gt::AREA_TRIANGLE {
            let su = u.x.sqrt();
            s = su * (1.0 - u.y);
            t = su * u.y;
            area_scale = 0.5;
        }
        q = p0 + s * e1 + t * e2;
        err = GAMMA_5 * (p0.abs() + (s * e1).abs() + (t * e2).abs());
        let c = e1.cross(e2);
        let len = c.length();
        let to_q = q - p;
        let d2 = to_q.dot(to_q);
        if len == 0.0 || d2 == 0.0 {
            return None;
        }
        nq = c / len;
        let facing = nq.dot(to_q);
        // A single-sided emitter emits from its front only.
        if a.kind & gt::AREA_ONE_SIDED != 0 && facing >= 0.0 {
            return None;
        }
        let cos_l = facing.abs() * (1.0 / d2.sqrt());
        if cos_l == 0.0 {
            return None;
        }
        weight = radiance * (area_scale * len * cos_l / d2);
        pdf = d2 / (area_scale * len * cos_l);
    }
    let side = if nq.dot(p - q) >= 0.0 { nq } else { -nq };
    Some((offset_ray(q, side, err), weight, pdf))
}
