//! The validation plumbing can fail: a deliberately invalid Vulkan call must reach the
//! message log that every GPU test checks. Renders under the layer's synchronisation
//! and GPU-assisted validation, and the device features the shaders need.
mod common;

use ash::vk;
use ashray::render::gpu::GpuRenderer;
use ashray::render::RenderSettings;
use ashray::scene::flatten::FlatScene;
use common::spirv::{self, *};

#[test]
fn an_invalid_call_is_reported() {
    let (ctx, messages) = common::validated_context();
    // A buffer of size 0 violates VUID-VkBufferCreateInfo-size-00912.
    let info = vk::BufferCreateInfo::default()
        .size(0)
        .usage(vk::BufferUsageFlags::STORAGE_BUFFER);
    // SAFETY: deliberately invalid parameters, to provoke the validation layer; the
    // handle (if the driver returns one) is destroyed straight away.
    unsafe {
        if let Ok(b) = ctx.device.create_buffer(&info, None) {
            ctx.device.destroy_buffer(b, None);
        }
    }
    drop(ctx);
    let m = messages.lock().unwrap();
    assert!(
        m.iter()
            .any(|s| s.contains("VUID-VkBufferCreateInfo-size-00912")),
        "no validation message: {m:?}"
    );
}

/// A context with the given extra validation on, its message log, and the device.
fn context_with(
    sync: bool,
    gpu_assisted: bool,
) -> (
    std::sync::Arc<ashray::vk::VulkanContext>,
    ashray::vk::Messages,
) {
    let ctx = ashray::vk::VulkanContext::new(&ashray::vk::ContextOptions {
        validate: true,
        sync_validation: sync,
        gpu_assisted,
        ..Default::default()
    })
    .expect("a Vulkan device with the validation layer (run scripts/setup.sh)");
    let messages = ctx.messages();
    (ctx, messages)
}

/// The textured oracle scene (a glTF file with a texture) and a built-in one.
fn scenes() -> Vec<(&'static str, FlatScene)> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle/textured.gltf");
    let textured = ashray::scene::gltf::load(&path, &Default::default()).unwrap();
    assert!(
        !textured.scene.textures.is_empty(),
        "the scene has no texture"
    );
    vec![
        (
            "textured.gltf",
            FlatScene::from_scene(&textured.scene).unwrap(),
        ),
        (
            "builtin:cornell",
            FlatScene::from_scene(&ashray::scene::builtin::by_name("cornell").unwrap()).unwrap(),
        ),
    ]
}

/// Renders every scene of [`scenes`] on `ctx`, in several tiles and passes so that the
/// barriers between passes and tiles run too.
fn render_all(ctx: std::sync::Arc<ashray::vk::VulkanContext>) {
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    gpu.samples_per_tile = 256;
    gpu.samples_per_pass = 2;
    let s = RenderSettings {
        width: 24,
        height: 18,
        spp: 4,
        max_depth: 2,
        light_samples: 1,
        ..Default::default()
    };
    for (name, flat) in scenes() {
        let (img, st, _) = gpu
            .render(&flat, &s)
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert!(st.tiles > 1, "{name}: one tile only");
        assert!(
            img.pixels.iter().any(|p| p.iter().any(|&c| c > 0.0)),
            "{name}: a black image"
        );
    }
}

/// Synchronisation validation is really on: a deliberate hazard (two transfer writes
/// to one buffer with no barrier between them) is reported.
#[test]
fn synchronisation_validation_reports_a_missing_barrier() {
    let (ctx, messages) = context_with(true, false);
    let buf = ashray::vk::Buffer::new(
        &ctx,
        "hazard",
        256,
        vk::BufferUsageFlags::TRANSFER_DST,
        gpu_allocator::MemoryLocation::GpuOnly,
    )
    .unwrap();
    let cmds = ashray::vk::Commands::new(&ctx).unwrap();
    cmds.run(|d, cmd| {
        // SAFETY: recording into a command buffer in the recording state; the buffer
        // lives until `run` has waited for the fence. The missing barrier is the point.
        unsafe {
            d.cmd_fill_buffer(cmd, buf.raw, 0, 256, 1);
            d.cmd_fill_buffer(cmd, buf.raw, 0, 256, 2);
        }
    })
    .unwrap();
    drop((cmds, buf, ctx));
    let m = messages.lock().unwrap();
    assert!(
        m.iter()
            .any(|s| s.contains("SYNC-HAZARD-WRITE-AFTER-WRITE")),
        "no hazard reported: {m:?}"
    );
}

/// The renderer's barriers pass synchronisation validation: a textured glTF scene and
/// a built-in one, in several tiles of several passes, then teardown.
#[test]
fn renders_pass_synchronisation_validation() {
    let (ctx, messages) = context_with(true, false);
    render_all(ctx);
    common::assert_clean(&messages);
}

/// The shaders' buffer and descriptor accesses pass GPU-assisted validation (the layer
/// instruments the shaders with bounds checks on every access).
/// `gpu_assisted_validation_reports_an_out_of_bounds_write` shows that the
/// instrumentation runs on this device, so a clean result here means something.
#[test]
fn renders_pass_gpu_assisted_validation() {
    let (ctx, messages) = context_with(false, true);
    render_all(ctx);
    common::assert_clean(&messages);
}

/// Per array of images or samplers in `spv` (by OpName): how many accesses index it,
/// and the indices that are not constant instructions (as SPIR-V ids).
fn descriptor_array_indexing(spv: &[u8]) -> std::collections::BTreeMap<String, (usize, Vec<u32>)> {
    use std::collections::{BTreeMap, HashMap, HashSet};
    let module = spirv::Module::new(spv);
    let names: HashMap<u32, String> = module.names();
    let mut opaque = HashSet::new(); // image, sampler and sampled-image types
    let mut arrays = HashSet::new(); // arrays of those
    let mut pointers = HashSet::new(); // pointers to such arrays
    let mut variables = HashSet::new(); // variables of such a pointer type
    let mut constants = HashSet::new();
    let mut chains = Vec::new(); // (base, indices)
    for ins in module.instructions() {
        let w = ins.words;
        match ins.op {
            OP_TYPE_IMAGE | OP_TYPE_SAMPLER | OP_TYPE_SAMPLED_IMAGE => {
                opaque.insert(w[1]);
            }
            OP_TYPE_ARRAY if opaque.contains(&w[2]) => {
                arrays.insert(w[1]);
            }
            OP_TYPE_POINTER if arrays.contains(&w[3]) => {
                pointers.insert(w[1]);
            }
            OP_VARIABLE if pointers.contains(&w[1]) => {
                variables.insert(w[2]);
            }
            op if CONSTANT_OPS.contains(&op) => {
                constants.insert(w[2]);
            }
            OP_ACCESS_CHAIN | OP_IN_BOUNDS_ACCESS_CHAIN => {
                chains.push((w[3], w[4..].to_vec()));
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    for v in &variables {
        out.insert(names.get(v).cloned().unwrap_or_default(), (0, Vec::new()));
    }
    for (base, indices) in chains {
        if variables.contains(&base) {
            let e = out
                .get_mut(&names.get(&base).cloned().unwrap_or_default())
                .unwrap();
            e.0 += 1;
            e.1.extend(indices.into_iter().filter(|x| !constants.contains(x)));
        }
    }
    out
}

/// The device features the context enables are exactly those the shaders need. Arrays
/// of sampled images or samplers indexed by anything but a constant need
/// shaderSampledImageArrayDynamicIndexing: found in the compiled SPIR-V (every access
/// chain into such an array must have constant instructions as indices; specialization
/// constants count). 64-bit and 16-bit types need their own features: found by a scan
/// of the GLSL.
#[test]
fn the_device_enables_the_features_the_shaders_use() {
    use ashray::render::gpu::{RAYS_SPV, TEXELS_SPV, TRACE_MODULES};
    use ashray::render::specialize::TEXTURE_SITES;
    let mut needed = std::collections::BTreeSet::new();
    let mut kernels: Vec<(String, &[u8], usize)> = TRACE_MODULES
        .iter()
        .map(|&(sites, spv)| (format!("trace.comp, {sites} sites"), spv, sites))
        .collect();
    kernels.push(("rays.comp".into(), RAYS_SPV, TEXTURE_SITES));
    kernels.push(("texels.comp".into(), TEXELS_SPV, TEXTURE_SITES));
    for (kernel, spv, sites) in kernels {
        let arrays = descriptor_array_indexing(spv);
        // The scan sees texture_lookup's arrays: it is not passing by finding nothing.
        // (The 0-site build never samples; the compiler drops its unused arrays.)
        for name in ["images", "samplers"] {
            let accesses = arrays.get(name).map_or(0, |a| a.0);
            assert_eq!(
                accesses > 0,
                sites > 0,
                "{kernel}: {accesses} accesses to `{name}`"
            );
        }
        for (name, (accesses, dynamic)) in &arrays {
            eprintln!(
                "{kernel}: {name}: {accesses} accesses, {} with a non-constant index",
                dynamic.len()
            );
            if !dynamic.is_empty() {
                needed.insert("shaderSampledImageArrayDynamicIndexing");
            }
        }
    }
    let mut sources = String::new();
    for dir in ["shaders", "shaders/lib"] {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if matches!(
                p.extension().and_then(|x| x.to_str()),
                Some("comp" | "glsl")
            ) {
                // Comments say what code does; only code counts.
                for line in std::fs::read_to_string(&p).unwrap().lines() {
                    sources.push_str(line.split("//").next().unwrap());
                    sources.push('\n');
                }
            }
        }
    }
    for (token, feature) in [
        ("int64_t", "shaderInt64"),
        ("uint64_t", "shaderInt64"),
        ("double", "shaderFloat64"),
        ("dvec", "shaderFloat64"),
        ("int16_t", "shaderInt16"),
    ] {
        if sources.contains(token) {
            needed.insert(feature);
        }
    }
    let listed: std::collections::BTreeSet<&str> = ashray::vk::REQUIRED_FEATURES
        .iter()
        .map(|f| f.name)
        .collect();
    assert_eq!(listed, needed, "REQUIRED_FEATURES against the shader scan");
    // The context accepted the device, so it has every required feature, and each is
    // enabled; textures need none, so the device is created without dynamic indexing
    // even where it has it.
    let (ctx, messages) = common::validated_context();
    // SAFETY: plain query on the context's live physical device.
    let available = unsafe { ctx.instance.get_physical_device_features(ctx.physical) };
    for f in ashray::vk::REQUIRED_FEATURES {
        assert_eq!((f.get)(&available), vk::TRUE, "{}", f.name);
        assert_eq!((f.get)(&ctx.enabled_features), vk::TRUE, "{}", f.name);
    }
    assert_eq!(
        ctx.enabled_features
            .shader_sampled_image_array_dynamic_indexing,
        vk::FALSE
    );
    drop(ctx);
    common::assert_clean(&messages);
}

/// GPU-assisted validation is really on: `shaders/oob_probe.comp` writes one word at a
/// pushed index into a 16-byte buffer. Inside the buffer the layer stays silent; past
/// its end the layer's instrumented bounds check reports the access.
#[test]
fn gpu_assisted_validation_reports_an_out_of_bounds_write() {
    const PROBE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/oob_probe.spv"));
    let mut found = Vec::new();
    for index in [3u32, 64] {
        let (ctx, messages) = context_with(false, true);
        let buf = ashray::vk::Buffer::new(
            &ctx,
            "probe",
            16,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            gpu_allocator::MemoryLocation::GpuOnly,
        )
        .unwrap();
        let pipeline = ashray::vk::ComputePipeline::new(
            &ctx,
            PROBE,
            &[vec![ashray::vk::Binding::one(
                vk::DescriptorType::STORAGE_BUFFER,
            )]],
            4,
            &[],
            vk::PipelineCache::null(),
        )
        .unwrap();
        let set = ashray::vk::DescriptorSet::new(&pipeline, &[&buf]).unwrap();
        let cmds = ashray::vk::Commands::new(&ctx).unwrap();
        cmds.run(|d, cmd| {
            // SAFETY: recording into a command buffer in the recording state; the
            // pipeline, set and buffer outlive the submission (`run` waits for it).
            unsafe {
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline.pipeline);
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    pipeline.layout,
                    0,
                    &[set.set],
                    &[],
                );
                d.cmd_push_constants(
                    cmd,
                    pipeline.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    &index.to_ne_bytes(),
                );
                d.cmd_dispatch(cmd, 1, 1, 1);
            }
        })
        .unwrap();
        drop((cmds, set, pipeline, buf, ctx));
        found.push(messages.lock().unwrap().clone());
    }
    assert!(
        found[0].is_empty(),
        "an in-bounds write was reported: {:?}",
        found[0]
    );
    assert!(
        // The layer names the rule broken: a storage-buffer access outside the
        // descriptor's range, found by the instrumented shader ("access out of bounds").
        found[1]
            .iter()
            .any(|m| m.contains("VUID-vkCmdDispatch-None-02706") && m.contains("out of bounds")),
        "no out-of-bounds report: {:?}",
        found[1]
    );
}
