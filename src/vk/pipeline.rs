//! A compute pipeline whose descriptor sets are lists of bindings 0..N (buffers, or
//! arrays of sampled images or samplers) plus one push-constant block, with optional
//! `u32` specialization constants; and the descriptor sets that point its bindings at
//! concrete resources.
//!
//! The two are separate objects because their lifetimes differ: a pipeline is costly
//! (the driver compiles the shader) and is reused across frames, while a descriptor set
//! names one frame's buffers.
use std::sync::Arc;

use anyhow::{Context, Result};
use ash::vk;

use super::{Buffer, VulkanContext};

/// One binding of a set layout: its type and array size (1 for a single resource).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    pub ty: vk::DescriptorType,
    pub count: u32,
}

impl Binding {
    pub fn one(ty: vk::DescriptorType) -> Binding {
        Binding { ty, count: 1 }
    }
}

/// What one binding of a descriptor set points at.
pub enum Resource<'a> {
    Buffer(&'a Buffer),
    /// A texel-buffer view (`UNIFORM_TEXEL_BUFFER`), owned by a [`super::TexelView`].
    TexelView(vk::BufferView),
    /// Sampled images, in SHADER_READ_ONLY_OPTIMAL layout.
    Images(Vec<vk::ImageView>),
    Samplers(Vec<vk::Sampler>),
}

pub struct ComputePipeline {
    ctx: Arc<VulkanContext>,
    set_layouts: Vec<vk::DescriptorSetLayout>,
    pub layout: vk::PipelineLayout,
    pub pipeline: vk::Pipeline,
    /// The bindings 0..n of each set.
    sets: Vec<Vec<Binding>>,
}

/// One descriptor set (and the pool it came from) for a [`ComputePipeline`].
pub struct DescriptorSet {
    ctx: Arc<VulkanContext>,
    pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
}

impl ComputePipeline {
    /// `spirv`: the compiled kernel; `sets[k]`: the bindings of descriptor set k;
    /// `spec`: (`constant_id`, value) pairs, 32-bit each.
    pub fn new(
        ctx: &Arc<VulkanContext>,
        spirv: &[u8],
        sets: &[Vec<Binding>],
        push_constant_size: u32,
        spec: &[(u32, u32)],
        cache: vk::PipelineCache,
    ) -> Result<ComputePipeline> {
        let d = &ctx.device;
        let words =
            ash::util::read_spv(&mut std::io::Cursor::new(spirv)).context("reading SPIR-V")?;
        let mut p = ComputePipeline {
            ctx: ctx.clone(),
            set_layouts: Vec::new(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            sets: sets.to_vec(),
        };
        // SAFETY: each create info points at live locals; every handle is stored in `p`
        // as soon as it exists, so an early `?` return destroys what was made (Drop skips
        // null handles).
        unsafe {
            for set in sets {
                let binding_list: Vec<_> = set
                    .iter()
                    .enumerate()
                    .map(|(b, binding)| {
                        vk::DescriptorSetLayoutBinding::default()
                            .binding(b as u32)
                            .descriptor_type(binding.ty)
                            .descriptor_count(binding.count)
                            .stage_flags(vk::ShaderStageFlags::COMPUTE)
                    })
                    .collect();
                p.set_layouts.push(d.create_descriptor_set_layout(
                    &vk::DescriptorSetLayoutCreateInfo::default().bindings(&binding_list),
                    None,
                )?);
            }
            let ranges = [vk::PushConstantRange::default()
                .stage_flags(vk::ShaderStageFlags::COMPUTE)
                .offset(0)
                .size(push_constant_size)];
            p.layout = d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default()
                    .set_layouts(&p.set_layouts)
                    .push_constant_ranges(&ranges),
                None,
            )?;
            let module =
                d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)?;
            // Specialization constants are baked in when the driver compiles the
            // pipeline: arrays sized by them get exactly the size asked for, and
            // branches on them fold away.
            let entries: Vec<_> = (0u32..)
                .zip(spec)
                .map(|(i, &(id, _))| vk::SpecializationMapEntry {
                    constant_id: id,
                    offset: 4 * i,
                    size: 4,
                })
                .collect();
            let values: Vec<u32> = spec.iter().map(|&(_, v)| v).collect();
            let spec_data: &[u8] = bytemuck::cast_slice(&values);
            let spec_info = vk::SpecializationInfo::default()
                .map_entries(&entries)
                .data(spec_data);
            let stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(module)
                .name(c"main")
                .specialization_info(&spec_info);
            let info = [vk::ComputePipelineCreateInfo::default()
                .stage(stage)
                .layout(p.layout)];
            // The cache lets the driver skip compiling a shader it has compiled before.
            let created = d.create_compute_pipelines(cache, &info, None);
            // The module is only needed while the pipeline is created.
            d.destroy_shader_module(module, None);
            p.pipeline = created
                .map_err(|(_, e)| e)
                .context("vkCreateComputePipelines")?[0];
        }
        Ok(p)
    }
}

impl DescriptorSet {
    /// Allocates set 0 for `pipeline` with binding i pointing at `buffers[i]`.
    pub fn new(pipeline: &ComputePipeline, buffers: &[&Buffer]) -> Result<DescriptorSet> {
        let resources: Vec<Resource> = buffers.iter().map(|b| Resource::Buffer(b)).collect();
        Self::with_resources(pipeline, 0, &resources)
    }

    /// Allocates set `set` for `pipeline` with binding i pointing at `resources[i]`.
    pub fn with_resources(
        pipeline: &ComputePipeline,
        set: usize,
        resources: &[Resource],
    ) -> Result<DescriptorSet> {
        let bindings = &pipeline.sets[set];
        assert_eq!(resources.len(), bindings.len(), "one resource per binding");
        let ctx = &pipeline.ctx;
        let d = &ctx.device;
        let sizes: Vec<_> = [
            vk::DescriptorType::STORAGE_BUFFER,
            vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
            vk::DescriptorType::SAMPLED_IMAGE,
            vk::DescriptorType::SAMPLER,
        ]
        .into_iter()
        .map(|ty| vk::DescriptorPoolSize {
            ty,
            descriptor_count: bindings
                .iter()
                .filter(|b| b.ty == ty)
                .map(|b| b.count)
                .sum(),
        })
        .filter(|s| s.descriptor_count > 0)
        .collect();
        // The infos the writes point at, built before any Vulkan call.
        let mut buffer_infos = Vec::new();
        let mut texel_views = Vec::new();
        let mut image_infos = Vec::new();
        for (i, (r, b)) in resources.iter().zip(bindings).enumerate() {
            match r {
                Resource::Buffer(buf) => buffer_infos.push((
                    i,
                    [vk::DescriptorBufferInfo {
                        buffer: buf.raw,
                        offset: 0,
                        range: vk::WHOLE_SIZE,
                    }],
                )),
                Resource::TexelView(view) => texel_views.push((i, [*view])),
                Resource::Images(views) => {
                    assert_eq!(views.len() as u32, b.count, "one view per array element");
                    image_infos.push((
                        i,
                        views
                            .iter()
                            .map(|&v| vk::DescriptorImageInfo {
                                sampler: vk::Sampler::null(),
                                image_view: v,
                                // The layout the upload left the images in.
                                image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                            })
                            .collect::<Vec<_>>(),
                    ))
                }
                Resource::Samplers(samplers) => {
                    assert_eq!(
                        samplers.len() as u32,
                        b.count,
                        "one sampler per array element"
                    );
                    image_infos.push((
                        i,
                        samplers
                            .iter()
                            .map(|&s| vk::DescriptorImageInfo {
                                sampler: s,
                                image_view: vk::ImageView::null(),
                                image_layout: vk::ImageLayout::UNDEFINED,
                            })
                            .collect(),
                    ))
                }
            }
        }
        // SAFETY: valid create/allocate infos on a live device; the pool is destroyed in
        // Drop (also on the error path, through `s`).
        unsafe {
            let pool = d.create_descriptor_pool(
                &vk::DescriptorPoolCreateInfo::default()
                    .max_sets(1)
                    .pool_sizes(&sizes),
                None,
            )?;
            let mut s = DescriptorSet {
                ctx: ctx.clone(),
                pool,
                set: vk::DescriptorSet::null(),
            };
            let layouts = [pipeline.set_layouts[set]];
            s.set = d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(pool)
                    .set_layouts(&layouts),
            )?[0];
            // One write per binding, of the binding's type; each kind adds its infos.
            let write = |i: usize| {
                vk::WriteDescriptorSet::default()
                    .dst_set(s.set)
                    .dst_binding(i as u32)
                    .descriptor_type(bindings[i].ty)
            };
            let mut writes: Vec<_> = buffer_infos
                .iter()
                .map(|(i, info)| write(*i).buffer_info(info))
                .collect();
            writes.extend(
                texel_views
                    .iter()
                    .map(|(i, view)| write(*i).texel_buffer_view(view)),
            );
            writes.extend(
                image_infos
                    .iter()
                    .map(|(i, info)| write(*i).image_info(info)),
            );
            d.update_descriptor_sets(&writes, &[]);
            Ok(s)
        }
    }
}

impl Drop for DescriptorSet {
    fn drop(&mut self) {
        // SAFETY: no pending submission uses the set (callers wait on their fence);
        // destroying the pool frees the set.
        unsafe { self.ctx.device.destroy_descriptor_pool(self.pool, None) };
    }
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        let d = &self.ctx.device;
        // SAFETY: no submission using these objects is pending (callers wait on their
        // fence); null handles (from a failed `new`) are ignored by Vulkan.
        unsafe {
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_pipeline_layout(self.layout, None);
            for &l in &self.set_layouts {
                d.destroy_descriptor_set_layout(l, None);
            }
        }
    }
}
