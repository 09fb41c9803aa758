//! Struct-layout parity: the Rust `#[repr(C)]` structs in `gpu_types.rs` against the
//! layout glslang gave the GLSL structs of `shaders/lib/types.glsl`, compiled into
//! storage blocks by `shaders/layout_probe.comp`.
//!
//! The SPIR-V carries the truth about the shader side: `OpMemberDecorate … Offset` for
//! each member of each block-reachable struct and `OpDecorate … ArrayStride` for the
//! runtime arrays. This reads those decorations (matching structs and members by the
//! names kept in `OpName`/`OpMemberName`) and compares them with `offset_of!`/`size_of`.
mod common;

use std::collections::HashMap;
use std::mem::{offset_of, size_of};

use ashray::gpu_types::*;
use common::spirv::{self, *};
/// The layout probe kernel (shaders/layout_probe.comp), compiled by build.rs.
const PROBE_SPV: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/layout_probe.spv"));

struct Reflection {
    /// struct name → (member name → byte offset)
    offsets: HashMap<String, HashMap<String, u32>>,
    /// struct name → ArrayStride of the runtime array of that struct
    strides: HashMap<String, u32>,
}

fn reflect(spv: &[u8]) -> Reflection {
    let module = spirv::Module::new(spv);
    let names = module.names();
    let array_stride = module.decorations(DECORATION_ARRAY_STRIDE);
    let mut member_names: HashMap<(u32, u32), String> = HashMap::new();
    let mut member_offsets: HashMap<(u32, u32), u32> = HashMap::new();
    let mut runtime_elem: HashMap<u32, u32> = HashMap::new();
    let mut structs: Vec<(u32, usize)> = Vec::new();
    for ins in module.instructions() {
        let w = ins.words;
        match ins.op {
            OP_MEMBER_NAME => {
                member_names.insert((w[1], w[2]), spirv::string(&w[3..]));
            }
            OP_MEMBER_DECORATE if w[3] == DECORATION_OFFSET => {
                member_offsets.insert((w[1], w[2]), w[4]);
            }
            OP_TYPE_RUNTIME_ARRAY => {
                runtime_elem.insert(w[1], w[2]);
            }
            OP_TYPE_STRUCT => structs.push((w[1], w.len() - 2)),
            _ => {}
        }
    }
    let mut offsets = HashMap::new();
    for (id, members) in structs {
        let name = names.get(&id).cloned().unwrap_or_default();
        let mut m = HashMap::new();
        for k in 0..members as u32 {
            if let (Some(n), Some(o)) = (member_names.get(&(id, k)), member_offsets.get(&(id, k))) {
                m.insert(n.clone(), *o);
            }
        }
        offsets.insert(name, m);
    }
    let mut strides = HashMap::new();
    for (arr, elem) in runtime_elem {
        if let (Some(n), Some(s)) = (names.get(&elem), array_stride.get(&arr)) {
            strides.insert(n.clone(), *s);
        }
    }
    Reflection { offsets, strides }
}

macro_rules! check_struct {
    ($r:expr, $glsl:literal, $ty:ty, [$($field:ident),+ $(,)?], runtime_array: $arr:expr) => {{
        let members = $r.offsets.get($glsl).unwrap_or_else(|| panic!("struct {} not in the SPIR-V", $glsl));
        $(
            let name = stringify!($field);
            let glsl = members.get(name).unwrap_or_else(|| panic!("{}.{} not in the SPIR-V", $glsl, name));
            assert_eq!(*glsl as usize, offset_of!($ty, $field), "{}.{}: GLSL offset vs Rust", $glsl, name);
        )+
        // Every GLSL member has a Rust twin (no field missing on the Rust side).
        assert_eq!(members.len(), [$(stringify!($field)),+].len(), "{}: member count", $glsl);
        if $arr {
            assert_eq!($r.strides.get($glsl).copied(), Some(size_of::<$ty>() as u32), "{}: array stride vs size_of", $glsl);
        }
    }};
}

#[test]
fn rust_structs_match_the_glsl_layout() {
    let r = reflect(PROBE_SPV);
    check_struct!(r, "BvhNode", BvhNode, [bmin, right_or_first, bmax, count], runtime_array: true);
    check_struct!(r, "WideNode", WideNode, [min_x, max_x, min_y, max_y, min_z, max_z, child, count], runtime_array: true);
    check_struct!(r, "Prim", Prim, [p0, material, p1, kind, p2, object], runtime_array: true);
    check_struct!(r, "PrimNormals", PrimNormals, [n0, _pad0, n1, _pad1, n2, _pad2], runtime_array: true);
    check_struct!(r, "Plane", Plane, [normal, offset, material, object, _pad], runtime_array: true);
    check_struct!(r, "Material", Material, [base_color, kind, specular, shininess, emission, ior, attenuation, reflectance, conductor_n, model, conductor_k, fresnel, roughness, unlit, maps, single_sided, f90, _pad], runtime_array: true);
    check_struct!(r, "TextureSlot", TextureSlot, [u_row, texture, v_row, texcoord], runtime_array: false);
    check_struct!(r, "MaterialMaps", MaterialMaps, [base_color, metallic_roughness, normal, emissive, base_color_factor, specular_f0, metallic_factor, roughness_factor, normal_scale, alpha_cutoff, mapping, specular, specular_color, specular_factor, _pad], runtime_array: true);
    check_struct!(r, "PrimVec4s", PrimVec4s, [v], runtime_array: true);
    check_struct!(r, "TextureQuery", TextureQuery, [uv, lod, texture], runtime_array: true);
    check_struct!(r, "Light", Light, [position, kind, intensity, range, direction, angle_scale, angle_offset, _pad], runtime_array: true);
    check_struct!(r, "AreaLight", AreaLight, [p0, kind, e1, radius, e2, cdf, radiance, pmf], runtime_array: true);
    check_struct!(r, "QueryRay", QueryRay, [origin, tmax, dir, flags], runtime_array: true);
    check_struct!(r, "QueryHit", QueryHit, [point, t, normal, index], runtime_array: true);
    check_struct!(r, "Instance", Instance, [world_to_object, blas_root, inverse_error, object, wide_root, object_to_world], runtime_array: true);
    check_struct!(r, "AovTexel", AovTexel, [position, depth, normal, distance, albedo, instance, material, _pad], runtime_array: true);
    check_struct!(r, "RayCounters", RayCounters, [primary, shadow, secondary, dropped, truncated, high], runtime_array: true);
    check_struct!(
        r,
        "PushConstants",
        PushConstants,
        [eye, width, u_scaled, height, v_scaled, spp, w, max_depth, background, min_throughput, tile, num_planes, light_samples, num_prims, seed, tile_index, sample_offset, sample_count, num_point_lights],
        runtime_array: false
    );
}

#[test]
fn the_check_fails_on_a_wrong_layout() {
    // The checker must be able to fail: a Rust view of BvhNode with its rows swapped
    // must make check_struct! panic.
    #[repr(C)]
    #[allow(dead_code)]
    struct Swapped {
        bmax: [f32; 3],
        count: u32,
        bmin: [f32; 3],
        right_or_first: u32,
    }
    let r = reflect(PROBE_SPV);
    let outcome = std::panic::catch_unwind(|| {
        check_struct!(r, "BvhNode", Swapped, [bmin, right_or_first, bmax, count], runtime_array: true);
    });
    assert!(outcome.is_err(), "a swapped layout passed the check");
}
