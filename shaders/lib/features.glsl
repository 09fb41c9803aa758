// Scene features as specialization constants. The host (src/render/specialize.rs) sets
// them from the scene's feature set, so the driver compiles out what a scene does not
// use: intersection code for absent primitive kinds, shading code for absent materials,
// loops over absent light kinds, the path stack without glass, the jitter at 1 spp.
// The defaults (everything on) are the "full" pipeline, correct for any scene.
// The ids are listed in src/render/specialize.rs (ids 1 and 2 are the workgroup size).
layout(constant_id = 0) const uint STACK_SIZE = 5u;        // pending glass refractions
layout(constant_id = 3) const bool HAS_TRIANGLES = true;
layout(constant_id = 4) const bool HAS_SPHERES = true;
layout(constant_id = 5) const bool HAS_PLANES = true;
layout(constant_id = 6) const bool HAS_VERTEX_NORMALS = true;
layout(constant_id = 7) const bool HAS_LAMBERT = true;
layout(constant_id = 8) const bool HAS_BLINN_PHONG = true;
layout(constant_id = 9) const bool HAS_EMISSION = true;
layout(constant_id = 10) const bool HAS_METAL = true;
layout(constant_id = 11) const bool HAS_COAT = true;
layout(constant_id = 12) const bool HAS_GLASS = true;
layout(constant_id = 13) const bool HAS_POINT_LIGHTS = true;       // point or spot lights
layout(constant_id = 14) const bool HAS_DIRECTIONAL_LIGHTS = true;
layout(constant_id = 15) const bool JITTER = true;          // spp > 1
// Read the BVH nodes / primitives through uniform-buffer views (bindings 8, 9) instead
// of storage buffers; see lib/buffers.glsl. A property of the device, not the scene.
layout(constant_id = 16) const bool UBO_NODES = false;
layout(constant_id = 17) const bool UBO_PRIMS = false;
// The camera model: pinhole (docs/theory.md) or orthographic (parallel rays).
layout(constant_id = 18) const bool ORTHOGRAPHIC = false;
layout(constant_id = 19) const bool HAS_SPOT_LIGHTS = true;
layout(constant_id = 20) const bool HAS_LIGHT_RANGE = true;
layout(constant_id = 21) const bool HAS_INSTANCES = true;       // two-level BVH
layout(constant_id = 22) const bool HAS_VOLUME = true;          // absorbing (coloured) glass
// Direct-light models beyond Blinn-Phong, Fresnel modes of the lobe, and lights with
// area (lib/brdf.glsl, lib/area_lights.glsl).
layout(constant_id = 23) const bool HAS_PHONG = true;
layout(constant_id = 24) const bool HAS_COOK_TORRANCE = true;
layout(constant_id = 25) const bool HAS_GGX = true;
layout(constant_id = 26) const bool HAS_FRESNEL_SCHLICK = true;
layout(constant_id = 27) const bool HAS_FRESNEL_DIELECTRIC = true;      // dielectric, in the lobe
layout(constant_id = 28) const bool HAS_FRESNEL_CONDUCTOR = true;
layout(constant_id = 29) const bool HAS_AREA_LIGHTS = true;
// Material maps (lib/textures.glsl, lib/maps.glsl): the number of textures and
// samplers (array sizes, so set from the scene even in the full pipeline), and what the
// per-hit evaluation needs.
layout(constant_id = 30) const uint TEXTURE_COUNT = 0u;
layout(constant_id = 31) const uint SAMPLER_COUNT = 0u;
layout(constant_id = 32) const bool HAS_MATERIAL_MAPS = true;
layout(constant_id = 33) const bool HAS_NORMAL_MAPS = true;
layout(constant_id = 34) const bool HAS_ALPHA_MASK = true;
layout(constant_id = 35) const bool HAS_VERTEX_COLORS = true;
// Single-sided materials: back faces are culled in traversal (glTF doubleSided false).
layout(constant_id = 36) const bool HAS_BACK_FACE_CULLING = true;
// Auxiliary outputs (lib/aov.glsl): the pixel-centre camera ray's first hit written to
// binding 12 (depth, normal, albedo, position, ids). A choice of the render, not of the
// scene: off unless a render asks for AOVs.
layout(constant_id = 37) const bool AOVS = false;
