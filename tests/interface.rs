//! The shader interface table (src/interface_table.rs) against what the kernels were
//! compiled to. build.rs generates `shaders/lib/interface.glsl` from the table; these
//! tests check that every compiled module really declares what the table says (so no
//! binding or constant is declared by hand beside it), from the SPIR-V's `DescriptorSet`,
//! `Binding` and `SpecId` decorations and `OpName`s, and that the GLSL constants are the
//! Rust ones.
mod common;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use ashray::interface::{
    BindingDef, Descriptor, Shader, BINDINGS, FLOAT_CONSTANTS, SAMPLER_OF_TEXTURE_ID,
    TEXTURE_SITES, TEXTURE_SITE_BUILDS, UINT_CONSTANTS, WORKGROUP_SIZE_IDS,
};
use ashray::render::specialize::SPEC_CONSTANTS;
use common::spirv::{self, *};

/// What kind of descriptor a binding is, as the SPIR-V says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Storage,
    Uniform,
    TexelBuffer,
    SampledImages,
    Samplers,
}

fn kind(d: &Descriptor) -> Kind {
    match d {
        Descriptor::Storage { .. } => Kind::Storage,
        Descriptor::TexelBuffer => Kind::TexelBuffer,
        Descriptor::SampledImages { .. } => Kind::SampledImages,
        Descriptor::Samplers { .. } => Kind::Samplers,
    }
}

/// One binding a module declares: (set, binding) → (name, kind).
type Declared = BTreeMap<(u32, u32), (String, Kind)>;

/// The descriptor bindings of a module. A block's name is its type's (the variable of
/// an anonymous block has none); an array's is the variable's.
fn declared_bindings(spv: &[u8]) -> Declared {
    const DECORATION_BUFFER_BLOCK: u32 = 3;
    let module = Module::new(spv);
    let names = module.names();
    let sets = module.decorations(DECORATION_DESCRIPTOR_SET);
    let bindings = module.decorations(DECORATION_BINDING);
    let buffer_blocks = module.decorations(DECORATION_BUFFER_BLOCK);
    let mut pointers = HashMap::new(); // pointer type → (storage class, pointee)
    let mut arrays = HashMap::new(); // array type → element type
    const DIM_BUFFER: u32 = 5;
    let mut images = BTreeSet::new();
    let mut texel_buffers = BTreeSet::new();
    let mut samplers = BTreeSet::new();
    let mut variables = HashMap::new(); // variable → its pointer type
    for ins in module.instructions() {
        let w = ins.words;
        match ins.op {
            OP_TYPE_POINTER => {
                pointers.insert(w[1], (w[2], w[3]));
            }
            OP_TYPE_ARRAY | OP_TYPE_RUNTIME_ARRAY => {
                arrays.insert(w[1], w[2]);
            }
            // OpTypeImage: result, sampled type, dimensionality, …
            OP_TYPE_IMAGE if w[3] == DIM_BUFFER => {
                texel_buffers.insert(w[1]);
            }
            OP_TYPE_IMAGE => {
                images.insert(w[1]);
            }
            OP_TYPE_SAMPLER => {
                samplers.insert(w[1]);
            }
            OP_VARIABLE => {
                variables.insert(w[2], w[1]);
            }
            _ => {}
        }
    }
    let mut out = Declared::new();
    for (var, &binding) in &bindings {
        let set = sets[var];
        let (class, pointee) = pointers[&variables[var]];
        let element = arrays.get(&pointee).copied().unwrap_or(pointee);
        let kind = match class {
            STORAGE_CLASS_STORAGE_BUFFER => Kind::Storage,
            // SPIR-V before 1.3 put storage blocks in Uniform, marked BufferBlock.
            STORAGE_CLASS_UNIFORM if buffer_blocks.contains_key(&pointee) => Kind::Storage,
            STORAGE_CLASS_UNIFORM => Kind::Uniform,
            STORAGE_CLASS_UNIFORM_CONSTANT if texel_buffers.contains(&element) => Kind::TexelBuffer,
            STORAGE_CLASS_UNIFORM_CONSTANT if images.contains(&element) => Kind::SampledImages,
            STORAGE_CLASS_UNIFORM_CONSTANT if samplers.contains(&element) => Kind::Samplers,
            other => panic!("binding {set}.{binding}: storage class {other}"),
        };
        let name = match names.get(var).map(String::as_str) {
            Some(n) if !n.is_empty() => n.to_string(),
            _ => names.get(&pointee).cloned().unwrap_or_default(),
        };
        out.insert((set, binding), (name, kind));
    }
    out
}

/// Where `declared` (a module of `kernel`) differs from `table`, in words.
fn binding_mismatches(kernel: Shader, declared: &Declared, table: &[BindingDef]) -> Vec<String> {
    let rows: HashMap<(u32, u32), &BindingDef> = table
        .iter()
        .filter(|b| b.kernels.contains(&kernel))
        .map(|b| ((b.set, b.binding), b))
        .collect();
    let mut out = Vec::new();
    for (&(set, binding), (name, k)) in declared {
        match rows.get(&(set, binding)) {
            None => out.push(format!("{set}.{binding} {name}: not in the table")),
            Some(row) if (row.name, kind(&row.descriptor)) != (name.as_str(), *k) => {
                out.push(format!(
                    "{set}.{binding}: declared {name} ({k:?}), the table says {} ({:?})",
                    row.name,
                    kind(&row.descriptor)
                ))
            }
            Some(_) => {}
        }
    }
    out
}

/// The compiled modules build.rs wrote: (file stem, SPIR-V).
fn modules() -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<_> = std::fs::read_dir(env!("OUT_DIR"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|x| x.to_str()) == Some("spv"))
        .map(|p| {
            let stem = p.file_stem().unwrap().to_str().unwrap().to_string();
            (stem, std::fs::read(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

/// The table's kernel a module was built from (trace, trace_16_sites, … → trace), or
/// `None` for a test probe (a module named `*probe*`, with bindings of its own) and for
/// the learner's example (`examples/minimal_compute.comp`, which deliberately uses
/// nothing of the renderer's).
fn kernel_of(stem: &str) -> Option<Shader> {
    if stem.contains("probe") || stem == "minimal_compute" {
        return None;
    }
    let kernel = Shader::ALL
        .into_iter()
        .find(|k| stem == k.name() || stem.starts_with(&format!("{}_", k.name())));
    Some(kernel.unwrap_or_else(|| {
        panic!("{stem}.spv is neither a kernel of the interface table, a *probe* nor the example")
    }))
}

#[test]
fn every_kernel_declares_the_tables_bindings() {
    let mut seen: HashMap<Shader, BTreeSet<(u32, u32)>> = HashMap::new();
    let mut checked = 0;
    for (stem, spv) in modules() {
        let Some(kernel) = kernel_of(&stem) else {
            continue;
        };
        let declared = declared_bindings(&spv);
        let wrong = binding_mismatches(kernel, &declared, BINDINGS);
        assert!(wrong.is_empty(), "{stem}.spv:\n{}", wrong.join("\n"));
        seen.entry(kernel).or_default().extend(declared.keys());
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} kernels found in OUT_DIR");
    // And no row of the table is stale: some build of one of its kernels declares it
    // (the compiler drops what a module never reads: the query kernels declare few of
    // the scene's bindings, the 0-site trace.comp no images).
    for b in BINDINGS {
        assert!(
            b.kernels
                .iter()
                .any(|k| seen.get(k).is_some_and(|s| s.contains(&(b.set, b.binding)))),
            "{}.{} {}: declared by none of {:?}",
            b.set,
            b.binding,
            b.name,
            b.kernels
        );
    }
}

#[test]
fn the_binding_check_fails_on_a_wrong_table() {
    let (_, spv) = modules().into_iter().find(|m| m.0 == "trace").unwrap();
    let declared = declared_bindings(&spv);
    assert!(binding_mismatches(Shader::Trace, &declared, BINDINGS).is_empty());
    // The instances moved to another binding, the texel views swapped for storage
    // buffers, a block renamed: each is caught.
    let moved: Vec<BindingDef> = BINDINGS
        .iter()
        .map(|b| match b.name {
            "Instances" => BindingDef { binding: 14, ..*b },
            _ => *b,
        })
        .collect();
    let storage: Vec<BindingDef> = BINDINGS
        .iter()
        .map(|b| match b.descriptor {
            Descriptor::TexelBuffer => BindingDef {
                descriptor: Descriptor::Storage {
                    access: ashray::interface::Access::ReadOnly,
                    members: "vec4 rows[]",
                },
                ..*b
            },
            _ => *b,
        })
        .collect();
    let renamed: Vec<BindingDef> = BINDINGS
        .iter()
        .map(|b| match b.name {
            "Lights" => BindingDef {
                name: "Light",
                ..*b
            },
            _ => *b,
        })
        .collect();
    for (what, table) in [("moved", moved), ("storage", storage), ("renamed", renamed)] {
        let wrong = binding_mismatches(Shader::Trace, &declared, &table);
        assert!(!wrong.is_empty(), "a {what} binding passed the check");
    }
}

#[test]
fn every_kernel_declares_the_tables_spec_constants() {
    let table: BTreeMap<u32, &str> = SPEC_CONSTANTS.iter().map(|c| (c.0, c.1)).collect();
    let mut seen = BTreeSet::new();
    for (stem, spv) in modules() {
        let Some(kernel) = kernel_of(&stem) else {
            continue;
        };
        let module = Module::new(&spv);
        let names = module.names();
        for (target, id) in module.decorations(DECORATION_SPEC_ID) {
            let name = names.get(&target).map_or("", String::as_str);
            if WORKGROUP_SIZE_IDS.contains(&id) {
                continue;
            }
            match id.checked_sub(SAMPLER_OF_TEXTURE_ID) {
                Some(k) => assert_eq!(name, format!("SAMPLER_OF_TEXTURE_{k}"), "{stem}.spv"),
                None => assert_eq!(Some(&name), table.get(&id), "{stem}.spv: SpecId {id}"),
            }
            if kernel == Shader::Trace || table.get(&id) == Some(&"SPAWN_QUERIES") {
                seen.insert(id);
            }
        }
    }
    // trace.comp reads every constant of the table but SPAWN_QUERIES, a property of the
    // ray sets of rays.comp, which reads it.
    let ids: BTreeSet<u32> = table.keys().copied().collect();
    assert!(
        seen.is_superset(&ids),
        "constants no kernel reads (trace.comp all but SPAWN_QUERIES, rays.comp that): {:?}",
        ids.difference(&seen)
    );
}

fn shader_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders")
}

/// Each `const TYPE NAME = VALUE;` and `#define NAME VALUE` of a GLSL file, comments
/// left out: (name, value as written).
fn glsl_constants(path: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in std::fs::read_to_string(path).unwrap().lines() {
        let code = line.split("//").next().unwrap().trim();
        // `layout(constant_id = N) const …` is a specialization constant: skip the layout.
        let code = code.strip_prefix("layout(").map_or(code, |c| {
            c.split_once(')').map_or("", |(_, rest)| rest.trim())
        });
        let words: Vec<&str> = code.split_whitespace().collect();
        match words.as_slice() {
            ["const", _ty, name, "=", value @ ..] => out.push((
                name.to_string(),
                value.join(" ").trim_end_matches(';').to_string(),
            )),
            ["#define", name, value @ ..] if !name.contains('(') => {
                out.push((name.to_string(), value.join(" ")))
            }
            _ => {}
        }
    }
    out
}

#[test]
fn the_glsl_constants_are_the_rust_ones() {
    let generated = glsl_constants(&shader_dir().join("lib/interface.glsl"));
    let value = |name: &str| {
        let found: Vec<&String> = generated
            .iter()
            .filter(|c| c.0 == name)
            .map(|c| &c.1)
            .collect();
        assert_eq!(found.len(), 1, "{name} in lib/interface.glsl: {found:?}");
        found[0].clone()
    };
    for (name, v) in UINT_CONSTANTS {
        assert_eq!(value(name), format!("{v}u"), "{name}");
    }
    for (name, v) in FLOAT_CONSTANTS {
        let glsl: f32 = value(name).parse().unwrap();
        assert_eq!(glsl.to_bits(), v.to_bits(), "{name}");
    }
    for (id, name, _) in SPEC_CONSTANTS {
        assert!(
            generated.iter().any(|c| c.0 == *name),
            "spec constant {id} {name} in lib/interface.glsl"
        );
    }
    assert_eq!(
        value("SAMPLER_OF_TEXTURE_ID"),
        SAMPLER_OF_TEXTURE_ID.to_string()
    );
    assert_eq!(value("TEXTURE_SITES"), TEXTURE_SITES.to_string());
    // glslang read the float literals to the same bits: each is an OpConstant of
    // trace.comp (all of them are used there).
    let (_, spv) = modules().into_iter().find(|m| m.0 == "trace").unwrap();
    let floats: BTreeSet<u32> = Module::new(&spv)
        .instructions()
        .filter(|ins| ins.op == spirv::OP_CONSTANT && ins.words.len() == 4)
        .map(|ins| ins.words[3])
        .collect();
    for (name, v) in FLOAT_CONSTANTS {
        assert!(
            floats.contains(&v.to_bits()),
            "{name} = {v:e} not in trace.spv"
        );
    }
}

/// No other shader source defines a constant of the table: a second definition would
/// be a copy kept by hand (or a compile error, at best).
#[test]
fn no_shader_source_redefines_a_table_constant() {
    let table: BTreeSet<&str> = UINT_CONSTANTS
        .iter()
        .map(|c| c.0)
        .chain(FLOAT_CONSTANTS.iter().map(|c| c.0))
        .chain(SPEC_CONSTANTS.iter().map(|c| c.1))
        .chain(["SAMPLER_OF_TEXTURE_ID", "TEXTURE_SITES"])
        .collect();
    let mut files = Vec::new();
    for dir in [shader_dir(), shader_dir().join("lib")] {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let ext = p.extension().and_then(|x| x.to_str());
            if matches!(ext, Some("comp" | "glsl")) && !p.ends_with("lib/interface.glsl") {
                files.push(p);
            }
        }
    }
    assert!(files.len() > 10, "{files:?}");
    for p in files {
        for (name, _) in glsl_constants(&p) {
            assert!(
                !table.contains(name.as_str()),
                "{} defines {name}, which src/interface_table.rs defines",
                p.display()
            );
        }
    }
}

/// The builds of trace.comp are the table's texture-site builds, in its order, the
/// default (trace.spv) the largest; build.rs compiled one module for each.
/// (tests/specialize.rs counts each module's sites in its SPIR-V.)
#[test]
fn trace_modules_are_the_tables_texture_site_builds() {
    use ashray::render::gpu::{TRACE_MODULES, TRACE_SPV};
    let sites: Vec<usize> = TRACE_MODULES.iter().map(|m| m.0).collect();
    assert_eq!(sites, TEXTURE_SITE_BUILDS);
    assert_eq!(TEXTURE_SITES, *TEXTURE_SITE_BUILDS.iter().max().unwrap());
    assert_eq!(TRACE_MODULES.last().unwrap().1, TRACE_SPV);
    let stems: BTreeSet<String> = modules().into_iter().map(|m| m.0).collect();
    for n in TEXTURE_SITE_BUILDS
        .into_iter()
        .filter(|&n| n != TEXTURE_SITES)
    {
        assert!(
            stems.contains(&format!("trace_{n}_sites")),
            "trace_{n}_sites.spv"
        );
    }
}

/// Every scene feature of the table is described once, under a name of its own: a
/// row's name is what `ashray info` and `--explain` print.
#[test]
fn every_scene_feature_is_described_once() {
    use ashray::scene::features::SceneFeatures;
    let fields = match serde_json::to_value(SceneFeatures::all()).unwrap() {
        serde_json::Value::Object(map) => map.len(),
        other => panic!("{other}"),
    };
    for f in [SceneFeatures::all(), SceneFeatures::default()] {
        let (present, absent) = f.describe();
        let mut names: Vec<String> = present.iter().chain(&absent).cloned().collect();
        assert_eq!(names.len(), fields, "{names:?}");
        // Counts are shown after the name: compare the names alone.
        for n in &mut names {
            if let Some((name, _)) = n.split_once(" (") {
                if n.ends_with(')') && n[name.len() + 2..n.len() - 1].parse::<u32>().is_ok() {
                    *n = name.to_string();
                }
            }
        }
        names.sort();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n, "a name described twice");
    }
    let (present, _) = SceneFeatures::all().describe();
    assert!(
        present.contains(&"point lights (1)".to_string()),
        "{present:?}"
    );
    assert!(present.contains(&"glass (refraction)".to_string()));
}
