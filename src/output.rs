//! Writing images: `.png` as 8-bit sRGB (the course's sRGB curve), `.exr` as linear
//! float32 RGB for HDR comparisons.
use std::path::Path;

use anyhow::{bail, Context, Result};

use crate::color::to_srgb8;
use crate::render::Image;

pub fn write_image(img: &Image, path: &Path) -> Result<()> {
    write_image_exposed(img, path, 0.0)
}

/// As [`write_image`], with the PNG's values scaled by `2^exposure` first.
pub fn write_image_exposed(img: &Image, path: &Path, exposure: f32) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("png") => to_srgb8_image_exposed(img, exposure)
            .save(path)
            .with_context(|| format!("writing {}", path.display())),
        Some("exr") => {
            let data: Vec<f32> = img.pixels.iter().flatten().copied().collect();
            image::Rgb32FImage::from_raw(img.width, img.height, data)
                .expect("pixel count matches the size")
                .save(path)
                .with_context(|| format!("writing {}", path.display()))
        }
        _ => bail!(
            "{}: unknown output format; use a .png (8-bit sRGB) or .exr (linear float) file name",
            path.display()
        ),
    }
}

pub fn to_srgb8_image(img: &Image) -> image::RgbImage {
    to_srgb8_image_exposed(img, 0.0)
}

pub fn to_srgb8_image_exposed(img: &Image, exposure: f32) -> image::RgbImage {
    let k = exposure.exp2();
    let data = img
        .pixels
        .iter()
        .flatten()
        .map(|&c| to_srgb8(c * k))
        .collect();
    image::RgbImage::from_raw(img.width, img.height, data).expect("pixel count matches the size")
}
