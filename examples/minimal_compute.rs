//! The smallest complete Vulkan compute ray tracer: read this before the real renderer.
//!
//! ```sh
//! cargo run --release --example minimal_compute -- spheres.png [WIDTH HEIGHT]
//! ```
//!
//! One file, no ashray code: `ash` (the raw Vulkan API), `bytemuck` (plain bytes of
//! plain structs) and `image` (the PNG). It walks through every object a compute job
//! needs, in the order they are created:
//!
//! instance → physical device → logical device and queue → buffers and their memory →
//! descriptor set → compute pipeline → command buffer (dispatch + barrier) → submit and
//! wait → read back → destroy everything → PNG.
//!
//! The shader, `examples/minimal_compute.comp`, shoots one camera ray per pixel at a few
//! spheres and shades the nearest with Lambert's law; `build.rs` compiles it to SPIR-V
//! with shaderc at build time, and this file embeds the result.
//!
//! The Khronos validation layer is on unless `ASHRAY_VALIDATE=0`: it checks every call
//! against the specification (including synchronisation: a missing barrier is reported),
//! and any warning or error it prints makes the program fail. The real renderer follows
//! the same steps with more of each: `docs/tour.md` follows one pixel through it.
use std::error::Error;
use std::ffi::{c_void, CStr};
use std::path::Path;
use std::sync::Mutex;

use ash::vk;
use bytemuck::{Pod, Zeroable};

type Result<T> = std::result::Result<T, Box<dyn Error>>;

/// The compiled shader. `include_bytes!` gives no alignment guarantee, so it is copied
/// into `u32` words (what `VkShaderModuleCreateInfo::pCode` needs) by `ash::util::read_spv`.
const SHADER_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/minimal_compute.spv"));

/// One sphere, laid out exactly as `struct Sphere` in the shader (two `vec4`s, std430):
/// `repr(C)` fixes the field order, and `Pod` lets bytemuck view it as bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Sphere {
    /// xyz: centre, w: radius.
    pub center_radius: [f32; 4],
    /// rgb: diffuse albedo; a: unused.
    pub albedo: [f32; 4],
}

/// The shader's push constants, in the shader's order and layout.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct Params {
    width: u32,
    height: u32,
    sphere_count: u32,
    tan_half_fovy: f32,
    /// xyz: unit vector towards the light; w: the irradiance it delivers.
    to_light: [f32; 4],
}

/// The scene: a red sphere in the middle, two smaller ones beside it, and a large
/// sphere as the ground. The camera sits at the origin looking down -z.
pub const SPHERES: [Sphere; 4] = [
    Sphere {
        center_radius: [0.0, 0.0, -3.5, 1.0],
        albedo: [0.8, 0.3, 0.2, 0.0],
    },
    Sphere {
        center_radius: [1.5, -0.5, -3.2, 0.5],
        albedo: [0.2, 0.6, 0.9, 0.0],
    },
    Sphere {
        center_radius: [-1.4, -0.6, -3.0, 0.4],
        albedo: [0.9, 0.9, 0.3, 0.0],
    },
    Sphere {
        center_radius: [0.0, -101.0, -3.5, 100.0],
        albedo: [0.5, 0.5, 0.5, 0.0],
    },
];
/// Vertical field of view, degrees.
pub const FOVY_DEG: f32 = 50.0;
/// Direction towards the light (normalised before use) and its irradiance.
pub const TO_LIGHT: [f32; 3] = [-0.6, 1.0, 0.8];
pub const LIGHT_IRRADIANCE: f32 = 3.0;

/// Everything the validation layer said (warnings and errors). A `static` because the
/// callback is a plain function the driver calls; the real renderer passes a pointer to
/// its own list as the callback's user data instead (src/vk/context.rs).
static VALIDATION_MESSAGES: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Called by the validation layer, on whatever thread made the offending Vulkan call.
///
/// # Safety
/// Only the Vulkan loader calls it, with a callback-data pointer valid for the call.
unsafe extern "system" fn on_validation_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    _user_data: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes a valid struct whose `p_message`, when not null, is a
    // NUL-terminated string; both live until this call returns.
    let message = unsafe {
        let data = &*data;
        if data.p_message.is_null() {
            "(no message)".to_string()
        } else {
            CStr::from_ptr(data.p_message)
                .to_string_lossy()
                .into_owned()
        }
    };
    eprintln!("[validation {severity:?}] {message}");
    // No panic may unwind out of an `extern "system"` function, hence no unwrap.
    if let Ok(mut messages) = VALIDATION_MESSAGES.lock() {
        messages.push(message);
    }
    // FALSE: let the call go on (TRUE would make it fail with VK_ERROR_VALIDATION_FAILED).
    vk::FALSE
}

/// The index of a memory type that `type_bits` allows (a buffer's
/// `VkMemoryRequirements::memoryTypeBits`) and that has every `required` property,
/// preferring one that also has the `preferred` ones.
fn find_memory_type(
    props: &vk::PhysicalDeviceMemoryProperties,
    type_bits: u32,
    required: vk::MemoryPropertyFlags,
    preferred: vk::MemoryPropertyFlags,
) -> Option<u32> {
    let types = &props.memory_types[..props.memory_type_count as usize];
    let find = |wanted: vk::MemoryPropertyFlags| {
        (0..types.len() as u32).find(|&i| {
            type_bits & (1 << i) != 0 && types[i as usize].property_flags.contains(wanted)
        })
    };
    find(required | preferred).or_else(|| find(required))
}

/// A buffer, its memory, and the pointer that memory is mapped at.
struct MappedBuffer {
    buffer: vk::Buffer,
    memory: vk::DeviceMemory,
    ptr: *mut c_void,
}

/// Creates a storage buffer of `size` bytes in host-visible, host-coherent memory
/// (preferring also `preferred`) and maps it for the buffer's whole life.
fn create_mapped_buffer(
    device: &ash::Device,
    mem_props: &vk::PhysicalDeviceMemoryProperties,
    size: vk::DeviceSize,
    preferred: vk::MemoryPropertyFlags,
) -> Result<MappedBuffer> {
    let info = vk::BufferCreateInfo::default()
        .size(size)
        .usage(vk::BufferUsageFlags::STORAGE_BUFFER)
        // EXCLUSIVE: only one queue family uses it, so no ownership transfers.
        .sharing_mode(vk::SharingMode::EXCLUSIVE);
    // SAFETY: `device` is a live device and `info` a valid create-info.
    let buffer = unsafe { device.create_buffer(&info, None) }?;
    // A buffer starts with no memory. Its requirements say how much, with what
    // alignment, and which of the device's memory types may back it.
    // SAFETY: `buffer` was just created on `device`.
    let req = unsafe { device.get_buffer_memory_requirements(buffer) };
    // HOST_VISIBLE: the CPU can map it. HOST_COHERENT: CPU writes reach the device and
    // device writes reach the CPU without vkFlush/vkInvalidateMappedMemoryRanges. The
    // specification guarantees every device a memory type with both, so `required` can
    // always be met.
    let required = vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
    let memory_type_index = find_memory_type(mem_props, req.memory_type_bits, required, preferred)
        .ok_or("no host-visible, host-coherent memory type for the buffer")?;
    let alloc = vk::MemoryAllocateInfo::default()
        .allocation_size(req.size)
        .memory_type_index(memory_type_index);
    // One vkAllocateMemory per buffer is fine for two buffers; real programs allocate
    // large blocks and place many buffers in each (the driver may allow as few as 4096
    // allocations in all). ashray leaves that to gpu-allocator (src/vk/buffer.rs).
    // SAFETY: the allocation info names a memory type index the device reported.
    let memory = unsafe { device.allocate_memory(&alloc, None) }?;
    // SAFETY: `memory` is unbound, large enough for `req`, of a type the buffer allows;
    // offset 0 meets any alignment.
    unsafe { device.bind_buffer_memory(buffer, memory, 0) }?;
    // Mapping is allowed to stay on while the device uses the memory ("persistent
    // mapping"); unmapping happens implicitly in vkFreeMemory.
    // SAFETY: `memory` is host-visible and not mapped yet.
    let ptr = unsafe { device.map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty()) }?;
    Ok(MappedBuffer {
        buffer,
        memory,
        ptr,
    })
}

/// Renders the scene at `width` × `height` on the first Vulkan device with a compute
/// queue and returns linear RGBA radiance per pixel, row-major, top row first. Fails
/// on any validation message.
pub fn render(width: u32, height: u32) -> Result<Vec<[f32; 4]>> {
    if width == 0 || height == 0 {
        return Err("the image needs a width and a height of at least 1".into());
    }
    let validate = std::env::var("ASHRAY_VALIDATE").map_or(true, |v| v != "0");
    VALIDATION_MESSAGES.lock().unwrap().clear();

    // ── 1. The loader ────────────────────────────────────────────────────────────────
    // libvulkan.so is the loader: it finds the installed drivers (ICDs: lavapipe, a GPU
    // driver) and layers from their JSON manifests, and dispatches each call to them.
    // SAFETY: loading a shared library runs its initialisers; the Vulkan loader's are sound.
    let entry = unsafe { ash::Entry::load() }?;

    // ── 2. The instance ──────────────────────────────────────────────────────────────
    // The instance is this program's connection to the loader. Headless compute needs no
    // extensions (a window would need VK_KHR_surface); validation needs the layer and
    // VK_EXT_debug_utils, through which the layer reports to our callback.
    let app_info = vk::ApplicationInfo::default()
        .application_name(c"minimal_compute")
        // 1.1: the version ashray targets; nothing here needs more than 1.0.
        .api_version(vk::API_VERSION_1_1);
    let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
    let extensions = [ash::ext::debug_utils::NAME.as_ptr()];
    let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(on_validation_message));
    // Synchronisation validation is off by default in the layer (it is slow); it is what
    // reports a missing or wrong barrier, the most common Vulkan bug, so turn it on.
    let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
    let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
    let mut instance_info = vk::InstanceCreateInfo::default().application_info(&app_info);
    if validate {
        // SAFETY: a plain query on a loaded entry.
        let available = unsafe { entry.enumerate_instance_layer_properties() }?;
        let has_layer = available.iter().any(|l| {
            l.layer_name_as_c_str()
                .is_ok_and(|n| n == c"VK_LAYER_KHRONOS_validation")
        });
        if !has_layer {
            return Err(
                "VK_LAYER_KHRONOS_validation is not installed (Debian/Ubuntu: \
                        apt-get install vulkan-validationlayers; or set ASHRAY_VALIDATE=0)"
                    .into(),
            );
        }
        // The messenger create-info chained here also covers vkCreateInstance and
        // vkDestroyInstance themselves, which no messenger object can (it needs the
        // instance to exist).
        instance_info = instance_info
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions)
            .push_next(&mut messenger_info)
            .push_next(&mut features);
    }
    // SAFETY: every pointer in `instance_info` points at locals alive for this call.
    let instance = unsafe { entry.create_instance(&instance_info, None) }?;
    let debug_utils = ash::ext::debug_utils::Instance::new(&entry, &instance);
    let messenger = if validate {
        // SAFETY: the instance was created with VK_EXT_debug_utils enabled.
        Some(unsafe { debug_utils.create_debug_utils_messenger(&messenger_info, None) }?)
    } else {
        None
    };

    // ── 3. The physical device ───────────────────────────────────────────────────────
    // A physical device is one driver's view of one GPU (or of the CPU, for lavapipe).
    // We need a queue family that can run compute; prefer a discrete GPU if there is one.
    // SAFETY: plain queries on a live instance.
    let physical_devices = unsafe { instance.enumerate_physical_devices() }?;
    let mut candidates = Vec::new();
    for &pd in &physical_devices {
        // SAFETY: `pd` came from this instance.
        let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
        if let Some(family) = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE))
        {
            // SAFETY: as above.
            let props = unsafe { instance.get_physical_device_properties(pd) };
            candidates.push((pd, family as u32, props));
        }
    }
    candidates.sort_by_key(|(_, _, p)| p.device_type != vk::PhysicalDeviceType::DISCRETE_GPU);
    let &(physical, queue_family, props) = candidates
        .first()
        .ok_or("no Vulkan device with a compute queue (is mesa-vulkan-drivers installed?)")?;
    eprintln!(
        "device: {}",
        props
            .device_name_as_c_str()
            .unwrap_or(c"?")
            .to_string_lossy()
    );
    // SAFETY: `physical` came from this instance.
    let mem_props = unsafe { instance.get_physical_device_memory_properties(physical) };

    // ── 4. The logical device and its queue ──────────────────────────────────────────
    // The logical device is our private context on the physical one: every other object
    // belongs to it. We ask for one queue of the compute family; work reaches the device
    // only by being recorded into command buffers and submitted to a queue.
    let priorities = [1.0];
    let queue_infos = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(queue_family)
        .queue_priorities(&priorities)];
    // No device features or extensions: a Lambert sphere tracer needs nothing beyond
    // core Vulkan 1.0. (ashray lists the ones it would need in REQUIRED_FEATURES.)
    let device_info = vk::DeviceCreateInfo::default().queue_create_infos(&queue_infos);
    // SAFETY: `physical` is valid and `device_info` names an existing queue family.
    let device = unsafe { instance.create_device(physical, &device_info, None) }?;
    // SAFETY: queue 0 of `queue_family` was requested above.
    let queue = unsafe { device.get_device_queue(queue_family, 0) };

    // ── 5. Buffers and memory ────────────────────────────────────────────────────────
    // Memory comes in types (property sets) on heaps. On a discrete GPU, DEVICE_LOCAL
    // memory (VRAM) is fast for the shader but usually not host-visible: a real renderer
    // writes into a host-visible "staging" buffer and copies to a DEVICE_LOCAL one with
    // vkCmdCopyBuffer (ashray's upload does; see docs/tour.md). For a few hundred bytes
    // of spheres and an image read once, host-visible memory that the shader reads over
    // the bus is simpler and fast enough. On lavapipe all memory is the same RAM.
    let spheres_size = std::mem::size_of_val(&SPHERES) as vk::DeviceSize;
    let pixel_count = width as usize * height as usize;
    let pixels_size = (pixel_count * std::mem::size_of::<[f32; 4]>()) as vk::DeviceSize;
    // The shader only reads the spheres: prefer memory that is also fast for the device.
    let spheres = create_mapped_buffer(
        &device,
        &mem_props,
        spheres_size,
        vk::MemoryPropertyFlags::DEVICE_LOCAL,
    )?;
    // The CPU reads the pixels back: prefer HOST_CACHED, since reads from uncached
    // (write-combined) memory are very slow.
    let pixels = create_mapped_buffer(
        &device,
        &mem_props,
        pixels_size,
        vk::MemoryPropertyFlags::HOST_CACHED,
    )?;
    // Write the spheres. No flush (the memory is coherent) and no barrier: vkQueueSubmit
    // itself makes every host write made before it visible to the work it submits.
    // SAFETY: the mapping is at least `spheres_size` bytes, nothing else accesses it
    // now, and the source is a distinct Rust array.
    unsafe {
        std::ptr::copy_nonoverlapping(
            bytemuck::bytes_of(&SPHERES).as_ptr(),
            spheres.ptr.cast::<u8>(),
            spheres_size as usize,
        );
    }

    // ── 6. The descriptor set ────────────────────────────────────────────────────────
    // A shader reaches buffers through descriptors. The set layout declares the shape
    // (binding 0: a storage buffer, binding 1: a storage buffer, both for the compute
    // stage), matching `layout(set = 0, binding = N)` in the shader; the pool provides
    // the storage; the set is one instance of the layout; the write points it at our
    // buffers.
    let bindings = [0, 1].map(|binding| {
        vk::DescriptorSetLayoutBinding::default()
            .binding(binding)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .descriptor_count(1)
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
    });
    let set_layout_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
    // SAFETY: `device` is live; the bindings are valid.
    let set_layout = unsafe { device.create_descriptor_set_layout(&set_layout_info, None) }?;
    let pool_sizes = [vk::DescriptorPoolSize {
        ty: vk::DescriptorType::STORAGE_BUFFER,
        descriptor_count: 2,
    }];
    let pool_info = vk::DescriptorPoolCreateInfo::default()
        .max_sets(1)
        .pool_sizes(&pool_sizes);
    // SAFETY: as above.
    let descriptor_pool = unsafe { device.create_descriptor_pool(&pool_info, None) }?;
    let set_layouts = [set_layout];
    let set_alloc = vk::DescriptorSetAllocateInfo::default()
        .descriptor_pool(descriptor_pool)
        .set_layouts(&set_layouts);
    // SAFETY: the pool has room for exactly this set. Sets are freed with their pool.
    let descriptor_set = unsafe { device.allocate_descriptor_sets(&set_alloc) }?[0];
    let spheres_info = [vk::DescriptorBufferInfo::default()
        .buffer(spheres.buffer)
        .offset(0)
        .range(vk::WHOLE_SIZE)];
    let pixels_info = [vk::DescriptorBufferInfo::default()
        .buffer(pixels.buffer)
        .offset(0)
        .range(vk::WHOLE_SIZE)];
    let writes = [
        vk::WriteDescriptorSet::default()
            .dst_set(descriptor_set)
            .dst_binding(0)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .buffer_info(&spheres_info),
        vk::WriteDescriptorSet::default()
            .dst_set(descriptor_set)
            .dst_binding(1)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .buffer_info(&pixels_info),
    ];
    // SAFETY: the set is not in use by any command buffer yet; the buffers are live.
    unsafe { device.update_descriptor_sets(&writes, &[]) };

    // ── 7. The compute pipeline ──────────────────────────────────────────────────────
    // The pipeline layout is the pipeline's whole interface: its descriptor set layouts
    // and push-constant ranges. The pipeline is the shader compiled by the driver for
    // this device (SPIR-V is only an intermediate form); creating it is the expensive
    // step, which is why ashray keeps a pipeline cache on disk (src/vk/pipeline_cache.rs).
    let code = ash::util::read_spv(&mut std::io::Cursor::new(SHADER_SPV))?;
    let module_info = vk::ShaderModuleCreateInfo::default().code(&code);
    // SAFETY: `code` is the SPIR-V that build.rs produced for Vulkan 1.1.
    let shader = unsafe { device.create_shader_module(&module_info, None) }?;
    let push_ranges = [vk::PushConstantRange::default()
        .stage_flags(vk::ShaderStageFlags::COMPUTE)
        .offset(0)
        .size(std::mem::size_of::<Params>() as u32)];
    let pipeline_layout_info = vk::PipelineLayoutCreateInfo::default()
        .set_layouts(&set_layouts)
        .push_constant_ranges(&push_ranges);
    // SAFETY: `set_layout` is live; 32 bytes of push constants are within the 128 every
    // device supports.
    let pipeline_layout = unsafe { device.create_pipeline_layout(&pipeline_layout_info, None) }?;
    let stage = vk::PipelineShaderStageCreateInfo::default()
        .stage(vk::ShaderStageFlags::COMPUTE)
        .module(shader)
        .name(c"main");
    let pipeline_info = [vk::ComputePipelineCreateInfo::default()
        .stage(stage)
        .layout(pipeline_layout)];
    // SAFETY: the module and layout are live and match the shader's declarations.
    let pipeline =
        unsafe { device.create_compute_pipelines(vk::PipelineCache::null(), &pipeline_info, None) }
            .map_err(|(_, e)| e)?[0];
    // The pipeline keeps what it needs; the module may go now.
    // SAFETY: no pipeline creation that uses the module is in progress.
    unsafe { device.destroy_shader_module(shader, None) };

    // ── 8. The command buffer ────────────────────────────────────────────────────────
    // Commands are recorded first and run later, when submitted. Recording is cheap and
    // does nothing on the device, which is why Vulkan can check nothing about timing
    // until submission and why the barrier below has to be stated explicitly.
    let pool_info = vk::CommandPoolCreateInfo::default()
        .queue_family_index(queue_family)
        .flags(vk::CommandPoolCreateFlags::TRANSIENT);
    // SAFETY: `queue_family` exists on this device.
    let command_pool = unsafe { device.create_command_pool(&pool_info, None) }?;
    let cb_alloc = vk::CommandBufferAllocateInfo::default()
        .command_pool(command_pool)
        .level(vk::CommandBufferLevel::PRIMARY)
        .command_buffer_count(1);
    // SAFETY: the pool is live. The buffer is freed with the pool.
    let cmd = unsafe { device.allocate_command_buffers(&cb_alloc) }?[0];
    let params = Params {
        width,
        height,
        sphere_count: SPHERES.len() as u32,
        tan_half_fovy: (FOVY_DEG.to_radians() * 0.5).tan(),
        to_light: {
            let [x, y, z] = TO_LIGHT;
            let len = (x * x + y * y + z * z).sqrt();
            [x / len, y / len, z / len, LIGHT_IRRADIANCE]
        },
    };
    // One invocation per pixel in 8×8 workgroups (the shader's local_size), rounded up;
    // the shader skips the invocations past the image's edge.
    let groups_x = width.div_ceil(8);
    let groups_y = height.div_ceil(8);
    // The barrier: the dispatch's shader writes must be made *available* (flushed from
    // device caches) and *visible* to host reads before the CPU reads the mapped memory.
    // The fence wait below only says the work has finished; only a barrier whose
    // destination is the HOST stage with HOST_READ access orders and flushes the writes
    // for the CPU. (Buffers have no layouts; an image would also need a layout
    // transition here, e.g. GENERAL → TRANSFER_SRC_OPTIMAL before a copy.) A global
    // VkMemoryBarrier is enough: per-buffer barriers only matter for queue-family
    // ownership transfers.
    let to_host = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::SHADER_WRITE)
        .dst_access_mask(vk::AccessFlags::HOST_READ)];
    // SAFETY: `cmd` is a fresh primary command buffer; every object recorded is live
    // and the push-constant bytes match the layout's range.
    unsafe {
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        device.begin_command_buffer(cmd, &begin)?;
        device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
        device.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            pipeline_layout,
            0,
            &[descriptor_set],
            &[],
        );
        device.cmd_push_constants(
            cmd,
            pipeline_layout,
            vk::ShaderStageFlags::COMPUTE,
            0,
            bytemuck::bytes_of(&params),
        );
        device.cmd_dispatch(cmd, groups_x, groups_y, 1);
        device.cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::PipelineStageFlags::HOST,
            vk::DependencyFlags::empty(),
            &to_host,
            &[],
            &[],
        );
        device.end_command_buffer(cmd)?;
    }

    // ── 9. Submit and wait ───────────────────────────────────────────────────────────
    // A fence is the device→host signal: the queue signals it when the submitted work is
    // done, and vkWaitForFences blocks until then. (Semaphores order work between queue
    // submissions on the device; they cannot be waited on by the host in Vulkan 1.1.)
    // SAFETY: `device` is live.
    let fence = unsafe { device.create_fence(&vk::FenceCreateInfo::default(), None) }?;
    let cmds = [cmd];
    let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
    // SAFETY: `cmd` is fully recorded, the fence is unsignalled, and this thread is the
    // only one using `queue` (vkQueueSubmit needs the queue externally synchronised).
    unsafe {
        device.queue_submit(queue, &submit, fence)?;
        device.wait_for_fences(&[fence], true, u64::MAX)?;
    }

    // ── 10. Read back ────────────────────────────────────────────────────────────────
    // The fence has signalled and the barrier made the writes visible to the host; the
    // memory is coherent, so no vkInvalidateMappedMemoryRanges is needed either.
    // SAFETY: the mapping holds `pixel_count` vec4s (16-byte aligned: vkMapMemory
    // returns at least minMemoryMapAlignment = 64), the device no longer writes them,
    // and the slice is copied out before the memory is freed.
    let image: Vec<[f32; 4]> =
        unsafe { std::slice::from_raw_parts(pixels.ptr.cast::<[f32; 4]>(), pixel_count) }.to_vec();

    // ── 11. Destroy everything, children before parents ──────────────────────────────
    // Nothing is in use any more (the fence has signalled). Descriptor sets and command
    // buffers go with their pools, memory mappings with their memory. The validation
    // layer reports any object still alive when its device or instance is destroyed.
    // SAFETY: every handle is live, owned here, no longer used by the device, and
    // destroyed exactly once, each before the object it was created from.
    unsafe {
        device.destroy_fence(fence, None);
        device.destroy_command_pool(command_pool, None);
        device.destroy_pipeline(pipeline, None);
        device.destroy_pipeline_layout(pipeline_layout, None);
        device.destroy_descriptor_pool(descriptor_pool, None);
        device.destroy_descriptor_set_layout(set_layout, None);
        for b in [&spheres, &pixels] {
            device.destroy_buffer(b.buffer, None);
            device.free_memory(b.memory, None);
        }
        device.destroy_device(None);
        if let Some(messenger) = messenger {
            debug_utils.destroy_debug_utils_messenger(messenger, None);
        }
        instance.destroy_instance(None);
    }

    // ── 12. Any validation message is a failure ──────────────────────────────────────
    let messages = std::mem::take(&mut *VALIDATION_MESSAGES.lock().unwrap());
    if !messages.is_empty() {
        return Err(format!(
            "the validation layer reported {} message(s):\n{}",
            messages.len(),
            messages.join("\n")
        )
        .into());
    }
    Ok(image)
}

/// The sRGB transfer function (IEC 61966-2-1) of one linear value in [0, 1], to 8 bits.
/// PNG viewers assume sRGB-encoded values; writing linear radiance as it is would look
/// too dark in the mid-tones.
pub fn srgb8(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let encoded = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (encoded * 255.0).round() as u8
}

/// Renders and writes an 8-bit sRGB PNG to `out`.
pub fn run(out: &Path, width: u32, height: u32) -> Result<()> {
    let linear = render(width, height)?;
    let rgb: Vec<u8> = linear
        .iter()
        .flat_map(|p| [srgb8(p[0]), srgb8(p[1]), srgb8(p[2])])
        .collect();
    let png = image::RgbImage::from_raw(width, height, rgb).ok_or("image size mismatch")?;
    png.save(out)?;
    Ok(())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().map_or("minimal_compute.png", String::as_str);
    let size = |i: usize, default: u32| -> Result<u32> {
        args.get(i).map_or(Ok(default), |s| Ok(s.parse()?))
    };
    let (width, height) = (size(1, 320)?, size(2, 240)?);
    run(Path::new(out), width, height)?;
    eprintln!("wrote {out} ({width}×{height})");
    Ok(())
}
