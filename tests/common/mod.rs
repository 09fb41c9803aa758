//! Shared test helpers: a validated Vulkan context, and image-failure artefacts.
#![allow(dead_code)]
pub mod spirv;

use std::path::PathBuf;
use std::sync::Arc;

use ashray::compare::{diff_image, SrgbDiff};
use ashray::render::gpu::GpuRenderer;
use ashray::render::Image;
use ashray::render::{render_cpu, RenderSettings};
use ashray::scene::flatten::FlatScene;
use ashray::scene::Scene;
use ashray::vk::{ContextOptions, Messages, VulkanContext};

/// A context on the default device (lavapipe here) with the Khronos validation layer
/// on. Returns the message log too: check it with [`assert_clean`] after dropping
/// everything, so teardown is checked as well.
pub fn validated_context() -> (Arc<VulkanContext>, Messages) {
    let ctx = VulkanContext::new(&ContextOptions {
        validate: true,
        device: None,
        ..Default::default()
    })
    .expect("a Vulkan device with the validation layer (run scripts/setup.sh)");
    let messages = ctx.messages();
    (ctx, messages)
}

/// Fails the test if the validation layer said anything (warnings included).
pub fn assert_clean(messages: &Messages) {
    let m = messages.lock().unwrap();
    assert!(
        m.is_empty(),
        "{} validation message(s):\n{}",
        m.len(),
        m.join("\n")
    );
}

pub fn out_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/test-output");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `<name>-actual.png`, `<name>-expected.png` and `<name>-diff.png` (×8).
pub fn write_failure_images(name: &str, actual: &Image, expected: &Image) -> PathBuf {
    let dir = out_dir();
    ashray::output::write_image(actual, &dir.join(format!("{name}-actual.png"))).unwrap();
    ashray::output::write_image(expected, &dir.join(format!("{name}-expected.png"))).unwrap();
    diff_image(actual, expected)
        .save(dir.join(format!("{name}-diff.png")))
        .unwrap();
    dir
}

/// The GPU-vs-CPU image metric (`ashray::compare::TOLERANCE`), as one assertion: no
/// NaN/Inf in either image, and in 8-bit sRGB (largest channel difference per pixel) at
/// most 0.5 % of pixels beyond 2/255 (silhouettes may flip) and a mean under 0.5/255. On failure the actual,
/// expected and diff images go to target/test-output/.
pub fn assert_agrees(name: &str, actual: &Image, expected: &Image) {
    for (img, what) in [(actual, "actual"), (expected, "expected")] {
        let bad = img
            .pixels
            .iter()
            .filter(|p| !p.iter().all(|c| c.is_finite()))
            .count();
        assert_eq!(bad, 0, "{name}: {what} image has {bad} non-finite pixels");
    }
    let d = ashray::compare::srgb_diff(actual, expected, ashray::compare::TOLERANCE);
    eprintln!("{name}: {}", describe(&d));
    if !d.agrees() {
        let dir = write_failure_images(name, actual, expected);
        panic!("{name}: {} (images in {})", describe(&d), dir.display());
    }
}

pub fn describe(d: &SrgbDiff) -> String {
    d.describe()
}

/// The GPU (validation layer on) and the CPU reference, one of each per test, so that a
/// test's many renders share one device and its compiled pipelines.
pub struct Paths {
    pub gpu: GpuRenderer,
    pub messages: ashray::vk::Messages,
}

impl Paths {
    pub fn new() -> Paths {
        let (ctx, messages) = validated_context();
        Paths {
            gpu: GpuRenderer::new(ctx).unwrap(),
            messages,
        }
    }

    /// Renders on the GPU and the CPU; both images are returned for the same checks.
    pub fn both(&self, scene: &Scene, s: &RenderSettings) -> [(&'static str, Image); 2] {
        let flat = FlatScene::from_scene(scene).unwrap();
        let g = self.gpu.render(&flat, s).unwrap().0;
        let c = render_cpu(&flat, s).unwrap().0;
        [("gpu", g), ("cpu", c)]
    }

    /// Tears the device down and fails on any validation message, teardown included.
    pub fn finish(self) {
        let Paths { gpu, messages } = self;
        drop(gpu);
        assert_clean(&messages);
    }
}
