//! Reading glTF accessors into plain vectors, with every byte range checked first.
//!
//! The `gltf` crate's reader covers float data only for positions and normals and trusts
//! the file's byte ranges; this reader also decodes the integer (normalised or not)
//! component types of KHR_mesh_quantization and sparse accessors, and turns any range
//! that leaves its buffer into an error instead of a panic.
use anyhow::{bail, ensure, Context, Result};
use gltf::accessor::{DataType, Dimensions};

fn component_size(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn dimension_count(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

/// One component as f32, per the glTF rules for normalised integers
/// (e.g. `max(c / 32767, −1)` for signed shorts).
fn decode(bytes: &[u8], t: DataType, normalized: bool) -> f32 {
    match t {
        DataType::F32 => f32::from_le_bytes(bytes[..4].try_into().unwrap()),
        DataType::U32 => u32::from_le_bytes(bytes[..4].try_into().unwrap()) as f32,
        DataType::I8 => {
            let v = bytes[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U8 => {
            let v = bytes[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        DataType::I16 => {
            let v = i16::from_le_bytes([bytes[0], bytes[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => {
            let v = u16::from_le_bytes([bytes[0], bytes[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
    }
}

fn decode_index(bytes: &[u8], t: DataType) -> Result<u32> {
    Ok(match t {
        DataType::U8 => bytes[0] as u32,
        DataType::U16 => u16::from_le_bytes([bytes[0], bytes[1]]) as u32,
        DataType::U32 => u32::from_le_bytes(bytes[..4].try_into().unwrap()),
        other => bail!("index component type {other:?} is not allowed (u8, u16 or u32)"),
    })
}

/// The bytes of `count` elements of `elem` bytes at `stride`, starting `offset` bytes into
/// buffer view `view`; checked against the view and the buffer.
fn strided<'b>(
    view: &gltf::buffer::View,
    buffers: &'b [gltf::buffer::Data],
    offset: usize,
    count: usize,
    elem: usize,
    stride: usize,
) -> Result<(&'b [u8], usize)> {
    let buffer = buffers
        .get(view.buffer().index())
        .with_context(|| format!("buffer {} is missing", view.buffer().index()))?;
    let view_end = view.offset().checked_add(view.length());
    ensure!(
        view_end.is_some_and(|e| e <= buffer.len()),
        "buffer view {} (bytes {}..{}) lies outside buffer {} ({} bytes)",
        view.index(),
        view.offset(),
        view.offset() as u128 + view.length() as u128,
        view.buffer().index(),
        buffer.len()
    );
    let data = &buffer[view.offset()..view.offset() + view.length()];
    if count == 0 {
        return Ok((&data[..0], stride));
    }
    let need = (count as u128 - 1) * stride as u128 + elem as u128 + offset as u128;
    ensure!(
        need <= data.len() as u128,
        "an accessor needs {need} bytes of buffer view {} but it holds {}",
        view.index(),
        data.len()
    );
    Ok((&data[offset..], stride))
}

/// All components of a float-valued accessor, `count × components` values, row-major.
pub fn read_floats(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data]) -> Result<Vec<f32>> {
    let t = acc.data_type();
    let n = dimension_count(acc.dimensions());
    let csize = component_size(t);
    let count = acc.count();
    // Bound the allocation before making it: at most 2^28 values (1 GiB of f32), and,
    // for an accessor backed by a buffer view, only what the view really holds.
    ensure!(
        (count as u64) * (n as u64) <= 1 << 28,
        "accessor {} claims {} elements of {} components",
        acc.index(),
        count,
        n
    );
    let view_data = match acc.view() {
        Some(view) => {
            let stride = view.stride().unwrap_or(n * csize);
            Some(
                strided(&view, buffers, acc.offset(), count, n * csize, stride)
                    .with_context(|| format!("accessor {}", acc.index()))?,
            )
        }
        None => None,
    };
    let mut out = vec![0.0f32; count * n];
    if let Some((data, stride)) = view_data {
        for i in 0..count {
            for c in 0..n {
                out[i * n + c] = decode(&data[i * stride + c * csize..], t, acc.normalized());
            }
        }
    }
    if let Some(sparse) = acc.sparse() {
        let k = sparse.count();
        let idx = sparse.indices();
        let it = match idx.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let isize = component_size(it);
        let (idata, _) = strided(&idx.view(), buffers, idx.offset(), k, isize, isize)
            .with_context(|| format!("sparse indices of accessor {}", acc.index()))?;
        let vals = sparse.values();
        let (vdata, _) = strided(
            &vals.view(),
            buffers,
            vals.offset(),
            k,
            n * csize,
            n * csize,
        )
        .with_context(|| format!("sparse values of accessor {}", acc.index()))?;
        for j in 0..k {
            let target = decode_index(&idata[j * isize..], it)? as usize;
            ensure!(
                target < count,
                "sparse index {target} of accessor {} is past its {count} elements",
                acc.index()
            );
            for c in 0..n {
                out[target * n + c] = decode(&vdata[(j * n + c) * csize..], t, acc.normalized());
            }
        }
    }
    Ok(out)
}

/// An index accessor as u32.
pub fn read_indices(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data]) -> Result<Vec<u32>> {
    ensure!(
        acc.dimensions() == Dimensions::Scalar,
        "index accessor {} is not scalar",
        acc.index()
    );
    ensure!(
        acc.sparse().is_none(),
        "sparse index accessors are not supported (accessor {})",
        acc.index()
    );
    let t = acc.data_type();
    let csize = component_size(t);
    let view = acc
        .view()
        .with_context(|| format!("index accessor {} has no buffer view", acc.index()))?;
    let stride = view.stride().unwrap_or(csize);
    let (data, stride) = strided(&view, buffers, acc.offset(), acc.count(), csize, stride)
        .with_context(|| format!("accessor {}", acc.index()))?;
    (0..acc.count())
        .map(|i| decode_index(&data[i * stride..], t))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_integers_follow_the_gltf_rules() {
        assert_eq!(decode(&[127], DataType::I8, true), 1.0);
        assert_eq!(decode(&[0x80], DataType::I8, true), -1.0); // −128/127 clamps to −1
        assert_eq!(decode(&[255], DataType::U8, true), 1.0);
        assert_eq!(decode(&32767i16.to_le_bytes(), DataType::I16, true), 1.0);
        assert_eq!(
            decode(&(-32768i16).to_le_bytes(), DataType::I16, true),
            -1.0
        );
        assert_eq!(decode(&65535u16.to_le_bytes(), DataType::U16, true), 1.0);
        assert_eq!(decode(&(-5i16).to_le_bytes(), DataType::I16, false), -5.0);
        assert_eq!(decode(&1.5f32.to_le_bytes(), DataType::F32, false), 1.5);
    }
}
