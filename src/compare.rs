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

impl SrgbDiff {
    pub fn outlier_fraction(&self) -> f64 {
        self.outliers as f64 / self.pixels.max(1) as f64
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
