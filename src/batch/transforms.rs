//! `--transforms`: the camera poses of a many-view render in the instant-ngp /
//! nerfstudio `transforms.json` convention, which NeRF and Gaussian-splatting training
//! code reads.
//!
//! The conventions, restated: `transform_matrix` is camera-to-world (4 rows of 4) with
//! OpenGL camera axes — +X right, +Y up, the camera looking down its −Z — in the scene
//! file's coordinates. The intrinsics are those of a pinhole with square pixels and
//! pixel centres at half-integers: `fl_x = (w/2) / tan(fovx/2)`, `fl_y = (h/2) /
//! tan(fovy/2)`, principal point `cx = w/2`, `cy = h/2`; `camera_angle_x` is the
//! horizontal field of view in radians. ashray's camera basis is exactly this frame: u
//! (right), v (up) and w (backwards, from the centre to the eye).
//!
//! With the depth AOV, `depth_file_path` names the OpenEXR file whose `Z` channel holds
//! each pixel's depth along the camera's viewing axis (−Z of that frame), in the file's
//! units, +∞ where the pixel-centre ray hits nothing: so pixel (x, y) lies at
//! `transform_matrix · (Z·(x + ½ − cx)/fl_x, −Z·(y + ½ − cy)/fl_y, −Z, 1)`.
use std::path::Path;

use anyhow::{bail, Result};
use serde_json::{json, Value};

use crate::scene::{Camera, WorldFrame};

/// One written view: its camera (scene coordinates), image size and file.
pub struct Frame<'a> {
    pub camera: &'a Camera,
    pub width: u32,
    pub height: u32,
    pub image: &'a Path,
    /// The animation time the image shows (written as nerfstudio's per-frame `time`).
    pub time: Option<f32>,
    /// The OpenEXR file holding the view's depth AOV (channel `Z`), written as
    /// `depth_file_path`.
    pub depth: Option<&'a Path>,
}

/// The pinhole intrinsics of `camera` for a `width`×`height` image.
fn intrinsics(camera: &Camera, width: u32, height: u32) -> Result<(f64, f64, f64)> {
    let b = camera.basis(width, height)?;
    if b.orthographic {
        bail!("--transforms describes pinhole cameras; this view is orthographic");
    }
    let fl_x = 0.5 * width as f64 / b.tan_half_fovx as f64;
    let fl_y = 0.5 * height as f64 / b.tan_half_fovy as f64;
    Ok((fl_x, fl_y, 2.0 * (b.tan_half_fovx as f64).atan()))
}

/// `file` relative to the document's folder `dir`, as readers resolve it; a file
/// outside that folder gets its absolute path.
fn relative(file: &Path, dir: &Path) -> Result<String> {
    let file = std::path::absolute(file)?;
    let path = file
        .strip_prefix(std::path::absolute(dir)?)
        .unwrap_or(&file);
    Ok(path.to_string_lossy().into_owned())
}

/// The transforms.json document for `frames`, with file paths relative to `dir` (the
/// folder the document is written to) where the images (and depth files) lie under
/// it. Intrinsics are given once at the top; a frame whose image size or field of view
/// differs from the first's carries its own (nerfstudio reads per-frame intrinsics).
pub fn document(frames: &[Frame], frame: &WorldFrame, dir: &Path) -> Result<Value> {
    let Some(first) = frames.first() else {
        bail!("--transforms: no view was rendered");
    };
    let (fl_x, fl_y, angle_x) = intrinsics(first.camera, first.width, first.height)?;
    let mut out = Vec::with_capacity(frames.len());
    for f in frames {
        let b = f.camera.basis(f.width, f.height)?;
        let (fx, fy, ax) = intrinsics(f.camera, f.width, f.height)?;
        let eye = frame.to_file(b.eye);
        let (u, v, w) = (b.u.as_dvec3(), b.v.as_dvec3(), b.w.as_dvec3());
        // Rows of [u v w eye]: the columns are the camera's axes in the world.
        let m = [
            [u.x, v.x, w.x, eye.x],
            [u.y, v.y, w.y, eye.y],
            [u.z, v.z, w.z, eye.z],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let mut entry = json!({
            "file_path": relative(f.image, dir)?,
            "transform_matrix": m,
        });
        if let Some(depth) = f.depth {
            entry["depth_file_path"] = json!(relative(depth, dir)?);
        }
        if let Some(t) = f.time {
            entry["time"] = json!(t);
        }
        if (fx, fy, f.width, f.height) != (fl_x, fl_y, first.width, first.height) {
            entry["fl_x"] = json!(fx);
            entry["fl_y"] = json!(fy);
            entry["cx"] = json!(0.5 * f.width as f64);
            entry["cy"] = json!(0.5 * f.height as f64);
            entry["w"] = json!(f.width);
            entry["h"] = json!(f.height);
            entry["camera_angle_x"] = json!(ax);
        }
        out.push(entry);
    }
    Ok(json!({
        "camera_angle_x": angle_x,
        "fl_x": fl_x,
        "fl_y": fl_y,
        "cx": 0.5 * first.width as f64,
        "cy": 0.5 * first.height as f64,
        "w": first.width,
        "h": first.height,
        "camera_model": "OPENCV",
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "frames": out,
    }))
}
