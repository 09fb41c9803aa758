//! Sampled images and samplers: the GPU side of [`crate::scene::texture`].
//!
//! A [`GpuTexture`] owns a 2D `vk::Image` (`R8G8B8A8_SRGB` for colour, 16-bit UNORM for
//! linear data: a driver workaround, see `render::workarounds::texture_format`), its
//! memory and its view; a [`GpuSampler`] owns a `vk::Sampler`. [`upload_textures`]
//! copies every level of every texture through one staging buffer in one submission.
use std::sync::Arc;

use anyhow::{anyhow, bail, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::{Buffer, Commands, VulkanContext};
use crate::render::workarounds;
use crate::scene::texture::{Filter, SamplerDesc, Texture, Wrap};

pub struct GpuTexture {
    ctx: Arc<VulkanContext>,
    pub image: vk::Image,
    pub view: vk::ImageView,
    allocation: Option<Allocation>,
}

pub struct GpuSampler {
    ctx: Arc<VulkanContext>,
    pub raw: vk::Sampler,
}

fn address_mode(w: Wrap) -> vk::SamplerAddressMode {
    match w {
        Wrap::Repeat => vk::SamplerAddressMode::REPEAT,
        Wrap::ClampToEdge => vk::SamplerAddressMode::CLAMP_TO_EDGE,
        Wrap::MirroredRepeat => vk::SamplerAddressMode::MIRRORED_REPEAT,
    }
}

fn filter(f: Filter) -> vk::Filter {
    match f {
        Filter::Nearest => vk::Filter::NEAREST,
        Filter::Linear => vk::Filter::LINEAR,
    }
}

impl GpuSampler {
    /// The Vulkan sampler for `desc`; `levels` is the most levels any texture using it
    /// has (maxLod: see [`SamplerDesc::max_lod`]).
    pub fn new(ctx: &Arc<VulkanContext>, desc: &SamplerDesc, levels: usize) -> Result<GpuSampler> {
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter(desc.mag))
            .min_filter(filter(desc.min))
            .mipmap_mode(match desc.mipmap {
                Some(Filter::Linear) => vk::SamplerMipmapMode::LINEAR,
                _ => vk::SamplerMipmapMode::NEAREST,
            })
            .address_mode_u(address_mode(desc.wrap_s))
            .address_mode_v(address_mode(desc.wrap_t))
            .address_mode_w(vk::SamplerAddressMode::REPEAT)
            .min_lod(0.0)
            .max_lod(desc.max_lod(levels.max(1)))
            // No anisotropy: the CPU reference implements the isotropic filter only,
            // and the ray cone gives one level of detail per lookup anyway.
            .anisotropy_enable(false)
            .unnormalized_coordinates(false);
        // SAFETY: valid create info on a live device; destroyed in Drop.
        let raw = unsafe { ctx.device.create_sampler(&info, None) }?;
        Ok(GpuSampler {
            ctx: ctx.clone(),
            raw,
        })
    }
}

impl Drop for GpuSampler {
    fn drop(&mut self) {
        // SAFETY: no pending submission uses the sampler (the renderer waits on its fence).
        unsafe { self.ctx.device.destroy_sampler(self.raw, None) };
    }
}

impl GpuTexture {
    /// An uninitialised image of `width`×`height` with `levels` mip levels, in
    /// device-local memory, usable as a copy destination and a sampled image.
    fn new(
        ctx: &Arc<VulkanContext>,
        name: &str,
        width: u32,
        height: u32,
        levels: u32,
        srgb: bool,
    ) -> Result<GpuTexture> {
        // sRGB colour gets an _SRGB format: the sampler decodes to linear before it
        // filters, as the CPU reference does (filtering encoded values would darken).
        // Linear data is widened to 16 bits per channel, for lavapipe's filtering.
        let format = workarounds::texture_format(srgb);
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width,
                height,
                depth: 1,
            })
            .mip_levels(levels)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            // OPTIMAL tiling: the driver's own texel order, fastest to sample; only
            // copies from a buffer can fill it, hence the staging upload.
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let d = &ctx.device;
        // SAFETY: valid create info on a live device.
        let image = unsafe { d.create_image(&info, None) }?;
        let mut t = GpuTexture {
            ctx: ctx.clone(),
            image,
            view: vk::ImageView::null(),
            allocation: None,
        };
        // SAFETY: `image` was just created on this device.
        let requirements = unsafe { d.get_image_memory_requirements(image) };
        let allocation = ctx
            .allocator()
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location: MemoryLocation::GpuOnly,
                // Optimal tiling is "non-linear" for gpu-allocator's granularity rules.
                linear: false,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|e| anyhow!("allocating texture '{name}' ({width}×{height}): {e}"))?;
        // SAFETY: the allocation satisfies the image's requirements; `t` owns both from
        // here and frees them in Drop (also on the error paths below).
        unsafe { d.bind_image_memory(image, allocation.memory(), allocation.offset()) }?;
        t.allocation = Some(allocation);
        let view_info = vk::ImageViewCreateInfo::default()
            .image(image)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(format)
            .subresource_range(vk::ImageSubresourceRange {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                base_mip_level: 0,
                level_count: levels,
                base_array_layer: 0,
                layer_count: 1,
            });
        // SAFETY: the image is live with memory bound; the view is destroyed in Drop.
        t.view = unsafe { d.create_image_view(&view_info, None) }?;
        Ok(t)
    }
}

impl Drop for GpuTexture {
    fn drop(&mut self) {
        let d = &self.ctx.device;
        // SAFETY: no pending submission uses the image (the renderer waits on its fence);
        // null handles from a failed `new` are ignored by Vulkan.
        unsafe {
            d.destroy_image_view(self.view, None);
            d.destroy_image(self.image, None);
        }
        if let Some(a) = self.allocation.take() {
            let _ = self.ctx.allocator().free(a);
        }
    }
}

/// Creates and fills one image per texture (every level), in one submission that ends
/// with each image in SHADER_READ_ONLY_OPTIMAL, visible to compute shaders.
pub fn upload_textures(
    ctx: &Arc<VulkanContext>,
    cmds: &Commands,
    textures: &[Texture],
) -> Result<Vec<GpuTexture>> {
    let max_side = ctx.info.max_image_dimension_2d;
    let mut images = Vec::with_capacity(textures.len());
    let mut offsets = Vec::new();
    let mut total = 0usize;
    for t in textures {
        let l0 = &t.levels[0];
        if l0.width > max_side || l0.height > max_side {
            bail!(
                "texture {} is {}×{}, larger than {} allows ({max_side} per side)",
                t.name,
                l0.width,
                l0.height,
                ctx.info.name
            );
        }
        images.push(GpuTexture::new(
            ctx,
            &t.name,
            l0.width,
            l0.height,
            t.levels.len() as u32,
            t.srgb,
        )?);
        let mut level_offsets = Vec::new();
        for l in &t.levels {
            // Buffer offsets of a copy to a colour image must be multiples of the texel
            // size (VUID-vkCmdCopyBufferToImage-bufferOffset-01558): 8 covers both formats.
            total = total.next_multiple_of(8);
            level_offsets.push(total as u64);
            total += l.texels.len() * workarounds::texel_bytes(t.srgb);
        }
        offsets.push(level_offsets);
    }
    if textures.is_empty() {
        return Ok(images);
    }
    let mut staging = Buffer::new(
        ctx,
        "texture staging",
        total as u64,
        vk::BufferUsageFlags::TRANSFER_SRC,
        MemoryLocation::CpuToGpu,
    )?;
    for (t, offs) in textures.iter().zip(&offsets) {
        for (l, &o) in t.levels.iter().zip(offs) {
            staging.write_at(o as usize, &workarounds::device_texels(t.srgb, &l.texels));
        }
    }
    cmds.run(|d, cmd| {
        for ((t, img), offs) in textures.iter().zip(&images).zip(&offsets) {
            let range = vk::ImageSubresourceRange {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                base_mip_level: 0,
                level_count: t.levels.len() as u32,
                base_array_layer: 0,
                layer_count: 1,
            };
            // UNDEFINED → TRANSFER_DST_OPTIMAL: the old contents may be discarded; the
            // copies must wait for the transition (dst: transfer writes).
            let to_dst = [vk::ImageMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::empty())
                .dst_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(img.image)
                .subresource_range(range)];
            let regions: Vec<vk::BufferImageCopy> = t
                .levels
                .iter()
                .zip(offs)
                .enumerate()
                .map(|(k, (l, &o))| vk::BufferImageCopy {
                    buffer_offset: o,
                    // 0, 0: the levels are tightly packed rows.
                    buffer_row_length: 0,
                    buffer_image_height: 0,
                    image_subresource: vk::ImageSubresourceLayers {
                        aspect_mask: vk::ImageAspectFlags::COLOR,
                        mip_level: k as u32,
                        base_array_layer: 0,
                        layer_count: 1,
                    },
                    image_offset: vk::Offset3D::default(),
                    image_extent: vk::Extent3D {
                        width: l.width,
                        height: l.height,
                        depth: 1,
                    },
                })
                .collect();
            // TRANSFER_DST → SHADER_READ_ONLY_OPTIMAL: the layout samplers read, and a
            // transfer-write → shader-read dependency so the compute stage sees the texels.
            let to_read = [vk::ImageMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::SHADER_READ)
                .old_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .new_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(img.image)
                .subresource_range(range)];
            // SAFETY: recording into a command buffer in the recording state; the image
            // and the staging buffer are live until run() has waited for the fence.
            unsafe {
                d.cmd_pipeline_barrier(
                    cmd,
                    vk::PipelineStageFlags::TOP_OF_PIPE,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &to_dst,
                );
                d.cmd_copy_buffer_to_image(
                    cmd,
                    staging.raw,
                    img.image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &regions,
                );
                d.cmd_pipeline_barrier(
                    cmd,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &to_read,
                );
            }
        }
    })?;
    Ok(images)
}

/// A 1×1 image for scenes without textures: set 1 declares an image array, and Vulkan
/// needs every declared descriptor bound, read or not.
pub fn placeholder(ctx: &Arc<VulkanContext>, cmds: &Commands) -> Result<GpuTexture> {
    let t = Texture::new("placeholder".into(), 1, 1, vec![[0; 4]], false, 0, false);
    Ok(upload_textures(ctx, cmds, std::slice::from_ref(&t))?
        .pop()
        .expect("one image"))
}
