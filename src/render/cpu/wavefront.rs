//! The CPU renderer's paths traced in rounds, a batch of them at a time (a "wavefront",
//! Laine, Karras and Aila 2013, "Megakernels considered harmful: wavefront path tracing
//! on GPUs"): each round traces the next ray of every path still going, shades the hits,
//! then traces all the shadow rays those hits asked for, and only then adds each vertex's
//! light. The rays of a round go to `traverse::trace_rays` together, which traces them
//! eight to a packet; neighbouring pixel samples shade neighbouring points whose shadow
//! rays run towards the same lights, and whose mirror rays leave the same surface, so
//! most packets share most of their node visits (docs/throughput.md, "Ray packets on the
//! CPU").
//!
//! A path is the shader's loop (`trace_path` in lib/shade.glsl, `trace_path_pt` in
//! lib/path.glsl) cut where it traces: [`Path::shade`] is the loop's body up to its
//! shadow rays, and the driver adds `weight · (emitted + direct)` once they are
//! answered, as the body does. Each path does the same arithmetic in the same order as
//! alone, so the image is the one of paths traced one by one, but where a packet keeps
//! another primitive at exactly the same distance (`trace_rays`).
use std::ops::Range;

use super::float::{R, V3};
use super::traverse::{trace_rays, AsRay, Hit, Ray, NO_HIT};
use crate::gpu_types::PushConstants;
use crate::scene::flatten::FlatScene;

/// A shadow ray a shading point asks for, and the light it brings if nothing blocks it.
#[derive(Clone, Copy)]
pub struct ShadowRay {
    pub origin: V3,
    pub dir: V3,
    /// How far the ray looks for a blocker (the light's distance, short of its surface).
    pub dist: R,
    /// The light's reflected radiance at the point: BRDF times cosine times irradiance.
    pub light: V3,
    /// A sample of a light with area: these are averaged over the samples taken.
    pub area: bool,
}

impl AsRay for ShadowRay {
    #[inline(always)]
    fn ray(&self) -> Ray {
        Ray {
            origin: self.origin,
            dir: self.dir,
            tmax: self.dist,
            any_hit: true,
        }
    }
}

/// A shaded vertex of a path: it adds `weight · (emitted + direct)` to the path's
/// radiance, `direct` being [`sum_direct`] of its shadow rays.
pub struct Vertex {
    pub weight: V3,
    pub emitted: V3,
    /// The count that the area-light samples are averaged over, where the point samples
    /// lights with area (`None`: no such part, not even a zero one).
    pub area_samples: Option<R>,
}

/// The direct light of a vertex: its unblocked shadow rays' light, the point and
/// directional lights' first, summed in the order they were asked for, then the average
/// of the area-light samples (`direct_light` in shade.glsl; a blocked ray adds nothing).
pub fn sum_direct(rays: &[ShadowRay], blocked: &[bool], area_samples: Option<R>) -> V3 {
    let (mut sum, mut area) = (V3::ZERO, V3::ZERO);
    for (r, _) in rays.iter().zip(blocked).filter(|(_, &b)| !b) {
        if r.area {
            area += r.light;
        } else {
            sum += r.light;
        }
    }
    if let Some(n) = area_samples {
        sum += area / n;
    }
    sum
}

/// One camera sample's path, as the wavefront drives it.
pub trait Path {
    /// The ray whose closest hit the path needs next; `None` once it has ended.
    fn ray(&self) -> Option<(V3, V3)>;
    /// Shades `hit` (or the miss) of [`Path::ray`]: queues the point's shadow rays on
    /// `shadows` and sets up the next ray. Returns the vertex whose light they decide.
    fn shade(
        &mut self,
        scene: &FlatScene,
        pc: &PushConstants,
        hit: &Hit,
        shadows: &mut Vec<ShadowRay>,
    ) -> Vertex;
}

/// The driver's buffers, kept from one batch to the next so that a row allocates them
/// once.
#[derive(Default)]
pub struct Wavefront {
    active: Vec<usize>,
    rays: Vec<Ray>,
    shadows: Vec<ShadowRay>,
    blocked: Vec<bool>,
    vertices: Vec<(usize, Range<usize>, Vertex)>,
}

impl Wavefront {
    /// Traces `paths` to their ends, adding each one's radiance to `radiance` (one entry
    /// per path).
    pub fn trace<P: Path>(
        &mut self,
        scene: &FlatScene,
        pc: &PushConstants,
        paths: &mut [P],
        radiance: &mut [V3],
    ) {
        let Wavefront {
            active,
            rays,
            shadows,
            blocked,
            vertices,
        } = self;
        active.clear();
        active.extend(0..paths.len());
        loop {
            active.retain(|&i| paths[i].ray().is_some());
            if active.is_empty() {
                return;
            }
            rays.clear();
            rays.extend(active.iter().map(|&i| {
                let (origin, dir) = paths[i].ray().expect("retained above");
                Ray {
                    origin,
                    dir,
                    tmax: super::intersect::INF,
                    any_hit: false,
                }
            }));
            shadows.clear();
            vertices.clear();
            trace_rays(scene, pc, rays, |k, hit| {
                let (i, first) = (active[k], shadows.len());
                let vertex = paths[i].shade(scene, pc, &hit, shadows);
                vertices.push((i, first..shadows.len(), vertex));
            });
            blocked.clear();
            trace_rays(scene, pc, shadows, |_, hit| {
                blocked.push(hit.index != NO_HIT)
            });
            for (i, range, v) in vertices.drain(..) {
                let direct = sum_direct(&shadows[range.clone()], &blocked[range], v.area_samples);
                radiance[i] += v.weight * (v.emitted + direct);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{frame_constants, Integrator, RenderSettings};
    use crate::scene::builtin;
    use glam::UVec4;

    use super::super::path::TracedPath;
    use super::super::sample_ray;
    use super::super::shade::WhittedPath;

    /// Every camera sample's path of a small view of `scene`, made by `new`; with the
    /// paths' ray counts once traced.
    fn trace_all<P: Path>(
        scene: &FlatScene,
        pc: &PushConstants,
        new: impl Fn((V3, V3), u32, u32) -> P,
        counts: impl Fn(&P) -> UVec4,
        batch: usize,
    ) -> (Vec<V3>, UVec4) {
        let ortho = scene.camera.ortho_half_height.is_some();
        let mut paths: Vec<P> = (0..pc.height)
            .flat_map(|y| (0..pc.width).map(move |x| (x, y)))
            .flat_map(|(x, y)| (0..pc.spp).map(move |s| (x, y, s)))
            .map(|(x, y, s)| new(sample_ray(pc, ortho, x, y, s), y * pc.width + x, s))
            .collect();
        let mut radiance = vec![V3::ZERO; paths.len()];
        let mut wave = Wavefront::default();
        for (p, l) in paths.chunks_mut(batch).zip(radiance.chunks_mut(batch)) {
            wave.trace(scene, pc, p, l);
        }
        (radiance, paths.iter().map(counts).sum())
    }

    /// A batch of paths gives each path the radiance it has traced alone, one ray at a
    /// time: bit for bit, but where a packet keeps another primitive at exactly the same
    /// distance (`trace_rays`), which must be rare. Over scenes with point, directional
    /// and area lights, mirrors, glass and instances, with both integrators; the views
    /// must take shadow and secondary rays for the comparison to say anything.
    #[test]
    fn paths_in_a_batch_give_what_they_give_alone() {
        let scenes = [
            ("cornell", builtin::cornell()),
            ("spheres", builtin::spheres()),
            ("glass", builtin::glass_scene()),
            ("instances", builtin::instances_scene()),
        ];
        for (name, scene) in scenes {
            let mut scene = FlatScene::from_scene(&scene).unwrap();
            let wide = crate::bvh::BvhLayout::Wide;
            assert_eq!(scene.set_bvh(wide), wide, "{name}: no wide tree");
            for integrator in [Integrator::Whitted, Integrator::Path] {
                let settings = RenderSettings {
                    width: 40,
                    height: 30,
                    spp: 4,
                    light_samples: 2,
                    integrator,
                    ..Default::default()
                };
                let pc = frame_constants(&scene, &settings).unwrap();
                let name = format!("{name}, {integrator:?}");
                let (batched, alone, counts) = match integrator {
                    Integrator::Whitted => {
                        let new = |r, pixel, s| WhittedPath::new(&scene, &pc, r, pixel, s);
                        let counts = |p: &WhittedPath| p.counts;
                        let (b, c) = trace_all(&scene, &pc, new, counts, 64);
                        let (a, c1) = trace_all(&scene, &pc, new, counts, 1);
                        assert_eq!(c.x, c1.x, "{name}: camera rays");
                        (b, a, c)
                    }
                    Integrator::Path => {
                        let new = |r, pixel, s| TracedPath::new(&scene, &pc, r, pixel, s);
                        let counts = |p: &TracedPath| p.counts;
                        let (b, c) = trace_all(&scene, &pc, new, counts, 64);
                        let (a, c1) = trace_all(&scene, &pc, new, counts, 1);
                        assert_eq!(c.x, c1.x, "{name}: camera rays");
                        (b, a, c)
                    }
                };
                assert!(
                    counts.y > counts.x / 4 && counts.z > counts.x / 50,
                    "{name}: too few shadow or secondary rays to compare: {counts}"
                );
                let bits = |v: &V3| v.to_array().map(|c| c.to_bits());
                let differ = batched
                    .iter()
                    .zip(&alone)
                    .filter(|(b, a)| bits(b) != bits(a))
                    .count();
                assert!(
                    differ * 1000 <= batched.len(),
                    "{name}: {differ} of {} paths differ",
                    batched.len()
                );
            }
        }
    }
}
