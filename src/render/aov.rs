//! Auxiliary outputs (AOVs) for datasets: per pixel, what the pixel-centre camera ray
//! hits first — depth, distance, shading normal, base colour, position, object and
//! material ids, and a hit mask (`docs/aov.md` is the user's reference).
//!
//! Every value comes from that one ray, never from the image's samples: nothing is
//! filtered or averaged, so ids are exact and depths are the surface's own, and the GPU
//! (`shaders/lib/aov.glsl`, behind the `AOVS` specialization constant) and the CPU
//! reference ([`super::cpu::aov`]) compute the same values by the same arithmetic. The
//! renderers write [`AovTexel`]s in the flattened scene's coordinates; [`FileFrame`]
//! maps positions and distances back to the scene file's (see [`WorldFrame`]).
//!
//! Conventions (misses in brackets):
//! - `Z` ([`Aov::Depth`]): distance of the hit along the camera's viewing axis −w, in
//!   the file's units (+∞).
//! - `distance`: along the ray, from its origin (the eye; for an orthographic camera
//!   the pixel's point on the image plane, so there it equals `Z`) (+∞).
//! - `N.X N.Y N.Z`: the world-space unit shading normal the renderer shades with:
//!   interpolated from vertex normals and normal-mapped, turned to face the incoming
//!   ray (so ⟨N, ray⟩ < 0; a back face reports the reverse of its outward normal)
//!   (0, 0, 0).
//! - `Albedo.R/G/B`: the material's base colour at the hit: factor × base-colour
//!   texture × vertex colour, linear, before glTF's metallic split; the colour of an
//!   unlit material (0, 0, 0).
//! - `P.X P.Y P.Z`: the hit point in the file's coordinates (0, 0, 0).
//! - `instance` (u32): the hit's object id, see [`Scene::object`](crate::scene::Scene::object)
//!   (0).
//! - `material` (u32): material index + 1 (0).
//! - `mask`: 1 on a hit (0).
use std::fmt;

use rayon::prelude::*;

use super::control::Cancel;
use super::{frame_constants, RenderError, RenderSettings};
use crate::gpu_types::AovTexel;
use crate::scene::flatten::FlatScene;
use crate::scene::WorldFrame;

/// One auxiliary output; `--aov` names them by [`Aov::name`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Aov {
    Depth,
    Distance,
    Normal,
    Albedo,
    Position,
    Instance,
    Material,
    Mask,
}

impl Aov {
    /// Every AOV, in the order `--aov all` lists them.
    pub const ALL: [Aov; 8] = [
        Aov::Depth,
        Aov::Distance,
        Aov::Normal,
        Aov::Albedo,
        Aov::Position,
        Aov::Instance,
        Aov::Material,
        Aov::Mask,
    ];

    /// The name `--aov` takes.
    pub fn name(self) -> &'static str {
        match self {
            Aov::Depth => "depth",
            Aov::Distance => "distance",
            Aov::Normal => "normal",
            Aov::Albedo => "albedo",
            Aov::Position => "position",
            Aov::Instance => "instance",
            Aov::Material => "material",
            Aov::Mask => "mask",
        }
    }

    /// Its channels in the OpenEXR file (the standard names where there are some).
    pub fn channels(self) -> &'static [&'static str] {
        match self {
            Aov::Depth => &["Z"],
            Aov::Distance => &["distance"],
            Aov::Normal => &["N.X", "N.Y", "N.Z"],
            Aov::Albedo => &["Albedo.R", "Albedo.G", "Albedo.B"],
            Aov::Position => &["P.X", "P.Y", "P.Z"],
            Aov::Instance => &["instance"],
            Aov::Material => &["material"],
            Aov::Mask => &["mask"],
        }
    }

    /// Whether its channels hold integers (u32 samples) rather than floats (f32).
    pub fn is_id(self) -> bool {
        matches!(self, Aov::Instance | Aov::Material)
    }

    fn bit(self) -> u8 {
        1 << Aov::ALL.iter().position(|a| *a == self).expect("in ALL")
    }
}

/// A set of AOVs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct AovSet(u8);

impl AovSet {
    pub fn all() -> AovSet {
        Aov::ALL.iter().copied().collect()
    }

    pub fn contains(self, a: Aov) -> bool {
        self.0 & a.bit() != 0
    }

    pub fn insert(&mut self, a: Aov) {
        self.0 |= a.bit();
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The members, in the order of [`Aov::ALL`].
    pub fn iter(self) -> impl Iterator<Item = Aov> {
        Aov::ALL.into_iter().filter(move |a| self.contains(*a))
    }

    /// The EXR channels of the members: `(name, is an id)`.
    pub fn channels(self) -> impl Iterator<Item = (&'static str, bool)> {
        self.iter()
            .flat_map(|a| a.channels().iter().map(move |c| (*c, a.is_id())))
    }

    /// `--aov`'s list: names of [`Aov::name`] separated by commas, or `all`.
    pub fn parse(list: &str) -> Result<AovSet, String> {
        let mut set = AovSet::default();
        for item in list.split(',').map(str::trim) {
            if item.eq_ignore_ascii_case("all") {
                set = AovSet::all();
                continue;
            }
            match Aov::ALL
                .iter()
                .find(|a| a.name().eq_ignore_ascii_case(item))
            {
                Some(a) => set.insert(*a),
                None => {
                    let names: Vec<&str> = Aov::ALL.iter().map(|a| a.name()).collect();
                    return Err(format!(
                        "--aov: unknown output '{item}'; use a comma list of {} (or all)",
                        names.join(", ")
                    ));
                }
            }
        }
        Ok(set)
    }
}

impl FromIterator<Aov> for AovSet {
    fn from_iter<I: IntoIterator<Item = Aov>>(iter: I) -> AovSet {
        let mut s = AovSet::default();
        for a in iter {
            s.insert(a);
        }
        s
    }
}

impl fmt::Display for AovSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.iter().map(|a| a.name()).collect();
        f.write_str(&names.join(","))
    }
}

/// What a render is asked for besides its image: which AOVs, and the coordinate frame
/// of the scene file to report positions and distances in (the loader's
/// [`WorldFrame`]; the default is the scene's own coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AovRequest {
    pub channels: AovSet,
    pub frame: WorldFrame,
}

impl AovRequest {
    pub fn new(channels: AovSet, frame: WorldFrame) -> AovRequest {
        AovRequest { channels, frame }
    }
}

/// One pixel's AOVs, positions and distances in the scene file's coordinates (see the
/// module documentation for each value and its miss value).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AovPixel {
    pub depth: f32,
    pub distance: f32,
    pub normal: [f32; 3],
    pub albedo: [f32; 3],
    pub position: [f32; 3],
    pub instance: u32,
    pub material: u32,
}

impl AovPixel {
    /// A pixel whose ray hit nothing.
    pub const MISS: AovPixel = AovPixel {
        depth: f32::INFINITY,
        distance: f32::INFINITY,
        normal: [0.0; 3],
        albedo: [0.0; 3],
        position: [0.0; 3],
        instance: 0,
        material: 0,
    };

    /// 1 where the ray hit something (every hit has a material), else 0.
    pub fn mask(&self) -> f32 {
        if self.material != 0 {
            1.0
        } else {
            0.0
        }
    }

    pub fn hit(&self) -> bool {
        self.material != 0
    }
}

/// The map from the flattened scene's coordinates (where the renderers work) to the
/// scene file's: `file = (flat − offset) / scale + origin` for points, `/ scale` for
/// lengths, in f64. Directions stay: the frame only translates and scales uniformly.
#[derive(Clone, Debug, PartialEq)]
pub struct FileFrame {
    offset: glam::DVec3,
    frame: WorldFrame,
    /// The scene's material ids ([`FlatScene::material_ids`]).
    material_ids: Vec<u32>,
}

impl FileFrame {
    /// For `scene` (its placement offset, [`FlatScene::offset`]) loaded in `frame`.
    pub fn new(scene: &FlatScene, frame: WorldFrame) -> FileFrame {
        FileFrame {
            offset: scene.offset.as_dvec3(),
            frame,
            material_ids: scene.material_ids.clone(),
        }
    }

    pub fn point(&self, p: [f32; 3]) -> [f32; 3] {
        let p = glam::Vec3::from(p).as_dvec3() - self.offset;
        (p / self.frame.scale + self.frame.origin)
            .as_vec3()
            .to_array()
    }

    pub fn length(&self, d: f32) -> f32 {
        (d as f64 / self.frame.scale) as f32
    }

    /// A renderer's texel as the pixel it reports.
    pub fn pixel(&self, t: &AovTexel) -> AovPixel {
        let hit = t.material != 0;
        AovPixel {
            depth: self.length(t.depth),
            distance: self.length(t.distance),
            normal: t.normal,
            albedo: t.albedo,
            position: if hit {
                self.point(t.position)
            } else {
                [0.0; 3]
            },
            instance: t.instance,
            // The renderers report the stored index + 1; the scene's own id replaces it.
            material: match t.material {
                0 => 0,
                m => self.material_ids.get(m as usize - 1).copied().unwrap_or(m),
            },
        }
    }
}

/// A frame's AOVs: row-major, top row first, like [`super::Image`].
#[derive(Clone, Debug, PartialEq)]
pub struct Aovs {
    pub width: u32,
    pub height: u32,
    /// What was asked for: the channels [`crate::output::write_aovs`] writes. (Every
    /// pixel holds all values regardless: they come from one hit.)
    pub channels: AovSet,
    pub pixels: Vec<AovPixel>,
}

impl Aovs {
    /// An all-miss frame, to be filled in.
    pub(crate) fn empty(s: &RenderSettings, channels: AovSet) -> Result<Aovs, RenderError> {
        let n = s.width as usize * s.height as usize;
        let mut pixels = Vec::new();
        pixels
            .try_reserve_exact(n)
            .map_err(|_| RenderError::HostMemory {
                width: s.width,
                height: s.height,
                what: "the AOVs",
                need: (n * std::mem::size_of::<AovPixel>()) as u64,
                available: super::host_memory_available().unwrap_or(0),
            })?;
        pixels.resize(n, AovPixel::MISS);
        Ok(Aovs {
            width: s.width,
            height: s.height,
            channels,
            pixels,
        })
    }

    pub fn pixel(&self, x: u32, y: u32) -> &AovPixel {
        &self.pixels[(y * self.width + x) as usize]
    }
}

/// Host bytes per pixel that AOVs add to a render: the pixels, and the EXR encoder's
/// channel copies and blocks (up to 17 four-byte channels, twice).
pub const AOV_BYTES_PER_PIXEL: u64 = std::mem::size_of::<AovPixel>() as u64 + 2 * 17 * 4;

/// The AOVs of a frame by the CPU reference (`write_aovs` of shaders/lib/aov.glsl, in
/// f32: what the GPU computes), stopped by `cancel` between rows.
pub fn render_cpu(
    scene: &FlatScene,
    s: &RenderSettings,
    req: &AovRequest,
    cancel: &Cancel,
) -> Result<Aovs, RenderError> {
    let pc = frame_constants(scene, s)?;
    super::check_host_memory(s, AOV_BYTES_PER_PIXEL, "the AOVs")?;
    let mut out = Aovs::empty(s, req.channels)?;
    let to_file = FileFrame::new(scene, req.frame);
    out.pixels
        .par_chunks_mut(s.width as usize)
        .enumerate()
        .try_for_each(|(y, row)| {
            cancel.check()?;
            for (x, p) in row.iter_mut().enumerate() {
                *p = to_file.pixel(&super::cpu::aov::pixel_aovs(scene, &pc, x as u32, y as u32));
            }
            Ok::<(), super::control::Interrupted>(())
        })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_and_print() {
        assert_eq!(AovSet::parse("all").unwrap(), AovSet::all());
        let s = AovSet::parse("normal, depth,mask").unwrap();
        assert_eq!(s.to_string(), "depth,normal,mask");
        assert_eq!(
            s.channels().map(|c| c.0).collect::<Vec<_>>(),
            ["Z", "N.X", "N.Y", "N.Z", "mask"]
        );
        assert!(AovSet::parse("depth,colour").is_err());
        assert!(AovSet::parse("").is_err());
        let ids: Vec<_> = AovSet::all().channels().filter(|c| c.1).collect();
        assert_eq!(ids, [("instance", true), ("material", true)]);
    }

    #[test]
    fn the_file_frame_undoes_the_loader_and_the_placement() {
        // file → scene: (p − origin)·scale; scene → flat: + offset.
        let frame = WorldFrame {
            origin: glam::DVec3::new(1000.0, -20.0, 3.0),
            scale: 0.25,
        };
        let f = FileFrame {
            offset: glam::DVec3::new(-8.0, 0.0, 2.0),
            frame,
            material_ids: Vec::new(),
        };
        let file = glam::DVec3::new(1004.0, -16.0, 11.0);
        let flat = frame.to_scene(file) + glam::Vec3::new(-8.0, 0.0, 2.0);
        let back = f.point(flat.to_array());
        assert_eq!(back, file.as_vec3().to_array());
        assert_eq!(f.length(2.0), 8.0);
        assert_eq!(f.length(f32::INFINITY), f32::INFINITY);
    }
}
