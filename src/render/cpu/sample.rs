//! Importance sampling of the shading ladder's lobes, the same arithmetic as
//! `shaders/lib/sampling.glsl` (the derivations are in docs/path-tracing.md). Each
//! sampler maps two uniforms in [0, 1) to a direction `l` about the unit normal `n`,
//! and each has the matching solid-angle density, which the path tracer needs twice:
//! to weight a sample (`f·cos/pdf`) and, for multiple importance sampling, to ask how
//! likely a direction found by light sampling would have been under the BSDF.
//!
//! Half-vector samplers (Blinn-Phong, Beckmann, GGX) pick a microfacet normal `h` and
//! reflect `v` about it, `l = 2⟨v,h⟩h − v`; the density changes by the Jacobian
//! `dω_h/dω_l = 1/(4⟨v,h⟩)`. A microfacet that faces away from `v` (⟨v,h⟩ ≤ 0, which
//! Blinn-Phong's and Beckmann's samplers can draw) reflects nothing: the sampler
//! returns the zero vector, and the density, which counts only the directions
//! returned, integrates to less than 1 by that share. A direction below the surface is
//! returned as it is (the caller gives it zero weight): the density accounts for it.
use super::area::basis;
use super::brdf::{beckmann_d, ggx_d};
use super::float::PI;
use super::float::{R, V2, V3};

/// `x` in the frame (b1, b2, n) of the unit normal `n`, to world space.
fn to_world(n: V3, x: V3) -> V3 {
    let (b1, b2) = basis(n);
    x.x * b1 + x.y * b2 + x.z * n
}

/// A unit vector at polar angle θ (given by cos θ) and azimuth 2π·u about `n`.
fn around(n: V3, cos_t: R, u: R) -> V3 {
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = 2.0 * PI * u;
    to_world(n, V3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t))
}

/// `v` reflected about `h`.
fn reflect_about(v: V3, h: V3) -> V3 {
    2.0 * v.dot(h) * h - v
}

/// `v` reflected about the microfacet normal `h`, or zero where `h` faces away from `v`.
fn reflect_facet(v: V3, h: V3) -> V3 {
    if v.dot(h) > 0.0 {
        reflect_about(v, h)
    } else {
        V3::ZERO
    }
}

/// Cosine-weighted hemisphere (Malley's method): pdf `⟨n,l⟩/π`, the Lambert term's own
/// shape, so a Lambert sample's weight is the albedo.
pub fn cosine(n: V3, u: V2) -> V3 {
    around(n, (1.0 - u.x).max(0.0).sqrt(), u.y)
}

pub fn cosine_pdf(n: V3, l: V3) -> R {
    n.dot(l).max(0.0) / PI
}

/// Blinn-Phong: `h` with density `(m+1)/(2π)·⟨n,h⟩ᵐ` (cos θ_h = u^(1/(m+1))).
pub fn blinn_phong(n: V3, v: V3, m: R, u: V2) -> V3 {
    let h = around(n, u.x.powf(1.0 / (m + 1.0)), u.y);
    reflect_facet(v, h)
}

pub fn blinn_phong_pdf(n: V3, l: V3, v: V3, m: R) -> R {
    let h = (l + v).normalize_or_zero();
    let (nh, vh) = (n.dot(h), v.dot(h));
    if nh <= 0.0 || vh <= 0.0 {
        return 0.0;
    }
    (m + 1.0) / (2.0 * PI) * super::brdf::power(nh, m) / (4.0 * vh)
}

/// Phong: `l` about the mirror direction `r_v = 2⟨n,v⟩n − v` with density
/// `(e+1)/(2π)·⟨l,r_v⟩ᵉ` (the lobe `⟨v,r_l⟩ᵉ = ⟨l,r_v⟩ᵉ` itself, normalised).
pub fn phong(n: V3, v: V3, e: R, u: V2) -> V3 {
    let r = reflect_about(v, n);
    around(r, u.x.powf(1.0 / (e + 1.0)), u.y)
}

pub fn phong_pdf(n: V3, l: V3, v: V3, e: R) -> R {
    let c = l.dot(reflect_about(v, n));
    if c <= 0.0 {
        return 0.0;
    }
    (e + 1.0) / (2.0 * PI) * super::brdf::power(c, e)
}

/// Beckmann with RMS slope `m`: `h` with density `D(h)⟨n,h⟩`
/// (tan²θ_h = −m² ln(1 − u)).
pub fn beckmann(n: V3, v: V3, m: R, u: V2) -> V3 {
    let tan2 = -m * m * (1.0 - u.x).ln();
    let cos_t = 1.0 / (1.0 + tan2).sqrt();
    reflect_facet(v, around(n, cos_t, u.y))
}

pub fn beckmann_pdf(n: V3, l: V3, v: V3, m: R) -> R {
    let h = (l + v).normalize_or_zero();
    let (nh, vh) = (n.dot(h), v.dot(h));
    if nh <= 0.0 || vh <= 0.0 {
        return 0.0;
    }
    let c = n.cross(h);
    beckmann_d(nh, c.dot(c), m) * nh / (4.0 * vh)
}

/// Smith's masking G₁(v) of GGX, `2⟨n,v⟩/(⟨n,v⟩ + √(α² + (1 − α²)⟨n,v⟩²))`.
pub fn ggx_g1(nv: R, alpha: R) -> R {
    let a2 = alpha * alpha;
    2.0 * nv / (nv + (a2 + (1.0 - a2) * nv * nv).sqrt())
}

/// GGX, visible normals (Heitz 2018, "Sampling the GGX Distribution of Visible
/// Normals", JCGT 7(4)): `h` with density `G₁(v)·max(0,⟨v,h⟩)·D(h)/⟨n,v⟩`, the normals
/// `v` can see, so no sample is wasted on back-facing microfacets and the weight is
/// nearly constant. Needs ⟨n,v⟩ > 0.
pub fn ggx(n: V3, v: V3, alpha: R, u: V2) -> V3 {
    let (b1, b2) = basis(n);
    let vl = V3::new(v.dot(b1), v.dot(b2), v.dot(n));
    // The view direction in the hemisphere configuration (α stretched to 1).
    let vh = V3::new(alpha * vl.x, alpha * vl.y, vl.z).normalize();
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        V3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        V3::X
    };
    let t2 = vh.cross(t1);
    // A point on the projected disk, its far half squeezed by the projection.
    let r = u.x.sqrt();
    let phi = 2.0 * PI * u.y;
    let p1 = r * phi.cos();
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * phi.sin();
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
    // Back to the ellipsoid configuration.
    let hl = V3::new(alpha * nh.x, alpha * nh.y, nh.z.max(0.0)).normalize();
    let h = hl.x * b1 + hl.y * b2 + hl.z * n;
    reflect_about(v, h)
}

pub fn ggx_pdf(n: V3, l: V3, v: V3, alpha: R) -> R {
    let h = (l + v).normalize_or_zero();
    let (nh, vh, nv) = (n.dot(h), v.dot(h), n.dot(v));
    if nh <= 0.0 || vh <= 0.0 || nv <= 0.0 {
        return 0.0;
    }
    let c = n.cross(h);
    // G₁(v)·⟨v,h⟩·D/⟨n,v⟩ · 1/(4⟨v,h⟩).
    ggx_g1(nv, alpha) * ggx_d(nh, c.dot(c), alpha) / (4.0 * nv)
}
