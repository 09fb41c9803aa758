//! The Vulkan context: instance (headless: no surface, no window-system extensions),
//! optional validation layer + debug messenger, the chosen physical device, a logical
//! device with one compute queue, and the gpu-allocator that hands out all memory.
//!
//! One owner: everything here is destroyed in [`Drop`], in reverse creation order.
//! Buffers and pipelines hold an `Arc<VulkanContext>`, so the context outlives them.
use std::ffi::{c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex};

use anyhow::{anyhow, bail, Context as _, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use super::devices::{self, DeviceInfo};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Turn on the Khronos validation layer and collect its messages.
    pub validate: bool,
    /// Device index or name substring (see [`devices::select`]).
    pub device: Option<String>,
    /// With `validate`: also the layer's synchronisation validation (missing or wrong
    /// barriers, read/write hazards). `ASHRAY_SYNC_VALIDATION=1` turns it on as well.
    pub sync_validation: bool,
    /// With `validate`: also GPU-assisted validation (the layer instruments the shaders
    /// to check descriptor indexing and buffer accesses as they run).
    pub gpu_assisted: bool,
}

/// A core device feature the shaders need: it is checked for and enabled at device
/// creation, and a device without it is refused. `why` names the shader code that
/// relies on it.
pub struct RequiredFeature {
    /// The member of `VkPhysicalDeviceFeatures`, as the specification spells it.
    pub name: &'static str,
    pub why: &'static str,
    pub get: fn(&vk::PhysicalDeviceFeatures) -> vk::Bool32,
    pub set: fn(&mut vk::PhysicalDeviceFeatures),
}

/// Every device feature the shaders use; the one list both the check and the
/// `pEnabledFeatures` of vkCreateDevice are built from. Empty: the shaders stay within
/// what every Vulkan 1.0 device offers, so any device with a compute queue will do.
/// Storage buffers are single blocks with runtime arrays inside (no arrays of buffers);
/// the arrays of images and samplers are indexed by constants only (texture_lookup in
/// shaders/lib/textures.glsl), which needs no shaderSampledImageArrayDynamicIndexing;
/// and no shader uses 64- or 16-bit types or subgroup operations. A shader change that
/// needs a feature adds it here; tests/validation.rs scans the shaders and the SPIR-V
/// and fails until the list and the code agree.
pub const REQUIRED_FEATURES: &[RequiredFeature] = &[];

/// The features of [`REQUIRED_FEATURES`] that `available` lacks, by name.
pub fn missing_features(available: &vk::PhysicalDeviceFeatures) -> Vec<&'static str> {
    REQUIRED_FEATURES
        .iter()
        .filter(|f| (f.get)(available) != vk::TRUE)
        .map(|f| f.name)
        .collect()
}

/// The `VkPhysicalDeviceFeatures` that enables exactly the [`REQUIRED_FEATURES`] that
/// `available` has (all of them on any device the context accepts).
pub fn required_features(available: &vk::PhysicalDeviceFeatures) -> vk::PhysicalDeviceFeatures {
    let mut f = vk::PhysicalDeviceFeatures::default();
    for r in REQUIRED_FEATURES {
        if (r.get)(available) == vk::TRUE {
            (r.set)(&mut f);
        }
    }
    f
}

/// Validation messages (warnings and errors) collected by the debug messenger.
pub type Messages = Arc<Mutex<Vec<String>>>;

pub struct VulkanContext {
    _entry: ash::Entry,
    pub instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Heap cell the messenger's user-data pointer points at; freed after the messenger.
    debug_user_data: *mut Messages,
    pub physical: vk::PhysicalDevice,
    pub info: DeviceInfo,
    /// Every device the loader found is a CPU implementation (lavapipe, SwiftShader):
    /// there is no GPU to prefer, and the CPU reference (`--cpu`) is the faster path.
    pub only_cpu_devices: bool,
    pub device: ash::Device,
    pub queue: vk::Queue,
    pub queue_family: u32,
    /// vkQueueSubmit needs the queue externally synchronised: every submission holds
    /// this lock (see `Commands::run`), so renderers on several threads are sound.
    pub queue_lock: Mutex<()>,
    /// The features the device was created with: the [`REQUIRED_FEATURES`].
    pub enabled_features: vk::PhysicalDeviceFeatures,
    allocator: ManuallyDrop<Mutex<Allocator>>,
    messages: Messages,
}

// SAFETY: `debug_user_data` is only dereferenced by the Vulkan loader's callback (which
// locks the Mutex) and freed in Drop; every other field is Send + Sync already.
unsafe impl Send for VulkanContext {}
// SAFETY: as above; the queue is only submitted to under `queue_lock`, the allocator is
// behind a Mutex, and ash's device/instance function tables are immutable.
unsafe impl Sync for VulkanContext {}

/// The debug messenger's callback.
///
/// # Safety
/// Called by the Vulkan loader only, with a valid callback-data pointer and the
/// `Messages` cell registered as user data (alive until the messenger is destroyed).
unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes a valid callback-data struct for the duration of the
    // call, and `user` is the `Messages` cell we registered, alive until the messenger
    // is destroyed.
    let (msg, messages) = unsafe {
        let d = &*data;
        let msg = if d.p_message.is_null() {
            "(no message)".to_string()
        } else {
            CStr::from_ptr(d.p_message).to_string_lossy().into_owned()
        };
        (msg, &*(user as *const Messages))
    };
    eprintln!("[vulkan {severity:?}] {msg}");
    if let Ok(mut m) = messages.lock() {
        m.push(format!("{severity:?}: {msg}"));
    }
    // VK_FALSE: never abort the call that triggered the message.
    vk::FALSE
}

/// Loads the Vulkan loader and creates a headless instance (plus debug messenger).
fn create_instance(
    entry: &ash::Entry,
    opts: &ContextOptions,
    user_data: *mut Messages,
) -> Result<(
    ash::Instance,
    Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
)> {
    let app = vk::ApplicationInfo::default()
        .application_name(c"ashray")
        .application_version(1)
        .engine_name(c"ashray")
        .api_version(vk::API_VERSION_1_1);
    // SAFETY: plain queries on a loaded entry.
    let available_exts = unsafe { entry.enumerate_instance_extension_properties(None) }?;
    let has_ext = |name: &CStr| {
        available_exts
            .iter()
            .any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == name))
    };
    let mut extensions = Vec::new();
    let mut flags = vk::InstanceCreateFlags::empty();
    // Portability drivers (MoltenVK) are only enumerated when the app opts in.
    if has_ext(ash::khr::portability_enumeration::NAME) {
        extensions.push(ash::khr::portability_enumeration::NAME.as_ptr());
        flags |= vk::InstanceCreateFlags::ENUMERATE_PORTABILITY_KHR;
    }
    let validate = opts.validate;
    let mut layers = Vec::new();
    if validate {
        // SAFETY: plain query on a loaded entry.
        let available = unsafe { entry.enumerate_instance_layer_properties() }?;
        if !available
            .iter()
            .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER))
        {
            bail!(
                "validation requested but VK_LAYER_KHRONOS_validation is not installed \
                 (Debian/Ubuntu: apt-get install vulkan-validationlayers)"
            );
        }
        if !has_ext(ash::ext::debug_utils::NAME) {
            bail!("validation requested but VK_EXT_debug_utils is not available");
        }
        layers.push(VALIDATION_LAYER.as_ptr());
        extensions.push(ash::ext::debug_utils::NAME.as_ptr());
    }
    // Synchronisation validation (missing or wrong barriers, read/write hazards) is off
    // by default in the layer because it is slow; the option or ASHRAY_SYNC_VALIDATION=1
    // turns it on. Barriers that a CPU driver tolerates (lavapipe executes everything in
    // order) can break on a GPU, so this is worth running wherever a real device is at
    // hand.
    let sync = validate
        && (opts.sync_validation
            || std::env::var_os("ASHRAY_SYNC_VALIDATION").is_some_and(|v| v != "0"));
    let gpu_assisted = validate && opts.gpu_assisted;
    let mut enabled_features = Vec::new();
    if sync {
        enabled_features.push(vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION);
    }
    if gpu_assisted {
        enabled_features.push(vk::ValidationFeatureEnableEXT::GPU_ASSISTED);
    }
    let mut features_info =
        vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
    let extra_validation = !enabled_features.is_empty();
    if extra_validation {
        // VK_EXT_validation_features is an extension of the layer itself.
        // SAFETY: plain query on a loaded entry.
        let layer_exts =
            unsafe { entry.enumerate_instance_extension_properties(Some(VALIDATION_LAYER)) }?;
        let name = ash::ext::validation_features::NAME;
        if !layer_exts
            .iter()
            .any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == name))
        {
            bail!(
                "synchronisation or GPU-assisted validation requested, but the validation \
                 layer lacks VK_EXT_validation_features"
            );
        }
        extensions.push(name.as_ptr());
    }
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
        .pfn_user_callback(Some(debug_callback))
        .user_data(user_data as *mut c_void);
    let mut info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&extensions)
        .flags(flags);
    if validate {
        // Chained here, the messenger also reports on vkCreateInstance/vkDestroyInstance.
        info = info.push_next(&mut messenger_info);
    }
    if extra_validation {
        info = info.push_next(&mut features_info);
    }
    // SAFETY: every pointer in `info` refers to locals that outlive the call.
    let instance = unsafe { entry.create_instance(&info, None) }.map_err(|e| match e {
        // The loader's answer when it finds no driver (ICD) at all.
        vk::Result::ERROR_INCOMPATIBLE_DRIVER => {
            anyhow!("no Vulkan driver found. {}", devices::INSTALL_HINT)
        }
        e => anyhow!("vkCreateInstance failed: {e}"),
    })?;
    let debug = if validate {
        let loader = ash::ext::debug_utils::Instance::new(entry, &instance);
        // SAFETY: the instance was created with VK_EXT_debug_utils enabled.
        let messenger = unsafe { loader.create_debug_utils_messenger(&messenger_info, None) }?;
        Some((loader, messenger))
    } else {
        None
    };
    Ok((instance, debug))
}

/// Opens the system's Vulkan loader (libvulkan.so.1), which finds the drivers.
fn load_loader() -> Result<ash::Entry> {
    // SAFETY: loading the system Vulkan loader library; its symbols follow the spec.
    unsafe { ash::Entry::load() }.map_err(|e| {
        anyhow!(
            "cannot load the Vulkan loader ({e}). {}",
            devices::INSTALL_HINT
        )
    })
}

impl VulkanContext {
    pub fn new(opts: &ContextOptions) -> Result<Arc<VulkanContext>> {
        let entry = load_loader()?;
        let messages: Messages = Arc::default();
        let user_data = Box::into_raw(Box::new(messages.clone()));
        let (instance, debug) = match create_instance(&entry, opts, user_data) {
            Ok(x) => x,
            Err(e) => {
                // SAFETY: the instance (and so any messenger) was not created; nobody
                // else holds the pointer.
                drop(unsafe { Box::from_raw(user_data) });
                return Err(e);
            }
        };
        // From here on, a partially built context is torn down by `Drop` of this guard.
        let mut partial = Partial {
            entry: Some(entry),
            instance: Some(instance),
            debug,
            user_data,
        };
        let instance = partial.instance.as_ref().unwrap();

        // SAFETY: plain query on a live instance.
        let physicals = unsafe { instance.enumerate_physical_devices() }.unwrap_or_default();
        let infos: Vec<DeviceInfo> = physicals
            .iter()
            .enumerate()
            .map(|(i, &pd)| devices::describe(instance, pd, i))
            .collect();
        let index = devices::select(&infos, opts.device.as_deref()).map_err(|e| anyhow!(e))?;
        let physical = physicals[index];
        let only_cpu_devices = infos
            .iter()
            .all(|d| d.raw_type == vk::PhysicalDeviceType::CPU);
        let mut info = infos[index].clone();
        // Test hook: behave as a device without compute timestamps, so that the host-
        // timing fallback can be exercised on devices that have them.
        if std::env::var_os("ASHRAY_FORCE_NO_TIMESTAMPS").is_some() {
            info.timestamps = false;
        }
        let queue_family = info
            .compute_queue_family
            .expect("select() checks for a compute queue");

        // One compute queue, and the core features the shaders need (no extensions:
        // storage buffers, push constants and timestamps are all core Vulkan 1.0).
        // SAFETY: plain query on a physical device of this instance.
        let available = unsafe { instance.get_physical_device_features(physical) };
        let missing = missing_features(&available);
        if !missing.is_empty() {
            let why: Vec<String> = REQUIRED_FEATURES
                .iter()
                .filter(|f| missing.contains(&f.name))
                .map(|f| format!("{} (for {})", f.name, f.why))
                .collect();
            bail!(
                "{} lacks the device feature(s) the shaders need: {}",
                info.name,
                why.join("; ")
            );
        }
        let enabled_features = required_features(&available);
        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_info)
            .enabled_features(&enabled_features);
        // SAFETY: `physical` belongs to `instance`; the create info points at live locals.
        let device = unsafe { instance.create_device(physical, &device_info, None) }
            .with_context(|| format!("vkCreateDevice failed on {}", info.name))?;
        // SAFETY: queue 0 of the family was requested above.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: nothing was created from the device yet.
                unsafe { device.destroy_device(None) };
                return Err(anyhow!("gpu-allocator: {e}"));
            }
        };
        let (entry, instance, debug, user_data) = partial.take();
        Ok(Arc::new(VulkanContext {
            _entry: entry,
            instance,
            debug,
            debug_user_data: user_data,
            physical,
            info,
            only_cpu_devices,
            device,
            queue,
            queue_family,
            queue_lock: Mutex::new(()),
            enabled_features,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            messages,
        }))
    }

    /// Lists the devices without creating a logical device.
    pub fn list_devices() -> Result<Vec<DeviceInfo>> {
        let entry = load_loader()?;
        let (instance, debug) =
            create_instance(&entry, &ContextOptions::default(), std::ptr::null_mut())?;
        // The guard destroys the instance when this function returns.
        let partial = Partial {
            entry: Some(entry),
            instance: Some(instance),
            debug,
            user_data: std::ptr::null_mut(),
        };
        let instance = partial.instance.as_ref().unwrap();
        // SAFETY: plain query on a live instance.
        let physicals = unsafe { instance.enumerate_physical_devices() }.unwrap_or_default();
        Ok(physicals
            .iter()
            .enumerate()
            .map(|(i, &pd)| devices::describe(instance, pd, i))
            .collect())
    }

    pub fn allocator(&self) -> std::sync::MutexGuard<'_, Allocator> {
        self.allocator.lock().expect("allocator mutex poisoned")
    }

    /// Validation messages received so far (empty without `validate`).
    pub fn messages(&self) -> Messages {
        self.messages.clone()
    }
}

/// Owns instance-level objects while `VulkanContext::new` is still failing-prone.
struct Partial {
    entry: Option<ash::Entry>,
    instance: Option<ash::Instance>,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    user_data: *mut Messages,
}

impl Partial {
    #[allow(clippy::type_complexity)]
    fn take(
        &mut self,
    ) -> (
        ash::Entry,
        ash::Instance,
        Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
        *mut Messages,
    ) {
        let user_data = std::mem::replace(&mut self.user_data, std::ptr::null_mut());
        (
            self.entry.take().unwrap(),
            self.instance.take().unwrap(),
            self.debug.take(),
            user_data,
        )
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        // SAFETY: these objects were created above and have no children left.
        unsafe {
            if let Some((loader, m)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            if let Some(i) = self.instance.take() {
                i.destroy_instance(None);
            }
            if !self.user_data.is_null() {
                drop(Box::from_raw(self.user_data));
            }
        }
    }
}

impl Drop for VulkanContext {
    fn drop(&mut self) {
        // SAFETY: every buffer/pipeline holds an Arc to this context, so they are gone;
        // the queue is idle after this wait. Destruction runs in reverse creation order:
        // allocator (frees its memory blocks) → device → messenger → instance.
        unsafe {
            let _ = self.device.device_wait_idle();
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_device(None);
            if let Some((loader, m)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
            if !self.debug_user_data.is_null() {
                drop(Box::from_raw(self.debug_user_data));
            }
        }
    }
}
