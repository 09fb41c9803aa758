//! Textures: decoded images with their mip chains and samplers, and the CPU reference's
//! sampling, which follows the Vulkan specification's texel filtering step by step
//! (chapter "Image Operations": level-of-detail selection, wrapping, nearest/linear
//! filtering, sRGB decoding before filtering). The GPU path hands the same texels and
//! the same sampler settings to the device's sampler (src/vk/texture.rs), so both
//! renderers read the same image the same way; the only differences are the device's
//! fixed-point filter weights (Vulkan asks for at least 4 bits of sub-texel and 4 bits of
//! mip precision; lavapipe has 8 and 4), which stay within the GPU-vs-CPU metric.
//!
//! Mip levels are built here, on the host, by a 2×2 box filter (in linear light for sRGB
//! images), not by `vkCmdBlitImage` on the device: the CPU reference then samples the
//! very texels the GPU does, whatever the device's blit filter.

/// Sampler address mode (glTF `wrapS` / `wrapT`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Wrap {
    Repeat,
    ClampToEdge,
    MirroredRepeat,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Filter {
    Nearest,
    Linear,
}

/// A glTF sampler as Vulkan sampler state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SamplerDesc {
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub mag: Filter,
    pub min: Filter,
    /// How levels are chosen and blended; `None`: no mip-mapping (glTF's NEAREST and
    /// LINEAR minification filters), only level 0 is read.
    pub mipmap: Option<Filter>,
}

impl Default for SamplerDesc {
    /// glTF leaves the filters to the implementation when a sampler omits them:
    /// trilinear minification, linear magnification, REPEAT (the glTF default).
    fn default() -> Self {
        SamplerDesc {
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
            mag: Filter::Linear,
            min: Filter::Linear,
            mipmap: Some(Filter::Linear),
        }
    }
}

impl SamplerDesc {
    /// The sampler's `maxLod`. Without mip-mapping Vulkan has no "level 0 only" switch:
    /// maxLod = 0.25 with nearest level selection keeps every lookup on level 0 while
    /// λ > 0 still selects the minification filter (with maxLod = 0, λ would clamp to 0
    /// and the magnification filter would be used: a known Vulkan pitfall).
    pub fn max_lod(&self, levels: usize) -> f32 {
        match self.mipmap {
            None => 0.25,
            Some(_) => (levels - 1) as f32,
        }
    }
}

/// One mip level: RGBA8 texels, row-major, top row first (glTF's UV (0,0) is the top
/// left of the image).
#[derive(Clone, Debug)]
pub struct Level {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[u8; 4]>,
}

#[derive(Clone, Debug)]
pub struct Texture {
    /// For messages: the glTF image's name or URI.
    pub name: String,
    /// The RGB channels hold sRGB-encoded colour (base colour, emissive): decoded to
    /// linear before filtering (a Vulkan `_SRGB` format on the GPU). Alpha is linear.
    pub srgb: bool,
    /// Index into the scene's samplers.
    pub sampler: u32,
    /// Level 0 first; a full chain down to 1×1 when the sampler mip-maps.
    pub levels: Vec<Level>,
}

/// The sRGB transfer function's inverse (IEC 61966-2-1), for an 8-bit code.
pub fn srgb_to_linear(c: u8) -> f32 {
    SRGB_TABLE[c as usize]
}

/// [`srgb_to_linear`] of every code, computed once (in f64, then rounded).
static SRGB_TABLE: std::sync::LazyLock<[f32; 256]> = std::sync::LazyLock::new(|| {
    let mut t = [0.0f32; 256];
    for (i, v) in t.iter_mut().enumerate() {
        let c = i as f64 / 255.0;
        *v = if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        } as f32;
    }
    t
});

/// Channel `ch` of a texel in [0, 1]: RGB decoded to linear when `srgb`, alpha always
/// linear (Vulkan converts before filtering).
fn decode(c: u8, ch: usize, srgb: bool) -> f32 {
    if srgb && ch < 3 {
        srgb_to_linear(c)
    } else {
        c as f32 / 255.0
    }
}

/// Linear → 8-bit sRGB code, rounded to nearest: the transfer function itself, in f64.
fn linear_to_srgb_exact(l: f32) -> u8 {
    let l = l.clamp(0.0, 1.0) as f64;
    let c = if l <= 0.0031308 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (c * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Where [`linear_to_srgb_exact`] steps up: entry `k − 1` is the smallest f32 it maps to
/// code `k` or more. Found once by bisection on the bits of f32 in [0, 1] (their order
/// is the numbers' order), since the function is monotonic.
static SRGB_STEPS: std::sync::LazyLock<[f32; 255]> = std::sync::LazyLock::new(|| {
    std::array::from_fn(|i| {
        let k = i as u8 + 1;
        let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
        // Invariant: code(lo) < k <= code(hi).
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if linear_to_srgb_exact(f32::from_bits(mid)) >= k {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        f32::from_bits(hi)
    })
});

/// Linear → 8-bit sRGB code, rounded to nearest: exactly [`linear_to_srgb_exact`]
/// (the same byte for every f32, NaN included), by a search in its 255 steps rather than
/// a `pow` per channel, which made mipmap generation the bulk of a textured file's load.
fn linear_to_srgb(l: f32) -> u8 {
    SRGB_STEPS.partition_point(|&step| step <= l) as u8
}

impl Level {
    /// The next level down: half the size (at least 1), each texel the mean of the 2×2
    /// block above it (3 wide or tall at an odd edge, so that no texel is dropped), in
    /// linear light when `srgb`.
    fn downsample(&self, srgb: bool) -> Level {
        let (w, h) = (self.width, self.height);
        let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
        let span = |i: u32, n: u32, size: u32| {
            let lo = (2 * i).min(size - 1);
            let hi = if i == n - 1 { size - 1 } else { 2 * i + 1 };
            lo..=hi.min(size - 1)
        };
        let mut texels = Vec::with_capacity((nw * nh) as usize);
        for y in 0..nh {
            for x in 0..nw {
                let mut sum = [0.0f32; 4];
                let mut n = 0.0f32;
                for sy in span(y, nh, h) {
                    for sx in span(x, nw, w) {
                        let t = self.texels[(sy * w + sx) as usize];
                        for (ch, s) in sum.iter_mut().enumerate() {
                            *s += decode(t[ch], ch, srgb);
                        }
                        n += 1.0;
                    }
                }
                texels.push(std::array::from_fn(|ch| {
                    let m = sum[ch] / n;
                    if srgb && ch < 3 {
                        linear_to_srgb(m)
                    } else {
                        (m * 255.0).round().clamp(0.0, 255.0) as u8
                    }
                }));
            }
        }
        Level {
            width: nw,
            height: nh,
            texels,
        }
    }
}

impl Texture {
    /// A texture from RGBA8 texels, with its full mip chain when `mipmapped`.
    pub fn new(
        name: String,
        width: u32,
        height: u32,
        texels: Vec<[u8; 4]>,
        srgb: bool,
        sampler: u32,
        mipmapped: bool,
    ) -> Texture {
        assert_eq!(texels.len(), (width * height) as usize);
        let mut levels = vec![Level {
            width,
            height,
            texels,
        }];
        if mipmapped {
            loop {
                let last = levels.last().expect("level 0");
                if last.width == 1 && last.height == 1 {
                    break;
                }
                let next = last.downsample(srgb);
                levels.push(next);
            }
        }
        Texture {
            name,
            srgb,
            sampler,
            levels,
        }
    }

    /// The smallest value of channel `ch` in level 0, in [0, 1] (linear data only).
    pub fn min_channel(&self, ch: usize) -> f32 {
        let m = self.levels[0]
            .texels
            .iter()
            .map(|t| t[ch])
            .min()
            .unwrap_or(0);
        m as f32 / 255.0
    }

    /// ½·log₂(width·height) of level 0, in f32: the texture's share of its level of
    /// detail (the host stores it for the shader; the CPU reference uses it as is).
    pub fn half_log2_area(&self) -> f32 {
        let l = &self.levels[0];
        0.5 * ((l.width as f32) * (l.height as f32)).log2()
    }

    /// Bytes of texel data, all levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(|l| l.texels.len() * 4).sum()
    }

    /// One texel of `level` as the sampler sees it: channels in [0, 1], RGB decoded to
    /// linear when sRGB (Vulkan converts before filtering).
    fn texel(&self, level: usize, x: u32, y: u32) -> [f32; 4] {
        let l = &self.levels[level];
        let t = l.texels[(y * l.width + x) as usize];
        std::array::from_fn(|ch| decode(t[ch], ch, self.srgb))
    }

    /// Level `level` filtered at `uv` (Vulkan: unnormalised coordinates u = s·width;
    /// nearest reads ⌊u⌋, linear blends ⌊u − ½⌋ and the next texel by frac(u − ½); each
    /// integer coordinate then wraps).
    fn filter_level(
        &self,
        s: &SamplerDesc,
        filter: Filter,
        level: usize,
        uv: [f32; 2],
    ) -> [f32; 4] {
        let l = &self.levels[level];
        let u = uv[0] * l.width as f32;
        let v = uv[1] * l.height as f32;
        match filter {
            Filter::Nearest => {
                let x = wrap(u.floor(), l.width, s.wrap_s);
                let y = wrap(v.floor(), l.height, s.wrap_t);
                self.texel(level, x, y)
            }
            Filter::Linear => {
                let (fu, fv) = (u - 0.5, v - 0.5);
                let (i0, j0) = (fu.floor(), fv.floor());
                let (a, b) = (fu - i0, fv - j0);
                let xs = [
                    wrap(i0, l.width, s.wrap_s),
                    wrap(i0 + 1.0, l.width, s.wrap_s),
                ];
                let ys = [
                    wrap(j0, l.height, s.wrap_t),
                    wrap(j0 + 1.0, l.height, s.wrap_t),
                ];
                let t00 = self.texel(level, xs[0], ys[0]);
                let t10 = self.texel(level, xs[1], ys[0]);
                let t01 = self.texel(level, xs[0], ys[1]);
                let t11 = self.texel(level, xs[1], ys[1]);
                std::array::from_fn(|c| {
                    (1.0 - a) * (1.0 - b) * t00[c]
                        + a * (1.0 - b) * t10[c]
                        + (1.0 - a) * b * t01[c]
                        + a * b * t11[c]
                })
            }
        }
    }

    /// `textureLod(sampler2D(texture, sampler), uv, lod)` as Vulkan defines it: λ clamped
    /// to [0, maxLod]; magnification filter when λ ≤ 0, else minification; nearest level
    /// ⌈λ + ½⌉ − 1, or a blend of ⌊λ⌋ and the next level by frac(λ).
    pub fn sample(&self, s: &SamplerDesc, uv: [f32; 2], lod: f32) -> [f32; 4] {
        let q = (self.levels.len() - 1) as f32;
        // NaN (a degenerate footprint) reads level 0, as on every device we know.
        let lod = if lod.is_nan() { 0.0 } else { lod };
        let lambda = lod.clamp(0.0, s.max_lod(self.levels.len()));
        let filter = if lambda <= 0.0 { s.mag } else { s.min };
        let d = lambda.min(q);
        match s.mipmap.unwrap_or(Filter::Nearest) {
            Filter::Nearest => {
                let level = ((d + 0.5).ceil() - 1.0).max(0.0) as usize;
                self.filter_level(s, filter, level, uv)
            }
            Filter::Linear => {
                let hi = d.floor();
                let delta = d - hi;
                let a = self.filter_level(s, filter, hi as usize, uv);
                if delta == 0.0 {
                    return a;
                }
                let lo = (hi + 1.0).min(q) as usize;
                let b = self.filter_level(s, filter, lo, uv);
                std::array::from_fn(|c| (1.0 - delta) * a[c] + delta * b[c])
            }
        }
    }
}

/// An integer texel coordinate (as a float: the floor of an unnormalised coordinate,
/// which may be far outside the image) wrapped into 0..size by the address mode.
pub fn wrap(i: f32, size: u32, mode: Wrap) -> u32 {
    let n = size as i64;
    // Saturating: coordinates beyond ±2⁶³ are meaningless in f32 anyway.
    let i = if i.is_finite() { i as i64 } else { 0 };
    match mode {
        Wrap::Repeat => i.rem_euclid(n) as u32,
        Wrap::ClampToEdge => i.clamp(0, n - 1) as u32,
        Wrap::MirroredRepeat => {
            // Vulkan: (size − 1) − mirror((i mod 2·size) − size), mirror(a) = a ≥ 0 ? a : −(1 + a).
            let a = i.rem_euclid(2 * n) - n;
            let m = if a >= 0 { a } else { -(1 + a) };
            (n - 1 - m) as u32
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stepped_srgb_encoding_is_the_exact_one() {
        // Around every step (a few ulps either side), at the ends, out of range, NaN,
        // and on a dense grid of [0, 1].
        let mut probes = vec![f32::NAN, -1.0, -0.0, 0.0, 1.0, 2.0, f32::INFINITY];
        for &s in SRGB_STEPS.iter() {
            let b = s.to_bits();
            probes.extend((b.saturating_sub(3)..=b + 3).map(f32::from_bits));
        }
        probes.extend((0..=1_000_000).map(|i| i as f32 / 1e6));
        for l in probes {
            assert_eq!(linear_to_srgb(l), linear_to_srgb_exact(l), "at {l:e}");
        }
    }

    #[test]
    fn address_modes_follow_the_vulkan_formulas() {
        // REPEAT: period 4. CLAMP: edges. MIRRORED_REPEAT: 0 1 2 3 3 2 1 0 0 1 …
        let r: Vec<u32> = (-5..9).map(|i| wrap(i as f32, 4, Wrap::Repeat)).collect();
        assert_eq!(r, [3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0]);
        let c: Vec<u32> = (-2..6)
            .map(|i| wrap(i as f32, 4, Wrap::ClampToEdge))
            .collect();
        assert_eq!(c, [0, 0, 0, 1, 2, 3, 3, 3]);
        let m: Vec<u32> = (-4..12)
            .map(|i| wrap(i as f32, 4, Wrap::MirroredRepeat))
            .collect();
        assert_eq!(m, [3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0, 1, 2, 3]);
        assert_eq!(wrap(f32::NAN, 4, Wrap::Repeat), 0);
    }

    #[test]
    fn srgb_decode_matches_the_standard() {
        assert_eq!(srgb_to_linear(0), 0.0);
        assert_eq!(srgb_to_linear(255), 1.0);
        // Code 10 is in the linear segment: 10/255/12.92.
        assert!((srgb_to_linear(10) - (10.0 / 255.0 / 12.92) as f32).abs() < 1e-9);
        // Mid-grey 128 → 0.2158605 (IEC 61966-2-1).
        assert!((srgb_to_linear(128) - 0.215_860_5).abs() < 1e-6);
        for c in 0..=255u8 {
            assert_eq!(linear_to_srgb(srgb_to_linear(c)), c);
        }
    }

    fn checker(n: u32, srgb: bool, s: u32) -> Texture {
        let texels = (0..n * n)
            .map(|i| {
                let v = if (i % n + i / n).is_multiple_of(2) {
                    255
                } else {
                    0
                };
                [v, v, v, 255]
            })
            .collect();
        Texture::new("checker".into(), n, n, texels, srgb, s, true)
    }

    #[test]
    fn filtering_and_levels() {
        let t = checker(4, false, 0);
        assert_eq!(t.levels.len(), 3);
        // Box-filtered checker: every coarser texel is grey 128 (127.5 rounded).
        assert!(t.levels[1].texels.iter().all(|x| x[0] == 128));
        let mut s = SamplerDesc {
            mag: Filter::Nearest,
            ..Default::default()
        };
        // Texel centres read exactly; nearest magnification ignores neighbours.
        assert_eq!(t.sample(&s, [0.125, 0.125], 0.0)[0], 1.0);
        assert_eq!(t.sample(&s, [0.374, 0.125], -3.0)[0], 0.0);
        // Linear: halfway between a white and a black texel is 0.5.
        s.mag = Filter::Linear;
        assert!((t.sample(&s, [0.25, 0.125], 0.0)[0] - 0.5).abs() < 1e-6);
        // Trilinear: lod 0.5 is halfway between level 0 (white here) and level 1 (grey).
        let mid = t.sample(&s, [0.125, 0.125], 0.5)[0];
        let grey = 128.0 / 255.0;
        assert!((mid - 0.5 * (1.0 + grey)).abs() < 1e-6, "{mid}");
        // Beyond the last level: the 1×1 level.
        assert!((t.sample(&s, [0.3, 0.7], 99.0)[0] - grey).abs() < 1e-6);
        // No mip-mapping: level 0 only, with the minification filter.
        s.mipmap = None;
        s.min = Filter::Nearest;
        assert_eq!(t.sample(&s, [0.125, 0.125], 5.0)[0], 1.0);
    }

    #[test]
    fn srgb_textures_filter_in_linear_light() {
        let t = checker(2, true, 0);
        // The 1×1 level of a black/white checker is half the light: code 188, not 128.
        assert_eq!(t.levels[1].texels[0][0], 188);
        let s = SamplerDesc::default();
        let v = t.sample(&s, [0.5, 0.5], 0.0)[0];
        assert!((v - 0.5).abs() < 1e-6, "{v}");
    }
}
