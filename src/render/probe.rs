//! Per-function probes of the shader library (`shaders/probe.comp`): the host runs a
//! buffer of cases, each naming one GLSL function (a BRDF, a Fresnel term, a light
//! sample, the camera ray, the RNG…) and its arguments, and gets back what the
//! renderer's own GLSL code returned. `tests/parity.rs` calls the CPU twins in
//! [`crate::render::cpu`] on the same inputs and compares, function by function; see
//! `docs/parity.md`.
//!
//! The kernel needs no scene, so this module owns a small pipeline of its own (three
//! storage buffers and the renderer's push constants) instead of going through
//! [`GpuRenderer`](super::gpu::GpuRenderer)'s scene bindings.
use std::sync::Arc;

use anyhow::{ensure, Result};
use ash::vk;
use bytemuck::{Pod, Zeroable};
use gpu_allocator::MemoryLocation;

use super::gpu::GROUP;
use super::specialize::Specialization;
use super::RenderSettings;
use crate::gpu_types::{AreaLight, Light, Material, PushConstants};
use crate::vk::{
    record_dispatch_for_host, Binding, Buffer, Commands, ComputePipeline, DescriptorSet,
    VulkanContext,
};

/// SPIR-V of the probe kernel.
pub const PROBE_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/probe.spv"));

/// Defines [`Func`] and [`PROBE_FUNCTIONS`] from the rows of `probe_functions!`
/// (src/interface_table.rs).
macro_rules! define_func {
    ($($variant:ident = $n:literal, $glsl:ident;)*) => {
        /// The functions a case can call; the numbers are `P_*` in `shaders/probe.comp`
        /// (both from the table in src/interface_table.rs).
        #[repr(u32)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Func {
            $($variant = $n,)*
        }

        /// Every probe function: (its `P_*` name in GLSL, its number).
        pub const PROBE_FUNCTIONS: &[(&str, u32)] = &[$((stringify!($glsl), $n)),*];
    };
}
crate::interface::probe_functions!(define_func);

/// One case, 256 bytes: `ProbeCase` of probe.comp (std430: a `uvec4`, seven `vec4`
/// and a [`Material`], whose layout `tests/layout.rs` checks).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ProbeCase {
    /// The [`Func`], then up to three integer arguments.
    pub head: [u32; 4],
    /// Float arguments; each function's comment in probe.comp says which row is what.
    pub a: [[f32; 4]; 7],
    pub material: Material,
}

/// What a case returned: four rows, integers and flags by their bits.
pub type ProbeResult = [[f32; 4]; 4];

impl ProbeCase {
    pub fn new(func: Func) -> ProbeCase {
        ProbeCase {
            head: [func as u32, 0, 0, 0],
            ..Default::default()
        }
    }

    /// The integer arguments, `head[1..4]`.
    pub fn with_head(mut self, args: [u32; 3]) -> ProbeCase {
        self.head[1..].copy_from_slice(&args);
        self
    }

    pub fn with_material(mut self, m: Material) -> ProbeCase {
        self.material = m;
        self
    }

    /// Sets row `row` of the float arguments to `v` (the rest of the row stays 0).
    pub fn row(mut self, row: usize, v: &[f32]) -> ProbeCase {
        self.a[row][..v.len()].copy_from_slice(v);
        self
    }

    /// An [`AreaLight`] or a [`Light`] in rows 0-3: the same 64 bytes the scene holds.
    pub fn record<T: Pod>(mut self, record: &T) -> ProbeCase {
        let words: &[[f32; 4]] = bytemuck::cast_slice(bytemuck::bytes_of(record));
        self.a[..words.len()].copy_from_slice(words);
        self
    }

    pub fn area_light(self, a: &AreaLight) -> ProbeCase {
        self.record(a)
    }

    pub fn light(self, l: &Light) -> ProbeCase {
        self.record(l)
    }
}

/// The probe pipelines (one per camera model, ORTHOGRAPHIC being a specialization
/// constant) and the command buffer that runs them.
pub struct Probe {
    // Field order is drop order: the pipelines and commands go before the context,
    // which each of them also keeps alive through its own Arc.
    pinhole: ComputePipeline,
    orthographic: ComputePipeline,
    cmds: Commands,
    ctx: Arc<VulkanContext>,
}

impl Probe {
    pub fn new(ctx: Arc<VulkanContext>) -> Result<Probe> {
        let sets = vec![vec![Binding::one(vk::DescriptorType::STORAGE_BUFFER); 3]];
        let push = std::mem::size_of::<PushConstants>() as u32;
        // The full pipeline's constants: every model, Fresnel mode and light kind
        // compiled in, as for any scene (the probed functions branch on them).
        let pipeline = |ortho: bool| {
            let mut spec = Specialization::full(&RenderSettings::default());
            spec.orthographic = ortho;
            let constants = spec.constants(GROUP);
            ComputePipeline::new(
                &ctx,
                PROBE_SPV,
                &sets,
                push,
                &constants,
                vk::PipelineCache::null(),
            )
        };
        Ok(Probe {
            pinhole: pipeline(false)?,
            orthographic: pipeline(true)?,
            cmds: Commands::new(&ctx)?,
            ctx,
        })
    }

    /// Runs `cases` in one dispatch. `cdf` is the array `ChooseAreaLight` searches;
    /// `pc` and `orthographic` are the camera of `CameraRay` (other functions ignore
    /// them).
    pub fn run(
        &self,
        cases: &[ProbeCase],
        cdf: &[f32],
        pc: &PushConstants,
        orthographic: bool,
    ) -> Result<Vec<ProbeResult>> {
        if cases.is_empty() {
            return Ok(Vec::new());
        }
        let ctx = &self.ctx;
        let group = GROUP[0] * GROUP[1];
        let groups = (cases.len() as u32).div_ceil(group);
        let in_bytes = std::mem::size_of_val(cases) as u64;
        let out_bytes = (cases.len() * std::mem::size_of::<ProbeResult>()) as u64;
        let info = &ctx.info;
        ensure!(
            groups <= info.max_workgroup_count[0]
                && in_bytes.max(out_bytes) <= info.max_storage_buffer_range as u64,
            "{} probe cases are more than one dispatch takes",
            cases.len()
        );
        let pipeline = if orthographic {
            &self.orthographic
        } else {
            &self.pinhole
        };
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        // Host-visible both ways, as for the renderer's query kernels: written once,
        // read once.
        let mut input = Buffer::new(
            ctx,
            "probe cases",
            in_bytes,
            storage,
            MemoryLocation::CpuToGpu,
        )?;
        input.write(bytemuck::cast_slice(cases));
        let output = Buffer::new(
            ctx,
            "probe results",
            out_bytes,
            storage,
            MemoryLocation::GpuToCpu,
        )?;
        // An empty cdf still needs a buffer (Buffer::new rounds it up to 16 bytes).
        let cdf_bytes: &[u8] = bytemuck::cast_slice(cdf);
        let mut cdf_buf = Buffer::new(
            ctx,
            "probe cdf",
            cdf_bytes.len() as u64,
            storage,
            MemoryLocation::CpuToGpu,
        )?;
        cdf_buf.write(cdf_bytes);
        let set = DescriptorSet::new(pipeline, &[&input, &output, &cdf_buf])?;
        self.cmds.run(|d, cmd| {
            // The host writes above need no barrier: vkQueueSubmit makes host writes to
            // coherent memory visible to the device. The results are read back after
            // the fence wait.
            // SAFETY: recording into a command buffer in the recording state; the
            // pipeline, set and buffers outlive `run`, which waits for the fence.
            unsafe {
                record_dispatch_for_host(
                    d,
                    cmd,
                    pipeline,
                    &[set.set],
                    bytemuck::bytes_of(pc),
                    [groups, 1, 1],
                )
            };
        })?;
        Ok(bytemuck::cast_slice::<u8, ProbeResult>(&output.read()[..out_bytes as usize]).to_vec())
    }
}
