//! Ray-set cases: axis-parallel rays (1), watertightness (2), self-intersection (3).
//! Traced by the CPU reference in f32 (the shader's arithmetic) and in f64.
use std::collections::HashMap;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::{ErrorStat, Outcome};
use crate::gpu_types::{self as gt, PushConstants, QueryRay};
use crate::render::cpu::{double, single};
use crate::render::gpu::GpuRenderer;
use crate::render::{frame_constants, RenderSettings};
use crate::rng::random;
use crate::scene::builtin::{diffuse, icosphere, quad};
use crate::scene::flatten::FlatScene;
use crate::scene::{Camera, Mesh, Scene, Sphere};

/// A ray of a set: origin, direction, tmax (`f64::MAX`: none), and whether it is a
/// shadow ray (any hit) or a spawning one (report the renderer's spawn point).
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: DVec3,
    pub d: DVec3,
    pub tmax: f64,
    pub any_hit: bool,
    pub spawn: bool,
}

impl Ray {
    fn closest(o: DVec3, d: DVec3) -> Ray {
        Ray {
            o,
            d,
            tmax: f64::MAX,
            any_hit: false,
            spawn: false,
        }
    }
}

/// What a ray found: distance, primitive, and (for spawning rays) the spawn point and
/// the geometric normal facing the ray.
#[derive(Clone, Copy, Debug)]
pub struct Found {
    pub t: f64,
    pub index: u32,
    pub spawn: DVec3,
    pub normal: DVec3,
}

/// Something that traces ray sets: the GPU (`shaders/rays.comp`) or the CPU reference
/// in f32 or f64. Rays are given in f64 and rounded to the precision traced.
pub trait Tracer: Sync {
    fn name(&self) -> &'static str;
    fn trace(&self, scene: &FlatScene, pc: &PushConstants, rays: &[Ray]) -> Vec<Option<Found>>;
}

macro_rules! cpu_tracer {
    ($name:ident, $m:ident, $label:literal) => {
        /// The CPU reference in this precision.
        pub struct $name;
        impl Tracer for $name {
            fn name(&self) -> &'static str {
                $label
            }
            fn trace(&self, s: &FlatScene, pc: &PushConstants, rays: &[Ray]) -> Vec<Option<Found>> {
                use $m::float::{from_f64, to_f64, R};
                rays.par_iter()
                    .map(|r| {
                        let tmax = if r.tmax >= f64::MAX {
                            $m::float::INF
                        } else {
                            r.tmax as R
                        };
                        let (o, d) = (from_f64(r.o), from_f64(r.d));
                        let h = $m::traverse::trace_ray(s, pc, o, d, tmax, r.any_hit);
                        if h.index == $m::traverse::NO_HIT {
                            return None;
                        }
                        let (mut spawn, mut normal) = (DVec3::ZERO, DVec3::ZERO);
                        if r.spawn {
                            let sp = $m::shade::surface_point(s, o, d, &h);
                            spawn = to_f64($m::intersect::offset_ray(sp.p, sp.ng, sp.err));
                            normal = to_f64(sp.ng);
                        }
                        Some(Found {
                            t: h.t as f64,
                            index: h.index,
                            spawn,
                            normal,
                        })
                    })
                    .collect()
            }
        }
    };
}
cpu_tracer!(CpuF32, single, "CPU f32");
cpu_tracer!(CpuF64, double, "CPU f64");

/// The GPU path: `shaders/rays.comp` through [`GpuRenderer::trace_rays`].
pub struct Gpu<'a>(pub &'a GpuRenderer);

impl Tracer for Gpu<'_> {
    fn name(&self) -> &'static str {
        "GPU f32"
    }
    fn trace(&self, s: &FlatScene, _pc: &PushConstants, rays: &[Ray]) -> Vec<Option<Found>> {
        let q: Vec<QueryRay> = rays
            .iter()
            .map(|r| QueryRay {
                origin: r.o.as_vec3().to_array(),
                tmax: if r.tmax >= f64::MAX {
                    f32::MAX
                } else {
                    r.tmax as f32
                },
                dir: r.d.as_vec3().to_array(),
                flags: ((r.any_hit as u32) * gt::QUERY_ANY_HIT)
                    | ((r.spawn as u32) * gt::QUERY_SPAWN),
            })
            .collect();
        let hits = self
            .0
            .trace_rays(s, &q)
            .expect("the GPU traces the ray set");
        hits.iter()
            .map(|h| {
                (h.t >= 0.0).then(|| Found {
                    t: h.t as f64,
                    index: h.index,
                    spawn: Vec3::from_array(h.point).as_dvec3(),
                    normal: Vec3::from_array(h.normal).as_dvec3(),
                })
            })
            .collect()
    }
}

fn flat_of(meshes: Vec<Mesh>, spheres: Vec<Sphere>) -> (FlatScene, PushConstants) {
    let camera = Camera {
        eye: Vec3::new(0.0, 0.0, 10.0),
        center: Vec3::ZERO,
        up: Vec3::Y,
        fovy_deg: 40.0,
        ortho_half_height: None,
    };
    let scene = Scene {
        materials: vec![diffuse([0.5; 3])],
        meshes,
        spheres,
        ..Scene::empty("rays", camera)
    };
    let flat = FlatScene::from_scene(&scene).expect("a valid test scene");
    let pc = frame_constants(&flat, &RenderSettings::default()).expect("valid settings");
    (flat, pc)
}

/// The closed cube [−1, 1]³ as 12 triangles.
pub fn cube() -> Mesh {
    let v = Vec3::new;
    let faces = [
        [
            v(-1., -1., 1.),
            v(1., -1., 1.),
            v(1., 1., 1.),
            v(-1., 1., 1.),
        ],
        [
            v(1., -1., -1.),
            v(-1., -1., -1.),
            v(-1., 1., -1.),
            v(1., 1., -1.),
        ],
        [
            v(1., -1., 1.),
            v(1., -1., -1.),
            v(1., 1., -1.),
            v(1., 1., 1.),
        ],
        [
            v(-1., -1., -1.),
            v(-1., -1., 1.),
            v(-1., 1., 1.),
            v(-1., 1., -1.),
        ],
        [
            v(-1., 1., 1.),
            v(1., 1., 1.),
            v(1., 1., -1.),
            v(-1., 1., -1.),
        ],
        [
            v(-1., -1., -1.),
            v(1., -1., -1.),
            v(1., -1., 1.),
            v(-1., -1., 1.),
        ],
    ];
    let mut m = Mesh {
        uv: Default::default(),
        colors: None,
        tangents: None,
        positions: vec![],
        normals: None,
        indices: vec![],
        material: 0,
    };
    for f in faces {
        let q = quad(f[0], f[1], f[2], f[3], 0);
        let base = m.positions.len() as u32;
        m.positions.extend(q.positions);
        m.indices
            .extend(q.indices.iter().map(|t| t.map(|i| i + base)));
    }
    weld(m)
}

/// Merges bitwise-equal positions, so that neighbouring triangles share vertex indices.
fn weld(m: Mesh) -> Mesh {
    let mut index: HashMap<[u32; 3], u32> = HashMap::new();
    let mut positions = Vec::new();
    let remap: Vec<u32> = m
        .positions
        .iter()
        .map(|p| {
            *index
                .entry(p.to_array().map(f32::to_bits))
                .or_insert_with(|| {
                    positions.push(*p);
                    positions.len() as u32 - 1
                })
        })
        .collect();
    Mesh {
        positions,
        indices: m
            .indices
            .iter()
            .map(|t| t.map(|i| remap[i as usize]))
            .collect(),
        ..m
    }
}

/// Case 1: rays along ±x, ±y, ±z with the other components +0 or −0, from origins on a
/// grid that includes the cube's slab planes exactly (|u| = 1: rays running along its
/// faces and edges). A ray with |u|, |v| ≤ 1 must hit at t = 4 (to within 4 ulps), one
/// outside must miss; no distance may be NaN.
pub fn axis_parallel(tr: &dyn Tracer) -> Outcome {
    let (flat, pc) = flat_of(vec![cube()], vec![]);
    let grid = [-1.5, -1.0, -0.999, -0.5, 0.0, 0.5, 0.999, 1.0, 1.5];
    let mut rays = Vec::new();
    let mut expect = Vec::new();
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            for zeros in [(0.0, 0.0), (0.0, -0.0), (-0.0, 0.0), (-0.0, -0.0)] {
                for &a in &grid {
                    for &b in &grid {
                        let (ua, ub) = ((axis + 1) % 3, (axis + 2) % 3);
                        let mut d = DVec3::ZERO;
                        d[axis] = sign;
                        d[ua] = zeros.0;
                        d[ub] = zeros.1;
                        let mut o = DVec3::ZERO;
                        o[axis] = -5.0 * sign;
                        o[ua] = a;
                        o[ub] = b;
                        rays.push(Ray::closest(o, d));
                        expect.push(f64::abs(a) <= 1.0 && f64::abs(b) <= 1.0);
                    }
                }
            }
        }
    }
    let found = tr.trace(&flat, &pc, &rays);
    let (mut wrong, mut nan, mut err_max, mut err_sum) = (0u64, 0u64, 0.0f64, 0.0);
    for (f, &e) in found.iter().zip(&expect) {
        match f {
            Some(h) if h.t.is_nan() => nan += 1,
            Some(h) if e => {
                let err = (h.t - 4.0).abs() / 4.0;
                err_max = err_max.max(err);
                err_sum += err;
                if err > 4.0 * f32::EPSILON as f64 {
                    wrong += 1;
                }
            }
            None if !e => {}
            _ => wrong += 1,
        }
    }
    let n = rays.len() as u64;
    let stat = Some(ErrorStat {
        max: err_max,
        mean: err_sum / n as f64,
        beyond: wrong as f64 / n as f64,
    });
    let gpu = tr.name().starts_with("GPU");
    Outcome {
        case: 1,
        name: format!(
            "axis-parallel rays, ±0 components, origins on slab planes ({})",
            tr.name()
        ),
        reference: "exact: hit at t = 4 iff |u|, |v| ≤ 1".into(),
        rays: n,
        gpu: if gpu { stat } else { None },
        cpu: if gpu { None } else { stat },
        nan_inf: nan,
        leaks: Some(wrong),
        acne: None,
        bound: "0 NaN, 0 missed or false hits, |Δt|/t ≤ 4ε".into(),
        pass: nan == 0 && wrong == 0,
        note: "leaks column: missed or false hits; error columns: |Δt|/t".into(),
    }
}

/// The textbook Möller–Trumbore test, kept only as the baseline of the leak count.
fn moller_trumbore(o: Vec3, d: Vec3, a: Vec3, b: Vec3, c: Vec3) -> bool {
    let (ab, ac, ap) = (b - a, c - a, o - a);
    let f = d.cross(ac);
    let g = ap.cross(ab);
    let det = f.dot(ab);
    if det == 0.0 {
        return false;
    }
    let inv = 1.0 / det;
    let (t, u, v) = (g.dot(ac) * inv, f.dot(ap) * inv, g.dot(d) * inv);
    u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0
}

/// Targets on a mesh: points on edges shared by exactly two triangles, and vertices
/// all of whose edges are (the mesh is closed around them); each with the triangles
/// around it.
fn targets(m: &Mesh, per_edge: u32) -> Vec<(Vec3, Vec<usize>)> {
    let mut edges: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    let mut fans: HashMap<u32, Vec<usize>> = HashMap::new();
    for (k, t) in m.indices.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push(k);
            fans.entry(a).or_default().push(k);
        }
    }
    let mut out = Vec::new();
    let mut open_vertex = std::collections::HashSet::new();
    for (&(a, b), t) in &edges {
        if t.len() != 2 {
            open_vertex.insert(a);
            open_vertex.insert(b);
        }
    }
    let mut keys: Vec<_> = edges.into_iter().filter(|(_, t)| t.len() == 2).collect();
    keys.sort();
    for (i, ((a, b), tris)) in keys.into_iter().enumerate() {
        let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
        for j in 0..per_edge {
            // Away from the ends, which are vertex targets with their whole fan.
            let s = 0.1 + 0.8 * random(0x1eaf, i as u32, j, 0);
            out.push((pa + s * (pb - pa), tris.clone()));
        }
    }
    let mut fans: Vec<_> = fans
        .into_iter()
        // A vertex with fewer than three triangles is a fold, not a closed fan.
        .filter(|(v, t)| !open_vertex.contains(v) && t.len() >= 3)
        .collect();
    fans.sort();
    for (v, tris) in fans {
        out.push((m.positions[v as usize], tris));
    }
    out
}

/// Case 2: rays from outside aimed at points on the shared edges and at the vertices of
/// closed meshes, through faces that all face the origin: each must hit the mesh no
/// further than the target (else it leaked through). Also counted, as the baseline:
/// rays that pass between the target's own triangles under the textbook Möller–Trumbore test.
pub fn watertight(tr: &dyn Tracer, name: &str, mesh: &Mesh, rays_per_target: u32) -> Outcome {
    let (flat, pc) = flat_of(vec![mesh.clone()], vec![]);
    let centre = mesh.positions.iter().copied().sum::<Vec3>() / mesh.positions.len() as f32;
    let radius = mesh
        .positions
        .iter()
        .map(|p| (*p - centre).length())
        .fold(0.0, f32::max);
    let tris: Vec<[Vec3; 3]> = mesh
        .indices
        .iter()
        .map(|t| t.map(|i| mesh.positions[i as usize]))
        .collect();
    let normal = |k: usize| (tris[k][1] - tris[k][0]).cross(tris[k][2] - tris[k][0]);
    let per_edge = 4;
    let tg = targets(mesh, per_edge);
    // (ray, distance to the target, the target's triangles)
    let set: Vec<(Ray, f64, usize)> = tg
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, (p, around))| {
            let mut out = Vec::new();
            for j in 0..rays_per_target {
                let r = |k| random(0xface, i as u32, j, k) as f64;
                // A uniform direction, then the origin 3 radii out along it.
                let z = 2.0 * r(0) - 1.0;
                let phi = 2.0 * std::f64::consts::PI * r(1);
                let s = (1.0 - z * z).max(0.0).sqrt();
                let dir = DVec3::new(s * phi.cos(), s * phi.sin(), z);
                let o = centre.as_dvec3() + 3.0 * radius as f64 * dir;
                let to = p.as_dvec3() - o;
                // Only rays entering through faces that all face the origin, with a
                // cosine of 10⁻² or more: rounding the ray to f32 moves where it crosses
                // the surface by up to |o − p|·2ε/cos ≈ 4·10⁻⁶ here, and a ray that
                // grazes more could cross beyond the target's own faces (or pass just
                // outside the solid), which is no leak. Edge targets stay a tenth of the
                // edge (≥ 2·10⁻⁵ on the bunny) from its ends for the same reason.
                let entering = |k: usize| {
                    let n = normal(k).as_dvec3();
                    n.dot(-to) > 1e-2 * n.length() * to.length()
                };
                if around.iter().all(|&k| entering(k)) {
                    let dist = to.length();
                    out.push((Ray::closest(o, to / dist), dist, i));
                }
            }
            out
        })
        .collect();
    let rays: Vec<Ray> = set.iter().map(|x| x.0).collect();
    let found = tr.trace(&flat, &pc, &rays);
    let escaped: Vec<usize> = found
        .iter()
        .zip(&set)
        .enumerate()
        .filter(|(_, (f, (_, dist, _)))| !matches!(f, Some(h) if h.t <= dist * (1.0 + 1e-4)))
        .map(|(k, _)| k)
        .collect();
    // A ray the f64 reference also sees escape went through a crack of the mesh itself
    // (scanned meshes have some: vertices a hair apart, not shared), not through the
    // renderer's arithmetic: counted apart.
    let again: Vec<Ray> = escaped.iter().map(|&k| set[k].0).collect();
    let cracks = CpuF64
        .trace(&flat, &pc, &again)
        .iter()
        .zip(&escaped)
        .filter(|(f, &k)| !matches!(f, Some(h) if h.t <= set[k].1 * (1.0 + 1e-4)))
        .count() as u64;
    let leaks = escaped.len() as u64 - cracks;
    // The baseline: the textbook Möller–Trumbore test on the target's own triangles.
    let mt = set
        .par_iter()
        .filter(|(ray, _, i)| {
            let (of, df) = (ray.o.as_vec3(), ray.d.as_vec3());
            !tg[*i]
                .1
                .iter()
                .any(|&k| moller_trumbore(of, df, tris[k][0], tris[k][1], tris[k][2]))
        })
        .count();
    Outcome {
        case: 2,
        name: format!(
            "watertight: {name} ({} triangles, {})",
            mesh.indices.len(),
            tr.name()
        ),
        reference: "a ray through front faces must hit by the target".into(),
        rays: rays.len() as u64,
        gpu: None,
        cpu: None,
        nan_inf: found
            .iter()
            .filter(|f| f.is_some_and(|h| h.t.is_nan()))
            .count() as u64,
        leaks: Some(leaks),
        acne: None,
        bound: "0 leaks".into(),
        pass: leaks == 0,
        note: format!(
            "textbook Möller–Trumbore on the same rays: {mt} leaks; through cracks of the mesh (f64 escapes too): {cracks}"
        ),
    }
}

/// Case 3: shadow and secondary rays leaving surfaces at coordinates of magnitude
/// `scale`, at elevations from 10⁻⁴ rad (grazing) to 1.5 rad above the surface: from a
/// lone triangle or sphere nothing can be hit, so every hit is acne.
pub fn acne(tr: &dyn Tracer, scale: f64, sphere: bool, n: u32) -> Outcome {
    let s = scale as f32;
    let c = Vec3::new(0.7, -0.3, 0.55) * s;
    let (meshes, spheres) = if sphere {
        (
            vec![],
            vec![Sphere {
                center: c,
                radius: 0.6 * s,
                material: 0,
            }],
        )
    } else {
        let tri = Mesh {
            uv: Default::default(),
            colors: None,
            tangents: None,
            positions: vec![
                c + Vec3::new(-0.9, -0.2, 0.3) * s,
                c + Vec3::new(0.8, -0.5, 0.1) * s,
                c + Vec3::new(0.1, 0.9, -0.4) * s,
            ],
            normals: None,
            indices: vec![[0, 1, 2]],
            material: 0,
        };
        (vec![tri], vec![])
    };
    let (flat, pc) = flat_of(meshes, spheres);
    let elevations: [f64; 6] = [1e-4, 1e-3, 1e-2, 0.1, 0.5, 1.5];
    // Camera rays from random points 3 sizes away, aimed near the centre; each hit is
    // made into the renderer's spawn point.
    let r = |i: u32, k: u32| random(0xac9e, i, 0, k) as f64;
    let primaries: Vec<Ray> = (0..n)
        .map(|i| {
            let z = 2.0 * r(i, 0) - 1.0;
            let phi = 2.0 * std::f64::consts::PI * r(i, 1);
            let sz = (1.0 - z * z).max(0.0).sqrt();
            let dir = DVec3::new(sz * phi.cos(), sz * phi.sin(), z);
            let target = c.as_dvec3()
                + 0.3 * scale * DVec3::new(r(i, 2) - 0.5, r(i, 3) - 0.5, r(i, 4) - 0.5);
            let o = target + 3.0 * scale * dir;
            Ray {
                spawn: true,
                ..Ray::closest(o, (target - o).normalize())
            }
        })
        .collect();
    let spawned = tr.trace(&flat, &pc, &primaries);
    // From each spawn point, rays leaving the surface at every elevation.
    let mut shadow = Vec::new();
    for (i, h) in spawned.iter().enumerate() {
        let Some(h) = h else { continue };
        let (t1, t2) = crate::render::cpu::double::area::basis(h.normal);
        for (k, e) in elevations.iter().enumerate() {
            let a = 2.0 * std::f64::consts::PI * r(i as u32, 5 + k as u32);
            let l = (e.cos() * (a.cos() * t1 + a.sin() * t2) + e.sin() * h.normal).normalize();
            shadow.push(Ray {
                any_hit: true,
                ..Ray::closest(h.spawn, l)
            });
        }
    }
    let acne = tr
        .trace(&flat, &pc, &shadow)
        .iter()
        .filter(|f| f.is_some())
        .count() as u64;
    let rays = shadow.len() as u64;
    Outcome {
        case: 3,
        name: format!(
            "self-intersection: {} at coordinates ~{scale:e} ({})",
            if sphere { "sphere" } else { "triangle" },
            tr.name()
        ),
        reference: "a lone convex surface: any hit is acne".into(),
        rays,
        gpu: None,
        cpu: None,
        nan_inf: 0,
        leaks: None,
        acne: Some(acne),
        bound: "0 acne".into(),
        pass: acne == 0 && rays > 0,
        note: "elevations 1e-4 … 1.5 rad".into(),
    }
}

/// Every ray-set case: on the GPU when given, and by the CPU reference in f32 and f64.
pub fn all(gpu: Option<&GpuRenderer>, quick: bool) -> Vec<Outcome> {
    let gpu = gpu.map(Gpu);
    let mut tracers: Vec<(&dyn Tracer, u32)> = vec![(&CpuF32, 1), (&CpuF64, 4)];
    if let Some(g) = &gpu {
        tracers.insert(0, (g, 1));
    }
    let mut out = Vec::new();
    for (t, _) in &tracers {
        out.push(axis_parallel(*t));
    }
    let per_target = if quick { 8 } else { 64 };
    let mut meshes = vec![
        ("cube".to_string(), cube()),
        ("icosphere".to_string(), weld(icosphere(4, false, 0))),
    ];
    if let Some(bunny) = bunny() {
        meshes.push(("bunny".to_string(), bunny));
    }
    for (name, m) in &meshes {
        for (t, div) in &tracers {
            out.push(watertight(*t, name, m, (per_target / div).max(1)));
        }
    }
    let n = if quick { 2_000 } else { 20_000 };
    for scale in [1e-3, 1.0, 1e3, 1e6] {
        for sphere in [false, true] {
            for (t, div) in &tracers {
                out.push(acne(*t, scale, sphere, n / div));
            }
        }
    }
    out
}

/// The Stanford bunny as one welded mesh, if the sample models are present
/// ([`crate::sample_models`]).
fn bunny() -> Option<Mesh> {
    let path = crate::sample_models::path("bench/bunny/bunny.glb");
    let loaded = crate::scene::gltf::load(&path, &Default::default()).ok()?;
    let mut scene = loaded.scene.without_instancing();
    let m = scene.meshes.drain(..).reduce(|mut a, b| {
        let base = a.positions.len() as u32;
        a.positions.extend(b.positions);
        a.indices
            .extend(b.indices.iter().map(|t| t.map(|i| i + base)));
        a
    })?;
    Some(weld(Mesh { normals: None, ..m }))
}
