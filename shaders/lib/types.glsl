// Buffer layouts shared with the host (the constants that go in their fields are in
// lib/interface.glsl, which includes this file). The Rust side (src/gpu_types.rs) is the
// source of truth; tests/layout.rs compiles these structs into blocks (shaders/layout_probe.comp)
// and checks every member offset and array stride against it. Every vec3 is followed by
// a 4-byte scalar, so std430 adds no padding.

struct BvhNode {
    vec3 bmin;
    uint right_or_first;  // interior: right child index (left child = this + 1); leaf: first prim
    vec3 bmax;
    uint count;           // leaf: number of prims; 0 = interior node
};

// The wide BVH's node (src/gpu_types.rs `WideNode`): the boxes of four children as six
// rows of four, then per child its index (interior: a wide node; leaf: the first prim)
// and its prim count (0: interior). An empty slot has the box [+inf, +inf], which no
// ray enters.
struct WideNode {
    vec4 min_x;
    vec4 max_x;
    vec4 min_y;
    vec4 max_y;
    vec4 min_z;
    vec4 max_z;
    uvec4 child;
    uvec4 count;
};

struct Prim {
    vec3 p0;        // triangle vertex 0, or sphere centre
    uint material;
    vec3 p1;        // triangle vertex 1, or (radius, 0, 0)
    uint kind;
    vec3 p2;        // triangle vertex 2
    uint object;    // object id (1-based) of the placement, read by lib/aov.glsl only
};

struct PrimNormals {
    vec3 n0;
    float _pad0;
    vec3 n1;
    float _pad1;
    vec3 n2;
    float _pad2;
};

struct Plane {
    vec3 normal;
    float offset;   // plane: dot(normal, x) == offset
    uint material;
    uint object;    // object id (1-based), read by lib/aov.glsl only
    uint _pad[2];
};

struct Instance {
    vec4 world_to_object[3];  // rows of M^-1 (xyz linear part, w translation)
    uint blas_root;           // root node of the mesh's bottom-level BVH
    float inverse_error;      // max |M^-1 M - I| of the two stored matrices
    uint object;              // object id (1-based) of this placement, read by lib/aov.glsl
    uint wide_root;           // root of the mesh's bottom level among the wide nodes
    vec4 object_to_world[3];  // rows of M
};

struct Material {
    vec3 base_color;
    uint kind;
    vec3 specular;     // lobe colour k_s; F0 under Schlick; a tint under exact Fresnel
    float shininess;
    vec3 emission;
    float ior;
    vec3 attenuation;  // glass: Beer-Lambert sigma per unit length
    float reflectance;
    vec3 conductor_n;  // complex IOR n + ik of a conductor, per RGB channel
    uint model;
    vec3 conductor_k;
    uint fresnel;
    float roughness;   // Beckmann m or GGX alpha
    uint unlit;        // host only: emission that lights nothing
    uint maps;         // index + 1 of the MaterialMaps record; 0: none
    uint single_sided; // rays pass through the back of its triangles
    float f90;         // Schlick: reflectance at grazing incidence (1: Schlick's own)
    uint _pad[3];
};

// Textured glTF inputs (src/gpu_types.rs: TextureSlot, MaterialMaps); lib/maps.glsl.
struct TextureSlot {
    vec3 u_row;     // KHR_texture_transform: u' = dot(u_row.xy, uv) + u_row.z
    uint texture;   // index + 1; 0: none
    vec3 v_row;
    uint texcoord;  // UV set 0 or 1
};

struct MaterialMaps {
    TextureSlot base_color;
    TextureSlot metallic_roughness;  // metallic in B, roughness in G
    TextureSlot normal;
    TextureSlot emissive;
    vec4 base_color_factor;
    vec3 specular_f0;    // ((ior-1)/(ior+1))^2 * specularColorFactor
    float metallic_factor;
    float roughness_factor;
    float normal_scale;
    float alpha_cutoff;  // 0: opaque
    uint mapping;
    TextureSlot specular;        // KHR_materials_specular strength in A
    TextureSlot specular_color;  // KHR_materials_specular F0 colour in RGB
    float specular_factor;
    uint _pad[3];
};

struct TextureQuery {
    vec2 uv;
    float lod;
    uint texture;
};

struct PrimVec4s {
    vec4 v[3];
};

struct AreaLight {
    vec3 p0;        // sphere: centre; quad/triangle: corner
    uint kind;
    vec3 e1;        // quad/triangle: edge 1
    float radius;   // sphere: radius
    vec3 e2;        // quad/triangle: edge 2
    float cdf;      // inclusive CDF of the power-proportional choice
    vec3 radiance;
    float pmf;      // probability of choosing this light
};

struct Light {
    vec3 position;      // point/spot: position; directional: unit direction towards the light
    uint kind;
    vec3 intensity;     // colour * intensity
    float range;        // point/spot: KHR_lights_punctual range, 0 = unlimited
    vec3 direction;     // spot: the direction it shines along
    float angle_scale;  // spot: 1 / max(0.001, cos(inner) - cos(outer))
    float angle_offset; // spot: -cos(outer) * angle_scale
    float _pad[3];
};

// A ray of a ray set and what rays.comp found for it (src/gpu_types.rs: QueryRay, QueryHit).
struct QueryRay {
    vec3 origin;
    float tmax;
    vec3 dir;
    uint flags;
};

struct QueryHit {
    vec3 point;
    float t;       // -1: a miss
    vec3 normal;
    uint index;
};

struct RayCounters {
    uint primary;
    uint shadow;
    uint secondary;
    uint dropped;    // children lost to a full path stack
    uint truncated;  // invocations whose loop-limit probe failed
    uint high[3];    // high words of primary, shadow, secondary (carries)
};

// The auxiliary outputs of one pixel (src/gpu_types.rs AovTexel; lib/aov.glsl).
struct AovTexel {
    vec3 position;   // hit point, flattened scene's coordinates
    float depth;     // along the camera's viewing axis
    vec3 normal;     // shading normal, facing the ray
    float distance;  // along the ray
    vec3 albedo;     // base colour at the hit
    uint instance;   // object id, 0 = nothing
    uint material;   // material index + 1, 0 = nothing
    uint _pad[3];
};

layout(push_constant, std430) uniform PushConstants {
    vec3 eye;
    uint width;
    vec3 u_scaled;   // u * tan(fovx/2)
    uint height;
    vec3 v_scaled;   // v * tan(fovy/2)
    uint spp;
    vec3 w;
    uint max_depth;
    vec3 background;
    float min_throughput;
    uvec4 tile;      // x, y, width, height of this dispatch's tile, in pixels
    uint num_planes;
    uint light_samples;  // area-light samples per shading point
    uint num_prims;
    uint seed;
    uint tile_index;
    uint sample_offset;  // this pass traces samples [sample_offset, sample_offset + sample_count)
    uint sample_count;
    uint num_point_lights;  // lights[0 .. num_point_lights) are point lights, the rest directional
} pc;
