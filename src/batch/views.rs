//! Where the cameras of a many-view render come from: the scene's glTF cameras, an
//! orbit around its bounds, or a file of poses (ashray's own list, nerfstudio's
//! `camera_path.json`, or an instant-ngp / nerfstudio `transforms.json`).
use std::path::Path;

use anyhow::{bail, Context, Result};
use glam::{DMat4, DVec3, Vec3};
use serde::Deserialize;

use crate::scene::{Camera, WorldFrame};

/// One image to render: a camera in the scene's coordinates.
#[derive(Clone, Debug)]
pub struct View {
    /// Position in the whole view list, before sharding or skipping: the `#` of the
    /// output name.
    pub index: usize,
    /// For messages: where the view came from.
    pub label: String,
    pub camera: Camera,
    /// The image's width/height where the view fixes it (a glTF camera's aspect, a
    /// file's image size); `None` follows the render's size.
    pub aspect_ratio: Option<f32>,
}

/// `--orbit`: `count` views per elevation, evenly spaced in azimuth around the up axis
/// (+Y, glTF's up), all looking at the centre of `bounds`.
#[derive(Clone, Debug)]
pub struct Orbit {
    pub count: usize,
    /// Degrees above the horizontal plane through the centre, one ring each.
    pub elevations: Vec<f32>,
    /// Distance from the centre as a multiple of the bounding radius; `None`: far
    /// enough that the bounding sphere fits the vertical field of view.
    pub distance: Option<f32>,
    pub fovy_deg: f32,
}

impl Orbit {
    /// The views, ring by ring; the first view of each ring looks along −Z (from +Z,
    /// where a scene without a camera is framed from), and azimuth grows towards +X.
    pub fn views(&self, bounds: (Vec3, Vec3)) -> Result<Vec<View>> {
        if self.count == 0 {
            bail!("--orbit 0: give the number of views per ring (at least 1)");
        }
        if !(self.fovy_deg > 0.0 && self.fovy_deg < 180.0) {
            bail!(
                "--fov {}: the field of view must be in (0°, 180°)",
                self.fovy_deg
            );
        }
        let (lo, hi) = bounds;
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-6);
        let factor = match self.distance {
            Some(d) if d.is_finite() && d > 0.0 => d,
            Some(d) => bail!("--distance {d}: give a positive multiple of the bounding radius"),
            None => 1.05 / (self.fovy_deg.to_radians() * 0.5).sin(),
        };
        let mut views = Vec::with_capacity(self.count * self.elevations.len());
        for &el in &self.elevations {
            if !(el.is_finite() && el.abs() < 90.0) {
                bail!("--elevation {el}: use angles strictly between -90° and 90° (at the poles the up axis is the view direction)");
            }
            for k in 0..self.count {
                let az = (k as f64 / self.count as f64) * std::f64::consts::TAU;
                let el_r = (el as f64).to_radians();
                let dir = DVec3::new(el_r.cos() * az.sin(), el_r.sin(), el_r.cos() * az.cos());
                let eye = center.as_dvec3() + dir * (radius * factor) as f64;
                views.push(View {
                    index: views.len(),
                    label: format!(
                        "orbit view {} (azimuth {:.1}°, elevation {el}°)",
                        views.len(),
                        az.to_degrees()
                    ),
                    camera: Camera {
                        eye: eye.as_vec3(),
                        center,
                        up: Vec3::Y,
                        fovy_deg: self.fovy_deg,
                        ortho_half_height: None,
                    },
                    aspect_ratio: None,
                });
            }
        }
        Ok(views)
    }
}

/// One pose of an ashray views file: a look-at camera or a camera-to-world matrix.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileView {
    eye: Option<[f64; 3]>,
    center: Option<[f64; 3]>,
    up: Option<[f64; 3]>,
    /// Camera-to-world, OpenGL axes (the camera looks down its −Z, +Y up), as 4 rows
    /// of 4 or 16 numbers row by row.
    camera_to_world: Option<Matrix>,
    /// Vertical field of view in degrees.
    fov: Option<f32>,
    name: Option<String>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Matrix {
    Rows([[f64; 4]; 4]),
    Flat([f64; 16]),
}

impl Matrix {
    fn to_mat4(&self) -> DMat4 {
        let rows = match self {
            Matrix::Rows(r) => *r,
            Matrix::Flat(f) => std::array::from_fn(|i| std::array::from_fn(|j| f[4 * i + j])),
        };
        // glam builds from columns; the files list rows.
        DMat4::from_cols_array_2d(&rows).transpose()
    }
}

/// The files `--views` reads, told apart by their keys.
#[derive(Deserialize)]
#[serde(untagged)]
enum ViewsFile {
    /// ashray's own: `{"views": [...]}` or a bare list.
    Ashray {
        views: Vec<FileView>,
    },
    List(Vec<FileView>),
    /// nerfstudio's `camera_path.json` (from its viewer's camera path editor).
    CameraPath {
        camera_path: Vec<PathKeyframe>,
        render_width: Option<f64>,
        render_height: Option<f64>,
    },
    /// instant-ngp / nerfstudio `transforms.json` (what `--transforms` writes).
    Transforms {
        frames: Vec<TransformsFrame>,
        camera_angle_x: Option<f64>,
        fl_y: Option<f64>,
        h: Option<f64>,
        w: Option<f64>,
    },
}

#[derive(Deserialize)]
struct PathKeyframe {
    camera_to_world: Matrix,
    /// Vertical field of view, degrees.
    fov: Option<f64>,
    aspect: Option<f64>,
}

#[derive(Deserialize)]
struct TransformsFrame {
    transform_matrix: Matrix,
    file_path: Option<String>,
    fl_y: Option<f64>,
    camera_angle_x: Option<f64>,
}

/// A camera from a camera-to-world matrix with OpenGL axes, in file coordinates.
fn from_c2w(m: DMat4, fovy_deg: f32, frame: &WorldFrame) -> Result<Camera> {
    if !m.is_finite() {
        bail!("the matrix has a non-finite entry");
    }
    let eye = m.w_axis.truncate();
    let forward = -m.z_axis.truncate();
    let up = m.y_axis.truncate();
    if forward.length() < 1e-12 {
        bail!("the matrix's third column (the camera's back axis) is zero");
    }
    Ok(Camera {
        eye: frame.to_scene(eye),
        center: frame.to_scene(eye + forward.normalize()),
        up: up.as_vec3(),
        fovy_deg,
        ortho_half_height: None,
    })
}

/// Reads a views file: poses in the coordinates of the scene file, mapped to the
/// loaded scene's by `frame`. `default_fovy` applies where a pose gives none;
/// `aspect` is the render's (for files that give the horizontal field of view).
pub fn read_file(
    path: &Path,
    frame: &WorldFrame,
    default_fovy: f32,
    aspect: f32,
) -> Result<Vec<View>> {
    let name = path.display();
    let meta =
        std::fs::metadata(path).with_context(|| format!("{name}: cannot read the views file"))?;
    if !meta.is_file() {
        bail!("{name}: the views file is not a regular file");
    }
    // Poses are a few hundred bytes each: 256 MiB is a million views and more.
    if meta.len() > 256 << 20 {
        bail!(
            "{name}: a views file of {} MB is more than the 256 MiB ashray reads",
            meta.len() >> 20
        );
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{name}: cannot read the views file"))?;
    let file: ViewsFile = serde_json::from_str(&text).with_context(|| {
        format!(
            "{name}: not a views file: expected {{\"views\": [...]}} (eye/center/up or \
             camera_to_world, fov), a nerfstudio camera_path.json or a transforms.json"
        )
    })?;
    let mut views = Vec::new();
    let mut push =
        |label: String, camera: Result<Camera>, aspect_ratio: Option<f32>| -> Result<()> {
            let camera = camera.with_context(|| format!("{name}: {label}"))?;
            // Every pose is checked now, not when its turn comes after hours of rendering.
            camera
                .basis(16, 16)
                .with_context(|| format!("{name}: {label}"))?;
            views.push(View {
                index: views.len(),
                label: format!("{name} {label}"),
                camera,
                aspect_ratio,
            });
            Ok(())
        };
    match file {
        ViewsFile::Ashray { views: list } | ViewsFile::List(list) => {
            for (i, v) in list.into_iter().enumerate() {
                let label = match &v.name {
                    Some(n) => format!("view {i} ({n})"),
                    None => format!("view {i}"),
                };
                let fovy = v.fov.unwrap_or(default_fovy);
                let camera = match (v.eye, v.center, &v.camera_to_world) {
                    (Some(eye), Some(center), None) => {
                        let eye = DVec3::from(eye);
                        let center = DVec3::from(center);
                        Ok(Camera {
                            eye: frame.to_scene(eye),
                            center: frame.to_scene(center),
                            up: v.up.map(|u| DVec3::from(u).as_vec3()).unwrap_or(Vec3::Y),
                            fovy_deg: fovy,
                            ortho_half_height: None,
                        })
                    }
                    (None, None, Some(m)) if v.up.is_none() => from_c2w(m.to_mat4(), fovy, frame),
                    _ => Err(anyhow::anyhow!(
                        "give either eye and center (and optionally up), or camera_to_world"
                    )),
                };
                push(label, camera, None)?;
            }
        }
        ViewsFile::CameraPath {
            camera_path,
            render_width,
            render_height,
        } => {
            let file_aspect = match (render_width, render_height) {
                (Some(w), Some(h)) if w > 0.0 && h > 0.0 => Some((w / h) as f32),
                _ => None,
            };
            for (i, k) in camera_path.into_iter().enumerate() {
                let fovy = k.fov.map(|f| f as f32).unwrap_or(default_fovy);
                let aspect = k.aspect.map(|a| a as f32).or(file_aspect);
                push(
                    format!("camera_path[{i}]"),
                    from_c2w(k.camera_to_world.to_mat4(), fovy, frame),
                    aspect,
                )?;
            }
        }
        ViewsFile::Transforms {
            frames,
            camera_angle_x,
            fl_y,
            h,
            w,
        } => {
            let file_aspect = match (w, h) {
                (Some(w), Some(h)) if w > 0.0 && h > 0.0 => Some(w / h),
                _ => None,
            };
            let a = file_aspect.unwrap_or(aspect as f64);
            // The vertical field of view from fl_y and h where given, else from the
            // horizontal camera_angle_x and the aspect.
            let fovy = |fl: Option<f64>, ax: Option<f64>| -> f32 {
                match (fl, h, ax) {
                    (Some(f), Some(h), _) if f > 0.0 => {
                        (2.0 * (0.5 * h / f).atan()).to_degrees() as f32
                    }
                    (_, _, Some(ax)) => (2.0 * ((ax * 0.5).tan() / a).atan()).to_degrees() as f32,
                    _ => default_fovy,
                }
            };
            for (i, f) in frames.into_iter().enumerate() {
                let label = match &f.file_path {
                    Some(p) => format!("frames[{i}] ({p})"),
                    None => format!("frames[{i}]"),
                };
                let fy = fovy(f.fl_y.or(fl_y), f.camera_angle_x.or(camera_angle_x));
                push(
                    label,
                    from_c2w(f.transform_matrix.to_mat4(), fy, frame),
                    file_aspect.map(|a| a as f32),
                )?;
            }
        }
    }
    if views.is_empty() {
        bail!("{name}: the file holds no views");
    }
    Ok(views)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(json: &str) -> tempfile::NamedTempFile {
        let f = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(f.path(), json).unwrap();
        f
    }

    #[test]
    fn an_orbit_circles_the_bounds_at_the_fitting_distance() {
        let o = Orbit {
            count: 4,
            elevations: vec![0.0, 30.0],
            distance: None,
            fovy_deg: 60.0,
        };
        let b = (Vec3::new(-1.0, -1.0, -1.0), Vec3::new(3.0, 1.0, 1.0));
        let views = o.views(b).unwrap();
        assert_eq!(views.len(), 8);
        let c = Vec3::new(1.0, 0.0, 0.0);
        let want = 6f32.sqrt() * 1.05 / 30f32.to_radians().sin();
        for v in &views {
            assert_eq!(v.camera.center, c);
            assert!(((v.camera.eye - c).length() - want).abs() < 1e-4);
        }
        // First view from +Z, the second a quarter turn on towards +X.
        assert!((views[0].camera.eye - (c + Vec3::Z * want)).length() < 1e-4);
        assert!((views[1].camera.eye - (c + Vec3::X * want)).length() < 1e-4);
        // The second ring is 30° up.
        let d = (views[4].camera.eye - c).normalize();
        assert!((d.y - 0.5).abs() < 1e-5, "{d}");
        assert!(Orbit {
            elevations: vec![90.0],
            ..o.clone()
        }
        .views(b)
        .is_err());
        assert!(Orbit { count: 0, ..o }.views(b).is_err());
    }

    #[test]
    fn views_files_of_each_kind_read_alike() {
        let frame = WorldFrame {
            origin: DVec3::new(10.0, 0.0, 0.0),
            scale: 0.5,
        };
        // A camera at (10, 0, 4) in the file looking down −Z: the same pose written three
        // ways (look-at, row-major matrix, nerfstudio's flat matrix).
        let a = write(r#"{"views": [{"eye": [10, 0, 4], "center": [10, 0, 0], "fov": 40}]}"#);
        let rows = "[[1,0,0,10],[0,1,0,0],[0,0,1,4],[0,0,0,1]]";
        let b = write(&format!(r#"[{{"camera_to_world": {rows}, "fov": 40}}]"#));
        let c = write(
            r#"{"camera_path": [{"camera_to_world": [1,0,0,10, 0,1,0,0, 0,0,1,4, 0,0,0,1], "fov": 40, "aspect": 1.5}], "render_width": 300, "render_height": 200}"#,
        );
        for f in [&a, &b, &c] {
            let v = read_file(f.path(), &frame, 45.0, 1.0).unwrap();
            assert_eq!(v.len(), 1);
            let cam = v[0].camera;
            assert!(
                (cam.eye - Vec3::new(0.0, 0.0, 2.0)).length() < 1e-6,
                "{:?}",
                cam.eye
            );
            let dir = (cam.center - cam.eye).normalize();
            assert!((dir - Vec3::NEG_Z).length() < 1e-6, "{dir}");
            assert!((cam.up - Vec3::Y).length() < 1e-6);
            assert_eq!(cam.fovy_deg, 40.0);
        }
        // transforms.json: the vertical field of view from fl_y and h.
        let t = write(&format!(
            r#"{{"fl_y": 100, "h": 200, "w": 200, "frames": [{{"file_path": "a.png", "transform_matrix": {rows}}}]}}"#
        ));
        let v = read_file(t.path(), &frame, 45.0, 1.0).unwrap();
        assert!((v[0].camera.fovy_deg - 90.0).abs() < 1e-4);
        // Bad poses name the file and the view.
        let bad = write(r#"{"views": [{"eye": [0, 0, 0], "center": [0, 0, 0]}]}"#);
        let e = format!(
            "{:#}",
            read_file(bad.path(), &frame, 45.0, 1.0).unwrap_err()
        );
        assert!(e.contains("view 0") && e.contains("coincide"), "{e}");
        let bad = write(r#"{"views": [{"eye": [0, 0, 1]}]}"#);
        let e = format!(
            "{:#}",
            read_file(bad.path(), &frame, 45.0, 1.0).unwrap_err()
        );
        assert!(e.contains("either eye and center"), "{e}");
        let bad = write(r#"{"views": []}"#);
        assert!(read_file(bad.path(), &frame, 45.0, 1.0).is_err());
        let bad = write(r#"{"cameras": 3}"#);
        let e = format!(
            "{:#}",
            read_file(bad.path(), &frame, 45.0, 1.0).unwrap_err()
        );
        assert!(e.contains("not a views file"), "{e}");
    }
}
