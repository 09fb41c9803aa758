//! Compiles every `shaders/*.comp` GLSL compute shader to SPIR-V with shaderc (glslang).
//!
//! `#include "lib/foo.glsl"` resolves against `shaders/`, so the shared GLSL library in
//! `shaders/lib/` is written once and included by every kernel. The SPIR-V lands in
//! `$OUT_DIR/<name>.spv`; `src/render/gpu.rs` (TRACE_SPV) and `tests/layout.rs` embed it with `include_bytes!`.
//!
//! trace.comp is also compiled with `TEXTURE_SITES` 0 and 16, into
//! `trace_0_sites.spv` and `trace_16_sites.spv`: the same kernel with fewer texture
//! sites than the default 128, which the driver parses faster; the renderer takes the
//! smallest that has a site for each of the scene's textures (see the texture sites in
//! `shaders/lib/textures.glsl`).
use std::path::{Path, PathBuf};

fn main() {
    let shader_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("shaders");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    println!("cargo:rerun-if-changed=shaders");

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
        let mut modules: Vec<(String, &[(&str, &str)])> = vec![(stem.to_string(), &[])];
        if stem == "trace" {
            modules.push(("trace_0_sites".to_string(), &[("TEXTURE_SITES", "0")]));
            modules.push(("trace_16_sites".to_string(), &[("TEXTURE_SITES", "16")]));
        }
        for (out_stem, defines) in modules {
            match compile(&compiler, &shader_dir, &source, file_name, defines) {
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
}

/// Compiles one GLSL compute shader to SPIR-V, with `defines` as `#define NAME VALUE`.
fn compile(
    compiler: &shaderc::Compiler,
    shader_dir: &Path,
    source: &str,
    file_name: &str,
    defines: &[(&str, &str)],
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
