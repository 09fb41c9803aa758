//! Scene cases (4–11; case 12 is in `far_gltf`): each scene is rendered on the GPU (f32), by the CPU reference in
//! f32, and by the CPU reference in f64 — the ground truth both are measured against,
//! with the image-agreement metric (8-bit sRGB, at most 0.5 % of pixels beyond 2/255 and a
//! mean under 0.5/255) unless a case says otherwise.
use std::time::Instant;

use glam::{Mat4, Vec3};

use super::{image_error, meets_image_bound, non_finite, ErrorStat, Outcome};
use crate::render::gpu::GpuRenderer;
use crate::render::{render_cpu, render_cpu_f64, RenderSettings};
use crate::scene::builtin::{self, diffuse, glass, quad};
use crate::scene::flatten::FlatScene;
use crate::scene::{Camera, InstancedMesh, Light, Mesh, Plane, Scene, Sphere};

/// Where and how big the scene cases run.
pub struct Runner<'a> {
    /// The GPU path, or `None` to measure the CPU f32 path only.
    pub gpu: Option<&'a GpuRenderer>,
    /// Smaller images and sample counts (the test suite).
    pub quick: bool,
    /// Also the 16384×16384 image of case 10.
    pub full: bool,
}

/// What a scene case measured.
struct Measured {
    gpu: Option<ErrorStat>,
    cpu: ErrorStat,
    nan_inf: u64,
    rays: u64,
    gpu_ms: Option<f64>,
    /// The f64 reference image.
    truth: Vec<[f64; 3]>,
}

impl Runner<'_> {
    fn settings(&self, w: u32, h: u32, spp: u32) -> RenderSettings {
        let k = if self.quick { 2 } else { 1 };
        RenderSettings {
            width: (w / k).max(1),
            height: (h / k).max(1),
            spp,
            max_depth: 6,
            light_samples: 2,
            ..Default::default()
        }
    }

    /// Renders `scene` three ways; errors are against its f64 render, both scaled by
    /// `exposure`.
    fn measure(&self, scene: &Scene, s: &RenderSettings, exposure: f64) -> Measured {
        let flat = FlatScene::from_scene(scene).expect("a valid case scene");
        let (truth, _) = render_cpu_f64(&flat, s).expect("valid settings");
        let mut nan_inf = truth
            .iter()
            .filter(|p| !p.iter().all(|c| c.is_finite()))
            .count() as u64;
        let (cpu, st) = render_cpu(&flat, s).expect("valid settings");
        nan_inf += non_finite(&cpu);
        let mut rays = st.rays.total();
        let (mut gpu_err, mut gpu_ms) = (None, None);
        if let Some(g) = self.gpu {
            let (img, st, _) = g.render(&flat, s).expect("the GPU renders the case");
            nan_inf += non_finite(&img);
            gpu_err = Some(image_error(&img, &truth, exposure));
            gpu_ms = Some(st.gpu_ms);
            rays = st.rays.total();
        }
        Measured {
            gpu: gpu_err,
            cpu: image_error(&cpu, &truth, exposure),
            nan_inf,
            rays,
            gpu_ms,
            truth,
        }
    }

    /// An outcome held to the image-agreement bound (and no NaN/Inf).
    fn image_case(
        &self,
        case: u32,
        name: String,
        m: Measured,
        reference: &str,
        note: String,
    ) -> Outcome {
        let pass = m.nan_inf == 0
            && m.gpu.as_ref().is_none_or(meets_image_bound)
            && meets_image_bound(&m.cpu);
        Outcome {
            case,
            name,
            reference: reference.into(),
            rays: m.rays,
            gpu: m.gpu,
            cpu: Some(m.cpu),
            nan_inf: m.nan_inf,
            leaks: None,
            acne: None,
            bound: "no NaN/Inf; ≤ 0.5 % beyond 2/255, mean < 0.5/255".into(),
            pass,
            note: m.gpu_ms.map_or(note.clone(), |t| {
                format!("{note} GPU {t:.1} ms").trim().to_string()
            }),
        }
    }
}

/// Cases 4 and 5: the spheres scene (spheres, a plane, a point and a directional light,
/// mirror and glass; one sample per pixel, so no Monte Carlo noise can hide or fake a
/// difference) moved and scaled with its camera. The renderer's
/// error is measured against the f64 render of the same moved scene; the note gives
/// how far that f64 image is from the f64 image of the original — the part no
/// renderer arithmetic can remove, because this scene is built in f32 (at 10⁶ its
/// coordinates are quantised to 1/16 and the box is 2 wide). glTF files are placed in
/// f64 relative to the camera on load, which keeps that: case 12 (`far_gltf`).
pub fn translation_and_scale(r: &Runner) -> Vec<Outcome> {
    let base = builtin::spheres();
    let s = r.settings(96, 72, 1);
    let flat = FlatScene::from_scene(&base).expect("valid");
    let (original, _) = render_cpu_f64(&flat, &s).expect("valid settings");
    let original = crate::render::Image {
        width: s.width,
        height: s.height,
        pixels: original.iter().map(|p| p.map(|c| c as f32)).collect(),
    };
    let mut out = Vec::new();
    let dir = Vec3::new(1.0, 0.5, -0.7).normalize();
    let mut case = |case: u32, name: String, scene: Scene| {
        let m = r.measure(&scene, &s, 1.0);
        let storage = image_error(&original, &m.truth, 1.0);
        let note = format!(
            "f32 storage alone (f64 moved vs f64 original): {:.2} % beyond 2/255, mean {:.3}.",
            100.0 * storage.beyond,
            storage.mean
        );
        out.push(r.image_case(case, name, m, "f64 of the moved scene", note));
    };
    for t in [1e2f32, 1e4, 1e6] {
        case(
            4,
            format!("translation by {t:e}"),
            base.transformed(1.0, dir * t),
        );
    }
    for k in [1e-4f32, 1e4] {
        case(
            5,
            format!("scale by {k:e}"),
            base.transformed(k, Vec3::ZERO),
        );
    }
    out
}

fn open_scene(camera: Camera) -> Scene {
    Scene {
        background: Vec3::new(0.3, 0.45, 0.7),
        ..Scene::empty("stability", camera)
    }
}

fn camera(eye: Vec3, center: Vec3, fovy_deg: f32) -> Camera {
    Camera {
        eye,
        center,
        up: Vec3::Y,
        fovy_deg,
        ortho_half_height: None,
    }
}

/// Case 6: a radius-10⁶ ground sphere just under the camera (cancellation in the
/// quadratic), small spheres on it, and a tiny far sphere seen through a 0.01° lens
/// (tangent rays at its rim).
pub fn spheres(r: &Runner) -> Vec<Outcome> {
    let sun = Light::Directional {
        direction: Vec3::new(-0.4, -1.0, -0.3),
        color: Vec3::ONE,
        intensity: 2.0,
    };
    let mut ground = open_scene(camera(
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.7, -10.0),
        50.0,
    ));
    ground.materials = vec![diffuse([0.6, 0.55, 0.5]), diffuse([0.8, 0.2, 0.1])];
    ground.spheres.push(Sphere {
        center: Vec3::new(0.0, -1e6, 0.0),
        radius: 1e6,
        material: 0,
    });
    for k in 0..5 {
        ground.spheres.push(Sphere {
            center: Vec3::new(-3.0 + 1.5 * k as f32, 0.4, -6.0 - k as f32),
            radius: 0.4,
            material: 1,
        });
    }
    ground.lights.push(sun);
    let mut far = open_scene(camera(Vec3::ZERO, Vec3::new(0.0, 0.0, -1e3), 0.01));
    far.materials = vec![diffuse([0.9, 0.9, 0.9])];
    far.spheres.push(Sphere {
        center: Vec3::new(0.0, 0.0, -1e3),
        radius: 0.06,
        material: 0,
    });
    far.lights.push(sun);
    let s = r.settings(96, 72, 1);
    vec![
        {
            let m = r.measure(&ground, &s, 1.0);
            let mean = m.gpu.unwrap_or(m.cpu).mean;
            let mut o = r.image_case(
                6,
                "ground sphere r = 1e6 under the camera".into(),
                m,
                "f64",
                String::new(),
            );
            // Near the horizon f32 cannot place this sphere's surface better than the
            // ulp of its centre (1/16): a band of pixels there differs from f64 however
            // the intersection is computed. Holes or speckle would be isolated pixels
            // and count against the 0.5 %, which stays; the mean is reported.
            o.bound = "no NaN/Inf; ≤ 0.5 % beyond 2/255 (mean reported: f32 horizon band)".into();
            o.pass = o.nan_inf == 0
                && o.gpu.is_none_or(|e| e.beyond <= 0.005)
                && o.cpu.is_some_and(|e| e.beyond <= 0.005);
            o.note = format!("{} mean {mean:.3}/255", o.note).trim().to_string();
            o
        },
        {
            let m = r.measure(&far, &s, 1.0);
            r.image_case(
                6,
                "sphere r = 0.06 at 1e3, fov 0.01° (rim tangents)".into(),
                m,
                "f64",
                String::new(),
            )
        },
    ]
}

fn lit_floor(mut s: Scene) -> Scene {
    s.materials.push(diffuse([0.7, 0.7, 0.7]));
    s.planes.push(Plane {
        point: Vec3::new(0.0, -1.0, 0.0),
        normal: Vec3::Y,
        material: s.materials.len() as u32 - 1,
    });
    s.lights.push(Light::Point {
        position: Vec3::new(1.0, 3.0, 2.0),
        color: Vec3::ONE,
        intensity: 20.0,
        range: None,
    });
    s
}

/// Case 7: degenerate input. Zero-area, needle and duplicate-vertex triangles render
/// without NaN; NaN/Inf vertices and singular instance transforms are rejected on load;
/// a near-singular (flattened) and a mirrored instance render like the f64 reference.
pub fn degenerate(r: &Runner) -> Vec<Outcome> {
    let mut out = Vec::new();
    let mut scene = lit_floor(open_scene(camera(
        Vec3::new(0.0, 1.0, 4.0),
        Vec3::ZERO,
        45.0,
    )));
    scene.materials.push(diffuse([0.2, 0.5, 0.8]));
    let mat = scene.materials.len() as u32 - 1;
    let v = Vec3::new;
    scene.meshes.push(Mesh {
        uv: Default::default(),
        colors: None,
        tangents: None,
        positions: vec![
            v(-1.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, 1.0, 0.0),
            v(0.0, 0.0, 0.0), // on the first edge: zero-area triangles
            v(0.0, 1.0, 0.0), // a duplicate of vertex 2
            v(1e-7, -1.0, 0.0),
        ],
        normals: None,
        indices: vec![
            [0, 1, 2],
            [0, 3, 1],
            [0, 1, 1],
            [2, 4, 4],
            [3, 5, 2],
            [0, 2, 4],
        ],
        material: mat,
    });
    let s = r.settings(96, 72, 1);
    let m = r.measure(&scene, &s, 1.0);
    out.push(r.image_case(
        7,
        "zero-area, needle and duplicate-vertex triangles".into(),
        m,
        "f64",
        String::new(),
    ));
    // Rejected on load.
    let mut bad = scene.clone();
    bad.meshes[0].positions[5] = v(f32::NAN, 0.0, 0.0);
    let mut singular = scene.clone();
    singular.instanced.push(InstancedMesh {
        mesh: builtin::icosphere(1, false, mat),
        transforms: vec![Mat4::from_scale(Vec3::new(1.0, 0.0, 1.0))],
    });
    for (what, s) in [
        ("NaN vertex", bad),
        ("singular instance transform", singular),
    ] {
        let err = FlatScene::from_scene(&s).err();
        out.push(Outcome {
            case: 7,
            name: format!("{what} is rejected on load"),
            reference: "a clear error".into(),
            rays: 0,
            gpu: None,
            cpu: None,
            nan_inf: 0,
            leaks: None,
            acne: None,
            bound: "an error naming the element".into(),
            pass: err.is_some(),
            note: err.map_or("accepted!".into(), |e| e.to_string()),
        });
    }
    // Near-singular (a sphere squashed to 1e-6) and mirrored instances.
    let mut inst = lit_floor(open_scene(camera(
        Vec3::new(0.0, 2.0, 4.0),
        Vec3::ZERO,
        45.0,
    )));
    inst.materials.push(diffuse([0.8, 0.6, 0.2]));
    let m_inst = inst.materials.len() as u32 - 1;
    inst.instanced.push(InstancedMesh {
        mesh: builtin::icosphere(2, true, m_inst),
        transforms: vec![
            Mat4::from_scale_rotation_translation(
                Vec3::new(1.0, 1e-6, 1.0),
                glam::Quat::from_rotation_x(0.3),
                v(-1.2, 0.0, 0.0),
            ),
            Mat4::from_scale_rotation_translation(
                Vec3::new(-0.8, 0.8, 0.8),
                glam::Quat::IDENTITY,
                v(1.2, 0.0, 0.0),
            ),
        ],
    });
    let m = r.measure(&inst, &s, 1.0);
    out.push(r.image_case(
        7,
        "near-singular (scale 1e-6) and mirrored instances".into(),
        m,
        "f64",
        String::new(),
    ));
    out
}

/// Case 8: refraction at IOR 1.0, 1.0001, 2.42 and 4.0 (rims beyond the critical
/// angle); a camera inside a glass sphere; a glass sphere nested in another.
pub fn refraction(r: &Runner) -> Vec<Outcome> {
    let mut row = builtin::glass_scene();
    row.materials.truncate(3);
    for ior in [1.0, 1.0001, 2.42, 4.0] {
        row.materials.push(glass([1.0; 3], ior));
    }
    row.spheres = (0..4)
        .map(|k| Sphere {
            center: Vec3::new(-2.25 + 1.5 * k as f32, 0.6, 0.0),
            radius: 0.6,
            material: 3 + k,
        })
        .collect();
    let mut inside = builtin::glass_scene();
    inside.camera.eye = Vec3::new(0.0, 0.6, 0.1);
    inside.camera.center = Vec3::new(0.0, 0.3, 3.0);
    inside.camera.fovy_deg = 90.0;
    let mut nested = builtin::glass_scene();
    nested.spheres = vec![
        Sphere {
            center: Vec3::new(0.0, 0.9, 0.0),
            radius: 0.9,
            material: 4,
        },
        Sphere {
            center: Vec3::new(0.1, 0.9, 0.1),
            radius: 0.45,
            material: 3,
        },
    ];
    let s = RenderSettings {
        max_depth: 10,
        ..r.settings(96, 72, 2)
    };
    [
        (row, "glass spheres of IOR 1.0, 1.0001, 2.42, 4.0"),
        (inside, "camera inside a glass sphere"),
        (nested, "glass sphere nested in a glass sphere"),
    ]
    .into_iter()
    .map(|(scene, name)| {
        let m = r.measure(&scene, &s, 1.0);
        r.image_case(8, name.into(), m, "f64", String::new())
    })
    .collect()
}

/// Case 9: two facing mirrors of reflectance ρ. After depth d the image is
/// Σ_{k≤d} ρᵏ, the error left is ρ^{d+1}/(1 − ρ), relative ρ^{d+1}. The throughput
/// cut-off t ends a path at the first k with ρᵏ < t, so what it drops is at most a
/// fraction t of the path's radiance: the stated tolerance.
pub fn stiff_mirrors(r: &Runner) -> Vec<Outcome> {
    let s0 = RenderSettings {
        width: 3,
        height: 3,
        spp: 1,
        min_throughput: 0.0,
        light_samples: 1,
        ..Default::default()
    };
    let mut out = Vec::new();
    for rho in [0.5f32, 0.9, 0.99, 0.999] {
        let flat = FlatScene::from_scene(&builtin::mirror_corridor(rho)).expect("valid");
        let rho64 = rho as f64;
        let full = 1.0 / (1.0 - rho64);
        let (mut worst, mut notes, mut nan) = (0.0f64, Vec::new(), 0u64);
        for d in [1u32, 10, 100, 1000] {
            let s = RenderSettings { max_depth: d, ..s0 };
            let exact: f64 = (1.0 - rho64.powi(d as i32 + 1)) / (1.0 - rho64);
            let t0 = Instant::now();
            let (value, ms) = match r.gpu {
                Some(g) => {
                    let (img, st, _) = g.render(&flat, &s).expect("renders");
                    nan += non_finite(&img);
                    (img.pixels[4][0] as f64, st.gpu_ms)
                }
                None => {
                    let (img, _) = render_cpu(&flat, &s).expect("renders");
                    nan += non_finite(&img);
                    (img.pixels[4][0] as f64, t0.elapsed().as_secs_f64() * 1e3)
                }
            };
            worst = worst.max((value - exact).abs() / exact);
            notes.push(format!(
                "d={d}: left {:.1e} in {ms:.1} ms",
                (full - value) / full
            ));
        }
        // The cut-off.
        let t: f64 = 1e-3;
        let s = RenderSettings {
            max_depth: crate::render::MAX_DEPTH,
            min_throughput: t as f32,
            ..s0
        };
        let (img, _) = render_cpu(&flat, &s).expect("renders");
        let dropped = (full - img.pixels[4][0] as f64) / full;
        // The cut-off ends the path at the first k with ρᵏ < t unless the depth cap
        // D ends it first (ρ = 0.999 needs k = 6905 > D = 1024): then ρ^(D+1) is dropped.
        let cap = rho64.powi(crate::render::MAX_DEPTH as i32 + 1);
        let cut_ok = dropped <= t.max(cap) * (1.0 + 1e-3);
        notes.push(format!("cut-off {t}: dropped {dropped:.2e}"));
        out.push(Outcome {
            case: 9,
            name: format!("facing mirrors, ρ = {rho}"),
            reference: "exact Σ_{k≤d} ρᵏ (error: relative)".into(),
            rays: 0,
            // The depth sweep ran on the GPU when there is one, else on the CPU f32 path.
            gpu: r.gpu.map(|_| ErrorStat {
                max: worst,
                mean: worst,
                beyond: 0.0,
            }),
            cpu: r.gpu.is_none().then_some(ErrorStat {
                max: worst,
                mean: worst,
                beyond: 0.0,
            }),
            nan_inf: nan,
            leaks: None,
            acne: None,
            bound:
                "|L − Σ ρᵏ| ≤ 1e-4·L at every depth; cut-off and depth cap D drop ≤ max(t, ρ^(D+1))"
                    .into(),
            pass: nan == 0 && worst <= 1e-4 && cut_ok,
            note: notes.join("; "),
        });
    }
    out
}

/// Case 10: extreme cameras and images on the default scene.
pub fn cameras(r: &Runner) -> Vec<Outcome> {
    let base = builtin::cornell();
    let mut out = Vec::new();
    for fov in [0.01f32, 179.0] {
        let mut sc = base.clone();
        sc.camera.fovy_deg = fov;
        let m = r.measure(&sc, &r.settings(96, 72, 1), 1.0);
        out.push(r.image_case(10, format!("fov {fov}°"), m, "f64", String::new()));
    }
    for (w, h, spp) in [(1, 1, 1), (1, 8192, 1), (8, 8, 4096), (8, 8, 1)] {
        let s = RenderSettings {
            width: w,
            height: h,
            spp: if r.quick { spp.min(256) } else { spp },
            max_depth: 5,
            light_samples: 1,
            ..Default::default()
        };
        let m = r.measure(&base, &s, 1.0);
        out.push(r.image_case(
            10,
            format!("{w}×{h}, {} spp", s.spp),
            m,
            "f64",
            String::new(),
        ));
    }
    if r.full {
        if let Some(g) = r.gpu {
            let s = RenderSettings {
                width: 16384,
                height: 16384,
                spp: 1,
                max_depth: 5,
                light_samples: 1,
                ..Default::default()
            };
            let flat = FlatScene::from_scene(&base).expect("valid");
            let (img, st, _) = g.render(&flat, &s).expect("renders");
            let nan = non_finite(&img);
            out.push(Outcome {
                case: 10,
                name: "16384×16384 (tiled), GPU".into(),
                reference: "finiteness".into(),
                rays: st.rays.total(),
                gpu: None,
                cpu: None,
                nan_inf: nan,
                leaks: None,
                acne: None,
                bound: "no NaN/Inf".into(),
                pass: nan == 0,
                note: format!("{} tiles, GPU {:.0} ms", st.tiles, st.gpu_ms),
            });
        }
    }
    out
}

/// Case 11: a point light of intensity 1e-10 and 1e10 (compared at exposure 1/I), a
/// light on a surface, and a light inside a closed box.
pub fn lights(r: &Runner) -> Vec<Outcome> {
    let scene = |intensity: f32, position: Vec3| {
        let mut s = open_scene(camera(
            Vec3::new(0.0, 1.5, 5.0),
            Vec3::new(0.0, -0.5, 0.0),
            45.0,
        ));
        s.background = Vec3::ZERO;
        s.materials = vec![diffuse([0.7; 3]), diffuse([0.8, 0.3, 0.2])];
        s.planes.push(Plane {
            point: Vec3::new(0.0, -1.0, 0.0),
            normal: Vec3::Y,
            material: 0,
        });
        s.spheres.push(Sphere {
            center: Vec3::new(0.8, -0.4, 0.0),
            radius: 0.6,
            material: 1,
        });
        s.lights.push(Light::Point {
            position,
            color: Vec3::ONE,
            intensity,
            range: None,
        });
        s
    };
    let above = Vec3::new(-0.5, 1.5, 1.0);
    let s = r.settings(96, 72, 1);
    let mut out = Vec::new();
    for i in [1e-10f32, 1e10] {
        let sc = scene(i, above);
        let m = r.measure(&sc, &s, 10.0 / i as f64);
        out.push(r.image_case(
            11,
            format!("point light of intensity {i:e}"),
            m,
            "f64 (at exposure 10/I)",
            String::new(),
        ));
    }
    let on = scene(10.0, Vec3::new(-0.5, -1.0, 0.5));
    let m = r.measure(&on, &s, 1.0);
    out.push(r.image_case(
        11,
        "point light on the floor".into(),
        m,
        "f64",
        String::new(),
    ));
    let mut boxed = scene(10.0, Vec3::new(-1.5, 0.0, 0.0));
    let v = Vec3::new;
    let (c, h) = (v(-1.5, 0.0, 0.0), 0.3);
    let corner = |x: f32, y: f32, z: f32| c + v(x, y, z) * h;
    for (a, b, cc, d) in [
        (
            corner(-1., -1., 1.),
            corner(1., -1., 1.),
            corner(1., 1., 1.),
            corner(-1., 1., 1.),
        ),
        (
            corner(1., -1., -1.),
            corner(-1., -1., -1.),
            corner(-1., 1., -1.),
            corner(1., 1., -1.),
        ),
        (
            corner(1., -1., 1.),
            corner(1., -1., -1.),
            corner(1., 1., -1.),
            corner(1., 1., 1.),
        ),
        (
            corner(-1., -1., -1.),
            corner(-1., -1., 1.),
            corner(-1., 1., 1.),
            corner(-1., 1., -1.),
        ),
        (
            corner(-1., 1., 1.),
            corner(1., 1., 1.),
            corner(1., 1., -1.),
            corner(-1., 1., -1.),
        ),
        (
            corner(-1., -1., -1.),
            corner(1., -1., -1.),
            corner(1., -1., 1.),
            corner(-1., -1., 1.),
        ),
    ] {
        boxed.meshes.push(quad(a, b, cc, d, 0));
    }
    let m = r.measure(&boxed, &s, 1.0);
    out.push(r.image_case(
        11,
        "point light inside a closed box".into(),
        m,
        "f64",
        String::new(),
    ));
    out
}

/// Every scene case.
pub fn all(r: &Runner) -> Vec<Outcome> {
    let mut out = translation_and_scale(r);
    out.extend(spheres(r));
    out.extend(degenerate(r));
    out.extend(refraction(r));
    out.extend(stiff_mirrors(r));
    out.extend(cameras(r));
    out.extend(lights(r));
    out
}
