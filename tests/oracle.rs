//! An independent oracle: glTF scenes rendered by Mitsuba 3 (`scripts/make_refs.py`;
//! the conversions and the measured agreement are in docs/oracle.md), against which the
//! GPU path (lavapipe, validation on) and the CPU reference must agree. The CPU
//! reference cannot catch a convention both paths share; this can (camera axes, field
//! of view, light units, one-sided emitters, the depth count, the BRDF).
//!
//! Metrics, per scene, against the reference image `b`:
//! - per-channel mean: within 1 % of the reference's;
//! - relMSE = mean over pixels and channels of `(a − b)² / (b² + 10⁻²)`. The expected
//!   relMSE of an unbiased render is the sum of the two images' own noise variances
//!   (in this metric): the reference's (measured by make_refs.py from two independent
//!   halves, `noise.relmse_reference_estimate` in refs.json) and ashray's at the test's
//!   sample count (measured here: half the relMSE between two CPU renders with
//!   different seeds). A bias b adds b² on top. The bound is 1.5× the summed noise, so
//!   a bias whose square exceeds half the noise fails. The noise estimates themselves
//!   fluctuate from seed to seed — by up to ≈ 10 % where a few bright pixels (glass,
//!   lamp edges) dominate, as measured between two seeds by make_refs.py — inside that
//!   margin.
mod common;

use std::path::{Path, PathBuf};

use ashray::render::{render_cpu, Image, Integrator, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::gltf::{load, GltfOptions};
use common::*;

/// Samples per pixel of the test renders (the references have thousands).
const TEST_SPP: u32 = 32;
/// The same for the path-traced references, whose renders are noisier per sample.
const PATH_TEST_SPP: u32 = 64;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle")
}

fn rel_mse(a: &Image, b: &Image) -> f64 {
    ashray::stability::far_gltf::rel_mse(a, b)
}

fn means(img: &Image) -> [f64; 3] {
    let n = img.pixels.len() as f64;
    [0, 1, 2].map(|c| img.pixels.iter().map(|p| p[c] as f64).sum::<f64>() / n)
}

fn read_exr(path: &Path) -> Image {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb32f();
    Image {
        width: img.width(),
        height: img.height(),
        pixels: img.pixels().map(|p| p.0).collect(),
    }
}

/// Renders every scene of `scenes` (an object of refs.json) at `spp` on both paths and
/// compares each image with its reference; returns the report and the failures.
fn compare_with_references(
    paths: &Paths,
    scenes: &serde_json::Map<String, serde_json::Value>,
    spp: u32,
) -> (Vec<String>, Vec<String>) {
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for (name, r) in scenes {
        let reference = read_exr(&data().join(r["reference"].as_str().unwrap()));
        let a = &r["ashray"];
        let defaults = RenderSettings::default();
        let s = RenderSettings {
            width: reference.width,
            height: reference.height,
            spp,
            max_depth: a["max_depth"].as_u64().unwrap() as u32,
            light_samples: a["light_samples"]
                .as_u64()
                .map_or(defaults.light_samples, |n| n as u32),
            min_throughput: a["min_throughput"].as_f64().unwrap() as f32,
            integrator: match a["integrator"].as_str() {
                Some("path") => Integrator::Path,
                _ => Integrator::Whitted,
            },
            ..defaults
        };
        let loaded = load(
            &data().join(r["gltf"].as_str().unwrap()),
            &GltfOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let flat = FlatScene::from_scene(&loaded.scene).unwrap();
        let gpu = paths.gpu.render(&flat, &s).unwrap().0;
        let cpu = render_cpu(&flat, &s).unwrap().0;
        let cpu2 = render_cpu(&flat, &RenderSettings { seed: 1, ..s })
            .unwrap()
            .0;
        let own_noise = 0.5 * rel_mse(&cpu, &cpu2);
        let ref_noise = r["noise"]["relmse_reference_estimate"].as_f64().unwrap();
        let bound = 1.5 * (own_noise + ref_noise);
        let want = means(&reference);
        for (who, img) in [("gpu", &gpu), ("cpu", &cpu)] {
            let got = means(img);
            let ratio = [0, 1, 2].map(|c| got[c] / want[c]);
            let e = rel_mse(img, &reference);
            report.push(format!(
                "{name} {who}: mean ratio {:.4} {:.4} {:.4}, relMSE {e:.2e} (bound {bound:.2e}: own noise {own_noise:.2e}, reference {ref_noise:.2e})",
                ratio[0], ratio[1], ratio[2]
            ));
            if ratio.iter().any(|r| (r - 1.0).abs() > 0.01) || e.is_nan() || e > bound {
                failures.push(format!("{name} {who}"));
                let dir = write_failure_images(&format!("oracle-{name}-{who}"), img, &reference);
                report.push(format!("  images in {}", dir.display()));
            }
        }
    }
    (report, failures)
}

fn refs() -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(data().join("refs.json")).unwrap()).unwrap()
}

/// Renders the scenes of `refs.json[key]` (at least `at_least` of them) at `spp` and
/// fails with the report if any disagrees with its reference.
fn check_references(key: &str, at_least: usize, spp: u32, against: &str) {
    let refs = refs();
    let scenes = refs[key]
        .as_object()
        .unwrap_or_else(|| panic!("refs.json lists no `{key}`"));
    assert!(
        scenes.len() >= at_least,
        "{} {key} references",
        scenes.len()
    );
    let paths = Paths::new();
    let (report, failures) = compare_with_references(&paths, scenes, spp);
    paths.finish();
    let report = report.join("\n");
    eprintln!("{report}");
    assert!(
        failures.is_empty(),
        "disagree with {against}: {failures:?}\n{report}"
    );
}

#[test]
fn gltf_scenes_agree_with_mitsuba() {
    check_references("scenes", 5, TEST_SPP, "Mitsuba");
}

/// The path tracer against Mitsuba's own `path` integrator (not the oracle's Whitted
/// one): the Cornell box at ashray depth 8 (Mitsuba `max_depth` 10) and at depth 1, where
/// a miscounted bounce would change the means by 10 % (docs/oracle.md).
#[test]
fn the_path_traced_cornell_box_agrees_with_mitsubas_path_integrator() {
    check_references("path_scenes", 2, PATH_TEST_SPP, "Mitsuba's path tracer");
}
