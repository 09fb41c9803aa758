//! Scene → the flat buffers both renderers read.
//!
//! Triangles and spheres go into one BVH; the primitive array is permuted into leaf
//! order so a leaf's primitives are contiguous. Planes have no bounds and stay in a
//! small list tested outside the BVH.
use glam::Vec3;

use super::features::SceneFeatures;
use super::{Light, Scene, SceneError};
use crate::bvh::{self, Aabb, BuildOptions, BvhLayout, BvhStats};
use crate::gpu_types as gt;

/// Everything a renderer needs, in exactly the layout the shader reads.
#[derive(Clone, Debug)]
pub struct FlatScene {
    pub name: String,
    pub camera: super::Camera,
    /// What was added to the scene's coordinates to place it here (see the
    /// camera-relative placement in [`FlatScene::from_scene`]): zero, or minus the eye.
    pub offset: Vec3,
    pub nodes: Vec<gt::BvhNode>,
    /// The same trees collapsed to 4-wide nodes ([`crate::bvh::wide`]), the layout both
    /// renderers traverse when it is present. Empty: the binary nodes are traversed
    /// ([`FlatScene::set_bvh`] chose them, or the wide traversal's stack could not hold
    /// every path of this tree, or a leaf did not fit a stack entry:
    /// `bvh::wide::leaves_fit`).
    pub wide_nodes: Vec<gt::WideNode>,
    /// `bvh::wide::stack_need` of the wide trees (when `wide_nodes` is not empty).
    wide_stack_need: u32,
    pub prims: Vec<gt::Prim>,
    pub normals: Vec<gt::PrimNormals>,
    pub planes: Vec<gt::Plane>,
    pub materials: Vec<gt::Material>,
    /// Point and spot lights first, then directional ones (each group has its own
    /// shader loop); `num_point_lights` counts the first group.
    pub lights: Vec<gt::Light>,
    pub num_point_lights: u32,
    /// Emissive spheres, quads and triangles as lights ([`super::area_lights`]).
    pub area_lights: Vec<gt::AreaLight>,
    pub background: [f32; 3],
    /// The top-level BVH (everything, when nothing is instanced). `build_ms` includes
    /// the bottom-level builds.
    pub bvh_stats: BvhStats,
    /// The bottom-level BVHs of instanced meshes, summed (`None` without instancing).
    pub blas_stats: Option<BvhStats>,
    /// Instance records, indexed by the `material` field of PRIM_INSTANCE entries.
    pub instances: Vec<gt::Instance>,
    /// What the scene uses; see [`SceneFeatures`].
    pub features: SceneFeatures,
    /// Per-prim vertex attributes, parallel to `prims`, each present only when the scene
    /// uses it (else empty): UV0/UV1, COLOR_0, tangents.
    pub texcoords: Vec<gt::PrimVec4s>,
    pub colors: Vec<gt::PrimVec4s>,
    pub tangents: Vec<gt::PrimVec4s>,
    /// Records of the materials' textured inputs (empty when no material has one).
    pub material_maps: Vec<gt::MaterialMaps>,
    /// Shared, not copied: textures can be large.
    pub textures: std::sync::Arc<Vec<super::texture::Texture>>,
    pub samplers: Vec<super::texture::SamplerDesc>,
    /// The `material` AOV's id of each material ([`Scene::material_ids`]; empty:
    /// index + 1). Host-side only: the renderers report index + 1, and the AOV readback
    /// maps it.
    pub material_ids: Vec<u32>,
    /// A fingerprint of what [`FlatScene::repose`] keeps: the geometry, the
    /// materials and how many placements each instanced mesh has.
    geometry: u64,
}

/// What [`FlatScene::repose`] did with a new pose of the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reposed {
    /// Only placements, lights and the camera moved: the instance records, lights and
    /// camera were replaced and the top-level BVH refitted. The meshes' own BVHs (and
    /// everything else on the device) are as they were.
    Refitted,
    /// The new pose changes more than placements (the reason); flatten it anew. The
    /// flat scene may be partly updated and must not be rendered.
    Rebuild(&'static str),
}

/// How much costlier (by the SAH, relative to the root's area) a refitted top level
/// may grow than the tree built for the first pose before [`FlatScene::repose`] asks
/// for a rebuild: a refit keeps the tree's topology, and objects that moved far apart
/// leave boxes that overlap more and more.
pub const REFIT_COST_LIMIT: f64 = 2.0;

/// The fingerprint [`FlatScene::repose`] compares: positions, indices and materials of
/// every mesh, the spheres and planes, the materials, and the number of placements of
/// each instanced mesh (not where they are).
fn geometry_key(scene: &Scene) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let mesh = |m: &super::Mesh, h: &mut std::collections::hash_map::DefaultHasher| {
        bytemuck::cast_slice::<Vec3, u8>(&m.positions).hash(h);
        bytemuck::cast_slice::<[u32; 3], u8>(&m.indices).hash(h);
        m.material.hash(h);
    };
    for m in &scene.meshes {
        mesh(m, &mut h);
    }
    for i in &scene.instanced {
        mesh(&i.mesh, &mut h);
        i.transforms.len().hash(&mut h);
    }
    for s in &scene.spheres {
        bytemuck::bytes_of(&s.center).hash(&mut h);
        s.radius.to_bits().hash(&mut h);
        s.material.hash(&mut h);
    }
    for p in &scene.planes {
        bytemuck::bytes_of(&p.normal).hash(&mut h);
        bytemuck::bytes_of(&p.point).hash(&mut h);
        p.material.hash(&mut h);
    }
    bytemuck::cast_slice::<gt::Material, u8>(&scene.materials).hash(&mut h);
    scene.textures.len().hash(&mut h);
    h.finish()
}

/// The per-prim attribute arrays being built, `None` where the scene lacks them.
#[derive(Default)]
struct Attrs {
    texcoords: Option<Vec<gt::PrimVec4s>>,
    colors: Option<Vec<gt::PrimVec4s>>,
    tangents: Option<Vec<gt::PrimVec4s>>,
}

impl Attrs {
    fn like(f: &SceneFeatures) -> Attrs {
        let on = |b: bool| b.then(Vec::new);
        Attrs {
            texcoords: on(f.material_maps && (f.textures > 0)),
            colors: on(f.vertex_colors),
            tangents: on(f.normal_maps),
        }
    }

    /// Entries for a prim without the attributes (spheres, instance entries, meshes
    /// without them): zero UVs and tangents, white.
    fn push_default(&mut self) {
        if let Some(t) = &mut self.texcoords {
            t.push(gt::PrimVec4s::default());
        }
        if let Some(c) = &mut self.colors {
            c.push(gt::PrimVec4s { v: [[1.0; 4]; 3] });
        }
        if let Some(t) = &mut self.tangents {
            t.push(gt::PrimVec4s::default());
        }
    }

    fn push_triangle(&mut self, mesh: &super::Mesh, tri: [u32; 3]) {
        let corner = |f: &dyn Fn(usize) -> [f32; 4]| gt::PrimVec4s {
            v: tri.map(|i| f(i as usize)),
        };
        if let Some(t) = &mut self.texcoords {
            let uv = |k: usize, i: usize| mesh.uv[k].as_ref().map_or([0.0; 2], |v| v[i].to_array());
            t.push(corner(&|i| {
                let (a, b) = (uv(0, i), uv(1, i));
                [a[0], a[1], b[0], b[1]]
            }));
        }
        if let Some(c) = &mut self.colors {
            c.push(corner(&|i| {
                mesh.colors.as_ref().map_or([1.0; 4], |v| v[i].to_array())
            }));
        }
        if let Some(t) = &mut self.tangents {
            t.push(corner(&|i| {
                mesh.tangents.as_ref().map_or([0.0; 4], |v| v[i].to_array())
            }));
        }
    }

    fn permuted(&self, order: &[u32]) -> Attrs {
        let p = |v: &Option<Vec<gt::PrimVec4s>>| {
            v.as_ref()
                .map(|v| order.iter().map(|&i| v[i as usize]).collect())
        };
        Attrs {
            texcoords: p(&self.texcoords),
            colors: p(&self.colors),
            tangents: p(&self.tangents),
        }
    }

    fn extend(&mut self, other: Attrs) {
        for (a, b) in [
            (&mut self.texcoords, other.texcoords),
            (&mut self.colors, other.colors),
            (&mut self.tangents, other.tangents),
        ] {
            if let (Some(a), Some(b)) = (a, b) {
                a.extend(b);
            }
        }
    }
}

/// Appends a mesh's triangles (with their shading normals and bounds), each marked
/// with `object` (see [`gt::Prim::object`]).
fn push_mesh(
    mesh: &super::Mesh,
    object: u32,
    prims: &mut Vec<gt::Prim>,
    normals: &mut Vec<gt::PrimNormals>,
    bounds: &mut Vec<Aabb>,
    attrs: &mut Attrs,
) {
    for tri in &mesh.indices {
        attrs.push_triangle(mesh, *tri);
        let [a, b, c] = tri.map(|i| mesh.positions[i as usize]);
        prims.push(gt::Prim {
            p0: a.to_array(),
            p1: b.to_array(),
            p2: c.to_array(),
            material: mesh.material,
            kind: gt::PRIM_TRIANGLE,
            object,
        });
        let n = match &mesh.normals {
            Some(n) => tri.map(|i| n[i as usize].normalize_or_zero().to_array()),
            None => [[0.0; 3]; 3],
        };
        normals.push(gt::PrimNormals {
            n0: n[0],
            n1: n[1],
            n2: n[2],
            ..Default::default()
        });
        bounds.push(Aabb::from_points(&[a, b, c]));
    }
}

/// The first object id of each kind of placement, in the order of [`Scene::object`]:
/// world-space meshes, the placements of instanced meshes (mesh by mesh, transform by
/// transform), spheres, planes; ids start at 1 (0 is "nothing").
struct ObjectIds {
    /// First id of each instanced mesh's placements.
    instanced: Vec<u32>,
    spheres: u32,
    planes: u32,
}

impl ObjectIds {
    fn of(scene: &Scene) -> ObjectIds {
        let mut next = 1 + scene.meshes.len() as u32;
        let instanced = scene
            .instanced
            .iter()
            .map(|i| {
                let first = next;
                next += i.transforms.len() as u32;
                first
            })
            .collect();
        let spheres = next;
        ObjectIds {
            instanced,
            spheres,
            planes: spheres + scene.spheres.len() as u32,
        }
    }
    fn mesh(&self, k: usize) -> u32 {
        1 + k as u32
    }
    fn instance(&self, mesh: usize, transform: usize) -> u32 {
        self.instanced[mesh] + transform as u32
    }
    fn sphere(&self, k: usize) -> u32 {
        self.spheres + k as u32
    }
    fn plane(&self, k: usize) -> u32 {
        self.planes + k as u32
    }
}

/// The largest entry of |M⁻¹M − I| for the two stored 3×4 matrices, in f64, rounded up.
fn inverse_error(inv: &[[f32; 4]; 3], fwd: &[[f32; 4]; 3]) -> f32 {
    let m = |a: &[[f32; 4]; 3], i: usize, j: usize| {
        if i < 3 {
            a[i][j] as f64
        } else if j == 3 {
            1.0
        } else {
            0.0
        }
    };
    let mut worst = 0.0f64;
    for i in 0..3 {
        for j in 0..4 {
            let v: f64 = (0..4).map(|k| m(inv, i, k) * m(fwd, k, j)).sum();
            let id = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((v - id).abs());
        }
    }
    (worst * (1.0 + 1e-6)) as f32
}

impl FlatScene {
    /// Bytes of scene data the GPU path uploads (before placeholders and padding).
    pub fn gpu_bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(self.nodes.as_slice())
            + size_of_val(self.prims.as_slice())
            + size_of_val(self.normals.as_slice())
            + size_of_val(self.planes.as_slice())
            + size_of_val(self.materials.as_slice())
            + size_of_val(self.lights.as_slice())
            + size_of_val(self.instances.as_slice())
            + size_of_val(self.area_lights.as_slice())
            + size_of_val(self.texcoords.as_slice())
            + size_of_val(self.colors.as_slice())
            + size_of_val(self.tangents.as_slice())
            + size_of_val(self.material_maps.as_slice())
            + self.textures.iter().map(|t| t.bytes()).sum::<usize>()
    }

    /// Looks through `camera`, given in the coordinates of the [`Scene`] this was
    /// flattened from: the buffers stay, only the camera (and the projection the
    /// pipeline is specialised to) changes. This is how many views of one scene share
    /// one flattening, BVH and upload.
    pub fn set_camera(&mut self, camera: super::Camera) {
        self.camera = super::Camera {
            eye: camera.eye + self.offset,
            center: camera.center + self.offset,
            ..camera
        };
        self.features.orthographic = camera.ortho_half_height.is_some();
    }

    /// The bounds of everything in the BVH (planes, being unbounded, are not), in the
    /// coordinates of the [`Scene`] this was flattened from; `None` when it is empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let root = self.nodes.first()?;
        let (lo, hi) = (Vec3::from(root.bmin), Vec3::from(root.bmax));
        (lo.is_finite() && hi.is_finite() && lo.cmple(hi).all())
            .then(|| (lo - self.offset, hi - self.offset))
    }

    /// Flattens `scene` with the default [`FlattenOptions`].
    pub fn from_scene(scene: &Scene) -> Result<FlatScene, SceneError> {
        Self::from_scene_with(scene, &FlattenOptions::default())
    }

    /// Flattens `scene`: validates it, builds its BVHs as `opts` says, and lays out the
    /// buffers the renderers read.
    pub fn from_scene_with(scene: &Scene, opts: &FlattenOptions) -> Result<FlatScene, SceneError> {
        scene.validate()?;
        let (recentred, offset) = recentre(scene);
        let scene = recentred.as_ref().unwrap_or(scene);
        let area_lights = super::area_lights::collect(scene);
        let features = SceneFeatures::detect_with(scene, &area_lights);
        // Object ids (the `instance` AOV) in the order of [`Scene::object`].
        let ids = ObjectIds::of(scene);

        // Top-level entries and every bottom-level primitive share one index space, which
        // the BVH builder indexes (`bvh::MAX_PRIMITIVES`): checked before anything is built.
        let placements: usize = scene.instanced.iter().map(|i| i.transforms.len()).sum();
        let total = scene.unique_triangle_count() + scene.spheres.len() + placements;
        if total > bvh::MAX_PRIMITIVES {
            return Err(SceneError::InvalidGeometry(format!(
                "{total} primitives is more than this renderer indexes ({})",
                bvh::MAX_PRIMITIVES
            )));
        }

        // 1. The top level's primitives: world-space triangles and spheres, then one
        //    entry per placement of an instanced mesh, whose own BVH is built here.
        let mut top = Prims::with_capacity(
            &features,
            scene.unique_triangle_count() + scene.spheres.len(),
        );
        for (k, mesh) in scene.meshes.iter().enumerate() {
            top.push_mesh(mesh, ids.mesh(k));
        }
        for (k, s) in scene.spheres.iter().enumerate() {
            top.push_sphere(s, ids.sphere(k));
        }
        let (blases, placements) = bottom_levels(scene, &ids, &features, &mut top);
        // 2. The top-level BVH, its primitives permuted into leaf order, then each
        //    bottom-level BVH appended after it.
        //    With spatial splits a large triangle may be cut into pieces in several
        //    leaves; the permutation then lists it once per leaf, and its rows
        //    (vertices, normals, texture coordinates) are repeated with it.
        let bvh = if opts.spatial_splits {
            let triangle = |i: usize| top.triangle(i);
            let budget = bvh::spatial::BUDGET;
            bvh::spatial::build_spatial(&top.bounds, &triangle, budget, BuildOptions::default())
        } else {
            bvh::build(&top.bounds, BuildOptions::default())
        };
        let mut stats = bvh.stats;
        let mut nodes = bvh.nodes;
        let mut flat = top.permuted(&bvh.order);
        let (blas_roots, blas_stats) = append_bottom_levels(&mut nodes, &mut flat, blases);
        stats.build_ms += blas_stats.map_or(0.0, |b| b.build_ms);
        let instances = placements
            .into_iter()
            .map(|(k, m, object)| instance_record(&m, blas_roots[k], object))
            .collect();
        // Without vertex normals anywhere the buffer would be all zeros: leave it out.
        if !features.vertex_normals {
            flat.normals = Vec::new();
        }

        // 3. What lies outside the BVH: planes and lights; and the materials.
        let planes = flat_planes(scene, &ids);
        let (lights, num_point_lights) = flat_lights(scene);
        let flat = FlatScene {
            name: scene.name.clone(),
            camera: scene.camera,
            offset,
            nodes,
            prims: flat.prims,
            normals: flat.normals,
            planes,
            // Without records in use, no material refers to one.
            materials: scene
                .materials
                .iter()
                .map(|m| gt::Material {
                    maps: if features.material_maps { m.maps } else { 0 },
                    ..*m
                })
                .collect(),
            lights,
            num_point_lights,
            area_lights,
            background: scene.background.to_array(),
            bvh_stats: stats,
            blas_stats,
            instances,
            features,
            texcoords: flat.attrs.texcoords.unwrap_or_default(),
            colors: flat.attrs.colors.unwrap_or_default(),
            tangents: flat.attrs.tangents.unwrap_or_default(),
            material_maps: if features.material_maps {
                scene.material_maps.clone()
            } else {
                Vec::new()
            },
            textures: if features.textures > 0 {
                scene.textures.clone()
            } else {
                Default::default()
            },
            samplers: if features.textures > 0 {
                scene.samplers.clone()
            } else {
                Vec::new()
            },
            geometry: geometry_key(scene),
            material_ids: scene.material_ids.clone(),
            wide_nodes: Vec::new(),
            wide_stack_need: 0,
        };
        // The binary layout until a renderer asks for the wide one (`set_bvh`).
        Ok(flat)
    }

    /// The traversal-stack entries the trees of the layout in use can need, rounded up
    /// to a multiple of 8 (so that few pipelines are compiled): the deepest leaf's depth
    /// for the binary trees (near-child-first traversal pushes at most one entry per
    /// level), `bvh::wide::stack_need` for the wide ones. At most `BVH_STACK_SIZE`.
    pub fn traversal_stack(&self) -> u32 {
        let need = match self.bvh_layout() {
            BvhLayout::Wide => self.wide_stack_need,
            BvhLayout::Binary => {
                let blas = self.blas_stats.map_or(0, |b| b.depth);
                self.bvh_stats.depth.max(blas)
            }
        };
        need.max(1)
            .next_multiple_of(8)
            .min(crate::interface::BVH_STACK_SIZE)
    }

    /// The BVH layout the renderers traverse: the wide one when it is present.
    pub fn bvh_layout(&self) -> BvhLayout {
        match self.wide_nodes.is_empty() {
            true => BvhLayout::Binary,
            false => BvhLayout::Wide,
        }
    }

    /// Chooses the layout to traverse: `Wide` collapses the binary trees (the top level
    /// and each bottom level) into 4-wide nodes, `Binary` drops those. Returns the layout
    /// in use, which is `Binary` when the wide tree is not possible (see
    /// [`FlatScene::wide_nodes`]).
    pub fn set_bvh(&mut self, layout: BvhLayout) -> BvhLayout {
        self.wide_nodes.clear();
        if layout == BvhLayout::Wide && !self.nodes.is_empty() {
            let t = std::time::Instant::now();
            let mut wide = Vec::with_capacity(self.nodes.len() / 2 + 1);
            let top = bvh::wide::collapse(&self.nodes, 0, &mut wide);
            let mut need = bvh::wide::stack_need(&wide, top);
            // Placements of one mesh share its bottom level.
            let mut roots = std::collections::HashMap::new();
            for ins in &mut self.instances {
                ins.wide_root = *roots.entry(ins.blas_root).or_insert_with(|| {
                    let r = bvh::wide::collapse(&self.nodes, ins.blas_root, &mut wide);
                    need = need.max(bvh::wide::stack_need(&wide, r));
                    r
                });
            }
            if need <= crate::interface::BVH_STACK_SIZE && bvh::wide::leaves_fit(&wide) {
                self.wide_nodes = wide;
                self.wide_stack_need = need;
            }
            self.bvh_stats.collapse_ms = t.elapsed().as_secs_f64() * 1e3;
        }
        self.bvh_stats.wide_nodes = self.wide_nodes.len() as u32;
        self.bvh_layout()
    }

    /// Moves this flat scene to another pose of the [`Scene`] it was flattened from (an
    /// animation frame of the same file): the instances' placements, the lights, the
    /// background and the camera are taken from `scene`, and the top-level BVH is
    /// refitted (its topology kept, its boxes recomputed bottom-up) instead of rebuilt.
    /// The meshes' own BVHs do not change: an animated mesh is instanced, so its motion
    /// is its placement's. Anything else that differs (the geometry, the number of
    /// placements or lights, the features used) asks for a rebuild, as does a refit
    /// whose SAH cost grew more than [`REFIT_COST_LIMIT`] times the built tree's.
    pub fn repose(&mut self, scene: &Scene) -> Result<Reposed, SceneError> {
        scene.validate()?;
        // The same placement as the first pose's (see `from_scene`), so the meshes'
        // coordinates agree with what is stored.
        let shifted;
        let scene = if self.offset != Vec3::ZERO {
            shifted = scene.transformed(1.0, self.offset);
            &shifted
        } else {
            scene
        };
        if geometry_key(scene) != self.geometry {
            return Ok(Reposed::Rebuild("the geometry or materials differ"));
        }
        let area_lights = super::area_lights::collect(scene);
        let mut features = SceneFeatures::detect_with(scene, &area_lights);
        features.orthographic = self.features.orthographic;
        if features != self.features {
            return Ok(Reposed::Rebuild("the scene uses other features"));
        }
        let (lights, num_point_lights) = flat_lights(scene);
        // Same-sized buffers: an uploaded scene can be updated in place.
        if lights.len() != self.lights.len() || area_lights.len() != self.area_lights.len() {
            return Ok(Reposed::Rebuild("the number of lights differs"));
        }
        let placements: Vec<&glam::Mat4> = scene
            .instanced
            .iter()
            .filter(|i| !i.mesh.indices.is_empty() && !i.transforms.is_empty())
            .flat_map(|i| i.transforms.iter())
            .collect();
        if placements.len() != self.instances.len() {
            return Ok(Reposed::Rebuild("the number of placements differs"));
        }
        for (rec, m) in self.instances.iter_mut().zip(placements) {
            *rec = instance_record(m, rec.blas_root, rec.object);
        }
        self.lights = lights;
        self.num_point_lights = num_point_lights;
        self.area_lights = area_lights;
        self.background = scene.background.to_array();
        // `scene` is already in this flat scene's coordinates.
        self.camera = scene.camera;
        self.features.orthographic = scene.camera.ortho_half_height.is_some();
        if !self.nodes.is_empty() {
            refit(&mut self.nodes, &self.prims, &self.instances, 0);
            // The wide nodes copy the binary boxes: collapse the refitted tree again.
            let layout = self.bvh_layout();
            self.set_bvh(layout);
            let (_, _, cost) = crate::bvh::Bvh::compute_stats(&self.nodes);
            if cost > REFIT_COST_LIMIT * self.bvh_stats.sah_cost.max(f64::MIN_POSITIVE) {
                return Ok(Reposed::Rebuild(
                    "the refitted BVH grew too costly (objects moved far)",
                ));
            }
        }
        Ok(Reposed::Refitted)
    }
}

/// Camera-relative placement: a scene seen from far from the origin is moved so that
/// the camera sits at it (`Some(moved)`, and what was added). Both the stored
/// coordinates and the eye are f32, and near each other the subtraction p − eye is
/// exact (Sterbenz), so nothing of the scene is lost; but every coordinate the renderer
/// then computes with is small, with ulps to match (case 4 of `ashray stability`: at
/// 10⁶ the error against f64 falls from 13 % of pixels to none). Beyond 2¹⁰ an f32 ulp
/// exceeds 10⁻⁴; nearer, the scene is left where it is.
fn recentre(scene: &Scene) -> (Option<Scene>, Vec3) {
    if scene.camera.eye.abs().max_element() > 1024.0 {
        let offset = -scene.camera.eye;
        (Some(scene.transformed(1.0, offset)), offset)
    } else {
        (None, Vec3::ZERO)
    }
}

/// Primitives being gathered for one BVH: the records, their shading normals and
/// vertex attributes (parallel arrays), and the boxes the build sorts.
struct Prims {
    prims: Vec<gt::Prim>,
    normals: Vec<gt::PrimNormals>,
    bounds: Vec<Aabb>,
    attrs: Attrs,
}

impl Prims {
    fn with_capacity(features: &SceneFeatures, n: usize) -> Prims {
        Prims {
            prims: Vec::with_capacity(n),
            normals: Vec::with_capacity(n),
            bounds: Vec::with_capacity(n),
            attrs: Attrs::like(features),
        }
    }

    fn push_mesh(&mut self, mesh: &super::Mesh, object: u32) {
        push_mesh(
            mesh,
            object,
            &mut self.prims,
            &mut self.normals,
            &mut self.bounds,
            &mut self.attrs,
        );
    }

    fn push_sphere(&mut self, s: &super::Sphere, object: u32) {
        self.prims.push(gt::Prim {
            p0: s.center.to_array(),
            p1: [s.radius, 0.0, 0.0],
            material: s.material,
            kind: gt::PRIM_SPHERE,
            object,
            ..Default::default()
        });
        self.normals.push(gt::PrimNormals::default());
        self.attrs.push_default();
        self.bounds.push(Aabb {
            min: s.center - Vec3::splat(s.radius),
            max: s.center + Vec3::splat(s.radius),
        });
    }

    /// A top-level entry for placement `instance` of a mesh whose BVH root box is
    /// `root`, placed by `m`.
    fn push_instance(&mut self, instance: u32, root: Aabb, m: &glam::Mat4) {
        self.prims.push(gt::Prim {
            material: instance,
            kind: gt::PRIM_INSTANCE,
            ..Default::default()
        });
        self.normals.push(gt::PrimNormals::default());
        self.attrs.push_default();
        self.bounds.push(placed_box(root, m));
    }

    /// The records in BVH leaf order (`order[i]` is the primitive in slot `i`); the
    /// boxes are not needed after the build.
    /// Primitive `i`'s corners, when it is a triangle.
    fn triangle(&self, i: usize) -> Option<[Vec3; 3]> {
        let p = &self.prims[i];
        (p.kind == gt::PRIM_TRIANGLE).then(|| [p.p0.into(), p.p1.into(), p.p2.into()])
    }

    fn permuted(&self, order: &[u32]) -> Prims {
        Prims {
            prims: order.iter().map(|&i| self.prims[i as usize]).collect(),
            normals: order.iter().map(|&i| self.normals[i as usize]).collect(),
            bounds: Vec::new(),
            attrs: self.attrs.permuted(order),
        }
    }
}

/// Choices of how a scene is flattened.
#[derive(Clone, Copy, Debug, Default)]
pub struct FlattenOptions {
    /// Build the top-level BVH with spatial splits (`bvh::spatial`): slower to build,
    /// faster to trace where large triangles lie among small ones (`--spatial-splits`).
    pub spatial_splits: bool,
}

/// One instanced mesh's bottom-level BVH, over its object-space primitives.
struct Blas {
    bvh: bvh::Bvh,
    prims: Prims,
}

/// Builds the bottom-level BVH of every instanced mesh (in object space, shared by its
/// placements) and adds a top-level entry per placement to `top`, bounded by its
/// world-space box. Returns the BVHs and the placements: (BVH index, matrix, object id).
fn bottom_levels(
    scene: &Scene,
    ids: &ObjectIds,
    features: &SceneFeatures,
    top: &mut Prims,
) -> (Vec<Blas>, Vec<(usize, glam::Mat4, u32)>) {
    let mut blases = Vec::new();
    let mut placements = Vec::new();
    for (k, inst) in scene
        .instanced
        .iter()
        .enumerate()
        .filter(|(_, i)| !i.mesh.indices.is_empty() && !i.transforms.is_empty())
    {
        let mut prims = Prims::with_capacity(features, inst.mesh.indices.len());
        // Shared by every placement: the instance records hold the object ids.
        prims.push_mesh(&inst.mesh, 0);
        let bvh = bvh::build(&prims.bounds, BuildOptions::default());
        let root = Aabb {
            min: bvh.nodes[0].bmin.into(),
            max: bvh.nodes[0].bmax.into(),
        };
        for (j, m) in inst.transforms.iter().enumerate() {
            top.push_instance(placements.len() as u32, root, m);
            placements.push((blases.len(), *m, ids.instance(k, j)));
        }
        blases.push(Blas { bvh, prims });
    }
    (blases, placements)
}

/// Appends each bottom-level BVH after the top level, shifting its node and primitive
/// indices to their place in the shared buffers. Returns each one's root node and the
/// bottom levels' statistics, summed (`None` without instancing).
fn append_bottom_levels(
    nodes: &mut Vec<gt::BvhNode>,
    flat: &mut Prims,
    blases: Vec<Blas>,
) -> (Vec<u32>, Option<BvhStats>) {
    let mut roots = Vec::with_capacity(blases.len());
    let mut stats = None::<BvhStats>;
    for Blas { bvh, prims } in blases {
        let (node_base, prim_base) = (nodes.len() as u32, flat.prims.len() as u32);
        roots.push(node_base);
        nodes.extend(bvh.nodes.iter().map(|nd| {
            let mut nd = *nd;
            nd.right_or_first += if nd.count == 0 { node_base } else { prim_base };
            nd
        }));
        let ordered = prims.permuted(&bvh.order);
        flat.prims.extend(ordered.prims);
        flat.normals.extend(ordered.normals);
        flat.attrs.extend(ordered.attrs);
        let agg = stats.get_or_insert_with(BvhStats::default);
        agg.nodes += bvh.stats.nodes;
        agg.leaves += bvh.stats.leaves;
        agg.depth = agg.depth.max(bvh.stats.depth);
        agg.primitives += bvh.stats.primitives;
        agg.build_ms += bvh.stats.build_ms;
        // SAH costs of different trees do not add up meaningfully: leave it 0.
    }
    (roots, stats)
}

/// The scene's planes as the shader reads them (unit normal and offset).
fn flat_planes(scene: &Scene, ids: &ObjectIds) -> Vec<gt::Plane> {
    scene
        .planes
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let n = p.normal.normalize();
            gt::Plane {
                normal: n.to_array(),
                offset: n.dot(p.point),
                material: p.material,
                object: ids.plane(k),
                _pad: [0; 2],
            }
        })
        .collect()
}

/// Recomputes the boxes of the top-level subtree at `i` from its primitives, bottom up,
/// and returns its box. Instance entries are bounded by their mesh's BVH root placed by
/// the instance's (new) matrix; triangles and spheres by their own extent, as built.
/// The bottom-level trees are not entered: an instance entry is a leaf primitive here.
fn refit(
    nodes: &mut [gt::BvhNode],
    prims: &[gt::Prim],
    instances: &[gt::Instance],
    i: usize,
) -> Aabb {
    let n = nodes[i];
    let b = if n.count > 0 {
        let first = n.right_or_first as usize;
        prims[first..first + n.count as usize]
            .iter()
            .map(|p| prim_box(nodes, p, instances))
            .fold(Aabb::EMPTY, Aabb::union)
    } else {
        let left = refit(nodes, prims, instances, i + 1);
        let right = refit(nodes, prims, instances, n.right_or_first as usize);
        left.union(right)
    };
    nodes[i].bmin = b.min.to_array();
    nodes[i].bmax = b.max.to_array();
    b
}

/// A top-level primitive's box (as `from_scene` bounds it for the build).
fn prim_box(nodes: &[gt::BvhNode], p: &gt::Prim, instances: &[gt::Instance]) -> Aabb {
    match p.kind {
        gt::PRIM_SPHERE => {
            let c = Vec3::from(p.p0);
            Aabb {
                min: c - Vec3::splat(p.p1[0]),
                max: c + Vec3::splat(p.p1[0]),
            }
        }
        gt::PRIM_INSTANCE => {
            let inst = &instances[p.material as usize];
            let root = &nodes[inst.blas_root as usize];
            let r = inst.object_to_world;
            let m = glam::Mat4::from_cols_array_2d(&[r[0], r[1], r[2], [0.0, 0.0, 0.0, 1.0]])
                .transpose();
            placed_box(
                Aabb {
                    min: root.bmin.into(),
                    max: root.bmax.into(),
                },
                &m,
            )
        }
        _ => Aabb::from_points(&[p.p0.into(), p.p1.into(), p.p2.into()]),
    }
}

/// The world box of an object-space box placed by `m`: the box around its 8 corners.
fn placed_box(b: Aabb, m: &glam::Mat4) -> Aabb {
    let corners: Vec<Vec3> = (0..8)
        .map(|k| {
            let c = Vec3::new(
                if k & 1 == 0 { b.min.x } else { b.max.x },
                if k & 2 == 0 { b.min.y } else { b.max.y },
                if k & 4 == 0 { b.min.z } else { b.max.z },
            );
            m.transform_point3(c)
        })
        .collect();
    Aabb::from_points(&corners)
}

/// The shader's record of one placement `m` of the mesh whose BVH starts at `blas_root`.
fn instance_record(m: &glam::Mat4, blas_root: u32, object: u32) -> gt::Instance {
    let inv = m.inverse();
    let rows = [inv.row(0), inv.row(1), inv.row(2)].map(|r| r.to_array());
    let fwd = [m.row(0), m.row(1), m.row(2)].map(|r| r.to_array());
    gt::Instance {
        world_to_object: rows,
        blas_root,
        inverse_error: inverse_error(&rows, &fwd),
        object,
        // Set by `FlatScene::collapse_wide`.
        wide_root: 0,
        object_to_world: fwd,
    }
}

/// The scene's punctual lights as the shader reads them, point and spot lights first,
/// and how many of those there are.
fn flat_lights(scene: &Scene) -> (Vec<gt::Light>, u32) {
    let mut lights: Vec<gt::Light> = scene
        .lights
        .iter()
        .map(|l| match *l {
            Light::Point {
                position,
                color,
                intensity,
                range,
            } => gt::Light {
                position: position.to_array(),
                kind: gt::LIGHT_POINT,
                intensity: (color * intensity).to_array(),
                range: range.unwrap_or(0.0),
                ..Default::default()
            },
            Light::Spot {
                position,
                direction,
                color,
                intensity,
                range,
                inner_cone,
                outer_cone,
            } => {
                // KHR_lights_punctual's recommended falloff, precomputed per light.
                let scale = 1.0 / (inner_cone.cos() - outer_cone.cos()).max(0.001);
                gt::Light {
                    position: position.to_array(),
                    kind: gt::LIGHT_SPOT,
                    intensity: (color * intensity).to_array(),
                    range: range.unwrap_or(0.0),
                    direction: direction.normalize().to_array(),
                    angle_scale: scale,
                    angle_offset: -outer_cone.cos() * scale,
                    _pad: [0.0; 3],
                }
            }
            Light::Directional {
                direction,
                color,
                intensity,
            } => gt::Light {
                // Stored as the direction *towards* the light: what shading needs.
                position: (-direction.normalize()).to_array(),
                kind: gt::LIGHT_DIRECTIONAL,
                intensity: (color * intensity).to_array(),
                ..Default::default()
            },
        })
        .collect();
    // Stable: positional lights (point and spot) keep their order, then directional
    // lights keep theirs; the shader loops over the two groups separately.
    lights.sort_by_key(|l| l.kind == gt::LIGHT_DIRECTIONAL);
    let num_point_lights = lights
        .iter()
        .filter(|l| l.kind != gt::LIGHT_DIRECTIONAL)
        .count() as u32;
    (lights, num_point_lights)
}
