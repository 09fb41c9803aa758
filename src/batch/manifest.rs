//! The manifest a many-view render leaves beside its images (`ashray-manifest.json` in
//! each output folder): the scene (and a hash of its file), the settings and where the
//! views came from, the ashray version and the device. A run with `--skip-existing`
//! finds it and refuses to add images made differently to a folder of images made
//! otherwise: a resumed dataset is all of one kind or the run stops.
use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::Digest;

/// The file name, in each folder that receives images.
pub const FILE: &str = "ashray-manifest.json";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// The ashray version that made the images.
    pub ashray: String,
    /// The SCENE argument as given.
    pub scene: String,
    /// SHA-256 of the scene file's bytes (`None` for a built-in scene). Files it
    /// refers to (buffers, textures) are not hashed.
    pub scene_sha256: Option<String>,
    /// Everything that changes the pixels: size, spp, depth, seed, exposure, … and the
    /// backend (Vulkan or the CPU reference, f32 or f64).
    pub settings: Value,
    /// Where the views came from (orbit parameters, views file hash, cameras).
    pub views: Value,
    /// The device of the last run that wrote here (not compared: shards of one job
    /// may run on different machines).
    pub device: String,
}

impl Manifest {
    /// What must agree for images to belong together.
    fn key(&self) -> (&str, &Option<String>, &Value, &Value) {
        (&self.scene, &self.scene_sha256, &self.settings, &self.views)
    }
}

/// SHA-256 of a file, as lowercase hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f =
        std::fs::File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut h = sha2::Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = std::io::Read::read(&mut f, &mut buf)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Checks `dir`'s manifest against `m` and writes `m` there. With `resume`
/// (`--skip-existing`), a manifest that disagrees is an error: the images already in
/// `dir` were made differently. Without it the new one replaces it, with a warning
/// that images of the old settings not rendered again stay.
pub fn check_and_write(dir: &Path, m: &Manifest, resume: bool) -> Result<()> {
    let path = dir.join(FILE);
    if let Ok(text) = std::fs::read_to_string(&path) {
        match serde_json::from_str::<Manifest>(&text) {
            Ok(old) if old.key() == m.key() => {
                if old.ashray != m.ashray {
                    eprintln!(
                        "warning: {}: the images there were made by ashray {}, these by {}",
                        path.display(),
                        old.ashray,
                        m.ashray
                    );
                }
            }
            Ok(old) => {
                let what = differences(&old, m);
                if resume {
                    bail!(
                        "{}: the images in this folder were made with other settings ({what}); \
                         --skip-existing would mix them: write to another folder, or delete \
                         the manifest to mix them anyway",
                        path.display()
                    );
                }
                eprintln!(
                    "warning: {}: replacing a manifest of other settings ({what}); images of \
                     those settings that this run does not write stay in the folder",
                    path.display()
                );
            }
            Err(e) if resume => bail!(
                "{}: not a manifest ashray can read ({e}); delete it to resume here",
                path.display()
            ),
            Err(_) => {}
        }
    }
    let text = serde_json::to_string_pretty(m)?;
    crate::output::write_file(&path, text.as_bytes())
}

/// The fields where `old` and `new` differ, as `name: old → new`.
fn differences(old: &Manifest, new: &Manifest) -> String {
    let mut out = Vec::new();
    if old.scene != new.scene {
        out.push(format!("scene {} → {}", old.scene, new.scene));
    } else if old.scene_sha256 != new.scene_sha256 {
        out.push("the scene file changed".to_string());
    }
    for (name, a, b) in [
        ("settings", &old.settings, &new.settings),
        ("views", &old.views, &new.views),
    ] {
        match (a, b) {
            (Value::Object(a), Value::Object(b)) => {
                for (k, va) in a {
                    let vb = b.get(k).unwrap_or(&Value::Null);
                    if va != vb {
                        out.push(format!("{k}: {va} → {vb}"));
                    }
                }
                for (k, vb) in b {
                    if !a.contains_key(k) {
                        out.push(format!("{k}: null → {vb}"));
                    }
                }
            }
            _ if a != b => out.push(format!("{name}: {a} → {b}")),
            _ => {}
        }
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn manifest(spp: u32) -> Manifest {
        Manifest {
            ashray: "0.1.0".into(),
            scene: "builtin:cornell".into(),
            scene_sha256: None,
            settings: json!({"spp": spp, "width": 64}),
            views: json!({"orbit": 8}),
            device: "llvmpipe".into(),
        }
    }

    #[test]
    fn a_resume_with_other_settings_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        check_and_write(dir.path(), &manifest(4), true).unwrap();
        // The same settings on another device: fine.
        let mut other_device = manifest(4);
        other_device.device = "NVIDIA H100".into();
        check_and_write(dir.path(), &other_device, true).unwrap();
        let e = check_and_write(dir.path(), &manifest(16), true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("spp: 4 → 16") && e.contains("--skip-existing"),
            "{e}"
        );
        // Without resuming, the new settings replace the manifest.
        check_and_write(dir.path(), &manifest(16), false).unwrap();
        check_and_write(dir.path(), &manifest(16), true).unwrap();
    }
}
