//! Vulkan plumbing over `ash`: context (instance, device, queue, allocator), buffers,
//! command submission and timestamp queries, compute pipelines. Nothing here knows
//! about ray tracing; `render::gpu` drives it.
mod buffer;
mod commands;
mod context;
pub mod devices;
mod pipeline;
mod pipeline_cache;
pub mod texture;

pub use buffer::{Buffer, TexelView};
pub use commands::{record_copies_for_shaders, record_dispatch_for_host, Commands, Timestamps};
pub use context::{
    missing_features, required_features, ContextOptions, Messages, RequiredFeature, VulkanContext,
    REQUIRED_FEATURES,
};
pub use pipeline::{Binding, ComputePipeline, DescriptorSet, Resource};
pub use pipeline_cache::{cache_path, PipelineCache};
