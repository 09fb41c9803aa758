//! Image comparison metrics shared by the tests and the benchmark.
use crate::color::to_srgb8;
use crate::render::Image;

/// Per-pixel difference of two images in 8-bit sRGB (the displayed values).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct SrgbDiff {
    /// Largest channel difference over all pixels, in 1/255 steps.
    pub max: u8,
    /// Mean over pixels of the largest channel difference, in 1/255 steps.
    pub mean: f64,
    /// Pixels whose largest channel difference exceeds the tolerance.
    pub outliers: usize,
    pub pixels: usize,
    /// The tolerance `outliers` was counted against, in 1/255 steps.
    pub tolerance: u8,
}

/// The GPU-vs-CPU agreement metric of the tests, `ashray verify` and the bench: two
/// renders of the same scene agree when at most [`MAX_OUTLIER_FRACTION`] of the pixels
/// differ by more than [`TOLERANCE`] steps of 1/255 in some sRGB channel and the mean
/// difference stays below [`MAX_MEAN`] steps. Why these numbers: the GPU and the CPU
/// evaluate the same f32 formulas, but the shader compiler may fuse multiply-adds and
/// uses its own transcendental functions, so a few pixels on edges and shadow
/// boundaries flip (a ray grazing an edge hits on one path and misses on the other);
/// a real divergence (a wrong term, a wrong convention) moves whole regions and the
/// mean with them.
pub const TOLERANCE: u8 = 2;
/// See [`TOLERANCE`].
pub const MAX_OUTLIER_FRACTION: f64 = 0.005;
/// See [`TOLERANCE`].
pub const MAX_MEAN: f64 = 0.5;

impl SrgbDiff {
    pub fn outlier_fraction(&self) -> f64 {
        self.outliers as f64 / self.pixels.max(1) as f64
    }

    /// Whether the two images agree by the tests' metric (see [`TOLERANCE`]).
    pub fn agrees(&self) -> bool {
        self.tolerance <= TOLERANCE
            && self.outlier_fraction() <= MAX_OUTLIER_FRACTION
            && self.mean < MAX_MEAN
    }

    /// One line: max, mean, and the pixels beyond the tolerance.
    pub fn describe(&self) -> String {
        format!(
            "max {}/255, mean {:.4}/255, {} of {} pixels ({:.3} %) beyond {}/255",
            self.max,
            self.mean,
            self.outliers,
            self.pixels,
            100.0 * self.outlier_fraction(),
            self.tolerance
        )
    }
}

/// Compares `a` and `b` (same size) in 8-bit sRGB.
pub fn srgb_diff(a: &Image, b: &Image, tolerance: u8) -> SrgbDiff {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "images differ in size"
    );
    let mut d = SrgbDiff {
        pixels: a.pixels.len(),
        tolerance,
        ..Default::default()
    };
    let mut sum = 0u64;
    for (pa, pb) in a.pixels.iter().zip(&b.pixels) {
        let m = (0..3)
            .map(|c| to_srgb8(pa[c]).abs_diff(to_srgb8(pb[c])))
            .max()
            .unwrap_or(0);
        d.max = d.max.max(m);
        sum += m as u64;
        if m > tolerance {
            d.outliers += 1;
        }
    }
    d.mean = sum as f64 / d.pixels.max(1) as f64;
    d
}

/// A visual diff: per pixel |a − b| in sRGB, amplified ×8 so small errors show.
pub fn diff_image(a: &Image, b: &Image) -> image::RgbImage {
    let mut out = image::RgbImage::new(a.width, a.height);
    for (i, (pa, pb)) in a.pixels.iter().zip(&b.pixels).enumerate() {
        let px =
            (0..3).map(|c| (to_srgb8(pa[c]).abs_diff(to_srgb8(pb[c])) as u32 * 8).min(255) as u8);
        let px: Vec<u8> = px.collect();
        out.put_pixel(
            i as u32 % a.width,
            i as u32 / a.width,
            image::Rgb([px[0], px[1], px[2]]),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agreement_follows_the_stated_thresholds() {
        let d = |outliers: usize, mean: f64| SrgbDiff {
            max: 9,
            mean,
            outliers,
            pixels: 1000,
            tolerance: TOLERANCE,
        };
        assert!(d(0, 0.0).agrees());
        assert!(d(5, 0.49).agrees(), "0.5 % outliers is allowed");
        assert!(!d(6, 0.0).agrees(), "0.6 % outliers is not");
        assert!(!d(0, 0.5).agrees(), "a mean of 0.5/255 is not");
        let loose = SrgbDiff {
            tolerance: TOLERANCE + 1,
            ..d(0, 0.0)
        };
        assert!(!loose.agrees(), "counted against a looser tolerance");
    }

    #[test]
    fn diff_counts_outliers_and_means() {
        let a = Image {
            width: 2,
            height: 1,
            pixels: vec![[0.5; 3], [0.0; 3]],
        };
        let mut b = a.clone();
        b.pixels[1] = [1.0, 0.0, 0.0];
        let d = srgb_diff(&a, &b, 2);
        assert_eq!((d.max, d.outliers, d.pixels), (255, 1, 2));
        assert!((d.mean - 127.5).abs() < 1e-9);
        let same = srgb_diff(&a, &a, 0);
        assert_eq!((same.max, same.outliers), (0, 0));
    }
}

/// Error of an image against a reference, over all pixels and channels, in linear RGB.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct ErrorMetrics {
    /// Root mean squared error.
    pub rmse: f64,
    /// Relative MSE: mean of (x − r)² / (r² + 0.01), the usual rendering-literature form
    /// (the 0.01 keeps black reference pixels from dominating).
    pub rel_mse: f64,
    /// 10·log10(1 / MSE) with both images clamped to [0, 1] (the displayable range).
    pub psnr: f64,
    /// Largest absolute channel difference.
    pub max_err: f64,
}

pub fn error_metrics(img: &Image, reference: &Image) -> ErrorMetrics {
    assert_eq!(
        (img.width, img.height),
        (reference.width, reference.height),
        "images differ in size"
    );
    let (mut se, mut rel, mut se01, mut max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (a, r) in img
        .pixels
        .iter()
        .flatten()
        .zip(reference.pixels.iter().flatten())
    {
        let (a, r) = (*a as f64, *r as f64);
        let d = a - r;
        se += d * d;
        rel += d * d / (r * r + 0.01);
        let d01 = a.clamp(0.0, 1.0) - r.clamp(0.0, 1.0);
        se01 += d01 * d01;
        max = max.max(d.abs());
    }
    let n = (img.pixels.len() * 3).max(1) as f64;
    let mse01 = se01 / n;
    ErrorMetrics {
        rmse: (se / n).sqrt(),
        rel_mse: rel / n,
        psnr: if mse01 > 0.0 {
            10.0 * (1.0 / mse01).log10()
        } else {
            f64::INFINITY
        },
        max_err: max,
    }
}

/// Least-squares slope of log(y) against log(x): the convergence rate of an error curve
/// (−0.5 for plain Monte Carlo noise against time). `None` with fewer than two usable
/// points (both coordinates positive and finite).
pub fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod metric_tests {
    use super::*;

    #[test]
    fn metrics_of_known_differences() {
        let r = Image {
            width: 2,
            height: 1,
            pixels: vec![[0.5; 3], [0.0; 3]],
        };
        let mut a = r.clone();
        a.pixels[1] = [0.1, 0.1, 0.1];
        let m = error_metrics(&a, &r);
        // Three of six channels off by 0.1: MSE = 0.005.
        assert!((m.rmse - 0.005f64.sqrt()).abs() < 1e-6);
        assert!((m.max_err - 0.1).abs() < 1e-6);
        assert!((m.psnr - 10.0 * (1.0 / 0.005f64).log10()).abs() < 1e-4);
        // Relative MSE: 3 × 0.01/(0 + 0.01) / 6 = 0.5.
        assert!((m.rel_mse - 0.5).abs() < 1e-5);
        assert_eq!(error_metrics(&r, &r).rmse, 0.0);
    }

    #[test]
    fn slope_of_a_power_law() {
        let pts: Vec<(f64, f64)> = (1..8)
            .map(|i| (2f64.powi(i), 3.0 * 2f64.powi(i).powf(-0.5)))
            .collect();
        assert!((loglog_slope(&pts).unwrap() + 0.5).abs() < 1e-9);
        assert!(loglog_slope(&pts[..1]).is_none());
        assert!(loglog_slope(&[(1.0, 0.0), (2.0, 0.0)]).is_none());
    }
}
