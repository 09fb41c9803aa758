//! The frame loop: one camera ray per pixel sample, exactly as `main()` in
//! `shaders/trace.comp`, parallel over rows with rayon; each row's paths are traced a run
//! of samples at a time by the wavefront (`wavefront.rs`).
use glam::UVec4;
use rayon::prelude::*;

use super::float::{v3, R, V2, V3};
use super::wavefront::Wavefront;
use super::{path, shade};
use crate::gpu_types::PushConstants;
use crate::render::control::{Cancel, Interrupted, Progress};
use crate::render::Integrator;
use crate::rng::pixel_jitter;
use crate::scene::flatten::FlatScene;

/// Paths traced together at most (unless one pixel has more samples): a run of pixels
/// of a row.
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
    let rows: Option<Vec<Row>> = (0..h)
        .into_par_iter()
        .map(|y| render_row(scene, pc, integrator, y, RAYS_PER_RUN, cancel, progress))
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

/// Row `y` of the image, its paths traced `run` camera samples at a time (at least one
/// pixel's); `None` once `cancel` is set.
fn render_row(
    scene: &FlatScene,
    pc: &PushConstants,
    integrator: Integrator,
    y: usize,
    run: usize,
    cancel: &Cancel,
    progress: &Progress,
) -> Option<Row> {
    // The row is traced a run of pixels at a time, each pixel's samples in order, and
    // each run's paths together (`wavefront.rs`): a pixel's samples mostly meet the same
    // nodes and textures, and their shadow and mirror rays run side by side. Sweeping the
    // row once per sample instead took about 1.2× the time from 2 spp up.
    let (w, spp) = (pc.width as usize, pc.spp as usize);
    let ortho = scene.camera.ortho_half_height.is_some();
    let run = (run / spp).max(1);
    let mut sums = vec![V3::ZERO; w];
    let mut totals = [0u64; 4];
    let mut wave = Wavefront::default();
    let mut radiance = Vec::with_capacity(run * spp);
    for start in (0..w).step_by(run) {
        if cancel.is_cancelled() {
            return None;
        }
        let pixels = start..(start + run).min(w);
        let samples = pixels
            .clone()
            .flat_map(|x| (0..pc.spp).map(move |s| (x as u32, s)));
        let pixel = |x: u32| y as u32 * pc.width + x;
        let camera = |x: u32, s: u32| sample_ray(pc, ortho, x, y as u32, s);
        radiance.clear();
        radiance.resize(pixels.len() * spp, V3::ZERO);
        let counts: Vec<UVec4> = match integrator {
            Integrator::Whitted => {
                let mut paths: Vec<_> = samples
                    .map(|(x, s)| shade::WhittedPath::new(scene, pc, camera(x, s), pixel(x), s))
                    .collect();
                wave.trace(scene, pc, &mut paths, &mut radiance);
                paths.iter().map(|p| p.counts).collect()
            }
            Integrator::Path => {
                let mut paths: Vec<_> = samples
                    .map(|(x, s)| path::TracedPath::new(scene, pc, camera(x, s), pixel(x), s))
                    .collect();
                wave.trace(scene, pc, &mut paths, &mut radiance);
                paths.iter().map(|p| p.counts).collect()
            }
        };
        for (i, (l, c)) in radiance.iter().zip(counts).enumerate() {
            sums[start + i / spp] += *l;
            for (t, c) in totals.iter_mut().zip(c.to_array()) {
                *t += c as u64;
            }
        }
        progress.advance((pixels.len() * spp) as u64);
    }
    let row = sums.iter().map(|&v| (v / pc.spp as R).to_array()).collect();
    Some((row, totals))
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
