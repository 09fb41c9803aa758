//! glTF animation: the translation, rotation and scale channels of a file's animations,
//! sampled at a time to give the nodes' local transforms there (glTF 2.0 §3.11).
//!
//! Interpolation, as the specification defines it, between keyframes `k` and `k+1` at
//! `u = (t − t_k) / (t_{k+1} − t_k)`:
//! - STEP: the value of keyframe `k`.
//! - LINEAR: `(1 − u)·v_k + u·v_{k+1}`; rotations by spherical linear interpolation
//!   (slerp) along the shorter arc.
//! - CUBICSPLINE: each keyframe stores an in-tangent `a`, a value `v` and an
//!   out-tangent `b`; with `d = t_{k+1} − t_k`,
//!   `p(u) = (2u³ − 3u² + 1)·v_k + (u³ − 2u² + u)·d·b_k + (−2u³ + 3u²)·v_{k+1} + (u³ − u²)·d·a_{k+1}`,
//!   rotations normalised afterwards.
//!
//! Before the first keyframe the first value holds, after the last the last. Morph
//! target weights (`weights` channels) are not applied: the loader warns.
use std::collections::HashMap;

use anyhow::{bail, Result};
use glam::{Quat, Vec3};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Property {
    Translation,
    Rotation,
    Scale,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

struct Channel {
    node: usize,
    property: Property,
    interpolation: Interpolation,
    times: Vec<f32>,
    /// Components per keyframe value: 3 (translation, scale) or 4 (rotation x, y, z, w);
    /// CUBICSPLINE keyframes hold three values each (in-tangent, value, out-tangent).
    values: Vec<f32>,
}

/// A node's animated properties at one time; `None` where no channel drives it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub translation: Option<Vec3>,
    pub rotation: Option<Quat>,
    pub scale: Option<Vec3>,
}

/// The channels of the animations chosen, ready to sample.
pub struct Animations {
    channels: Vec<Channel>,
    /// The time span of all the channels' keyframes, in seconds.
    pub start: f32,
    pub end: f32,
    /// Channels not applied (morph target weights), for the loader's warnings.
    pub weights_channels: usize,
}

/// The most keyframes one file's animations may hold in all (each is a few floats; a
/// real clip has thousands).
pub const MAX_KEYFRAMES: usize = 1 << 24;

/// Reads the channels of animation `which` (all of them, played together, when
/// `None`). `floats` reads an accessor as f32 values within the loader's budget.
/// `Ok(None)` when the file has no animation.
pub fn read(
    doc: &gltf::Document,
    which: Option<usize>,
    floats: impl Fn(&gltf::Accessor) -> Result<Vec<f32>>,
) -> Result<Option<Animations>> {
    let count = doc.animations().count();
    if count == 0 {
        if let Some(i) = which {
            bail!("--animation {i}: the file has no animations");
        }
        return Ok(None);
    }
    if let Some(i) = which {
        if i >= count {
            bail!("--animation {i}: the file has {count} animation(s)");
        }
    }
    let mut channels = Vec::new();
    let mut weights_channels = 0;
    let mut keyframes = 0usize;
    let (mut start, mut end) = (f32::INFINITY, f32::NEG_INFINITY);
    for anim in doc.animations() {
        if which.is_some_and(|i| i != anim.index()) {
            continue;
        }
        for (c, channel) in anim.channels().enumerate() {
            let at = || format!("animation {} channel {c}", anim.index());
            let property = match channel.target().property() {
                gltf::animation::Property::Translation => Property::Translation,
                gltf::animation::Property::Rotation => Property::Rotation,
                gltf::animation::Property::Scale => Property::Scale,
                gltf::animation::Property::MorphTargetWeights => {
                    weights_channels += 1;
                    continue;
                }
            };
            let sampler = channel.sampler();
            let interpolation = match sampler.interpolation() {
                gltf::animation::Interpolation::Step => Interpolation::Step,
                gltf::animation::Interpolation::Linear => Interpolation::Linear,
                gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let times = floats(&sampler.input())?;
            let values = floats(&sampler.output())?;
            keyframes += times.len();
            if keyframes > MAX_KEYFRAMES {
                bail!(
                    "{}: the animations hold more than {MAX_KEYFRAMES} keyframes",
                    at()
                );
            }
            if times.is_empty() {
                bail!("{}: no keyframes", at());
            }
            if times.iter().any(|t| !t.is_finite()) || times.windows(2).any(|w| w[1] <= w[0]) {
                bail!(
                    "{}: keyframe times must be finite and strictly increasing",
                    at()
                );
            }
            let n = if property == Property::Rotation { 4 } else { 3 };
            let per_key = if interpolation == Interpolation::CubicSpline {
                3 * n
            } else {
                n
            };
            if values.len() != times.len() * per_key {
                bail!(
                    "{}: {} output values for {} keyframes (expected {} per keyframe)",
                    at(),
                    values.len(),
                    times.len(),
                    per_key
                );
            }
            if values.iter().any(|v| !v.is_finite()) {
                bail!("{}: an output value is not finite", at());
            }
            start = start.min(times[0]);
            end = end.max(times[times.len() - 1]);
            channels.push(Channel {
                node: channel.target().node().index(),
                property,
                interpolation,
                times,
                values,
            });
        }
    }
    if channels.is_empty() && weights_channels == 0 {
        return Ok(None);
    }
    if channels.is_empty() {
        (start, end) = (0.0, 0.0);
    }
    Ok(Some(Animations {
        channels,
        start,
        end,
        weights_channels,
    }))
}

impl Animations {
    /// Every animated node's properties at time `t` (seconds).
    pub fn pose(&self, t: f32) -> HashMap<usize, Pose> {
        let mut out: HashMap<usize, Pose> = HashMap::new();
        for c in &self.channels {
            let p = out.entry(c.node).or_default();
            match c.property {
                Property::Translation => p.translation = Some(Vec3::from_slice(&c.sample::<3>(t))),
                Property::Scale => p.scale = Some(Vec3::from_slice(&c.sample::<3>(t))),
                Property::Rotation => {
                    p.rotation = Some(Quat::from_slice(&c.sample::<4>(t)).normalize())
                }
            }
        }
        out
    }
}

impl Channel {
    /// Value `k` (the middle one of a CUBICSPLINE triplet).
    fn value<const N: usize>(&self, k: usize) -> [f32; N] {
        let base = match self.interpolation {
            Interpolation::CubicSpline => (3 * k + 1) * N,
            _ => k * N,
        };
        std::array::from_fn(|i| self.values[base + i])
    }

    /// In-tangent (`which = 0`) or out-tangent (`which = 2`) of CUBICSPLINE keyframe `k`.
    fn tangent<const N: usize>(&self, k: usize, which: usize) -> [f32; N] {
        let base = (3 * k + which) * N;
        std::array::from_fn(|i| self.values[base + i])
    }

    fn sample<const N: usize>(&self, t: f32) -> [f32; N] {
        let last = self.times.len() - 1;
        if t <= self.times[0] {
            return self.value(0);
        }
        if t >= self.times[last] {
            return self.value(last);
        }
        // The keyframe interval holding t: times are strictly increasing.
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let d = self.times[k + 1] - self.times[k];
        let u = (t - self.times[k]) / d;
        let (v0, v1) = (self.value::<N>(k), self.value::<N>(k + 1));
        match self.interpolation {
            Interpolation::Step => v0,
            Interpolation::Linear if N == 4 => {
                let q = Quat::from_slice(&v0)
                    .normalize()
                    .slerp(Quat::from_slice(&v1).normalize(), u);
                let a = q.to_array();
                std::array::from_fn(|i| a[i])
            }
            Interpolation::Linear => std::array::from_fn(|i| (1.0 - u) * v0[i] + u * v1[i]),
            Interpolation::CubicSpline => {
                let (b0, a1) = (self.tangent::<N>(k, 2), self.tangent::<N>(k + 1, 0));
                let (u2, u3) = (u * u, u * u * u);
                let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
                let h10 = u3 - 2.0 * u2 + u;
                let h01 = -2.0 * u3 + 3.0 * u2;
                let h11 = u3 - u2;
                std::array::from_fn(|i| {
                    h00 * v0[i] + h10 * d * b0[i] + h01 * v1[i] + h11 * d * a1[i]
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(
        property: Property,
        interpolation: Interpolation,
        times: &[f32],
        values: &[f32],
    ) -> Channel {
        Channel {
            node: 0,
            property,
            interpolation,
            times: times.to_vec(),
            values: values.to_vec(),
        }
    }

    #[test]
    fn step_linear_and_clamping() {
        let c = channel(
            Property::Translation,
            Interpolation::Linear,
            &[1.0, 3.0],
            &[0.0, 0.0, 0.0, 4.0, -2.0, 8.0],
        );
        assert_eq!(c.sample::<3>(2.0), [2.0, -1.0, 4.0]);
        assert_eq!(c.sample::<3>(0.0), [0.0, 0.0, 0.0]);
        assert_eq!(c.sample::<3>(9.0), [4.0, -2.0, 8.0]);
        let s = channel(
            Property::Scale,
            Interpolation::Step,
            &[0.0, 1.0],
            &[1.0, 1.0, 1.0, 2.0, 2.0, 2.0],
        );
        assert_eq!(s.sample::<3>(0.99), [1.0, 1.0, 1.0]);
        assert_eq!(s.sample::<3>(1.0), [2.0, 2.0, 2.0]);
    }

    #[test]
    fn rotations_slerp_at_constant_angular_speed() {
        // 0° to 90° about +Y: a quarter of the way is 22.5°, which a component-wise
        // lerp would miss.
        let q0 = Quat::IDENTITY;
        let q1 = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let mut v = q0.to_array().to_vec();
        v.extend(q1.to_array());
        let c = channel(Property::Rotation, Interpolation::Linear, &[0.0, 1.0], &v);
        let q = Quat::from_slice(&c.sample::<4>(0.25));
        let want = Quat::from_rotation_y(22.5f32.to_radians());
        assert!(q.angle_between(want) < 1e-5, "{q} vs {want}");
    }

    #[test]
    fn cubic_splines_follow_hermite_with_scaled_tangents() {
        // Keyframes at t = 0 and 2: values 0 and 1, out-tangent of the first 1 per
        // second, in-tangent of the second 0. With d = 2: p(u) = 2(u³−2u²+u) + (−2u³+3u²).
        let v = [
            9.0, 9.0, 9.0, /* a0 (unused) */ 0.0, 0.0, 0.0, /* v0 */ 1.0, 0.0,
            0.0, /* b0 */
            0.0, 0.0, 0.0, /* a1 */ 1.0, 1.0, 1.0, /* v1 */ 9.0, 9.0,
            9.0, /* b1 (unused) */
        ];
        let c = channel(
            Property::Translation,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &v,
        );
        for t in [0.5f32, 1.0, 1.5] {
            let u = t / 2.0;
            let x = 2.0 * (u * u * u - 2.0 * u * u + u) - 2.0 * u * u * u + 3.0 * u * u;
            let y = -2.0 * u * u * u + 3.0 * u * u;
            let got = c.sample::<3>(t);
            assert!(
                (got[0] - x).abs() < 1e-6 && (got[1] - y).abs() < 1e-6,
                "{t}: {got:?}"
            );
        }
        // At the keyframes, the values themselves.
        assert_eq!(c.sample::<3>(0.0), [0.0, 0.0, 0.0]);
        assert_eq!(c.sample::<3>(2.0), [1.0, 1.0, 1.0]);
    }
}
