//! glTF materials → ashray materials (the mapping table is in docs/gltf.md).
//!
//! pbrMetallicRoughness maps onto the BRDF of glTF's Appendix B: GGX with α =
//! roughness², height-correlated Smith visibility, Schlick Fresnel with
//! F₀ = mix(0.04, baseColor, metallic) and the diffuse term (1 − F)·c_diff/π with
//! c_diff = baseColor·(1 − metallic) (`MODEL_GGX` + `FRESNEL_SCHLICK`).
//! KHR_materials_ior replaces 0.04 by ((ior − 1)/(ior + 1))²; KHR_materials_specular
//! scales the dielectric part: F₀_d = min(F₀(ior)·specularColor, 1)·specular and
//! F90_d = specular (specular = specularFactor·specularTexture.a, specularColor =
//! specularColorFactor·specularColorTexture.rgb), so F90 = mix(F90_d, 1, metallic). Smooth surfaces
//! (roughness below [`SMOOTH_ROUGHNESS`]) also get a mirror-reflection ray weighted by the same
//! Fresnel term. Everything a material sets that the mapping cannot honour is
//! reported as a warning.
use super::textures::TextureSet;
use crate::gpu_types::{self as gt, Material, MaterialMaps};
pub use crate::interface::SMOOTH_ROUGHNESS;

/// GGX α for a glTF roughness: roughness², at least [`gt::MIN_ROUGHNESS`].
pub fn ggx_alpha(roughness: f32) -> f32 {
    (roughness * roughness).max(gt::MIN_ROUGHNESS)
}

/// The metallic-roughness material: glTF's BRDF for direct light and, when smooth, a
/// Fresnel-weighted mirror ray. `f0_dielectric` and `f90_dielectric` are F₀ and F90
/// of the non-metal part (0.04 and 1 at IOR 1.5 without KHR_materials_specular).
pub fn metallic_roughness(
    base: [f32; 3],
    metallic: f32,
    roughness: f32,
    f0_dielectric: [f32; 3],
    f90_dielectric: f32,
) -> Material {
    let metallic = metallic.clamp(0.0, 1.0);
    let mix = |d: f32, m: f32| d * (1.0 - metallic) + m * metallic;
    let smooth = roughness < SMOOTH_ROUGHNESS;
    Material {
        base_color: base.map(|c| c * (1.0 - metallic)),
        kind: if smooth {
            gt::MAT_METAL
        } else {
            gt::MAT_DIFFUSE
        },
        reflectance: if smooth {
            1.0 - roughness / SMOOTH_ROUGHNESS
        } else {
            0.0
        },
        specular: [0, 1, 2].map(|i| mix(f0_dielectric[i], base[i])),
        f90: f90_dielectric * (1.0 - metallic) + metallic,
        model: gt::MODEL_GGX,
        fresnel: gt::FRESNEL_SCHLICK,
        roughness: ggx_alpha(roughness),
        ior: 1.5,
        ..Default::default()
    }
}

/// A transmissive material (KHR_materials_transmission): smooth glass, tinted by
/// `base`, reflecting and refracting by the exact dielectric Fresnel of `ior`. Point
/// and directional lights reflect in it as in any glTF surface, through the GGX lobe
/// of α = roughness² with that same Fresnel: a glint of energy F·E when smooth, the
/// delta limit of Appendix B's specular term. (The transmission itself stays smooth.)
pub fn transmissive(base: [f32; 3], roughness: f32, ior: f32) -> Material {
    Material {
        base_color: base,
        kind: gt::MAT_GLASS,
        ior,
        specular: [1.0; 3],
        model: gt::MODEL_GGX,
        fresnel: gt::FRESNEL_DIELECTRIC,
        roughness: ggx_alpha(roughness),
        ..Default::default()
    }
}

/// `v` within [lo, hi] (NaN → lo); a change is reported in `ignored`.
fn in_range(ignored: &mut Vec<String>, name: &str, v: f32, lo: f32, hi: f32) -> f32 {
    let c = if v.is_nan() { lo } else { v.clamp(lo, hi) };
    if c != v {
        ignored.push(format!("{name} {v} outside [{lo}, {hi}] (clamped to {c})"));
    }
    c
}

pub struct Mapped {
    pub material: Material,
    /// The glTF inputs, for a per-hit evaluation with textures and vertex colours.
    pub maps: MaterialMaps,
    /// Things the material asks for that are ignored, e.g. "thicknessTexture".
    pub ignored: Vec<String>,
}

type TexRef<'a> = (
    gltf::Texture<'a>,
    u32,
    Option<gltf::texture::TextureTransform<'a>>,
);

fn info<'a>(i: Option<gltf::texture::Info<'a>>) -> Option<TexRef<'a>> {
    i.map(|i| (i.texture(), i.tex_coord(), i.texture_transform()))
}

/// The texture slot of one texture reference of the material named `label` (an empty
/// slot when there is none, or when the texture cannot be used: `TextureSet::slot`).
fn slot(
    textures: &mut TextureSet,
    label: &str,
    t: Option<TexRef>,
    name: &str,
    srgb: bool,
) -> gt::TextureSlot {
    t.and_then(|(tex, coord, tr)| textures.slot(&format!("{label} {name}"), tex, coord, tr, srgb))
        .unwrap_or_default()
}

pub fn map(m: &gltf::Material, textures: &mut TextureSet, label: &str) -> Mapped {
    let mut ignored = Vec::new();
    let pbr = m.pbr_metallic_roughness();
    // Factors outside the ranges the specification gives (or not finite) are brought
    // into them, with a warning: a base colour of 1e38 would make light out of nothing
    // and overflow the image.
    let bcf = pbr.base_color_factor();
    let bcf = [0, 1, 2, 3].map(|i| {
        in_range(
            &mut ignored,
            "a baseColorFactor component",
            bcf[i],
            0.0,
            1.0,
        )
    });
    let base = [bcf[0], bcf[1], bcf[2]];
    let metallic = in_range(
        &mut ignored,
        "metallicFactor",
        pbr.metallic_factor(),
        0.0,
        1.0,
    );
    let roughness = in_range(
        &mut ignored,
        "roughnessFactor",
        pbr.roughness_factor(),
        0.0,
        1.0,
    );
    let emission = emission(m, &mut ignored);
    let ior = in_range(&mut ignored, "ior", m.ior().unwrap_or(1.5), 1.0, 10.0);
    let mut maps = MaterialMaps {
        base_color: slot(
            textures,
            label,
            info(pbr.base_color_texture()),
            "baseColorTexture",
            true,
        ),
        metallic_roughness: slot(
            textures,
            label,
            info(pbr.metallic_roughness_texture()),
            "metallicRoughnessTexture",
            false,
        ),
        // (Its KHR_texture_transform is read below.)
        normal: slot(
            textures,
            label,
            m.normal_texture()
                .map(|n| (n.texture(), n.tex_coord(), None)),
            "normalTexture",
            false,
        ),
        emissive: slot(
            textures,
            label,
            info(m.emissive_texture()),
            "emissiveTexture",
            true,
        ),
        base_color_factor: bcf,
        metallic_factor: metallic,
        roughness_factor: roughness,
        normal_scale: m.normal_texture().map_or(1.0, |n| n.scale()),
        ..Default::default()
    };
    normal_texture_transform(m, &mut maps, &mut ignored);
    if m.occlusion_texture().is_some() {
        ignored.push("occlusionTexture (ambient occlusion has no place in a ray tracer)".into());
    }
    alpha_mode(m, &mut maps, &mut ignored);
    let attenuation = volume_attenuation(m, &mut ignored);
    let (f0_dielectric, f90_dielectric) =
        specular(m, ior, &mut maps, textures, label, &mut ignored);
    emissive_texture_light(m, &maps, emission, &mut ignored);
    let material = match m.unlit() {
        true => unlit(base, ior, &mut maps),
        false => match m.transmission().filter(|t| t.transmission_factor() > 0.0) {
            Some(t) => Material {
                emission,
                attenuation,
                ..transmission(&t, base, roughness, ior, &mut maps, &mut ignored)
            },
            None => Material {
                emission,
                ior,
                ..metallic_roughness(base, metallic, roughness, f0_dielectric, f90_dielectric)
            },
        },
    };
    // glTF: "When this value is false, back-face culling is enabled." Glass needs its
    // back faces (rays leave through them).
    let single_sided = !m.double_sided() && maps.mapping != gt::MAPS_GLASS;
    Mapped {
        material: Material {
            single_sided: single_sided as u32,
            ..material
        },
        maps,
        ignored,
    }
}

/// Emission: emissiveFactor times KHR_materials_emissive_strength, each brought into
/// its range.
fn emission(m: &gltf::Material, ignored: &mut Vec<String>) -> [f32; 3] {
    // (The strength has no upper bound in its extension; 1e6 keeps sums finite.)
    let strength = in_range(
        ignored,
        "emissiveStrength",
        m.emissive_strength().unwrap_or(1.0),
        0.0,
        1e6,
    );
    m.emissive_factor()
        .map(|c| in_range(ignored, "an emissiveFactor component", c, 0.0, 1.0) * strength)
}

/// An emissive texture makes a surface glow where seen, but only its factor makes it a
/// light that is sampled: said in a warning.
fn emissive_texture_light(
    m: &gltf::Material,
    maps: &MaterialMaps,
    emission: [f32; 3],
    ignored: &mut Vec<String>,
) {
    if maps.emissive.texture != 0 && !m.unlit() && emission.iter().any(|&c| c > 0.0) {
        ignored.push(
            "light from its emissiveTexture (the surface glows where seen, but is not sampled as a light)"
                .into(),
        );
    }
}

/// KHR_materials_ior and KHR_materials_specular: the dielectric F0 and F90, as the
/// record's inputs and as the untextured material's values.
///
/// F0 from the IOR is ((n − 1)/(n + 1))²; the specular extension makes it
/// F0 = min(F0(ior)·specularColor, 1)·specular, F90 = specular (see the module header).
/// Without textures the material is final; with them the per-hit evaluation
/// (maps.glsl, cpu/maps.rs) multiplies the texels in first.
fn specular(
    m: &gltf::Material,
    ior: f32,
    maps: &mut MaterialMaps,
    textures: &mut TextureSet,
    label: &str,
    ignored: &mut Vec<String>,
) -> ([f32; 3], f32) {
    let f0_ior = ((ior - 1.0) / (ior + 1.0)).powi(2);
    maps.specular_f0 = [f0_ior; 3];
    maps.specular_factor = 1.0;
    if let Some(sp) = m.specular() {
        let color = sp
            .specular_color_factor()
            .map(|c| in_range(ignored, "a specularColorFactor component", c, 0.0, 1e3));
        maps.specular_f0 = color.map(|c| f0_ior * c);
        maps.specular_factor = sp.specular_factor().clamp(0.0, 1.0);
        maps.specular = slot(
            textures,
            label,
            sp.specular_texture()
                .map(|t| (t.texture(), t.tex_coord(), t.texture_transform())),
            "specularTexture",
            false,
        );
        maps.specular_color = slot(
            textures,
            label,
            sp.specular_color_texture()
                .map(|t| (t.texture(), t.tex_coord(), t.texture_transform())),
            "specularColorTexture",
            true,
        );
    }
    let f0_dielectric = maps.specular_f0.map(|c| c.min(1.0) * maps.specular_factor);
    let f90_dielectric = maps.specular_factor;
    if m.specular().is_some()
        && m.transmission()
            .is_some_and(|t| t.transmission_factor() > 0.0)
    {
        ignored.push(
            "KHR_materials_specular on a transmissive material (glass reflects by the exact dielectric Fresnel of its IOR)"
                .into(),
        );
    }
    (f0_dielectric, f90_dielectric)
}

/// KHR_materials_unlit: the base colour is what the camera sees, whatever the lights.
fn unlit(base: [f32; 3], ior: f32, maps: &mut MaterialMaps) -> Material {
    maps.mapping = gt::MAPS_UNLIT;
    Material {
        base_color: [0.0; 3],
        emission: base,
        kind: gt::MAT_DIFFUSE,
        ior,
        unlit: 1,
        ..Default::default()
    }
}

/// KHR_materials_transmission (a factor above 0): smooth, fully transmissive glass,
/// with a warning for what of it is not honoured.
fn transmission(
    t: &gltf::material::Transmission,
    base: [f32; 3],
    roughness: f32,
    ior: f32,
    maps: &mut MaterialMaps,
    ignored: &mut Vec<String>,
) -> Material {
    maps.mapping = gt::MAPS_GLASS;
    if t.transmission_texture().is_some() {
        ignored.push("transmissionTexture".into());
    }
    if t.transmission_factor() < 1.0 {
        ignored.push(format!(
            "transmissionFactor {} (rendered as fully transmissive glass)",
            t.transmission_factor()
        ));
    }
    if roughness > 0.0 {
        ignored.push(format!(
            "roughness {roughness} of a transmissive material (rendered smooth)"
        ));
    }
    transmissive(base, roughness, ior)
}

/// The normal texture's KHR_texture_transform. The crate models the extension on
/// texture infos but not on the normal texture: it is read from the raw JSON there
/// (same fields, same meaning).
fn normal_texture_transform(
    m: &gltf::Material,
    maps: &mut MaterialMaps,
    ignored: &mut Vec<String>,
) {
    let normal_transform = m.normal_texture().and_then(|n| {
        n.extensions()
            .and_then(|e| e.get("KHR_texture_transform").cloned())
    });
    if let (Some(t), true) = (normal_transform, maps.normal.texture != 0) {
        let pair = |k: &str, d: [f32; 2]| {
            t.get(k)
                .and_then(|v| v.as_array())
                .filter(|a| a.len() == 2)
                .map_or(d, |a| {
                    [0, 1].map(|i| a[i].as_f64().unwrap_or(d[i] as f64) as f32)
                })
        };
        let rotation = t.get("rotation").and_then(|v| v.as_f64()).unwrap_or(0.0) as f32;
        let (u, v) = super::textures::transform_rows(
            pair("offset", [0.0, 0.0]),
            rotation,
            pair("scale", [1.0, 1.0]),
        );
        maps.normal.u_row = u;
        maps.normal.v_row = v;
        match t.get("texCoord").and_then(|v| v.as_u64()) {
        Some(c @ 0..=1) => maps.normal.texcoord = c as u32,
        Some(c) => ignored.push(format!(
            "normalTexture's KHR_texture_transform texCoord {c} (only 0 and 1; the texture's own set is used)"
        )),
        None => {}
    }
    }
}

/// MASK: cut out where alpha < alphaCutoff, for camera and shadow rays alike. BLEND
/// has no order-independent meaning in a ray tracer without transparency: read as MASK
/// at 0.5 (said in a warning). A cutoff ≤ 0 passes every alpha (≥ 0): the same as
/// opaque, which is what a cutoff of 0 means in the record.
fn alpha_mode(m: &gltf::Material, maps: &mut MaterialMaps, ignored: &mut Vec<String>) {
    match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => {}
        gltf::material::AlphaMode::Mask => maps.alpha_cutoff = m.alpha_cutoff().unwrap_or(0.5),
        gltf::material::AlphaMode::Blend => {
            maps.alpha_cutoff = 0.5;
            ignored.push(
                "alphaMode BLEND's partial transparency (cut out at alpha 0.5 as MASK)".into(),
            );
        }
    }
}

/// KHR_materials_volume: after a distance `attenuationDistance` inside, the light is
/// tinted by `attenuationColor`: σ = −ln(colour)/distance (Beer–Lambert), per channel.
/// The thickness factor stands in for geometry a rasteriser lacks: a ray tracer has it.
fn volume_attenuation(m: &gltf::Material, ignored: &mut Vec<String>) -> [f32; 3] {
    let mut attenuation = [0.0f32; 3];
    if let Some(v) = m.volume() {
        let d = v.attenuation_distance();
        if d.is_finite() && d > 0.0 {
            attenuation = v
                .attenuation_color()
                .map(|c| -(c.clamp(1e-6, 1.0)).ln() / d);
        }
        if v.thickness_texture().is_some() {
            ignored.push("thicknessTexture (the real geometry is used)".into());
        }
    }
    attenuation
}

/// Whether a record changes anything beyond the material's own fields: a texture in
/// some slot, or a cutoff.
pub fn maps_used(m: &MaterialMaps) -> bool {
    m.slots().iter().any(|s| s.texture != 0) || m.alpha_cutoff > 0.0
}

/// glTF's default material (no `material` on a primitive): white, metallic 1, roughness 1.
pub fn default_material() -> Material {
    Material {
        // glTF's default is doubleSided: false.
        single_sided: 1,
        ..metallic_roughness([1.0; 3], 1.0, 1.0, [0.04; 3], 1.0)
    }
}

/// The inputs of [`default_material`] (for vertex colours on it).
pub fn default_maps() -> MaterialMaps {
    MaterialMaps {
        base_color_factor: [1.0; 4],
        specular_f0: [0.04; 3],
        specular_factor: 1.0,
        metallic_factor: 1.0,
        roughness_factor: 1.0,
        normal_scale: 1.0,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metallic_roughness_follows_appendix_b() {
        let base = [0.8, 0.4, 0.2];
        // Dielectric: all diffuse colour, F0 = 0.04; metal: no diffuse, F0 = base.
        let d = metallic_roughness(base, 0.0, 0.5, [0.04; 3], 1.0);
        assert_eq!((d.base_color, d.specular), (base, [0.04; 3]));
        let m = metallic_roughness(base, 1.0, 0.5, [0.04; 3], 1.0);
        assert_eq!((m.base_color, m.specular), ([0.0; 3], base));
        // Half metallic: halfway (Schlick is linear in F0, so this is exact).
        let h = metallic_roughness(base, 0.5, 0.5, [0.04; 3], 1.0);
        assert!((h.specular[0] - 0.42).abs() < 1e-6 && (h.base_color[0] - 0.4).abs() < 1e-6);
        // α = roughness², clamped; smooth surfaces get a mirror ray fading out at SMOOTH_ROUGHNESS.
        assert_eq!(d.roughness, 0.25);
        let s = metallic_roughness(base, 0.0, 0.0, [0.04; 3], 1.0);
        assert_eq!(
            (s.kind, s.reflectance, s.roughness),
            (gt::MAT_METAL, 1.0, gt::MIN_ROUGHNESS)
        );
        assert_eq!(d.kind, gt::MAT_DIFFUSE);
    }
}
