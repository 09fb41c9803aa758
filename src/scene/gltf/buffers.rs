//! A glTF file's buffers, read under the scene's [`AssetPolicy`]: the GLB binary chunk,
//! `data:` URIs and files, each exactly `byteLength` bytes long.
use anyhow::{anyhow, bail, Result};

use super::files::{AssetPolicy, MAX_SCENE_FILE};

/// The most bytes all of a scene's buffers may declare together: what one scene file
/// may hold, so that a small file cannot make the loader read gigabytes elsewhere.
pub const MAX_BUFFER_BYTES: u64 = MAX_SCENE_FILE;

pub fn load(
    doc: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    policy: &AssetPolicy,
) -> Result<Vec<gltf::buffer::Data>> {
    let total: u64 = doc.buffers().map(|b| b.length() as u64).sum();
    if total > MAX_BUFFER_BYTES {
        bail!(
            "its buffers declare {total} bytes together; ashray reads at most {MAX_BUFFER_BYTES}"
        );
    }
    let mut out = Vec::new();
    for b in doc.buffers() {
        let len = b.length();
        let what = || format!("buffer {}", b.index());
        let data = match b.source() {
            gltf::buffer::Source::Bin => {
                let mut bin = blob
                    .take()
                    .ok_or_else(|| anyhow!("{} refers to the GLB binary chunk, which the file lacks (or another buffer already took it)", what()))?;
                if bin.len() < len {
                    bail!(
                        "{}: the GLB binary chunk holds {} bytes, but byteLength is {len}",
                        what(),
                        bin.len()
                    );
                }
                bin.truncate(len);
                bin
            }
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                let data = uri
                    .split_once(";base64,")
                    .map(|(_, d)| d)
                    .ok_or_else(|| anyhow!("{}: its data URI is not base64", what()))?;
                let mut bytes =
                    base64::decode(data).map_err(|e| anyhow!("{}: its data URI: {e}", what()))?;
                if bytes.len() < len {
                    bail!(
                        "{}: its data URI holds {} bytes, but byteLength is {len}",
                        what(),
                        bytes.len()
                    );
                }
                bytes.truncate(len);
                bytes
            }
            gltf::buffer::Source::Uri(uri) => policy
                .read_exact(uri, len as u64)
                .map_err(|e| anyhow!("{}: {e}", what()))?,
        };
        out.push(gltf::buffer::Data(data));
    }
    Ok(out)
}
