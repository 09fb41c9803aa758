//! Many images from one process: the views of a scene (its glTF cameras, an orbit, a
//! views file), the names their images are written under, the share of them one
//! process of a cluster job renders, and the camera poses written for other tools.
//!
//! The scene is loaded, flattened, built and uploaded once; each view only changes the
//! camera, which both renderers read from push constants
//! ([`FlatScene::set_camera`](crate::scene::flatten::FlatScene::set_camera),
//! [`GpuRenderer::render_uploaded`](crate::render::gpu::GpuRenderer::render_uploaded)).
pub mod manifest;
pub mod naming;
pub mod shard;
pub mod transforms;
pub mod views;

pub use views::View;
