//! Buffers: a `vk::Buffer` plus its gpu-allocator memory, freed together on drop; and
//! texel-buffer views of them.
use std::sync::Arc;

use anyhow::{anyhow, Context, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::VulkanContext;

pub struct Buffer {
    ctx: Arc<VulkanContext>,
    pub raw: vk::Buffer,
    pub size: u64,
    allocation: Option<Allocation>,
}

impl Buffer {
    /// Creates a buffer in `location`:
    /// - `GpuOnly`: device-local, fastest for the shader, not mappable (filled by copies);
    /// - `CpuToGpu`: host-visible staging for uploads (written by the CPU);
    /// - `GpuToCpu`: host-visible and cached, for readback.
    ///
    /// gpu-allocator only hands out host-coherent memory for the host-visible kinds, so
    /// no vkFlush/vkInvalidateMappedMemoryRanges is needed around host access.
    pub fn new(
        ctx: &Arc<VulkanContext>,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<Buffer> {
        // Zero-sized buffers are invalid in Vulkan: a scene without (say) planes still
        // binds a small placeholder the shader never reads.
        let size = size.max(16);
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        let device = &ctx.device;
        // SAFETY: valid create info on a live device.
        let raw = unsafe { device.create_buffer(&info, None) }?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { device.get_buffer_memory_requirements(raw) };
        let allocation = ctx.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the buffer has no memory bound and is unused.
                unsafe { device.destroy_buffer(raw, None) };
                return Err(anyhow!("allocating {size} bytes for '{name}': {e}"));
            }
        };
        // SAFETY: the allocation satisfies `requirements` (size, alignment, type bits).
        unsafe { device.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) }?;
        Ok(Buffer {
            ctx: ctx.clone(),
            raw,
            size,
            allocation: Some(allocation),
        })
    }

    /// Host-visible buffers only: copies `data` to the start of the mapping.
    pub fn write(&mut self, data: &[u8]) {
        self.write_at(0, data);
    }

    /// Host-visible buffers only: copies `data` to byte `offset` of the mapping.
    pub fn write_at(&mut self, offset: usize, data: &[u8]) {
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .expect("write() needs a host-visible buffer");
        slice[offset..offset + data.len()].copy_from_slice(data);
    }

    /// Host-visible buffers only: the mapped bytes.
    pub fn read(&self) -> &[u8] {
        let slice = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .expect("read() needs a host-visible buffer");
        &slice[..self.size as usize]
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: the renderer waits for its fence before dropping buffers, so the GPU no
        // longer uses this one; the allocation came from this context's allocator.
        unsafe { self.ctx.device.destroy_buffer(self.raw, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.ctx.allocator().free(a);
        }
    }
}

/// A texel-buffer view of a [`Buffer`]: the shader reads the buffer's bytes as
/// `R32G32B32A32_UINT` texels (one per 16 bytes) through `texelFetch` on a
/// `utextureBuffer` (descriptor type `UNIFORM_TEXEL_BUFFER`; the buffer needs the usage
/// `UNIFORM_TEXEL_BUFFER`). An integer format, so that every bit pattern comes back as
/// it was written: the shader turns the words it needs into floats with
/// `uintBitsToFloat`, where a float format might flush the small integers stored in
/// float lanes (which are denormal floats) to zero.
pub struct TexelView {
    ctx: Arc<VulkanContext>,
    pub raw: vk::BufferView,
}

impl TexelView {
    /// The texel format of every view.
    pub const FORMAT: vk::Format = vk::Format::R32G32B32A32_UINT;

    /// A view of the first `texels` texels of `buffer` (at most its size, and at most
    /// the device's `maxTexelBufferElements`: the caller checks).
    pub fn new(ctx: &Arc<VulkanContext>, buffer: &Buffer, texels: u64) -> Result<TexelView> {
        let range = texels.max(1) * 16;
        assert!(range <= buffer.size, "a texel view within its buffer");
        let info = vk::BufferViewCreateInfo::default()
            .buffer(buffer.raw)
            .format(Self::FORMAT)
            .offset(0)
            .range(range);
        // SAFETY: valid create info on a live device; `buffer` was created with
        // UNIFORM_TEXEL_BUFFER usage (the caller's) and outlives the view, whose owner
        // drops it first.
        let raw =
            unsafe { ctx.device.create_buffer_view(&info, None) }.context("vkCreateBufferView")?;
        Ok(TexelView {
            ctx: ctx.clone(),
            raw,
        })
    }
}

impl Drop for TexelView {
    fn drop(&mut self) {
        // SAFETY: as for `Buffer`: no pending submission reads the view.
        unsafe { self.ctx.device.destroy_buffer_view(self.raw, None) };
    }
}
