//! The validation plumbing can fail: a deliberately invalid Vulkan call must reach the
//! message log that every GPU test checks. Renders under the layer's synchronisation
//! and GPU-assisted validation, and the device features the shaders need.
mod common;

use ash::vk;
use ashray::render::gpu::GpuRenderer;
use ashray::render::RenderSettings;
use ashray::scene::flatten::FlatScene;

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

/// The device features the context enables are exactly those the shader sources need,
/// found by a scan of the GLSL: an array of sampled images or samplers indexed by
/// anything but a literal needs shaderSampledImageArrayDynamicIndexing; 64-bit and
/// 16-bit types and arrays of storage buffers need their own features.
#[test]
fn the_device_enables_the_features_the_shaders_use() {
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
    let mut needed = std::collections::BTreeSet::new();
    // Arrays of opaque descriptors: `uniform texture2D NAME[...]`, `uniform sampler NAME[...]`.
    for decl in [
        "uniform texture2D ",
        "uniform sampler ",
        "uniform sampler2D ",
    ] {
        for (at, _) in sources.match_indices(decl) {
            let rest = &sources[at + decl.len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !rest[name.len()..].starts_with('[') {
                continue;
            }
            // Every use `NAME[index]` after the declaration.
            let pattern = format!("{name}[");
            for (u, _) in sources.match_indices(&pattern).skip(1) {
                let index: String = sources[u + name.len() + 1..]
                    .chars()
                    .take_while(|&c| c != ']')
                    .collect();
                if !index.trim().chars().all(|c| c.is_ascii_digit()) {
                    needed.insert("shaderSampledImageArrayDynamicIndexing");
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
    // Each is enabled exactly where the device has it; a device without one is
    // created only if it is a textures-only feature, and then the context says so.
    let (ctx, messages) = common::validated_context();
    // SAFETY: plain query on the context's live physical device.
    let available = unsafe { ctx.instance.get_physical_device_features(ctx.physical) };
    for f in ashray::vk::REQUIRED_FEATURES {
        let has = (f.get)(&available) == vk::TRUE;
        let enabled = (f.get)(&ctx.enabled_features) == vk::TRUE;
        eprintln!("{}: available {has}, enabled {enabled}", f.name);
        assert_eq!(enabled, has, "{}", f.name);
        assert_eq!(
            ctx.missing_texture_features.contains(&f.name),
            !has,
            "{}",
            f.name
        );
        assert!(has || f.textures_only, "{}", f.name);
    }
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
