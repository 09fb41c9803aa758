//! Where the optional sample models live (README, "Sample models"): the folder that
//! `ASHRAY_SAMPLE_MODELS` names, or else `shared/assets` beside the checkout this crate
//! was built from. The repository holds no third-party models; what reads them (the
//! stability report's bunny case, the traversal benchmark) says so and skips them when
//! they are missing.
use std::path::PathBuf;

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
