//! Material maps at a hit, the same algorithm as `shaders/lib/maps.glsl` (comments there
//! give the reasons): texture lookups with a ray-cone level of detail, vertex colours,
//! the glTF metallic-roughness material rebuilt from its textured inputs, normal maps,
//! and the alpha test of cut-outs during traversal.
use super::float::{v3, R, V2, V3};
use super::shade::SurfacePoint;
use super::traverse::{Hit, NO_INSTANCE};
use crate::gpu_types::{self as gt, Material, TextureSlot};
use crate::interface::MAX_UV;
use crate::scene::flatten::FlatScene;

/// Stands in for 0 inside log2 (an f32 normal number on both paths).
const TINY: R = 1e-30;

/// The camera's ray cone: (width at the origin, spread angle per unit distance). One
/// pixel wide: a pinhole's cone starts at the eye and widens by 2·tan(fovy/2)/height;
/// an orthographic camera's stays one pixel (2·half_height/height) wide.
pub fn camera_cone(scene: &FlatScene, pc: &gt::PushConstants) -> (R, R) {
    let pixel = 2.0 * v3(pc.v_scaled).length() / pc.height as R;
    if scene.features.orthographic {
        (pixel, 0.0)
    } else {
        (0.0, pixel)
    }
}

/// A slot's texture coordinates for `uv` in its UV set: its KHR_texture_transform
/// (`slot_uv` in textures.glsl).
fn slot_uv(slot: &TextureSlot, uv: V2) -> [f32; 2] {
    let (a, b) = (slot.u_row, slot.v_row);
    let x = a[0] as R * uv.x + a[1] as R * uv.y + a[2] as R;
    let y = b[0] as R * uv.x + b[1] as R * uv.y + b[2] as R;
    // NaN (from ±inf − ±inf) reads (0, 0); beyond `MAX_UV` = 2²⁴ nothing is left of
    // the fraction.
    let fix = |c: R| {
        let c = if c.is_nan() { 0.0 } else { c as f32 };
        c.clamp(-MAX_UV, MAX_UV)
    };
    [fix(x), fix(y)]
}

/// `textureLod` of a slot at `uv` (in the slot's UV set, before its transform) with
/// the geometric part of the level of detail, `lod`.
fn lookup(scene: &FlatScene, slot: &TextureSlot, uv: V2, lod: R) -> [R; 4] {
    let t = &scene.textures[slot.texture as usize - 1];
    let (a, b) = (slot.u_row, slot.v_row);
    // The transform scales UV areas by |det|; the texture's own size by w·h.
    let det = (a[0] * b[1] - a[1] * b[0]).abs() as R;
    let det = if det.is_nan() { 1.0 } else { det.min(3.0e38) };
    let level = lod + 0.5 * det.max(TINY).log2() + t.half_log2_area() as R;
    t.sample(
        &scene.samplers[t.sampler as usize],
        slot_uv(slot, uv),
        level as f32,
    )
    .map(|c| c as R)
}

/// The hit's UV in set `k` and (for lookups) the vertex UVs.
fn corner_uvs(scene: &FlatScene, prim: u32, k: usize) -> [V2; 3] {
    let tc = &scene.texcoords[prim as usize].v;
    [0, 1, 2].map(|c| V2::new(tc[c][2 * k] as R, tc[c][2 * k + 1] as R))
}

fn interpolate2(c: [V2; 3], u: R, v: R) -> V2 {
    (1.0 - u - v) * c[0] + u * c[1] + v * c[2]
}

fn interpolate4(c: &[[f32; 4]; 3], u: R, v: R) -> [R; 4] {
    std::array::from_fn(|i| (1.0 - u - v) * c[0][i] as R + u * c[1][i] as R + v * c[2][i] as R)
}

/// The linear part of an instance's M applied to a vector (object → world).
fn instance_vector(scene: &FlatScene, instance: u32, x: V3) -> V3 {
    if instance == NO_INSTANCE {
        return x;
    }
    let w = scene.instances[instance as usize].object_to_world;
    let row = |k: usize| v3([w[k][0], w[k][1], w[k][2]]).dot(x);
    V3::new(row(0), row(1), row(2))
}

/// Ray-cone texture level of detail (Akenine-Möller et al., "Texture Level of Detail
/// Strategies for Real-Time Ray Tracing", Ray Tracing Gems ch. 20), without the
/// texture's size: λ = ½·log₂(uv area / world area) + log₂(cone width / |n·d|).
fn geometric_lod(scene: &FlatScene, hit: &Hit, ng: V3, d: V3, cone: R, k: usize) -> R {
    let p = &scene.prims[hit.index as usize];
    let e1 = instance_vector(scene, hit.instance, v3(p.p1) - v3(p.p0));
    let e2 = instance_vector(scene, hit.instance, v3(p.p2) - v3(p.p0));
    let world = e1.cross(e2).length();
    let c = corner_uvs(scene, hit.index, k);
    let (a, b) = (c[1] - c[0], c[2] - c[0]);
    let uv = (a.x * b.y - a.y * b.x).abs();
    0.5 * (uv.max(TINY) / world.max(TINY)).log2()
        + (cone.max(TINY) / ng.dot(d).abs().max(1e-4)).log2()
}

/// Alpha cut-outs (glTF alphaMode MASK): does the triangle `prim` with `material`, hit
/// at barycentrics (u, v), stay? Tested at level 0 so that camera and shadow rays
/// (which carry no cone) see the same cut-out.
pub fn alpha_passes(scene: &FlatScene, prim: u32, material: u32, u: R, v: R) -> bool {
    let m = &scene.materials[material as usize];
    if m.maps == 0 {
        return true;
    }
    let mm = &scene.material_maps[m.maps as usize - 1];
    if mm.alpha_cutoff <= 0.0 {
        return true;
    }
    let mut a = mm.base_color_factor[3] as R;
    let slot = &mm.base_color;
    if slot.texture != 0 && !scene.texcoords.is_empty() {
        let uv = interpolate2(corner_uvs(scene, prim, slot.texcoord as usize), u, v);
        // λ = 0 exactly: level 0 through the magnification filter.
        let t = &scene.textures[slot.texture as usize - 1];
        a *= t.sample(&scene.samplers[t.sampler as usize], slot_uv(slot, uv), 0.0)[3] as R;
    }
    if let Some(c) = scene.colors.get(prim as usize) {
        a *= interpolate4(&c.v, u, v)[3];
    }
    a >= mm.alpha_cutoff as R
}

/// The material at this hit: textures, vertex colours and the normal map applied to
/// `m` and `s.ns`. `cone` is the ray cone's width at the hit. Returns the base colour
/// at the hit (factor × texture × vertex colour, before a metallic split: the albedo
/// AOV); shading ignores it.
pub fn apply_maps(
    scene: &FlatScene,
    s: &mut SurfacePoint,
    m: &mut Material,
    hit: &Hit,
    d: V3,
    cone: R,
) -> [f32; 3] {
    if m.maps == 0 || hit.kind != gt::PRIM_TRIANGLE {
        return m.base_color;
    }
    let mm = scene.material_maps[m.maps as usize - 1];
    let textured = !scene.texcoords.is_empty();
    // The hit's UV and geometric level of detail per UV set, once per hit, for the sets
    // some textured slot reads (`hit_uvs` in maps.glsl).
    let slots = mm.slots();
    let per_set: [Option<(V2, R)>; 2] = [0, 1].map(|k| {
        let used = slots
            .iter()
            .any(|s| s.texture != 0 && s.texcoord as usize == k);
        (textured && used).then(|| {
            let uv = interpolate2(corner_uvs(scene, hit.index, k), hit.u, hit.v);
            (uv, geometric_lod(scene, hit, s.ng, d, cone, k))
        })
    });
    let tex = |slot: &TextureSlot| -> Option<[R; 4]> {
        if slot.texture == 0 {
            return None;
        }
        let (uv, lod) = per_set[slot.texcoord as usize]?;
        Some(lookup(scene, slot, uv, lod))
    };
    let vc = match scene.colors.get(hit.index as usize) {
        Some(c) => interpolate4(&c.v, hit.u, hit.v),
        None => [1.0; 4],
    };
    let bt = tex(&mm.base_color).unwrap_or([1.0; 4]);
    let base: [f32; 3] =
        std::array::from_fn(|i| (mm.base_color_factor[i] as R * bt[i] * vc[i]) as f32);
    let emissive = tex(&mm.emissive);
    match mm.mapping {
        gt::MAPS_UNLIT => m.emission = base,
        gt::MAPS_GLASS => {
            m.base_color = base;
            if let Some(e) = emissive {
                m.emission = std::array::from_fn(|i| (m.emission[i] as R * e[i]) as f32);
            }
        }
        _ => {
            let mr = tex(&mm.metallic_roughness).unwrap_or([1.0; 4]);
            let metallic = (mm.metallic_factor as R * mr[2]) as f32;
            let roughness = ((mm.roughness_factor as R * mr[1]) as f32).clamp(0.0, 1.0);
            // KHR_materials_specular, as maps.glsl: F0 = min(F0(ior)·colour, 1)·weight.
            let mut f0 = mm.specular_f0;
            let mut weight = mm.specular_factor;
            if let Some(c) = tex(&mm.specular_color) {
                f0 = std::array::from_fn(|i| (f0[i] as R * c[i]) as f32);
            }
            if let Some(t) = tex(&mm.specular) {
                weight = (weight as R * t[3]) as f32;
            }
            let f0 = f0.map(|c| c.min(1.0) * weight);
            let built = crate::scene::gltf::material::metallic_roughness(
                base, metallic, roughness, f0, weight,
            );
            m.base_color = built.base_color;
            m.kind = built.kind;
            m.reflectance = built.reflectance;
            m.specular = built.specular;
            m.f90 = built.f90;
            m.roughness = built.roughness;
            if let Some(e) = emissive {
                m.emission = std::array::from_fn(|i| (m.emission[i] as R * e[i]) as f32);
            }
        }
    }
    if let (Some(n), Some(tg)) = (tex(&mm.normal), scene.tangents.get(hit.index as usize)) {
        let t4 = interpolate4(&tg.v, hit.u, hit.v);
        let sigma: R = if s.front { 1.0 } else { -1.0 };
        let nn = sigma * s.ns;
        let t = instance_vector(scene, hit.instance, V3::new(t4[0], t4[1], t4[2]));
        // Gram-Schmidt: the interpolated tangent is not quite perpendicular to the
        // interpolated normal.
        let t = t - nn * nn.dot(t);
        if t.dot(t) > 0.0 {
            let t = t.normalize();
            let sign: R = if t4[3] < 0.0 { -1.0 } else { 1.0 };
            let b = nn.cross(t) * sign;
            let scale = mm.normal_scale as R;
            let (x, y, z) = (
                (2.0 * n[0] - 1.0) * scale,
                (2.0 * n[1] - 1.0) * scale,
                2.0 * n[2] - 1.0,
            );
            let p = t * x + b * y + nn * z;
            if p.dot(p) > 0.0 {
                let pf = sigma * p.normalize();
                s.ns = if pf.dot(d) < 0.0 { pf } else { s.ng };
            }
        }
    }
    base
}
