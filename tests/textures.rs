//! The GPU's samplers against the CPU reference's (src/scene/texture.rs): the same
//! texels, address modes, filters, mip levels and sRGB decoding, through the
//! renderer's own texture_lookup (shaders/texels.comp) on lavapipe with validation on.
mod common;

use std::sync::Arc;

use ashray::gpu_types::TextureQuery;
use ashray::render::gpu::GpuRenderer;
use ashray::scene::flatten::FlatScene;
use ashray::scene::texture::{Filter, SamplerDesc, Texture, Wrap};
use common::*;

/// A deterministic pseudo-random generator (xorshift), so that failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Textures with smooth gradients plus noise (odd sizes: non-power-of-two mip chains),
/// under every address mode and filter combination: texture k < 15 with sampler k, then
/// 15 more that share those samplers in a shuffled order (each texture's sampler is a
/// specialization constant of its own texture site in texture_lookup).
fn textures() -> (Vec<Texture>, Vec<SamplerDesc>) {
    let mut samplers = Vec::new();
    for wrap in [Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat] {
        for (filter, mipmap) in [
            (Filter::Nearest, None),
            (Filter::Linear, None),
            (Filter::Linear, Some(Filter::Nearest)),
            (Filter::Linear, Some(Filter::Linear)),
            (Filter::Nearest, Some(Filter::Linear)),
        ] {
            samplers.push(SamplerDesc {
                wrap_s: wrap,
                wrap_t: if wrap == Wrap::Repeat {
                    Wrap::MirroredRepeat
                } else {
                    wrap
                },
                mag: filter,
                min: filter,
                mipmap,
            });
        }
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut textures = Vec::new();
    let n = samplers.len();
    let sampler_of = |k: usize| if k < n { k } else { (7 * k + 3) % n };
    for k in 0..2 * n {
        let s = &samplers[sampler_of(k)];
        // One large texture (a long mip chain, as glTF models have), the rest small.
        let (w, h) = if k == 3 {
            (2048, 1024)
        } else {
            (37 + 8 * (k as u32 % 3), 19 + 16 * (k as u32 % 2))
        };
        let texels = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let mut g = |a: u32, b: u32| {
                    ((a * 255 / w + b * 97 / h + (rng.next() % 64) as u32) % 256) as u8
                };
                [g(x, y), g(y, x), g(x + y, 0), g(0, 3 * x)]
            })
            .collect();
        textures.push(Texture::new(
            format!("t{k}"),
            w,
            h,
            texels,
            k % 2 == 0,
            sampler_of(k) as u32,
            s.mipmap.is_some(),
        ));
    }
    (textures, samplers)
}

#[test]
fn gpu_samplers_read_what_the_cpu_reference_reads() {
    let (textures, samplers) = textures();
    // Any scene will do for the bindings; the textures are what is under test.
    let mut flat = FlatScene::from_scene(&ashray::scene::builtin::icosphere_scene()).unwrap();
    flat.features.textures = textures.len() as u32;
    flat.features.samplers = samplers.len() as u32;
    flat.textures = Arc::new(textures);
    flat.samplers = samplers;
    let mut rng = Rng(12345);
    let mut queries = Vec::new();
    for t in 0..flat.textures.len() as u32 {
        for _ in 0..400 {
            queries.push(TextureQuery {
                uv: [rng.unit() * 5.0 - 2.0, rng.unit() * 5.0 - 2.0],
                lod: rng.unit() * 13.0 - 1.0,
                texture: t,
            });
        }
    }
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let got = gpu.sample_textures(&flat, &queries).unwrap();
    drop(gpu);
    assert_clean(&messages);
    // Worst channel difference, per colour space: (difference, query index).
    let mut worst = [(0.0f32, 0usize); 2];
    for (i, (q, g)) in queries.iter().zip(&got).enumerate() {
        let t = &flat.textures[q.texture as usize];
        let c = t.sample(&flat.samplers[t.sampler as usize], q.uv, q.lod);
        let d = (0..4).map(|k| (g[k] - c[k]).abs()).fold(0.0, f32::max);
        let w = &mut worst[t.srgb as usize];
        if d > w.0 {
            *w = (d, i);
        }
    }
    for (space, &(d, i)) in ["linear", "sRGB"].iter().zip(&worst) {
        let q = queries[i];
        let t = &flat.textures[q.texture as usize];
        eprintln!(
            "{space}: worst {d:.6} at {q:?}, {:?}, {} levels: GPU {:?}, CPU {:?}",
            flat.samplers[t.sampler as usize],
            t.levels.len(),
            got[i],
            t.sample(&flat.samplers[t.sampler as usize], q.uv, q.lod)
        );
    }
    // Linear textures are 16-bit on the device (src/vk/texture.rs) and filtered in
    // float: the same values to ~1e-5 (stored as 8-bit UNORM, lavapipe's 8-bit filter
    // path is off by up to 0.0034 here). sRGB textures add the device's sRGB decoding
    // (lavapipe approximates the curve): within 1/255.
    assert!(worst[0].0 < 1e-4, "linear: worst difference {}", worst[0].0);
    assert!(
        worst[1].0 < 1.0 / 255.0,
        "sRGB: worst difference {}",
        worst[1].0
    );
}

/// A scene with more textures than texture_lookup has sites is refused with an error
/// that names both numbers, before any pipeline is built.
#[test]
fn more_textures_than_texture_sites_is_a_clear_error() {
    use ashray::render::specialize::TEXTURE_SITES;
    let n = TEXTURE_SITES + 1;
    let textures: Vec<Texture> = (0..n)
        .map(|k| Texture::new(format!("t{k}"), 1, 1, vec![[255; 4]], false, 0, false))
        .collect();
    let mut flat = FlatScene::from_scene(&ashray::scene::builtin::icosphere_scene()).unwrap();
    flat.features.textures = n as u32;
    flat.features.samplers = 1;
    flat.textures = Arc::new(textures);
    flat.samplers = vec![SamplerDesc::default()];
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let query = TextureQuery {
        uv: [0.5, 0.5],
        lod: 0.0,
        texture: 0,
    };
    let e = format!("{:#}", gpu.sample_textures(&flat, &[query]).unwrap_err());
    assert!(
        e.contains(&format!("{n} textures")) && e.contains(&format!("at most {TEXTURE_SITES}")),
        "{e}"
    );
    drop(gpu);
    assert_clean(&messages);
}
