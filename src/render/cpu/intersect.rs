//! Ray-primitive intersections, line by line the same as `shaders/lib/intersect.glsl`
//! (see the comments there for the derivations and the choices made).
//! Generic over the precision (`R`, `V3` from `float_f32.rs` / `float_f64.rs`).
use glam::BVec3;

pub use super::float::INF;
use super::float::{R, ROBUST_EXIT, V3};
use crate::gpu_types::WideNode;

/// γₙ = nε/(1 − nε), the bound on n roundings, for this precision's ε.
const fn gamma(n: R) -> R {
    n * (R::EPSILON / 2.0) / (1.0 - n * (R::EPSILON / 2.0))
}
pub const GAMMA_2: R = gamma(2.0) * (1.0 + R::EPSILON);
pub const GAMMA_3: R = gamma(3.0) * (1.0 + R::EPSILON);
pub const GAMMA_5: R = gamma(5.0) * (1.0 + R::EPSILON);
pub const GAMMA_7: R = gamma(7.0) * (1.0 + R::EPSILON);

/// Error-bound ray offset (pbrt-v4; see `offset_ray` in `intersect.glsl`): `p` moved
/// along `n` past its error box `err`, then rounded once more away from `p`.
#[inline]
pub fn offset_ray(p: V3, n: V3, err: V3) -> V3 {
    let d = n.abs().dot(err);
    let off = d * n;
    let mut po = p + off;
    for i in 0..3 {
        if off[i] > 0.0 {
            po[i] = po[i].next_up();
        } else if off[i] < 0.0 {
            po[i] = po[i].next_down();
        }
    }
    po
}

/// The per-ray permutation and shear of the watertight triangle test (`RayShear` in
/// `intersect.glsl`): `k = (kx, ky, kz)` with `kz` the axis of the largest component of
/// `d`, `s = (d[kx], d[ky], d[kz])` (the shear multiplied through by `d[kz]`, see
/// `intersect.glsl`).
#[derive(Clone, Copy, Debug)]
pub struct RayShear {
    pub k: [usize; 3],
    pub s: V3,
    /// `d` itself, for the plane test of `intersect_triangle`.
    pub d: V3,
}

#[inline]
pub fn ray_shear(d: V3) -> RayShear {
    let ad = d.abs();
    let kz = if ad.x > ad.y {
        if ad.x > ad.z {
            0
        } else {
            2
        }
    } else if ad.y > ad.z {
        1
    } else {
        2
    };
    let mut kx = if kz == 2 { 0 } else { kz + 1 };
    let mut ky = if kx == 2 { 0 } else { kx + 1 };
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    RayShear {
        k: [kx, ky, kz],
        s: V3::new(d[kx], d[ky], d[kz]),
        d,
    }
}

/// Watertight ray/triangle test (Woop, Benthin & Wald 2013; see `intersect.glsl` for why
/// it replaces the textbook Möller–Trumbore test). Returns `(t, u, v)` for `0 < t < tmax`, `u`
/// and `v` the barycentric weights of `b` and `c`.
// Always inlined: out of line, the caller copied each vertex to the stack as an 8- and
// a 4-byte store and this function read it back as a 4- and an 8-byte load, which
// straddles both stores and cannot be forwarded (a store-forwarding stall per vertex);
// inlined, the vertices are read straight from the primitive. About 6 % of the traversal.
#[inline(always)]
pub fn triangle_sheared(o: V3, r: &RayShear, a: V3, b: V3, c: V3, tmax: R) -> Option<(R, R, R)> {
    let [kx, ky, kz] = r.k;
    let (pa, pb, pc) = (a - o, b - o, c - o);
    let ax = pa[kx] * r.s.z - r.s.x * pa[kz];
    let ay = pa[ky] * r.s.z - r.s.y * pa[kz];
    let bx = pb[kx] * r.s.z - r.s.x * pb[kz];
    let by = pb[ky] * r.s.z - r.s.y * pb[kz];
    let cx = pc[kx] * r.s.z - r.s.x * pc[kz];
    let cy = pc[ky] * r.s.z - r.s.y * pc[kz];
    let eu = cx * by - cy * bx;
    let ev = ax * cy - ay * cx;
    let ew = bx * ay - by * ax;
    // The edge test of intersect.glsl, with `|` and `&` where the shader has `||` and
    // `&&`: the same value, decided by one branch instead of up to six (the ray misses
    // most triangles it tests, so the sign tests are hard to predict).
    let negative = (eu < 0.0) | (ev < 0.0) | (ew < 0.0);
    let positive = (eu > 0.0) | (ev > 0.0) | (ew > 0.0);
    if negative & positive {
        return None;
    }
    let det = eu + ev + ew;
    if det == 0.0 {
        return None;
    }
    let tt = eu * pa[kz] + ev * pb[kz] + ew * pc[kz];
    let inv_det = 1.0 / det;
    let t = tt / (det * r.s.z);
    if !(t > 0.0 && t < tmax) {
        return None;
    }
    // pbrt-v4's bound on the rounding of t (see `intersect.glsl`).
    let max3 = |a: R, b: R, c: R| a.abs().max(b.abs()).max(c.abs());
    let max_z = max3(pa[kz], pb[kz], pc[kz]);
    let (max_x, max_y) = (max3(ax, bx, cx), max3(ay, by, cy));
    let shear_x = r.s.z.abs() * max3(pa[kx], pb[kx], pc[kx]) + r.s.x.abs() * max_z;
    let shear_y = r.s.z.abs() * max3(pa[ky], pb[ky], pc[ky]) + r.s.y.abs() * max_z;
    let (delta_x, delta_y, delta_z) = (GAMMA_5 * shear_x, GAMMA_5 * shear_y, GAMMA_3 * max_z);
    let delta_e = 2.0 * (GAMMA_2 * max_x * max_y + delta_y * max_x + delta_x * max_y);
    let max_e = max3(eu, ev, ew);
    let delta_t = 3.0
        * (GAMMA_3 * max_e * max_z + delta_e * max_z + delta_z * max_e)
        * (inv_det / r.s.z).abs();
    let hit = Some((t, ev * inv_det, ew * inv_det));
    if t > delta_t {
        return hit;
    }
    // Before rejecting, the plane's own, tighter, bound (see `intersect.glsl`).
    let (e1, e2) = (pb - pa, pc - pa);
    let n = e1.cross(e2);
    let (a1, a2) = (e1.abs(), e2.abs());
    let n_abs = V3::new(
        a1.y * a2.z + a1.z * a2.y,
        a1.z * a2.x + a1.x * a2.z,
        a1.x * a2.y + a1.y * a2.x,
    );
    let nd = n.dot(r.d);
    let tp = n.dot(pa) / nd;
    let err_num = GAMMA_7 * (n_abs + n.abs()).dot(pa.abs());
    let err_nd = GAMMA_7 * (n_abs + n.abs()).dot(r.d.abs());
    if tp > (err_num + tp.abs() * err_nd) / nd.abs() {
        hit
    } else {
        None
    }
}

/// The shears of a packet's rays as [`triangle_sheared_lanes`] reads them, where all
/// share one axis permutation `k` ([`RayShear::k`]): each shear's `s.x`, `s.y` and `s.z`,
/// one array per coordinate, one ray to a lane.
pub struct ShearedLanes<const N: usize> {
    pub k: [usize; 3],
    pub s: [[R; N]; 3],
}

impl<const N: usize> ShearedLanes<N> {
    /// The lanes of the shears `r`, where all share one permutation.
    #[inline(always)]
    pub fn of(r: &[RayShear; N]) -> Option<Self> {
        let k = r[0].k;
        r.iter().all(|r| r.k == k).then(|| ShearedLanes {
            k,
            s: std::array::from_fn(|a| std::array::from_fn(|l| r[l].s[a])),
        })
    }
}

/// [`triangle_sheared`] on one triangle for the `N` rays of origins `o` (their `x`, `y`
/// and `z` lanes) and shears `rays`, lane by lane with its
/// very arithmetic (so each lane's `t`, `u`, `v` are its bits). Returns `(t, u, v)` and
/// two masks (bit `l` for lane `l`): the lanes where the triangle is surely hit before
/// `tmax`, and those where the hit lies within `t`'s rounding bound, which
/// [`triangle_sheared`] settles by a second test (the caller calls it for those lanes;
/// they are rare, mostly rays that leave a surface and meet it again at once). The
/// packets of `packet.rs` use it; the shader has no counterpart, as one invocation
/// traces one ray.
// Always inlined, into the packet loop, whose lanes are then SIMD lanes.
#[inline(always)]
pub fn triangle_sheared_lanes<const N: usize>(
    o: &[[R; N]; 3],
    rays: &ShearedLanes<N>,
    a: V3,
    b: V3,
    c: V3,
    tmax: &[R; N],
) -> ([[R; N]; 3], u32, u32) {
    let [kx, ky, kz] = rays.k;
    let (ox, oy, oz) = (&o[kx], &o[ky], &o[kz]);
    let (sx, sy, sz) = (&rays.s[0], &rays.s[1], &rays.s[2]);
    // Each step a loop of its own over the lanes, which the compiler vectorises (one
    // loop over the whole test it left scalar).
    let each = |f: &dyn Fn(usize) -> R| -> [R; N] { std::array::from_fn(f) };
    // `pa[kx]` is `a[kx] - o[kx]`: the subtraction of `a - o`, on one axis.
    let rel = |p: V3| {
        let (x, y, z) = (p[kx], p[ky], p[kz]);
        let mut d = [[0.0; N]; 3];
        for l in 0..N {
            d[0][l] = x - ox[l];
            d[1][l] = y - oy[l];
            d[2][l] = z - oz[l];
        }
        d
    };
    let (pa, pb, pc) = (rel(a), rel(b), rel(c));
    let shear = |p: &[[R; N]; 3]| {
        let mut d = [[0.0; N]; 2];
        for l in 0..N {
            d[0][l] = p[0][l] * sz[l] - sx[l] * p[2][l];
            d[1][l] = p[1][l] * sz[l] - sy[l] * p[2][l];
        }
        d
    };
    let ([ax, ay], [bx, by], [cx, cy]) = (shear(&pa), shear(&pb), shear(&pc));
    let mut eu = [0.0; N];
    let mut ev = [0.0; N];
    let mut ew = [0.0; N];
    for l in 0..N {
        eu[l] = cx[l] * by[l] - cy[l] * bx[l];
        ev[l] = ax[l] * cy[l] - ay[l] * cx[l];
        ew[l] = bx[l] * ay[l] - by[l] * ax[l];
    }
    let mut det = [0.0; N];
    let mut inv_det = [0.0; N];
    let mut t = [0.0; N];
    let mut hit = [false; N];
    for l in 0..N {
        let negative = (eu[l] < 0.0) | (ev[l] < 0.0) | (ew[l] < 0.0);
        let positive = (eu[l] > 0.0) | (ev[l] > 0.0) | (ew[l] > 0.0);
        det[l] = eu[l] + ev[l] + ew[l];
        let tt = eu[l] * pa[2][l] + ev[l] * pb[2][l] + ew[l] * pc[2][l];
        inv_det[l] = 1.0 / det[l];
        t[l] = tt / (det[l] * sz[l]);
        hit[l] = !(negative & positive) & (det[l] != 0.0) & (t[l] > 0.0) & (t[l] < tmax[l]);
    }
    // Most tests miss every lane: then the bound is not needed.
    if !hit.iter().any(|&h| h) {
        return ([[0.0; N]; 3], 0, 0);
    }
    // pbrt-v4's bound on the rounding of t, as `triangle_sheared` computes it.
    let max3 = |a: R, b: R, c: R| a.abs().max(b.abs()).max(c.abs());
    let max_z = each(&|l| max3(pa[2][l], pb[2][l], pc[2][l]));
    let mut sure = [false; N];
    let mut unsure = [false; N];
    for l in 0..N {
        let (max_x, max_y) = (max3(ax[l], bx[l], cx[l]), max3(ay[l], by[l], cy[l]));
        let shear_x = sz[l].abs() * max3(pa[0][l], pb[0][l], pc[0][l]) + sx[l].abs() * max_z[l];
        let shear_y = sz[l].abs() * max3(pa[1][l], pb[1][l], pc[1][l]) + sy[l].abs() * max_z[l];
        let (delta_x, delta_y, delta_z) =
            (GAMMA_5 * shear_x, GAMMA_5 * shear_y, GAMMA_3 * max_z[l]);
        let delta_e = 2.0 * (GAMMA_2 * max_x * max_y + delta_y * max_x + delta_x * max_y);
        let max_e = max3(eu[l], ev[l], ew[l]);
        let delta_t = 3.0
            * (GAMMA_3 * max_e * max_z[l] + delta_e * max_z[l] + delta_z * max_e)
            * (inv_det[l] / sz[l]).abs();
        // `delta_t` may be NaN (a lane that misses); `t > delta_t` is then false.
        let beyond = t[l] > delta_t;
        sure[l] = hit[l] & beyond;
        unsure[l] = hit[l] & !beyond;
    }
    let out = [
        t,
        each(&|l| ev[l] * inv_det[l]),
        each(&|l| ew[l] * inv_det[l]),
    ];
    let mask = |m: [bool; N]| (0..N).fold(0u32, |acc, l| acc | (m[l] as u32) << l);
    (out, mask(sure), mask(unsure))
}

/// [`triangle_sheared`] for a single ray.
#[inline]
pub fn triangle(o: V3, d: V3, a: V3, b: V3, c: V3, tmax: R) -> Option<(R, R, R)> {
    triangle_sheared(o, &ray_shear(d), a, b, c, tmax)
}

/// Sphere with the cancellation-free discriminant and roots (Haines et al. 2019).
#[inline]
pub fn sphere(o: V3, d: V3, center: V3, radius: R, tmax: R) -> Option<R> {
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
    // Each root with its rounding error; a root within it of 0 is not trusted (see
    // `intersect.glsl`).
    let t0 = c / q;
    let t1 = q / a;
    let e0 = GAMMA_7 * ((f.dot(f) + radius * radius) / q.abs() + t0.abs());
    let e1 = GAMMA_7 * t1.abs();
    let ((near, en), (far, ef)) = if t0 <= t1 {
        ((t0, e0), (t1, e1))
    } else {
        ((t1, e1), (t0, e0))
    };
    if near > en && near < tmax {
        Some(near)
    } else if far > ef && far < tmax {
        Some(far)
    } else {
        None
    }
}

/// Plane `⟨n,x⟩ = offset`.
#[inline]
pub fn plane(o: V3, d: V3, n: V3, offset: R, tmax: R) -> Option<R> {
    let denom = n.dot(d);
    if denom == 0.0 {
        return None;
    }
    let t = (offset - n.dot(o)) / denom;
    (t > 0.0 && t < tmax).then_some(t)
}

/// 2⁻⁸⁰, exact in both precisions (the literal is the exact decimal of 2⁻⁸⁰ in f64).
#[allow(clippy::excessive_precision)]
pub const TINY: R = 8.271_806_125_530_277e-25;

/// `1/d` with components of magnitude below 2^-80 replaced by ±2^-80 (sign kept).
#[inline]
pub fn safe_inverse(d: V3) -> V3 {
    let fix = |x: R| if x.abs() < TINY { TINY.copysign(x) } else { x };
    V3::ONE / V3::new(fix(d.x), fix(d.y), fix(d.z))
}

/// Axes along which the ray is parallel (below the 2^-80 of [`safe_inverse`]).
#[inline]
pub fn parallel_axes(d: V3) -> BVec3 {
    d.abs().cmplt(V3::splat(TINY))
}

/// Slab test; returns the entry distance (clamped at 0) on a hit. Parallel axes follow
/// the inclusive rule (see `intersect.glsl`).
#[inline]
pub fn aabb(bmin: V3, bmax: V3, o: V3, inv_d: V3, parallel: BVec3, tmax: R) -> Option<R> {
    let t1 = (bmin - o) * inv_d;
    let t2 = (bmax - o) * inv_d;
    let inside = parallel & o.cmpge(bmin) & o.cmple(bmax);
    let lo = V3::select(inside, V3::splat(-INF), t1.min(t2));
    let hi = V3::select(inside, V3::splat(INF), t1.max(t2));
    let tnear = lo.x.max(lo.y).max(lo.z.max(0.0));
    // Ize's robust exit distance (see `intersect.glsl`).
    let tfar = (hi.x.min(hi.y).min(hi.z) * ROBUST_EXIT).min(tmax);
    (tnear <= tfar).then_some(tnear)
}

/// The slab test of [`aabb`] on the four child boxes of a wide node, lane by lane with
/// the same arithmetic (so each lane's result is [`aabb`]'s): the entry distances, and
/// which boxes the ray enters before `tmax`. Fixed-size lanes without branches, which
/// the compiler turns into SIMD (one instruction per slab and axis for four boxes).
// Always inlined: called out of line, its two arrays come back through memory.
#[inline(always)]
pub fn aabb4(n: &WideNode, o: V3, inv_d: V3, parallel: BVec3, tmax: R) -> ([R; 4], [bool; 4]) {
    let mut tnear = [0.0 as R; 4];
    let mut entered = [false; 4];
    // Plain compare-and-select minima: no operand here is NaN (the bounds are finite or
    // +∞ and 1/d is finite and non-zero), so these equal `min`/`max`, without the NaN
    // handling that would cost three instructions per lane.
    let min = |a: R, b: R| if a < b { a } else { b };
    let max = |a: R, b: R| if a > b { a } else { b };
    let slab = |lo: R, hi: R, o: R, inv: R, par: bool| {
        let (t1, t2) = ((lo - o) * inv, (hi - o) * inv);
        let inside = par & (o >= lo) & (o <= hi);
        let near = if inside { -INF } else { min(t1, t2) };
        let far = if inside { INF } else { max(t1, t2) };
        (near, far)
    };
    if !parallel.any() {
        // No parallel axis (almost every ray): `inside` is false on every slab, and the
        // selects drop out. The same values as the general loop below.
        for k in 0..4 {
            let x = (
                (n.min_x[k] as R - o.x) * inv_d.x,
                (n.max_x[k] as R - o.x) * inv_d.x,
            );
            let y = (
                (n.min_y[k] as R - o.y) * inv_d.y,
                (n.max_y[k] as R - o.y) * inv_d.y,
            );
            let z = (
                (n.min_z[k] as R - o.z) * inv_d.z,
                (n.max_z[k] as R - o.z) * inv_d.z,
            );
            let near = max(max(min(x.0, x.1), min(y.0, y.1)), max(min(z.0, z.1), 0.0));
            let far = min(
                min(min(max(x.0, x.1), max(y.0, y.1)), max(z.0, z.1)) * ROBUST_EXIT,
                tmax,
            );
            tnear[k] = near;
            entered[k] = near <= far;
        }
        return (tnear, entered);
    }
    for k in 0..4 {
        let (nx, fx) = slab(n.min_x[k] as R, n.max_x[k] as R, o.x, inv_d.x, parallel.x);
        let (ny, fy) = slab(n.min_y[k] as R, n.max_y[k] as R, o.y, inv_d.y, parallel.y);
        let (nz, fz) = slab(n.min_z[k] as R, n.max_z[k] as R, o.z, inv_d.z, parallel.z);
        let near = max(max(nx, ny), max(nz, 0.0));
        let far = min(min(min(fx, fy), fz) * ROBUST_EXIT, tmax);
        tnear[k] = near;
        entered[k] = near <= far;
    }
    (tnear, entered)
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: V3 = V3::new(0.0, 0.0, 0.0);
    const B: V3 = V3::new(1.0, 0.0, 0.0);
    const C: V3 = V3::new(0.0, 1.0, 0.0);

    #[test]
    fn triangle_hit_miss_edge_parallel_behind() {
        let d = V3::new(0.0, 0.0, -1.0);
        let (t, u, v) = triangle(V3::new(0.25, 0.25, 2.0), d, A, B, C, INF).unwrap();
        assert!((t - 2.0).abs() < 1e-6 && (u - 0.25).abs() < 1e-6 && (v - 0.25).abs() < 1e-6);
        // Miss outside the u+v ≤ 1 edge.
        assert!(triangle(V3::new(0.8, 0.8, 2.0), d, A, B, C, INF).is_none());
        // Exactly on the edge u = 0 (x = 0): inclusive.
        assert!(triangle(V3::new(0.0, 0.5, 2.0), d, A, B, C, INF).is_some());
        // Parallel to the triangle's plane: det = 0.
        assert!(triangle(V3::new(0.2, 0.2, 0.0), V3::X, A, B, C, INF).is_none());
        // Behind the origin.
        assert!(triangle(V3::new(0.25, 0.25, -2.0), d, A, B, C, INF).is_none());
        // Beyond tmax.
        assert!(triangle(V3::new(0.25, 0.25, 2.0), d, A, B, C, 1.5).is_none());
        // Hit point = (1−u−v)a + u b + v c.
        let o = V3::new(0.1, 0.6, 3.0);
        let (t, u, v) = triangle(o, d, A, B, C, INF).unwrap();
        let p = (1.0 - u - v) * A + u * B + v * C;
        assert!((o + t * d - p).length() < 1e-6);
    }

    #[test]
    fn tiny_triangles_are_not_rejected_by_an_absolute_epsilon() {
        let s = 1e-4; // det ~ 1e-8: an absolute |det| < 1e-6 cut would miss it
        let t = triangle(
            V3::new(0.2 * s, 0.2 * s, 1.0),
            -V3::Z,
            A * s,
            B * s,
            C * s,
            INF,
        );
        assert!(t.is_some());
    }

    /// The triangle test on eight lanes is the lone ray's, bit for bit, lane by lane: a
    /// lane reported surely hit has the lone test's `t`, `u` and `v`; a lane reported
    /// neither surely nor possibly hit is missed by the lone test. Over random triangles,
    /// large and tiny, and rays that share one axis permutation, from afar, from points
    /// just off the triangle's plane (where the hit lies within `t`'s rounding bound and
    /// the lone test settles it by its second test) and with short `tmax`.
    #[test]
    fn triangle_lanes_are_the_lone_test_bit_for_bit() {
        const N: usize = 8;
        let (mut sure_hits, mut unsure_hits, mut misses) = (0, 0, 0);
        for i in 0..4000u32 {
            let r = |d: u32| crate::rng::random(23, i, 0, d) as R;
            let v = |d: u32| V3::new(r(d), r(d + 1), r(d + 2)) - 0.5;
            let scale = if i % 3 == 0 { 1e-3 } else { 4.0 };
            let (a, b, c) = (v(0) * scale, v(3) * scale, v(6) * scale);
            // Directions around one axis and sign, so that the rays share `k` mostly.
            let axis = (i % 3) as usize;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            let (o, dirs): ([V3; N], [V3; N]) = {
                let mut o = [V3::ZERO; N];
                let mut d = [V3::ZERO; N];
                for l in 0..N {
                    let q = 20 + 10 * l as u32;
                    let mut dir = v(q) * 0.8;
                    dir[axis] = sign;
                    d[l] = dir.normalize();
                    let on = a + (b - a) * r(q + 3) + (c - a) * r(q + 4) * (1.0 - r(q + 3));
                    o[l] = match (i / 4) % 3 {
                        // From afar, towards the triangle or beside it.
                        0 | 1 => on + v(q + 5) * scale * 0.5 - d[l] * 3.0 * scale,
                        // Just off the plane, on either side.
                        _ => {
                            on + (b - a).cross(c - a).normalize()
                                * (r(q + 6) - 0.5)
                                * (R::EPSILON * 8.0)
                                * scale
                        }
                    };
                }
                (o, d)
            };
            let shear: [RayShear; N] = std::array::from_fn(|l| ray_shear(dirs[l]));
            let Some(lanes) = ShearedLanes::of(&shear) else {
                continue;
            };
            let o_lanes: [[R; N]; 3] = std::array::from_fn(|a| std::array::from_fn(|l| o[l][a]));
            let tmax: [R; N] = std::array::from_fn(|l| match (i + l as u32) % 5 {
                0 => r(90) * 3.0 * scale,
                _ => INF,
            });
            let ([t, u, w], sure, unsure) =
                triangle_sheared_lanes(&o_lanes, &lanes, a, b, c, &tmax);
            assert_eq!(sure & unsure, 0);
            for l in 0..N {
                let alone = triangle_sheared(o[l], &shear[l], a, b, c, tmax[l]);
                if sure >> l & 1 == 1 {
                    let (ta, ua, va) = alone.expect("a sure hit is the lone test's hit");
                    let bits = |x: R| x.to_bits();
                    assert_eq!(
                        [bits(t[l]), bits(u[l]), bits(w[l])],
                        [bits(ta), bits(ua), bits(va)]
                    );
                    sure_hits += 1;
                } else if unsure >> l & 1 == 1 {
                    unsure_hits += 1;
                } else {
                    assert!(alone.is_none(), "ray {i} lane {l}: {alone:?} missed");
                    misses += 1;
                }
            }
        }
        assert!(
            sure_hits > 1000 && unsure_hits > 100 && misses > 1000,
            "{sure_hits} {unsure_hits} {misses}"
        );
    }

    #[test]
    fn sphere_hit_miss_tangent_inside_behind() {
        let c = V3::new(0.0, 0.0, -5.0);
        let t = sphere(V3::ZERO, -V3::Z, c, 1.0, INF).unwrap();
        assert!((t - 4.0).abs() < 1e-6);
        assert!(sphere(V3::new(2.0, 0.0, 0.0), -V3::Z, c, 1.0, INF).is_none());
        // Tangent: discriminant 0 gives the touching point.
        let t = sphere(V3::new(1.0, 0.0, 0.0), -V3::Z, c, 1.0, INF).unwrap();
        assert!((t - 5.0).abs() < 1e-3);
        // From inside: the far root.
        let t = sphere(c, -V3::Z, c, 1.0, INF).unwrap();
        assert!((t - 1.0).abs() < 1e-6);
        // Behind.
        assert!(sphere(V3::ZERO, V3::Z, c, 1.0, INF).is_none());
        // Unnormalised direction: t is in units of d.
        let t = sphere(V3::ZERO, -2.0 * V3::Z, c, 1.0, INF).unwrap();
        assert!((t - 2.0).abs() < 1e-6);
    }

    #[test]
    fn sphere_far_away_and_huge_stays_accurate() {
        // Radius 1e6 "ground" sphere just below the camera: the textbook form loses
        // every digit here (b² and ac ~ 1e24, their difference ~ 1e12).
        let c = V3::new(0.0, -1e6, 0.0);
        let o = V3::new(0.0, 1.0, 0.0);
        let d = V3::new(0.0, -1.0, 0.0);
        let t = sphere(o, d, c, 1e6, INF).unwrap();
        assert!((t - 1.0).abs() < 0.07, "t = {t}");
    }

    #[test]
    fn plane_hit_parallel_behind() {
        let n = V3::Y;
        assert_eq!(
            plane(V3::new(0.0, 2.0, 0.0), -V3::Y, n, 0.0, INF),
            Some(2.0)
        );
        assert!(plane(V3::new(0.0, 2.0, 0.0), V3::X, n, 0.0, INF).is_none());
        assert!(plane(V3::new(0.0, 2.0, 0.0), V3::Y, n, 0.0, INF).is_none());
    }

    #[test]
    fn slab_hit_miss_axis_parallel_no_nan() {
        let (lo, hi) = (V3::splat(-1.0), V3::splat(1.0));
        let o = V3::new(0.0, 0.0, 5.0);
        let t = aabb(lo, hi, o, safe_inverse(-V3::Z), parallel_axes(-V3::Z), INF).unwrap();
        assert_eq!(t, 4.0);
        assert!(aabb(lo, hi, o, safe_inverse(V3::Z), parallel_axes(V3::Z), INF).is_none());
        // Axis-parallel ray with its origin exactly on a slab plane (x = 1), with +0 and
        // −0 direction components: 0·inf would be NaN without the safe inverse.
        for zero in [0.0 as R, -0.0] {
            let d = V3::new(zero, zero, -1.0);
            let (inv, par) = (safe_inverse(d), parallel_axes(d));
            assert!(inv.is_finite());
            for x in [1.0, -1.0] {
                // On the max and the min face: inside the slab (inclusive: a ray along a face is not lost).
                assert_eq!(aabb(lo, hi, V3::new(x, 0.0, 5.0), inv, par, INF), Some(4.0));
                assert_eq!(aabb(lo, hi, V3::new(x, x, 5.0), inv, par, INF), Some(4.0));
            }
            assert!(aabb(lo, hi, V3::new(1.5, 0.0, 5.0), inv, par, INF).is_none());
            assert!(aabb(lo, hi, V3::new(-1.0 - 1e-6, 0.0, 5.0), inv, par, INF).is_none());
        }
        // Origin inside: entry distance 0.
        let x = V3::X;
        assert_eq!(
            aabb(lo, hi, V3::ZERO, safe_inverse(x), parallel_axes(x), INF),
            Some(0.0)
        );
    }

    #[test]
    fn offset_clears_the_error_box_at_every_scale() {
        for scale in [1e-4 as R, 1e-3, 1.0, 1e3, 1e6] {
            let p = V3::new(0.7, -0.3, 0.55) * scale;
            let err = GAMMA_7 * p.abs();
            // Along an axis: past the error box, the other coordinates untouched.
            let q = offset_ray(p, V3::Y, err);
            assert!(q.y > p.y + err.y, "scale {scale}");
            assert_eq!((q.x, q.z), (p.x, p.z));
            // Along a diagonal: the point moves by at least <|n|, err> along n.
            let n = V3::new(1.0, -1.0, 1.0).normalize();
            let q = offset_ray(p, n, err);
            assert!((q - p).dot(n) >= n.abs().dot(err), "scale {scale}");
            // And the offset is relative: tiny for a tiny scene.
            assert!((q - p).length() < 1e-5 * scale, "scale {scale}");
        }
        // An exact point is not moved (the intersection tests' bounds on t reject what
        // a ray from exactly on a surface could find at t ≈ 0).
        assert_eq!(offset_ray(V3::ONE, V3::Y, V3::ZERO), V3::ONE);
    }

    /// Each lane of the four-box test is the one-box test, and an empty slot (the box
    /// [+∞, +∞]) is entered by no ray: every octant, axis-parallel rays, origins on the
    /// slab planes, an unbounded tmax.
    #[test]
    fn four_box_lanes_are_the_one_box_test_and_empty_slots_are_never_entered() {
        let mut n = WideNode::default();
        let boxes = [
            (V3::new(-1.0, -1.0, -1.0), V3::new(1.0, 1.0, 1.0)),
            (V3::new(0.5, -2.0, 3.0), V3::new(0.5, 2.0, 4.0)), // flat in x
            (V3::new(2.0, 2.0, 2.0), V3::new(3.0, 5.0, 2.5)),
        ];
        for (k, (lo, hi)) in boxes.iter().enumerate() {
            n.min_x[k] = lo.x as f32;
            n.min_y[k] = lo.y as f32;
            n.min_z[k] = lo.z as f32;
            n.max_x[k] = hi.x as f32;
            n.max_y[k] = hi.y as f32;
            n.max_z[k] = hi.z as f32;
        }
        let (mut entered_any, mut cases) = (0, 0);
        for i in 0..4000u32 {
            let r = |d| crate::rng::random(17, i, 0, d) as R;
            let mut o = V3::new(r(0), r(1), r(2)) * 8.0 - 3.0;
            let mut d = V3::new(r(3) - 0.5, r(4) - 0.5, r(5) - 0.5);
            if i % 4 == 0 {
                // Axis-parallel, with ±0 in the other components, from a slab plane.
                let axis = (i / 4) as usize % 3;
                d = V3::splat(if i % 8 == 0 { -0.0 } else { 0.0 });
                d[axis] = if i % 3 == 0 { -1.0 } else { 1.0 };
                o[(axis + 1) % 3] = boxes[(i / 12) as usize % 3].0[(axis + 1) % 3];
            }
            let (inv, par) = (safe_inverse(d), parallel_axes(d));
            for tmax in [INF, 4.0] {
                let (t, entered) = aabb4(&n, o, inv, par, tmax);
                for (k, (lo, hi)) in boxes.iter().enumerate() {
                    let one = aabb(*lo, *hi, o, inv, par, tmax);
                    assert_eq!(one.is_some(), entered[k], "ray {i} box {k}");
                    if let Some(t1) = one {
                        assert_eq!(t1, t[k], "ray {i} box {k}");
                        entered_any += 1;
                    }
                    cases += 1;
                }
                assert!(!entered[3], "ray {i} entered the empty slot");
            }
        }
        // Both outcomes must occur often enough to mean something.
        assert!(
            entered_any > 500 && entered_any < cases - 500,
            "{entered_any}/{cases}"
        );
    }
}
