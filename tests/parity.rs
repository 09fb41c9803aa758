//! Mechanical GPU/CPU parity, function by function (docs/parity.md): random and
//! adversarial inputs through the renderer's GLSL functions (shaders/probe.comp, run by
//! ashray::render::probe) and through their twins in ashray::render::cpu, compared in
//! ulps against a bound stated per function. The image tests catch drift that shows in
//! a picture; these catch it where it starts, and name the function.
//!
//! Run with `cargo test --release --test parity -- --nocapture` to see the table of
//! worst errors.
mod common;

use std::collections::BTreeMap;
use std::fmt::Write as _;

use ashray::gpu_types::{self as gt, AreaLight, Light, Material, PushConstants};
use ashray::render::cpu::single::{area, brdf, camera_ray, intersect, path, sample, shade};
use ashray::render::probe::{Func, Probe, ProbeCase, ProbeResult};
use glam::{Vec2, Vec3};

// ---------------------------------------------------------------------------------
// Comparing floats

/// x's position on the number line of f32s *as the GPU has them*: adjacent floats
/// differ by 1, +0 and -0 are both 0, the negatives mirror the positives, ±inf sit one
/// past ±FLT_MAX. Denormals count as 0: Vulkan lets a device flush them (llvmpipe does,
/// inputs and results), so a denormal against 0 is no disagreement, and the smallest
/// normal float is 1 step from 0.
fn ordinal(x: f32) -> i64 {
    let b = x.to_bits();
    let mag = (b & 0x7fff_ffff) as i64;
    let min = f32::MIN_POSITIVE.to_bits() as i64;
    let mag = if mag < min { 0 } else { mag - min + 1 };
    if b >> 31 == 1 {
        -mag
    } else {
        mag
    }
}

/// The number of f32 steps from a to b (denormals flushed, see [`ordinal`]); both NaN
/// is 0 (they agree), one NaN is u64::MAX (they do not).
fn ulps(a: f32, b: f32) -> u64 {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => 0,
        (false, false) => (ordinal(a) - ordinal(b)).unsigned_abs(),
        _ => u64::MAX,
    }
}

/// How far a GPU result may be from the CPU's. A value passes if it is within `ulps`
/// of the CPU's, or (where `abs` > 0) within `abs` absolutely: a result that is the
/// difference of O(scale) terms carries an absolute error of a few ε·scale whatever its
/// own size, and counting that in the ulps of a tiny result would measure nothing.
#[derive(Clone, Copy)]
struct Bound {
    ulps: u64,
    abs: f32,
}

const EXACT: Bound = Bound { ulps: 0, abs: 0.0 };

const fn ulp_bound(ulps: u64) -> Bound {
    Bound { ulps, abs: 0.0 }
}

/// ε = 2⁻²⁴, the unit roundoff of f32.
const EPS: f32 = 5.960_464_5e-8;

#[derive(Default)]
struct Stats {
    cases: usize,
    exact: usize,
    worst_ulps: u64,
    worst_abs: f32,
    worst_case: String,
    failures: Vec<String>,
}

#[derive(Default)]
struct Report {
    by_name: BTreeMap<String, Stats>,
}

impl Report {
    /// Compares one case's outputs: `gpu[i]` against `cpu[i]` under `bound`. `what`
    /// describes the inputs, for the failure message.
    fn check(
        &mut self,
        name: &str,
        bound: Bound,
        gpu: &[f32],
        cpu: &[f32],
        what: &dyn Fn() -> String,
    ) {
        assert_eq!(gpu.len(), cpu.len());
        let s = self.by_name.entry(name.to_string()).or_default();
        s.cases += 1;
        let mut case_ulps = 0;
        let mut case_abs = 0.0f32;
        let mut ok = true;
        for (&g, &c) in gpu.iter().zip(cpu) {
            let u = ulps(g, c);
            let a = if u == u64::MAX || u == 0 {
                0.0
            } else {
                (g - c).abs()
            };
            let a = if a.is_nan() { f32::INFINITY } else { a };
            case_ulps = case_ulps.max(u);
            case_abs = case_abs.max(a);
            if u > bound.ulps && !(bound.abs > 0.0 && u != u64::MAX && a <= bound.abs) {
                ok = false;
            }
        }
        if case_ulps == 0 {
            s.exact += 1;
        }
        if case_ulps > s.worst_ulps || s.worst_case.is_empty() && case_ulps > 0 {
            s.worst_ulps = case_ulps;
            s.worst_case = format!("{}: gpu {gpu:?} cpu {cpu:?}", what());
        }
        s.worst_abs = s.worst_abs.max(case_abs);
        if !ok && s.failures.len() < 5 {
            s.failures
                .push(format!("{}: gpu {gpu:?} cpu {cpu:?}", what()));
        }
    }

    /// Integer (or flag) outputs: equal or a failure.
    fn check_eq<T: PartialEq + std::fmt::Debug>(
        &mut self,
        name: &str,
        gpu: T,
        cpu: T,
        what: &dyn Fn() -> String,
    ) {
        let s = self.by_name.entry(name.to_string()).or_default();
        s.cases += 1;
        if gpu == cpu {
            s.exact += 1;
        } else if s.failures.len() < 5 {
            s.failures
                .push(format!("{}: gpu {gpu:?} cpu {cpu:?}", what()));
        }
    }

    /// Prints the table and fails on any case out of bounds.
    fn finish(self) {
        let mut table = String::new();
        let mut failed = String::new();
        writeln!(
            table,
            "{:<34} {:>7} {:>7} {:>10} {:>11}",
            "function", "cases", "exact", "worst ulp", "worst abs"
        )
        .unwrap();
        for (name, s) in &self.by_name {
            let worst = if s.worst_ulps == u64::MAX {
                "NaN".to_string()
            } else {
                s.worst_ulps.to_string()
            };
            writeln!(
                table,
                "{name:<34} {:>7} {:>7} {worst:>10} {:>11.3e}",
                s.cases, s.exact, s.worst_abs
            )
            .unwrap();
            if !s.worst_case.is_empty() {
                writeln!(table, "    worst: {}", s.worst_case).unwrap();
            }
            for f in &s.failures {
                writeln!(failed, "{name}: {f}").unwrap();
            }
        }
        eprintln!("{table}");
        assert!(
            failed.is_empty(),
            "GPU and CPU disagree beyond the bounds:\n{failed}"
        );
    }
}

// ---------------------------------------------------------------------------------
// Inputs

/// SplitMix64: the test's own generator, independent of the RNG under test.
struct Gen(u64);

impl Gen {
    fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn u32(&mut self) -> u32 {
        (self.u64() >> 32) as u32
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f32 {
        (self.u32() >> 8) as f32 / 16_777_216.0
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[(self.u32() as usize) % xs.len()]
    }
    /// A unit vector, uniform on the sphere.
    fn dir(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
    /// A unit vector with <n, d> = cos θ for the given cos θ.
    fn at_cos(&mut self, n: Vec3, cos: f32) -> Vec3 {
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let s = (1.0 - cos * cos).max(0.0).sqrt();
        (cos * n + s * (phi.cos() * t + phi.sin() * b)).normalize()
    }
    /// A value spread over many binades: ±10^[lo, hi].
    fn log_uniform(&mut self, lo: f32, hi: f32) -> f32 {
        10f32.powf(self.range(lo, hi))
    }
}

/// One of the candidates, chosen by `g` (the candidates are evaluated first, so they
/// may draw from `g` themselves).
macro_rules! pick {
    ($g:ident, [$($x:expr),* $(,)?]) => {{
        let xs = [$($x),*];
        $g.pick(&xs)
    }};
}

/// Adversarial cosines: normal and grazing incidence, the ulps next to them, a
/// denormal, slightly negative (a shading normal past the silhouette).
const COSINES: [f32; 10] = [
    0.0,
    1.0,
    0.999_999_94,
    1e-7,
    1e-20,
    1e-40,
    -0.0,
    -1e-7,
    0.5,
    0.707_106_77,
];

fn v(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

fn xyz(r: [f32; 4]) -> [f32; 3] {
    [r[0], r[1], r[2]]
}

fn flag(x: f32) -> bool {
    x.to_bits() != 0
}

/// Runs cases on the GPU and hands each (case, result) to `check`.
fn run(
    probe: &Probe,
    cases: &[ProbeCase],
    cdf: &[f32],
    pc: &PushConstants,
    ortho: bool,
) -> Vec<ProbeResult> {
    let out = probe
        .run(cases, cdf, pc, ortho)
        .expect("running the probe kernel");
    assert_eq!(out.len(), cases.len());
    out
}

fn no_camera() -> PushConstants {
    PushConstants::default()
}

// ---------------------------------------------------------------------------------
// The functions

fn rng_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let mut cases = Vec::new();
    for x in [0u32, 1, 2, 0x7fff_ffff, 0x8000_0000, u32::MAX] {
        cases.push(ProbeCase::new(Func::PcgHash).with_head([x, 0, 0]));
    }
    for _ in 0..2000 {
        cases.push(ProbeCase::new(Func::PcgHash).with_head([g.u32(), 0, 0]));
        let (seed, pixel, smp, dim) = (g.u32(), g.u32(), g.u32() % 4096, g.u32() % 64);
        cases.push(
            ProbeCase::new(Func::Random01)
                .with_head([seed, pixel, smp])
                .row(0, &[f32::from_bits(dim)]),
        );
        // Sample indices with high bits set too (the bit reversal and Sobol's columns
        // reach every bit).
        let smp = if g.u32().is_multiple_of(2) {
            smp
        } else {
            g.u32()
        };
        cases.push(ProbeCase::new(Func::PixelJitter).with_head([seed, pixel, smp]));
    }
    let out = run(probe, &cases, &[], &no_camera(), false);
    for (c, r) in cases.iter().zip(&out) {
        let [_, a, b, d] = c.head;
        if c.head[0] == Func::PcgHash as u32 {
            // Integer arithmetic: bit for bit.
            rep.check_eq(
                "pcg_hash",
                r[0][0].to_bits(),
                ashray::rng::pcg_hash(a),
                &|| format!("v {a}"),
            );
        } else if c.head[0] == Func::PixelJitter as u32 {
            // Integer arithmetic, then 24 bits to f32: bit for bit.
            let cpu = ashray::rng::pixel_jitter(a, b, d);
            rep.check("pixel_jitter", EXACT, &r[0][..2], &cpu, &|| {
                format!("({a}, {b}, {d})")
            });
        } else {
            let dim = c.a[0][0].to_bits();
            // Exact by construction: 24 bits convert to f32 and scale by 2⁻²⁴ exactly.
            let cpu = ashray::rng::random(a, b, d, dim);
            rep.check("random01", EXACT, &[r[0][0]], &[cpu], &|| {
                format!("({a}, {b}, {d}, {dim})")
            });
        }
    }
}

// Why these bounds (measured worst errors are in docs/parity.md):
// The GLSL spec (and lavapipe) give division 2.5 ulp, sqrt/inversesqrt 2-3 ulp (llvmpipe
// refines a hardware estimate), exp/pow 3 + 2|x| ulp, and may fuse a·b + c into an FMA
// where the CPU rounds twice. Each bound below allows for that across the function's
// operations; where a result is a difference of O(1) terms (Fresnel near zero
// reflectance, e.g. IOR 1) it gets an absolute floor of a few ε instead, as a relative
// bound there would be meaningless.
const FRESNEL_DIELECTRIC: Bound = Bound {
    ulps: 16,
    abs: 16.0 * EPS,
};
const FRESNEL_SCHLICK: Bound = Bound {
    ulps: 4,
    abs: 4.0 * EPS,
};
const FRESNEL_CONDUCTOR: Bound = Bound {
    ulps: 64,
    abs: 32.0 * EPS,
};

fn fresnel_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let mut cases = Vec::new();
    let iors = [
        1.0f32,
        1.5,
        1.0 / 1.5,
        2.4,
        1.0001,
        0.9999,
        1.333,
        3.0,
        1e-3,
        1e3,
    ];
    for &c in &COSINES {
        for &n1 in &iors {
            for &n2 in &iors {
                cases.push(ProbeCase::new(Func::FresnelDielectric).row(0, &[c, n1, n2]));
            }
        }
    }
    for _ in 0..3000 {
        let c = g.unit();
        let (n1, n2) = if g.u32().is_multiple_of(2) {
            (1.0, g.range(1.0, 3.0))
        } else {
            (g.range(1.0, 3.0), 1.0)
        };
        cases.push(ProbeCase::new(Func::FresnelDielectric).row(0, &[c, n1, n2]));
        let f0 = [g.unit(), g.unit(), g.unit()];
        let f90 = if g.u32().is_multiple_of(2) {
            1.0
        } else {
            g.unit()
        };
        let cs = pick!(g, [g.range(-0.5, 1.5), g.pick(&COSINES)]);
        cases.push(
            ProbeCase::new(Func::FresnelSchlick)
                .row(0, &[f0[0], f0[1], f0[2], f90])
                .row(1, &[cs]),
        );
        let (n, k) = (g.range(0.02, 4.0), pick!(g, [0.0, g.range(0.0, 10.0)]));
        cases.push(
            ProbeCase::new(Func::FresnelConductor)
                .row(0, &[pick!(g, [g.unit(), g.pick(&COSINES)]), n, k]),
        );
    }
    // The measured metals, n = 1 + 0i (zero reflectance: all cancellation), k ≫ n.
    let metals = [
        ashray::brdf::conductors::GOLD,
        ashray::brdf::conductors::SILVER,
        ashray::brdf::conductors::COPPER,
        ashray::brdf::conductors::ALUMINIUM,
    ];
    for &c in &COSINES {
        for (n, k) in metals {
            for ch in 0..3 {
                cases.push(
                    ProbeCase::new(Func::FresnelConductor).row(0, &[c, n[ch] as f32, k[ch] as f32]),
                );
            }
        }
        for (n, k) in [
            (1.0f32, 0.0f32),
            (1.5, 0.0),
            (0.01, 50.0),
            (1e-3, 0.0),
            (100.0, 100.0),
        ] {
            cases.push(ProbeCase::new(Func::FresnelConductor).row(0, &[c, n, k]));
        }
    }
    // fresnel_term: the material's mode, per channel.
    for _ in 0..1000 {
        let mode = pick!(
            g,
            [
                gt::FRESNEL_NONE,
                gt::FRESNEL_SCHLICK,
                gt::FRESNEL_DIELECTRIC,
                gt::FRESNEL_CONDUCTOR
            ]
        );
        let (n, k) = g.pick(&metals);
        let m = Material {
            specular: [g.unit(), g.unit(), g.unit()],
            fresnel: mode,
            ior: pick!(g, [1.0, 1.5, g.range(1.0, 3.0)]),
            f90: pick!(g, [1.0, g.unit()]),
            conductor_n: n.map(|x| x as f32),
            conductor_k: k.map(|x| x as f32),
            ..Default::default()
        };
        cases.push(
            ProbeCase::new(Func::FresnelTerm)
                .row(0, &[pick!(g, [g.unit(), g.pick(&COSINES)])])
                .with_material(m),
        );
    }
    let out = run(probe, &cases, &[], &no_camera(), false);
    for (c, r) in cases.iter().zip(&out) {
        let a = c.a[0];
        let what = || format!("args {:?} {:?}", c.a[0], c.a[1]);
        match c.head[0] {
            f if f == Func::FresnelDielectric as u32 => {
                let cpu = brdf::fresnel_dielectric(a[0], a[1], a[2]);
                rep.check(
                    "fresnel_dielectric",
                    FRESNEL_DIELECTRIC,
                    &[r[0][0]],
                    &[cpu],
                    &what,
                );
            }
            f if f == Func::FresnelSchlick as u32 => {
                let cpu = brdf::fresnel_schlick(v(xyz(a)), a[3], c.a[1][0]);
                rep.check(
                    "fresnel_schlick",
                    FRESNEL_SCHLICK,
                    &xyz(r[0]),
                    &cpu.to_array(),
                    &what,
                );
            }
            f if f == Func::FresnelConductor as u32 => {
                let cpu = brdf::fresnel_conductor(a[0], a[1], a[2]);
                rep.check(
                    "fresnel_conductor",
                    FRESNEL_CONDUCTOR,
                    &[r[0][0]],
                    &[cpu],
                    &what,
                );
            }
            _ => {
                let m = &c.material;
                let cpu = brdf::fresnel_term(m, a[0]);
                let bound = match m.fresnel {
                    gt::FRESNEL_NONE => EXACT,
                    gt::FRESNEL_SCHLICK => FRESNEL_SCHLICK,
                    gt::FRESNEL_DIELECTRIC => FRESNEL_DIELECTRIC,
                    _ => FRESNEL_CONDUCTOR,
                };
                let what = || {
                    format!(
                        "mode {} ior {} specular {:?} c {}",
                        m.fresnel, m.ior, m.specular, a[0]
                    )
                };
                rep.check("fresnel_term", bound, &xyz(r[0]), &cpu.to_array(), &what);
            }
        }
    }
}

/// pow(x, e) = exp2(e·log2 x) on every GPU. GLSL allows log2 an absolute error of 2⁻²¹
/// near 1, which e multiplies into a relative error of ~ln2·e·2⁻²¹ ≈ 5.5·e ulp of the
/// result, plus exp2's 3 + 2|e·log2 x| ulp: the bound grows with the exponent (the
/// Blinn-Phong and Phong lobes raise to the shininess).
fn pow_bound(x: f32, e: f32) -> Bound {
    let l = if x > 0.0 { (e * x.log2()).abs() } else { 0.0 };
    Bound {
        ulps: 16 + (12.0 * e.abs() + 4.0 * l).min(1e9) as u64,
        abs: 0.0,
    }
}

/// The microfacet D and V terms: a handful of divisions, square roots and one exp
/// (Beckmann, whose argument tan²θ/m² can be large: exp's error grows with it).
fn microfacet_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let roughness = [0.0f32, 1e-3, 1e-2, 0.05, 0.3, 0.5, 1.0];
    let mut cases = Vec::new();
    for _ in 0..3000 {
        // <n,h> and |n×h|² from one direction, as lobe_cos computes them.
        let n = Vec3::Z;
        let cos = pick!(
            g,
            [
                g.unit(),
                g.unit().powi(8),
                1.0 - g.unit().powi(8),
                g.pick(&COSINES)
            ]
        );
        let h = g.at_cos(n, cos);
        let (nh, s2) = (n.dot(h), n.cross(h).length_squared());
        let r = pick!(g, [g.unit(), g.pick(&roughness)]);
        cases.push(ProbeCase::new(Func::BeckmannD).row(0, &[nh, s2, r]));
        cases.push(ProbeCase::new(Func::GgxD).row(0, &[nh, s2, r]));
        let (nl, nv) = (
            pick!(g, [g.unit(), g.pick(&COSINES)]),
            pick!(g, [g.unit(), g.pick(&COSINES)]),
        );
        cases.push(ProbeCase::new(Func::GgxVisibility).row(0, &[nl, nv, r]));
        let x = pick!(g, [g.unit(), g.pick(&COSINES), 1e-38, f32::MIN_POSITIVE]);
        let e = pick!(
            g,
            [
                0.0,
                1.0,
                0.5,
                2.0,
                20.0,
                100.0,
                1000.0,
                1e4,
                g.range(0.0, 200.0)
            ]
        );
        cases.push(ProbeCase::new(Func::Power).row(0, &[x, e]));
    }
    let out = run(probe, &cases, &[], &no_camera(), false);
    for (c, r) in cases.iter().zip(&out) {
        let a = c.a[0];
        let what = || format!("args {:?}", &a[..3]);
        let gpu = [r[0][0]];
        match c.head[0] {
            f if f == Func::BeckmannD as u32 => {
                let arg = if a[0] > 0.0 {
                    a[1] / (a[2] * a[2] * a[0] * a[0])
                } else {
                    0.0
                };
                // exp's error grows with its argument (3 + 2|x| ulp). exp(−x) for x past
                // ~87 is below FLT_MIN, which the GPU flushes to 0 while the CPU keeps
                // a denormal and divides it back up to ~1e-36: a D that small is 0 to
                // any shading, hence the absolute floor.
                let bound = Bound {
                    ulps: 16 + 4 * arg.min(1e6) as u64,
                    abs: 1e-30,
                };
                rep.check(
                    "beckmann_d",
                    bound,
                    &gpu,
                    &[brdf::beckmann_d(a[0], a[1], a[2])],
                    &what,
                );
            }
            f if f == Func::GgxD as u32 => {
                rep.check(
                    "ggx_d",
                    ulp_bound(8),
                    &gpu,
                    &[brdf::ggx_d(a[0], a[1], a[2])],
                    &what,
                );
            }
            f if f == Func::GgxVisibility as u32 => {
                let cpu = brdf::ggx_visibility(a[0], a[1], a[2]);
                rep.check("ggx_visibility", ulp_bound(16), &gpu, &[cpu], &what);
            }
            _ => {
                let cpu = brdf::power(a[0], a[1]);
                if a[0] != 0.0 && a[0].abs() < f32::MIN_POSITIVE {
                    // A denormal base: a device may flush it to 0 (pow → 0); llvmpipe
                    // does not, but its log2 of a denormal is off by up to a few binades
                    // (measured: 1e-40^0.5 gives 7.7e-20). Neither matters to a lobe;
                    // checked to 4 binades (2²⁵ ulp), i.e. no NaN, pole or sign flip.
                    let bound = Bound {
                        ulps: 1 << 25,
                        abs: f32::MIN_POSITIVE,
                    };
                    rep.check("power, denormal base", bound, &gpu, &[cpu], &what);
                } else {
                    rep.check(
                        "power (blinn_phong)",
                        pow_bound(a[0], a[1]),
                        &gpu,
                        &[cpu],
                        &what,
                    );
                }
            }
        }
    }
}

/// brdf_cos: every model and Fresnel mode over random and grazing geometry.
fn brdf_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let models = [
        gt::MODEL_BLINN_PHONG,
        gt::MODEL_PHONG,
        gt::MODEL_COOK_TORRANCE,
        gt::MODEL_GGX,
    ];
    let modes = [
        gt::FRESNEL_NONE,
        gt::FRESNEL_SCHLICK,
        gt::FRESNEL_DIELECTRIC,
        gt::FRESNEL_CONDUCTOR,
    ];
    let mut cases = Vec::new();
    for i in 0..8000 {
        let model = models[i % 4];
        let mode = modes[(i / 4) % 4];
        let (cn, ck) = ashray::brdf::conductors::GOLD;
        let m = Material {
            kind: gt::MAT_DIFFUSE,
            base_color: [g.unit(), g.unit(), g.unit()],
            specular: pick!(g, [[1.0; 3], [g.unit(), g.unit(), g.unit()], [0.0; 3]]),
            shininess: pick!(g, [0.0, 1.0, 20.0, 200.0, g.range(0.0, 100.0)]),
            model,
            fresnel: mode,
            roughness: pick!(g, [1e-3, 0.05, 0.3, 1.0, g.unit()]),
            ior: pick!(g, [1.0, 1.5, 2.4]),
            f90: 1.0,
            conductor_n: cn.map(|x| x as f32),
            conductor_k: ck.map(|x| x as f32),
            ..Default::default()
        };
        let n = pick!(g, [Vec3::Z, -Vec3::Y, g.dir()]);
        let (cl, cv) = (
            pick!(g, [g.unit(), 1.0, 1e-4, 1e-7]),
            pick!(g, [g.unit(), 1.0, 1e-4, 1e-7, -0.5, -1.0]),
        );
        let l = g.at_cos(n, cl);
        // Sometimes the mirror direction (the lobes' peak) or l itself.
        let v = match g.u32() % 6 {
            0 => (2.0 * n.dot(l) * n - l).normalize(),
            1 => l,
            2 => -n, // the normal anti-parallel to the view
            _ => g.at_cos(n, cv),
        };
        let kd = Vec3::from_array(m.base_color) / std::f32::consts::PI;
        let w = pick!(g, [1.0, 0.0, g.unit()]);
        cases.push(
            ProbeCase::new(Func::BrdfCos)
                .row(0, &[kd.x, kd.y, kd.z, w])
                .row(1, &n.to_array())
                .row(2, &l.to_array())
                .row(3, &v.to_array())
                .with_material(m),
        );
    }
    let out = run(probe, &cases, &[], &no_camera(), false);
    let model_name = ["blinn_phong", "phong", "cook_torrance", "ggx"];
    for (c, r) in cases.iter().zip(&out) {
        let m = &c.material;
        let (kd, w) = (v(xyz(c.a[0])), c.a[0][3]);
        let (n, l, vv) = (v(xyz(c.a[1])), v(xyz(c.a[2])), v(xyz(c.a[3])));
        let cpu = brdf::brdf_cos(m, kd, n, l, vv, w);
        // h = normalize(l + v) differs by an ulp or two (inversesqrt); the dot products
        // <n,l>, <n,v>, <n,h> carry an absolute error of a few ε (fused or not), which
        // the lobes turn into a relative error of ε/<n,v> (the microfacet models divide
        // by it), ε/<n,l> and ε/|l + v|² (h of a nearly cancelling l + v is mostly
        // rounding). The Phong lobes then raise <n,h> or <v,r> to the shininess
        // (multiplying the relative error by it), Beckmann's exp by tan²θ/m². The bound
        // is that condition number times a constant, plus 1024 ulp (2⁻¹³) for the
        // pow/exp of a well-conditioned case; grazing cases thus get wide bounds, and
        // what they check is that no NaN, pole or sign flip appears on one side only.
        let amplify = match m.model {
            gt::MODEL_BLINN_PHONG | gt::MODEL_PHONG => m.shininess,
            gt::MODEL_COOK_TORRANCE => 1.0 / (m.roughness * m.roughness),
            _ => 0.0,
        };
        let (nl, nv) = (n.dot(l).abs().max(1e-30), n.dot(vv).abs().max(1e-30));
        let cond = 1.0 / nl + 1.0 / nv + 1.0 / (l + vv).length_squared().max(1e-30);
        let bound = Bound {
            ulps: 1024 + (128.0 * cond * (1.0 + amplify)).min(1e12) as u64,
            abs: 64.0 * EPS,
        };
        let name = format!("brdf_cos/{}", model_name[m.model as usize]);
        let what = || {
            format!(
                "model {} fresnel {} rough {} shin {} n {n} l {l} v {vv} w {w}",
                m.model, m.fresnel, m.roughness, m.shininess
            )
        };
        rep.check(&name, bound, &xyz(r[0]), &cpu.to_array(), &what);
    }
}

/// Area lights: the basis, the light choice, and the sample point and weight.
fn area_light_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let mut cases = Vec::new();
    for n in [
        Vec3::Z,
        -Vec3::Z,
        Vec3::X,
        -Vec3::Y,
        Vec3::new(0.0, 0.0, -0.999_999_94).normalize(),
    ] {
        cases.push(ProbeCase::new(Func::Basis).row(0, &n.to_array()));
    }
    for _ in 0..1000 {
        let n = g.dir();
        cases.push(ProbeCase::new(Func::Basis).row(0, &n.to_array()));
        // Nearly ±z: the construction's only delicate region (sgn + n.z small is never
        // reached, but 1 + n.z loses bits on the opposite hemisphere).
        let z = pick!(g, [1.0, -1.0]) * (1.0 - g.unit() * 1e-6);
        let r = (1.0 - z * z).max(0.0).sqrt();
        cases.push(ProbeCase::new(Func::Basis).row(0, &[r, 0.0, z]));
    }
    // The cdf: uneven pmfs with a repeated value (a light of zero power) and a last 1.
    let cdf = [
        0.1f32,
        0.3,
        0.3,
        f32::from_bits(0.3f32.to_bits() + 1),
        0.7,
        0.9,
        1.0,
    ];
    for count in 1..=cdf.len() as u32 {
        for &u in cdf.iter().chain(&[0.0, 0.999_999_94, 0.5]) {
            for u in [
                u,
                f32::from_bits(u.to_bits().saturating_sub(1)),
                f32::from_bits(u.to_bits() + 1),
            ] {
                cases.push(
                    ProbeCase::new(Func::ChooseAreaLight)
                        .with_head([count, 0, 0])
                        .row(0, &[u]),
                );
            }
        }
    }
    for _ in 0..300 {
        cases.push(
            ProbeCase::new(Func::ChooseAreaLight)
                .with_head([cdf.len() as u32, 0, 0])
                .row(0, &[g.unit()]),
        );
    }
    // Light samples: spheres seen from outside, inside, on the surface, tiny and far;
    // quads and triangles, one- and two-sided, seen edge-on, degenerate.
    let us = [0.0f32, 0.5, 0.999_999_94, 1e-7];
    for _ in 0..3000 {
        let kind = pick!(
            g,
            [
                gt::AREA_SPHERE,
                gt::AREA_QUAD,
                gt::AREA_TRIANGLE,
                gt::AREA_QUAD | gt::AREA_ONE_SIDED,
                gt::AREA_TRIANGLE | gt::AREA_ONE_SIDED
            ]
        );
        let scale = pick!(g, [1.0, 1e-3, 1e3, g.log_uniform(-4.0, 4.0)]);
        let p0 = (g.dir() * g.range(0.0, 5.0) * scale).to_array();
        let e1 = pick!(g, [g.dir() * scale, Vec3::ZERO, Vec3::X * scale]);
        let e2 = pick!(g, [g.dir() * scale, e1, Vec3::Y * scale]);
        let radius = pick!(g, [scale, scale * 1e-4, 0.0]);
        let a = AreaLight {
            p0,
            kind,
            e1: e1.to_array(),
            radius,
            e2: e2.to_array(),
            cdf: 1.0,
            radiance: [g.range(0.0, 10.0), 1.0, 0.0],
            pmf: 1.0,
        };
        let p = match g.u32() % 5 {
            // In the light's plane (edge-on) or at its centre.
            0 => (v(p0) + 0.5 * e1 + 2.0 * e2).to_array(),
            1 => p0,
            // Far away.
            2 => (v(p0) + g.dir() * scale * 1e4).to_array(),
            _ => (v(p0) + g.dir() * g.range(0.5, 10.0) * scale).to_array(),
        };
        let u = [
            pick!(g, [g.unit(), g.pick(&us)]),
            pick!(g, [g.unit(), g.pick(&us)]),
        ];
        cases.push(
            ProbeCase::new(Func::SampleAreaLight)
                .area_light(&a)
                .row(4, &p)
                .row(5, &u),
        );
    }
    let out = run(probe, &cases, &cdf, &no_camera(), false);
    let lights: Vec<AreaLight> = cdf
        .iter()
        .map(|&c| AreaLight {
            cdf: c,
            ..Default::default()
        })
        .collect();
    for (c, r) in cases.iter().zip(&out) {
        match c.head[0] {
            f if f == Func::Basis as u32 => {
                let n = v(xyz(c.a[0]));
                let (b1, b2) = area::basis(n);
                // One division (-1/(sgn + z)), then products and sums of O(1) values:
                // a few ulps, or a few ε absolutely for components that cancel to ~0.
                let bound = Bound {
                    ulps: 8,
                    abs: 8.0 * EPS,
                };
                let cpu = [b1.to_array(), b2.to_array()].concat();
                let gpu = [xyz(r[0]), xyz(r[1])].concat();
                rep.check("basis", bound, &gpu, &cpu, &|| format!("n {n}"));
            }
            f if f == Func::ChooseAreaLight as u32 => {
                let (count, u) = (c.head[1] as usize, c.a[0][0]);
                let cpu = area::choose(&lights[..count], u) as u32;
                // Comparisons only: the same index.
                rep.check_eq("choose_area_light", r[0][0].to_bits(), cpu, &|| {
                    format!("count {count} u {u}")
                });
            }
            _ => {
                let a: AreaLight = bytemuck::cast(*bytemuck::from_bytes::<[[f32; 4]; 4]>(
                    bytemuck::cast_slice(&c.a[..4]),
                ));
                let (p, u) = (v(xyz(c.a[4])), Vec2::new(c.a[5][0], c.a[5][1]));
                let cpu = area::sample(&a, p, u);
                let what = || format!("light {a:?} p {p} u {u}");
                let name = if a.kind == gt::AREA_SPHERE {
                    "sample_area_light/sphere"
                } else {
                    "sample_area_light/quad,tri"
                };
                let valid = flag(r[0][3]);
                rep.check_eq(&format!("{name} valid"), valid, cpu.is_some(), &what);
                if let (true, Some((q, w, _))) = (valid, cpu) {
                    // A sphere's point goes through sin and cos (GLSL: absolute error
                    // 2⁻¹¹ in [-π, π], llvmpipe's polynomials are far better: ~1e-7),
                    // times the distance; the quad's through a handful of products.
                    // Bounded absolutely in units of the scene's size at p.
                    let size = p
                        .abs()
                        .max_element()
                        .max(v(a.p0).abs().max_element())
                        .max(a.radius)
                        .max(v(a.e1).length())
                        .max(v(a.e2).length());
                    let bound = Bound {
                        ulps: 64,
                        abs: 64.0 * EPS * size,
                    };
                    rep.check(
                        &format!("{name} point"),
                        bound,
                        &xyz(r[0]),
                        &q.to_array(),
                        &what,
                    );
                    // Radiance / pdf: a sphere's through sqrt only; a quad's through the
                    // inverse square root of d² and a division.
                    rep.check(
                        &format!("{name} weight"),
                        ulp_bound(32),
                        &xyz(r[1]),
                        &w.to_array(),
                        &what,
                    );
                }
            }
        }
    }
}

/// Point and spot lights: direction, distance, irradiance with range and cone.
fn positional_light_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let mut cases = Vec::new();
    for _ in 0..3000 {
        let kind = pick!(g, [gt::LIGHT_POINT, gt::LIGHT_SPOT]);
        let scale = pick!(g, [1.0, g.log_uniform(-3.0, 3.0), 1e-19, 1e19]);
        let pos = g.dir() * g.range(0.0, 10.0) * scale;
        let dir = g.dir();
        // cos(inner), cos(outer) as the host turns them into scale and offset.
        let (ci, co) = {
            let a = g.range(0.0, 1.5);
            let b = a + g.range(0.0, 0.5);
            (a.cos(), b.cos())
        };
        let angle_scale = 1.0 / (ci - co).max(0.001);
        let light = Light {
            position: pos.to_array(),
            kind,
            intensity: [g.range(0.0, 100.0), 1.0, 0.0],
            range: pick!(g, [0.0, g.range(0.5, 20.0) * scale]),
            direction: dir.to_array(),
            angle_scale,
            angle_offset: -co * angle_scale,
            _pad: [0.0; 3],
        };
        let p = match g.u32() % 6 {
            0 => pos,                             // the light on the surface point
            1 => pos + dir * scale,               // on the spot's axis
            2 => pos + g.at_cos(dir, co) * scale, // on the cone's edge
            _ => pos + g.dir() * g.range(0.1, 30.0) * scale,
        };
        cases.push(
            ProbeCase::new(Func::PositionalIrradiance)
                .light(&light)
                .row(4, &p.to_array()),
        );
    }
    let out = run(probe, &cases, &[], &no_camera(), false);
    for (c, r) in cases.iter().zip(&out) {
        let light: Light = bytemuck::cast(*bytemuck::from_bytes::<[[f32; 4]; 4]>(
            bytemuck::cast_slice(&c.a[..4]),
        ));
        let p = v(xyz(c.a[4]));
        let cpu = shade::positional_irradiance(&light, p);
        let what = || format!("light {light:?} p {p}");
        let name = if light.kind == gt::LIGHT_SPOT {
            "positional_irradiance/spot"
        } else {
            "positional_irradiance/point"
        };
        let lit = flag(r[1][3]);
        rep.check_eq(&format!("{name} lit"), lit, cpu.is_some(), &what);
        if let (true, Some((l, dist, e))) = (lit, cpu) {
            // sqrt, one division per component of l, I/d² and the windows' products: a
            // few ulps. The cone's clamp(cos·scale + offset) cancels at the cone's edge,
            // where E → 0: an absolute floor relative to I/d² there.
            rep.check(
                &format!("{name} l, dist"),
                ulp_bound(8),
                &r[0],
                &[l.x, l.y, l.z, dist],
                &what,
            );
            let e0 = v(light.intensity).max_element() / (dist * dist);
            rep.check(
                &format!("{name} irradiance"),
                Bound {
                    ulps: 16,
                    abs: 1024.0 * EPS * e0,
                },
                &xyz(r[1]),
                &e.to_array(),
                &what,
            );
        }
    }
}

/// offset_ray at every scale, and the two intersection tests that produce the points
/// it moves.
fn ray_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let mut cases = Vec::new();
    for _ in 0..3000 {
        let scale = pick!(g, [1.0, g.log_uniform(-30.0, 30.0), 1e-40, 0.0]);
        let p = g.dir() * scale;
        let n = pick!(g, [g.dir(), Vec3::X, -Vec3::Z]);
        let err = pick!(
            g,
            [
                p.abs() * 4.2e-7,
                Vec3::ZERO,
                Vec3::splat(1e-40),
                p.abs() * 4.2e-7 + Vec3::splat(1e-30)
            ]
        );
        cases.push(
            ProbeCase::new(Func::OffsetRay)
                .row(0, &p.to_array())
                .row(1, &n.to_array())
                .row(2, &err.to_array()),
        );
        // A triangle and a sphere with a ray aimed at them (or past, or from the surface).
        let s = pick!(g, [1.0, g.log_uniform(-3.0, 3.0)]);
        let (a, b, cc) = (g.dir() * s, g.dir() * s, g.dir() * s);
        let o = g.dir() * g.range(0.0, 10.0) * s;
        let target = match g.u32() % 4 {
            0 => a + 0.5 * (b - a), // an edge
            1 => a,                 // a vertex
            _ => a + g.unit() * (b - a) + g.unit() * (cc - a) * 0.5,
        };
        let d = pick!(g, [(target - o).normalize(), g.dir(), target - o]);
        let tmax = pick!(g, [f32::MAX, g.range(0.0, 20.0) * s]);
        let mut dd = d.to_array().to_vec();
        dd.push(tmax);
        cases.push(
            ProbeCase::new(Func::IntersectTriangle)
                .row(0, &o.to_array())
                .row(1, &dd)
                .row(2, &a.to_array())
                .row(3, &b.to_array())
                .row(4, &cc.to_array()),
        );
        let r = pick!(g, [s, s * 1e-3, s * 1e3]);
        let o2 = pick!(g, [o, a + a.normalize() * 0.0, a * r / s]); // outside, at the centre, on the surface
        let d2 = pick!(g, [(a - o2).normalize(), g.dir()]);
        let mut dd = d2.to_array().to_vec();
        dd.push(tmax);
        let mut ctr = a.to_array().to_vec();
        ctr.push(r);
        cases.push(
            ProbeCase::new(Func::IntersectSphere)
                .row(0, &o2.to_array())
                .row(1, &dd)
                .row(2, &ctr),
        );
    }
    let out = run(probe, &cases, &[], &no_camera(), false);
    for (c, r) in cases.iter().zip(&out) {
        let (a0, a1, a2) = (v(xyz(c.a[0])), v(xyz(c.a[1])), v(xyz(c.a[2])));
        match c.head[0] {
            f if f == Func::OffsetRay as u32 => {
                let cpu = intersect::offset_ray(a0, a1, a2);
                // <|n|, err> may be fused into FMAs on the GPU (it is not `precise`):
                // the offset differs by an ulp of itself, so the moved point by at most
                // one ulp beyond the final next_float step.
                rep.check(
                    "offset_ray",
                    ulp_bound(2),
                    &xyz(r[0]),
                    &cpu.to_array(),
                    &|| format!("p {a0} n {a1} err {a2}"),
                );
            }
            f if f == Func::IntersectTriangle as u32 => {
                let tmax = c.a[1][3];
                let cpu = intersect::triangle_sheared(
                    a0,
                    &intersect::ray_shear(a1),
                    a2,
                    v(xyz(c.a[3])),
                    v(xyz(c.a[4])),
                    tmax,
                );
                let what = || {
                    format!(
                        "o {a0} d {a1} tmax {tmax} tri {:?} {:?} {:?}",
                        c.a[2], c.a[3], c.a[4]
                    )
                };
                let hit = flag(r[0][3]);
                // The edge tests are `precise` on both sides: the same decisions.
                rep.check_eq("intersect_triangle hit", hit, cpu.is_some(), &what);
                if let (true, Some((t, u, vv))) = (hit, cpu) {
                    // One division each (t = T/(det·d_z), u, v = e·(1/det)).
                    rep.check(
                        "intersect_triangle t,u,v",
                        ulp_bound(4),
                        &r[0][..3],
                        &[t, u, vv],
                        &what,
                    );
                }
            }
            _ => {
                let (tmax, radius) = (c.a[1][3], c.a[2][3]);
                let cpu = intersect::sphere(a0, a1, a2, radius, tmax);
                let what = || format!("o {a0} d {a1} tmax {tmax} centre {a2} r {radius}");
                let hit = flag(r[0][3]);
                rep.check_eq("intersect_sphere hit", hit, cpu.is_some(), &what);
                if let (true, Some(t)) = (hit, cpu) {
                    rep.check("intersect_sphere t", ulp_bound(8), &[r[0][0]], &[t], &what);
                }
            }
        }
    }
}

/// The camera ray of both models, for several cameras.
fn camera_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    for k in 0..8 {
        let ortho = k % 2 == 1;
        let (width, height) = (
            pick!(g, [1u32, 2, 3, 640, 1920, 16384]),
            pick!(g, [1u32, 480, 1080, 7]),
        );
        let fov = pick!(g, [1e-3, 0.5, 1.5, 3.1]);
        let w = g.dir();
        let u = w.any_orthonormal_vector();
        let vv = w.cross(u);
        let tan = (fov * 0.5f32).tan();
        let aspect = width as f32 / height as f32;
        let pc = PushConstants {
            eye: (g.dir() * pick!(g, [0.0, 1.0, 1e5])).to_array(),
            width,
            height,
            u_scaled: (u * tan * aspect).to_array(),
            v_scaled: (vv * tan).to_array(),
            w: w.to_array(),
            spp: 1,
            ..Default::default()
        };
        let mut cases = Vec::new();
        let (fw, fh) = (width as f32, height as f32);
        for ij in [
            [0.0, 0.0],
            [fw, fh],
            [fw * 0.5, fh * 0.5],
            [0.5, 0.5],
            [fw - 0.5, 0.5],
        ] {
            cases.push(ProbeCase::new(Func::CameraRay).row(0, &ij));
        }
        for _ in 0..500 {
            cases.push(
                ProbeCase::new(Func::CameraRay).row(0, &[g.range(0.0, fw), g.range(0.0, fh)]),
            );
        }
        let out = run(probe, &cases, &[], &pc, ortho);
        for (c, r) in cases.iter().zip(&out) {
            let ij = Vec2::new(c.a[0][0], c.a[0][1]);
            let (o, d) = camera_ray(&pc, ortho, ij);
            let what = || format!("camera {pc:?} ortho {ortho} ij {ij}");
            // Divisions for (sx, sy) and a normalize (inversesqrt): a few ulps, or a few
            // ε of the view's size where sx·u + sy·v − w cancels to ~0 in a component.
            let bound = Bound {
                ulps: 8,
                abs: 16.0
                    * EPS
                    * (1.0 + tan * aspect.max(1.0))
                    * if ortho {
                        1.0 + v(pc.eye).abs().max_element()
                    } else {
                        1.0
                    },
            };
            let name = if ortho {
                "camera_ray/orthographic"
            } else {
                "camera_ray/pinhole"
            };
            rep.check(
                name,
                bound,
                &[xyz(r[0]), xyz(r[1])].concat(),
                &[o.to_array(), d.to_array()].concat(),
                &what,
            );
        }
    }
}

/// The path tracer's samplers (lib/sampling.glsl against src/render/cpu/sample.rs and
/// path.rs) and their densities, on random and adversarial inputs: every model, exponents
/// from 0 to 10⁴, roughness down to the 10⁻³ clamp, views from normal to grazing, and
/// the uniforms' ends (0 and the largest float below 1).
fn sampler_cases(probe: &Probe, rep: &mut Report, g: &mut Gen) {
    let models = [
        gt::MODEL_BLINN_PHONG,
        gt::MODEL_PHONG,
        gt::MODEL_COOK_TORRANCE,
        gt::MODEL_GGX,
    ];
    let mut samples = Vec::new();
    let mut densities = Vec::new();
    for i in 0..8000 {
        let m = Material {
            model: models[i % 4],
            shininess: pick!(g, [0.0, 1.0, 20.0, 1e4, g.range(0.0, 200.0)]),
            roughness: pick!(g, [1e-3, 0.05, 0.3, 1.0, g.unit()]),
            specular: [1.0; 3],
            ..Default::default()
        };
        let n = pick!(g, [Vec3::Z, -Vec3::Y, g.dir()]);
        let cos_v = pick!(g, [g.unit(), 1.0, 0.999_999_94, 1e-3, 1e-6]);
        let v = g.at_cos(n, cos_v);
        let end = 0.999_999_94;
        let u = [
            pick!(g, [g.unit(), 0.0, end, 1.0 - g.log_uniform(-7.0, -2.0)]),
            pick!(g, [g.unit(), 0.0, end]),
        ];
        samples.push(
            ProbeCase::new(Func::SampleLobe)
                .row(0, &n.to_array())
                .row(1, &v.to_array())
                .row(2, &u)
                .with_material(m),
        );
        let cos_l = pick!(g, [1e-3, 1e-6, -0.3]);
        let l = match g.u32() % 4 {
            0 => (2.0 * n.dot(v) * n - v).normalize(), // the mirror direction: the peak
            1 => g.at_cos(n, cos_l),
            _ => g.dir(),
        };
        densities.push(
            ProbeCase::new(Func::LobePdf)
                .row(0, &n.to_array())
                .row(1, &l.to_array())
                .row(2, &v.to_array())
                .with_material(m),
        );
    }
    let out = run(probe, &samples, &[], &no_camera(), false);
    for (c, r) in samples.iter().zip(&out) {
        let m = &c.material;
        let (n, vv, u) = (
            v(xyz(c.a[0])),
            v(xyz(c.a[1])),
            Vec2::new(c.a[2][0], c.a[2][1]),
        );
        let what = || {
            format!(
                "model {} shininess {} roughness {} n {n} v {vv} u {u}",
                m.model, m.shininess, m.roughness
            )
        };
        // A direction is built from cos θ through sin θ = √(1 − cos²θ), sin and cos of
        // the azimuth and (Blinn-Phong, Phong) a pow: the GPU's transcendentals differ
        // from Rust's by a few ulps. Where the map from (u, v) to the direction is well
        // conditioned that is a few ulps of a unit vector (2⁻¹⁵ absolute, per component,
        // allows for it). Where it is not — u next to 1, where cos θ = u^(1/(m+1))
        // rounds to 1 and √(1 − cos²θ) has an infinite condition number, GGX's far tail
        // (the visible-normal disk's edge), a view along a tiny α's normal, where the
        // disk's frame turns with the last bits of v — the bound widens by how far the
        // CPU's own result moves when u and v move by 4 ulps: the GPU must land where
        // such a perturbation could take it. That still catches a wrong formula, a sign
        // or a NaN on one side.
        let nudge = |x: f32, k: f32| x + k * (x.abs() * 2.0 * EPS).max(1e-38);
        let moved = |f: &dyn Fn(Vec3, Vec2) -> Vec3| -> f32 {
            let base = f(vv, u);
            let mut worst = 0.0f32;
            for k in [-4.0, 4.0] {
                for axis in 0..2 {
                    let mut w = u;
                    w[axis] = nudge(w[axis], k).clamp(0.0, 0.999_999_94);
                    worst = worst.max((f(vv, w) - base).abs().max_element());
                }
                for axis in 0..3 {
                    let mut w = vv;
                    w[axis] = nudge(w[axis], k);
                    worst = worst.max((f(w, u) - base).abs().max_element());
                }
            }
            worst
        };
        let lobe = path::sample_lobe(m, n, vv, u);
        let spread = moved(&|w, uu| path::sample_lobe(m, n, w, uu));
        let mut bound = Bound {
            ulps: 0,
            abs: 3.0e-5 + 2.0 * spread,
        };
        // The power-cosine samplers (Blinn-Phong, Phong) take cos θ = u^(1/(e+1)) from
        // a pow, whose result the two paths round differently by a few ulps; sin θ =
        // √(1 − cos²θ) turns an error δ of cos θ into δ·cos θ/sin θ, without bound at the
        // pole, where f32 holds only a few values of cos θ: there a one-ulp difference
        // moves sin θ by √(2ε) ≈ 3.5·10⁻⁴ (an inherent limit of the inversion in f32,
        // reached sooner the sharper the lobe). So these samplers' bound adds
        // 2·16ε/max(sin θ, √(32ε)) (twice: Blinn-Phong reflects about h), sin θ that of
        // the CPU's cos θ; and where sin θ < √(64ε) a facet that one
        // path finds facing v and the other just not (a zero direction on one side) is
        // accepted.
        let model = ["blinn_phong", "phong", "cook_torrance", "ggx"][m.model as usize];
        let gpu_l = v(xyz(r[0]));
        // sin θ of the CPU's own cos θ (the sampler's first step, recomputed).
        let cos_t = u.x.powf(1.0 / (m.shininess + 1.0));
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        if matches!(m.model, gt::MODEL_BLINN_PHONG | gt::MODEL_PHONG) {
            bound.abs += 2.0 * 16.0 * EPS / sin_t.max((32.0 * EPS).sqrt());
            if (gpu_l == Vec3::ZERO) != (lobe == Vec3::ZERO) && sin_t < (64.0 * EPS).sqrt() {
                rep.check_eq(
                    &format!("sample_lobe/{model} facing flips at the pole"),
                    true,
                    true,
                    &what,
                );
                continue;
            }
        }
        rep.check(
            &format!("sample_lobe/{model}"),
            bound,
            &r[0][..3],
            &lobe.to_array(),
            &what,
        );
        let cos = sample::cosine(n, u);
        let spread = moved(&|_, uu| sample::cosine(n, uu));
        let bound = Bound {
            ulps: 0,
            abs: 3.0e-5 + 2.0 * spread,
        };
        rep.check("sample_cosine", bound, &r[1][..3], &cos.to_array(), &what);
    }
    let out = run(probe, &densities, &[], &no_camera(), false);
    for (c, r) in densities.iter().zip(&out) {
        let m = &c.material;
        let (n, l, vv) = (v(xyz(c.a[0])), v(xyz(c.a[1])), v(xyz(c.a[2])));
        let what = || {
            format!(
                "model {} shininess {} roughness {} n {n} l {l} v {vv}",
                m.model, m.shininess, m.roughness
            )
        };
        let cpu = path::lobe_pdf(m, n, l, vv);
        // As for brdf_cos: the densities are D-like functions of <n,h> and <v,h>, whose
        // absolute rounding of a few ε becomes a relative error of ε times the exponent
        // (Blinn-Phong, Phong), 1/m² (Beckmann) or 1/α² (GGX), and of ε/<v,h>, ε/<n,v>
        // for the Jacobian and G₁; plus 1024 ulp for pow and exp.
        let amplify = match m.model {
            gt::MODEL_BLINN_PHONG | gt::MODEL_PHONG => m.shininess,
            _ => 1.0 / (m.roughness * m.roughness),
        };
        let h = (l + vv).normalize_or_zero();
        let cond = 1.0 / vv.dot(h).abs().max(1e-30)
            + 1.0 / n.dot(vv).abs().max(1e-30)
            + 1.0 / (l + vv).length_squared().max(1e-30);
        let rel = 64.0 * EPS * (amplify + cond) + 1024.0 * EPS;
        // (And 10⁻³⁰ absolutely: the GPU flushes the subnormals that an underflowing
        // exp or pow passes through to zero.)
        let bound = Bound {
            ulps: (rel / EPS).min(1e9) as u64,
            abs: 1e-30,
        };
        rep.check(
            &format!(
                "lobe_pdf/{}",
                ["blinn_phong", "phong", "cook_torrance", "ggx"][m.model as usize]
            ),
            bound,
            &[r[0][0]],
            &[cpu],
            &what,
        );
        rep.check(
            "cosine_pdf",
            ulp_bound(4),
            &[r[0][1]],
            &[sample::cosine_pdf(n, l)],
            &what,
        );
    }
}

#[test]
fn every_probed_function_agrees_with_its_cpu_twin() {
    let (ctx, messages) = common::validated_context();
    let probe = Probe::new(ctx).unwrap();
    let mut rep = Report::default();
    let mut g = Gen(0x5eed_cafe);
    rng_cases(&probe, &mut rep, &mut g);
    fresnel_cases(&probe, &mut rep, &mut g);
    microfacet_cases(&probe, &mut rep, &mut g);
    brdf_cases(&probe, &mut rep, &mut g);
    area_light_cases(&probe, &mut rep, &mut g);
    positional_light_cases(&probe, &mut rep, &mut g);
    ray_cases(&probe, &mut rep, &mut g);
    camera_cases(&probe, &mut rep, &mut g);
    sampler_cases(&probe, &mut rep, &mut g);
    drop(probe);
    common::assert_clean(&messages);
    rep.finish();
}

#[test]
fn ulp_distance_counts_floats() {
    assert_eq!(ulps(1.0, 1.0), 0);
    assert_eq!(ulps(0.0, -0.0), 0);
    assert_eq!(ulps(1.0, 1.0f32.next_up()), 1);
    // Denormals are 0; across zero the smallest normals are 2 steps apart.
    assert_eq!(ulps(f32::from_bits(1), 0.0), 0);
    assert_eq!(ulps(f32::MIN_POSITIVE, -f32::MIN_POSITIVE), 2);
    assert_eq!(ulps(f32::MAX, f32::INFINITY), 1);
    assert_eq!(ulps(f32::NAN, f32::NAN), 0);
    assert_eq!(ulps(f32::NAN, 0.0), u64::MAX);
}

/// `surface_point` (shade.glsl, src/render/cpu/shade.rs) through the ray-set kernel:
/// `shaders/rays.comp`'s spawning rays report `offset_ray(surface_point(…))` and the
/// geometric normal facing the ray, which the CPU twin computes from the same hit.
/// Scenes: every built-in one (triangles with and without vertex normals, spheres,
/// planes, instances with mirroring transforms, slivers of the ladder's meshes), each
/// also moved 10⁴ away and scaled by 10³ and by 10⁻³, so the instance transforms, the
/// sphere reprojection and the plane projection run at large and small coordinates.
/// Rays: 3000 camera rays through random image points per scene. Hits must be the same
/// primitive at the same t (traversal is bit-exact); the spawn point within 8 ulp, or
/// 2 ulp of its largest coordinate (a coordinate near 0 of a point far from the origin
/// carries the rounding of the others); the normal within 8 ulp or 8ε per component.
/// Tight enough that the unprojected sphere point `o + t·d` instead of the reprojected
/// one fails (off by up to 8192 ulp).
#[test]
fn surface_points_agree_with_the_cpu_twin() {
    use ashray::render::gpu::GpuRenderer;
    use ashray::render::{frame_constants, RenderSettings};
    use ashray::scene::{builtin, flatten::FlatScene};
    use ashray::stability::rays::{CpuF32, Gpu, Ray, Tracer};
    use glam::DVec3;
    let (ctx, messages) = common::validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut rep = Report::default();
    let mut g = Gen(0x5ca1_ab1e);
    let mut hits = 0;
    for (name, _, make) in builtin::BUILTINS {
        for (label, scale, offset) in [
            ("", 1.0f32, Vec3::ZERO),
            (" far", 1e3, Vec3::new(1e4, -2e4, 3e4)),
            (" small", 1e-3, Vec3::new(-1e-2, 0.0, 2e-2)),
        ] {
            let scene = make().transformed(scale, offset);
            let flat = FlatScene::from_scene(&scene).unwrap();
            let s = RenderSettings {
                width: 64,
                height: 48,
                ..Default::default()
            };
            let pc = frame_constants(&flat, &s).unwrap();
            let ortho = flat.camera.ortho_half_height.is_some();
            let rays: Vec<Ray> = (0..3000)
                .map(|_| {
                    let ij = Vec2::new(g.range(0.0, 64.0), g.range(0.0, 48.0));
                    let (o, d) = camera_ray(&pc, ortho, ij);
                    Ray {
                        o: o.as_dvec3(),
                        d: d.as_dvec3(),
                        tmax: f64::MAX,
                        any_hit: false,
                        spawn: true,
                    }
                })
                .collect();
            let on_gpu = Gpu(&gpu).trace(&flat, &pc, &rays);
            let on_cpu = CpuF32.trace(&flat, &pc, &rays);
            for (r, (gh, ch)) in rays.iter().zip(on_gpu.iter().zip(&on_cpu)) {
                let what = || format!("{name}{label}: ray {:?} {:?}", r.o, r.d);
                let key = |f: &Option<ashray::stability::rays::Found>| {
                    f.map(|f| (f.index, (f.t as f32).to_bits()))
                };
                rep.check_eq("surface_point hit (index, t)", key(gh), key(ch), &what);
                let (Some(gh), Some(ch)) = (gh, ch) else {
                    continue;
                };
                hits += 1;
                let scale = ch.spawn.abs().max_element() as f32;
                let bound = Bound {
                    ulps: 8,
                    abs: 2.0 * 2.0 * EPS * scale,
                };
                let f = |v: DVec3| v.as_vec3().to_array();
                rep.check(
                    "surface_point spawn point",
                    bound,
                    &f(gh.spawn),
                    &f(ch.spawn),
                    &what,
                );
                let nb = Bound {
                    ulps: 8,
                    abs: 8.0 * EPS,
                };
                rep.check(
                    "surface_point normal",
                    nb,
                    &f(gh.normal),
                    &f(ch.normal),
                    &what,
                );
            }
        }
    }
    assert!(hits > 20_000, "only {hits} rays hit anything");
    drop(gpu);
    common::assert_clean(&messages);
    rep.finish();
}
