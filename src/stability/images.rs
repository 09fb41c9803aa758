//! Scene cases (4–11), rendered on the GPU and by the CPU reference in f32 and f64.
