//! The shader interface, defined once in `interface_table.rs` (shared with build.rs,
//! which generates `shaders/lib/interface.glsl` from it): the constants both sides use,
//! the specialization constants, and every kernel's descriptor bindings. This module
//! adds what only the host needs: the Vulkan type of each descriptor and the bindings
//! of one kernel's set in order.
use ash::vk;

include!("interface_table.rs");

impl Descriptor {
    pub fn vk_type(&self) -> vk::DescriptorType {
        match self {
            Descriptor::Storage { .. } => vk::DescriptorType::STORAGE_BUFFER,
            Descriptor::TexelBuffer => vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
            Descriptor::SampledImages { .. } => vk::DescriptorType::SAMPLED_IMAGE,
            Descriptor::Samplers { .. } => vk::DescriptorType::SAMPLER,
        }
    }

    /// The specialization constant an array is sized by (`None`: a single resource).
    pub fn count_constant(&self) -> Option<&'static str> {
        match *self {
            Descriptor::SampledImages { count } | Descriptor::Samplers { count } => Some(count),
            _ => None,
        }
    }
}

/// The bindings of `set` that `kernel` declares, by binding number.
pub fn bindings(kernel: Shader, set: u32) -> Vec<&'static BindingDef> {
    let mut b: Vec<_> = BINDINGS
        .iter()
        .filter(|b| b.set == set && b.kernels.contains(&kernel))
        .collect();
    b.sort_by_key(|b| b.binding);
    b
}

/// The most buffers (single descriptors, not arrays) any kernel binds, over all its
/// sets: what counts against a device's per-stage resource limit beside the arrays.
pub fn max_buffer_bindings() -> u32 {
    let buffers = |k: Shader| {
        BINDINGS
            .iter()
            .filter(|b| b.kernels.contains(&k) && b.descriptor.count_constant().is_none())
            .count() as u32
    };
    Shader::ALL.into_iter().map(buffers).max().unwrap_or(0)
}

/// The most texel-buffer views any kernel binds: they count against a device's
/// per-stage limit on sampled images, beside the textures.
pub fn max_texel_bindings() -> u32 {
    let views = |k: Shader| {
        BINDINGS
            .iter()
            .filter(|b| b.kernels.contains(&k) && b.descriptor == Descriptor::TexelBuffer)
            .count() as u32
    };
    Shader::ALL.into_iter().map(views).max().unwrap_or(0)
}

/// The descriptor sets `kernel` uses: 0 and 1.
pub const SETS: [u32; 2] = [0, 1];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kernels_sets_are_numbered_without_gaps() {
        // The pipeline layout (`vk::ComputePipeline`) numbers bindings by position.
        for kernel in Shader::ALL {
            for set in SETS {
                let numbers: Vec<u32> = bindings(kernel, set).iter().map(|b| b.binding).collect();
                assert_eq!(
                    numbers,
                    (0..numbers.len() as u32).collect::<Vec<_>>(),
                    "{kernel:?}, set {set}"
                );
            }
        }
    }

    #[test]
    fn the_cpu_references_f32_bounds_are_the_shaders() {
        use crate::render::cpu::single::{float, intersect};
        assert_eq!(intersect::GAMMA_2, GAMMA_2);
        assert_eq!(intersect::GAMMA_3, GAMMA_3);
        assert_eq!(intersect::GAMMA_5, GAMMA_5);
        assert_eq!(intersect::GAMMA_7, GAMMA_7);
        assert_eq!(float::ROBUST_EXIT, ROBUST_EXIT);
    }

    #[test]
    fn names_are_unique() {
        let mut names: Vec<&str> = UINT_CONSTANTS
            .iter()
            .map(|c| c.0)
            .chain(FLOAT_CONSTANTS.iter().map(|c| c.0))
            .collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n, "a constant defined twice");
    }
}
