//! The host's half of every driver workaround (docs/driver-workarounds.md), in one
//! place, so that [`super::gpu`] reads as the plain Vulkan path and calls these by name.
//!
//! ashray is developed on lavapipe, Mesa's CPU Vulkan driver (its shader engine,
//! llvmpipe, runs 8 invocations in the lanes of one SIMD register). Each item below
//! exists because of how that driver behaves, costs a GPU little or nothing, and says
//! how it is detected or overridden:
//!
//! 1. **Passes of at most [`SAMPLES_PER_PASS`] samples** ([`passes`],
//!    [`loops_were_cut`], [`retry_with_fewer_samples`]): llvmpipe silently ends every
//!    loop of an 8-lane batch after 65535 iterations in all. The shader half is
//!    `report_cut_loops` in `shaders/lib/workarounds.glsl`.
//! 2. **Texel-buffer views of the scene buffers** ([`texel_fetch`],
//!    [`fits_texel_view`]): on CPU devices a divergent texel fetch is a gather, a
//!    storage load a per-lane loop. `ASHRAY_TEXEL_FETCH=0|1` overrides the device's
//!    choice. The shader half is `load_node` / `load_prim` in
//!    `shaders/lib/buffers.glsl` (`TEXEL_NODES`, `TEXEL_PRIMS`, `TEXEL_SCENE`).
//! 3. **16-bit linear textures** ([`texture_format`], [`texel_bytes`],
//!    [`device_texels`]): lavapipe filters 8-bit UNORM images in 8-bit fixed point.
//! 4. **Textures indexed by constants only** ([`trace_module`]): without
//!    `shaderSampledImageArrayDynamicIndexing` each texture needs a "site" of its own in
//!    `texture_lookup` (`shaders/lib/textures.glsl`), and the driver parses every site,
//!    so trace.comp comes in builds with fewer sites.
//!
//! Two more live in the shaders alone: the scene buffers read as arrays of vec4 rows
//! (`shaders/lib/buffers.glsl`) and the division-free shear of `intersect_triangle`
//! (`shaders/lib/intersect.glsl`).
use std::borrow::Cow;

use anyhow::{bail, Result};
use ash::vk;

use super::gpu::TRACE_MODULES;
use crate::gpu_types::RayCounters;
use crate::vk::devices::DeviceInfo;

// 1. Passes: llvmpipe's loop iteration cap.

/// Samples per pixel per dispatch by default. Measured on lavapipe: the default scene at
/// depth 5 runs out of loop iterations at about 240 samples per invocation; 16 leaves
/// a wide margin for larger scenes and deeper paths, and the probe catches the rest.
pub const SAMPLES_PER_PASS: u32 = 16;

/// The passes of a tile of `spp` samples per pixel at `per_pass` samples each, as
/// (first sample, sample count): one dispatch each, each adding to the running sum the
/// one before left in the output buffer, so the sum is the same as from one pass.
pub fn passes(spp: u32, per_pass: u32) -> impl Iterator<Item = (u32, u32)> {
    (0..spp)
        .step_by(per_pass.max(1) as usize)
        .map(move |first| (first, per_pass.min(spp - first)))
}

/// Whether the shader's loop probe (`report_cut_loops`) found its loops cut short in the
/// tile these counters are of: then its image and counts are wrong, and it must be
/// rendered again. On drivers without a loop cap this is never true.
pub fn loops_were_cut(counters: &RayCounters) -> bool {
    counters.truncated != 0
}

/// The samples per pass to render a cut-short tile again with: a quarter of
/// `per_pass` (each pass then runs a quarter of the loop iterations), or an error that
/// says what to do when even one sample per pass was cut short on `device`.
pub fn retry_with_fewer_samples(device: &str, per_pass: u32) -> Result<u32> {
    if per_pass <= 1 {
        bail!(
            "{device}: the driver cut the shader's loops short even at one sample per \
             dispatch (lavapipe allows 65535 loop iterations per 8 invocations); \
             lower --max-depth or --light-samples, or use another device"
        );
    }
    Ok((per_pass / 4).max(1))
}

// 2. Texel-buffer views of the scene buffers and the ray set.

/// Whether the scene buffers of set 0 (the nodes and primitives, and the normals,
/// materials, lights, instances, area lights and planes), and the ray set of rays.comp,
/// are read through texel-buffer views on this device: on CPU devices (lavapipe,
/// SwiftShader). There a storage-buffer load whose address differs between lanes is a
/// loop over the lanes, with a bounds check and a branch for every component, while a
/// texel fetch is one gather with its bounds checked lane by lane in SIMD. Traversal is
/// mostly such loads: on lavapipe, the bunny's view rays traced 4–5× faster through the
/// views (docs/throughput.md). GPUs fetch both kinds through the same caches, and a
/// storage buffer has no size limit, so they keep storage buffers.
/// `ASHRAY_TEXEL_FETCH=0|1` overrides the device type (for measurements).
pub fn texel_fetch(info: &DeviceInfo) -> bool {
    match std::env::var("ASHRAY_TEXEL_FETCH").ok().as_deref() {
        Some("0") => false,
        Some("1") => true,
        _ => info.raw_type == vk::PhysicalDeviceType::CPU,
    }
}

/// Whether a buffer of `bytes` is read through its texel view (the specialization
/// constants `TEXEL_NODES`, `TEXEL_PRIMS`, `TEXEL_SCENE`): when the renderer uses texel views at all
/// (`enabled`, from [`texel_fetch`]) and the buffer's 16-byte texels are within the
/// device's `maxTexelBufferElements` (at least 65 536 in Vulkan, 128 Mi on lavapipe).
/// A larger buffer is read as a storage buffer.
pub fn fits_texel_view(enabled: bool, bytes: usize, max_texels: u32) -> bool {
    enabled && (bytes as u64).div_ceil(16) <= max_texels as u64
}

// 3. 16-bit linear textures.

/// The Vulkan format of a texture: `R8G8B8A8_SRGB` for sRGB colour (the sampler decodes
/// to linear before it filters, as the CPU reference does), `R16G16B16A16_UNORM` for
/// linear data (normals, metallic-roughness). lavapipe filters 8-bit UNORM images in
/// 8-bit fixed point and rounds the result to 1/255, an error that a normal map turns
/// into a visibly different highlight on a smooth GGX surface (NormalTangentMirrorTest
/// at 40×30: 1.2 % of pixels off the CPU reference); from 16-bit storage it filters in
/// float, as the CPU does (tests/textures.rs: 6e-6). The cost is twice the memory.
pub fn texture_format(srgb: bool) -> vk::Format {
    if srgb {
        vk::Format::R8G8B8A8_SRGB
    } else {
        vk::Format::R16G16B16A16_UNORM
    }
}

/// Bytes per texel on the device in [`texture_format`]: 4 (sRGB) or 8 (linear).
pub fn texel_bytes(srgb: bool) -> usize {
    if srgb {
        4
    } else {
        8
    }
}

/// The bytes of one mip level as [`texture_format`] stores them: the 8-bit texels as
/// they are for sRGB, each channel widened by `c·257` (= `c·65535/255` exactly: the
/// same value in 16-bit UNORM) for linear data.
pub fn device_texels(srgb: bool, texels: &[[u8; 4]]) -> Cow<'_, [u8]> {
    if srgb {
        Cow::Borrowed(bytemuck::cast_slice(texels))
    } else {
        let wide: Vec<u16> = texels.iter().flatten().map(|&c| c as u16 * 257).collect();
        Cow::Owned(bytemuck::cast_slice(&wide).to_vec())
    }
}

// 4. Textures indexed by constants only.

/// The index into [`TRACE_MODULES`] of the build of trace.comp to render a scene of
/// `textures` textures with: the one with the fewest texture sites that has a site for
/// each (the driver parses every site before specialization drops the unused ones:
/// 128 sites add about a second to every pipeline creation on lavapipe), or the last,
/// which has the most, when `fewest` is off or none has enough (the renderer refuses a
/// scene with more textures than sites before it gets here).
pub fn trace_module(textures: u32, fewest: bool) -> usize {
    let enough = TRACE_MODULES
        .iter()
        .position(|&(sites, _)| sites >= textures as usize);
    match (fewest, enough) {
        (true, Some(i)) => i,
        _ => TRACE_MODULES.len() - 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_cover_every_sample_once_in_order() {
        for (spp, per_pass) in [(1, 16), (16, 16), (17, 16), (100, 7), (5, 1)] {
            let mut next = 0;
            for (first, count) in passes(spp, per_pass) {
                assert_eq!(first, next, "spp {spp}, {per_pass} per pass");
                assert!((1..=per_pass).contains(&count));
                next += count;
            }
            assert_eq!(next, spp);
        }
    }

    #[test]
    fn retries_quarter_the_samples_down_to_one_then_fail() {
        let mut per_pass = 16;
        let mut seen = vec![per_pass];
        while let Ok(fewer) = retry_with_fewer_samples("device", per_pass) {
            per_pass = fewer;
            seen.push(per_pass);
        }
        assert_eq!(seen, [16, 4, 1]);
        assert_eq!(retry_with_fewer_samples("d", 3).unwrap(), 1);
    }

    #[test]
    fn the_smallest_build_with_enough_sites_is_chosen() {
        assert_eq!(TRACE_MODULES[trace_module(0, true)].0, 0);
        assert_eq!(TRACE_MODULES[trace_module(1, true)].0, 16);
        assert_eq!(TRACE_MODULES[trace_module(16, true)].0, 16);
        assert_eq!(TRACE_MODULES[trace_module(17, true)].0, 128);
        assert_eq!(trace_module(0, false), TRACE_MODULES.len() - 1);
    }

    #[test]
    fn linear_texels_widen_exactly() {
        let texels = [[0, 1, 128, 255]];
        let bytes = device_texels(false, &texels);
        assert_eq!(bytes.len(), texel_bytes(false));
        let wide: Vec<u16> = bytes
            .chunks(2)
            .map(|c| u16::from_ne_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(wide, [0, 257, 128 * 257, 65535]);
        assert_eq!(device_texels(true, &texels).as_ref(), [0, 1, 128, 255]);
        assert_eq!(texel_bytes(true), 4);
    }
}
