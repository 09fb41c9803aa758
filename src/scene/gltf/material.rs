//! glTF materials → ashray materials (the mapping table is in docs/gltf.md).
//!
//! pbrMetallicRoughness maps onto the BRDF of glTF's Appendix B: GGX with α =
//! roughness², height-correlated Smith visibility, Schlick Fresnel with
//! F₀ = mix(0.04, baseColor, metallic) and the diffuse term (1 − F)·c_diff/π with
//! c_diff = baseColor·(1 − metallic) (`MODEL_GGX` + `FRESNEL_SCHLICK`). Smooth surfaces
//! (roughness below [`SMOOTH`]) also get a mirror-reflection ray weighted by the same
//! Fresnel term. Everything a material sets that the mapping cannot honour is
//! reported as a warning.
use crate::gpu_types::{self as gt, Material};

/// Blinn-Phong exponent for a glTF roughness: α = roughness² (the glTF convention),
/// m = 2/α² − 2 (the usual Blinn-Phong ↔ Beckmann correspondence, Walter et al. 2007),
/// clamped to [1, 10000] so that roughness 1 stays a broad lobe and roughness 0 finite.
/// Used for the highlight of glass, whose direct light is not the GGX model.
pub fn blinn_exponent(roughness: f32) -> f32 {
    let a = (roughness * roughness).max(1e-4);
    (2.0 / (a * a) - 2.0).clamp(1.0, 10_000.0)
}

/// GGX α for a glTF roughness: roughness², at least [`gt::MIN_ROUGHNESS`].
pub fn ggx_alpha(roughness: f32) -> f32 {
    (roughness * roughness).max(gt::MIN_ROUGHNESS)
}

/// Roughness below which a surface gets a mirror reflection ray; its weight fades from
/// F at roughness 0 to 0 here, where the GGX lobe alone carries the reflection.
pub const SMOOTH: f32 = 0.25;

/// The metallic-roughness material: glTF's BRDF for direct light and, when smooth, a
/// Fresnel-weighted mirror ray. `f0_dielectric` is F₀ of the non-metal part (0.04 at
/// IOR 1.5, changed by KHR_materials_ior and KHR_materials_specular).
pub fn metallic_roughness(
    base: [f32; 3],
    metallic: f32,
    roughness: f32,
    f0_dielectric: [f32; 3],
) -> Material {
    let metallic = metallic.clamp(0.0, 1.0);
    let mix = |d: f32, m: f32| d * (1.0 - metallic) + m * metallic;
    let smooth = roughness < SMOOTH;
    Material {
        base_color: base.map(|c| c * (1.0 - metallic)),
        kind: if smooth {
            gt::MAT_METAL
        } else {
            gt::MAT_DIFFUSE
        },
        reflectance: if smooth {
            1.0 - roughness / SMOOTH
        } else {
            0.0
        },
        specular: [0, 1, 2].map(|i| mix(f0_dielectric[i], base[i])),
        model: gt::MODEL_GGX,
        fresnel: gt::FRESNEL_SCHLICK,
        roughness: ggx_alpha(roughness),
        ior: 1.5,
        ..Default::default()
    }
}

pub struct Mapped {
    pub material: Material,
    /// Things the material asks for that are ignored, e.g. "baseColorTexture".
    pub ignored: Vec<String>,
}

pub fn map(m: &gltf::Material) -> Mapped {
    let mut ignored = Vec::new();
    let pbr = m.pbr_metallic_roughness();
    let [r, g, b, _a] = pbr.base_color_factor();
    let base = [r, g, b];
    let metallic = pbr.metallic_factor();
    let roughness = pbr.roughness_factor().clamp(0.0, 1.0);
    let strength = m.emissive_strength().unwrap_or(1.0);
    let emission = m.emissive_factor().map(|c| c * strength);
    let ior = m.ior().unwrap_or(1.5);
    let mut tex = |present: bool, name: &str| {
        if present {
            ignored.push(format!("{name} (textures are not supported yet)"));
        }
    };
    tex(pbr.base_color_texture().is_some(), "baseColorTexture");
    tex(
        pbr.metallic_roughness_texture().is_some(),
        "metallicRoughnessTexture",
    );
    tex(m.normal_texture().is_some(), "normalTexture");
    tex(m.emissive_texture().is_some(), "emissiveTexture");
    if m.occlusion_texture().is_some() {
        ignored.push("occlusionTexture (ambient occlusion has no place in a ray tracer)".into());
    }
    match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => {}
        mode => ignored.push(format!("alphaMode {mode:?} (rendered opaque)")),
    }
    // KHR_materials_volume: after a distance `attenuationDistance` inside, the light
    // is tinted by `attenuationColor`: σ = −ln(colour)/distance (Beer–Lambert). The
    // thickness factor stands in for geometry a rasteriser lacks: a ray tracer has it.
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
    // Dielectric F0 from the IOR, ((n − 1)/(n + 1))², scaled by KHR_materials_specular
    // (glTF: min(F0·specularColor, 1)·specularFactor). Its F90 (= specularFactor) has no
    // place in Schlick with F90 = 1: a factor below 1 scales F0 only.
    let f0_ior = ((ior - 1.0) / (ior + 1.0)).powi(2);
    let mut f0_dielectric = [f0_ior; 3];
    if let Some(sp) = m.specular() {
        let color = sp.specular_color_factor();
        let factor = sp.specular_factor();
        f0_dielectric = [0, 1, 2].map(|i| (f0_ior * color[i]).min(1.0) * factor);
        if sp.specular_texture().is_some() || sp.specular_color_texture().is_some() {
            ignored.push("KHR_materials_specular textures".into());
        }
        if factor < 1.0 {
            ignored.push(format!(
                "specularFactor {factor} at grazing angles (F90 stays 1; F0 is scaled)"
            ));
        }
    }

    let material = if m.unlit() {
        // Unlit: the base colour is what the camera sees, whatever the lights.
        Material {
            base_color: [0.0; 3],
            emission: base,
            kind: gt::MAT_DIFFUSE,
            ior,
            unlit: 1,
            ..Default::default()
        }
    } else if let Some(t) = m.transmission().filter(|t| t.transmission_factor() > 0.0) {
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
        Material {
            base_color: base,
            kind: gt::MAT_GLASS,
            ior,
            emission,
            specular: [0.5; 3],
            shininess: blinn_exponent(roughness),
            attenuation,
            ..Default::default()
        }
    } else {
        Material {
            emission,
            ior,
            ..metallic_roughness(base, metallic, roughness, f0_dielectric)
        }
    };
    Mapped { material, ignored }
}

/// glTF's default material (no `material` on a primitive): white, metallic 1, roughness 1.
pub fn default_material() -> Material {
    metallic_roughness([1.0; 3], 1.0, 1.0, [0.04; 3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metallic_roughness_follows_appendix_b() {
        let base = [0.8, 0.4, 0.2];
        // Dielectric: all diffuse colour, F0 = 0.04; metal: no diffuse, F0 = base.
        let d = metallic_roughness(base, 0.0, 0.5, [0.04; 3]);
        assert_eq!((d.base_color, d.specular), (base, [0.04; 3]));
        let m = metallic_roughness(base, 1.0, 0.5, [0.04; 3]);
        assert_eq!((m.base_color, m.specular), ([0.0; 3], base));
        // Half metallic: halfway (Schlick is linear in F0, so this is exact).
        let h = metallic_roughness(base, 0.5, 0.5, [0.04; 3]);
        assert!((h.specular[0] - 0.42).abs() < 1e-6 && (h.base_color[0] - 0.4).abs() < 1e-6);
        // α = roughness², clamped; smooth surfaces get a mirror ray fading out at SMOOTH.
        assert_eq!(d.roughness, 0.25);
        let s = metallic_roughness(base, 0.0, 0.0, [0.04; 3]);
        assert_eq!(
            (s.kind, s.reflectance, s.roughness),
            (gt::MAT_METAL, 1.0, gt::MIN_ROUGHNESS)
        );
        assert_eq!(d.kind, gt::MAT_DIFFUSE);
    }

    #[test]
    fn exponent_falls_with_roughness() {
        assert_eq!(blinn_exponent(1.0), 1.0);
        assert_eq!(blinn_exponent(0.0), 10_000.0);
        assert!(blinn_exponent(0.3) > blinn_exponent(0.5));
        // α = 0.25 → 2/0.0625 − 2 = 30.
        assert!((blinn_exponent(0.5) - 30.0).abs() < 1e-3);
    }
}
