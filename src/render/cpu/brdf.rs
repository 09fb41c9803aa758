//! The direct-light models and Fresnel terms of `shaders/lib/brdf.glsl`, line for line
//! in R (comments there give the formulas; `crate::brdf` has them in f64 with their
//! analytic checks).

use super::float::{v3, PI, R, V3};

use crate::gpu_types::{self as gt, Material};

pub fn fresnel_dielectric(cos_i: R, n1: R, n2: R) -> R {
    // Clamped: a cosine rounded below 0 would put F near a pole (see brdf.glsl).
    let cos_i = cos_i.clamp(0.0, 1.0);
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

pub fn fresnel_schlick(f0: V3, f90: R, c: R) -> V3 {
    let m = 1.0 - c.clamp(0.0, 1.0);
    let m2 = m * m;
    f0 + (V3::splat(f90) - f0) * (m2 * m2 * m)
}

pub fn fresnel_conductor(c: R, n: R, k: R) -> R {
    let c = c.clamp(0.0, 1.0);
    let c2 = c * c;
    let s2 = 1.0 - c2;
    let (n2, k2) = (n * n, k * k);
    let t0 = n2 - k2 - s2;
    let a2b2 = (t0 * t0 + 4.0 * n2 * k2).max(0.0).sqrt();
    let t1 = a2b2 + c2;
    let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
    let t2 = 2.0 * c * a;
    let rs = (t1 - t2) / (t1 + t2);
    let t3 = c2 * a2b2 + s2 * s2;
    let t4 = t2 * s2;
    let rp = rs * (t3 - t4) / (t3 + t4);
    0.5 * (rp + rs)
}

pub fn has_fresnel(m: &Material) -> bool {
    m.fresnel != gt::FRESNEL_NONE
}

pub fn fresnel_term(m: &Material, c: R) -> V3 {
    let ks = v3(m.specular);
    match m.fresnel {
        gt::FRESNEL_SCHLICK => fresnel_schlick(ks, m.f90 as R, c),
        gt::FRESNEL_DIELECTRIC => ks * fresnel_dielectric(c, 1.0, m.ior as R),
        gt::FRESNEL_CONDUCTOR => {
            let (n, k) = (m.conductor_n, m.conductor_k);
            ks * V3::new(
                fresnel_conductor(c, n[0] as R, k[0] as R),
                fresnel_conductor(c, n[1] as R, k[1] as R),
                fresnel_conductor(c, n[2] as R, k[2] as R),
            )
        }
        _ => ks,
    }
}

pub fn power(x: R, e: R) -> R {
    if e == 0.0 {
        1.0
    } else {
        x.max(0.0).powf(e)
    }
}

pub fn beckmann_d(nh: R, s2: R, m: R) -> R {
    if nh <= 0.0 {
        return 0.0;
    }
    let c2 = nh * nh;
    let m2 = m * m;
    (-s2 / (m2 * c2)).exp() / (PI * m2 * c2 * c2)
}

pub fn ggx_d(nh: R, s2: R, alpha: R) -> R {
    if nh <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let d = a2 * nh * nh + s2;
    a2 / (PI * d * d)
}

pub fn ggx_visibility(nl: R, nv: R, alpha: R) -> R {
    let a2 = alpha * alpha;
    let gv = nl * (nv * nv * (1.0 - a2) + a2).sqrt();
    let gl = nv * (nl * nl * (1.0 - a2) + a2).sqrt();
    if gv + gl > 0.0 {
        0.5 / (gv + gl)
    } else {
        0.0
    }
}

fn lobe_cos(m: &Material, n: V3, l: V3, v: V3, h: V3, nl: R, nv: R) -> R {
    let nh = n.dot(h);
    match m.model {
        gt::MODEL_GGX => {
            let c = n.cross(h);
            ggx_d(nh, c.dot(c), m.roughness as R) * ggx_visibility(nl, nv, m.roughness as R) * nl
        }
        gt::MODEL_COOK_TORRANCE => {
            let c = n.cross(h);
            let vh = v.dot(h);
            let g = (2.0 * nh * nv.min(nl) / vh).min(1.0);
            beckmann_d(nh, c.dot(c), m.roughness as R) * g / (4.0 * nv)
        }
        gt::MODEL_PHONG => power((2.0 * nl * n - l).dot(v), m.shininess as R),
        _ => power(nh, m.shininess as R) * nl,
    }
}

pub fn has_lobe(m: &Material) -> bool {
    has_fresnel(m) || v3(m.specular) != V3::ZERO
}

/// `f_r·⟨n,l⟩` (`brdf_cos` in brdf.glsl).
pub fn brdf_cos(m: &Material, kd: V3, n: V3, l: V3, v: V3, lobe_weight: R) -> V3 {
    let nl = n.dot(l);
    let nv = n.dot(v);
    let mut f = kd * nl;
    let fres = has_fresnel(m);
    let lobe = lobe_weight > 0.0 && has_lobe(m);
    if nv <= 0.0 || !(fres || lobe) {
        return f;
    }
    let h = (l + v).normalize();
    let ff = fresnel_term(m, v.dot(h));
    if fres {
        f *= V3::ONE - ff;
    }
    if lobe {
        f += lobe_weight * ff * lobe_cos(m, n, l, v, h, nl, nv);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn closed_form_conductor_fresnel_matches_the_complex_form() {
        for (n, k) in [
            crate::brdf::conductors::GOLD,
            crate::brdf::conductors::SILVER,
            crate::brdf::conductors::COPPER,
            crate::brdf::conductors::ALUMINIUM,
        ] {
            for c in 0..3 {
                for i in 0..=20 {
                    let cos = i as f64 / 20.0;
                    let exact = crate::brdf::fresnel_conductor(cos, n[c], k[c]);
                    let got = fresnel_conductor(cos as R, n[c] as R, k[c] as R) as f64;
                    assert!(
                        (got - exact).abs() < 2e-5,
                        "n {} k {} cos {cos}: {got} vs {exact}",
                        n[c],
                        k[c]
                    );
                }
            }
        }
    }

    #[test]
    fn f32_models_agree_with_the_f64_formulas() {
        // The shader's rewritten forms (cancelled cosines, |n×h|² denominators) must be
        // the same functions as the textbook ones in crate::brdf.
        let n = V3::Z;
        let dir = |t: R, p: R| V3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
        let d = |v: V3| DVec3::new(v.x as f64, v.y as f64, v.z as f64);
        for model in [
            gt::MODEL_BLINN_PHONG,
            gt::MODEL_PHONG,
            gt::MODEL_COOK_TORRANCE,
            gt::MODEL_GGX,
        ] {
            for rough in [0.05f32, 0.3, 0.8] {
                let m = Material {
                    specular: [1.0; 3],
                    shininess: 20.0,
                    model,
                    roughness: rough,
                    ..Default::default()
                };
                for (tl, pl, tv, pv) in [
                    (0.3 as R, 0.0 as R, 0.4 as R, 3.0 as R),
                    (1.2, 1.0, 0.2, 4.0),
                    (0.7, 2.0, 1.4, 5.5),
                    (0.1, 0.0, 0.1, 3.1),
                ] {
                    let (l, v) = (dir(tl, pl), dir(tv, pv));
                    let got = brdf_cos(&m, V3::ZERO, n, l, v, 1.0).x as f64 / l.z as f64;
                    let (ld, vd, nd) = (d(l), d(v), DVec3::Z);
                    let want = match model {
                        gt::MODEL_PHONG => crate::brdf::phong(1.0, 20.0, nd, ld, vd),
                        gt::MODEL_COOK_TORRANCE => {
                            crate::brdf::cook_torrance(rough as f64, nd, ld, vd, |_| 1.0)
                        }
                        gt::MODEL_GGX => crate::brdf::ggx(rough as f64, nd, ld, vd, |_| 1.0),
                        _ => crate::brdf::blinn_phong(1.0, 20.0, nd, ld, vd),
                    };
                    assert!(
                        (got - want).abs() <= 1e-4 * want.abs().max(1.0),
                        "model {model} roughness {rough} l {l} v {v}: {got} vs {want}"
                    );
                }
            }
        }
    }
}
