//! glTF 2.0 scenes (`.gltf` with external or embedded buffers, `.glb`) → [`Scene`].
//!
//! A mesh used by one node is transformed into world space (positions by the node's
//! world matrix `M`, normals by `M⁻ᵀ`, so that they stay perpendicular to the surface);
//! a mesh used by several nodes (or by EXT_mesh_gpu_instancing) is instanced: stored
//! once in object space under a two-level BVH. Cameras and KHR_lights_punctual lights
//! take their node's world transform. Textures are decoded once per use
//! ([`textures`]), with their samplers and KHR_texture_transform. What the renderer
//! cannot honour (occlusion, skins, morph targets, ...) is listed in warnings, never
//! silently dropped.
mod accessor;
pub mod animation;
mod buffers;
pub mod files;
pub mod material;
pub mod placement;
mod prevalidate;
pub mod textures;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use glam::{DMat4, DVec3, Mat4, Vec3};

use super::{Camera, InstancedMesh, Light, Mesh, Scene};
use crate::gpu_types::Material;

/// Extensions this loader interprets (fully or in part; partial support is warned about
/// per material or light). A file that *requires* any other extension is refused.
pub const SUPPORTED: &[&str] = &[
    "EXT_mesh_gpu_instancing",
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_volume",
    "KHR_mesh_quantization",
    "KHR_texture_transform",
];

/// Extensions that may be required because ignoring them still gives a sensible image
/// (the ignored parts are warned about).
pub const TOLERATED: &[&str] = &[];

#[derive(Clone, Debug, Default)]
pub struct GltfOptions {
    /// Scene to render (default: the file's default scene, else the first).
    pub scene_index: Option<usize>,
    /// Camera to use, counted over the camera nodes of the scene in traversal order.
    pub camera: Option<usize>,
    /// Add the headlight even when the scene has lights of its own (sample models that
    /// expect a viewer's environment light, say). Without it, the headlight is added
    /// only when the scene has no light that shading samples.
    pub headlight: bool,
    /// Folders besides the scene's own that its URIs may name files in (see [`files`]).
    pub asset_roots: Vec<std::path::PathBuf>,
    /// Sample the animations at this time (seconds); `None`: the rest pose.
    pub time: Option<f32>,
    /// Which animation to sample (default: all of them, played together).
    pub animation: Option<usize>,
    /// The caller loads the file again for each frame of the animation: a load without
    /// `time` (for the cameras and bounds) does not warn about the rest pose.
    pub frames_follow: bool,
    /// Place the world in these coordinates instead of choosing them from this load's
    /// camera or bounds: the frames of an animation share the rest pose's, so that one
    /// set of views (and of written poses) means the same in every frame.
    pub world: Option<crate::scene::WorldFrame>,
    /// The textures an earlier load of this file made (the previous frame's): those
    /// that come out the same are taken from there, not decoded again.
    pub reuse_textures: Option<std::sync::Arc<Vec<crate::scene::texture::Texture>>>,
}

pub struct Loaded {
    pub scene: Scene,
    /// Everything ignored or approximated, one line each.
    pub warnings: Vec<String>,
    /// Every camera node of the rendered scene, in traversal order (what `--camera N`
    /// counts), in the scene's coordinates; `scene.camera` is one of them, or frames
    /// the bounds when there is none.
    pub cameras: Vec<FileCamera>,
    /// How the file's coordinates map to the scene's (the loader rebases and may
    /// rescale the world for f32 precision).
    pub frame: crate::scene::WorldFrame,
    /// The time span of the animations' keyframes (seconds), when the file has any.
    pub clip: Option<(f32, f32)>,
}

/// A camera of the glTF file, placed in the scene.
#[derive(Clone, Debug)]
pub struct FileCamera {
    /// The glTF camera's `name`, if it has one.
    pub name: Option<String>,
    pub camera: Camera,
    /// Width/height from the camera (`aspectRatio`, or `xmag/ymag`).
    pub aspect_ratio: Option<f32>,
}

/// Groups repeated warnings ("… in 12 primitives") so that large files stay readable.
#[derive(Default)]
struct Warnings(BTreeMap<String, usize>);

impl Warnings {
    fn add(&mut self, w: impl Into<String>) {
        *self.0.entry(w.into()).or_default() += 1;
    }
    fn finish(self) -> Vec<String> {
        self.0
            .into_iter()
            .map(|(w, n)| if n > 1 { format!("{w} (×{n})") } else { w })
            .collect()
    }
}

struct Loader<'a> {
    buffers: &'a [gltf::buffer::Data],
    scene: Scene,
    /// glTF material index (None = default material) → index in `scene.materials`.
    materials: HashMap<Option<usize>, u32>,
    /// Node transforms in f64 (see [`placement`]).
    transforms: placement::NodeTransforms,
    /// World matrices (f64, before rebasing) of the camera nodes, in traversal order.
    cameras: Vec<(DMat4, gltf::Camera<'a>)>,
    /// (mesh index, world matrix) of every mesh node, in traversal order.
    mesh_uses: Vec<(usize, DMat4)>,
    /// Meshes placed by a node that an animation moves (the node or one of its
    /// ancestors is a channel's target), when frames are sampled: these are instanced
    /// even when used once, so that a new frame moves their placement (the top-level
    /// BVH) and leaves their own BVH as it is.
    moving: std::collections::HashSet<usize>,
    /// The punctual lights and their nodes' world matrices.
    light_uses: Vec<(gltf::khr_lights_punctual::Light<'a>, DMat4)>,
    visited: std::collections::HashSet<usize>,
    doc: &'a gltf::Document,
    textures: textures::TextureSet<'a>,
    /// Warnings raised where only `&self` is at hand.
    late_warnings: std::cell::RefCell<Vec<String>>,
    /// Bytes of accessor data decoded so far, and the most this load may decode.
    decoded: std::cell::Cell<u64>,
    decode_budget: u64,
    /// The power of two the world was scaled by to bring its size near 1 (see
    /// [`Loader::rescale`]); the file's camera is scaled by it too.
    world_scale: f32,
    /// Animated nodes' properties at the time asked for (empty without one).
    pose: HashMap<usize, animation::Pose>,
    warnings: Warnings,
}

/// Loads a glTF file; errors name the file and the problem.
pub fn load(path: &Path, opts: &GltfOptions) -> Result<Loaded> {
    load_inner(path, opts).with_context(|| format!("{}", path.display()))
}

fn load_inner(path: &Path, opts: &GltfOptions) -> Result<Loaded> {
    let bytes = files::read_scene_file(path)?;
    let policy = files::AssetPolicy::new(path, &opts.asset_roots)?;
    check_json_size(&bytes)?;
    // The crate's own validation indexes some arrays without checking, and its
    // accessors unwrap a few optional fields: both are checked first on the raw JSON.
    // Then the document is parsed (.gltf and .glb alike) and every index in it validated,
    // so the code below never chases a dangling reference. (The crate's validation
    // would refuse KHR_mesh_quantization, which it does not know but this loader reads;
    // required extensions are checked here instead.)
    let raw = placement::raw_json(&bytes);
    if let Some(json) = &raw {
        prevalidate::check(json)?;
    }
    let gltf::Gltf {
        document: doc,
        blob,
    } = gltf::Gltf::from_slice_without_validation(&bytes)
        .map_err(|e| anyhow!("not a valid glTF 2.0 file: {e}"))?;
    for ext in doc.extensions_required() {
        if !SUPPORTED.contains(&ext) && !TOLERATED.contains(&ext) {
            bail!("the file requires the extension {ext}, which ashray does not support");
        }
    }
    validate(&doc)?;
    let mut warnings = Warnings::default();
    for ext in doc.extensions_used() {
        if !SUPPORTED.contains(&ext) {
            warnings.add(format!("extension {ext} is ignored"));
        }
    }
    let buffers = buffers::load(&doc, blob, &policy)?;
    // Every image URI is held to the policy up front, used or not: a file that names
    // one outside its folder is refused whatever its materials do. (A missing image is
    // only warned about where a material uses it.)
    for image in doc.images() {
        if let gltf::image::Source::Uri { uri, .. } = image.source() {
            if !uri.starts_with("data:") {
                if let Err(e) = policy.resolve(uri) {
                    if e.downcast_ref::<files::Refused>().is_some() {
                        bail!("image {}: {e}", image.index());
                    }
                }
            }
        }
    }

    let gscene = match opts.scene_index {
        Some(i) => doc.scenes().nth(i).ok_or_else(|| {
            anyhow!(
                "--scene-index {i}: the file has {} scene(s)",
                doc.scenes().count()
            )
        })?,
        None => doc
            .default_scene()
            .or_else(|| doc.scenes().next())
            .ok_or_else(|| anyhow!("the file has no scene to render"))?,
    };
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("gltf")
        .to_string();
    let mut l = Loader {
        buffers: &buffers,
        // Until a camera is chosen (`choose_camera`), the default one.
        scene: Scene {
            name,
            ..Default::default()
        },
        materials: HashMap::new(),
        transforms: placement::NodeTransforms::new(raw.as_ref()),
        cameras: Vec::new(),
        mesh_uses: Vec::new(),
        moving: Default::default(),
        light_uses: Vec::new(),
        visited: Default::default(),
        doc: &doc,
        textures: textures::TextureSet::new(&buffers, &policy, opts.reuse_textures.clone()),
        late_warnings: Default::default(),
        decoded: Default::default(),
        decode_budget: decode_budget(&buffers),
        world_scale: 1.0,
        pose: HashMap::new(),
        warnings,
    };
    // Animation: the nodes' local transforms at the time asked for; without a time the
    // file is rendered in its rest pose (the nodes' own transforms), which is said.
    let anims = animation::read(&doc, opts.animation, |acc| l.floats(acc))?;
    if let Some(a) = &anims {
        match opts.time {
            Some(t) => {
                if !t.is_finite() {
                    bail!("animation time {t} is not finite");
                }
                l.pose = a.pose(t);
            }
            None if opts.frames_follow => {}
            None => l.warnings.add(format!(
                "the file has {} animation(s), rendered in its rest pose; --fps, --frames or \
                 --times sample them",
                doc.animations().count()
            )),
        }
        if a.weights_channels > 0 {
            l.warnings
                .add("morph target weights are not animated (morph targets are ignored)");
        }
    } else if opts.time.is_some() {
        bail!("the file has no animations to sample (--fps, --frames, --times)");
    }
    let clip = anims.as_ref().map(|a| (a.start, a.end));
    for node in gscene.nodes() {
        l.visit(&node, DMat4::IDENTITY, 0, false)?;
    }
    if l.light_uses.len() > MAX_PUNCTUAL_LIGHTS {
        bail!(
            "the scene places {} punctual lights; ashray samples every punctual light at every \
             shading point and reads at most {MAX_PUNCTUAL_LIGHTS}",
            l.light_uses.len()
        );
    }
    if let Some(i) = opts.camera {
        if i >= l.cameras.len() {
            bail!("--camera {i}: the scene has {} camera(s)", l.cameras.len());
        }
    }
    // Everything becomes f32 relative to this point (see `placement`).
    let origin = match opts.world {
        Some(w) => w.origin,
        None => l.origin(opts.camera.unwrap_or(0)),
    };
    let lights = std::mem::take(&mut l.light_uses);
    for (light, world) in lights {
        l.add_light(&light, placement::rebased(&world, origin));
    }
    l.place_meshes(&doc, origin)?;
    for w in l.late_warnings.take() {
        l.warnings.add(w);
    }
    for w in std::mem::take(&mut l.textures.warnings) {
        l.warnings.add(w);
    }
    l.scene.textures = l.textures.finish();
    l.scene.samplers = std::mem::take(&mut l.textures.samplers);
    // Texture records are kept only where something needs the per-hit evaluation: a
    // texture, an alpha cutoff or vertex colours. Otherwise every material's own
    // fields are final and the renderers skip the evaluation (and its buffers).
    let colours = l
        .scene
        .meshes
        .iter()
        .chain(l.scene.instanced.iter().map(|i| &i.mesh))
        .any(|m| m.colors.is_some());
    if !colours && !l.scene.material_maps.iter().any(material::maps_used) {
        l.scene.material_maps.clear();
        l.scene.materials.iter_mut().for_each(|m| m.maps = 0);
    }
    if l.scene.triangle_count() == 0 {
        l.warnings.add("the scene has no triangles to render");
    }
    match opts.world {
        Some(w) => l.rescale_by(w.scale as f32),
        None => l.rescale(),
    }
    l.choose_camera(opts, origin)?;
    // The headlight stands in for lights only where the scene has none that shading
    // samples: no punctual light and no emissive surface that is an area light. A scene
    // lit by its emitters (a Cornell box with an emissive lamp) gets nothing added.
    // Surfaces under an emissive texture glow where seen but are not sampled as lights,
    // so a scene lit by those alone still gets the headlight (said in the warning).
    let sampled_lights =
        !l.scene.lights.is_empty() || !crate::scene::area_lights::collect(&l.scene).is_empty();
    let glows = crate::scene::area_lights::anything_emits(&l.scene);
    if opts.headlight || !sampled_lights {
        // A headlight, giving irradiance π at the centre of the geometry, so a
        // white Lambert surface there facing it shows radiance ≈ 1. It sits a tenth of
        // the viewing distance above the eye rather than at it: a light at the eye sends
        // every shadow ray back along its camera ray, grazing every silhouette the camera
        // ray grazed, and whether those pixels are lit would hinge on the last bit of
        // the arithmetic (and differ between devices).
        let (lo, hi) = l.bounds();
        let cam = l.scene.camera;
        let d2 = (cam.eye - (lo + hi) * 0.5).length_squared().max(1e-12);
        let w = (cam.eye - cam.center).normalize_or_zero();
        let up = w.cross(cam.up.cross(w)).normalize_or_zero();
        l.scene.lights.push(Light::Point {
            position: cam.eye + 0.1 * d2.sqrt() * up,
            color: Vec3::ONE,
            intensity: std::f32::consts::PI * d2,
            range: None,
        });
        if sampled_lights {
            // Asked for with --headlight: nothing to warn about.
        } else if glows {
            l.warnings.add(
                "the scene's only emitters have emissive textures, which glow where seen but \
                 are not sampled as lights: added a headlight just above the camera",
            );
        } else {
            l.warnings
                .add("nothing in the scene emits light: added a headlight just above the camera");
        }
    }
    let cameras = (0..l.cameras.len())
        .filter_map(|i| l.file_camera(i, origin))
        .collect();
    let frame = crate::scene::WorldFrame {
        origin,
        scale: l.world_scale as f64,
    };
    let Loader {
        scene, warnings, ..
    } = l;
    scene.validate()?;
    Ok(Loaded {
        scene,
        warnings: warnings.finish(),
        cameras,
        frame,
        clip,
    })
}

/// The most bytes of accessor data (vertices, indices, instance transforms) one load
/// decodes, as f32 and u32 values: 2 GiB, and at most 16 times the bytes its buffers hold
/// plus 64 MiB. Real data expands at most 4× (8-bit quantised components), or a few
/// times more where primitives share an accessor; an accessor without a buffer view is
/// all zeros but for its sparse entries, and a small file with a huge one would
/// otherwise take gigabytes. The scene's memory peaks at a few times this (world-space
/// copies, the flattened buffers, the BVH).
pub const MAX_DECODED_BYTES: u64 = 2 << 30;

fn decode_budget(buffers: &[gltf::buffer::Data]) -> u64 {
    let held: u64 = buffers.iter().map(|b| b.len() as u64).sum();
    MAX_DECODED_BYTES.min(16 * held + (64 << 20))
}

/// The most punctual lights a scene may place: every one is evaluated, with a shadow
/// ray, at every shading point, so render time grows linearly with their number.
pub const MAX_PUNCTUAL_LIGHTS: usize = 1024;

/// The most mesh placements (nodes and EXT_mesh_gpu_instancing instances together).
/// Rays traverse every instance whose box they enter, so many overlapping instances
/// cost time in proportion, and each placement takes a transform and a BVH node.
pub const MAX_INSTANCES: usize = 1 << 18;

/// Whether `m` flattens space: |det M| against the product of its column lengths (the
/// largest |det| those columns allow), so that a scene modelled in nanometres or
/// light years is not mistaken for a degenerate one; or stretches it beyond what f32
/// can carry.
fn singular(m: &DMat4) -> bool {
    let lens = [m.x_axis, m.y_axis, m.z_axis].map(|c| c.truncate().length());
    let cols = lens[0] * lens[1] * lens[2];
    let det = m.determinant().abs();
    // Stretched by more than 2⁴⁰ along one axis against another, the f32 error bounds of
    // the placed mesh (which grow with its longest axis) swamp the shortest: treated as
    // flat, as a rounding of it would be.
    let lo = lens[0].min(lens[1]).min(lens[2]);
    let hi = lens[0].max(lens[1]).max(lens[2]);
    det.is_nan() || det <= 1e-12 * cols || hi.is_nan() || hi > lo * 2f64.powi(40)
}

/// Refuses a JSON part larger than [`files::MAX_JSON`] before anything parses it.
fn check_json_size(bytes: &[u8]) -> Result<()> {
    let len = if bytes.starts_with(b"glTF") {
        bytes
            .get(12..16)
            .map_or(0, |b| u32::from_le_bytes(b.try_into().unwrap()) as u64)
    } else {
        bytes.len() as u64
    };
    if len > files::MAX_JSON {
        bail!(
            "its JSON has {len} bytes; ashray parses at most {} (bulk data belongs in buffers)",
            files::MAX_JSON
        );
    }
    Ok(())
}

/// The `gltf` crate's structural validation, minus its verdict on required extensions.
fn validate(doc: &gltf::Document) -> Result<()> {
    use gltf::json::validation::Validate;
    let root = doc.as_json();
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| {
        let path = path().to_string();
        if !path.starts_with("extensionsRequired") {
            errors.push(format!("{path}: {error}"));
        }
    });
    if errors.is_empty() {
        Ok(())
    } else {
        bail!("not a valid glTF 2.0 file: {}", errors.join("; "))
    }
}

impl<'a> Loader<'a> {
    /// `moves`: an ancestor is animated (at the time sampled).
    fn visit(
        &mut self,
        node: &gltf::Node<'a>,
        parent: DMat4,
        depth: u32,
        moves: bool,
    ) -> Result<()> {
        // glTF nodes form a forest: a node reached twice (a cycle, or two parents, which
        // could make the walk exponential) is invalid.
        if !self.visited.insert(node.index()) {
            bail!("node {} is reached twice: glTF nodes must form a tree (one parent each, no cycles)", node.index());
        }
        if depth > 256 {
            bail!(
                "the node hierarchy is deeper than 256 levels (a cycle?) at node {}",
                node.index()
            );
        }
        let moves = moves || self.pose.contains_key(&node.index());
        let local = match self.pose.get(&node.index()) {
            // An animated node has translation, rotation and scale (glTF forbids a
            // matrix on an animation target): the channels replace what they drive.
            Some(p) => {
                let (t, r, s) = node.transform().decomposed();
                DMat4::from_scale_rotation_translation(
                    p.scale.unwrap_or(Vec3::from(s)).as_dvec3(),
                    p.rotation.unwrap_or(glam::Quat::from_array(r)).as_dquat(),
                    p.translation.unwrap_or(Vec3::from(t)).as_dvec3(),
                )
            }
            None => self
                .transforms
                .local(node.index(), node.transform().matrix()),
        };
        let world = parent * local;
        if !world.is_finite() || !world.as_mat4().is_finite() {
            bail!("node {} has a non-finite transform", node.index());
        }
        if let Some(mesh) = node.mesh() {
            if moves {
                self.moving.insert(mesh.index());
            }
            // A singular matrix flattens the mesh and has no normal matrix: skip it.
            if singular(&world) {
                self.warnings.add(format!(
                    "node {} has a singular transform: its mesh is skipped",
                    node.index()
                ));
            } else if let Some(ext) = node.extension_value("EXT_mesh_gpu_instancing") {
                for m in self.gpu_instances(ext, node.index())? {
                    self.mesh_uses.push((mesh.index(), world * m.as_dmat4()));
                }
            } else {
                if self.mesh_uses.len() >= MAX_INSTANCES {
                    bail!(
                        "the scene places more than {MAX_INSTANCES} meshes, the most ashray places"
                    );
                }
                self.mesh_uses.push((mesh.index(), world));
            }
            if node.skin().is_some() {
                self.warnings
                    .add("skins are ignored (meshes are rendered in their bind pose)");
            }
        }
        if let Some(camera) = node.camera() {
            self.cameras.push((world, camera));
        }
        if let Some(light) = node.light() {
            self.light_uses.push((light, world));
        }
        for child in node.children() {
            self.visit(&child, world, depth + 1, moves)?;
        }
        Ok(())
    }

    fn material(&mut self, m: gltf::Material) -> u32 {
        let key = m.index();
        if let Some(&i) = self.materials.get(&key) {
            return i;
        }
        let (mut mat, maps): (Material, _) = match key {
            None => (material::default_material(), material::default_maps()),
            Some(_) => {
                let label = m.name().map_or(format!("material {}", key.unwrap()), |n| {
                    format!("material '{n}'")
                });
                let mapped = material::map(&m, &mut self.textures, &label);
                for w in mapped.ignored {
                    self.warnings.add(format!("{label}: {w} ignored"));
                }
                (mapped.material, mapped.maps)
            }
        };
        self.scene.material_maps.push(maps);
        mat.maps = self.scene.material_maps.len() as u32;
        let i = self.scene.materials.len() as u32;
        self.scene.materials.push(mat);
        // The `material` AOV's id: the file's index + 1, the default material one past
        // the file's list.
        self.scene.material_ids.push(match key {
            Some(k) => k as u32 + 1,
            None => self.doc.materials().count() as u32 + 1,
        });
        self.materials.insert(key, i);
        i
    }

    /// EXT_mesh_gpu_instancing: per-instance TRANSLATION / ROTATION / SCALE accessors,
    /// composed as T·R·S under the node's world matrix.
    fn gpu_instances(&self, ext: &gltf::json::Value, node: usize) -> Result<Vec<Mat4>> {
        let attr = |name: &str| -> Result<Option<Vec<f32>>> {
            match ext
                .get("attributes")
                .and_then(|a| a.get(name))
                .and_then(|v| v.as_u64())
            {
                None => Ok(None),
                Some(i) => {
                    let acc = self
                        .doc
                        .accessors()
                        .nth(i as usize)
                        .ok_or_else(|| anyhow!("node {node}: EXT_mesh_gpu_instancing {name} refers to missing accessor {i}"))?;
                    Ok(Some(
                        self.floats(&acc)
                            .with_context(|| format!("node {node}: {name}"))?,
                    ))
                }
            }
        };
        let (t, r, s) = (attr("TRANSLATION")?, attr("ROTATION")?, attr("SCALE")?);
        for (name, v, n) in [
            ("TRANSLATION", &t, 3),
            ("ROTATION", &r, 4),
            ("SCALE", &s, 3),
        ] {
            if v.as_ref().is_some_and(|v| v.len() % n != 0) {
                bail!("node {node}: EXT_mesh_gpu_instancing {name} must have {n} components per instance");
            }
        }
        let count = [
            t.as_ref().map(|v| v.len() / 3),
            r.as_ref().map(|v| v.len() / 4),
            s.as_ref().map(|v| v.len() / 3),
        ]
        .into_iter()
        .flatten()
        .max()
        .unwrap_or(0);
        if count + self.mesh_uses.len() > MAX_INSTANCES {
            bail!(
                "node {node}: EXT_mesh_gpu_instancing places {count} instances; ashray places at \
                 most {MAX_INSTANCES} meshes per scene"
            );
        }
        if count == 0 {
            self.warnings_note(format!(
                "node {node}: EXT_mesh_gpu_instancing has no instances: its mesh is not drawn"
            ));
        }
        let mut out = Vec::with_capacity(count);
        for i in 0..count {
            let get3 = |v: &Option<Vec<f32>>, d: Vec3| {
                v.as_ref()
                    .and_then(|v| v.get(3 * i..3 * i + 3))
                    .map_or(d, Vec3::from_slice)
            };
            let rot = r
                .as_ref()
                .and_then(|v| v.get(4 * i..4 * i + 4))
                .map_or(glam::Quat::IDENTITY, |q| {
                    glam::Quat::from_slice(q).normalize()
                });
            let m = Mat4::from_scale_rotation_translation(
                get3(&s, Vec3::ONE),
                rot,
                get3(&t, Vec3::ZERO),
            );
            if m.is_finite() && !singular(&m.as_dmat4()) {
                out.push(m);
            } else {
                self.warnings_note(format!(
                    "node {node}: a degenerate EXT_mesh_gpu_instancing instance is skipped"
                ));
            }
        }
        Ok(out)
    }

    /// Charges `acc`'s decoded size against the load's budget, before decoding it.
    fn charge(&self, acc: &gltf::Accessor) -> Result<()> {
        let bytes = 4 * acc.count() as u64 * acc.dimensions().multiplicity() as u64;
        let total = self.decoded.get() + bytes;
        if total > self.decode_budget {
            bail!(
                "accessor {} ({} elements) would bring the decoded geometry to {total} bytes, past \
                 this file's budget of {} (16 × its {} bytes of buffers + 64 MiB, at most {MAX_DECODED_BYTES})",
                acc.index(),
                acc.count(),
                self.decode_budget,
                self.buffers.iter().map(|b| b.len() as u64).sum::<u64>()
            );
        }
        self.decoded.set(total);
        Ok(())
    }

    fn floats(&self, acc: &gltf::Accessor) -> Result<Vec<f32>> {
        self.charge(acc)?;
        accessor::read_floats(acc, self.buffers)
    }

    fn indices(&self, acc: &gltf::Accessor) -> Result<Vec<u32>> {
        self.charge(acc)?;
        accessor::read_indices(acc, self.buffers)
    }

    fn warnings_note(&self, w: String) {
        self.late_warnings.borrow_mut().push(w);
    }

    /// A mesh used by one node is transformed into world space; a mesh used by several
    /// is instanced: stored once in object space, placed by each node's world matrix
    /// (a two-level BVH), so memory scales with the unique geometry. A mesh an
    /// animation moves is instanced too (see `moving`).
    fn place_meshes(&mut self, doc: &'a gltf::Document, origin: DVec3) -> Result<()> {
        let mut by_mesh: BTreeMap<usize, Vec<Mat4>> = BTreeMap::new();
        for (m, world) in std::mem::take(&mut self.mesh_uses) {
            by_mesh
                .entry(m)
                .or_default()
                .push(placement::rebased(&world, origin));
        }
        for (index, worlds) in by_mesh {
            let mesh = doc.meshes().nth(index).expect("validated mesh index");
            let parts = self.read_mesh(&mesh)?;
            if worlds.len() == 1 && !self.moving.contains(&index) {
                self.scene
                    .meshes
                    .extend(parts.iter().map(|p| p.transformed_by(worlds[0])));
            } else {
                for part in parts {
                    self.scene.instanced.push(InstancedMesh {
                        mesh: part,
                        transforms: worlds.clone(),
                    });
                }
            }
        }
        Ok(())
    }

    /// The triangle primitives of a mesh, in object space, one [`Mesh`] each.
    fn read_mesh(&mut self, mesh: &gltf::Mesh<'a>) -> Result<Vec<Mesh>> {
        let mut out = Vec::new();
        for prim in mesh.primitives() {
            out.extend(self.read_primitive(mesh.index(), &prim)?);
        }
        Ok(out)
    }

    /// One primitive of mesh `mesh_index` as a [`Mesh`]: positions, normals, UV sets,
    /// colours and tangents (generated for a normal map when the file has none), the
    /// triangles of its mode, its material. `None`: not made of triangles (warned).
    fn read_primitive(
        &mut self,
        mesh_index: usize,
        prim: &gltf::Primitive<'a>,
    ) -> Result<Option<Mesh>> {
        use gltf::mesh::Mode;
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.warnings.add(format!(
                "{mode:?} primitives are skipped (only triangles render)"
            ));
            return Ok(None);
        }
        let what = || format!("mesh {} primitive {}", mesh_index, prim.index());
        let pos_acc = prim
            .get(&gltf::Semantic::Positions)
            .ok_or_else(|| anyhow!("{} has no POSITION attribute", what()))?;
        let pos = self.floats(&pos_acc).with_context(what)?;
        if pos.len() != pos_acc.count() * 3 {
            bail!("{}: POSITION is not a VEC3 accessor", what());
        }
        let positions: Vec<Vec3> = pos.chunks_exact(3).map(Vec3::from_slice).collect();
        if let Some((largest, extent)) = placement::far_from_its_extent(&positions) {
            self.warnings.add(format!(
                "{}: its vertex coordinates reach {largest:.3e} for an extent of {extent:.3e}; \
                 stored as f32 in the file they resolve the mesh only to {:.1e} (place a mesh \
                 far away with its node's transform instead: that is read in f64)",
                what(),
                largest * f32::EPSILON
            ));
        }
        let normals = match prim.get(&gltf::Semantic::Normals) {
            Some(acc) => {
                let n = self.floats(&acc).with_context(what)?;
                if n.len() != positions.len() * 3 {
                    bail!(
                        "{}: NORMAL has {} values for {} vertices",
                        what(),
                        n.len() / 3,
                        positions.len()
                    );
                }
                Some(
                    n.chunks_exact(3)
                        .map(|v| Vec3::from_slice(v).normalize_or_zero())
                        .collect(),
                )
            }
            None => None,
        };
        let n = positions.len();
        let read_vecs = |sem: gltf::Semantic, dims: &[usize]| -> Result<Option<Vec<glam::Vec4>>> {
            let Some(acc) = prim.get(&sem) else {
                return Ok(None);
            };
            let v = self.floats(&acc).with_context(what)?;
            let d = dims
                .iter()
                .copied()
                .find(|&d| v.len() == n * d)
                .ok_or_else(|| {
                    anyhow!(
                        "{}: {sem:?} has {} values for {n} vertices",
                        what(),
                        v.len()
                    )
                })?;
            Ok(Some(
                v.chunks_exact(d)
                    .map(|c| {
                        glam::Vec4::new(
                            c[0],
                            c[1],
                            *c.get(2).unwrap_or(&0.0),
                            *c.get(3).unwrap_or(&1.0),
                        )
                    })
                    .collect(),
            ))
        };
        let uv = [0, 1].map(|k| read_vecs(gltf::Semantic::TexCoords(k), &[2]));
        let [uv0, uv1] = uv;
        let uv = [uv0?, uv1?].map(|o| {
            o.map(|v| {
                v.iter()
                    .map(|p| p.truncate().truncate())
                    .collect::<Vec<_>>()
            })
        });
        // COLOR_0: RGB or RGBA, linear (glTF), multiplying the base colour.
        let colors = read_vecs(gltf::Semantic::Colors(0), &[3, 4])?;
        let mut tangents = read_vecs(gltf::Semantic::Tangents, &[4])?;
        self.warn_ignored_attributes(prim);
        let raw: Vec<u32> = match prim.indices() {
            Some(acc) => self.indices(&acc).with_context(what)?,
            None => (0..positions.len() as u32).collect(),
        };
        // (Mesh::transformed_by restores the counter-clockwise winding under a
        // negative determinant, glTF's rule; instances keep outward normals by M⁻ᵀ.)
        let tris = triangulate(mode, &raw);
        let material = self.material(prim.material());
        let maps = self.scene.materials[material as usize].maps;
        let normal_map = maps.checked_sub(1).and_then(|i| {
            let slot = self.scene.material_maps[i as usize].normal;
            (slot.texture != 0).then_some(slot.texcoord)
        });
        self.warn_missing_uv_sets(&what(), maps, &uv);
        let mut mesh = Mesh {
            positions,
            normals,
            indices: tris,
            material,
            uv,
            colors,
            tangents: None,
        };
        // Checked here, not only with the scene: tangent generation below indexes the
        // vertices and must not see non-finite positions.
        mesh.check().map_err(|e| anyhow!("{}: {e}", what()))?;
        // Normal maps need tangents: the file's, or MikkTSpace's (what glTF asks
        // implementations to generate when TANGENT is absent).
        if let Some(set) = normal_map {
            if tangents.is_none() {
                tangents = crate::scene::tangents::generate(&mesh, set as usize);
                if tangents.is_none() {
                    self.warnings.add(format!(
                        "{}: no TEXCOORD_{set} for its normal map: the map is ignored there",
                        what()
                    ));
                }
            }
            mesh.tangents = tangents;
        }
        Ok(Some(mesh))
    }

    /// Warns about the attributes a primitive has that ashray does not read.
    fn warn_ignored_attributes(&mut self, prim: &gltf::Primitive<'a>) {
        for (sem, _) in prim.attributes() {
            use gltf::Semantic::*;
            match sem {
                Positions | Normals | Tangents => {}
                Colors(0) | TexCoords(0) | TexCoords(1) => {}
                Colors(k) => self.warnings.add(format!(
                    "vertex colours COLOR_{k} are ignored (COLOR_0 is used)"
                )),
                TexCoords(_) => {}
                Joints(_) | Weights(_) => self.warnings.add("skinning attributes are ignored"),
            }
        }
        if prim.morph_targets().next().is_some() {
            self.warnings.add("morph targets are ignored");
        }
    }

    /// A texture reading a UV set the primitive lacks would sample one texel: warned.
    fn warn_missing_uv_sets(&mut self, what: &str, maps: u32, uv: &[Option<Vec<glam::Vec2>>; 2]) {
        if let Some(rec) = maps.checked_sub(1) {
            let mm = &self.scene.material_maps[rec as usize];
            let slots = [
                ("baseColorTexture", mm.base_color),
                ("metallicRoughnessTexture", mm.metallic_roughness),
                ("normalTexture", mm.normal),
                ("emissiveTexture", mm.emissive),
            ];
            for (name, slot) in slots {
                if slot.texture != 0 && uv[slot.texcoord as usize].is_none() {
                    self.warnings.add(format!(
                        "{}: its {name} reads TEXCOORD_{}, which the primitive lacks: it is sampled at (0, 0)",
                        what,
                        slot.texcoord
                    ));
                }
            }
        }
    }

    fn add_light(&mut self, light: &gltf::khr_lights_punctual::Light, world: Mat4) {
        use gltf::khr_lights_punctual::Kind;
        let color = Vec3::from_array(light.color());
        // Intensity as given: candela (point, spot) read as W/sr, lux (directional) as
        // W/m², the same convention as the built-in lights (irradiance I/d²).
        let intensity = light.intensity();
        let range = light.range();
        let position = world.transform_point3(Vec3::ZERO);
        let direction = world.transform_vector3(-Vec3::Z).normalize_or_zero();
        match light.kind() {
            Kind::Point => self.scene.lights.push(Light::Point {
                position,
                color,
                intensity,
                range,
            }),
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                if direction == Vec3::ZERO {
                    self.warnings.add(format!(
                        "light {} has a degenerate direction: skipped",
                        light.index()
                    ));
                    return;
                }
                // The spec requires 0 ≤ inner < outer ≤ π/2; keep a malformed pair usable.
                let outer = outer_cone_angle.clamp(1e-4, std::f32::consts::FRAC_PI_2);
                let inner = inner_cone_angle.clamp(0.0, outer * 0.9999);
                self.scene.lights.push(Light::Spot {
                    position,
                    direction,
                    color,
                    intensity,
                    range,
                    inner_cone: inner,
                    outer_cone: outer,
                });
            }
            Kind::Directional => {
                if direction == Vec3::ZERO {
                    self.warnings.add(format!(
                        "light {} has a degenerate direction: skipped",
                        light.index()
                    ));
                } else {
                    self.scene.lights.push(Light::Directional {
                        direction,
                        color,
                        intensity,
                    });
                }
            }
        }
    }

    /// The point the world is rebased on, in f64 world coordinates: the eye of the
    /// camera `pick` if there is one, else the centre of the meshes' bounds (from their
    /// POSITION accessors' min/max, placed by each use's world matrix), else the origin.
    fn origin(&self, pick: usize) -> DVec3 {
        if let Some((world, _)) = self.cameras.get(pick) {
            return world.transform_point3(DVec3::ZERO);
        }
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for (index, world) in &self.mesh_uses {
            let Some(mesh) = self.doc.meshes().nth(*index) else {
                continue;
            };
            for prim in mesh.primitives() {
                let Some(acc) = prim.get(&gltf::Semantic::Positions) else {
                    continue;
                };
                let corner = |v: Option<gltf::json::Value>| -> Option<DVec3> {
                    let a = v?;
                    let a = a.as_array()?;
                    Some(DVec3::new(
                        a.first()?.as_f64()?,
                        a.get(1)?.as_f64()?,
                        a.get(2)?.as_f64()?,
                    ))
                };
                let (Some(mlo), Some(mhi)) = (corner(acc.min()), corner(acc.max())) else {
                    continue;
                };
                for k in 0..8 {
                    let c = DVec3::select(
                        glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                        mhi,
                        mlo,
                    );
                    let w = world.transform_point3(c);
                    lo = lo.min(w);
                    hi = hi.max(w);
                }
            }
        }
        if lo.is_finite() && hi.is_finite() {
            (lo + hi) * 0.5
        } else {
            DVec3::ZERO
        }
    }

    fn choose_camera(&mut self, opts: &GltfOptions, origin: DVec3) -> Result<()> {
        match self.file_camera(opts.camera.unwrap_or(0), origin) {
            Some(view) => {
                self.scene.camera = view.camera;
                self.scene.aspect_ratio = view.aspect_ratio;
            }
            None => self.frame_bounds(),
        }
        Ok(())
    }

    /// Camera node `i` of the scene (in traversal order) in the scene's coordinates.
    fn file_camera(&self, i: usize, origin: DVec3) -> Option<FileCamera> {
        let (world, cam) = self.cameras.get(i)?;
        let world = placement::rebased(world, origin);
        // glTF cameras look down their node's −Z with +Y up.
        let k = self.world_scale;
        let eye = world.transform_point3(Vec3::ZERO) * k;
        let forward = world.transform_vector3(-Vec3::Z) * k;
        let up = world.transform_vector3(Vec3::Y);
        let name = cam.name().map(str::to_owned);
        Some(match cam.projection() {
            gltf::camera::Projection::Perspective(p) => FileCamera {
                name,
                camera: Camera {
                    eye,
                    center: eye + forward,
                    up,
                    fovy_deg: p.yfov().to_degrees(),
                    ortho_half_height: None,
                },
                aspect_ratio: p.aspect_ratio(),
            },
            // ymag is the half height; the width follows the image aspect. xmag/ymag is
            // the camera's aspect: the image follows it unless both sides are given
            // (then ymag is kept).
            gltf::camera::Projection::Orthographic(o) => FileCamera {
                name,
                camera: Camera {
                    eye,
                    center: eye + forward,
                    up,
                    fovy_deg: 45.0,
                    ortho_half_height: Some(o.ymag() * k),
                },
                aspect_ratio: (o.xmag() > 0.0 && o.ymag() > 0.0).then(|| o.xmag() / o.ymag()),
            },
        })
    }

    /// Scales a very large or very small world (after rebasing) by a power of two so
    /// that its size is near 1. The renderers' arithmetic squares lengths (normals,
    /// sphere tests, d² of lights) and multiplies three of them (triangle tests), so
    /// f32 overflows for sizes far above 1e9 and underflows far below 1e-9; an image
    /// does not depend on the unit of length, and a power of two changes no mantissa.
    /// Lights and the camera follow (`Scene::transformed`), and so does the
    /// absorption of glass volumes.
    fn rescale(&mut self) {
        let (lo, hi) = self.bounds();
        let extent = (hi - lo).max_element();
        const FAR: f32 = 65536.0;
        if !extent.is_finite() || extent <= 0.0 || (1.0 / FAR..=FAR).contains(&extent) {
            return;
        }
        let k = (-extent.log2().round()).exp2();
        self.scene = self.scene.transformed(k, Vec3::ZERO);
        self.world_scale = k;
    }

    /// Scales the world by `k` (a power of two from an earlier load's [`rescale`]).
    fn rescale_by(&mut self, k: f32) {
        if k != 1.0 {
            self.scene = self.scene.transformed(k, Vec3::ZERO);
            self.world_scale = k;
        }
    }

    /// Bounds of all vertices (the unit cube when there are none or they are not finite).
    fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in self.scene.meshes.iter().flat_map(|m| &m.positions) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        // Instanced meshes: the corners of each mesh's box, placed by each transform.
        for inst in &self.scene.instanced {
            let (mlo, mhi) = inst.mesh.positions.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(a, b), p| (a.min(*p), b.max(*p)),
            );
            for m in &inst.transforms {
                for k in 0..8 {
                    let c = Vec3::select(
                        glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                        mhi,
                        mlo,
                    );
                    let w = m.transform_point3(c);
                    lo = lo.min(w);
                    hi = hi.max(w);
                }
            }
        }
        if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (Vec3::splat(-1.0), Vec3::splat(1.0))
        }
    }

    /// No usable camera: look down −Z at the bounds of the geometry from far enough
    /// that its bounding sphere fits a 45° vertical field of view.
    fn frame_bounds(&mut self) {
        let (lo, hi) = self.bounds();
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-6);
        let fovy = 45.0f32;
        let dist = radius / (fovy.to_radians() * 0.5).sin() * 1.05;
        self.scene.camera = Camera {
            eye: center + Vec3::new(0.0, 0.0, dist),
            center,
            up: Vec3::Y,
            fovy_deg: fovy,
            ortho_half_height: None,
        };
    }
}

/// Triangle list from TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN indices (glTF spec §3.7.2.1:
/// strip triangle i is (i, i+1, i+2) with the first two swapped on odd i to keep the
/// winding; fan triangle i is (0, i+1, i+2)).
pub fn triangulate(mode: gltf::mesh::Mode, idx: &[u32]) -> Vec<[u32; 3]> {
    use gltf::mesh::Mode;
    match mode {
        Mode::TriangleStrip => (0..idx.len().saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [idx[i], idx[i + 1], idx[i + 2]]
                } else {
                    [idx[i + 1], idx[i], idx[i + 2]]
                }
            })
            .collect(),
        Mode::TriangleFan => (1..idx.len().saturating_sub(1))
            .map(|i| [idx[0], idx[i], idx[i + 1]])
            .collect(),
        _ => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn emitters_alone_light_a_scene_and_far_scenes_are_rebased_on_the_camera() {
        let dir = tempfile::Builder::new()
            .prefix("ashray-gltf-far-")
            .tempdir()
            .unwrap();
        let far = crate::stability::far_gltf::write_scene(
            dir.path(),
            "far",
            [6378137.3, -1e7, 6.4e6],
            1.0,
        )
        .unwrap();
        let loaded = load(&far, &GltfOptions::default()).unwrap();
        // Lit by its emissive lamp only: no headlight, no warning about one.
        assert!(loaded.scene.lights.is_empty(), "{:?}", loaded.scene.lights);
        assert!(
            !loaded.warnings.iter().any(|w| w.contains("headlight")),
            "{:?}",
            loaded.warnings
        );
        // The world is rebased on the camera: it sits at the origin, and the geometry
        // a few units from it, with all of f32's digits for the detail.
        assert_eq!(loaded.scene.camera.eye, Vec3::ZERO);
        let lamp = loaded.scene.meshes.last().unwrap();
        assert!(
            lamp.positions.iter().all(|p| p.length() < 10.0),
            "{:?}",
            lamp.positions
        );
        // Asked for, the headlight comes even so.
        let opts = GltfOptions {
            headlight: true,
            ..Default::default()
        };
        assert_eq!(load(&far, &opts).unwrap().scene.lights.len(), 1);
    }

    /// A .gltf + .bin pair in a temp folder: one triangle, used by `nodes` (JSON). The
    /// folder is removed when the returned guard is dropped.
    fn write_scene(
        name: &str,
        nodes: &str,
        scene_nodes: &str,
    ) -> (tempfile::TempDir, std::path::PathBuf) {
        let tmp = tempfile::Builder::new()
            .prefix(&format!("ashray-gltf-{name}-"))
            .tempdir()
            .unwrap();
        let dir = tmp.path();
        let mut bin = Vec::new();
        for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(dir.join("tri.bin"), &bin).unwrap();
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":{scene_nodes}}}],"nodes":{nodes},
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
            "buffers":[{{"byteLength":36,"uri":"tri.bin"}}],"bufferViews":[{{"buffer":0,"byteLength":36}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
        );
        let path = dir.join("scene.gltf");
        std::fs::write(&path, json).unwrap();
        (tmp, path)
    }

    #[test]
    fn node_hierarchy_composes_world_matrices() {
        // Parent: translate (10, 0, 0) and scale 2; child: translate (0, 1, 0).
        // World = T(10,0,0)·S(2)·T(0,1,0): vertex (1,0,0) lands at (12, 2, 0).
        let (_dir, path) = write_scene(
            "hier",
            r#"[{"translation":[10,0,0],"scale":[2,2,2],"children":[1]},{"translation":[0,1,0],"mesh":0}]"#,
            "[0]",
        );
        // Without a camera the world is rebased on the centre of the geometry's bounds,
        // (11, 3, 0): the vertices (10, 2, 0), (12, 2, 0), (10, 4, 0) land 11, 3, 0 lower.
        let scene = load(&path, &GltfOptions::default()).unwrap().scene;
        let p = &scene.meshes[0].positions;
        assert_eq!(p[0], Vec3::new(-1.0, -1.0, 0.0));
        assert_eq!(p[1], Vec3::new(1.0, -1.0, 0.0));
        assert_eq!(p[2], Vec3::new(-1.0, 1.0, 0.0));
    }

    #[test]
    fn negative_determinant_keeps_the_front_face_counter_clockwise() {
        // The same triangle plain and mirrored in x: both must keep a +z geometric
        // normal (cross of the world-space edges), as glTF's winding rule says.
        let (_dir, path) = write_scene(
            "mirror",
            r#"[{"mesh":0},{"mesh":0,"scale":[-1,1,1]}]"#,
            "[0,1]",
        );
        let scene = load(&path, &GltfOptions::default()).unwrap().scene;
        for m in &scene.meshes {
            let [a, b, c] = m.indices[0].map(|i| m.positions[i as usize]);
            assert!(
                (b - a).cross(c - a).z > 0.0,
                "winding flipped: {:?}",
                m.indices[0]
            );
        }
    }

    #[test]
    fn strips_and_fans_become_triangle_lists() {
        use gltf::mesh::Mode;
        assert_eq!(
            triangulate(Mode::TriangleStrip, &[0, 1, 2, 3, 4]),
            vec![[0, 1, 2], [2, 1, 3], [2, 3, 4]]
        );
        assert_eq!(
            triangulate(Mode::TriangleFan, &[0, 1, 2, 3]),
            vec![[0, 1, 2], [0, 2, 3]]
        );
        assert_eq!(
            triangulate(Mode::Triangles, &[0, 1, 2, 3, 4]),
            vec![[0, 1, 2]]
        );
        assert!(triangulate(Mode::TriangleStrip, &[0, 1]).is_empty());
    }
}
