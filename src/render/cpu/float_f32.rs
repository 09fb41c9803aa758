//! The CPU reference in single precision: exactly the shader's arithmetic (the oracle
//! of the GPU tests). The generic files of this folder read `R`, `V3` and the
//! precision-specific constants from here; `float_f64.rs` is their double-precision twin.
pub use glam::Vec2 as V2;
pub use glam::Vec3 as V3;
/// Four lanes, and four of them as a matrix (to transpose rows into lanes).
pub use glam::{Mat4 as M4, Vec4 as V4};
pub const PI: R = std::f32::consts::PI;
pub type R = f32;

/// "No limit" distance, the shader's `INF` (FLT_MAX).
pub const INF: R = f32::MAX;

/// `1 + 2γ₃` rounded up, `γₙ = nε/(1 − nε)`, `ε = 2⁻²⁴` (Ize 2013; see `intersect.glsl`).
pub const ROBUST_EXIT: R = 1.000_000_4;

/// The largest value below 1.
pub const ONE_MINUS_EPS: R = 0.999_999_94;

/// A scene value (stored as f32) in this precision.
#[inline]
pub fn v3(a: [f32; 3]) -> V3 {
    V3::from_array(a)
}

/// A value given in f64 (a test ray) in this precision: rounded to f32.
#[inline]
pub fn from_f64(v: glam::DVec3) -> V3 {
    v.as_vec3()
}

/// To f64 (exact).
#[inline]
pub fn to_f64(v: V3) -> glam::DVec3 {
    v.as_dvec3()
}
