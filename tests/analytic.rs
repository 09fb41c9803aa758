//! Scene tests against closed-form radiance, on the GPU (lavapipe, validation
//! layer on) and the CPU reference alike: the answer comes from mathematics, not from
//! the renderer. Each test states its bound and where the bound comes from.
mod common;

use ashray::gpu_types::{self as gt, Material};
use ashray::render::{frame_constants, Image, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::{builtin, Camera, Light, Plane, Scene, Sphere};
use common::*;
use glam::{DVec3, Vec3};

const PI: f64 = std::f64::consts::PI;

fn empty_scene(camera: Camera) -> Scene {
    Scene::empty("analytic", camera)
}

/// An orthographic camera at `eye` looking at `center`, with a view 2·`half` high.
fn ortho(eye: Vec3, center: Vec3, up: Vec3, half: f32) -> Camera {
    Camera {
        eye,
        center,
        up,
        fovy_deg: 45.0,
        ortho_half_height: Some(half),
    }
}

/// The camera rays of the pixels (x, y) at their centres (1 spp), in f64, as trace.comp
/// forms them.
fn camera_rays(scene: &Scene, s: &RenderSettings) -> impl Fn(u32, u32) -> (DVec3, DVec3) {
    let flat = FlatScene::from_scene(scene).unwrap();
    let pc = frame_constants(&flat, s).unwrap();
    let ortho = scene.camera.ortho_half_height.is_some();
    let (width, height) = (s.width, s.height);
    move |x, y| {
        let d = |a: [f32; 3]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        let (hw, hh) = (width as f64 * 0.5, height as f64 * 0.5);
        let sx = (x as f64 + 0.5 - hw) / hw;
        let sy = (hh - (y as f64 + 0.5)) / hh;
        let offset = sx * d(pc.u_scaled) + sy * d(pc.v_scaled);
        if ortho {
            (d(pc.eye) + offset, -d(pc.w))
        } else {
            (d(pc.eye), (offset - d(pc.w)).normalize())
        }
    }
}

/// Largest relative error of the red channel against `expected(x, y)` over all pixels
/// where it is `Some`, and the pixel where it occurs.
fn max_rel_error(img: &Image, expected: impl Fn(u32, u32) -> Option<f64>) -> (f64, (u32, u32)) {
    let mut worst = (0.0, (0, 0));
    for y in 0..img.height {
        for x in 0..img.width {
            if let Some(e) = expected(x, y) {
                let got = img.pixels[(y * img.width + x) as usize][0] as f64;
                let rel = (got - e).abs() / e.abs().max(1e-30);
                if rel > worst.0 || !got.is_finite() {
                    worst = (if got.is_finite() { rel } else { f64::INFINITY }, (x, y));
                }
            }
        }
    }
    worst
}

fn one_spp(w: u32, h: u32) -> RenderSettings {
    RenderSettings {
        width: w,
        height: h,
        spp: 1,
        max_depth: 0,
        min_throughput: 0.0,
        ..Default::default()
    }
}

#[test]
fn lambertian_plane_under_a_point_light() {
    let paths = Paths::new();
    // L = (albedo/π)·I·cosθ/d² at every pixel, evaluated in f64 on the pixel's own
    // camera ray. Bound: 1e-5 relative; the f32 chain (hit point, d², one division,
    // the normalisation of l) carries a few ulps (6e-8 each) of error, far below it.
    let (albedo, intensity, h) = (0.6f64, 7.0f64, 1.3f64);
    let mut scene = empty_scene(ortho(Vec3::new(0.0, 5.0, 0.0), Vec3::ZERO, Vec3::Z, 2.0));
    scene.materials.push(builtin::diffuse([albedo as f32; 3]));
    scene.planes.push(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        material: 0,
    });
    scene.lights.push(Light::Point {
        position: Vec3::new(0.3, h as f32, -0.2),
        color: Vec3::ONE,
        intensity: intensity as f32,
        range: None,
    });
    let s = one_spp(33, 33);
    let light = DVec3::new(0.3f32 as f64, h, -0.2f32 as f64);
    let camera_ray = camera_rays(&scene, &s);
    let expected = |x, y| {
        let (o, d) = camera_ray(x, y);
        let p = o + (-o.y / d.y) * d;
        let to = light - p;
        let d2 = to.length_squared();
        Some(albedo / PI * intensity * (to.y / d2.sqrt()) / d2)
    };
    for (who, img) in paths.both(&scene, &s) {
        let (err, at) = max_rel_error(&img, expected);
        assert!(err < 1e-5, "{who}: relative error {err:.2e} at {at:?}");
    }
    paths.finish();
}

#[test]
fn gltf_dielectric_without_specular_is_lambertian_even_at_grazing_angles() {
    // KHR_materials_specular with specularFactor 0: F₀ = 0 and F90 = 0, so glTF's BRDF
    // (Appendix B) loses its specular lobe and keeps the whole diffuse term: exactly
    // Lambert, L = (albedo/π)·I·cosθ/d². The view and the light graze the plane from
    // opposite sides, near the mirror configuration, where Schlick's (1 − cos)⁵ is
    // largest: F90 = 1 with F₀ = 0 would add a highlight there (checked below, so the
    // test can tell the two apart). Bound: 1e-5 relative, as for the Lambert plane.
    use ashray::scene::gltf::material::metallic_roughness;
    let paths = Paths::new();
    let (albedo, intensity) = (0.6f64, 7.0f64);
    let camera = Camera {
        eye: Vec3::new(0.0, 0.4, -4.0),
        center: Vec3::new(0.0, 0.0, 0.0),
        up: Vec3::Y,
        fovy_deg: 8.0,
        ortho_half_height: None,
    };
    let mut scene = empty_scene(camera);
    scene.materials.push(metallic_roughness(
        [albedo as f32; 3],
        0.0,
        0.5,
        [0.0; 3],
        0.0,
    ));
    scene.planes.push(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        material: 0,
    });
    let light = DVec3::new(0.0, 0.35f32 as f64, 4.0);
    scene.lights.push(Light::Point {
        position: light.as_vec3(),
        color: Vec3::ONE,
        intensity: intensity as f32,
        range: None,
    });
    let s = one_spp(24, 24);
    let camera_ray = camera_rays(&scene, &s);
    let expected = |x, y| {
        let (o, d) = camera_ray(x, y);
        let p = o + (-o.y / d.y) * d;
        let to = light - p;
        let d2 = to.length_squared();
        Some(albedo / PI * intensity * (to.y / d2.sqrt()) / d2)
    };
    for (who, img) in paths.both(&scene, &s) {
        let (err, at) = max_rel_error(&img, expected);
        assert!(err < 1e-5, "{who}: relative error {err:.2e} at {at:?}");
    }
    // The same F₀ with Schlick's own F90 = 1 is visibly not Lambert here.
    scene.materials[0] = metallic_roughness([albedo as f32; 3], 0.0, 0.5, [0.0; 3], 1.0);
    let flat = FlatScene::from_scene(&scene).unwrap();
    let img = ashray::render::render_cpu(&flat, &s).unwrap().0;
    let (err, _) = max_rel_error(&img, expected);
    assert!(
        err > 1e-2,
        "F90 = 1 should add a grazing highlight (error {err:.2e})"
    );
    paths.finish();
}

#[test]
fn inside_a_diffuse_sphere_with_a_point_light_at_its_centre() {
    let paths = Paths::new();
    // The pbrt test set-up, direct light only: every visible point sees the light
    // head-on at distance r, so L = (albedo/π)·I/r² in every pixel. Bound 1e-5 relative
    // (the f32 hit point is at distance r to within a few ulps).
    let (albedo, intensity, r) = (0.5f64, 3.0f64, 2.0f64);
    let camera = Camera {
        eye: Vec3::new(0.4, -0.3, 0.5),
        center: Vec3::new(1.0, 0.2, -1.0),
        up: Vec3::Y,
        fovy_deg: 100.0,
        ortho_half_height: None,
    };
    let mut scene = empty_scene(camera);
    scene.materials.push(builtin::diffuse([albedo as f32; 3]));
    scene.spheres.push(Sphere {
        center: Vec3::ZERO,
        radius: r as f32,
        material: 0,
    });
    scene.lights.push(Light::Point {
        position: Vec3::ZERO,
        color: Vec3::ONE,
        intensity: intensity as f32,
        range: None,
    });
    let expected = albedo / PI * intensity / (r * r);
    for (who, img) in paths.both(&scene, &one_spp(40, 30)) {
        let (err, at) = max_rel_error(&img, |_, _| Some(expected));
        assert!(err < 1e-5, "{who}: relative error {err:.2e} at {at:?}");
    }
    paths.finish();
}

/// Hoeffding's bound on the mean of `n` independent samples in [lo, hi]: the mean is
/// within the returned distance of its expectation with probability ≥ 1 − δ. It holds
/// for stratified samples too (independent, each stratum with its own mean, the mean
/// of those being the integral).
fn hoeffding(lo: f64, hi: f64, n: f64, delta: f64) -> f64 {
    (hi - lo) * ((2.0 / delta).ln() / (2.0 * n)).sqrt()
}

/// Checks a Monte Carlo image against closed-form values. `cells[i]` is
/// `Some((exact, lo, hi))` for pixel i, with [lo, hi] the range of one sample of the
/// estimator and `n` samples per pixel. Two rigorous bounds (δ = 1e-9 each):
/// per pixel, Hoeffding on its n samples; over all M checked pixels, the mean relative
/// error, whose terms are independent and sub-Gaussian with variance proxy
/// ((hi − lo)/exact)²/(4n), so |mean| ≤ √(Σ((hi − lo)/exact)² · ln(2/δ) / (2 n M²)).
/// The second catches a bias of a fraction of a percent that the first cannot.
fn check_estimates(who: &str, img: &Image, cells: &[Option<(f64, f64, f64)>], n: f64) -> usize {
    let delta: f64 = 1e-9;
    let (mut sum_rel, mut sum_range2, mut m) = (0.0, 0.0, 0usize);
    for (i, cell) in cells.iter().enumerate() {
        let Some((exact, lo, hi)) = *cell else {
            continue;
        };
        let got = img.pixels[i][0] as f64;
        let tol = hoeffding(lo, hi, n, delta) + 1e-5 * exact;
        assert!(
            (got - exact).abs() <= tol,
            "{who} pixel {i}: {got} vs {exact} ± {tol}"
        );
        sum_rel += (got - exact) / exact;
        sum_range2 += ((hi - lo) / exact).powi(2);
        m += 1;
    }
    let mean = sum_rel / m as f64;
    let bound = (sum_range2 * (2.0 / delta).ln() / (2.0 * n * (m * m) as f64)).sqrt() + 1e-5;
    assert!(
        mean.abs() <= bound,
        "{who}: mean relative error {mean:.2e} over {m} pixels, bound {bound:.2e}"
    );
    m
}

#[test]
fn sphere_light_over_a_plane_matches_the_form_factor() {
    let paths = Paths::new();
    // A sphere light of radiance Le and radius R whose centre is at height h above a
    // Lambertian plane, wholly above each point's horizon, gives the irradiance
    // E = π·Le·(R/d)²·cosθ (d the distance to the centre, θ its angle from the normal),
    // so L = albedo·Le·R²·cosθ/d². Sampling: 1024 light samples per pixel (one pixel
    // sample at the centre). Each sample is albedo·Le·2(1 − cosθ_max)·cosθ_s, θ_s the
    // angle of the sampled direction, which lies within θ ± θ_max: that range gives the
    // bounds of check_estimates.
    let (albedo, le, radius, h) = (0.7f64, 5.0f64, 0.5f64, 1.5f64);
    let mut scene = empty_scene(ortho(Vec3::new(0.0, 6.0, 0.0), Vec3::ZERO, Vec3::Z, 2.0));
    scene.materials.push(builtin::diffuse([albedo as f32; 3]));
    scene.materials.push(builtin::emissive([le as f32; 3]));
    scene.planes.push(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        material: 0,
    });
    scene.spheres.push(Sphere {
        center: Vec3::new(0.0, h as f32, 0.0),
        radius: radius as f32,
        material: 1,
    });
    let s = RenderSettings {
        light_samples: 1024,
        ..one_spp(21, 21)
    };
    let n = s.light_samples as f64;
    let center = DVec3::new(0.0, h, 0.0);
    let camera_ray = camera_rays(&scene, &s);
    let bounds = |x, y| {
        let (o, d) = camera_ray(x, y);
        let p = o + (-o.y / d.y) * d;
        let to = center - p;
        let dist = to.length();
        // Pixels looking at the light itself, or under its silhouette, are skipped.
        if (p.x * p.x + p.z * p.z).sqrt() < radius * 1.5 {
            return None;
        }
        let cos_t = to.y / dist;
        let sin2_max = (radius / dist).powi(2);
        let theta = cos_t.acos();
        let theta_max = sin2_max.sqrt().asin();
        let scale = albedo * le * 2.0 * sin2_max / (1.0 + (1.0 - sin2_max).sqrt());
        let (lo, hi) = (
            scale * (theta + theta_max).min(PI / 2.0).cos(),
            scale * (theta - theta_max).max(0.0).cos(),
        );
        let exact = albedo * le * sin2_max * cos_t;
        Some((exact, lo, hi))
    };
    let cells: Vec<_> = (0..s.height)
        .flat_map(|y| (0..s.width).map(move |x| (x, y)))
        .map(|(x, y)| bounds(x, y))
        .collect();
    for (who, img) in paths.both(&scene, &s) {
        let checked = check_estimates(who, &img, &cells, n);
        assert!(checked > 300, "{checked} pixels checked");
    }
    paths.finish();
}

#[test]
fn quad_light_over_a_plane_matches_lamberts_polygon_formula() {
    // Double-sided: its back faces the plane, and lights it as its front would.
    quad_light_over_a_plane(false, false);
}

#[test]
fn one_sided_quad_light_lights_the_plane_it_faces() {
    // Single-sided, its front towards the plane: the polygon formula, and the camera
    // above sees its back culled, so the pixels under it see the lit plane too.
    quad_light_over_a_plane(true, true);
}

#[test]
fn one_sided_quad_light_facing_away_leaves_the_plane_dark() {
    // Single-sided, its front away from the plane: no light reaches the plane at all.
    quad_light_over_a_plane(true, false);
}

/// A quad light over a Lambertian plane, seen from above by an orthographic camera.
/// `one_sided`: its material is single-sided (it emits from its front only);
/// `front_down`: its winding faces the plane.
fn quad_light_over_a_plane(one_sided: bool, front_down: bool) {
    let paths = Paths::new();
    // A quad light of radiance Le facing a Lambertian plane. Irradiance from a polygon
    // (Lambert 1760): E = (Le/2)·Σ_edges β_i ⟨n, Γ_i⟩, with β_i the angle the edge
    // subtends at the point and Γ_i the unit normal of the plane through the point and
    // the edge. L = albedo/π·E. 1024 stratified area samples per pixel; tolerance: the
    // Hoeffding bound over the range of the per-sample estimator albedo/π·Le·A·cos·cos/d²
    // (bounded using the quad's corners and centre, widened ×1.5 for safety), δ = 1e-9.
    let (albedo, le, h) = (0.5f64, 4.0f64, 1.0f64);
    let mut scene = empty_scene(ortho(Vec3::new(0.0, 6.0, 0.0), Vec3::ZERO, Vec3::Z, 2.0));
    scene.materials.push(builtin::diffuse([albedo as f32; 3]));
    scene.materials.push(Material {
        single_sided: one_sided as u32,
        ..builtin::emissive([le as f32; 3])
    });
    scene.planes.push(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        material: 0,
    });
    let c = [(-0.2, -0.15), (0.2, -0.15), (0.2, 0.15), (-0.2, 0.15)];
    let v = |(x, z): (f64, f64)| Vec3::new(x as f32, h as f32, z as f32);
    // Wound a→d→c→b the quad's front (e1 × e2) faces up, +y, away from the plane.
    let quad = if front_down {
        builtin::quad(v(c[0]), v(c[1]), v(c[2]), v(c[3]), 1)
    } else {
        builtin::quad(v(c[0]), v(c[3]), v(c[2]), v(c[1]), 1)
    };
    scene.meshes.push(quad);
    let flat = FlatScene::from_scene(&scene).unwrap();
    assert_eq!(flat.area_lights.len(), 1);
    let flag = if one_sided { gt::AREA_ONE_SIDED } else { 0 };
    assert_eq!(flat.area_lights[0].kind, gt::AREA_QUAD | flag);
    let s = RenderSettings {
        light_samples: 1024,
        ..one_spp(21, 21)
    };
    let corners: Vec<DVec3> = c.iter().map(|&(x, z)| DVec3::new(x, h, z)).collect();
    let area = 0.4 * 0.3;
    let camera_ray = camera_rays(&scene, &s);
    let expect = |x, y| {
        let (o, d) = camera_ray(x, y);
        let p = o + (-o.y / d.y) * d;
        let n = DVec3::Y;
        let mut sum = 0.0;
        for i in 0..4 {
            let (a, b) = (
                (corners[i] - p).normalize(),
                (corners[(i + 1) % 4] - p).normalize(),
            );
            let beta = a.dot(b).clamp(-1.0, 1.0).acos();
            let gamma = a.cross(b).normalize();
            sum += beta * n.dot(gamma);
        }
        let exact = albedo / PI * le / 2.0 * sum.abs();
        // The estimator's range over the quad: its value at the corners and centre.
        let f = |q: DVec3| {
            let to = q - p;
            let d2 = to.length_squared();
            let cos = to.y / d2.sqrt();
            albedo / PI * le * area * cos * cos / d2
        };
        let vals: Vec<f64> = corners
            .iter()
            .copied()
            .chain([
                DVec3::new(0.0, h, 0.0),
                DVec3::new(p.x.clamp(-0.2, 0.2), h, p.z.clamp(-0.15, 0.15)),
            ])
            .map(f)
            .collect();
        let (lo, hi) = vals
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, u), &x| (l.min(x), u.max(x)));
        let span = 1.5 * (hi - lo);
        (p, exact, lo.min(hi - span), hi)
    };
    let cells: Vec<_> = (0..s.height)
        .flat_map(|y| (0..s.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let (p, exact, lo, hi) = expect(x, y);
            // Pixels that see the light itself (they show its radiance) are skipped;
            // a light whose back faces the camera is not there for camera rays.
            let under = p.x.abs() <= 0.2 && p.z.abs() <= 0.15;
            let sees_light = under && !(one_sided && front_down);
            (!sees_light).then_some((exact, lo, hi))
        })
        .collect();
    for (who, img) in paths.both(&scene, &s) {
        if one_sided && !front_down {
            // Behind a one-sided light: exactly nothing, on every pixel of the plane.
            let lit: Vec<usize> = cells
                .iter()
                .enumerate()
                .filter(|(i, c)| c.is_some() && img.pixels[*i] != [0.0; 3])
                .map(|(i, _)| i)
                .collect();
            let checked = cells.iter().filter(|c| c.is_some()).count();
            assert!(checked > 300, "{checked} pixels checked");
            assert!(
                lit.is_empty(),
                "{who}: {} of {checked} pixels behind a one-sided light are lit, e.g. pixel {} = {:?}",
                lit.len(),
                lit[0],
                img.pixels[lit[0]]
            );
        } else {
            let checked = check_estimates(who, &img, &cells, s.light_samples as f64);
            let expected = if one_sided { 21 * 21 } else { 300 };
            assert!(checked >= expected, "{checked} pixels checked");
        }
    }
    paths.finish();
}

#[test]
fn glass_slab_at_normal_incidence_transmits_the_truncated_series() {
    let paths = Paths::new();
    // With F = ((n − 1)/(n + 1))², the light through the slab after k internal round
    // trips is (1 − F)²F^{2k}; all of them sum to (1 − F)²/(1 − F²) = (1 − F)/(1 + F).
    // The k-th reaches the emitter on a ray of depth 2 + 2k, so at max depth d the image
    // is (1 − F)²·Σ_{k ≤ (d − 2)/2} F^{2k}. (The radiance factor (n₁/n₂)² of entering is
    // undone on leaving.) Bound: 1e-5 relative.
    for ior in [1.5f64, 4.0] {
        let f = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let scene = builtin::glass_slab(ior as f32);
        for depth in 0..=9u32 {
            let terms = if depth < 2 { 0 } else { (depth - 2) / 2 + 1 };
            let expected: f64 = (0..terms)
                .map(|k| (1.0 - f).powi(2) * f.powi(2 * k as i32))
                .sum();
            let s = RenderSettings {
                max_depth: depth,
                ..one_spp(5, 5)
            };
            for (who, img) in paths.both(&scene, &s) {
                for p in &img.pixels {
                    let got = p[0] as f64;
                    assert!(
                        (got - expected).abs() <= 1e-5 * expected.max(1e-3),
                        "{who} ior {ior} depth {depth}: {got} vs {expected}"
                    );
                }
            }
        }
        let all = (1.0 - f) / (1.0 + f);
        let deep = RenderSettings {
            max_depth: 40,
            ..one_spp(3, 3)
        };
        for (who, img) in paths.both(&scene, &deep) {
            let got = img.pixels[4][0] as f64;
            assert!((got - all).abs() < 1e-5, "{who} ior {ior}: {got} vs {all}");
        }
    }
    paths.finish();
}

#[test]
fn mirror_corridor_sums_the_truncated_geometric_series() {
    let paths = Paths::new();
    // Radiance with max depth d: Σ_{k=0}^{d} ρ^k = (1 − ρ^{d+1})/(1 − ρ). With a
    // throughput cut-off t, the path ends before the first k with ρ^k < t, never
    // earlier. Bound: 1e-5 relative (f32 products of ρ accumulate ~d ulps).
    for rho in [0.5f64, 0.9, 0.99] {
        let scene = builtin::mirror_corridor(rho as f32);
        for depth in [0u32, 1, 2, 5, 20, 100] {
            let expected: f64 = (0..=depth)
                .map(|k| (rho as f32 as f64).powi(k as i32))
                .sum();
            let s = RenderSettings {
                max_depth: depth,
                ..one_spp(3, 3)
            };
            for (who, img) in paths.both(&scene, &s) {
                let got = img.pixels[4][0] as f64;
                assert!(
                    (got - expected).abs() <= 1e-5 * expected,
                    "{who} rho {rho} depth {depth}: {got} vs {expected}"
                );
            }
        }
        // The cut-off: terms with ρ^k ≥ t are all present.
        let t = 0.01f64;
        let s = RenderSettings {
            max_depth: 1000,
            min_throughput: t as f32,
            ..one_spp(3, 3)
        };
        let r = rho as f32 as f64;
        let expected: f64 = (0..=1000).map(|k| r.powi(k)).take_while(|&w| w >= t).sum();
        for (who, img) in paths.both(&scene, &s) {
            let got = img.pixels[4][0] as f64;
            assert!(
                (got - expected).abs() <= 1e-4 * expected,
                "{who} rho {rho} cut-off {t}: {got} vs {expected}"
            );
        }
    }
    paths.finish();
}

#[test]
fn index_matched_glass_is_invisible() {
    let paths = Paths::new();
    // A glass sphere of IOR 1 reflects nothing (F = 0) and bends nothing: the image of
    // an emissive checkerboard behind it equals the image without it. Metric: the
    // image-agreement one (≥ 99.5 % of pixels within 2/255, mean < 0.5/255; the refracted
    // rays restart from offset points, so a checker edge may flip a pixel). Hard
    // shadows count glass as opaque, so the scene is lit by its emitters only.
    let mut scene = empty_scene(Camera {
        eye: Vec3::new(0.0, 0.0, 3.0),
        center: Vec3::ZERO,
        up: Vec3::Y,
        fovy_deg: 50.0,
        ortho_half_height: None,
    });
    scene.materials.push(builtin::emissive([0.9, 0.8, 0.3]));
    scene.materials.push(builtin::emissive([0.1, 0.2, 0.6]));
    scene.materials.push(Material {
        specular: [0.0; 3],
        ..builtin::glass([1.0; 3], 1.0)
    });
    for i in 0..8 {
        for j in 0..8 {
            let (x, y) = (-2.0 + 0.5 * i as f32, -2.0 + 0.5 * j as f32);
            let v = |a: f32, b: f32| Vec3::new(a, b, -1.0);
            scene.meshes.push(builtin::quad(
                v(x, y),
                v(x + 0.5, y),
                v(x + 0.5, y + 0.5),
                v(x, y + 0.5),
                ((i + j) % 2) as u32,
            ));
        }
    }
    let without = scene.clone();
    scene.spheres.push(Sphere {
        center: Vec3::new(0.2, 0.1, 0.0),
        radius: 0.8,
        material: 2,
    });
    let s = RenderSettings {
        max_depth: 6,
        ..one_spp(64, 64)
    };
    let [(_, g), (_, c)] = paths.both(&scene, &s);
    let [(_, g0), (_, c0)] = paths.both(&without, &s);
    assert_agrees("ior1-gpu", &g, &g0);
    assert_agrees("ior1-cpu", &c, &c0);
    paths.finish();
}

#[test]
fn smooth_metal_reflects_a_lamps_whole_energy_at_every_roughness() {
    // A glTF metal plane (metallic 1, base 0.8) under a small one-sided lamp facing it,
    // seen straight down by an orthographic camera through the lamp's culled back.
    // Below roughness 0.25 a mirror ray of weight `reflectance = 1 − r/0.25` shares
    // the lamp's reflection with the GGX lobe (weight 1 − reflectance). Integrated over
    // the plane, the reflected power does not depend on how it is shared:
    //   ∫ L dA = Le·A_lamp·(reflectance·F(1) + (1 − reflectance)·E(α)),
    // E(α) = ∫ f_r(l, n)·⟨n,l⟩ dω the lobe's albedo at normal view (for each lamp point
    // the plane's cos·cos/d² dA is the solid angle seen from that point). E is brack-
    // eted by 1-D quadrature: from below over the cone inside the viewed square, from
    // above over the hemisphere. Bound: 2 % beyond the bracket, for the lobe's noise
    // (about 0.5 % here: ≈ 65k light samples on the pixels near the lamp, each with a
    // relative spread of √(A_lamp/(πα²h²)) ≤ 2.5). Before the sharing, the lamp's
    // reflection faded with roughness (a quarter of it at 0.2), which this catches.
    use ashray::brdf::{ggx, schlick};
    use ashray::scene::gltf::material::metallic_roughness;
    let paths = Paths::new();
    let (f0, le, h, w, half) = (0.8f64, 10.0f64, 1.0f64, 0.05f64, 1.05f64);
    let px = 84u32; // pixels 0.025 wide: the lamp's edges lie on pixel edges
    let s = RenderSettings {
        width: px,
        height: px,
        spp: 16,
        light_samples: 64,
        max_depth: 1,
        min_throughput: 0.0,
        ..Default::default()
    };
    let pixel_area = (2.0 * half / px as f64).powi(2);
    let albedo = |alpha: f64, theta_max: f64| {
        let n = 200_000;
        let dt = theta_max / n as f64;
        (0..n)
            .map(|i| {
                let t = (i as f64 + 0.5) * dt;
                let l = DVec3::new(t.sin(), t.cos(), 0.0);
                ggx(alpha, DVec3::Y, l, DVec3::Y, |c| schlick(f0, c)) * t.cos() * t.sin()
            })
            .sum::<f64>()
            * 2.0
            * PI
            * dt
    };
    for r in [0.0f32, 0.15, 0.2, 0.24, 0.25, 0.3] {
        let mut scene = empty_scene(ortho(
            Vec3::new(0.0, 6.0, 0.0),
            Vec3::ZERO,
            Vec3::Z,
            half as f32,
        ));
        let metal = metallic_roughness([f0 as f32; 3], 1.0, r, [0.04; 3], 1.0);
        let (refl, alpha) = (metal.reflectance as f64, metal.roughness as f64);
        scene.materials.push(metal);
        scene.materials.push(Material {
            single_sided: 1,
            ..builtin::emissive([le as f32; 3])
        });
        scene.planes.push(Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
            material: 0,
        });
        let v = |x: f64, z: f64| Vec3::new(x as f32, h as f32, z as f32);
        // Wound so that its front faces down, towards the plane.
        scene
            .meshes
            .push(builtin::quad(v(-w, -w), v(w, -w), v(w, w), v(-w, w), 1));
        let lamp = le * (2.0 * w).powi(2);
        let lobe = |theta_max: f64| (1.0 - refl) * albedo(alpha, theta_max);
        let lo = lamp * (refl * f0 + lobe(((half - w) / h).atan()));
        let hi = lamp * (refl * f0 + lobe(PI / 2.0));
        for (who, img) in paths.both(&scene, &s) {
            let got: f64 = img.pixels.iter().map(|p| p[0] as f64).sum::<f64>() * pixel_area;
            assert!(
                got >= 0.98 * lo && got <= 1.02 * hi,
                "{who}, roughness {r}: reflected power {got:.5}, expected [{lo:.5}, {hi:.5}] \
                 (mirror weight {refl:.3}, GGX α {alpha:.4})"
            );
        }
    }
    paths.finish();
}

#[test]
fn gltf_glass_reflects_a_point_light_by_the_ggx_lobe_with_dielectric_fresnel() {
    // A transmissive glTF surface of roughness 0.5 under a point light, camera and
    // light near the mirror configuration, direct light only (max depth 0):
    // L = F_dielectric(⟨v,h⟩; 1 → 1.5)·D·V·⟨n,l⟩·I/d², GGX with α = roughness² and
    // height-correlated Smith V, in f64 on the pixel's own camera ray. Bound: 1e-4
    // relative; the f32 chain of D and V (a few dozen operations, 6e-8 each) stays far
    // below it, and a Blinn-Phong or Schlick stand-in misses by percent.
    use ashray::brdf::{fresnel_dielectric, ggx};
    use ashray::scene::gltf::material::transmissive;
    let paths = Paths::new();
    let (intensity, roughness, ior) = (9.0f64, 0.5f32, 1.5f64);
    let camera = Camera {
        eye: Vec3::new(0.0, 1.0, -3.0),
        center: Vec3::new(0.0, 0.0, 0.0),
        up: Vec3::Y,
        fovy_deg: 30.0,
        ortho_half_height: None,
    };
    let mut scene = empty_scene(camera);
    scene
        .materials
        .push(transmissive([1.0; 3], roughness, ior as f32));
    scene.planes.push(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        material: 0,
    });
    let light = DVec3::new(0.2f32 as f64, 1.2f32 as f64, 3.0);
    scene.lights.push(Light::Point {
        position: light.as_vec3(),
        color: Vec3::ONE,
        intensity: intensity as f32,
        range: None,
    });
    let s = one_spp(24, 24);
    let alpha = (roughness as f64).powi(2);
    let camera_ray = camera_rays(&scene, &s);
    let expected = |x, y| {
        let (o, d) = camera_ray(x, y);
        if d.y >= 0.0 {
            return None;
        }
        let p = o + (-o.y / d.y) * d;
        let to = light - p;
        let d2 = to.length_squared();
        let l = to / d2.sqrt();
        let f = ggx(alpha, DVec3::Y, l, -d, |c| fresnel_dielectric(c, 1.0, ior));
        Some(f * l.y * intensity / d2)
    };
    for (who, img) in paths.both(&scene, &s) {
        let (err, at) = max_rel_error(&img, expected);
        assert!(err < 1e-4, "{who}: relative error {err:.2e} at {at:?}");
    }
    paths.finish();
}
