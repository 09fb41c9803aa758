//! Command recording and submission: one command pool, one primary command buffer and
//! one fence, reused for every submission (the renderer waits for each before the next).
use std::sync::Arc;

use anyhow::Result;
use ash::vk;

use super::VulkanContext;

pub struct Commands {
    ctx: Arc<VulkanContext>,
    pool: vk::CommandPool,
    pub cmd: vk::CommandBuffer,
    fence: vk::Fence,
}

impl Commands {
    pub fn new(ctx: &Arc<VulkanContext>) -> Result<Commands> {
        let d = &ctx.device;
        // RESET_COMMAND_BUFFER: the one buffer is re-recorded per tile.
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(ctx.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid create infos on a live device; each object is destroyed in Drop.
        unsafe {
            let pool = d.create_command_pool(&pool_info, None)?;
            let alloc = vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            let cmd = match d.allocate_command_buffers(&alloc) {
                Ok(c) => c[0],
                Err(e) => {
                    d.destroy_command_pool(pool, None);
                    return Err(e.into());
                }
            };
            let fence = match d.create_fence(&vk::FenceCreateInfo::default(), None) {
                Ok(f) => f,
                Err(e) => {
                    d.destroy_command_pool(pool, None);
                    return Err(e.into());
                }
            };
            Ok(Commands {
                ctx: ctx.clone(),
                pool,
                cmd,
                fence,
            })
        }
    }

    /// Records with `record`, submits to the compute queue and blocks until the GPU is
    /// done (the fence), so the caller may read results and reuse the buffer.
    pub fn run(&self, record: impl FnOnce(&ash::Device, vk::CommandBuffer)) -> Result<()> {
        let d = &self.ctx.device;
        // SAFETY: the command buffer is not in use (the previous run waited for the
        // fence); the fence is unsignalled (reset after each wait).
        unsafe {
            d.reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())?;
            let begin = vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
            d.begin_command_buffer(self.cmd, &begin)?;
            record(d, self.cmd);
            d.end_command_buffer(self.cmd)?;
            let cmds = [self.cmd];
            let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
            {
                let _queue = self.ctx.queue_lock.lock().expect("queue lock poisoned");
                d.queue_submit(self.ctx.queue, &submit, self.fence)?;
            }
            let waited = d.wait_for_fences(&[self.fence], true, u64::MAX);
            d.reset_fences(&[self.fence])?;
            waited?;
        }
        Ok(())
    }
}

impl Drop for Commands {
    fn drop(&mut self) {
        // SAFETY: `run` always waits for completion, so nothing is pending; freeing the
        // pool frees its command buffer.
        unsafe {
            self.ctx.device.destroy_fence(self.fence, None);
            self.ctx.device.destroy_command_pool(self.pool, None);
        }
    }
}

/// A pool of two timestamp queries (before and after a dispatch).
pub struct Timestamps {
    ctx: Arc<VulkanContext>,
    pub pool: vk::QueryPool,
}

impl Timestamps {
    pub fn new(ctx: &Arc<VulkanContext>) -> Result<Timestamps> {
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(2);
        // SAFETY: valid create info; destroyed in Drop.
        let pool = unsafe { ctx.device.create_query_pool(&info, None) }?;
        Ok(Timestamps {
            ctx: ctx.clone(),
            pool,
        })
    }

    /// Nanoseconds between the two timestamps of the last completed submission.
    pub fn elapsed_ns(&self) -> Result<f64> {
        let mut ticks = [0u64; 2];
        // SAFETY: both queries were written by a submission the caller waited for.
        unsafe {
            self.ctx.device.get_query_pool_results(
                self.pool,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )?;
        }
        // Only the low `timestamp_valid_bits` bits are meaningful.
        let bits = self.ctx.info.timestamp_valid_bits;
        let mask = if bits >= 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        let delta = (ticks[1] & mask).wrapping_sub(ticks[0] & mask) & mask;
        Ok(delta as f64 * self.ctx.info.timestamp_period_ns as f64)
    }
}

impl Drop for Timestamps {
    fn drop(&mut self) {
        // SAFETY: no submission using the pool is pending (callers wait on the fence).
        unsafe { self.ctx.device.destroy_query_pool(self.pool, None) };
    }
}

/// Records copies of whole ranges (`(src, dst, bytes)`, empty ones skipped), then the
/// barrier that makes them visible to the compute shaders of any later submission: queue
/// order alone does not make transfer writes visible to the compute stage, a memory
/// barrier does (transfer write → shader and uniform read).
///
/// # Safety
/// `cmd` is in the recording state on `d`, and every buffer is live and at least
/// `bytes` long until the submission completes.
pub unsafe fn record_copies_for_shaders(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    copies: &[(vk::Buffer, vk::Buffer, u64)],
) {
    for &(src, dst, size) in copies.iter().filter(|c| c.2 > 0) {
        let region = [vk::BufferCopy {
            src_offset: 0,
            dst_offset: 0,
            size,
        }];
        // SAFETY: the caller's contract.
        unsafe { d.cmd_copy_buffer(cmd, src, dst, &region) };
    }
    let barrier = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
        .dst_access_mask(vk::AccessFlags::SHADER_READ | vk::AccessFlags::UNIFORM_READ)];
    // SAFETY: the caller's contract.
    unsafe {
        d.cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::TRANSFER,
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::DependencyFlags::empty(),
            &barrier,
            &[],
            &[],
        )
    };
}

/// Records one compute dispatch of `pipeline` with descriptor sets `sets` (from set 0)
/// and push constants `push`, then the barrier that makes its shader writes visible to
/// the host once the fence is waited for (shader write → host read).
///
/// # Safety
/// `cmd` is in the recording state on `d`; the pipeline, sets and the buffers they
/// name live until the submission completes.
pub unsafe fn record_dispatch_for_host(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    pipeline: &super::ComputePipeline,
    sets: &[vk::DescriptorSet],
    push: &[u8],
    groups: [u32; 3],
) {
    let to_host = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::SHADER_WRITE)
        .dst_access_mask(vk::AccessFlags::HOST_READ)];
    // SAFETY: the caller's contract.
    unsafe {
        d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline.pipeline);
        d.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            pipeline.layout,
            0,
            sets,
            &[],
        );
        if !push.is_empty() {
            d.cmd_push_constants(cmd, pipeline.layout, vk::ShaderStageFlags::COMPUTE, 0, push);
        }
        d.cmd_dispatch(cmd, groups[0], groups[1], groups[2]);
        d.cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::PipelineStageFlags::HOST,
            vk::DependencyFlags::empty(),
            &to_host,
            &[],
            &[],
        );
    }
}
