//! The path tracer's importance samplers (src/render/cpu/sample.rs, the CPU twin of
//! shaders/lib/sampling.glsl) against their own densities and against the BRDFs.
//!
//! - **χ² test** (as pbrt-v4's and Mitsuba's sampler tests): 200 000 directions from each
//!   sampler, for several parameters and view angles, binned over the sphere in 20 × 40
//!   cells of equal solid angle (uniform in cos θ and φ). The expected count of a cell is
//!   N times the density integrated over it (40 × 40 midpoint rule). Cells expecting
//!   fewer than 5 are pooled. The statistic must not reject at significance 1 %,
//!   Šidák-corrected for the number of cases. The density must also integrate, over the
//!   sphere, to the share of draws that return a direction (to 1 %; a half-vector
//!   sampler returns none for a microfacet facing away from v): a pdf off by a constant
//!   factor fails there.
//! - **Weights and the white furnace**: for every model of the ladder, the mean of
//!   `sample_bsdf`'s weights (`f·cos/pdf`) estimates the directional albedo
//!   `∫ f·cos dω`; it must equal the albedo computed by quadrature from the f64 BRDFs of
//!   src/brdf.rs (within 4 standard errors plus 0.5 % for the quadrature), and, for
//!   the energy-conserving models, stay at most 1: no gain.
use ashray::gpu_types::{self as gt, Material};
use ashray::render::cpu::path::{lobes, sample_bsdf};
use ashray::render::cpu::sample;
use ashray::render::cpu::shade::SurfacePoint;
use glam::{DVec3, Vec2, Vec3};
use statrs::distribution::{ChiSquared, ContinuousCDF};

const N: u32 = 200_000;
const THETA_BINS: usize = 20;
const PHI_BINS: usize = 40;

fn uniform(case: u32, i: u32, dim: u32) -> f32 {
    ashray::rng::random(0x5a3e + case, i, 0, dim)
}

/// The cell of a unit direction: cos θ from −1 to 1, φ from 0 to 2π.
fn cell(d: Vec3) -> usize {
    let t = (((d.z + 1.0) * 0.5) * THETA_BINS as f32).clamp(0.0, THETA_BINS as f32 - 1.0) as usize;
    let mut phi = d.y.atan2(d.x);
    if phi < 0.0 {
        phi += 2.0 * std::f32::consts::PI;
    }
    let p = (phi / (2.0 * std::f32::consts::PI) * PHI_BINS as f32).clamp(0.0, PHI_BINS as f32 - 1.0)
        as usize;
    t * PHI_BINS + p
}

/// The density integrated over each cell (40 × 40 midpoints per cell: at 16 × 16 the rule itself is off by more than the noise of a sharp lobe seen at 75°).
fn expected(pdf: &dyn Fn(Vec3) -> f32) -> Vec<f64> {
    const SUB: usize = 40;
    let cell_sa = 4.0 * std::f64::consts::PI / (THETA_BINS * PHI_BINS) as f64;
    let mut out = vec![0.0; THETA_BINS * PHI_BINS];
    for t in 0..THETA_BINS {
        for p in 0..PHI_BINS {
            let mut sum = 0.0;
            for i in 0..SUB {
                for j in 0..SUB {
                    let z =
                        -1.0 + 2.0 * (t as f64 + (i as f64 + 0.5) / SUB as f64) / THETA_BINS as f64;
                    let phi =
                        2.0 * std::f64::consts::PI * (p as f64 + (j as f64 + 0.5) / SUB as f64)
                            / PHI_BINS as f64;
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    let d = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                    sum += pdf(d) as f64;
                }
            }
            out[t * PHI_BINS + p] = sum / (SUB * SUB) as f64 * cell_sa;
        }
    }
    out
}

/// (χ² statistic, degrees of freedom) of observed counts against expected ones, with
/// cells expecting fewer than 5 pooled into one.
fn chi2(observed: &[u32], expected: &[f64]) -> (f64, usize) {
    let (mut stat, mut cells) = (0.0, 0);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (&o, &e) in observed.iter().zip(expected) {
        if e < 5.0 {
            pool_o += o as f64;
            pool_e += e;
        } else {
            stat += (o as f64 - e).powi(2) / e;
            cells += 1;
        }
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e).powi(2) / pool_e;
        cells += 1;
    }
    (stat, cells - 1)
}

/// A unit view direction at polar angle `deg` from +Z.
fn view(deg: f32) -> Vec3 {
    let t = deg.to_radians();
    Vec3::new(t.sin(), 0.0, t.cos())
}

type Sampler = Box<dyn Fn(Vec3, Vec2) -> Vec3>;
type Pdf = Box<dyn Fn(Vec3, Vec3) -> f32>;

fn samplers() -> Vec<(String, Sampler, Pdf)> {
    let n = Vec3::Z;
    let mut v: Vec<(String, Sampler, Pdf)> = vec![(
        "cosine".into(),
        Box::new(move |_, u| sample::cosine(n, u)),
        Box::new(move |l, _| sample::cosine_pdf(n, l)),
    )];
    for m in [1.0f32, 20.0, 200.0] {
        v.push((
            format!("blinn-phong m {m}"),
            Box::new(move |w, u| sample::blinn_phong(n, w, m, u)),
            Box::new(move |l, w| sample::blinn_phong_pdf(n, l, w, m)),
        ));
    }
    for e in [5.0f32, 50.0] {
        v.push((
            format!("phong e {e}"),
            Box::new(move |w, u| sample::phong(n, w, e, u)),
            Box::new(move |l, w| sample::phong_pdf(n, l, w, e)),
        ));
    }
    for m in [0.1f32, 0.4, 0.8] {
        v.push((
            format!("beckmann m {m}"),
            Box::new(move |w, u| sample::beckmann(n, w, m, u)),
            Box::new(move |l, w| sample::beckmann_pdf(n, l, w, m)),
        ));
    }
    for a in [0.1f32, 0.3, 0.7, 1.0] {
        v.push((
            format!("ggx α {a}"),
            Box::new(move |w, u| sample::ggx(n, w, a, u)),
            Box::new(move |l, w| sample::ggx_pdf(n, l, w, a)),
        ));
    }
    v
}

#[test]
fn every_sampler_draws_its_own_density() {
    let cases = samplers();
    let angles = [10.0f32, 45.0, 75.0];
    let tests = cases.len() * angles.len();
    // Šidák: the chance that any of the cases rejects by accident stays 1 %.
    let alpha = 1.0 - (1.0f64 - 0.01).powf(1.0 / tests as f64);
    let mut k = 0;
    for (name, draw, pdf) in &cases {
        for deg in angles {
            k += 1;
            let w = view(deg);
            let mut counts = vec![0u32; THETA_BINS * PHI_BINS];
            let mut none = 0;
            for i in 0..N {
                let u = Vec2::new(uniform(k, i, 0), uniform(k, i, 1));
                let d = draw(w, u);
                if d == Vec3::ZERO {
                    none += 1;
                    continue;
                }
                assert!(
                    d.is_finite() && (d.length() - 1.0).abs() < 1e-4,
                    "{name} at {deg}°: not a unit direction: {d}"
                );
                counts[cell(d)] += 1;
            }
            let density = expected(&|l| pdf(l, w));
            let total: f64 = density.iter().sum();
            let returned = 1.0 - none as f64 / N as f64;
            assert!(
                (total - returned).abs() < 0.01,
                "{name} at {deg}°: the density integrates to {total}, but {returned} of the draws return a direction"
            );
            let e: Vec<f64> = density.iter().map(|p| p * N as f64).collect();
            let (stat, dof) = chi2(&counts, &e);
            let p_value = 1.0 - ChiSquared::new(dof as f64).unwrap().cdf(stat);
            eprintln!(
                "{name} at {deg}°: χ² {stat:.1} over {dof} dof, p {p_value:.3}, ∫pdf {total:.4}"
            );
            assert!(
                p_value > alpha,
                "{name} at {deg}°: χ² {stat:.1} with {dof} dof rejects the density (p = {p_value:.2e} < {alpha:.2e})"
            );
        }
    }
}

/// The directional albedo ∫ f·cos dω of `f` (f64) by a 512 × 1024 midpoint rule over
/// the hemisphere in (cos θ, φ).
fn albedo(f: &dyn Fn(DVec3) -> f64) -> f64 {
    const T: usize = 512;
    const P: usize = 1024;
    let mut sum = 0.0;
    for i in 0..T {
        let z = (i as f64 + 0.5) / T as f64;
        let r = (1.0 - z * z).sqrt();
        for j in 0..P {
            let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / P as f64;
            let l = DVec3::new(r * phi.cos(), r * phi.sin(), z);
            sum += f(l) * z;
        }
    }
    sum * 2.0 * std::f64::consts::PI / (T * P) as f64
}

fn surface() -> SurfacePoint {
    SurfacePoint {
        p: Vec3::ZERO,
        err: Vec3::ZERO,
        ng: Vec3::Z,
        ns: Vec3::Z,
        front: true,
        material: 0,
    }
}

#[test]
fn sample_weights_estimate_each_models_albedo_without_gain() {
    let n = DVec3::Z;
    let none = |_: f64| 1.0;
    // (name, material, its f_r in f64, energy-conserving)
    type Reference = Box<dyn Fn(DVec3, DVec3) -> f64>;
    let lobe = |model: u32, roughness: f32, shininess: f32| Material {
        kind: gt::MAT_DIFFUSE,
        specular: [1.0; 3],
        model,
        roughness,
        shininess,
        ior: 1.5,
        ..Default::default()
    };
    let mut cases: Vec<(String, Material, Reference, bool)> = vec![(
        "lambert".into(),
        Material {
            base_color: [1.0; 3],
            specular: [0.0; 3],
            ior: 1.5,
            ..Default::default()
        },
        Box::new(|_, _| 1.0 / std::f64::consts::PI),
        true,
    )];
    for a in [0.1f32, 0.4, 0.9] {
        cases.push((
            format!("ggx α {a}"),
            lobe(gt::MODEL_GGX, a, 0.0),
            Box::new(move |l, v| ashray::brdf::ggx(a as f64, n, l, v, none)),
            true,
        ));
    }
    for m in [0.15f32, 0.5] {
        cases.push((
            format!("cook-torrance m {m}"),
            lobe(gt::MODEL_COOK_TORRANCE, m, 0.0),
            Box::new(move |l, v| ashray::brdf::cook_torrance(m as f64, n, l, v, none)),
            true,
        ));
    }
    for e in [4.0f32, 40.0] {
        cases.push((
            format!("phong e {e}"),
            lobe(gt::MODEL_PHONG, 0.5, e),
            Box::new(move |l, v| ashray::brdf::phong(1.0, e as f64, n, l, v)),
            false,
        ));
        cases.push((
            format!("blinn-phong m {e}"),
            lobe(gt::MODEL_BLINN_PHONG, 0.5, e),
            Box::new(move |l, v| ashray::brdf::blinn_phong(1.0, e as f64, n, l, v)),
            false,
        ));
    }
    let s = surface();
    for (k, (name, m, reference, conserving)) in cases.iter().enumerate() {
        for deg in [0.0f32, 30.0, 60.0, 80.0] {
            let v = view(deg);
            let vd = DVec3::new(v.x as f64, v.y as f64, v.z as f64);
            let exact = albedo(&|l| reference(l, vd));
            let lb = lobes(m, &s, v);
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            const M: u32 = 100_000;
            for i in 0..M {
                let c = uniform(100 + k as u32, i, 0);
                let u = Vec2::new(uniform(100 + k as u32, i, 1), uniform(100 + k as u32, i, 2));
                let w = sample_bsdf(&lb, m, &s, -v, c, u).map_or(0.0, |b| b.weight.x as f64);
                sum += w;
                sum2 += w * w;
            }
            let mean = sum / M as f64;
            let se = ((sum2 / M as f64 - mean * mean).max(0.0) / M as f64).sqrt();
            eprintln!("{name} at {deg}°: sampled {mean:.5} ± {se:.5}, quadrature {exact:.5}");
            assert!(
                (mean - exact).abs() <= 4.0 * se + 5e-3 * exact,
                "{name} at {deg}°: the weights average {mean} ± {se}, the albedo is {exact}"
            );
            if *conserving {
                assert!(
                    exact <= 1.0 + 1e-3 && mean <= 1.0 + 4.0 * se + 1e-6,
                    "{name} at {deg}°: gain ({mean})"
                );
            }
        }
    }
}
