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
