//! The numerical-stability report (`ashray stability`, `tests/stability.rs`).
//!
//! Each case is a scene or a ray set with a stated bound. Ray sets
//! ([`rays`]) are traced by the CPU reference in f32 — the shader's arithmetic, rounding
//! for rounding (the GPU-vs-CPU tests hold it to that) — and in f64; scenes
//! ([`images`]) are rendered on the GPU (f32), by the CPU reference in f32, and by the
//! CPU reference in f64, the ground truth both are measured against.
pub mod far_gltf;
pub mod images;
pub mod rays;

use serde::Serialize;

use crate::compare::srgb_diff;
use crate::render::Image;

/// Error of an image against its f64 reference, in 8-bit sRGB (largest channel
/// difference per pixel), the image-agreement metric; or of a ray set's distances.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct ErrorStat {
    /// Largest error (sRGB: of 255; rays: |t − t_exact|/t_exact).
    pub max: f64,
    /// Mean error (same units).
    pub mean: f64,
    /// sRGB: fraction of pixels more than 2/255 off (silhouettes may flip).
    pub beyond: f64,
}

/// One row of the report.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    /// The case number (1–12).
    pub case: u32,
    pub name: String,
    /// What the errors are measured against.
    pub reference: String,
    pub rays: u64,
    pub gpu: Option<ErrorStat>,
    pub cpu: Option<ErrorStat>,
    /// NaN or infinite values: pixels of any image, or distances of a ray set.
    pub nan_inf: u64,
    pub leaks: Option<u64>,
    pub acne: Option<u64>,
    /// The bound the case must meet, in words.
    pub bound: String,
    pub pass: bool,
    /// Anything worth knowing (a baseline, a time, a known limit).
    pub note: String,
}

/// NaN or infinite channels in an image.
pub fn non_finite(img: &Image) -> u64 {
    img.pixels
        .iter()
        .filter(|p| !p.iter().all(|c| c.is_finite()))
        .count() as u64
}

/// The image-agreement metric of `img` against `reference`, after scaling both by
/// `exposure` (cases with extreme intensities are compared at a readable exposure).
pub fn image_error(img: &Image, reference: &[[f64; 3]], exposure: f64) -> ErrorStat {
    let scale = |p: [f64; 3]| p.map(|c| (c * exposure) as f32);
    let r = Image {
        width: img.width,
        height: img.height,
        pixels: reference.iter().map(|&p| scale(p)).collect(),
    };
    let a = Image {
        width: img.width,
        height: img.height,
        pixels: img
            .pixels
            .iter()
            .map(|p| scale(p.map(|c| c as f64)))
            .collect(),
    };
    let d = srgb_diff(&a, &r, 2);
    ErrorStat {
        max: d.max as f64,
        mean: d.mean,
        beyond: d.outlier_fraction(),
    }
}

/// The image-agreement bound: at most 0.5 % of pixels beyond 2/255 and a mean
/// under 0.5/255.
pub fn meets_image_bound(e: &ErrorStat) -> bool {
    e.beyond <= 0.005 && e.mean < 0.5
}

/// The report as a Markdown table.
pub fn markdown(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "| case | name | rays | GPU f32 vs f64: max / mean / beyond | CPU f32 vs f64: max / mean / beyond | NaN/Inf | leaks | acne | bound | pass | note |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let err = |e: &Option<ErrorStat>| {
        e.map_or("—".to_string(), |e| {
            format!("{:.3} / {:.4} / {:.2} %", e.max, e.mean, 100.0 * e.beyond)
        })
    };
    let count = |c: Option<u64>| c.map_or("—".to_string(), |c| c.to_string());
    for o in outcomes {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            o.case,
            o.name,
            o.rays,
            err(&o.gpu),
            err(&o.cpu),
            o.nan_inf,
            count(o.leaks),
            count(o.acne),
            o.bound,
            if o.pass { "pass" } else { "**FAIL**" },
            o.note
        ));
    }
    s
}
