//! The teaching example `examples/minimal_compute.rs` runs (on lavapipe, validation layer
//! on: any message fails it), writes a PNG, and that PNG shows what the scene's
//! mathematics says it must: the example is compiled into this test as a module, so
//! `cargo test` builds and checks exactly the code a learner reads.
//!
//! The expected image comes from an independent f64 re-statement of the shader below
//! (pinhole rays, the textbook ray–sphere quadratic, Lambert with a shadow ray, the sky
//! gradient, the sRGB curve). The constants that live only in the shader are repeated
//! here, so changing the shader's shading without this test fails it.
#[allow(dead_code)]
#[path = "../examples/minimal_compute.rs"]
mod minimal_compute;

use glam::DVec3;
use minimal_compute::{FOVY_DEG, LIGHT_IRRADIANCE, SPHERES, TO_LIGHT};

/// `AMBIENT` and `SHADOW_OFFSET` of examples/minimal_compute.comp.
const AMBIENT: f64 = 0.1;
const SHADOW_OFFSET: f64 = 1e-3;

/// The nearest sphere along `o + t·d` (`d` a unit vector), with its distance.
fn nearest(o: DVec3, d: DVec3) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, s) in SPHERES.iter().enumerate() {
        let [cx, cy, cz, r] = s.center_radius.map(f64::from);
        let f = o - DVec3::new(cx, cy, cz);
        let b = f.dot(d);
        let disc = b * b - (f.dot(f) - r * r);
        if disc < 0.0 {
            continue;
        }
        let roots = [-b - disc.sqrt(), -b + disc.sqrt()];
        if let Some(&t) = roots.iter().find(|&&t| t > 0.0) {
            if best.is_none_or(|(_, bt)| t < bt) {
                best = Some((i, t));
            }
        }
    }
    best
}

/// The camera ray through the centre of pixel `(i, j)` of a `w × h` image.
fn ray_dir(i: u32, j: u32, w: u32, h: u32) -> DVec3 {
    let tan = (f64::from(FOVY_DEG).to_radians() * 0.5).tan();
    let aspect = f64::from(w) / f64::from(h);
    let x = (2.0 * (f64::from(i) + 0.5) / f64::from(w) - 1.0) * aspect * tan;
    let y = (1.0 - 2.0 * (f64::from(j) + 0.5) / f64::from(h)) * tan;
    DVec3::new(x, y, -1.0).normalize()
}

/// What the shader computes for pixel `(i, j)`: linear RGB, and the sphere hit if any.
fn expected_linear(i: u32, j: u32, w: u32, h: u32) -> ([f64; 3], Option<usize>) {
    let d = ray_dir(i, j, w, h);
    let Some((index, t)) = nearest(DVec3::ZERO, d) else {
        let k = 0.5 * (d.y + 1.0);
        let sky = DVec3::ONE.lerp(DVec3::new(0.5, 0.7, 1.0), k);
        return (sky.to_array(), None);
    };
    let s = &SPHERES[index];
    let [cx, cy, cz, _] = s.center_radius.map(f64::from);
    let p = t * d;
    let n = (p - DVec3::new(cx, cy, cz)).normalize();
    let l = DVec3::from(TO_LIGHT.map(f64::from)).normalize();
    let cos = n.dot(l).max(0.0);
    let lit = cos > 0.0 && nearest(p + SHADOW_OFFSET * n, l).is_none();
    let albedo = DVec3::from([s.albedo[0], s.albedo[1], s.albedo[2]].map(f64::from));
    let direct = if lit {
        albedo / std::f64::consts::PI * f64::from(LIGHT_IRRADIANCE) * cos
    } else {
        DVec3::ZERO
    };
    ((direct + albedo * AMBIENT).to_array(), Some(index))
}

/// The sRGB curve (IEC 61966-2-1) to 8 bits, in f64.
fn srgb8(c: f64) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let e = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (e * 255.0).round() as u8
}

fn expected_srgb(i: u32, j: u32, w: u32, h: u32) -> [u8; 3] {
    expected_linear(i, j, w, h).0.map(srgb8)
}

fn largest_difference(a: [u8; 3], b: [u8; 3]) -> u8 {
    (0..3).map(|k| a[k].abs_diff(b[k])).max().unwrap()
}

#[test]
fn minimal_compute_renders_the_lambert_spheres() {
    let (w, h) = (160u32, 120u32);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("spheres.png");
    minimal_compute::run(&out, w, h).unwrap_or_else(|e| panic!("the example failed: {e}"));
    let png = image::open(&out)
        .expect("the example wrote a PNG")
        .to_rgb8();
    assert_eq!(png.dimensions(), (w, h));
    let at = |i: u32, j: u32| png.get_pixel(i, j).0;

    // The centre pixel sees the red sphere, lit: albedo/π · E · cos θ + ambient, where
    // cos θ is computed here from the sphere's normal and the light direction.
    let (ci, cj) = (w / 2, h / 2);
    let (lin, hit) = expected_linear(ci, cj, w, h);
    assert_eq!(hit, Some(0), "the centre ray must hit the middle sphere");
    assert!(
        lin[0] > 0.5,
        "the centre must be lit, not in shadow: {lin:?}"
    );
    let want = lin.map(srgb8);
    assert!(
        largest_difference(at(ci, cj), want) <= 1,
        "centre pixel {:?}, Lambert says {want:?}",
        at(ci, cj)
    );

    // The top corners miss every sphere: the sky gradient at their ray's height.
    for (i, j) in [(0, 0), (w - 1, 0)] {
        assert_eq!(expected_linear(i, j, w, h).1, None);
        let want = expected_srgb(i, j, w, h);
        assert!(
            largest_difference(at(i, j), want) <= 1,
            "corner ({i}, {j}) is {:?}, the sky there is {want:?}",
            at(i, j)
        );
    }

    // The whole image: f32 on the device against f64 here. Pixels on a silhouette or a
    // shadow's edge may round to the other side; nothing else may differ by more than
    // the 8-bit rounding of nearly equal values.
    let mut far = 0;
    let mut shadowed = 0;
    for j in 0..h {
        for i in 0..w {
            if largest_difference(at(i, j), expected_srgb(i, j, w, h)) > 2 {
                far += 1;
            }
            let (lin, hit) = expected_linear(i, j, w, h);
            if let Some(k) = hit {
                let a = SPHERES[k].albedo;
                if (lin[0] - f64::from(a[0]) * AMBIENT).abs() < 1e-12 {
                    shadowed += 1;
                }
            }
        }
    }
    let total = (w * h) as usize;
    assert!(
        far * 200 <= total,
        "{far} of {total} pixels differ from the f64 image by more than 2/255"
    );
    // The scene is meant to show shadows (the spheres on the ground): make sure the
    // comparison above covered some.
    assert!(shadowed > 100, "only {shadowed} shadowed pixels");
}

/// The sRGB encoder of the example against this test's f64 one, at the curve's knee and
/// at a few ordinary values.
#[test]
fn the_example_encodes_srgb_exactly() {
    for c in [
        0.0,
        0.001,
        0.003_130_8,
        0.0032,
        0.18,
        0.5,
        0.99,
        1.0,
        1.5,
        -0.1,
    ] {
        assert_eq!(minimal_compute::srgb8(c as f32), srgb8(c), "at {c}");
    }
}
