//! Ray-set cases: axis-parallel rays (1), watertightness (2), self-intersection (3).
//! Traced by the CPU reference in f32 (the shader's arithmetic) and in f64.
use std::collections::HashMap;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::{ErrorStat, Outcome};
use crate::gpu_types::PushConstants;
use crate::render::cpu::{double, single};
use crate::render::{frame_constants, RenderSettings};
use crate::rng::random;
use crate::scene::builtin::{diffuse, icosphere, quad};
use crate::scene::flatten::FlatScene;
use crate::scene::{Camera, Mesh, Scene, Sphere};

/// One precision of the CPU reference, for the ray sets (rays are given in f64 and
/// rounded to the precision traced).
pub trait Precision: Sync {
    const NAME: &'static str;
    /// Closest (or any) hit for `0 < t < tmax`: (t, prim index).
    fn trace(
        s: &FlatScene,
        pc: &PushConstants,
        o: DVec3,
        d: DVec3,
        tmax: f64,
        any: bool,
    ) -> Option<(f64, u32)>;
    /// The first hit of the ray, made into the renderer's spawn point for secondary and
    /// shadow rays (the surface point, offset along the geometric normal facing the
    /// ray), with that normal.
    fn spawn(s: &FlatScene, pc: &PushConstants, o: DVec3, d: DVec3) -> Option<(DVec3, DVec3)>;
}

macro_rules! precision {
    ($name:ident, $m:ident, $label:literal) => {
        pub struct $name;
        impl Precision for $name {
            const NAME: &'static str = $label;
            fn trace(
                s: &FlatScene,
                pc: &PushConstants,
                o: DVec3,
                d: DVec3,
                tmax: f64,
                any: bool,
            ) -> Option<(f64, u32)> {
                use $m::float::{from_f64, R};
                let tmax = if tmax >= f64::MAX {
                    $m::float::INF
                } else {
                    tmax as R
                };
                let h = $m::traverse::trace_ray(s, pc, from_f64(o), from_f64(d), tmax, any);
                (h.index != $m::traverse::NO_HIT).then_some((h.t as f64, h.index))
            }
            fn spawn(
                s: &FlatScene,
                pc: &PushConstants,
                o: DVec3,
                d: DVec3,
            ) -> Option<(DVec3, DVec3)> {
                use $m::float::{from_f64, to_f64, INF};
                let (o, d) = (from_f64(o), from_f64(d));
                let h = $m::traverse::trace_ray(s, pc, o, d, INF, false);
                if h.index == $m::traverse::NO_HIT {
                    return None;
                }
                let sp = $m::shade::surface_point(s, o, d, &h);
                Some((
                    to_f64($m::intersect::offset_ray(sp.p, sp.ng, sp.err)),
                    to_f64(sp.ng),
                ))
            }
        }
    };
}
precision!(F32, single, "f32");
precision!(F64, double, "f64");

fn flat_of(meshes: Vec<Mesh>, spheres: Vec<Sphere>) -> (FlatScene, PushConstants) {
    let scene = Scene {
        name: "rays".into(),
        camera: Camera {
            eye: Vec3::new(0.0, 0.0, 10.0),
            center: Vec3::ZERO,
            up: Vec3::Y,
            fovy_deg: 40.0,
            ortho_half_height: None,
        },
        materials: vec![diffuse([0.5; 3])],
        meshes,
        instanced: vec![],
        spheres,
        planes: vec![],
        lights: vec![],
        background: Vec3::ZERO,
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
pub fn axis_parallel<P: Precision>() -> Outcome {
    let (flat, pc) = flat_of(vec![cube()], vec![]);
    let grid = [-1.5, -1.0, -0.999, -0.5, 0.0, 0.5, 0.999, 1.0, 1.5];
    let (mut rays, mut wrong, mut nan, mut err_max, mut err_sum) = (0u64, 0u64, 0u64, 0.0f64, 0.0);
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
                        let expect = f64::abs(a) <= 1.0 && f64::abs(b) <= 1.0;
                        rays += 1;
                        match P::trace(&flat, &pc, o, d, f64::MAX, false) {
                            Some((t, _)) if t.is_nan() => nan += 1,
                            Some((t, _)) if expect => {
                                let e = (t - 4.0).abs() / 4.0;
                                err_max = err_max.max(e);
                                err_sum += e;
                                if e > 4.0 * f32::EPSILON as f64 {
                                    wrong += 1;
                                }
                            }
                            None if !expect => {}
                            _ => wrong += 1,
                        }
                    }
                }
            }
        }
    }
    Outcome {
        case: 1,
        name: format!(
            "axis-parallel rays, ±0 components, origins on slab planes ({})",
            P::NAME
        ),
        reference: "exact: hit at t = 4 iff |u|, |v| ≤ 1".into(),
        rays,
        gpu: None,
        cpu: Some(ErrorStat {
            max: err_max,
            mean: err_sum / rays as f64,
            beyond: wrong as f64 / rays as f64,
        }),
        nan_inf: nan,
        leaks: Some(wrong),
        acne: None,
        bound: "0 NaN, 0 missed or false hits, |Δt|/t ≤ 4ε".into(),
        pass: nan == 0 && wrong == 0,
        note: "leaks column: missed or false hits".into(),
    }
}

/// The seed's Möller–Trumbore test, kept only as the baseline of the leak count.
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
            let s = 0.01 + 0.98 * random(0x1eaf, i as u32, j, 0);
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
/// rays that pass between the target's own triangles under the seed's Möller–Trumbore.
pub fn watertight<P: Precision>(name: &str, mesh: &Mesh, rays_per_target: u32) -> Outcome {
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
    let counts: Vec<(u64, u64, u64)> = tg
        .par_iter()
        .enumerate()
        .map(|(i, (p, around))| {
            let (mut rays, mut leaks, mut mt_leaks) = (0, 0, 0);
            for j in 0..rays_per_target {
                let r = |k| random(0xface, i as u32, j, k) as f64;
                // A uniform direction, then the origin 3 radii out along it.
                let z = 2.0 * r(0) - 1.0;
                let phi = 2.0 * std::f64::consts::PI * r(1);
                let s = (1.0 - z * z).max(0.0).sqrt();
                let dir = DVec3::new(s * phi.cos(), s * phi.sin(), z);
                let o = centre.as_dvec3() + 3.0 * radius as f64 * dir;
                let to = p.as_dvec3() - o;
                // Only rays entering through faces that all face the origin, at 10⁻³ or
                // more from grazing: a ray along a face may pass just outside the solid
                // once rounded, which is no leak.
                let entering = |k: usize| {
                    let n = normal(k).as_dvec3();
                    n.dot(-to) > 1e-3 * n.length() * to.length()
                };
                if !around.iter().all(|&k| entering(k)) {
                    continue;
                }
                let dist = to.length();
                let d = to / dist;
                rays += 1;
                match P::trace(&flat, &pc, o, d, f64::MAX, false) {
                    Some((t, _)) if t <= dist * (1.0 + 1e-4) => {}
                    _ => leaks += 1,
                }
                let (of, df) = (o.as_vec3(), d.as_vec3());
                if !around
                    .iter()
                    .any(|&k| moller_trumbore(of, df, tris[k][0], tris[k][1], tris[k][2]))
                {
                    mt_leaks += 1;
                }
            }
            (rays, leaks, mt_leaks)
        })
        .collect();
    let (rays, leaks, mt) = counts
        .iter()
        .fold((0, 0, 0), |a, c| (a.0 + c.0, a.1 + c.1, a.2 + c.2));
    Outcome {
        case: 2,
        name: format!(
            "watertight: {name} ({} triangles, {})",
            mesh.indices.len(),
            P::NAME
        ),
        reference: "a ray through front faces must hit by the target".into(),
        rays,
        gpu: None,
        cpu: None,
        nan_inf: 0,
        leaks: Some(leaks),
        acne: None,
        bound: "0 leaks".into(),
        pass: leaks == 0,
        note: format!("seed's Möller–Trumbore on the same rays: {mt} leaks"),
    }
}

/// Case 3: shadow and secondary rays leaving surfaces at coordinates of magnitude
/// `scale`, at elevations from 10⁻⁴ rad (grazing) to 1.5 rad above the surface: from a
/// lone triangle or sphere nothing can be hit, so every hit is acne.
pub fn acne<P: Precision>(scale: f64, sphere: bool, n: u32) -> Outcome {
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
    let counts: Vec<(u64, u64)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let r = |k| random(0xac9e, i, 0, k) as f64;
            // A camera ray from a random point 3 sizes away, aimed near the centre.
            let z = 2.0 * r(0) - 1.0;
            let phi = 2.0 * std::f64::consts::PI * r(1);
            let sz = (1.0 - z * z).max(0.0).sqrt();
            let dir = DVec3::new(sz * phi.cos(), sz * phi.sin(), z);
            let target =
                c.as_dvec3() + 0.3 * scale * DVec3::new(r(2) - 0.5, r(3) - 0.5, r(4) - 0.5);
            let o = target + 3.0 * scale * dir;
            let Some((origin, ng)) = P::spawn(&flat, &pc, o, (target - o).normalize()) else {
                return (0, 0);
            };
            let (mut rays, mut acne) = (0, 0);
            let (t1, t2) = crate::render::cpu::double::area::basis(ng);
            for (k, e) in elevations.iter().enumerate() {
                let a = 2.0 * std::f64::consts::PI * r(5 + k as u32);
                let l = (e.cos() * (a.cos() * t1 + a.sin() * t2) + e.sin() * ng).normalize();
                rays += 1;
                if P::trace(&flat, &pc, origin, l, f64::MAX, true).is_some() {
                    acne += 1;
                }
            }
            (rays, acne)
        })
        .collect();
    let (rays, acne) = counts.iter().fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
    Outcome {
        case: 3,
        name: format!(
            "self-intersection: {} at coordinates ~{scale:e} ({})",
            if sphere { "sphere" } else { "triangle" },
            P::NAME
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

/// Every ray-set case, in both precisions.
pub fn all(quick: bool) -> Vec<Outcome> {
    let mut out = vec![axis_parallel::<F32>(), axis_parallel::<F64>()];
    let per_target = if quick { 8 } else { 64 };
    let mut meshes = vec![
        ("cube".to_string(), cube()),
        ("icosphere".to_string(), weld(icosphere(4, false, 0))),
    ];
    if let Some(bunny) = bunny() {
        meshes.push(("bunny".to_string(), bunny));
    }
    for (name, m) in &meshes {
        out.push(watertight::<F32>(name, m, per_target));
        out.push(watertight::<F64>(name, m, per_target / 4));
    }
    let n = if quick { 2_000 } else { 20_000 };
    for scale in [1e-3, 1.0, 1e3, 1e6] {
        for sphere in [false, true] {
            out.push(acne::<F32>(scale, sphere, n));
            out.push(acne::<F64>(scale, sphere, n / 4));
        }
    }
    out
}

/// The Stanford bunny of `../shared/assets/bench` as one welded mesh, if present.
fn bunny() -> Option<Mesh> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/assets/bench/bunny/bunny.glb");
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
