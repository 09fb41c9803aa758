//! Counter-based hash RNG, bit-identical to `shaders/lib/rng.glsl`.
//!
//! A counter-based generator has no state to carry: the random number for
//! (pixel, sample, dimension) is a pure function of those integers, so the GPU and
//! the CPU reference draw exactly the same sample positions, in any order, on any
//! number of threads. The hash is PCG-RXS-M-XS (Jarzynski & Olano, "Hash Functions
//! for GPU Rendering", JCGT 2020), chained once per input word.

/// One round of the PCG hash.
#[inline]
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// Uniform float in `[0, 1)` for (seed, pixel, sample, dimension).
///
/// Uses the top 24 bits so the conversion to f32 is exact on every device.
#[inline]
pub fn random(seed: u32, pixel: u32, sample: u32, dim: u32) -> f32 {
    let h = pcg_hash(pcg_hash(pcg_hash(pixel ^ seed).wrapping_add(sample)).wrapping_add(dim));
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Sample `i` of the second dimension of Sobol's sequence, in 32-bit fixed point: the
/// XOR of the generator matrix's columns picked by the bits of `i` (the columns are
/// `v₀ = 2³¹`, `vₖ₊₁ = vₖ ^ (vₖ >> 1)`; Kollig & Keller 2002, "Efficient multidimensional
/// sampling"). With the bit-reversed `i` (the van der Corput sequence) as the first
/// dimension it makes the (0,2)-sequence in base 2.
#[inline]
pub fn sobol_2(mut i: u32) -> u32 {
    let (mut x, mut v) = (0u32, 1u32 << 31);
    while i != 0 {
        if i & 1 != 0 {
            x ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    x
}

/// Where sample `sample` of pixel `pixel` lies inside the pixel, in `[0, 1)²`: point
/// `sample` of the (0,2)-sequence in base 2 (van der Corput and Sobol's second
/// dimension), each coordinate XORed with a random 32-bit word of the pixel and seed (a
/// random digit scrambling, so that neighbouring pixels do not share a pattern and two
/// seeds give independent images). Integer arithmetic until the top 24 bits are
/// converted, exactly, to f32: the same bits on every device (`pixel_jitter` in
/// rng.glsl).
///
/// The first 2ᵐ points of a (0,2)-sequence put one point in every box of area 2⁻ᵐ
/// whose sides are powers of two (every column, every row, every 2 × 2ᵐ⁻¹ grid...), and
/// XORing with a constant keeps that. Any other count is spread almost as evenly, so the
/// sample count need not be a square or known in advance. At an edge through the pixel
/// the error of the average falls about as n^-3/4 against n^-1/2 for independent
/// points (docs/theory.md).
#[inline]
pub fn pixel_jitter(seed: u32, pixel: u32, sample: u32) -> [f32; 2] {
    let base = pcg_hash(pcg_hash(pixel ^ seed));
    let x = sample.reverse_bits() ^ pcg_hash(base);
    let y = sobol_2(sample) ^ pcg_hash(base.wrapping_add(1));
    [x, y].map(|c| (c >> 8) as f32 * (1.0 / 16_777_216.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values_of_the_reference_hash() {
        // Values of the published pcg_hash (Jarzynski & Olano 2020, listing of pcg),
        // computed independently: state = v*747796405+2891336453, etc.
        let reference = |v: u32| -> u32 {
            let state = (v as u64 * 747_796_405 + 2_891_336_453) as u32;
            let shift = (state >> 28) + 4;
            let word = (((state >> shift) ^ state) as u64 * 277_803_737) as u32;
            (word >> 22) ^ word
        };
        for v in [0u32, 1, 2, 12345, u32::MAX, 0x8000_0000] {
            assert_eq!(pcg_hash(v), reference(v), "v = {v}");
        }
    }

    /// Sobol's second dimension, from its direction numbers `mₖ = 1, 3, 5, 15` (the
    /// primitive polynomial x + 1: `mₖ = 2mₖ₋₁ ^ mₖ₋₁`), point `i` the XOR of `mₖ/2ᵏ` over
    /// the set bits `k` of `i` (natural order; tables in Gray-code order list the same
    /// first 2ᵐ points in another order).
    #[test]
    fn sobol_2_is_sobols_second_dimension() {
        let v = [0.5, 0.75, 0.625, 0.9375];
        for i in 0..16u32 {
            let want = (0..4)
                .filter(|k| i >> k & 1 == 1)
                .fold(0u32, |x, k| x ^ (v[k] * 2f64.powi(32)) as u32);
            assert_eq!(sobol_2(i), want, "i = {i}");
        }
        let first: Vec<f64> = (0..8).map(|i| sobol_2(i) as f64 / 2f64.powi(32)).collect();
        assert_eq!(first, [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875]);
    }

    /// The first 2ᵐ samples of a pixel are a (0,m,2)-net: every box 2⁻ᵃ wide and 2ᵃ⁻ᵐ
    /// high of the grid holds exactly one of them, for every `a`, whatever the pixel
    /// and seed (the scrambling keeps the property).
    #[test]
    fn the_first_power_of_two_samples_stratify_every_elementary_box() {
        for (seed, pixel) in [(0u32, 0u32), (3, 77), (0xdead, 123_456)] {
            for m in 0..=8u32 {
                let n = 1u32 << m;
                for a in 0..=m {
                    let mut seen = vec![false; n as usize];
                    for s in 0..n {
                        let [x, y] = pixel_jitter(seed, pixel, s);
                        let (col, row) =
                            ((x * (1 << a) as f32) as u32, (y * (n >> a) as f32) as u32);
                        let cell = (row << a | col) as usize;
                        assert!(!seen[cell], "seed {seed} pixel {pixel}: 2^{m} samples, {a}");
                        seen[cell] = true;
                    }
                }
            }
        }
    }

    /// The pixel's coverage by an edge, estimated from `n` samples of each of many
    /// pixels: with these points the error is well below that of independent points,
    /// `sqrt(p(1 − p)/n)`, at every `n` (not only squares or powers of two).
    #[test]
    fn pixel_jitter_estimates_an_edge_better_than_independent_points() {
        // The half-plane below the line y = 0.8 − 0.55·x covers this much of the pixel.
        let inside = |[x, y]: [f32; 2]| y < 0.8 - 0.55 * x;
        let p = 0.8 - 0.55 / 2.0;
        for n in [7u32, 16, 50, 128] {
            let (mut sq, pixels) = (0.0f64, 2000u32);
            for pixel in 0..pixels {
                let hits = (0..n)
                    .filter(|&s| {
                        let j = pixel_jitter(3, pixel, s);
                        assert!(j.iter().all(|c| (0.0..1.0).contains(c)), "{j:?}");
                        inside(j)
                    })
                    .count();
                sq += (hits as f64 / n as f64 - p).powi(2);
            }
            let rmse = (sq / pixels as f64).sqrt();
            let independent = (p * (1.0 - p) / n as f64).sqrt();
            assert!(
                rmse < 0.6 * independent,
                "n {n}: {rmse} against {independent}"
            );
        }
        // The scrambling is the pixel's and the seed's: other pixels and seeds, other points.
        assert_ne!(pixel_jitter(3, 0, 0), pixel_jitter(3, 1, 0));
        assert_ne!(pixel_jitter(3, 0, 0), pixel_jitter(4, 0, 0));
    }

    #[test]
    fn random_is_in_unit_interval_and_roughly_uniform() {
        let n = 100_000;
        let mut sum = 0.0f64;
        for i in 0..n {
            let r = random(7, i, i % 16, 0);
            assert!((0.0..1.0).contains(&r));
            sum += r as f64;
        }
        let mean = sum / n as f64;
        // Standard error of the mean of U(0,1) over 1e5 draws is ~0.0009; 5 sigma.
        assert!((mean - 0.5).abs() < 0.0046, "mean {mean}");
    }
}
