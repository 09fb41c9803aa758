//! The CPU reference in double precision (`--cpu --f64`): the same algorithms, scene and
//! BVH as the f32 paths, as ground truth for them (`ashray stability`). The scene's f32 values are
//! widened exactly; everything computed from them is f64.
pub use glam::DVec2 as V2;
pub use glam::DVec3 as V3;
pub use glam::{DMat4 as M4, DVec4 as V4};
pub const PI: R = std::f64::consts::PI;
pub type R = f64;

pub const INF: R = f64::MAX;

/// `1 + 2γ₃` rounded up for `ε = 2⁻⁵³`.
pub const ROBUST_EXIT: R = 1.000_000_000_000_000_7;

pub const ONE_MINUS_EPS: R = 1.0 - f64::EPSILON / 2.0;

#[inline]
pub fn v3(a: [f32; 3]) -> V3 {
    V3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

#[inline]
pub fn from_f64(v: glam::DVec3) -> V3 {
    v
}

#[inline]
pub fn to_f64(v: V3) -> glam::DVec3 {
    v
}
