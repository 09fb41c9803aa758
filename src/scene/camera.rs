//! The look-at pinhole camera (and its orthographic variant); the formulas are in
//! docs/theory.md, "Camera and primary rays".
use glam::Vec3;

use super::SceneError;

/// A look-at camera: `eye`, `center`, `up` and the vertical field of view.
///
/// The horizontal field of view follows the image aspect,
/// `fovx = 2·atan(aspect·tan(fovy/2))`, as for glTF cameras in the notes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub center: Vec3,
    pub up: Vec3,
    pub fovy_deg: f32,
    /// `Some(h)`: an orthographic camera whose view is `2h` high (and `2h·aspect`
    /// wide); rays start on the image plane and all run along `−w`. `None`: the
    /// pinhole camera with `fovy_deg`.
    pub ortho_half_height: Option<f32>,
}

/// The orthonormal camera frame `u, v, w` plus the half-angle tangents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraBasis {
    pub eye: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    pub w: Vec3,
    /// Perspective: tan(fovx/2), tan(fovy/2). Orthographic: the half width and half
    /// height of the view, which play the same role in the pixel formula.
    pub tan_half_fovx: f32,
    pub tan_half_fovy: f32,
    pub orthographic: bool,
}

impl Camera {
    /// Builds `w = (eye − center)/‖eye − center‖`, `u = (up × w)/‖up × w‖`, `v = w × u`.
    ///
    /// Fails (instead of producing a NaN image) when the view direction is zero, `up`
    /// is parallel to it, or the field of view is not in (0°, 180°).
    pub fn basis(&self, width: u32, height: u32) -> Result<CameraBasis, SceneError> {
        let bad = |why: String| Err(SceneError::InvalidCamera(why));
        if !(self.eye.is_finite() && self.center.is_finite() && self.up.is_finite()) {
            return bad("eye, center and up must be finite".into());
        }
        if let Some(h) = self.ortho_half_height {
            if !(h.is_finite() && h > 0.0) {
                return bad(format!(
                    "orthographic half height {h} must be finite and > 0"
                ));
            }
        } else if !(self.fovy_deg > 0.0 && self.fovy_deg < 180.0) {
            return bad(format!(
                "vertical field of view {}° is not in (0°, 180°)",
                self.fovy_deg
            ));
        }
        let view = self.eye - self.center;
        if view.length() <= f32::MIN_POSITIVE || !view.length().is_finite() {
            return bad("eye and center coincide: no view direction".into());
        }
        let w = view / view.length();
        let up_len = self.up.length();
        let cross = self.up.cross(w);
        // Relative test: |up × w| = |up|·sin(angle). Below ~1e-6 rad the normalised `u`
        // is dominated by rounding, i.e. up ∥ view for any practical purpose.
        if up_len == 0.0 || cross.length() <= 1e-6 * up_len {
            return bad(format!(
                "up {:?} is parallel to the view direction {:?}",
                self.up.to_array(),
                (-w).to_array()
            ));
        }
        let u = cross / cross.length();
        let v = w.cross(u);
        let tan_half_fovy = match self.ortho_half_height {
            Some(h) => h,
            None => (self.fovy_deg.to_radians() * 0.5).tan(),
        };
        let aspect = width as f32 / height as f32;
        let tan_half_fovx = aspect * tan_half_fovy;
        Ok(CameraBasis {
            eye: self.eye,
            u,
            v,
            w,
            tan_half_fovx,
            tan_half_fovy,
            orthographic: self.ortho_half_height.is_some(),
        })
    }
}

impl CameraBasis {
    /// The textbook pinhole formula, literally: for pixel coordinates `(i, j)` (continuous; pixel
    /// centres at `+0.5`, `j` downwards), `α = tan(fovx/2)·(i − W/2)/(W/2)`,
    /// `β = tan(fovy/2)·(H/2 − j)/(H/2)`, `d = normalize(α u + β v − w)`.
    ///
    /// The renderers use the algebraically equal pre-scaled form in
    /// `PushConstants` (see `gpu_types.rs`); the tests check the two agree.
    pub fn seed_formula_dir(&self, i: f32, j: f32, width: u32, height: u32) -> Vec3 {
        let hw = width as f32 / 2.0;
        let hh = height as f32 / 2.0;
        let alpha = self.tan_half_fovx * (i - hw) / hw;
        let beta = self.tan_half_fovy * (hh - j) / hh;
        let p = self.eye + alpha * self.u + beta * self.v - self.w;
        (p - self.eye).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            eye: Vec3::new(0.0, 0.0, 5.0),
            center: Vec3::ZERO,
            up: Vec3::Y,
            fovy_deg: 90.0,
            ortho_half_height: None,
        }
    }

    #[test]
    fn basis_is_orthonormal_and_right_handed() {
        let c = Camera {
            eye: Vec3::new(1.0, 2.0, 3.0),
            center: Vec3::new(-2.0, 0.5, 0.0),
            up: Vec3::new(0.1, 1.0, 0.0),
            fovy_deg: 45.0,
            ortho_half_height: None,
        };
        let b = c.basis(640, 480).unwrap();
        for (x, y) in [(b.u, b.v), (b.v, b.w), (b.u, b.w)] {
            assert!(x.dot(y).abs() < 1e-6);
        }
        for x in [b.u, b.v, b.w] {
            assert!((x.length() - 1.0).abs() < 1e-6);
        }
        assert!((b.u.cross(b.v) - b.w).length() < 1e-6);
        // Looks along −w, towards the centre.
        assert!((-b.w - (c.center - c.eye).normalize()).length() < 1e-6);
    }

    #[test]
    fn pixel_rays_follow_the_seed_formula() {
        let b = cam().basis(200, 100).unwrap();
        // Centre of the image looks straight down −z.
        let d = b.seed_formula_dir(100.0, 50.0, 200, 100);
        assert!((d - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
        // Top edge middle: β = tan(45°) = 1 → direction (0, 1, −1)/√2.
        let d = b.seed_formula_dir(100.0, 0.0, 200, 100);
        assert!((d - Vec3::new(0.0, 1.0, -1.0).normalize()).length() < 1e-6);
        // Right edge: α = tan(fovx/2) = aspect·tan(fovy/2) = 2.
        let d = b.seed_formula_dir(200.0, 50.0, 200, 100);
        assert!((d - Vec3::new(2.0, 0.0, -1.0).normalize()).length() < 1e-6);
        assert!((b.tan_half_fovx - 2.0).abs() < 1e-6);
    }

    #[test]
    fn orthographic_views_have_the_given_half_height() {
        let mut c = cam();
        c.ortho_half_height = Some(2.0);
        let b = c.basis(300, 100).unwrap();
        assert!(b.orthographic);
        assert_eq!((b.tan_half_fovy, b.tan_half_fovx), (2.0, 6.0));
        c.ortho_half_height = Some(0.0);
        assert!(c.basis(4, 4).is_err());
        c.ortho_half_height = Some(f32::NAN);
        assert!(c.basis(4, 4).is_err());
    }

    #[test]
    fn invalid_cameras_are_errors_not_nans() {
        let mut c = cam();
        c.up = Vec3::new(0.0, 0.0, 2.0);
        assert!(matches!(c.basis(4, 4), Err(SceneError::InvalidCamera(_))));
        c = cam();
        c.center = c.eye;
        assert!(c.basis(4, 4).is_err());
        c = cam();
        c.fovy_deg = 180.0;
        assert!(c.basis(4, 4).is_err());
        c.fovy_deg = 0.0;
        assert!(c.basis(4, 4).is_err());
        c = cam();
        c.up = Vec3::ZERO;
        assert!(c.basis(4, 4).is_err());
        c = cam();
        c.eye.x = f32::NAN;
        assert!(c.basis(4, 4).is_err());
    }
}
