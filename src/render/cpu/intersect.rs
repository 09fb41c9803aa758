//! Ray-primitive intersections, line by line the same as `shaders/lib/intersect.glsl`
//! (see the comments there for the derivations and the choices made).
use glam::{BVec3, IVec3, Vec3};

/// "No limit" distance, the same value as the shader's `INF` (FLT_MAX).
pub const INF: f32 = f32::MAX;

/// Möller–Trumbore in the seed's form. Returns `(t, u, v)` for `0 < t < tmax`.
#[inline]
pub fn triangle(o: Vec3, d: Vec3, a: Vec3, b: Vec3, c: Vec3, tmax: f32) -> Option<(f32, f32, f32)> {
    let ab = b - a;
    let ac = c - a;
    let ap = o - a;
    let f = d.cross(ac);
    let g = ap.cross(ab);
    let det = f.dot(ab);
    if det == 0.0 {
        return None;
    }
    let inv_det = 1.0 / det;
    let t = g.dot(ac) * inv_det;
    let u = f.dot(ap) * inv_det;
    let v = g.dot(d) * inv_det;
    (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < tmax).then_some((t, u, v))
}

/// Sphere with the cancellation-free discriminant and roots (Haines et al. 2019).
#[inline]
pub fn sphere(o: Vec3, d: Vec3, center: Vec3, radius: f32, tmax: f32) -> Option<f32> {
    let f = o - center;
    let a = d.dot(d);
    let b = f.dot(d);
    let c = f.dot(f) - radius * radius;
    let l = f - (b / a) * d;
    let disc = a * (radius * radius - l.dot(l));
    if disc < 0.0 {
        return None;
    }
    let q = -b - if b >= 0.0 { 1.0 } else { -1.0 } * disc.sqrt();
    if q == 0.0 {
        return None;
    }
    let t0 = c / q;
    let t1 = q / a;
    let (near, far) = (t0.min(t1), t0.max(t1));
    if near > 0.0 && near < tmax {
        Some(near)
    } else if far > 0.0 && far < tmax {
        Some(far)
    } else {
        None
    }
}

/// Plane `⟨n,x⟩ = offset`.
#[inline]
pub fn plane(o: Vec3, d: Vec3, n: Vec3, offset: f32, tmax: f32) -> Option<f32> {
    let denom = n.dot(d);
    if denom == 0.0 {
        return None;
    }
    let t = (offset - n.dot(o)) / denom;
    (t > 0.0 && t < tmax).then_some(t)
}

/// `1/d` with components of magnitude below 2^-80 replaced by ±2^-80 (sign kept).
#[inline]
pub fn safe_inverse(d: Vec3) -> Vec3 {
    let tiny = f32::from_bits(0x1780_0000); // 2^-80
    let fix = |x: f32| {
        if x.abs() < tiny {
            f32::from_bits((x.to_bits() & 0x8000_0000) | 0x1780_0000)
        } else {
            x
        }
    };
    Vec3::ONE / Vec3::new(fix(d.x), fix(d.y), fix(d.z))
}

/// Axes along which the ray is parallel (below the 2^-80 of [`safe_inverse`]).
#[inline]
pub fn parallel_axes(d: Vec3) -> BVec3 {
    d.abs().cmplt(Vec3::splat(f32::from_bits(0x1780_0000)))
}

/// Slab test; returns the entry distance (clamped at 0) on a hit. Parallel axes follow
/// the seed's inclusive rule (see `intersect.glsl`).
#[inline]
pub fn aabb(
    bmin: Vec3,
    bmax: Vec3,
    o: Vec3,
    inv_d: Vec3,
    parallel: BVec3,
    tmax: f32,
) -> Option<f32> {
    let t1 = (bmin - o) * inv_d;
    let t2 = (bmax - o) * inv_d;
    let inside = parallel & o.cmpge(bmin) & o.cmple(bmax);
    let lo = Vec3::select(inside, Vec3::splat(-INF), t1.min(t2));
    let hi = Vec3::select(inside, Vec3::splat(INF), t1.max(t2));
    let tnear = lo.x.max(lo.y).max(lo.z.max(0.0));
    let tfar = hi.x.min(hi.y).min(hi.z.min(tmax));
    (tnear <= tfar).then_some(tnear)
}

/// Wächter & Binder's ulp-based ray origin offset (see `intersect.glsl`).
#[inline]
pub fn offset_ray(p: Vec3, n: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let of_i = IVec3::new(
        (INT_SCALE * n.x) as i32,
        (INT_SCALE * n.y) as i32,
        (INT_SCALE * n.z) as i32,
    );
    let bump = |p: f32, o: i32, n: f32| {
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            let o = if p < 0.0 { -o } else { o };
            f32::from_bits((p.to_bits() as i32).wrapping_add(o) as u32)
        }
    };
    Vec3::new(
        bump(p.x, of_i.x, n.x),
        bump(p.y, of_i.y, n.y),
        bump(p.z, of_i.z, n.z),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: Vec3 = Vec3::new(0.0, 0.0, 0.0);
    const B: Vec3 = Vec3::new(1.0, 0.0, 0.0);
    const C: Vec3 = Vec3::new(0.0, 1.0, 0.0);

    #[test]
    fn triangle_hit_miss_edge_parallel_behind() {
        let d = Vec3::new(0.0, 0.0, -1.0);
        let (t, u, v) = triangle(Vec3::new(0.25, 0.25, 2.0), d, A, B, C, f32::MAX).unwrap();
        assert!((t - 2.0).abs() < 1e-6 && (u - 0.25).abs() < 1e-6 && (v - 0.25).abs() < 1e-6);
        // Miss outside the u+v ≤ 1 edge.
        assert!(triangle(Vec3::new(0.8, 0.8, 2.0), d, A, B, C, f32::MAX).is_none());
        // Exactly on the edge u = 0 (x = 0): inclusive.
        assert!(triangle(Vec3::new(0.0, 0.5, 2.0), d, A, B, C, f32::MAX).is_some());
        // Parallel to the triangle's plane: det = 0.
        assert!(triangle(Vec3::new(0.2, 0.2, 0.0), Vec3::X, A, B, C, f32::MAX).is_none());
        // Behind the origin.
        assert!(triangle(Vec3::new(0.25, 0.25, -2.0), d, A, B, C, f32::MAX).is_none());
        // Beyond tmax.
        assert!(triangle(Vec3::new(0.25, 0.25, 2.0), d, A, B, C, 1.5).is_none());
        // Hit point = (1−u−v)a + u b + v c.
        let o = Vec3::new(0.1, 0.6, 3.0);
        let (t, u, v) = triangle(o, d, A, B, C, f32::MAX).unwrap();
        let p = (1.0 - u - v) * A + u * B + v * C;
        assert!((o + t * d - p).length() < 1e-6);
    }

    #[test]
    fn tiny_triangles_are_not_rejected_by_an_absolute_epsilon() {
        let s = 1e-4; // det ~ 1e-8: an absolute |det| < 1e-6 cut would miss it
        let t = triangle(
            Vec3::new(0.2 * s, 0.2 * s, 1.0),
            -Vec3::Z,
            A * s,
            B * s,
            C * s,
            f32::MAX,
        );
        assert!(t.is_some());
    }

    #[test]
    fn sphere_hit_miss_tangent_inside_behind() {
        let c = Vec3::new(0.0, 0.0, -5.0);
        let t = sphere(Vec3::ZERO, -Vec3::Z, c, 1.0, f32::MAX).unwrap();
        assert!((t - 4.0).abs() < 1e-6);
        assert!(sphere(Vec3::new(2.0, 0.0, 0.0), -Vec3::Z, c, 1.0, f32::MAX).is_none());
        // Tangent: discriminant 0 gives the touching point.
        let t = sphere(Vec3::new(1.0, 0.0, 0.0), -Vec3::Z, c, 1.0, f32::MAX).unwrap();
        assert!((t - 5.0).abs() < 1e-3);
        // From inside: the far root.
        let t = sphere(c, -Vec3::Z, c, 1.0, f32::MAX).unwrap();
        assert!((t - 1.0).abs() < 1e-6);
        // Behind.
        assert!(sphere(Vec3::ZERO, Vec3::Z, c, 1.0, f32::MAX).is_none());
        // Unnormalised direction: t is in units of d.
        let t = sphere(Vec3::ZERO, -2.0 * Vec3::Z, c, 1.0, f32::MAX).unwrap();
        assert!((t - 2.0).abs() < 1e-6);
    }

    #[test]
    fn sphere_far_away_and_huge_stays_accurate() {
        // Radius 1e6 "ground" sphere just below the camera: the textbook form loses
        // every digit here (b² and ac ~ 1e24, their difference ~ 1e12).
        let c = Vec3::new(0.0, -1e6, 0.0);
        let o = Vec3::new(0.0, 1.0, 0.0);
        let d = Vec3::new(0.0, -1.0, 0.0);
        let t = sphere(o, d, c, 1e6, f32::MAX).unwrap();
        assert!((t - 1.0).abs() < 0.07, "t = {t}");
    }

    #[test]
    fn plane_hit_parallel_behind() {
        let n = Vec3::Y;
        assert_eq!(
            plane(Vec3::new(0.0, 2.0, 0.0), -Vec3::Y, n, 0.0, f32::MAX),
            Some(2.0)
        );
        assert!(plane(Vec3::new(0.0, 2.0, 0.0), Vec3::X, n, 0.0, f32::MAX).is_none());
        assert!(plane(Vec3::new(0.0, 2.0, 0.0), Vec3::Y, n, 0.0, f32::MAX).is_none());
    }

    #[test]
    fn slab_hit_miss_axis_parallel_no_nan() {
        let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
        let o = Vec3::new(0.0, 0.0, 5.0);
        let t = aabb(
            lo,
            hi,
            o,
            safe_inverse(-Vec3::Z),
            parallel_axes(-Vec3::Z),
            f32::MAX,
        )
        .unwrap();
        assert_eq!(t, 4.0);
        assert!(aabb(
            lo,
            hi,
            o,
            safe_inverse(Vec3::Z),
            parallel_axes(Vec3::Z),
            f32::MAX
        )
        .is_none());
        // Axis-parallel ray with its origin exactly on a slab plane (x = 1), with +0 and
        // −0 direction components: 0·inf would be NaN without the safe inverse.
        for zero in [0.0f32, -0.0] {
            let d = Vec3::new(zero, zero, -1.0);
            let (inv, par) = (safe_inverse(d), parallel_axes(d));
            assert!(inv.is_finite());
            for x in [1.0, -1.0] {
                // On the max and the min face: inside the slab (inclusive, as the seed says).
                assert_eq!(
                    aabb(lo, hi, Vec3::new(x, 0.0, 5.0), inv, par, f32::MAX),
                    Some(4.0)
                );
                assert_eq!(
                    aabb(lo, hi, Vec3::new(x, x, 5.0), inv, par, f32::MAX),
                    Some(4.0)
                );
            }
            assert!(aabb(lo, hi, Vec3::new(1.5, 0.0, 5.0), inv, par, f32::MAX).is_none());
            assert!(aabb(lo, hi, Vec3::new(-1.0 - 1e-6, 0.0, 5.0), inv, par, f32::MAX).is_none());
        }
        // Origin inside: entry distance 0.
        let x = Vec3::X;
        assert_eq!(
            aabb(
                lo,
                hi,
                Vec3::ZERO,
                safe_inverse(x),
                parallel_axes(x),
                f32::MAX
            ),
            Some(0.0)
        );
    }

    #[test]
    fn offset_moves_off_the_surface_at_every_scale() {
        for scale in [1e-3f32, 1.0, 1e3, 1e6] {
            let p = Vec3::new(0.7, -0.3, 0.55) * scale;
            let n = Vec3::new(0.0, 1.0, 0.0);
            let q = offset_ray(p, n);
            assert!(q.y > p.y, "scale {scale}");
            assert_eq!((q.x, q.z), (p.x, p.z));
        }
    }
}
