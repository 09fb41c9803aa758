//! A compute pipeline whose descriptor set layout is N buffers (bindings 0..N, storage or uniform)
//! plus one push-constant block, with optional `u32` specialization constants; and the
//! descriptor sets that point its bindings at concrete buffers.
//!
//! The two are separate objects because their lifetimes differ: a pipeline is costly
//! (the driver compiles the shader) and is reused across frames, while a descriptor set
//! names one frame's buffers.
use std::sync::Arc;

use anyhow::{Context, Result};
use ash::vk;

use super::{Buffer, VulkanContext};

pub struct ComputePipeline {
    ctx: Arc<VulkanContext>,
    set_layout: vk::DescriptorSetLayout,
    pub layout: vk::PipelineLayout,
    pub pipeline: vk::Pipeline,
    /// Descriptor type of each binding 0..n.
    bindings: Vec<vk::DescriptorType>,
}

/// One descriptor set (and the pool it came from) for a [`ComputePipeline`].
pub struct DescriptorSet {
    ctx: Arc<VulkanContext>,
    pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
}

impl ComputePipeline {
    /// `spirv`: the compiled kernel; `spec`: values for `constant_id = 0, 1, …`.
    pub fn new(
        ctx: &Arc<VulkanContext>,
        spirv: &[u8],
        bindings: &[vk::DescriptorType],
        push_constant_size: u32,
        spec: &[u32],
        cache: vk::PipelineCache,
    ) -> Result<ComputePipeline> {
        let d = &ctx.device;
        let words =
            ash::util::read_spv(&mut std::io::Cursor::new(spirv)).context("reading SPIR-V")?;
        let binding_list: Vec<_> = bindings
            .iter()
            .enumerate()
            .map(|(b, &ty)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b as u32)
                    .descriptor_type(ty)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let mut p = ComputePipeline {
            ctx: ctx.clone(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            bindings: bindings.to_vec(),
        };
        // SAFETY: each create info points at live locals; every handle is stored in `p`
        // as soon as it exists, so an early `?` return destroys what was made (Drop skips
        // null handles).
        unsafe {
            p.set_layout = d.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&binding_list),
                None,
            )?;
            let ranges = [vk::PushConstantRange::default()
                .stage_flags(vk::ShaderStageFlags::COMPUTE)
                .offset(0)
                .size(push_constant_size)];
            let set_layouts = [p.set_layout];
            p.layout = d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default()
                    .set_layouts(&set_layouts)
                    .push_constant_ranges(&ranges),
                None,
            )?;
            let module =
                d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)?;
            // Specialization constants are baked in when the driver compiles the
            // pipeline: arrays sized by them get exactly the size asked for, and
            // branches on them fold away.
            let entries: Vec<_> = (0..spec.len() as u32)
                .map(|i| vk::SpecializationMapEntry {
                    constant_id: i,
                    offset: 4 * i,
                    size: 4,
                })
                .collect();
            let spec_data: &[u8] = bytemuck::cast_slice(spec);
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
    /// Allocates a set for `pipeline` with binding i pointing at `buffers[i]`.
    pub fn new(pipeline: &ComputePipeline, buffers: &[&Buffer]) -> Result<DescriptorSet> {
        assert_eq!(
            buffers.len(),
            pipeline.bindings.len(),
            "one buffer per binding"
        );
        let ctx = &pipeline.ctx;
        let d = &ctx.device;
        let sizes: Vec<_> = [
            vk::DescriptorType::STORAGE_BUFFER,
            vk::DescriptorType::UNIFORM_BUFFER,
        ]
        .into_iter()
        .map(|ty| vk::DescriptorPoolSize {
            ty,
            descriptor_count: pipeline.bindings.iter().filter(|&&t| t == ty).count() as u32,
        })
        .filter(|s| s.descriptor_count > 0)
        .collect();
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
            let layouts = [pipeline.set_layout];
            s.set = d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(pool)
                    .set_layouts(&layouts),
            )?[0];
            // Point binding i at buffer i, whole range.
            let infos: Vec<[vk::DescriptorBufferInfo; 1]> = buffers
                .iter()
                .map(|b| {
                    [vk::DescriptorBufferInfo {
                        buffer: b.raw,
                        offset: 0,
                        range: vk::WHOLE_SIZE,
                    }]
                })
                .collect();
            let writes: Vec<_> = infos
                .iter()
                .enumerate()
                .map(|(i, info)| {
                    vk::WriteDescriptorSet::default()
                        .dst_set(s.set)
                        .dst_binding(i as u32)
                        .descriptor_type(pipeline.bindings[i])
                        .buffer_info(info)
                })
                .collect();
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
            d.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}
