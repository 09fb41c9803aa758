//! glTF textures → [`Texture`]s and [`SamplerDesc`]s, decoded once per (image, colour
//! space, sampler): the same image used as sRGB colour and as linear data (or under two
//! samplers) becomes two textures, because the GPU path gives each its own Vulkan
//! format and the sampler is part of the texture's record.
use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{anyhow, bail, Result};

use super::files::{AssetPolicy, MAX_IMAGE_FILE};
use crate::gpu_types::TextureSlot;
use crate::scene::texture::{Filter, SamplerDesc, Texture, Wrap};

/// The largest image side accepted (the Vulkan limit of most devices; lavapipe's too).
pub const MAX_SIDE: u32 = 16384;

/// The most texels all of a scene's decoded images may hold together (each decoded
/// once, as RGBA8: 2 GiB), checked from the image headers before decoding.
pub const MAX_TEXELS: u64 = 1 << 29;

/// A decoded image: width, height, RGBA8 texels.
type Decoded = std::sync::Arc<(u32, u32, Vec<[u8; 4]>)>;

/// Where an image's bytes come from: images naming the same source are decoded once.
#[derive(Clone, PartialEq, Eq, Hash)]
enum SourceKey {
    View(usize),
    DataUri(usize),
    File(PathBuf),
}

pub struct TextureSet<'a> {
    buffers: &'a [gltf::buffer::Data],
    policy: &'a AssetPolicy,
    pub textures: Vec<Texture>,
    pub samplers: Vec<SamplerDesc>,
    by_key: HashMap<(SourceKey, bool, usize), u32>,
    sampler_index: HashMap<SamplerDesc, u32>,
    /// Decoded images (RGBA8) by source, or why they could not be decoded.
    decoded: HashMap<SourceKey, std::result::Result<Decoded, String>>,
    /// Texels decoded so far, against [`MAX_TEXELS`].
    texels: u64,
    pub warnings: Vec<String>,
    /// The textures an earlier load of the same file made (the previous animation
    /// frame's): a texture that comes out at the same index with the same name, colour
    /// space and sampler is taken from there instead of being decoded and mipmapped
    /// again. Its slot in `textures` holds a stand-in without levels until [`finish`].
    ///
    /// [`finish`]: TextureSet::finish
    pub reuse: Option<std::sync::Arc<Vec<Texture>>>,
}

fn wrap_mode(w: gltf::texture::WrappingMode) -> Wrap {
    use gltf::texture::WrappingMode::*;
    match w {
        Repeat => Wrap::Repeat,
        ClampToEdge => Wrap::ClampToEdge,
        MirroredRepeat => Wrap::MirroredRepeat,
    }
}

/// A glTF sampler as Vulkan sampler state (defaults: see [`SamplerDesc::default`]).
pub fn sampler_desc(s: &gltf::texture::Sampler) -> SamplerDesc {
    use gltf::texture::{MagFilter, MinFilter};
    let d = SamplerDesc::default();
    let mag = match s.mag_filter() {
        Some(MagFilter::Nearest) => Filter::Nearest,
        Some(MagFilter::Linear) => Filter::Linear,
        None => d.mag,
    };
    let (min, mipmap) = match s.min_filter() {
        None => (d.min, d.mipmap),
        Some(MinFilter::Nearest) => (Filter::Nearest, None),
        Some(MinFilter::Linear) => (Filter::Linear, None),
        Some(MinFilter::NearestMipmapNearest) => (Filter::Nearest, Some(Filter::Nearest)),
        Some(MinFilter::LinearMipmapNearest) => (Filter::Linear, Some(Filter::Nearest)),
        Some(MinFilter::NearestMipmapLinear) => (Filter::Nearest, Some(Filter::Linear)),
        Some(MinFilter::LinearMipmapLinear) => (Filter::Linear, Some(Filter::Linear)),
    };
    SamplerDesc {
        wrap_s: wrap_mode(s.wrap_s()),
        wrap_t: wrap_mode(s.wrap_t()),
        mag,
        min,
        mipmap,
    }
}

/// KHR_texture_transform as the 2×3 matrix T·R·S of the extension's specification
/// (uv' = T R S uv: scale, then rotate by −rotation in UV space, then offset).
pub fn transform_rows(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> ([f32; 3], [f32; 3]) {
    let (s, c) = rotation.sin_cos();
    (
        [c * scale[0], s * scale[1], offset[0]],
        [-s * scale[0], c * scale[1], offset[1]],
    )
}

impl<'a> TextureSet<'a> {
    pub fn new(
        buffers: &'a [gltf::buffer::Data],
        policy: &'a AssetPolicy,
        reuse: Option<std::sync::Arc<Vec<Texture>>>,
    ) -> Self {
        TextureSet {
            reuse,
            buffers,
            policy,
            texels: 0,
            textures: Vec::new(),
            samplers: Vec::new(),
            by_key: HashMap::new(),
            sampler_index: HashMap::new(),
            decoded: HashMap::new(),
            warnings: Vec::new(),
        }
    }

    /// Where `image`'s bytes come from (a file URI resolved under the policy).
    fn source_key(&self, image: &gltf::Image) -> Result<SourceKey> {
        Ok(match image.source() {
            gltf::image::Source::View { view, .. } => SourceKey::View(view.index()),
            gltf::image::Source::Uri { uri, .. } if uri.starts_with("data:") => {
                SourceKey::DataUri(image.index())
            }
            gltf::image::Source::Uri { uri, .. } => SourceKey::File(self.policy.resolve(uri)?),
        })
    }

    fn image_bytes(&self, image: &gltf::Image) -> Result<Vec<u8>> {
        match image.source() {
            gltf::image::Source::View { view, .. } => {
                let buf = &self.buffers[view.buffer().index()];
                let (start, len) = (view.offset(), view.length());
                buf.get(start..start.saturating_add(len))
                    .map(|b| b.to_vec())
                    .ok_or_else(|| {
                        anyhow!(
                            "its buffer view {} ({len} bytes at {start}) lies outside buffer {} ({} bytes)",
                            view.index(),
                            view.buffer().index(),
                            buf.len()
                        )
                    })
            }
            gltf::image::Source::Uri { uri, .. } => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let (_, data) = rest
                        .split_once(";base64,")
                        .ok_or_else(|| anyhow!("its data URI is not base64"))?;
                    base64::decode(data).map_err(|e| anyhow!("its data URI: {e}"))
                } else {
                    self.policy.read_whole(uri, MAX_IMAGE_FILE)
                }
            }
        }
    }

    fn decode(&mut self, image: &gltf::Image) -> Result<(u32, u32, Vec<[u8; 4]>)> {
        let bytes = self.image_bytes(image)?;
        // Refuse absurd sizes before decoding allocates them.
        let reader = image::ImageReader::new(std::io::Cursor::new(&bytes))
            .with_guessed_format()
            .map_err(|e| anyhow!("{e}"))?;
        let (w, h) = reader
            .into_dimensions()
            .map_err(|e| anyhow!("not a readable PNG or JPEG: {e}"))?;
        if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
            bail!("its size {w}×{h} is outside 1..={MAX_SIDE} per side");
        }
        let n = w as u64 * h as u64;
        if self.texels + n > MAX_TEXELS {
            bail!("its {w}×{h} texels would bring the scene's textures past {MAX_TEXELS} texels");
        }
        self.texels += n;
        let mut reader = image::ImageReader::new(std::io::Cursor::new(&bytes))
            .with_guessed_format()
            .map_err(|e| anyhow!("{e}"))?;
        // The decoder's own allocation limit, for formats whose header understates.
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(n * 16 + (1 << 20));
        reader.limits(limits);
        let img = reader.decode().map_err(|e| anyhow!("{e}"))?;
        // One RGBA8 copy, reinterpreted as texels without another.
        let rgba = img.into_rgba8().into_raw();
        let texels: Vec<[u8; 4]> = bytemuck::allocation::try_cast_vec(rgba)
            .unwrap_or_else(|(_, v)| bytemuck::cast_slice(&v).to_vec());
        Ok((w, h, texels))
    }

    /// The decoded image of `key` (decoded on first use).
    fn image(
        &mut self,
        image: &gltf::Image,
        key: &SourceKey,
    ) -> std::result::Result<Decoded, String> {
        if !self.decoded.contains_key(key) {
            let d = self
                .decode(image)
                .map(std::sync::Arc::new)
                .map_err(|e| e.to_string());
            self.decoded.insert(key.clone(), d);
        }
        self.decoded[key].clone()
    }

    /// Whether texture `i` of [`reuse`](Self::reuse) is the one this load makes next.
    fn reusable(&self, i: usize, name: &str, srgb: bool, sampler: u32) -> bool {
        self.reuse
            .as_ref()
            .and_then(|r| r.get(i))
            .is_some_and(|t| t.name == name && t.srgb == srgb && t.sampler == sampler)
    }

    /// The textures made, stand-ins replaced by what they stand for: the earlier
    /// load's list itself (shared, not copied) when every texture came from it.
    pub fn finish(&mut self) -> std::sync::Arc<Vec<Texture>> {
        let textures = std::mem::take(&mut self.textures);
        match &self.reuse {
            Some(r)
                if r.len() == textures.len() && textures.iter().all(|t| t.levels.is_empty()) =>
            {
                r.clone()
            }
            Some(r) => std::sync::Arc::new(
                textures
                    .into_iter()
                    .enumerate()
                    .map(|(i, t)| if t.levels.is_empty() { r[i].clone() } else { t })
                    .collect(),
            ),
            None => std::sync::Arc::new(textures),
        }
    }

    /// The slot for a material's texture reference, or `None` (with a warning) when its
    /// image cannot be read; the material then renders with its factor alone.
    pub fn slot(
        &mut self,
        what: &str,
        tex: gltf::Texture,
        tex_coord: u32,
        transform: Option<gltf::texture::TextureTransform>,
        srgb: bool,
    ) -> Option<TextureSlot> {
        let image = tex.source();
        let sampler = sampler_desc(&tex.sampler());
        let sampler_count = self.samplers.len() as u32;
        let s = *self.sampler_index.entry(sampler).or_insert(sampler_count);
        if s == sampler_count {
            self.samplers.push(sampler);
        }
        let name = || {
            image
                .name()
                .map_or(format!("{}", image.index()), str::to_string)
        };
        let source = match self.source_key(&image) {
            Ok(k) => k,
            // (A URI the policy refuses never gets here: the loader refuses the file
            // first.)
            Err(e) => {
                self.warnings.push(format!(
                    "{what}: image {} cannot be used ({e}); the texture is ignored",
                    name()
                ));
                return None;
            }
        };
        let key = (source.clone(), srgb, s as usize);
        let index = match self.by_key.get(&key) {
            Some(&i) => i,
            None if self.reusable(self.textures.len(), &texture_name(&image), srgb, s) => {
                let i = self.textures.len() as u32;
                self.textures.push(Texture {
                    name: texture_name(&image),
                    srgb,
                    sampler: s,
                    levels: Vec::new(),
                });
                self.by_key.insert(key, i);
                i
            }
            None => {
                let data = match self.image(&image, &source) {
                    Ok(d) => d,
                    Err(e) => {
                        self.warnings.push(format!(
                            "{what}: image {} cannot be used ({e}); the texture is ignored",
                            name()
                        ));
                        return None;
                    }
                };
                let t = Texture::new(
                    texture_name(&image),
                    data.0,
                    data.1,
                    data.2.clone(),
                    srgb,
                    s,
                    sampler.mipmap.is_some(),
                );
                let i = self.textures.len() as u32;
                self.textures.push(t);
                self.by_key.insert(key, i);
                i
            }
        };
        let (mut u_row, mut v_row) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let mut texcoord = tex_coord;
        if let Some(t) = transform {
            (u_row, v_row) = transform_rows(t.offset(), t.rotation(), t.scale());
            if let Some(c) = t.tex_coord() {
                texcoord = c;
            }
        }
        if texcoord > 1 {
            self.warnings.push(format!(
                "{what}: TEXCOORD_{texcoord} is not supported (only 0 and 1); TEXCOORD_0 is used"
            ));
            texcoord = 0;
        }
        Some(TextureSlot {
            u_row,
            texture: index + 1,
            v_row,
            texcoord,
        })
    }
}

/// A texture's name: the image's, else its file's URI, else its index.
fn texture_name(image: &gltf::Image) -> String {
    image
        .name()
        .map(str::to_string)
        .or_else(|| match image.source() {
            gltf::image::Source::Uri { uri, .. } if !uri.starts_with("data:") => {
                Some(uri.to_string())
            }
            _ => None,
        })
        .unwrap_or_else(|| format!("image {}", image.index()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_transform_matches_the_extension() {
        // The extension's example: rotate 90° (π/2) then offset (0, 1) maps (1, 0) to
        // (0, 0) and (0, 1) to (1, 1)  (rotation is counter-clockwise in UV space,
        // which has v down, hence the sign pattern).
        let (u, v) = transform_rows([0.0, 1.0], std::f32::consts::FRAC_PI_2, [1.0, 1.0]);
        let apply = |p: [f32; 2]| {
            [
                u[0] * p[0] + u[1] * p[1] + u[2],
                v[0] * p[0] + v[1] * p[1] + v[2],
            ]
        };
        let a = apply([1.0, 0.0]);
        let b = apply([0.0, 1.0]);
        assert!(a[0].abs() < 1e-6 && a[1].abs() < 1e-6, "{a:?}");
        assert!(
            (b[0] - 1.0).abs() < 1e-6 && (b[1] - 1.0).abs() < 1e-6,
            "{b:?}"
        );
        // Scale applies before the offset.
        let (u, v) = transform_rows([0.5, 0.25], 0.0, [2.0, 3.0]);
        assert_eq!((u, v), ([2.0, 0.0, 0.5], [0.0, 3.0, 0.25]));
    }
}
