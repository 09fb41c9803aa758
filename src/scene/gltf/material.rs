//! glTF materials → ashray materials (the mapping table is in docs/gltf.md).
//!
//! ashray's shading models are Lambert + Blinn-Phong for direct light plus mirror /
//! Fresnel / refraction rays; glTF's metallic-roughness BRDF is not implemented yet, so
//! this is an approximation, chosen so that smooth materials reflect, rough ones do not,
//! and highlights widen with roughness. Everything a material sets that the mapping
//! cannot honour is reported as a warning.
use crate::gpu_types::{self as gt, Material};

/// Blinn-Phong exponent for a glTF roughness: α = roughness² (the glTF convention),
/// m = 2/α² − 2 (the usual Blinn-Phong ↔ Beckmann correspondence, Walter et al. 2007),
/// clamped to [1, 10000] so that roughness 1 stays a broad lobe and roughness 0 finite.
pub fn blinn_exponent(roughness: f32) -> f32 {
    let a = (roughness * roughness).max(1e-4);
    (2.0 / (a * a) - 2.0).clamp(1.0, 10_000.0)
}

/// Roughness below which a surface gets a mirror (or Fresnel) reflection ray.
pub const SMOOTH: f32 = 0.25;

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
    if m.specular().is_some() {
        ignored.push("KHR_materials_specular".into());
    }

    let material = if m.unlit() {
        // Unlit: the base colour is what the camera sees, whatever the lights.
        Material {
            base_color: [0.0; 3],
            emission: base,
            kind: gt::MAT_DIFFUSE,
            ior,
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
    } else if metallic >= 0.5 {
        // Metal: F0 = base colour; a mirror ray only when smooth.
        Material {
            base_color: base,
            kind: gt::MAT_METAL,
            reflectance: if roughness < SMOOTH {
                1.0 - roughness / SMOOTH * 0.5
            } else {
                0.0
            },
            specular: base,
            shininess: blinn_exponent(roughness),
            emission,
            ior,
            ..Default::default()
        }
    } else {
        // Dielectric: Lambert base with the glTF F0 = 0.04 specular; a Fresnel-weighted
        // reflection ray (a "coat") when smooth.
        Material {
            base_color: base,
            kind: if roughness < SMOOTH {
                gt::MAT_COAT
            } else {
                gt::MAT_DIFFUSE
            },
            specular: [0.04; 3],
            shininess: blinn_exponent(roughness),
            emission,
            ior,
            ..Default::default()
        }
    };
    if metallic > 0.0 && metallic < 1.0 && metallic != 0.5 && !m.unlit() {
        ignored.push(format!(
            "metallicFactor {metallic} (rounded to {})",
            if metallic >= 0.5 { 1 } else { 0 }
        ));
    }
    Mapped { material, ignored }
}

/// glTF's default material (no `material` on a primitive): white, metallic 1, roughness 1.
pub fn default_material() -> Material {
    Material {
        base_color: [1.0; 3],
        kind: gt::MAT_METAL,
        reflectance: 0.0,
        specular: [1.0; 3],
        shininess: blinn_exponent(1.0),
        ior: 1.5,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponent_falls_with_roughness() {
        assert_eq!(blinn_exponent(1.0), 1.0);
        assert_eq!(blinn_exponent(0.0), 10_000.0);
        assert!(blinn_exponent(0.3) > blinn_exponent(0.5));
        // α = 0.25 → 2/0.0625 − 2 = 30.
        assert!((blinn_exponent(0.5) - 30.0).abs() < 1e-3);
    }
}
