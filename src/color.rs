//! Colour conversions: the sRGB transfer curve exactly as IEC 61966-2-1 defines it
//! (piecewise, not a plain gamma 2.2).

/// Linear → sRGB-encoded, both in `[0, 1]` (input clamped).
pub fn srgb_encode(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB-encoded → linear.
pub fn srgb_decode(c: f32) -> f32 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear float → 8-bit sRGB, rounding to nearest.
pub fn to_srgb8(c: f32) -> u8 {
    // NaN maps to 0 through `clamp`'s NaN propagation + `as` saturation; the renderer
    // never produces NaN (tests check), this is only defence in depth.
    (srgb_encode(c) * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_matches_the_formula_at_known_points() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        // Linear segment.
        assert!((srgb_encode(0.002) - 0.02584).abs() < 1e-6);
        // Mid grey 0.5 linear → 0.7353585 (1.055·0.5^(1/2.4) − 0.055).
        assert!((srgb_encode(0.5) - 0.735_358_5).abs() < 1e-5);
        // It is not gamma 2.2: 0.5^(1/2.2) = 0.7297.
        assert!((srgb_encode(0.5) - 0.5f32.powf(1.0 / 2.2)).abs() > 0.005);
        // The two pieces meet continuously at the breakpoint.
        let b = 0.003_130_8f32;
        assert!((12.92 * b - (1.055 * b.powf(1.0 / 2.4) - 0.055)).abs() < 1e-6);
    }

    #[test]
    fn decode_inverts_encode() {
        for i in 0..=1000 {
            let c = i as f32 / 1000.0;
            let rt = srgb_decode(srgb_encode(c));
            assert!((rt - c).abs() < 2e-6, "c={c} rt={rt}");
        }
        assert_eq!(to_srgb8(0.0), 0);
        assert_eq!(to_srgb8(1.0), 255);
        assert_eq!(to_srgb8(7.0), 255);
        assert_eq!(to_srgb8(-1.0), 0);
    }
}
