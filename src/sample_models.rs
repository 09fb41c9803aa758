//! Where the optional sample models live (README, "Sample models"): the folder that
//! `ASHRAY_SAMPLE_MODELS` names, or else `shared/assets` beside the checkout this crate
//! was built from. The repository holds no third-party models; what reads them (the
//! stability report's bunny case, the traversal benchmark) says so and skips them when
//! they are missing.
use std::path::{Path, PathBuf};

/// The sample-model folder (it may not exist).
pub fn dir() -> PathBuf {
    match std::env::var_os("ASHRAY_SAMPLE_MODELS") {
        Some(d) => PathBuf::from(d),
        None => {
            let checkout = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
            checkout
                .parent()
                .unwrap_or(checkout)
                .join("shared")
                .join("assets")
        }
    }
}

/// A file of the sample models, by its path inside the folder (`bench/bunny/bunny.glb`).
pub fn path(rel: &str) -> PathBuf {
    dir().join(rel)
}

/// The models a benchmark runs on: the paths on its command line (the arguments that do
/// not start with `--`, which cargo's bench runner adds), or else the bunny and the
/// conference room of the sample models.
pub fn bench_models() -> Vec<PathBuf> {
    let args: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .collect();
    if !args.is_empty() {
        return args;
    }
    ["bench/bunny/bunny.glb", "bench/conference/conference.glb"]
        .iter()
        .map(|m| path(m))
        .collect()
}

/// What a benchmark says of a model that is not there.
pub fn missing(model: &Path) -> String {
    format!(
        "{}: not found (see README, \"Sample models\")",
        model.display()
    )
}
