//! What files a glTF scene may read, and how much of them.
//!
//! A scene names its buffers and images by URI. A batch job over files from strangers
//! must not let one of them read `/etc/shadow`, block on a FIFO or stream `/dev/zero`
//! into memory, so every URI goes through one policy ([`AssetPolicy`]):
//! - it is percent-decoded once (RFC 3986; the result must be UTF-8), and that decoded
//!   string is the only one ever used;
//! - it must be a relative path (no scheme, no root): `data:` URIs are handled before;
//! - joined to the scene's folder and resolved (`..` and symlinks included), it must
//!   lie inside the scene's folder or inside a folder the user allowed
//!   (`--asset-root DIR`);
//! - it must be a regular file, opened without blocking, and it is read only as far
//!   as it needs to be: a buffer's `byteLength` (checked against the file's size
//!   first), an image up to [`MAX_IMAGE_FILE`] bytes.
//!
//! The scene file itself must be a regular file of at most [`MAX_SCENE_FILE`] bytes.
use std::fs::File;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

use anyhow::{anyhow, bail, Result};

/// The largest scene file read (`.gltf` or `.glb`): a GLB's binary chunk is limited to
/// 4 GiB by its 32-bit length; ashray stops at 2 GiB, below which every model seen in
/// practice lies, so one file cannot take more memory than that before it is parsed.
pub const MAX_SCENE_FILE: u64 = 2 << 30;

/// The largest JSON part of a scene (the whole `.gltf`, or a GLB's JSON chunk). Parsing
/// JSON takes several times its size in memory; real scenes put their bulk data in
/// buffers, and their JSON stays within a few tens of MiB.
pub const MAX_JSON: u64 = 64 << 20;

/// The largest image file read. Compressed images of the largest accepted size
/// (16384², `textures::MAX_SIDE`) stay below it.
pub const MAX_IMAGE_FILE: u64 = 256 << 20;

/// A URI the policy refuses (as opposed to a file that is missing or unreadable): the
/// loader fails on these for images too, where a missing image is only a warning.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

/// The folders a scene's URIs may resolve into.
#[derive(Clone, Debug)]
pub struct AssetPolicy {
    /// The scene file's folder, where relative URIs start.
    base: PathBuf,
    /// Canonical forms of the scene's folder and of every allowed asset root.
    roots: Vec<PathBuf>,
}

impl AssetPolicy {
    /// The policy for a scene file at `scene`, with `extra_roots` allowed besides its
    /// folder.
    pub fn new(scene: &Path, extra_roots: &[PathBuf]) -> Result<AssetPolicy> {
        let base = match scene.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut roots = vec![base
            .canonicalize()
            .map_err(|e| anyhow!("its folder {}: {e}", base.display()))?];
        for r in extra_roots {
            let c = r
                .canonicalize()
                .map_err(|e| anyhow!("--asset-root {}: {e}", r.display()))?;
            if !c.is_dir() {
                bail!("--asset-root {}: not a folder", r.display());
            }
            roots.push(c);
        }
        Ok(AssetPolicy { base, roots })
    }

    /// The file a (non-`data:`) URI names, resolved and checked against the policy.
    pub fn resolve(&self, uri: &str) -> Result<PathBuf> {
        let decoded = urlencoding::decode(uri).map_err(|_| {
            Refused(format!(
                "URI {uri:?} is refused: its percent-encoding does not decode to UTF-8"
            ))
        })?;
        let rel = Path::new(decoded.as_ref());
        // A scheme ("file:", "http:") or a drive letter: not a path relative to the scene.
        let scheme = decoded
            .split_once(':')
            .is_some_and(|(s, _)| !s.is_empty() && !s.contains('/'));
        if scheme || rel.has_root() || rel.components().any(|c| matches!(c, Component::Prefix(_))) {
            bail!(Refused(format!(
                "URI {uri:?} is refused: a scene may only name files by paths relative to its \
                 own folder"
            )));
        }
        let joined = self.base.join(rel);
        let real = match joined.canonicalize() {
            Ok(r) => r,
            Err(e) => {
                // Missing: still say "outside" where the path leads out by its `..`s.
                let lexical = lexical_join(&self.roots[0], rel);
                if !self.roots.iter().any(|r| lexical.starts_with(r)) {
                    bail!(Refused(format!(
                        "URI {uri:?} is refused: it leads outside the scene's folder {} \
                         (a folder of shared assets can be allowed with --asset-root DIR)",
                        self.roots[0].display()
                    )));
                }
                bail!("URI {uri:?}: {} {}", joined.display(), not_found(&e));
            }
        };
        if !self.roots.iter().any(|r| real.starts_with(r)) {
            bail!(Refused(format!(
                "URI {uri:?} is refused: it resolves to {}, outside the scene's folder {} \
                 (a folder of shared assets can be allowed with --asset-root DIR)",
                real.display(),
                self.roots[0].display()
            )));
        }
        if !real.is_file() {
            bail!(Refused(format!(
                "URI {uri:?} is refused: {} is not a regular file",
                real.display()
            )));
        }
        Ok(real)
    }

    /// Exactly `len` bytes from the start of the file `uri` names (a buffer's
    /// `byteLength`); the file may be longer, not shorter.
    pub fn read_exact(&self, uri: &str, len: u64) -> Result<Vec<u8>> {
        let path = self.resolve(uri)?;
        let (file, size) = open_regular(&path).map_err(|e| anyhow!("URI {uri:?}: {e}"))?;
        if size < len {
            bail!(
                "URI {uri:?}: {} holds {size} bytes, but the buffer declares byteLength {len}",
                path.display()
            );
        }
        read_up_to(file, len).map_err(|e| anyhow!("URI {uri:?}: reading {}: {e}", path.display()))
    }

    /// The whole file `uri` names, if it is at most `max` bytes.
    pub fn read_whole(&self, uri: &str, max: u64) -> Result<Vec<u8>> {
        let path = self.resolve(uri)?;
        let (file, size) = open_regular(&path).map_err(|e| anyhow!("URI {uri:?}: {e}"))?;
        if size > max {
            bail!(
                "URI {uri:?}: {} has {size} bytes, more than the {max} read for one file",
                path.display()
            );
        }
        read_up_to(file, size).map_err(|e| anyhow!("URI {uri:?}: reading {}: {e}", path.display()))
    }
}

/// `base` joined with `rel`, `.` and `..` applied to the components alone (for a path
/// that does not exist, which `canonicalize` cannot resolve).
fn lexical_join(base: &Path, rel: &Path) -> PathBuf {
    let mut out = base.to_path_buf();
    for c in rel.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::Normal(n) => out.push(n),
            _ => {}
        }
    }
    out
}

fn not_found(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "does not exist".into(),
        _ => format!("cannot be opened: {e}"),
    }
}

/// Opens `path` for reading if it is a regular file, and returns it with its size.
/// The open does not block (a FIFO or a terminal would wait for a writer), and the
/// type is checked on the opened handle, so a file swapped after a check is caught.
fn open_regular(path: &Path) -> Result<(File, u64)> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options
        .open(path)
        .map_err(|e| anyhow!("{} {}", path.display(), not_found(&e)))?;
    let meta = file
        .metadata()
        .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    if !meta.is_file() {
        bail!("{} is not a regular file", path.display());
    }
    Ok((file, meta.len()))
}

/// At most `len` bytes of `file`, with the memory for them reserved once.
fn read_up_to(file: File, len: u64) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    out.try_reserve_exact(len as usize)
        .map_err(|e| std::io::Error::other(format!("{len} bytes: {e}")))?;
    file.take(len).read_to_end(&mut out)?;
    Ok(out)
}

/// The scene file's bytes: a regular file of at most [`MAX_SCENE_FILE`] bytes.
pub fn read_scene_file(path: &Path) -> Result<Vec<u8>> {
    let (file, size) = open_regular(path).map_err(|e| anyhow!("cannot read the file: {e}"))?;
    if size > MAX_SCENE_FILE {
        bail!(
            "the file has {size} bytes; ashray reads scene files of at most {MAX_SCENE_FILE} bytes"
        );
    }
    read_up_to(file, size).map_err(|e| anyhow!("cannot read the file: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder() -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let scene = dir.path().join("scenes");
        std::fs::create_dir(&scene).unwrap();
        std::fs::write(scene.join("my model.bin"), b"0123456789").unwrap();
        std::fs::write(dir.path().join("secret.bin"), b"secret").unwrap();
        std::fs::write(scene.join("%2e%2e%2Fsecret.bin"), b"decoy").unwrap();
        (dir, scene.join("a.gltf"))
    }

    #[test]
    fn relative_uris_are_decoded_once_and_stay_in_the_folder() {
        let (_dir, scene) = folder();
        let p = AssetPolicy::new(&scene, &[]).unwrap();
        assert_eq!(p.read_exact("my%20model.bin", 4).unwrap(), b"0123");
        assert_eq!(p.read_exact("./my model.bin", 10).unwrap().len(), 10);
        let short = p.read_exact("my model.bin", 11).unwrap_err().to_string();
        assert!(short.contains("holds 10 bytes"), "{short}");
        for uri in [
            "../secret.bin",
            "%2e%2e/secret.bin",
            "%2e%2e%2Fsecret.bin",
            "missing/../../secret.bin",
            "../missing.bin",
        ] {
            let e = p.resolve(uri).unwrap_err().to_string();
            assert!(e.contains("outside the scene's folder"), "{uri}: {e}");
        }
        for uri in ["/etc/passwd", "file:///etc/passwd", "file:secret.bin"] {
            let e = p.resolve(uri).unwrap_err().to_string();
            assert!(e.contains("relative to its own folder"), "{uri}: {e}");
        }
        let e = p.resolve("%FF.bin").unwrap_err().to_string();
        assert!(e.contains("UTF-8"), "{e}");
    }

    #[test]
    fn an_asset_root_widens_the_policy_and_symlinks_are_resolved() {
        let (dir, scene) = folder();
        let link = scene.parent().unwrap().join("link.bin");
        std::os::unix::fs::symlink(dir.path().join("secret.bin"), &link).unwrap();
        let p = AssetPolicy::new(&scene, &[]).unwrap();
        let e = p.resolve("link.bin").unwrap_err().to_string();
        assert!(e.contains("outside the scene's folder"), "{e}");
        let wide = AssetPolicy::new(&scene, &[dir.path().to_path_buf()]).unwrap();
        assert_eq!(wide.read_exact("../secret.bin", 6).unwrap(), b"secret");
        assert_eq!(wide.read_exact("link.bin", 6).unwrap(), b"secret");
    }

    #[test]
    fn only_regular_files_are_read() {
        let (dir, scene) = folder();
        let folder = scene.parent().unwrap();
        std::os::unix::fs::symlink("/dev/zero", folder.join("zero.bin")).unwrap();
        let wide = AssetPolicy::new(&scene, &[PathBuf::from("/dev")]).unwrap();
        let e = wide.read_exact("zero.bin", 4).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        // A FIFO would block a plain open until a writer came.
        let fifo = folder.join("fifo.bin");
        let ok = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            let p = AssetPolicy::new(&scene, &[]).unwrap();
            let e = p.read_exact("fifo.bin", 4).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
            let e = read_scene_file(&fifo).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let e = read_scene_file(dir.path()).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}
