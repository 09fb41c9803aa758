//! The reference in f32: the shader's arithmetic. The generic files of this folder, compiled with
//! `float` = `float_f32.rs` (see `mod.rs`).
#[path = "float_f32.rs"]
pub mod float;

#[path = "aov.rs"]
pub mod aov;
#[path = "area.rs"]
pub mod area;
#[path = "brdf.rs"]
pub mod brdf;
#[path = "intersect.rs"]
pub mod intersect;
#[path = "maps.rs"]
pub mod maps;
#[path = "packet.rs"]
mod packet;
#[path = "path.rs"]
pub mod path;
#[path = "render.rs"]
mod render;
#[path = "sample.rs"]
pub mod sample;
#[path = "shade.rs"]
pub mod shade;
#[path = "traverse.rs"]
pub mod traverse;

pub use render::{camera_ray, render, render_controlled, sample_ray};
