// Counter-based hash RNG, bit-identical to src/rng.rs (PCG-RXS-M-XS, Jarzynski & Olano 2020).
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// Uniform in [0, 1) from the top 24 bits: exact in float on every device.
float random01(uint seed, uint pixel, uint smp, uint dim) {
    uint h = pcg_hash(pcg_hash(pcg_hash(pixel ^ seed) + smp) + dim);
    return float(h >> 8u) * (1.0 / 16777216.0);
}

// Where sample `smp` lies inside pixel `pixel`, in [0, 1)^2: the R2 low-discrepancy
// sequence frac(offset + smp * alpha) with a random offset per pixel and seed, in 32-bit
// fixed point (the wrap of the addition is the frac), so that it is integer arithmetic
// and the same bits as `pixel_jitter` in src/rng.rs, whose comment gives the reasons.
// The steps are 2^32/phi2 and 2^32/phi2^2 (phi2 the plastic number), rounded.
vec2 pixel_jitter(uint seed, uint pixel, uint smp) {
    uint base = pcg_hash(pcg_hash(pixel ^ seed));
    uint x = pcg_hash(base) + smp * 0xC13FA9A9u;
    uint y = pcg_hash(base + 1u) + smp * 0x91E10DA6u;
    return vec2(float(x >> 8u), float(y >> 8u)) * (1.0 / 16777216.0);
}
