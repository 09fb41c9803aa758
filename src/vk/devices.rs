//! Finding and describing Vulkan devices (`ashray devices`, `--device`).
use std::ffi::CStr;

use ash::vk;
use serde::Serialize;

/// What the renderer (and a benchmark reader) needs to know about a physical device.
#[derive(Clone, Debug, Serialize)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub device_type: String,
    pub driver_name: String,
    pub driver_info: String,
    pub api_version: String,
    pub vendor_id: u32,
    pub device_id: u32,
    pub driver_version: u32,
    /// Identifies a compatible pipeline-cache blob (VkPhysicalDeviceProperties).
    pub pipeline_cache_uuid: String,
    pub subgroup_size: u32,
    pub max_workgroup_invocations: u32,
    pub max_workgroup_size: [u32; 3],
    pub max_workgroup_count: [u32; 3],
    pub max_storage_buffer_range: u32,
    pub max_image_dimension_2d: u32,
    /// Per shader stage: sampled images, samplers, and resources of every kind.
    pub max_sampled_images: u32,
    pub max_samplers: u32,
    pub max_stage_resources: u32,
    pub max_uniform_buffer_range: u32,
    /// Texels a texel-buffer view may span (`render::workarounds::fits_texel_view`).
    pub max_texel_buffer_elements: u32,
    pub max_push_constants_size: u32,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    /// Compute queues can write timestamps (else GPU time falls back to host timing).
    pub timestamps: bool,
    pub timestamp_valid_bits: u32,
    /// A queue family with compute support, if any.
    pub compute_queue_family: Option<u32>,
    /// Size of the largest device-local memory heap, where the scene's buffers and
    /// textures live (on a CPU device: the share of system memory the driver offers).
    pub device_local_bytes: u64,
    /// What this process may still allocate from that heap, by VK_EXT_memory_budget
    /// (heapBudget − heapUsage): less than the heap when other programs hold memory.
    /// `None` when the device lacks the extension.
    pub device_local_budget: Option<u64>,
    #[serde(skip)]
    pub raw_type: vk::PhysicalDeviceType,
    #[serde(skip)]
    pub raw_api: u32,
}

/// What to do when Vulkan finds no driver or device: every place that can fail so ends
/// its error with this, so the advice is the same wherever a newcomer meets it.
pub const INSTALL_HINT: &str = "Install the Vulkan loader and a driver: on Debian/Ubuntu \
     `apt-get install libvulkan1 mesa-vulkan-drivers` (lavapipe, a Vulkan device that runs on \
     the CPU, and Mesa's AMD and Intel GPU drivers); an NVIDIA GPU needs the Vulkan part of \
     NVIDIA's driver (libnvidia-gl-VERSION). To see which drivers the loader finds and why \
     it skips one, run again with VK_LOADER_DEBUG=driver. Or render without Vulkan: --cpu \
     (the CPU reference renderer, same image).";

fn type_name(t: vk::PhysicalDeviceType) -> &'static str {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
        vk::PhysicalDeviceType::CPU => "CPU",
        _ => "other",
    }
}

fn cstr_field(bytes: &[std::ffi::c_char]) -> String {
    // SAFETY: Vulkan guarantees these fixed-size string fields are NUL-terminated.
    unsafe { CStr::from_ptr(bytes.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

/// Reads the properties of one physical device.
pub fn describe(instance: &ash::Instance, pd: vk::PhysicalDevice, index: usize) -> DeviceInfo {
    // SAFETY: `pd` was enumerated from this live instance.
    let props = unsafe { instance.get_physical_device_properties(pd) };
    let mut subgroup = vk::PhysicalDeviceSubgroupProperties::default();
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    // VkPhysicalDeviceDriverProperties is core only from Vulkan 1.2: chaining it on an
    // older device would be invalid usage.
    let has_driver_props = props.api_version >= vk::API_VERSION_1_2;
    // vkGetPhysicalDeviceProperties2 and the subgroup struct are Vulkan 1.1: a 1.0
    // device is listed (as unusable) with what vkGetPhysicalDeviceProperties gives.
    if props.api_version >= vk::API_VERSION_1_1 {
        let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut subgroup);
        if has_driver_props {
            props2 = props2.push_next(&mut driver);
        }
        // SAFETY: the pNext chain holds structs valid for this device's API version.
        unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
    }
    let (device_local_bytes, device_local_budget) =
        device_local_memory(instance, pd, props.api_version);
    // SAFETY: as above.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    let compute = families
        .iter()
        .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE));
    // A queue family supports timestamps iff its timestampValidBits is non-zero.
    let timestamp_bits = compute.map_or(0, |i| families[i].timestamp_valid_bits);
    let v = props.api_version;
    let (driver_name, driver_info) = if has_driver_props {
        (
            cstr_field(&driver.driver_name),
            cstr_field(&driver.driver_info),
        )
    } else {
        (
            "unknown (Vulkan < 1.2)".into(),
            format!("driver version {:#x}", props.driver_version),
        )
    };
    DeviceInfo {
        index,
        name: cstr_field(&props.device_name),
        device_type: type_name(props.device_type).into(),
        driver_name,
        driver_info,
        api_version: format!(
            "{}.{}.{}",
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v)
        ),
        vendor_id: props.vendor_id,
        device_id: props.device_id,
        driver_version: props.driver_version,
        pipeline_cache_uuid: props
            .pipeline_cache_uuid
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect(),
        subgroup_size: subgroup.subgroup_size,
        max_workgroup_invocations: props.limits.max_compute_work_group_invocations,
        max_workgroup_size: props.limits.max_compute_work_group_size,
        max_workgroup_count: props.limits.max_compute_work_group_count,
        max_storage_buffer_range: props.limits.max_storage_buffer_range,
        max_image_dimension_2d: props.limits.max_image_dimension2_d,
        max_sampled_images: props.limits.max_per_stage_descriptor_sampled_images,
        max_samplers: props.limits.max_per_stage_descriptor_samplers,
        max_stage_resources: props.limits.max_per_stage_resources,
        max_uniform_buffer_range: props.limits.max_uniform_buffer_range,
        max_texel_buffer_elements: props.limits.max_texel_buffer_elements,
        max_push_constants_size: props.limits.max_push_constants_size,
        timestamp_period_ns: props.limits.timestamp_period,
        timestamps: timestamp_bits > 0,
        timestamp_valid_bits: timestamp_bits,
        compute_queue_family: compute.map(|i| i as u32),
        device_local_bytes,
        device_local_budget,
        raw_type: props.device_type,
        raw_api: v,
    }
}

/// The largest device-local heap's size and, with VK_EXT_memory_budget, what this
/// process may still allocate from it.
fn device_local_memory(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    api_version: u32,
) -> (u64, Option<u64>) {
    // The budget is a physical-device query: the extension need only be supported by
    // the device (not enabled on a logical one) for its struct to be chained into
    // vkGetPhysicalDeviceMemoryProperties2, which is core in Vulkan 1.1.
    // SAFETY: `pd` was enumerated from this live instance.
    let has_budget = api_version >= vk::API_VERSION_1_1
        && unsafe { instance.enumerate_device_extension_properties(pd) }
            .map(|exts| {
                exts.iter()
                    .any(|e| e.extension_name_as_c_str() == Ok(ash::ext::memory_budget::NAME))
            })
            .unwrap_or(false);
    let mut budget = vk::PhysicalDeviceMemoryBudgetPropertiesEXT::default();
    let memory = if has_budget {
        let mut props2 = vk::PhysicalDeviceMemoryProperties2::default().push_next(&mut budget);
        // SAFETY: the chained struct's extension is supported by `pd` (checked above).
        unsafe { instance.get_physical_device_memory_properties2(pd, &mut props2) };
        props2.memory_properties
    } else {
        // SAFETY: plain query on a physical device of this instance.
        unsafe { instance.get_physical_device_memory_properties(pd) }
    };
    let heaps = &memory.memory_heaps[..memory.memory_heap_count as usize];
    let Some((i, heap)) = heaps
        .iter()
        .enumerate()
        .filter(|(_, h)| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
        .max_by_key(|(_, h)| h.size)
    else {
        return (0, None);
    };
    let left = has_budget.then(|| budget.heap_budget[i].saturating_sub(budget.heap_usage[i]));
    (heap.size, left)
}

/// Preference order for the default device: discrete, integrated, virtual, CPU.
fn rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

/// Whether ashray can run on the device: Vulkan 1.1 and a compute queue.
pub fn usable(d: &DeviceInfo) -> Result<(), String> {
    if d.raw_api < vk::API_VERSION_1_1 {
        return Err(format!(
            "{} supports only Vulkan {} (1.1 needed)",
            d.name, d.api_version
        ));
    }
    if d.compute_queue_family.is_none() {
        return Err(format!("{} has no compute queue", d.name));
    }
    Ok(())
}

/// Picks a device: `selector` is an index from `ashray devices` or a case-insensitive
/// substring of the name; `None` takes the best-ranked usable device.
pub fn select(devices: &[DeviceInfo], selector: Option<&str>) -> Result<usize, String> {
    if devices.is_empty() {
        return Err(format!("no Vulkan device found. {INSTALL_HINT}"));
    }
    let list = || {
        devices
            .iter()
            .map(|d| format!("  {}: {} ({})", d.index, d.name, d.device_type))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let chosen = match selector.map(str::trim).filter(|s| !s.is_empty()) {
        Some(sel) => {
            let found = if let Ok(i) = sel.parse::<usize>() {
                devices.iter().find(|d| d.index == i)
            } else {
                let needle = sel.to_lowercase();
                devices
                    .iter()
                    .find(|d| d.name.to_lowercase().contains(&needle))
            };
            found
                .ok_or_else(|| format!("no Vulkan device matches '{sel}'; devices:\n{}", list()))?
        }
        None => devices
            .iter()
            .filter(|d| usable(d).is_ok())
            .min_by_key(|d| (rank(d.raw_type), d.index))
            .ok_or_else(|| {
                format!(
                    "no usable Vulkan device (Vulkan 1.1 with a compute queue):\n{}",
                    list()
                )
            })?,
    };
    usable(chosen)?;
    Ok(chosen.index)
}
