//! The CPU reference in double precision (`--cpu --f64`): the same algorithms, scene and
//! BVH as the f32 paths, as ground truth for them (issue #6). The scene's f32 values are
//! widened exactly; everything computed from them is f64.
pub use glam::DVec2 as V2;
pub use glam::DVec3 as V3;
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

#[inline]
pub fn to_f32(v: V3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// The f32 offset's rule in f64 units: 256 f64 ulps along the normal, or 2⁻⁴⁵ absolute
/// within 1/32 of the origin (the f32 constants scaled by 2⁻²⁹, the ratio of the two
/// precisions, so the offset stays the same number of ulps above the rounding error).
#[inline]
pub fn offset_ray(p: V3, n: V3) -> V3 {
    const ORIGIN: f64 = 1.0 / 32.0;
    const FLOAT_SCALE: f64 = 1.0 / 35_184_372_088_832.0; // 2^-45
    const INT_SCALE: f64 = 256.0;
    let bump = |p: f64, n: f64| {
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            let o = (INT_SCALE * n) as i64;
            let o = if p < 0.0 { -o } else { o };
            f64::from_bits((p.to_bits() as i64).wrapping_add(o) as u64)
        }
    };
    V3::new(bump(p.x, n.x), bump(p.y, n.y), bump(p.z, n.z))
}
