//! Writing images: `.png` as 8-bit sRGB (the exact piecewise sRGB curve), `.exr` as linear
//! float32 RGB for HDR comparisons; and [`write_atomically`], through which every file
//! a user asked for (images, reports, plots) is written.
//!
//! A file is never left half-written: it is encoded into a temporary file in the target's
//! own folder (so that the rename stays on one file system), flushed with every error
//! checked, synced to disk, and only then renamed over the target. A failed write
//! leaves the old file (or none) in place and removes the temporary file; a process
//! killed mid-write (SIGKILL, power loss) can leave a stray `.NAME.*.tmp` beside it,
//! never a truncated target.
//!
//! Targets: a missing file or an existing regular file is (re)placed whole. A symlink
//! is followed, and the file it points at is replaced (the link itself stays), provided
//! that file is a regular file. Anything else — `/dev/full`, `/dev/null`, a FIFO, a
//! folder, a link to one of them, a dangling link — is refused with an error naming the
//! path: a rename cannot replace a device, and writing through one would bypass the
//! temporary file that makes the write all-or-nothing.
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use image::ImageEncoder;

use crate::color::to_srgb8;
use crate::render::aov::Aovs;
use crate::render::Image;

pub fn write_image(img: &Image, path: &Path) -> Result<()> {
    write_image_exposed(img, path, 0.0)
}

/// The output formats, from the file name's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// 8-bit sRGB.
    Png,
    /// Linear float32 RGB.
    Exr,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => Ok(Format::Png),
            Some("exr") => Ok(Format::Exr),
            _ => bail!(
                "{}: unknown output format; use a .png (8-bit sRGB) or .exr (linear float) file name",
                path.display()
            ),
        }
    }
}

/// As [`write_image`], with the PNG's values scaled by `2^exposure` first.
pub fn write_image_exposed(img: &Image, path: &Path, exposure: f32) -> Result<()> {
    let format = Format::of(path)?;
    write_atomically(path, |w| encode(img, format, exposure, w))
}

/// Encodes `img` into `w` (which must be checked for errors on flush by the caller).
fn encode<W: Write + Seek>(img: &Image, format: Format, exposure: f32, w: &mut W) -> Result<()> {
    match format {
        Format::Png => {
            let rgb = to_srgb8_image_exposed(img, exposure);
            image::codecs::png::PngEncoder::new(w).write_image(
                rgb.as_raw(),
                img.width,
                img.height,
                image::ExtendedColorType::Rgb8,
            )?;
        }
        Format::Exr => {
            let data: Vec<f32> = img.pixels.iter().flatten().copied().collect();
            image::codecs::openexr::OpenExrEncoder::new(w).write_image(
                bytemuck::cast_slice(&data),
                img.width,
                img.height,
                image::ExtendedColorType::Rgb32F,
            )?;
        }
    }
    Ok(())
}

/// Where `--aov` writes the AOVs of an image written to `image`: beside it, as
/// `NAME.aov.exr` for `NAME.EXT` (`out/rgb_0001.png` → `out/rgb_0001.aov.exr`), or
/// `None` when `image` is an OpenEXR file itself, which then holds them (R, G, B and the
/// AOV channels in one file).
pub fn aov_path(image: &Path) -> Option<PathBuf> {
    if Format::of(image).ok() == Some(Format::Exr) {
        return None;
    }
    let stem = image.file_stem().unwrap_or_default().to_string_lossy();
    Some(image.with_file_name(format!("{stem}.aov.exr")))
}

/// Writes a render's outputs to `image`: the image alone, or with `aovs` the AOVs too,
/// to [`aov_path`]'s file beside it (written first, so that an image on disk always has
/// its AOVs beside it) or, for an OpenEXR `image`, into the image's own file.
pub fn write_image_and_aovs(
    img: &Image,
    aovs: Option<&Aovs>,
    image: &Path,
    exposure: f32,
) -> Result<()> {
    match (aovs, aovs.and_then(|_| aov_path(image))) {
        (Some(aovs), Some(beside)) => {
            write_aovs(&beside, None, aovs)?;
            write_image_exposed(img, image, exposure)
        }
        (Some(aovs), None) => write_aovs(image, Some(img), aovs),
        (None, _) => write_image_exposed(img, image, exposure),
    }
}

/// Writes `aovs` (the channels it was asked for; `crate::render::aov` has the names and
/// conventions) to the OpenEXR file `path`, atomically, with the linear R, G, B of
/// `rgb` first when given: one part, float channels as f32 and the ids (`instance`,
/// `material`) as u32, ZIP-compressed scan lines.
pub fn write_aovs(path: &Path, rgb: Option<&Image>, aovs: &Aovs) -> Result<()> {
    if let Some(img) = rgb {
        if (img.width, img.height) != (aovs.width, aovs.height) {
            bail!(
                "{}: internal error: a {}x{} image with {}x{} AOVs",
                path.display(),
                img.width,
                img.height,
                aovs.width,
                aovs.height
            );
        }
    }
    write_atomically(path, |w| encode_aovs(rgb, aovs, w))
}

fn encode_aovs<W: Write + Seek>(rgb: Option<&Image>, aovs: &Aovs, w: &mut W) -> Result<()> {
    use crate::render::aov::{Aov, AovPixel};
    use exr::prelude::{
        AnyChannel, AnyChannels, Encoding, FlatSamples, Layer, LayerAttributes, Text, Vec2,
        WritableImage,
    };
    let floats =
        |f: &dyn Fn(&AovPixel) -> f32| FlatSamples::F32(aovs.pixels.iter().map(f).collect());
    let ids = |f: &dyn Fn(&AovPixel) -> u32| FlatSamples::U32(aovs.pixels.iter().map(f).collect());
    let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
    let mut add = |name: &str, samples: FlatSamples| channels.push(AnyChannel::new(name, samples));
    if let Some(img) = rgb {
        for (c, name) in ["R", "G", "B"].into_iter().enumerate() {
            add(
                name,
                FlatSamples::F32(img.pixels.iter().map(|p| p[c]).collect()),
            );
        }
    }
    for aov in aovs.channels.iter() {
        let names = aov.channels();
        match aov {
            Aov::Depth => add(names[0], floats(&|p| p.depth)),
            Aov::Distance => add(names[0], floats(&|p| p.distance)),
            Aov::Instance => add(names[0], ids(&|p| p.instance)),
            Aov::Material => add(names[0], ids(&|p| p.material)),
            Aov::Mask => add(names[0], floats(&|p| p.mask())),
            Aov::Normal | Aov::Albedo | Aov::Position => {
                for (c, name) in names.iter().enumerate() {
                    let samples = match aov {
                        Aov::Normal => floats(&|p| p.normal[c]),
                        Aov::Albedo => floats(&|p| p.albedo[c]),
                        _ => floats(&|p| p.position[c]),
                    };
                    add(name, samples);
                }
            }
        }
    }
    if channels.is_empty() {
        bail!("no channels to write");
    }
    let attributes = LayerAttributes {
        comments: Some(Text::from(
            "ashray auxiliary outputs of the pixel-centre ray's first hit (docs/aov.md)",
        )),
        ..Default::default()
    };
    let layer = Layer::new(
        Vec2(aovs.width as usize, aovs.height as usize),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels.into()),
    );
    exr::image::Image::from_layer(layer)
        .write()
        .to_buffered(w)
        .map_err(|e| anyhow!("OpenEXR: {e}"))?;
    Ok(())
}

/// Writes a PNG/EXR-independent image buffer (a diff image, a plot) atomically; the
/// format follows the extension as in [`image::RgbImage::save`].
pub fn save_rgb8(img: &image::RgbImage, path: &Path) -> Result<()> {
    let format = image::ImageFormat::from_path(path)
        .map_err(|e| anyhow!("{}: cannot tell the image format: {e}", path.display()))?;
    write_atomically(path, |w| Ok(img.write_to(w, format)?))
}

/// Writes `bytes` to `path` atomically (see the module documentation).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomically(path, |w| Ok(w.write_all(bytes)?))
}

/// Where the bytes for `path` end up: `path` itself, or the regular file a symlink at
/// `path` points to. Refuses targets that are not (links to) regular files.
pub fn resolve_target(path: &Path) -> Result<PathBuf> {
    if path.as_os_str().is_empty() {
        bail!("the output file name is empty");
    }
    let link = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(path.to_path_buf()),
        Err(e) => bail!("{}: cannot write the output: {e}", path.display()),
    };
    let (meta, target) = if link.file_type().is_symlink() {
        let target = std::fs::canonicalize(path).map_err(|e| {
            anyhow!(
                "{}: the output is a symbolic link whose target cannot be resolved ({e}); \
                 remove the link or point it at a regular file",
                path.display()
            )
        })?;
        let meta = std::fs::metadata(&target)
            .with_context(|| format!("{}: cannot inspect {}", path.display(), target.display()))?;
        (meta, target)
    } else {
        (link, path.to_path_buf())
    };
    if !meta.file_type().is_file() {
        let via = if target != path {
            format!(" (a link to {})", target.display())
        } else {
            String::new()
        };
        bail!(
            "{}{via} is {}, not a regular file: ashray writes its output to regular files only",
            path.display(),
            describe_kind(&meta.file_type())
        );
    }
    Ok(target)
}

fn describe_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a folder"
    } else {
        "a special file"
    }
}

/// The folder a target lives in ("." for a bare file name).
fn folder_of(target: &Path) -> &Path {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Checks, before any long work, that `path` could be written: the target kind is
/// acceptable and its folder takes a new file. Leaves nothing behind.
pub fn check_writable(path: &Path) -> Result<()> {
    let target = resolve_target(path)?;
    let dir = folder_of(&target);
    temp_in(dir, &target).map_err(|e| cannot_create(path, dir, e))?;
    Ok(())
}

fn cannot_create(path: &Path, dir: &Path, e: std::io::Error) -> anyhow::Error {
    anyhow!(
        "{}: cannot write the output: cannot create a file in {} ({e})",
        path.display(),
        dir.display()
    )
}

/// A temporary file beside `target`, named after it, with the mode a new file would
/// get (0o666 less the umask); [`write_atomically`] copies an existing file's mode.
fn temp_in(dir: &Path, target: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut b = tempfile::Builder::new();
    b.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir)
}

/// Writes a file all-or-nothing: `write` fills a buffered temporary file beside the
/// target, which is flushed, synced and renamed over the target only if every step
/// succeeded. Every error names `path`.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<&mut File>) -> Result<()>,
) -> Result<()> {
    let target = resolve_target(path)?;
    let dir = folder_of(&target);
    let mut tmp = temp_in(dir, &target).map_err(|e| cannot_create(path, dir, e))?;
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        anyhow!("{}: cannot write the output: {what}: {e}", path.display())
    };
    // An existing file keeps its permissions.
    if let Ok(m) = std::fs::metadata(&target) {
        std::fs::set_permissions(tmp.path(), m.permissions())
            .map_err(|e| fail("setting its permissions", &e))?;
    }
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        write(&mut w).map_err(|e| fail("encoding", &format!("{e:#}")))?;
        // BufWriter's drop would swallow the last write's error (a full disk shows up
        // here): flush and unwrap it explicitly.
        w.flush().map_err(|e| fail("writing", &e))?;
        w.into_inner()
            .map_err(|e| fail("writing", &e.into_error()))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| fail("syncing to disk", &e))?;
    tmp.persist(&target).map_err(|e| {
        fail(
            &format!("renaming the temporary file over {}", target.display()),
            &e.error,
        )
    })?;
    // Make the rename itself durable. Some file systems cannot sync a folder (EINVAL);
    // the file's data is on disk either way, so that is not an error.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A device that takes no bytes: every write fails as on a full disk.
    struct Full;
    impl Write for Full {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::from_raw_os_error(28))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    impl Seek for Full {
        fn seek(&mut self, _: std::io::SeekFrom) -> std::io::Result<u64> {
            Ok(0)
        }
    }

    fn tiny() -> Image {
        Image {
            width: 3,
            height: 2,
            pixels: vec![[0.5, 0.25, 1.0]; 6],
        }
    }

    #[test]
    fn a_full_device_fails_the_encoders_through_a_buffer() {
        for f in [Format::Png, Format::Exr] {
            // The buffer holds everything a 3x2 image needs: the error only appears on
            // flush, which is where write_atomically looks for it.
            let mut w = BufWriter::new(Full);
            let encoded = encode(&tiny(), f, 0.0, &mut w);
            let flushed = encoded.is_ok() && w.flush().is_ok();
            assert!(!flushed, "{f:?}: a full device went unnoticed");
        }
    }
}
