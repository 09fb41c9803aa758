//! A `VkPipelineCache`, optionally persisted on disk so that the second run of a scene
//! does not make the driver compile the shader again.
//!
//! The file lives in the user's cache folder (`~/.cache/ashray/` on Linux) and its name
//! holds the vendor, device, driver version and the device's pipelineCacheUUID: a
//! driver update or another GPU gets a fresh file rather than an incompatible blob
//! (drivers also check the blob's header themselves and ignore a mismatched one).
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Result;
use ash::vk;

use super::VulkanContext;

pub struct PipelineCache {
    ctx: Arc<VulkanContext>,
    pub raw: vk::PipelineCache,
    /// Where the cache is saved on drop; `None` = in memory only.
    pub path: Option<PathBuf>,
    /// Bytes of cache data loaded at creation (0 = cold).
    pub loaded_bytes: usize,
}

/// The cache file for this device and driver, in the user's cache folder.
pub fn cache_path(ctx: &VulkanContext) -> Option<PathBuf> {
    let i = &ctx.info;
    dirs::cache_dir().map(|d| {
        d.join("ashray").join(format!(
            "pipelines-{:04x}-{:04x}-{:08x}-{}.bin",
            i.vendor_id, i.device_id, i.driver_version, i.pipeline_cache_uuid
        ))
    })
}

impl PipelineCache {
    /// An empty in-memory cache.
    pub fn in_memory(ctx: &Arc<VulkanContext>) -> Result<PipelineCache> {
        Self::with_data(ctx, &[], None)
    }

    /// A cache loaded from (and saved back to) this device's cache file.
    pub fn persistent(ctx: &Arc<VulkanContext>) -> Result<PipelineCache> {
        let path = cache_path(ctx);
        let data = path
            .as_ref()
            .and_then(|p| std::fs::read(p).ok())
            .unwrap_or_default();
        Self::with_data(ctx, &data, path)
    }

    /// A cache seeded with `data` (as returned by [`PipelineCache::data`]).
    pub fn with_data(
        ctx: &Arc<VulkanContext>,
        data: &[u8],
        path: Option<PathBuf>,
    ) -> Result<PipelineCache> {
        let info = vk::PipelineCacheCreateInfo::default().initial_data(data);
        // SAFETY: valid create info; the driver validates the blob's header and starts
        // empty if it does not match. Destroyed in Drop.
        let raw = match unsafe { ctx.device.create_pipeline_cache(&info, None) } {
            Ok(c) => c,
            // A corrupt file must not stop rendering: start empty instead.
            Err(_) if !data.is_empty() => {
                // SAFETY: as above, with no initial data.
                unsafe {
                    ctx.device
                        .create_pipeline_cache(&vk::PipelineCacheCreateInfo::default(), None)
                }?
            }
            Err(e) => return Err(e.into()),
        };
        Ok(PipelineCache {
            ctx: ctx.clone(),
            raw,
            path,
            loaded_bytes: data.len(),
        })
    }

    /// The cache's current contents.
    pub fn data(&self) -> Result<Vec<u8>> {
        // SAFETY: the cache is alive; no pipeline creation runs concurrently (the
        // renderer creates pipelines under a lock).
        Ok(unsafe { self.ctx.device.get_pipeline_cache_data(self.raw) }?)
    }

    /// Writes the cache file (atomically: a temporary file, then a rename).
    pub fn save(&self) -> Result<()> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        let data = self.data()?;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        crate::output::write_file(path, &data)
    }
}

impl Drop for PipelineCache {
    fn drop(&mut self) {
        if let Err(e) = self.save() {
            eprintln!(
                "warning: could not save the pipeline cache to {}: {e}",
                self.path
                    .as_deref()
                    .unwrap_or(std::path::Path::new("?"))
                    .display()
            );
        }
        // SAFETY: no pipeline creation using the cache is in flight.
        unsafe { self.ctx.device.destroy_pipeline_cache(self.raw, None) };
    }
}
