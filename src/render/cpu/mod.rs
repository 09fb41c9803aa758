//! The CPU reference renderer: the shader's algorithm in Rust, over the very buffers
//! the GPU gets ([`FlatScene`] + the same [`PushConstants`]). It is the oracle of the
//! GPU tests and the `--cpu` fallback.
//!
//! The files of this folder are written once, over a scalar `R` and a vector `V3`, and
//! compiled twice: [`single`] with `R = f32` — the shader's own arithmetic, rounding for
//! rounding — and [`double`] with `R = f64`, the ground truth of the stability report
//! (`--cpu --f64`, docs/stability.md). Each module's `float` (`float_f32.rs`, `float_f64.rs`)
//! holds what differs: the types, the constants, and the bit-level ray offset.
//!
//! [`FlatScene`]: crate::scene::flatten::FlatScene
//! [`PushConstants`]: crate::gpu_types::PushConstants

// Compiling the same files twice is the point (one source, two precisions); the casts
// `as R` that convert the scene's f32 values are no-ops in the f32 copy, needed in f64.
#[allow(clippy::duplicate_mod, clippy::unnecessary_cast)]
pub mod double;
#[allow(clippy::duplicate_mod, clippy::unnecessary_cast)]
pub mod single;

pub use single::*;
