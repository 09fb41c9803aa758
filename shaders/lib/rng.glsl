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

// Sample i of Sobol's second dimension in 32-bit fixed point (`sobol_2` in src/rng.rs).
uint sobol_2(uint i) {
    uint x = 0u;
    for (uint v = 1u << 31; i != 0u; i >>= 1u, v ^= v >> 1u) {
        if ((i & 1u) != 0u) x ^= v;
    }
    return x;
}

// Where sample `smp` lies inside pixel `pixel`, in [0, 1)^2: point `smp` of the
// (0,2)-sequence in base 2 (van der Corput, Sobol's second dimension), XOR-scrambled by
// a hash of the pixel and seed; integer arithmetic, the same bits as `pixel_jitter` in
// src/rng.rs, whose comment gives the reasons.
vec2 pixel_jitter(uint seed, uint pixel, uint smp) {
    uint base = pcg_hash(pcg_hash(pixel ^ seed));
    uint x = bitfieldReverse(smp) ^ pcg_hash(base);
    uint y = sobol_2(smp) ^ pcg_hash(base + 1u);
    return vec2(float(x >> 8u), float(y >> 8u)) * (1.0 / 16777216.0);
}
