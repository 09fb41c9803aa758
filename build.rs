//! Compiles every `shaders/*.comp` GLSL compute shader to SPIR-V with shaderc (glslang).
//!
//! `#include "lib/foo.glsl"` resolves against `shaders/`, so the shared GLSL library in
//! `shaders/lib/` is written once and included by every kernel. The SPIR-V lands in
//! `$OUT_DIR/<name>.spv`; `src/render/gpu.rs` (TRACE_SPV) and `tests/layout.rs` embed it with `include_bytes!`.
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
        let dir = shader_dir.clone();
        options.set_include_callback(move |name, _kind, _from, _depth| {
            let p = dir.join(name);
            let content = std::fs::read_to_string(&p)
                .map_err(|e| format!("cannot include {}: {e}", p.display()))?;
            Ok(shaderc::ResolvedInclude {
                resolved_name: p.display().to_string(),
                content,
            })
        });
        let file_name = path.file_name().unwrap().to_str().unwrap();
        match compiler.compile_into_spirv(
            &source,
            shaderc::ShaderKind::Compute,
            file_name,
            "main",
            Some(&options),
        ) {
            Ok(artifact) => {
                let stem = path.file_stem().unwrap().to_str().unwrap();
                write(
                    &out_dir.join(format!("{stem}.spv")),
                    artifact.as_binary_u8(),
                );
            }
            Err(e) => failed.push(format!("{file_name}:\n{e}")),
        }
    }
    for lib in std::fs::read_dir(shader_dir.join("lib")).unwrap() {
        println!("cargo:rerun-if-changed={}", lib.unwrap().path().display());
    }
    if !failed.is_empty() {
        panic!("shader compilation failed:\n{}", failed.join("\n"));
    }
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}
