//! ashray: a headless ray tracer on raw Vulkan compute, with a CPU reference renderer.
//!
//! Follow a ray from the CLI to the PNG:
//! 1. `main.rs` parses the command line and picks a scene ([`scene::builtin`]);
//! 2. [`scene::flatten::FlatScene`] validates it, builds the BVH ([`bvh`]) and lays out
//!    the buffers exactly as the shader reads them ([`gpu_types`]);
//! 3. [`render::gpu::GpuRenderer`] uploads them through [`vk`] and dispatches
//!    `shaders/trace.comp` per tile (or [`render::cpu`] runs the same algorithm in Rust);
//! 4. [`output`] writes the linear float image as sRGB PNG or linear EXR.
pub mod batch;
pub mod brdf;
pub mod bvh;
pub mod color;
pub mod compare;
pub mod gpu_types;
pub mod interface;
pub mod output;
pub mod plot;
pub mod render;
pub mod rng;
pub mod sample_models;
pub mod scene;
pub mod stability;
pub mod vk;
