//! Scene-specialised pipelines against the full pipeline, and what each leaves out.
//!
//! Tolerance: none. A specialised pipeline only deletes code the scene cannot reach;
//! the arithmetic on every live path is the same, so the images must be bit-identical
//! (and the ray counts equal). Validation layer on throughout.
mod common;

use ashray::render::gpu::GpuRenderer;
use ashray::render::specialize::Specialization;
use ashray::render::RenderSettings;
use ashray::scene::{builtin, flatten::FlatScene};
use common::*;

#[test]
fn specialised_and_full_pipelines_give_identical_images() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let mut ortho = builtin::cornell();
    ortho.camera.ortho_half_height = Some(1.2);
    let scenes: Vec<(String, ashray::scene::Scene)> = builtin::BUILTINS
        .iter()
        .map(|(n, _, make)| (n.to_string(), make()))
        .chain([("cornell-ortho".to_string(), ortho)])
        .collect();
    for (name, scene) in &scenes {
        let flat = FlatScene::from_scene(scene).unwrap();
        for (w, h, spp, depth) in [(48, 36, 1, 5), (40, 30, 3, 2), (32, 24, 2, 0)] {
            let s = RenderSettings {
                width: w,
                height: h,
                spp,
                max_depth: depth,
                ..Default::default()
            };
            let spec = gpu.specialization(&flat, &s);
            // The renderer's full pipeline (device and camera choices applied).
            let full = gpu.full_specialization(&flat, &s);
            assert_eq!(
                full.orthographic, flat.features.orthographic,
                "{name}: camera model"
            );
            assert_ne!(
                spec, full,
                "{name}: every built-in scene leaves something out"
            );
            let (a, sa, ra) = gpu.render_with(&flat, &s, spec).unwrap();
            let (b, sb, _) = gpu.render_with(&flat, &s, full).unwrap();
            assert_eq!(ra.specialization, spec);
            assert_eq!(sa.rays, sb.rays, "{name} {w}x{h} spp {spp} depth {depth}");
            // The storage-buffer fetch path too, where the device uses uniform views.
            let ssbo = Specialization {
                texel_nodes: false,
                texel_prims: false,
                texel_scene: false,
                ..spec
            };
            let (c, _, _) = gpu.render_with(&flat, &s, ssbo).unwrap();
            assert!(
                a.pixels == c.pixels,
                "{name}: uniform and storage fetch paths differ"
            );
            if a.pixels != b.pixels {
                let dir = write_failure_images(
                    &format!("spec-vs-full-{name}-{w}x{h}-{spp}-{depth}"),
                    &a,
                    &b,
                );
                panic!(
                    "{name}: specialised image differs from the full pipeline's ({})",
                    dir.display()
                );
            }
        }
    }
    drop(gpu);
    assert_clean(&messages);
}

/// Textured glTF scenes: specialised and full pipelines trace the same rays and agree by
/// the GPU-vs-CPU metric. Not bit-identical: with the reflection code compiled in (the
/// full pipeline) the texture level of detail comes out an ulp apart (seen: 3e-8 in
/// radiance on BoxTextured; with the level of detail pinned to 0 the images are
/// identical), so the compiler evidently rounds some part of the hit distance or cone
/// differently there. This test caught the full pipeline reading the placeholder of
/// the vertex colours as black, and leaving normal maps out.
#[test]
fn textured_scenes_agree_between_specialised_and_full_pipelines() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let root = ashray::sample_models::path("gltf");
    for rel in [
        "BoxTextured/glTF-Binary/BoxTextured.glb",
        "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb",
        "NormalTangentMirrorTest/glTF-Binary/NormalTangentMirrorTest.glb",
        "VertexColorTest/glTF-Binary/VertexColorTest.glb",
    ] {
        let scene = ashray::scene::gltf::load(&root.join(rel), &Default::default())
            .unwrap()
            .scene;
        let flat = FlatScene::from_scene(&scene).unwrap();
        let s = RenderSettings {
            width: 48,
            height: 36,
            spp: 1,
            max_depth: 5,
            ..Default::default()
        };
        let spec = gpu.specialization(&flat, &s);
        let full = gpu.full_specialization(&flat, &s);
        assert_ne!(spec, full, "{rel}: leaves something out");
        let (a, sa, _) = gpu.render_with(&flat, &s, spec).unwrap();
        let (b, sb, _) = gpu.render_with(&flat, &s, full).unwrap();
        assert_eq!(sa.rays, sb.rays, "{rel}: ray counts");
        assert_agrees(&format!("spec-vs-full-{}", rel.replace('/', "_")), &a, &b);
    }
    drop(gpu);
    assert_clean(&messages);
}

#[test]
fn what_each_builtin_leaves_out() {
    let (ctx, messages) = validated_context();
    let gpu = GpuRenderer::new(ctx).unwrap();
    let s = RenderSettings {
        width: 16,
        height: 16,
        spp: 1,
        max_depth: 5,
        ..Default::default()
    };
    let report = |scene: ashray::scene::Scene| {
        let flat = FlatScene::from_scene(&scene).unwrap();
        gpu.render(&flat, &s).unwrap().2
    };
    // Diffuse triangles under one point light: no spheres, planes, reflections, stack,
    // directional loop or jitter; no planes buffer.
    let r = report(builtin::icosphere_scene());
    let sp = r.specialization;
    assert!(sp.triangles && sp.vertex_normals && sp.lambert && sp.point_lights);
    assert!(!sp.spheres && !sp.planes && !sp.metal && !sp.coat && !sp.glass);
    assert!(!sp.directional_lights && !sp.jitter && !sp.blinn_phong && !sp.emission);
    assert_eq!(sp.stack_size, 0, "no glass: no path stack");
    assert_eq!(
        r.buffers_left_out,
        [&["planes", "instances", "area lights"], NO_MAPS].concat()
    );
    assert!(!sp.area_lights);
    // The Cornell box has glass: a stack of max_depth entries; no planes, no normals buffer.
    let r = report(builtin::cornell());
    assert_eq!(r.specialization.stack_size, 5);
    assert!(r.specialization.glass && !r.specialization.planes && !r.specialization.vertex_normals);
    // Lit by its lamp alone: area-light sampling in, the point- and directional-light
    // loops out.
    assert!(r.specialization.area_lights && !r.specialization.point_lights);
    assert!(!r.specialization.directional_lights);
    assert_eq!(
        r.buffers_left_out,
        [&["prim normals", "planes", "lights", "instances"], NO_MAPS].concat()
    );
    // Spheres on a plane: no triangles; no normals buffer.
    let r = report(builtin::spheres());
    assert!(!r.specialization.triangles && r.specialization.spheres && r.specialization.planes);
    assert_eq!(
        r.buffers_left_out,
        [&["prim normals", "instances", "area lights"], NO_MAPS].concat()
    );
    // A textured glTF model: its UVs, records and images are uploaded; it has neither
    // vertex colours nor normal maps, so those stay out.
    let root = ashray::sample_models::path("gltf");
    let boxed = ashray::scene::gltf::load(
        &root.join("BoxTextured/glTF-Binary/BoxTextured.glb"),
        &Default::default(),
    )
    .unwrap()
    .scene;
    let r = report(boxed);
    assert_eq!(
        r.buffers_left_out,
        [
            "planes",
            "instances",
            "area lights",
            "vertex colours",
            "tangents"
        ]
    );
    let sp = r.specialization;
    assert!(sp.material_maps && !sp.normal_maps && !sp.alpha_mask && !sp.vertex_colors);
    assert_eq!((sp.textures, sp.samplers), (1, 1));
    // Depth 0 compiles the reflection code and the stack out even with mirrors and glass.
    let flat = FlatScene::from_scene(&builtin::cornell()).unwrap();
    let s0 = RenderSettings { max_depth: 0, ..s };
    let sp = gpu.specialization(&flat, &s0);
    assert!(!sp.metal && !sp.glass && sp.stack_size == 0 && sp.coat);
    // Several samples per pixel need the jitter.
    assert!(
        gpu.specialization(&flat, &RenderSettings { spp: 4, ..s })
            .jitter
    );
    drop(gpu);
    assert_clean(&messages);
}

/// The set-1 buffers and images a scene without material maps leaves out.
const NO_MAPS: &[&str] = &[
    "texture coordinates",
    "vertex colours",
    "tangents",
    "material maps",
    "texture info",
    "textures",
];

#[test]
fn feature_detection_is_exact_on_gltf_files() {
    use ashray::scene::features::SceneFeatures;
    use ashray::scene::gltf::{load, GltfOptions};
    let root = ashray::sample_models::path("gltf");
    let detect = |rel: &str| {
        let scene = load(&root.join(rel), &GltfOptions::default())
            .unwrap()
            .scene;
        SceneFeatures::detect(&scene)
    };
    // Expectations read off each file (materials, lights) through the mapping of
    // docs/gltf.md; files without lights get one headlight (a point light).
    // glTF materials are single-sided unless doubleSided: back faces are culled.
    let mesh = SceneFeatures {
        triangles: true,
        vertex_normals: true,
        point_lights: 1,
        back_face_culling: true,
        ..Default::default()
    };
    // glTF's BRDF: GGX with Schlick Fresnel.
    let gltf_brdf = SceneFeatures {
        ggx: true,
        fresnel_schlick: true,
        ..mesh
    };
    // One red dielectric, roughness 1: Lambert + the F0 = 0.04 lobe, no reflection ray.
    assert_eq!(
        detect("Box/glTF-Binary/Box.glb"),
        SceneFeatures {
            lambert: true,
            ..gltf_brdf
        }
    );
    // Two unlit materials: emission only, and no light (unlit colour lights nothing).
    assert_eq!(
        detect("UnlitTest/glTF-Binary/UnlitTest.glb"),
        SceneFeatures {
            emission: true,
            ..mesh
        }
    );
    // Transmissive spheres (glass), a cloth backdrop (Lambert), labels with an emissive
    // texture (shown, not sampled as lights) and alpha-masked glass panels: 8 textures.
    assert_eq!(
        detect("TransmissionTest/glTF-Binary/TransmissionTest.glb"),
        SceneFeatures {
            glass: true,
            lambert: true,
            fresnel_dielectric: true, // the glass's GGX highlight
            emission: true,
            material_maps: true,
            textures: 8,
            samplers: 1,
            alpha_mask: true,
            ..gltf_brdf
        }
    );
    // No material at all: glTF's default (metallic 1, roughness 1): a broad lobe only
    // (no diffuse part);
    // two nodes share the one mesh, so it is instanced.
    assert!(
        detect("SimpleInstancing/glTF-Binary/SimpleInstancing.glb").instances,
        "EXT_mesh_gpu_instancing"
    );
    assert_eq!(
        detect("SimpleMeshes/glTF/SimpleMeshes.gltf"),
        SceneFeatures {
            instances: true,
            ..gltf_brdf
        }
    );
    // A grid of metallic and dielectric spheres of every roughness: smooth ones get
    // Fresnel-weighted mirror rays, the dielectrics a diffuse part.
    assert_eq!(
        detect("MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"),
        SceneFeatures {
            metal: true,
            lambert: true,
            ..gltf_brdf
        }
    );
    // Textures: one base-colour image; the helmet's five maps (base colour, metallic-
    // roughness, normal, emissive; occlusion is not read) under one sampler, a normal
    // map and an emissive texture (visible, not a light); cut-outs; vertex colours.
    assert_eq!(
        detect("BoxTextured/glTF-Binary/BoxTextured.glb"),
        SceneFeatures {
            lambert: true,
            material_maps: true,
            textures: 1,
            samplers: 1,
            ..gltf_brdf
        }
    );
    let helmet = detect("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
    assert_eq!(
        (
            helmet.textures,
            helmet.samplers,
            helmet.normal_maps,
            helmet.emission,
            helmet.area_lights
        ),
        (4, 1, true, true, false)
    );
    assert!(detect("AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb").alpha_mask);
    let colours = detect("VertexColorTest/glTF-Binary/VertexColorTest.glb");
    assert!(colours.vertex_colors && colours.material_maps && !colours.alpha_mask);
    // Five point lights from KHR_lights_punctual, so no headlight.
    let lamp = detect("LightsPunctualLamp/glTF/LightsPunctualLamp.gltf");
    assert_eq!((lamp.point_lights, lamp.directional_lights), (5, 0));
}

/// The host's specialization constants are the shader's: every `SpecId` in trace.comp
/// gets a value from `Specialization::constants` and every value lands on one, and the
/// texture sites' sampler constants are `SAMPLER_OF_TEXTURE_k` at
/// `SAMPLER_OF_TEXTURE_ID + k`, for exactly as many sites as `TRACE_MODULES` says of
/// each build of trace.comp (`TEXTURE_SITES` in trace.spv). The smaller builds declare
/// fewer; the host sets every site anyway (Vulkan ignores a map entry for an id the
/// module does not declare). texels.comp, whose one texture_lookup has a sampling
/// instruction per site, says the same.
#[test]
fn the_hosts_constant_ids_are_the_shaders() {
    use ashray::render::gpu::{GROUP, RAYS_SPV, TEXELS_SPV, TRACE_MODULES, TRACE_SPV};
    use ashray::render::specialize::{SAMPLER_OF_TEXTURE_ID, TEXTURE_SITES};
    use std::collections::{BTreeMap, BTreeSet};
    // SpecId → name, and the number of explicit-LOD samplings.
    let reflect = |spv: &[u8]| {
        let module = spirv::Module::new(spv);
        let names = module.names();
        let by_id: BTreeMap<u32, String> = module
            .decorations(spirv::DECORATION_SPEC_ID)
            .into_iter()
            .map(|(target, id)| (id, names.get(&target).cloned().unwrap_or_default()))
            .collect();
        let samples = module
            .instructions()
            .filter(|ins| ins.op == spirv::OP_IMAGE_SAMPLE_EXPLICIT_LOD)
            .count();
        (by_id, samples)
    };
    // The sites of a module: SAMPLER_OF_TEXTURE_0, 1, … at consecutive ids, no others.
    let sites = |ids: &BTreeMap<u32, String>| {
        let mut k = 0;
        while ids.get(&(SAMPLER_OF_TEXTURE_ID + k)) == Some(&format!("SAMPLER_OF_TEXTURE_{k}")) {
            k += 1;
        }
        let named = ids
            .values()
            .filter(|n| n.starts_with("SAMPLER_OF_TEXTURE_"));
        assert_eq!(
            named.count(),
            k as usize,
            "sites numbered 0, 1, … in order: {ids:?}"
        );
        k as usize
    };
    let host: Vec<u32> = Specialization::full(&RenderSettings::default())
        .constants(GROUP)
        .iter()
        .map(|&(id, _)| id)
        .collect();
    let mut unique = host.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(
        unique.len(),
        host.len(),
        "a constant id set twice: {host:?}"
    );
    let (trace, _) = reflect(TRACE_SPV);
    let (rays, _) = reflect(RAYS_SPV);
    // SPAWN_QUERIES is a property of rays.comp's ray sets, which trace.comp never reads.
    let rays_only: Vec<u32> = rays
        .iter()
        .filter(|(_, name)| *name == "SPAWN_QUERIES")
        .map(|(&id, _)| id)
        .collect();
    assert_eq!(rays_only.len(), 1, "rays.comp reads SPAWN_QUERIES");
    assert_eq!(
        trace
            .keys()
            .chain(&rays_only)
            .copied()
            .collect::<BTreeSet<_>>(),
        unique.iter().copied().collect::<BTreeSet<_>>(),
        "trace.comp's SpecIds (and rays.comp's SPAWN_QUERIES) against the host's constants"
    );
    assert_eq!(trace[&30], "TEXTURE_COUNT");
    assert_eq!(trace[&31], "SAMPLER_COUNT");
    assert_eq!(sites(&trace), TEXTURE_SITES, "texture sites of trace.spv");
    // The builds, fewest sites first, the last one trace.spv.
    assert!(TRACE_MODULES.windows(2).all(|w| w[0].0 < w[1].0));
    assert_eq!(TRACE_MODULES.last().unwrap(), &(TEXTURE_SITES, TRACE_SPV));
    for (n, spv) in TRACE_MODULES {
        let (ids, _) = reflect(spv);
        assert_eq!(sites(&ids), n, "texture sites of the {n}-site trace.comp");
        // Every other constant is trace.spv's.
        for (id, name) in &ids {
            assert_eq!(
                trace.get(id),
                Some(name),
                "{n}-site trace.comp: SpecId {id}"
            );
        }
        // And it has all of them, but for SAMPLER_COUNT in the 0-site build (which reads
        // no sampler, so the compiler drops the constant).
        let missing: Vec<&str> = trace
            .iter()
            .filter(|&(&id, _)| id < SAMPLER_OF_TEXTURE_ID && !ids.contains_key(&id))
            .map(|(_, name)| name.as_str())
            .collect();
        let expected: &[&str] = if n == 0 { &["SAMPLER_COUNT"] } else { &[] };
        assert_eq!(missing, expected, "{n}-site trace.comp: constants it lacks");
    }
    // The query kernels declare a subset (whatever their code reaches).
    for (kernel, spv) in [("rays.spv", RAYS_SPV), ("texels.spv", TEXELS_SPV)] {
        let (ids, _) = reflect(spv);
        for (id, name) in ids.iter().filter(|(id, _)| !rays_only.contains(id)) {
            assert_eq!(trace.get(id), Some(name), "{kernel}: SpecId {id}");
        }
    }
    let (_, samples) = reflect(TEXELS_SPV);
    assert_eq!(samples, TEXTURE_SITES, "texels.comp: one sampling per site");
}

/// The renderer's builds of trace.comp (0, 16 and 128 texture sites) give the same
/// images: specialization leaves the same live code in each. An untextured scene, and
/// textured ones with one and with several samplers.
#[test]
fn every_build_of_trace_comp_gives_the_same_images() {
    let (ctx, messages) = validated_context();
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    let root = ashray::sample_models::path("gltf");
    let s = RenderSettings {
        width: 40,
        height: 30,
        spp: 1,
        max_depth: 2,
        ..Default::default()
    };
    let gltf = |rel: &str| {
        ashray::scene::gltf::load(&root.join(rel), &Default::default())
            .unwrap()
            .scene
    };
    for (name, scene) in [
        ("cornell", builtin::cornell()),
        (
            "BoxTextured",
            gltf("BoxTextured/glTF-Binary/BoxTextured.glb"),
        ),
        (
            "TextureSettingsTest",
            gltf("TextureSettingsTest/glTF-Binary/TextureSettingsTest.glb"),
        ),
    ] {
        let flat = FlatScene::from_scene(&scene).unwrap();
        gpu.fewest_texture_sites = true;
        let (a, _, _) = gpu.render(&flat, &s).unwrap();
        gpu.fewest_texture_sites = false;
        let (b, _, _) = gpu.render(&flat, &s).unwrap();
        if a.pixels != b.pixels {
            let dir = write_failure_images(&format!("texture-sites-{name}"), &a, &b);
            panic!(
                "{name}: the smallest build's image differs from trace.spv's ({})",
                dir.display()
            );
        }
    }
    drop(gpu);
    assert_clean(&messages);
}

/// The scene buffers read through texel views (what CPU devices such as lavapipe use)
/// and as storage buffers (what GPUs use) give the same images and the same hits: the
/// views are of the same bytes, fetched as integer texels, so every bit comes back as
/// stored. Scenes with triangles, spheres, planes and instances, in both BVH layouts,
/// rendered and traced as a ray set (`rays.comp`, which then reads the rays themselves
/// through a view too).
#[test]
fn texel_views_and_storage_buffers_give_the_same_images() {
    use ashray::bvh::BvhLayout;
    use ashray::gpu_types::QueryRay;
    let (ctx, messages) = validated_context();
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    let s = RenderSettings {
        width: 48,
        height: 36,
        spp: 2,
        max_depth: 3,
        ..Default::default()
    };
    for (name, scene) in [
        ("cornell", builtin::cornell()),
        ("spheres", builtin::spheres()),
        ("instances", builtin::instances_scene()),
        ("icosphere", builtin::icosphere_scene()),
    ] {
        for layout in [BvhLayout::Binary, BvhLayout::Wide] {
            let mut flat = FlatScene::from_scene(&scene).unwrap();
            flat.set_bvh(layout);
            // Camera rays through every pixel centre, as a ray set for rays.comp.
            let pc = ashray::render::frame_constants(&flat, &s).unwrap();
            let rays: Vec<QueryRay> = ashray::render::view_rays::view_rays(&flat, &pc).rays;
            let mut images = Vec::new();
            let mut hits = Vec::new();
            for texels in [true, false] {
                gpu.texel_fetch = texels;
                let spec = gpu.specialization(&flat, &s);
                // The setting must reach the pipeline, or this test compares a path
                // with itself.
                assert_eq!(
                    (spec.texel_nodes, spec.texel_prims, spec.texel_scene),
                    (texels, texels, texels),
                    "{name}"
                );
                images.push(gpu.render(&flat, &s).unwrap().0);
                hits.push(gpu.trace_rays(&flat, &rays).unwrap());
            }
            let tag = format!("{name} {layout:?}");
            if images[0].pixels != images[1].pixels {
                let dir =
                    write_failure_images(&format!("texel-views-{name}"), &images[0], &images[1]);
                panic!(
                    "{tag}: texel views and storage buffers differ ({})",
                    dir.display()
                );
            }
            assert!(
                bytemuck::cast_slice::<_, u8>(&hits[0]) == bytemuck::cast_slice::<_, u8>(&hits[1]),
                "{tag}: the ray set's hits differ"
            );
        }
    }
    drop(gpu);
    assert_clean(&messages);
}
