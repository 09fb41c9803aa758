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
