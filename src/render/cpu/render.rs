//! The frame loop: one camera ray per pixel sample, exactly as `main()` in
//! `shaders/trace.comp`, parallel over rows with rayon.
use glam::UVec4;
use rayon::prelude::*;

use super::float::{v3, R, V2, V3};
use super::{path, shade};
use crate::gpu_types::PushConstants;
use crate::render::control::{Cancel, Interrupted, Progress};
use crate::render::Integrator;
use crate::rng::pixel_jitter;
use crate::scene::flatten::FlatScene;

/// One rendered row and its ray counts.
type Row = (Vec<[R; 3]>, [u64; 4]);

/// Renders the whole image; returns linear RGB (row-major, top row first) and the ray
/// counts (primary, shadow, secondary, dropped).
pub fn render(
    scene: &FlatScene,
    pc: &PushConstants,
    integrator: Integrator,
) -> (Vec<[R; 3]>, [u64; 4]) {
    render_controlled(scene, pc, integrator, &Cancel::new(), &Progress::hidden())
        .expect("a fresh Cancel is never set")
}

/// As [`render`], stopping between pixels once `cancel` is set (no image then), and
/// reporting each pixel's samples to `progress`.
pub fn render_controlled(
    scene: &FlatScene,
    pc: &PushConstants,
    integrator: Integrator,
    cancel: &Cancel,
    progress: &Progress,
) -> Result<(Vec<[R; 3]>, [u64; 4]), Interrupted> {
    cancel.check()?;
    let (w, h) = (pc.width as usize, pc.height as usize);
    let rows: Option<Vec<Row>> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut row = Vec::with_capacity(w);
            let mut totals = [0u64; 4];
            for x in 0..w {
                if cancel.is_cancelled() {
                    return None;
                }
                let mut counts = UVec4::ZERO;
                row.push(
                    render_pixel(scene, pc, integrator, x as u32, y as u32, &mut counts).to_array(),
                );
                for (t, c) in totals.iter_mut().zip(counts.to_array()) {
                    *t += c as u64;
                }
                progress.advance(pc.spp as u64);
            }
            Some((row, totals))
        })
        .collect();
    let rows = rows.ok_or(Interrupted)?;
    let mut pixels = Vec::with_capacity(w * h);
    let mut counts = [0u64; 4];
    for (row, c) in rows {
        pixels.extend(row);
        for (t, c) in counts.iter_mut().zip(c) {
            *t += c;
        }
    }
    Ok((pixels, counts))
}

/// The camera ray `(origin, dir)` through image position `ij`, in pixels from the
/// top-left corner (`camera_ray` in `shaders/lib/camera.glsl`, the same arithmetic).
pub fn camera_ray(pc: &PushConstants, orthographic: bool, ij: V2) -> (V3, V3) {
    let half_w = pc.width as R * 0.5;
    let half_h = pc.height as R * 0.5;
    let (eye, us, vs, w) = (v3(pc.eye), v3(pc.u_scaled), v3(pc.v_scaled), v3(pc.w));
    let sx = (ij.x - half_w) / half_w;
    let sy = (half_h - ij.y) / half_h;
    if orthographic {
        (eye + sx * us + sy * vs, -w)
    } else {
        (eye, (sx * us + sy * vs - w).normalize())
    }
}

/// One pixel, exactly as `main()` in `shaders/trace.comp`.
pub fn render_pixel(
    scene: &FlatScene,
    pc: &PushConstants,
    integrator: Integrator,
    x: u32,
    y: u32,
    counts: &mut UVec4,
) -> V3 {
    let pixel_index = y * pc.width + x;
    let ortho = scene.camera.ortho_half_height.is_some();
    let mut sum = V3::ZERO;
    for s in 0..pc.spp {
        let jitter = if pc.spp == 1 {
            V2::splat(0.5)
        } else {
            let [jx, jy] = pixel_jitter(pc.seed, pixel_index, s);
            V2::new(jx as R, jy as R)
        };
        let (origin, dir) = camera_ray(pc, ortho, V2::new(x as R, y as R) + jitter);
        sum += match integrator {
            Integrator::Whitted => {
                shade::trace_path(scene, pc, origin, dir, pixel_index, s, counts)
            }
            Integrator::Path => path::trace(scene, pc, origin, dir, pixel_index, s, counts),
        };
    }
    sum / pc.spp as R
}
