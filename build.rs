//! Compiles every `shaders/*.comp` GLSL compute shader to SPIR-V with shaderc (glslang).
//!
//! `#include "lib/foo.glsl"` resolves against `shaders/`, so the shared GLSL library in
//! `shaders/lib/` is written once and included by every kernel. The SPIR-V lands in
//! `$OUT_DIR/<name>.spv`; `src/render/gpu.rs` (TRACE_SPV) and `tests/layout.rs` embed it with `include_bytes!`.
//!
//! trace.comp is also compiled with fewer texture sites than the default 128, one
//! module per entry of `TEXTURE_SITE_BUILDS` (0 and 16: `trace_0_sites.spv`,
//! `trace_16_sites.spv`), which the driver parses faster; the renderer takes the
//! smallest that has a site for each of the scene's textures (see the texture sites in
//! `shaders/lib/textures.glsl`). `$OUT_DIR/trace_modules.rs` lists them for
//! `src/render/gpu.rs` (TRACE_MODULES).
//!
//! Before compiling, it writes `shaders/lib/interface.glsl` from the tables of
//! `src/interface_table.rs` (the shared constants, the specialization constants, the
//! texture sites and the descriptor bindings), so that the host and the shaders read
//! one definition. The file is kept in the repository for readers, and rewritten only
//! when the tables change.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

// The host's half of the table (the scene features, the helpers) is unused here.
#[allow(dead_code, unused_imports, unused_macros)]
mod interface {
    include!("src/interface_table.rs");
}
use interface::{
    Access, Descriptor, Shader, BINDINGS, FLOAT_CONSTANTS, TEXTURE_SITES, TEXTURE_SITE_BUILDS,
    UINT_CONSTANTS,
};

/// One row of `spec_constants!`, as the GLSL generator needs it.
struct SpecRow {
    id: u32,
    glsl: &'static str,
    ty: &'static str,
    default: &'static str,
    doc: Vec<&'static str>,
}

macro_rules! spec_rows {
    ($($(#[doc = $doc:literal])* $id:literal $field:ident : $ty:ident = $default:literal,
       $glsl:ident, $left_out:literal;)*) => {
        vec![$(SpecRow {
            id: $id,
            glsl: stringify!($glsl),
            ty: stringify!($ty),
            default: stringify!($default),
            doc: vec![$($doc),*],
        }),*]
    };
}

macro_rules! probe_rows {
    ($($variant:ident = $n:literal, $glsl:ident;)*) => {
        [$((stringify!($glsl), $n)),*]
    };
}

fn main() {
    let shader_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("shaders");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    println!("cargo:rerun-if-changed=shaders");
    println!("cargo:rerun-if-changed=src/interface_table.rs");
    let interface = shader_dir.join("lib/interface.glsl");
    let glsl = interface_glsl();
    // Rewritten only when it changes: a write would make cargo run this script again.
    if std::fs::read_to_string(&interface).ok().as_deref() != Some(glsl.as_str()) {
        write(&interface, glsl.as_bytes());
    }

    let compiler = shaderc::Compiler::new().expect("shaderc: could not create a compiler");
    let mut failed = Vec::new();
    for entry in std::fs::read_dir(&shader_dir).expect("shaders/ is missing") {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("comp") {
            continue;
        }
        println!("cargo:rerun-if-changed={}", path.display());
        let source = std::fs::read_to_string(&path).unwrap();
        let file_name = path.file_name().unwrap().to_str().unwrap();
        let stem = path.file_stem().unwrap().to_str().unwrap();
        // Each module compiled from this file: its output name and macro definitions.
        let mut modules: Vec<(String, Vec<(&str, String)>)> = vec![(stem.to_string(), vec![])];
        if stem == "trace" {
            for sites in TEXTURE_SITE_BUILDS
                .into_iter()
                .filter(|&n| n != TEXTURE_SITES)
            {
                let define = ("TEXTURE_SITES", sites.to_string());
                modules.push((format!("trace_{sites}_sites"), vec![define]));
            }
        }
        for (out_stem, defines) in modules {
            match compile(&compiler, &shader_dir, &source, file_name, &defines) {
                Ok(spv) => write(&out_dir.join(format!("{out_stem}.spv")), &spv),
                Err(e) => failed.push(format!("{out_stem} ({file_name}):\n{e}")),
            }
        }
    }
    for lib in std::fs::read_dir(shader_dir.join("lib")).unwrap() {
        println!("cargo:rerun-if-changed={}", lib.unwrap().path().display());
    }
    // The teaching example's own shader (examples/minimal_compute.rs embeds it).
    let example = shader_dir.join("../examples/minimal_compute.comp");
    println!("cargo:rerun-if-changed={}", example.display());
    let source = std::fs::read_to_string(&example).unwrap();
    match compile(&compiler, &shader_dir, &source, "minimal_compute.comp", &[]) {
        Ok(spv) => write(&out_dir.join("minimal_compute.spv"), &spv),
        Err(e) => failed.push(format!(
            "minimal_compute (examples/minimal_compute.comp):\n{e}"
        )),
    }
    if !failed.is_empty() {
        panic!("shader compilation failed:\n{}", failed.join("\n"));
    }
    write(
        &out_dir.join("trace_modules.rs"),
        trace_modules(&out_dir).as_bytes(),
    );
}

/// `TRACE_MODULES`: each build of trace.comp by its number of texture sites, in the
/// order of `TEXTURE_SITE_BUILDS` (fewest first), embedded with `include_bytes!` (the
/// default build as `TRACE_SPV`, defined where this is included).
fn trace_modules(out_dir: &Path) -> String {
    let mut r = String::new();
    writeln!(
        r,
        "/// trace.comp's builds by their number of texture sites, fewest first (build.rs)."
    )
    .unwrap();
    writeln!(
        r,
        "pub const TRACE_MODULES: [(usize, &[u8]); {}] = [",
        TEXTURE_SITE_BUILDS.len()
    )
    .unwrap();
    for sites in TEXTURE_SITE_BUILDS {
        // The default build is TRACE_SPV, which the includer embeds already.
        let bytes = match sites == TEXTURE_SITES {
            true => "TRACE_SPV".to_string(),
            false => {
                let path = out_dir.join(format!("trace_{sites}_sites.spv"));
                format!("include_bytes!({:?})", path.display().to_string())
            }
        };
        writeln!(r, "    ({sites}, {bytes}),").unwrap();
    }
    writeln!(r, "];").unwrap();
    r
}

/// Compiles one GLSL compute shader to SPIR-V, with `defines` as `#define NAME VALUE`.
fn compile(
    compiler: &shaderc::Compiler,
    shader_dir: &Path,
    source: &str,
    file_name: &str,
    defines: &[(&str, String)],
) -> Result<Vec<u8>, String> {
    let mut options = shaderc::CompileOptions::new().unwrap();
    options.set_target_env(
        shaderc::TargetEnv::Vulkan,
        shaderc::EnvVersion::Vulkan1_1 as u32,
    );
    options.set_source_language(shaderc::SourceLanguage::GLSL);
    options.set_optimization_level(shaderc::OptimizationLevel::Performance);
    // Keep names (OpName/OpMemberName): the struct-layout test reads them back.
    options.set_generate_debug_info();
    options.set_warnings_as_errors();
    for (name, value) in defines {
        options.add_macro_definition(name, Some(value));
    }
    let dir = shader_dir.to_path_buf();
    options.set_include_callback(move |name, _kind, _from, _depth| {
        let p = dir.join(name);
        let content = std::fs::read_to_string(&p)
            .map_err(|e| format!("cannot include {}: {e}", p.display()))?;
        Ok(shaderc::ResolvedInclude {
            resolved_name: p.display().to_string(),
            content,
        })
    });
    compiler
        .compile_into_spirv(
            source,
            shaderc::ShaderKind::Compute,
            file_name,
            "main",
            Some(&options),
        )
        .map(|artifact| artifact.as_binary_u8().to_vec())
        .map_err(|e| e.to_string())
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

/// The texture sites of `texture_lookup` (shaders/lib/textures.glsl):
/// `FOR_EACH_TEXTURE_SITE(X)` expands `X(k)` for each literal k below `TEXTURE_SITES`,
/// which a build of trace.comp defines (one of `TEXTURE_SITE_BUILDS`; the most by
/// default). Listed one by one: glslang cannot glue numbers from digits with `##`.
fn texture_sites_glsl(w: &mut String) {
    let builds: Vec<String> = TEXTURE_SITE_BUILDS.iter().map(|n| n.to_string()).collect();
    writeln!(
        w,
        "\n// Texture sites (lib/textures.glsl): FOR_EACH_TEXTURE_SITE(X) expands X(k) for each k"
    )
    .unwrap();
    writeln!(
        w,
        "// below TEXTURE_SITES, which build.rs defines for each build of trace.comp."
    )
    .unwrap();
    writeln!(
        w,
        "#ifndef TEXTURE_SITES\n#define TEXTURE_SITES {TEXTURE_SITES}\n#endif"
    )
    .unwrap();
    for (i, sites) in TEXTURE_SITE_BUILDS.into_iter().enumerate() {
        let keyword = if i == 0 { "#if" } else { "#elif" };
        writeln!(w, "{keyword} TEXTURE_SITES == {sites}").unwrap();
        write!(w, "#define FOR_EACH_TEXTURE_SITE(X)").unwrap();
        for k in 0..sites {
            // Ten sites a line.
            if k % 10 == 0 {
                write!(w, " \\\n   ").unwrap();
            }
            write!(w, " X({k})").unwrap();
        }
        writeln!(w).unwrap();
    }
    writeln!(
        w,
        "#else\n#error \"TEXTURE_SITES must be one of {}\"\n#endif",
        builds.join(", ")
    )
    .unwrap();
}

/// `shaders/lib/interface.glsl`: the tables of `src/interface_table.rs` in GLSL.
fn interface_glsl() -> String {
    let mut g = String::new();
    let w = &mut g;
    let comment = |w: &mut String, doc: &[&str]| {
        for line in doc {
            writeln!(w, "//{line}").unwrap();
        }
    };
    writeln!(
        w,
        "// Generated by build.rs from src/interface_table.rs: edit the tables there, not"
    )
    .unwrap();
    writeln!(
        w,
        "// this file. What the host and every kernel agree on: the shared constants, the"
    )
    .unwrap();
    writeln!(
        w,
        "// specialization constants and the descriptor bindings (tests/interface.rs checks"
    )
    .unwrap();
    writeln!(
        w,
        "// the compiled kernels against the tables). A kernel defines KERNEL_<NAME> before"
    )
    .unwrap();
    writeln!(
        w,
        "// including it, to get its bindings; a probe that defines none gets no bindings."
    )
    .unwrap();
    writeln!(w, "#ifndef INTERFACE_GLSL\n#define INTERFACE_GLSL\n").unwrap();

    writeln!(
        w,
        "// Constants shared with the host (src/gpu_types.rs re-exports them)."
    )
    .unwrap();
    for (name, value) in UINT_CONSTANTS {
        writeln!(w, "const uint {name} = {value}u;").unwrap();
    }
    for (name, value) in FLOAT_CONSTANTS {
        // `{:e}` is the shortest text that reads back to the same f32.
        writeln!(w, "const float {name} = {value:e};").unwrap();
    }

    writeln!(
        w,
        "\n// Specialization constants: the host (src/render/specialize.rs) sets them from the"
    )
    .unwrap();
    writeln!(
        w,
        "// scene, so the driver compiles out what it does not use. The defaults are the"
    )
    .unwrap();
    writeln!(w, "// \"full\" pipeline, correct for any scene.").unwrap();
    for row in interface::spec_constants!(spec_rows) {
        comment(w, &row.doc);
        let (ty, default) = match row.ty {
            "bool" => ("bool", row.default.to_string()),
            _ => ("uint", format!("{}u", row.default)),
        };
        writeln!(
            w,
            "layout(constant_id = {}) const {ty} {} = {default};",
            row.id, row.glsl
        )
        .unwrap();
    }
    writeln!(
        w,
        "// The sampler of texture k is constant SAMPLER_OF_TEXTURE_ID + k (lib/textures.glsl)."
    )
    .unwrap();
    writeln!(
        w,
        "#define SAMPLER_OF_TEXTURE_ID {}",
        interface::SAMPLER_OF_TEXTURE_ID
    )
    .unwrap();
    texture_sites_glsl(w);

    writeln!(
        w,
        "\n// The structs the bindings and the push constants are made of."
    )
    .unwrap();
    writeln!(w, "#include \"lib/types.glsl\"").unwrap();

    let guard = |kernels: &[Shader]| {
        let names: Vec<String> = kernels
            .iter()
            .map(|k| format!("defined({})", k.macro_name()))
            .collect();
        format!("#if {}", names.join(" || "))
    };
    let [x, y] = interface::WORKGROUP_SIZE_IDS;
    writeln!(
        w,
        "\n// The workgroup size, specialised on the host (render::gpu::GROUP: 8x8 = 64"
    )
    .unwrap();
    writeln!(
        w,
        "// invocations by default, a multiple of every common subgroup size)."
    )
    .unwrap();
    writeln!(w, "{}", guard(&Shader::ALL)).unwrap();
    writeln!(
        w,
        "layout(local_size_x_id = {x}, local_size_y_id = {y}, local_size_z = 1) in;\n#endif"
    )
    .unwrap();

    writeln!(
        w,
        "\n// Descriptor bindings (render::gpu binds each as src/interface_table.rs says)."
    )
    .unwrap();
    let mut open: Option<&[Shader]> = None;
    for b in BINDINGS {
        if open != Some(b.kernels) {
            if open.is_some() {
                writeln!(w, "#endif").unwrap();
            }
            writeln!(w, "{}", guard(b.kernels)).unwrap();
            open = Some(b.kernels);
        }
        let (set, binding, name) = (b.set, b.binding, b.name);
        let decl = match b.descriptor {
            Descriptor::Storage { access, members } => {
                let access = match access {
                    Access::ReadOnly => "readonly ",
                    Access::WriteOnly => "writeonly ",
                    Access::ReadWrite => "",
                };
                format!("layout(std430, set = {set}, binding = {binding}) {access}buffer {name} {{ {members}; }};")
            }
            Descriptor::TexelBuffer => {
                format!("layout(set = {set}, binding = {binding}) uniform utextureBuffer {name};")
            }
            // At least one element: Vulkan has no empty descriptor arrays.
            Descriptor::SampledImages { count } => format!(
                "layout(set = {set}, binding = {binding}) uniform texture2D {name}[{count} > 0u ? {count} : 1u];"
            ),
            Descriptor::Samplers { count } => format!(
                "layout(set = {set}, binding = {binding}) uniform sampler {name}[{count} > 0u ? {count} : 1u];"
            ),
        };
        match b.note {
            "" => writeln!(w, "{decl}").unwrap(),
            note => writeln!(w, "{decl}  // {note}").unwrap(),
        }
    }
    if open.is_some() {
        writeln!(w, "#endif").unwrap();
    }
    writeln!(
        w,
        "\n// The parity probe's function numbers (shaders/probe.comp, src/render/probe.rs)."
    )
    .unwrap();
    writeln!(w, "#ifdef PROBE_FUNCTIONS").unwrap();
    for (name, n) in interface::probe_functions!(probe_rows) {
        writeln!(w, "const uint {name} = {n}u;").unwrap();
    }
    writeln!(w, "#endif").unwrap();
    writeln!(w, "\n#endif  // INTERFACE_GLSL").unwrap();
    g
}
