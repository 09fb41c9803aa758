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

/// The steps of the R2 sequence in 32-bit fixed point: 2³²/φ₂ and 2³²/φ₂², rounded,
/// where φ₂ ≈ 1.3247 is the plastic number, the real root of x³ = x + 1 (Roberts 2018,
/// "The unreasonable effectiveness of quasirandom sequences").
pub const R2_STEP: [u32; 2] = [0xC13F_A9A9, 0x91E1_0DA6];

/// Where sample `sample` of pixel `pixel` lies inside the pixel, in `[0, 1)²`: the R2
/// low-discrepancy sequence, `frac(offset + sample · α)`, with a random offset per
/// pixel and seed (a Cranley–Patterson rotation, so that neighbouring pixels do not
/// share a pattern and two seeds give independent images). Computed in 32-bit fixed
/// point, where `frac` is the wrap of an addition: integer arithmetic, the same bits on
/// every device (`pixel_jitter` in rng.glsl), and the top 24 bits convert to f32 exactly.
///
/// Any first `n` points of the sequence cover the pixel evenly, whatever `n` (the
/// sample count need not be known in advance, nor be a square). Where a pixel's value
/// varies smoothly or has an edge, the error of the average falls faster than with
/// independent points, about as n^-3/4 at an edge against n^-1/2 (docs/theory.md).
#[inline]
pub fn pixel_jitter(seed: u32, pixel: u32, sample: u32) -> [f32; 2] {
    let base = pcg_hash(pcg_hash(pixel ^ seed));
    [0, 1].map(|d| {
        let x =
            pcg_hash(base.wrapping_add(d)).wrapping_add(sample.wrapping_mul(R2_STEP[d as usize]));
        (x >> 8) as f32 * (1.0 / 16_777_216.0)
    })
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

    /// The pixel's coverage by an edge, estimated from `n` samples of each of many
    /// pixels: with the R2 points the error is well below that of independent points,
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
        // The offset is the pixel's and the seed's: other pixels and seeds, other points.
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
