//! The reflectance models of the shading ladder and their Fresnel terms as plain
//! functions, with numerical checks (non-negativity, reciprocity, energy conservation,
//! normalised microfacet distributions, Fresnel identities).
//!
//! Conventions (docs/theory.md, "BRDFs"): `n` the unit normal, `l` towards the light, `v`
//! towards the viewer, `h = (l + v)/‖l + v‖`; every function returns `f_r` (per
//! steradian, the cosine of the rendering equation not included). These are the f64
//! references: the renderers' own twins (`shaders/lib/brdf.glsl` on the GPU,
//! `render/cpu/brdf.rs` on the CPU, in f32) are checked against them, and the spectral
//! data of the conductors (`conductors`) is read from here by both.
use std::f64::consts::PI;

use glam::DVec3;
use num_complex::Complex64;

/// Lambert: `f_r = albedo/π` (energy-conserving for albedo ≤ 1).
pub fn lambert(albedo: f64) -> f64 {
    albedo / PI
}

/// Phong in its original (unnormalised) form: `f_r = k_s ⟨v, r_l⟩ⁿ / ⟨n, l⟩` with `r_l` the mirror of
/// `l`. Not symmetric in `l` and `v` (the division by ⟨n,l⟩ only), which is one reason
/// Blinn-Phong replaced it. Zero below the horizon and where ⟨v, r_l⟩ < 0.
pub fn phong(ks: f64, exponent: f64, n: DVec3, l: DVec3, v: DVec3) -> f64 {
    let nl = n.dot(l);
    if nl <= 0.0 || n.dot(v) <= 0.0 {
        return 0.0;
    }
    let r = 2.0 * nl * n - l;
    ks * r.dot(v).max(0.0).powf(exponent) / nl
}

/// Blinn-Phong: `f_r = k_s ⟨n, h⟩ᵐ` (symmetric).
pub fn blinn_phong(ks: f64, m: f64, n: DVec3, l: DVec3, v: DVec3) -> f64 {
    if n.dot(l) <= 0.0 || n.dot(v) <= 0.0 {
        return 0.0;
    }
    ks * n.dot((l + v).normalize()).max(0.0).powf(m)
}

/// Beckmann distribution with RMS slope `m`:
/// `D(h) = exp((⟨n,h⟩² − 1)/(m²⟨n,h⟩²)) / (π m² ⟨n,h⟩⁴)`.
pub fn beckmann_d(n_dot_h: f64, m: f64) -> f64 {
    if n_dot_h <= 0.0 {
        return 0.0;
    }
    let c2 = n_dot_h * n_dot_h;
    ((c2 - 1.0) / (m * m * c2)).exp() / (PI * m * m * c2 * c2)
}

/// The V-cavity attenuation of Cook and Torrance:
/// `G = min(1, 2⟨n,h⟩⟨n,v⟩/⟨v,h⟩, 2⟨n,h⟩⟨n,l⟩/⟨v,h⟩)`.
pub fn v_cavity_g(n: DVec3, l: DVec3, v: DVec3) -> f64 {
    let h = (l + v).normalize();
    let (nh, nv, nl, vh) = (n.dot(h), n.dot(v), n.dot(l), v.dot(h));
    1f64.min(2.0 * nh * nv / vh).min(2.0 * nh * nl / vh)
}

/// Cook–Torrance with Beckmann D and V-cavity G, normalised as
/// `f_r = F(⟨h,l⟩)·G·D / (4⟨n,l⟩⟨n,v⟩)` (the microfacet form; the slides' `π` in the
/// denominator belongs to a D normalised differently — this D integrates to 1 against
/// ⟨n,h⟩, see the tests). `fresnel` maps cos θ to F.
pub fn cook_torrance(m: f64, n: DVec3, l: DVec3, v: DVec3, fresnel: impl Fn(f64) -> f64) -> f64 {
    let (nl, nv) = (n.dot(l), n.dot(v));
    if nl <= 0.0 || nv <= 0.0 {
        return 0.0;
    }
    let h = (l + v).normalize();
    fresnel(h.dot(l)) * v_cavity_g(n, l, v) * beckmann_d(n.dot(h), m) / (4.0 * nl * nv)
}

/// GGX / Trowbridge–Reitz distribution, `α = roughness²` in glTF's convention:
/// `D(h) = α² / (π (⟨n,h⟩²(α² − 1) + 1)²)`.
pub fn ggx_d(n_dot_h: f64, alpha: f64) -> f64 {
    if n_dot_h <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    a2 / (PI * d * d)
}

/// Height-correlated Smith visibility `V = G₂ / (4⟨n,l⟩⟨n,v⟩)` for GGX (Heitz 2014;
/// the form glTF's Appendix B uses).
pub fn ggx_visibility(n_dot_l: f64, n_dot_v: f64, alpha: f64) -> f64 {
    let a2 = alpha * alpha;
    let gv = n_dot_l * (n_dot_v * n_dot_v * (1.0 - a2) + a2).sqrt();
    let gl = n_dot_v * (n_dot_l * n_dot_l * (1.0 - a2) + a2).sqrt();
    if gv + gl > 0.0 {
        0.5 / (gv + gl)
    } else {
        0.0
    }
}

/// GGX microfacet specular: `f_r = F(⟨v,h⟩)·D·V`.
pub fn ggx(alpha: f64, n: DVec3, l: DVec3, v: DVec3, fresnel: impl Fn(f64) -> f64) -> f64 {
    let (nl, nv) = (n.dot(l), n.dot(v));
    if nl <= 0.0 || nv <= 0.0 {
        return 0.0;
    }
    let h = (l + v).normalize();
    fresnel(v.dot(h)) * ggx_d(n.dot(h), alpha) * ggx_visibility(nl, nv, alpha)
}

/// Schlick: `F ≈ F₀ + (1 − F₀)(1 − cos θ)⁵`.
pub fn schlick(f0: f64, cos: f64) -> f64 {
    f0 + (1.0 - f0) * (1.0 - cos.clamp(0.0, 1.0)).powi(5)
}

/// `F₀ = ((n₁ − n₂)/(n₁ + n₂))²`.
pub fn f0_dielectric(n1: f64, n2: f64) -> f64 {
    ((n1 - n2) / (n1 + n2)).powi(2)
}

/// Exact unpolarised dielectric Fresnel `(r_s² + r_p²)/2` (1 past the critical angle).
pub fn fresnel_dielectric(cos_i: f64, n1: f64, n2: f64) -> f64 {
    let sin2_t = (n1 / n2).powi(2) * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
    let rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// Exact unpolarised Fresnel reflectance of a conductor with complex IOR `n + ik`, seen
/// from air: the dielectric formulas with a complex η (cos θ_t = √(1 − sin²θ_i/η²)).
pub fn fresnel_conductor(cos_i: f64, n: f64, k: f64) -> f64 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let eta = Complex64::new(n, k);
    let sin2_t = Complex64::new(1.0 - cos_i * cos_i, 0.0) / (eta * eta);
    let cos_t = (Complex64::new(1.0, 0.0) - sin2_t).sqrt();
    let ci = Complex64::new(cos_i, 0.0);
    let r_parl = (eta * ci - cos_t) / (eta * ci + cos_t);
    let r_perp = (ci - eta * cos_t) / (ci + eta * cos_t);
    0.5 * (r_parl.norm_sqr() + r_perp.norm_sqr())
}

/// Complex refractive indices `(n, k)` per RGB channel (at ≈ 650, 550, 450 nm), read
/// off refractiveindex.info and rounded: gold, silver and copper from Johnson &
/// Christy, "Optical constants of the noble metals", Phys. Rev. B 6, 4370 (1972);
/// aluminium from Rakić, Appl. Opt. 34, 4755 (1995).
pub mod conductors {
    pub const GOLD: ([f64; 3], [f64; 3]) = ([0.166, 0.43, 1.38], [3.15, 2.46, 1.91]);
    pub const SILVER: ([f64; 3], [f64; 3]) = ([0.05, 0.06, 0.05], [4.48, 3.59, 2.66]);
    pub const COPPER: ([f64; 3], [f64; 3]) = ([0.21, 0.95, 1.24], [3.67, 2.58, 2.40]);
    pub const ALUMINIUM: ([f64; 3], [f64; 3]) = ([1.49, 0.96, 0.62], [7.82, 6.69, 5.46]);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Directions on the upper hemisphere around +z on a (θ, φ) midpoint grid, with
    /// their solid-angle weights sinθ dθ dφ.
    fn hemisphere(nt: usize, np: usize) -> Vec<(DVec3, f64)> {
        let (dt, dp) = (0.5 * PI / nt as f64, 2.0 * PI / np as f64);
        let mut out = Vec::with_capacity(nt * np);
        for i in 0..nt {
            let t = (i as f64 + 0.5) * dt;
            for j in 0..np {
                let p = (j as f64 + 0.5) * dp;
                out.push((
                    DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()),
                    t.sin() * dt * dp,
                ));
            }
        }
        out
    }

    fn dir(theta: f64, phi: f64) -> DVec3 {
        DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        )
    }

    const N: DVec3 = DVec3::Z;

    /// Directional albedo ∫ f_r cos θ dω for the viewer at `v`.
    fn albedo(f: &dyn Fn(DVec3, DVec3) -> f64, v: DVec3) -> f64 {
        hemisphere(180, 360)
            .into_iter()
            .map(|(l, w)| f(l, v) * l.z * w)
            .sum()
    }

    /// A BRDF of (l, v) for the tests, with its name.
    type Model = (String, Box<dyn Fn(DVec3, DVec3) -> f64>);

    fn models() -> Vec<Model> {
        let mut out: Vec<Model> = vec![("lambert".into(), Box::new(|_, _| lambert(0.9)))];
        // Blinn-Phong with the (m + 8)/(8π) normalisation bound is energy-conserving;
        // the unnormalised form's raw k_s is the peak value, so k_s here is chosen ≤ that bound.
        for m in [1.0, 10.0, 100.0] {
            let ks = (m + 8.0) / (8.0 * PI) * 0.9;
            out.push((
                format!("blinn-phong m={m}"),
                Box::new(move |l, v| blinn_phong(ks, m, N, l, v)),
            ));
        }
        for m in [0.1, 0.3, 0.6] {
            out.push((
                format!("cook-torrance m={m}"),
                Box::new(move |l, v| {
                    cook_torrance(m, N, l, v, |c| fresnel_dielectric(c, 1.0, 1.5))
                }),
            ));
        }
        for a in [0.05, 0.3, 0.8] {
            out.push((
                format!("ggx α={a}"),
                Box::new(move |l, v| ggx(a, N, l, v, |_| 1.0)),
            ));
        }
        out
    }

    #[test]
    fn every_model_is_non_negative_and_conserves_energy() {
        for (name, f) in models() {
            for theta_v in [0.0, 0.3, 0.8, 1.2, 1.5] {
                let v = dir(theta_v, 0.4);
                for (l, _) in hemisphere(20, 40) {
                    let x = f(l, v);
                    assert!(x >= 0.0 && x.is_finite(), "{name}: f_r({l}, {v}) = {x}");
                }
                let a = albedo(&*f, v);
                // Quadrature error of the 180×360 grid is below 1e-3 for these lobes.
                assert!(a <= 1.0 + 2e-3, "{name}: albedo {a} at θ_v = {theta_v}");
            }
        }
        // The check can fail: an un-normalised sharp Blinn-Phong lobe with k_s = 10 breaks it.
        let bad = albedo(&|l, v| blinn_phong(10.0, 1.0, N, l, v), N);
        assert!(bad > 1.0, "{bad}");
    }

    #[test]
    fn symmetric_models_are_reciprocal_and_phong_is_not() {
        let pairs: Vec<(DVec3, DVec3)> = [
            (0.2, 0.5, 0.9, 2.0),
            (1.1, 0.0, 0.3, 3.0),
            (0.7, 1.0, 1.3, 4.5),
        ]
        .iter()
        .map(|&(t1, p1, t2, p2)| (dir(t1, p1), dir(t2, p2)))
        .collect();
        for (name, f) in models() {
            for &(a, b) in &pairs {
                let (x, y) = (f(a, b), f(b, a));
                assert!(
                    (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                    "{name}: f({a},{b}) = {x} ≠ f({b},{a}) = {y}"
                );
            }
        }
        let (a, b) = pairs[0];
        let (x, y) = (phong(0.5, 20.0, N, a, b), phong(0.5, 20.0, N, b, a));
        assert!(
            (x - y).abs() > 1e-6,
            "the unnormalised Phong is not symmetric: {x} vs {y}"
        );
    }

    #[test]
    fn microfacet_distributions_are_normalised() {
        // ∫ D(h) ⟨n,h⟩ dω_h = 1 over the hemisphere. D is isotropic, so one φ sample
        // (carrying the whole 2π) per θ suffices.
        for m in [0.05, 0.2, 0.5, 1.0] {
            let s: f64 = hemisphere(4000, 1)
                .into_iter()
                .map(|(h, w)| beckmann_d(h.z, m) * h.z * w)
                .sum();
            assert!((s - 1.0).abs() < 2e-3, "Beckmann m={m}: {s}");
        }
        for a in [0.05, 0.2, 0.5, 1.0] {
            let s: f64 = hemisphere(4000, 1)
                .into_iter()
                .map(|(h, w)| ggx_d(h.z, a) * h.z * w)
                .sum();
            assert!((s - 1.0).abs() < 2e-3, "GGX α={a}: {s}");
        }
    }

    #[test]
    fn fresnel_identities() {
        for (n1, n2) in [(1.0, 1.5), (1.0, 2.42), (1.33, 1.0), (1.5, 1.0)] {
            assert!((fresnel_dielectric(1.0, n1, n2) - f0_dielectric(n1, n2)).abs() < 1e-12);
        }
        // Total internal reflection past the critical angle, and not before it.
        let crit = (1.0f64 / 1.5).asin();
        assert_eq!(fresnel_dielectric((crit + 1e-3).cos(), 1.5, 1.0), 1.0);
        assert!(fresnel_dielectric((crit - 1e-2).cos(), 1.5, 1.0) < 1.0);
        // Schlick stays within its known error of the exact form for glass from air
        // (worst near grazing: a few hundredths).
        let f0 = f0_dielectric(1.0, 1.5);
        let worst = (0..=1000)
            .map(|i| i as f64 / 1000.0)
            .map(|c| (schlick(f0, c) - fresnel_dielectric(c, 1.0, 1.5)).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.05 && worst > 1e-4,
            "Schlick's largest error {worst}"
        );
        // Conductors: at normal incidence ((n−1)² + k²)/((n+1)² + k²); at grazing 1; a
        // conductor with k = 0 is a dielectric.
        for (ns, ks) in [
            conductors::GOLD,
            conductors::SILVER,
            conductors::COPPER,
            conductors::ALUMINIUM,
        ] {
            for c in 0..3 {
                let (n, k) = (ns[c], ks[c]);
                let normal = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
                assert!((fresnel_conductor(1.0, n, k) - normal).abs() < 1e-12);
                assert!(fresnel_conductor(1e-6, n, k) > 0.999);
                assert!((0.0..=1.0).contains(&fresnel_conductor(0.5, n, k)));
            }
        }
        for c in [0.1, 0.5, 0.9] {
            assert!(
                (fresnel_conductor(c, 1.5, 0.0) - fresnel_dielectric(c, 1.0, 1.5)).abs() < 1e-12
            );
        }
        // The presets reproduce the familiar normal-incidence colours (gold is red-yellow,
        // aluminium grey).
        let f0 =
            |(n, k): ([f64; 3], [f64; 3])| [0, 1, 2].map(|c| fresnel_conductor(1.0, n[c], k[c]));
        let gold = f0(conductors::GOLD);
        assert!(gold[0] > gold[1] && gold[1] > gold[2] && gold[0] > 0.9);
        let al = f0(conductors::ALUMINIUM);
        assert!(al.iter().all(|&x| (x - 0.92).abs() < 0.02));
    }
}
