//! The frame loop: one camera ray per pixel sample, exactly as `main()` in
//! `shaders/trace.comp`, parallel over rows with rayon; each row's camera rays are traced
//! a run at a time by `traverse::trace_rays`.
use glam::UVec4;
use rayon::prelude::*;

use super::float::{v3, R, V2, V3};
use super::intersect::INF;
use super::traverse::{self, Ray};
use super::{path, shade};
use crate::gpu_types::PushConstants;
use crate::render::control::{Cancel, Interrupted, Progress};
use crate::render::Integrator;
use crate::rng::pixel_jitter;
use crate::scene::flatten::FlatScene;

/// Camera rays traced together at most (unless one pixel has more samples): a run of
/// pixels of a row.
const RAYS_PER_RUN: usize = 64;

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

/// As [`render`], stopping between runs of pixels once `cancel` is set (no image then),
/// and reporting each run's samples to `progress`.
pub fn render_controlled(
    scene: &FlatScene,
    pc: &PushConstants,
    integrator: Integrator,
    cancel: &Cancel,
    progress: &Progress,
) -> Result<(Vec<[R; 3]>, [u64; 4]), Interrupted> {
    cancel.check()?;
    let (w, h) = (pc.width as usize, pc.height as usize);
    let ortho = scene.camera.ortho_half_height.is_some();
    let rows: Option<Vec<Row>> = (0..h)
        .into_par_iter()
        .map(|y| {
            // The row's camera rays are traced together, a run of pixels at a time, each
            // pixel's samples in order (most of a frame's rays that miss the scene are
            // camera rays, and `trace_rays` answers those four at a time); each sample
            // is shaded from its hit as soon as it is traced, so pixels and samples come
            // in the order of a loop over pixels, then samples. That keeps a pixel's
            // samples together, which mostly meet the same nodes and textures: sweeping
            // the row once per sample instead takes about 1.2× the time from 2 spp up.
            let spp = pc.spp as usize;
            let run = (RAYS_PER_RUN / spp).max(1);
            let mut sums = vec![V3::ZERO; w];
            let mut totals = [0u64; 4];
            let mut rays = Vec::with_capacity(run * spp);
            for start in (0..w).step_by(run) {
                if cancel.is_cancelled() {
                    return None;
                }
                let pixels = start..(start + run).min(w);
                rays.clear();
                for x in pixels.clone() {
                    rays.extend((0..pc.spp).map(|s| {
                        let (origin, dir) = sample_ray(pc, ortho, x as u32, y as u32, s);
                        Ray {
                            origin,
                            dir,
                            tmax: INF,
                            any_hit: false,
                        }
                    }));
                }
                traverse::trace_rays(scene, pc, &rays, |i, hit| {
                    let (x, s) = (start + i / spp, (i % spp) as u32);
                    let (r, pixel) = (&rays[i], y as u32 * pc.width + x as u32);
                    let (first, mut counts) = (Some(hit), UVec4::ZERO);
                    sums[x] += match integrator {
                        Integrator::Whitted => shade::trace_path(
                            scene,
                            pc,
                            (r.origin, r.dir, first),
                            pixel,
                            s,
                            &mut counts,
                        ),
                        Integrator::Path => {
                            path::trace(scene, pc, (r.origin, r.dir, first), pixel, s, &mut counts)
                        }
                    };
                    for (t, c) in totals.iter_mut().zip(counts.to_array()) {
                        *t += c as u64;
                    }
                });
                progress.advance((pixels.len() * spp) as u64);
            }
            let row = sums.iter().map(|&v| (v / pc.spp as R).to_array()).collect();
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

/// The camera ray of sample `s` of pixel (x, y), as `main()` in `shaders/trace.comp`
/// makes it: through the pixel's centre for one sample, else jittered within it.
pub fn sample_ray(pc: &PushConstants, orthographic: bool, x: u32, y: u32, s: u32) -> (V3, V3) {
    let jitter = if pc.spp == 1 {
        V2::splat(0.5)
    } else {
        let [jx, jy] = pixel_jitter(pc.seed, y * pc.width + x, s);
        V2::new(jx as R, jy as R)
    };
    camera_ray(pc, orthographic, V2::new(x as R, y as R) + jitter)
}
