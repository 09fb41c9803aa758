#!/usr/bin/env python3
"""Independent reference images for ashray, rendered with Mitsuba 3 (docs/oracle.md).

    python3 scripts/make_refs.py                      # write the scenes, render the references
    python3 scripts/make_refs.py --scenes cornell     # only some scenes
    python3 scripts/make_refs.py --write-only         # only the glTF files
    python3 scripts/make_refs.py --compare ASHRAY     # render with ashray (GPU and --cpu), compare

Needs `pip install -r scripts/refs_requirements.txt` (mitsuba, numpy) and, for Mitsuba's
LLVM back end, LLVM 19 (Debian 12: `apt-get install libllvm19`; LLVM 15 fails with
"Cannot select: fmaximum"). The integrator is vectorised Dr.Jit code: it needs an
llvm_* variant (or cuda_* on an NVIDIA machine, untested); scalar variants are refused.

    python3 scripts/make_refs.py --selftest           # the oracle against closed forms
    python3 scripts/make_refs.py --experiment fade --compare ASHRAY   # a known difference

What it does:
1. writes small glTF 2.0 scenes (JSON + sibling .bin, one PNG texture) into
   tests/data/oracle/;
2. reads each file back with its own minimal glTF reader (node transforms, cameras,
   KHR_lights_punctual, materials) and converts it into a Mitsuba scene;
3. renders it with a Whitted integrator written here on top of Mitsuba (`Whitted`:
   emission + next-event estimation at non-delta hits, delta lobes followed up to
   --max-depth bounces after the camera ray, no indirect diffuse light), twice with
   independent seeds; writes the average as NAME.exr (half-float RGB) and the noise
   measured between the two halves into refs.json.
"""
import argparse
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "data" / "oracle"

WIDTH = HEIGHT = 128
MAX_DEPTH = 6

# --------------------------------------------------------------------------------------
# Geometry (numpy): every triangle counter-clockwise seen from its front.
# --------------------------------------------------------------------------------------


def quad(center, u, v):
    """Rectangle center ± u ± v; its front (CCW side) faces cross(u, v)."""
    c, u, v = (np.asarray(x, np.float64) for x in (center, u, v))
    pos = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float64)
    # [a, b, c], [a, c, d]: the layout ashray merges into one quad light.
    idx = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    return pos, idx, uv


def box(size):
    """Axis-aligned box centred at the origin, faces outwards (flat, 24 vertices)."""
    sx, sy, sz = (0.5 * s for s in size)
    faces = [
        ((sx, 0, 0), (0, 0, -sz), (0, sy, 0)),
        ((-sx, 0, 0), (0, 0, sz), (0, sy, 0)),
        ((0, sy, 0), (sx, 0, 0), (0, 0, -sz)),
        ((0, -sy, 0), (sx, 0, 0), (0, 0, sz)),
        ((0, 0, sz), (sx, 0, 0), (0, sy, 0)),
        ((0, 0, -sz), (-sx, 0, 0), (0, sy, 0)),
    ]
    pos, idx = [], []
    for c, u, v in faces:
        p, i, _ = quad(c, u, v)
        assert np.dot(np.cross(u, v), c) > 0
        idx.append(i + len(pos) * 4)
        pos.append(p)
    return np.concatenate(pos), np.concatenate(idx)


def uv_sphere(radius, segments, rings):
    """UV sphere: positions, triangles, unit normals, UVs (u around from +X, v from the
    north pole, 0 at the top of the image as glTF's UVs are). The seam is duplicated;
    pole triangles are single (no degenerate triangles)."""
    pos, nrm, uv = [], [], []
    for j in range(rings + 1):
        th = math.pi * j / rings
        for i in range(segments + 1):
            ph = 2 * math.pi * i / segments
            n = (math.sin(th) * math.cos(ph), math.cos(th), -math.sin(th) * math.sin(ph))
            nrm.append(n)
            pos.append([radius * x for x in n])
            uv.append((i / segments, j / rings))
    w = segments + 1
    idx = []
    for j in range(rings):
        for i in range(segments):
            a, b, c, d = j * w + i, (j + 1) * w + i, (j + 1) * w + i + 1, j * w + i + 1
            if j != rings - 1:
                idx.append((a, b, c))
            if j != 0:
                idx.append((a, c, d))
    pos, nrm, uv = np.array(pos), np.array(nrm), np.array(uv)
    idx = np.array(idx, np.uint32)
    # Orient every triangle outwards (the sign of its normal against its centroid).
    p0, p1, p2 = pos[idx[:, 0]], pos[idx[:, 1]], pos[idx[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) < 0
    idx[flip] = idx[flip][:, [0, 2, 1]]
    return pos, idx, nrm, uv


def quat_y(deg):
    h = math.radians(deg) / 2
    return [0.0, math.sin(h), 0.0, math.cos(h)]


def quat_from_matrix(m):
    m = np.asarray(m, np.float64)
    t = np.trace(m)
    if t > 0:
        s = 2 * math.sqrt(1 + t)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        k = int(np.argmax(np.diag(m)))
        i, j = (k + 1) % 3, (k + 2) % 3
        s = 2 * math.sqrt(1 + m[k, k] - m[i, i] - m[j, j])
        q = [0.0, 0.0, 0.0, (m[j, i] - m[i, j]) / s]
        q[k] = s / 4
        q[i] = (m[i, k] + m[k, i]) / s
        q[j] = (m[j, k] + m[k, j]) / s
    q = np.array(q)
    return (q / np.linalg.norm(q)).tolist()


def look_rotation(eye, target, up=(0, 1, 0)):
    """Quaternion turning a node so that its −Z looks from eye to target, +Y up (the
    glTF camera and spot light convention)."""
    f = np.asarray(target, np.float64) - np.asarray(eye, np.float64)
    z = -f / np.linalg.norm(f)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return quat_from_matrix(np.column_stack([x, y, z]))


def write_png(path, rgb8):
    """8-bit RGB PNG, no dependencies."""
    h, w, _ = rgb8.shape
    raw = b"".join(b"\x00" + rgb8[r].astype(np.uint8).tobytes() for r in range(h))

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


# --------------------------------------------------------------------------------------
# glTF writer
# --------------------------------------------------------------------------------------


class Gltf:
    def __init__(self, name):
        self.name = name
        self.bin = bytearray()
        self.doc = {
            "asset": {"version": "2.0", "generator": "ashray scripts/make_refs.py"},
            "scene": 0,
            "scenes": [{"nodes": []}],
            "nodes": [],
            "meshes": [],
            "materials": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [],
        }
        self.lights = []
        self.used_ext = set()

    def _accessor(self, data, ctype, atype, target, minmax=False):
        data = np.ascontiguousarray(data)
        while len(self.bin) % 4:
            self.bin.append(0)
        off = len(self.bin)
        self.bin += data.tobytes()
        self.doc["bufferViews"].append(
            {"buffer": 0, "byteOffset": off, "byteLength": data.nbytes, "target": target}
        )
        acc = {
            "bufferView": len(self.doc["bufferViews"]) - 1,
            "componentType": ctype,
            "count": int(data.shape[0]) if atype != "SCALAR" else int(data.size),
            "type": atype,
        }
        if minmax:
            acc["min"] = data.min(axis=0).tolist()
            acc["max"] = data.max(axis=0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def material(self, name, base=(1, 1, 1), metallic=0.0, roughness=1.0, emission=None,
                 strength=1.0, double_sided=True, transmission=None, ior=None, specular=None,
                 base_texture=None):
        m = {
            "name": name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [*map(float, base), 1.0],
                "metallicFactor": float(metallic),
                "roughnessFactor": float(roughness),
            },
            "doubleSided": bool(double_sided),
        }
        ext = {}
        if base_texture is not None:
            m["pbrMetallicRoughness"]["baseColorTexture"] = {"index": base_texture}
        if emission is not None:
            m["emissiveFactor"] = [float(x) for x in emission]
            if strength != 1.0:
                ext["KHR_materials_emissive_strength"] = {"emissiveStrength": float(strength)}
        if transmission is not None:
            ext["KHR_materials_transmission"] = {"transmissionFactor": float(transmission)}
        if ior is not None:
            ext["KHR_materials_ior"] = {"ior": float(ior)}
        if specular is not None:
            ext["KHR_materials_specular"] = {"specularFactor": float(specular)}
        if ext:
            m["extensions"] = ext
            self.used_ext |= set(ext)
        self.doc["materials"].append(m)
        return len(self.doc["materials"]) - 1

    def texture(self, uri, mag=9728, min_=9728, wrap=10497):
        d = self.doc
        d.setdefault("images", []).append({"uri": uri})
        d.setdefault("samplers", []).append(
            {"magFilter": mag, "minFilter": min_, "wrapS": wrap, "wrapT": wrap}
        )
        d.setdefault("textures", []).append(
            {"source": len(d["images"]) - 1, "sampler": len(d["samplers"]) - 1}
        )
        return len(d["textures"]) - 1

    def mesh(self, name, pos, idx, material, normals=None, uvs=None):
        attrs = {"POSITION": self._accessor(np.asarray(pos, np.float32), 5126, "VEC3", 34962, True)}
        if normals is not None:
            attrs["NORMAL"] = self._accessor(np.asarray(normals, np.float32), 5126, "VEC3", 34962)
        if uvs is not None:
            attrs["TEXCOORD_0"] = self._accessor(np.asarray(uvs, np.float32), 5126, "VEC2", 34962)
        ind = self._accessor(np.asarray(idx, np.uint32).ravel(), 5125, "SCALAR", 34963)
        self.doc["meshes"].append(
            {"name": name, "primitives": [{"attributes": attrs, "indices": ind, "material": material}]}
        )
        return len(self.doc["meshes"]) - 1

    def node(self, name, translation=None, rotation=None, scale=None, **kw):
        n = {"name": name, **kw}
        if translation is not None:
            n["translation"] = [float(x) for x in translation]
        if rotation is not None:
            n["rotation"] = [float(x) for x in rotation]
        if scale is not None:
            n["scale"] = [float(x) for x in scale]
        self.doc["nodes"].append(n)
        self.doc["scenes"][0]["nodes"].append(len(self.doc["nodes"]) - 1)
        return len(self.doc["nodes"]) - 1

    def add(self, name, pos, idx, material, normals=None, uvs=None, **trs):
        return self.node(name, mesh=self.mesh(name, pos, idx, material, normals, uvs), **trs)

    def camera(self, eye, target, yfov_deg):
        self.doc.setdefault("cameras", []).append(
            {
                "type": "perspective",
                "perspective": {
                    "yfov": math.radians(yfov_deg),
                    "aspectRatio": WIDTH / HEIGHT,
                    "znear": 0.01,
                },
            }
        )
        self.node("camera", translation=eye, rotation=look_rotation(eye, target),
                  camera=len(self.doc["cameras"]) - 1)

    def light(self, kind, color, intensity, translation=None, rotation=None, range_=None,
              inner=None, outer=None):
        lt = {"type": kind, "color": [float(c) for c in color], "intensity": float(intensity)}
        if range_ is not None:
            lt["range"] = float(range_)
        if kind == "spot":
            lt["spot"] = {"innerConeAngle": math.radians(inner), "outerConeAngle": math.radians(outer)}
        self.lights.append(lt)
        self.used_ext.add("KHR_lights_punctual")
        self.node(f"{kind}_light", translation=translation, rotation=rotation,
                  extensions={"KHR_lights_punctual": {"light": len(self.lights) - 1}})

    def write(self, folder):
        d = self.doc
        if self.lights:
            d["extensions"] = {"KHR_lights_punctual": {"lights": self.lights}}
        if self.used_ext:
            d["extensionsUsed"] = sorted(self.used_ext)
        d["buffers"] = [{"uri": f"{self.name}.bin", "byteLength": len(self.bin)}]
        (folder / f"{self.name}.bin").write_bytes(bytes(self.bin))
        (folder / f"{self.name}.gltf").write_text(json.dumps(d, indent=1) + "\n")
        return folder / f"{self.name}.gltf"


# --------------------------------------------------------------------------------------
# The scenes. y is up; lengths in metres; a camera in each. Each scene also says how it
# is to be rendered: light samples per hit (for ashray and the reference) and samples
# per pixel of the reference (in passes of PASS_SPP).
# --------------------------------------------------------------------------------------

LAMBERT = dict(metallic=0.0, specular=0.0)  # KHR_materials_specular 0: no specular term


def floor_quad(half, y=0.0):
    return quad((0, y, 0), (half, 0, 0), (0, 0, -half))  # front +Y


def scene_cornell():
    """(a) Cornell box lit only by a single-sided emissive quad under the ceiling."""
    g = Gltf("cornell")
    white = g.material("white", (0.73, 0.73, 0.73), **LAMBERT)
    red = g.material("red", (0.63, 0.065, 0.05), **LAMBERT)
    green = g.material("green", (0.14, 0.45, 0.091), **LAMBERT)
    lamp = g.material("lamp", (0, 0, 0), emission=(1.0, 0.85, 0.6), strength=12.0,
                      double_sided=False, **LAMBERT)
    walls = [
        ("floor", (0, 0, 0), (1, 0, 0), (0, 0, -1), white),
        ("ceiling", (0, 2, 0), (1, 0, 0), (0, 0, 1), white),
        ("back", (0, 1, -1), (1, 0, 0), (0, 1, 0), white),
        ("left", (-1, 1, 0), (0, 0, -1), (0, 1, 0), red),
        ("right", (1, 1, 0), (0, 0, 1), (0, 1, 0), green),
    ]
    for name, c, u, v, m in walls:
        p, i, _ = quad(c, u, v)
        g.add(name, p, i, m)
    # The lamp faces down (its front, counter-clockwise from below): the ceiling above
    # it gets no light.
    p, i, _ = quad((0, 1.98, 0), (0.25, 0, 0), (0, 0, 0.25))
    g.add("lamp", p, i, lamp)
    p, i = box((0.55, 1.2, 0.55))
    g.add("tall_box", p, i, white, translation=(-0.35, 0.6, -0.3), rotation=quat_y(22))
    p, i = box((0.55, 0.6, 0.55))
    g.add("short_box", p, i, white, translation=(0.37, 0.3, 0.35), rotation=quat_y(-17))
    g.camera((0, 1, 3.6), (0, 1, 0), 38)
    return g, dict(light_samples=16, ref_spp=4096, ashray_spp=512,
                   what="emissive-only Cornell box: single-sided quad lamp, Lambert walls, two boxes")


def scene_mirror_glass():
    """(b) A point light in a lamp shade over a Lambert floor; a mirror and a glass
    sphere stand outside its cone, a red cube inside it."""
    g = Gltf("mirror_glass")
    floor = g.material("floor", (0.8, 0.8, 0.8), **LAMBERT)
    red = g.material("red", (0.75, 0.12, 0.1), **LAMBERT)
    shade = g.material("shade", (0.5, 0.5, 0.5), **LAMBERT)
    mirror = g.material("mirror", (0.95, 0.93, 0.9), metallic=1.0, roughness=0.0)
    glass = g.material("glass", (1, 1, 1), metallic=0.0, roughness=0.0, transmission=1.0, ior=1.5)
    p, i, _ = floor_quad(4.0)
    g.add("floor", p, i, floor)
    # Lamp shade: four walls around the light, open below (cone half-angle atan 0.5)
    # and above (nothing there).
    for k, (c, u) in enumerate([((0.3, 2.85, 0), (0, 0, 0.3)), ((-0.3, 2.85, 0), (0, 0, -0.3)),
                                ((0, 2.85, 0.3), (-0.3, 0, 0)), ((0, 2.85, -0.3), (0.3, 0, 0))]):
        p, i, _ = quad(c, u, (0, 0.45, 0))
        g.add(f"shade{k}", p, i, shade)
    g.light("point", (1.0, 0.95, 0.85), 30.0, translation=(0, 3.0, 0))
    p, i = box((0.5, 0.5, 0.5))
    g.add("red_cube", p, i, red, translation=(0.55, 0.25, -0.5), rotation=quat_y(30))
    # Mirror at the back, facing the camera.
    p, i, _ = quad((0, 1.0, -2.6), (1.7, 0, 0), (0, 1.0, 0))
    g.add("mirror", p, i, mirror)
    pos, idx, _, _ = uv_sphere(0.5, 64, 32)
    g.add("glass_sphere", pos, idx, glass, translation=(-0.3, 0.5, 2.2))
    g.camera((0.4, 1.5, 6.2), (0, 0.6, 0), 36)
    return g, dict(light_samples=1, ref_spp=8192, ashray_spp=1024,
                   what="point light in a shade, mirror (metallic 1, roughness 0), glass sphere (ior 1.5), Lambert floor")


def scene_textured():
    """(c) A textured, smooth-shaded UV sphere and floor (rough dielectric, base colour
    from a checker PNG), one point light."""
    g = Gltf("textured")
    tex = g.texture("checker.png")  # NEAREST, no mipmaps, REPEAT
    ball = g.material("checker_ball", (1, 1, 1), metallic=0.0, roughness=0.5, base_texture=tex)
    floor = g.material("checker_floor", (0.6, 0.6, 0.6), metallic=0.0, roughness=0.8,
                       base_texture=tex)
    p, i, uv = floor_quad(3.0)
    g.add("floor", p, i, floor, uvs=uv * 3.0)
    pos, idx, nrm, uv = uv_sphere(0.8, 64, 32)
    g.add("ball", pos, idx, ball, normals=nrm, uvs=uv, translation=(0, 0.8, 0),
          rotation=quat_y(-30))
    g.light("point", (1.0, 1.0, 1.0), 25.0, translation=(1.8, 3.2, 2.2))
    g.camera((0.5, 1.6, 4.2), (0, 0.6, 0), 40)
    return g, dict(light_samples=1, ref_spp=4096, ashray_spp=1024,
                   what="checker-textured rough dielectric sphere (vertex normals) and floor, point light")


def checker_png(path):
    """8×8 checker of two sRGB colours, the top-left texel marked (orientation)."""
    a, b = np.array([230, 180, 60]), np.array([40, 90, 170])
    img = np.zeros((8, 8, 3), np.uint8)
    for y in range(8):
        for x in range(8):
            img[y, x] = a if (x + y) % 2 == 0 else b
    img[0, 0] = [200, 30, 30]
    write_png(path, img)


def scene_spot():
    """(d) A spot light with a range over a Lambert floor and wall, a box in its cone."""
    g = Gltf("spot")
    floor = g.material("floor", (0.8, 0.8, 0.8), **LAMBERT)
    wall = g.material("wall", (0.6, 0.7, 0.8), **LAMBERT)
    cube = g.material("cube", (0.8, 0.6, 0.2), **LAMBERT)
    p, i, _ = floor_quad(5.0)
    g.add("floor", p, i, floor)
    p, i, _ = quad((0, 2.5, -2.0), (5, 0, 0), (0, 2.5, 0))
    g.add("wall", p, i, wall)
    p, i = box((0.7, 0.7, 0.7))
    g.add("cube", p, i, cube, translation=(0.3, 0.35, -0.3), rotation=quat_y(15))
    eye = (-1.2, 3.0, 1.2)
    g.light("spot", (1.0, 0.9, 0.7), 40.0, translation=eye,
            rotation=look_rotation(eye, (0.4, 0.0, -0.6)), range_=5.5, inner=15.0, outer=32.0)
    g.camera((0.0, 2.2, 5.0), (0, 0.6, -0.5), 42)
    return g, dict(light_samples=1, ref_spp=4096, ashray_spp=1024,
                   what="spot light (inner 15°, outer 32°, range 5.5) over a Lambert floor and wall, a box")


def scene_directional():
    """(e) A directional light over rough metal and rough dielectric spheres and a
    rough dielectric floor (Appendix B everywhere)."""
    g = Gltf("directional")
    floor = g.material("floor", (0.5, 0.5, 0.5), metallic=0.0, roughness=0.8)
    gold = g.material("rough_gold", (1.0, 0.77, 0.34), metallic=1.0, roughness=0.5)
    red = g.material("rough_red", (0.7, 0.1, 0.1), metallic=0.0, roughness=0.6)
    steel = g.material("rough_steel", (0.6, 0.6, 0.62), metallic=1.0, roughness=0.3)
    p, i, _ = floor_quad(4.0)
    g.add("floor", p, i, floor)
    pos, idx, nrm, _ = uv_sphere(0.6, 64, 32)
    g.add("gold_ball", pos, idx, gold, normals=nrm, translation=(-0.75, 0.6, 0))
    g.add("red_ball", pos, idx, red, normals=nrm, translation=(0.75, 0.6, 0))
    p, i = box((0.5, 0.5, 0.5))
    g.add("steel_cube", p, i, steel, translation=(0.0, 0.25, 1.0), rotation=quat_y(40))
    sun_from = (-1.5, 4.0, 2.0)
    g.light("directional", (1.0, 0.96, 0.9), 3.0, translation=sun_from,
            rotation=look_rotation(sun_from, (0, 0, 0)))
    g.camera((0.3, 1.4, 4.0), (0, 0.5, 0), 40)
    return g, dict(light_samples=1, ref_spp=4096, ashray_spp=1024,
                   what="directional light, rough gold (metallic 1, roughness 0.5), rough red dielectric (0.6), rough steel cube (0.3), rough floor")


def scene_area_pbr():
    """(f) A single-sided quad lamp over rough metal, smooth plastic (metallic 0,
    roughness 0: Fresnel mirror ray + diffuse) and rough dielectric spheres."""
    g = Gltf("area_pbr")
    floor = g.material("floor", (0.7, 0.7, 0.7), **LAMBERT)
    silver = g.material("rough_silver", (0.95, 0.93, 0.88), metallic=1.0, roughness=0.4)
    plastic = g.material("smooth_blue_plastic", (0.1, 0.25, 0.7), metallic=0.0, roughness=0.0)
    green = g.material("rough_green", (0.2, 0.6, 0.2), metallic=0.0, roughness=0.7)
    lamp = g.material("lamp", (0, 0, 0), emission=(1.0, 0.95, 0.9), strength=6.0,
                      double_sided=False, **LAMBERT)
    p, i, _ = floor_quad(4.0)
    g.add("floor", p, i, floor)
    p, i, _ = quad((0.3, 2.4, 0.3), (0.6, 0, 0), (0, 0, 0.6))  # front faces down
    g.add("lamp", p, i, lamp)
    pos, idx, nrm, _ = uv_sphere(0.5, 64, 32)
    for name, m, x in [("silver", silver, -1.15), ("plastic", plastic, 0.0), ("green", green, 1.15)]:
        g.add(f"{name}_ball", pos, idx, m, normals=nrm, translation=(x, 0.5, 0))
    g.camera((0.0, 1.2, 4.3), (0, 0.55, 0), 40)
    return g, dict(light_samples=16, ref_spp=2048, ashray_spp=512,
                   what="single-sided quad lamp over rough silver (0.4), smooth blue plastic (roughness 0), rough green (0.7), Lambert floor")


SCENES = {
    "cornell": scene_cornell,
    "mirror_glass": scene_mirror_glass,
    "textured": scene_textured,
    "spot": scene_spot,
    "directional": scene_directional,
    "area_pbr": scene_area_pbr,
}


def write_scenes(names):
    OUT.mkdir(parents=True, exist_ok=True)
    checker_png(OUT / "checker.png")
    settings = {}
    for name in names:
        g, s = SCENES[name]()
        g.write(OUT)
        settings[name] = s
    return settings


# --------------------------------------------------------------------------------------
# glTF reader: just what the scenes above use (and a little more), independent of the
# writer: the references are rendered from the files, not from the generator's arrays.
# --------------------------------------------------------------------------------------

COMPONENTS = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def quat_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def node_matrix(n):
    if "matrix" in n:
        return np.array(n["matrix"], np.float64).reshape(4, 4).T  # column-major
    m = np.eye(4)
    s = np.diag(n.get("scale", [1, 1, 1]))
    m[:3, :3] = quat_matrix(n.get("rotation", [0, 0, 0, 1])) @ s
    m[:3, 3] = n.get("translation", [0, 0, 0])
    return m


def read_gltf(path):
    path = Path(path)
    doc = json.loads(path.read_text())
    buffers = [(path.parent / b["uri"]).read_bytes() for b in doc["buffers"]]

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        dt = np.dtype(COMPONENTS[a["componentType"]])
        k = WIDTHS[a["type"]]
        start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = v.get("byteStride", k * dt.itemsize)
        raw = buffers[v["buffer"]]
        rows = [np.frombuffer(raw, dt, k, start + r * stride) for r in range(a["count"])] \
            if stride != k * dt.itemsize else \
            [np.frombuffer(raw, dt, k * a["count"], start)]
        return np.concatenate(rows).reshape(a["count"], k)

    shapes, cameras, lights = [], [], []
    light_defs = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])

    def visit(ni, parent):
        n = doc["nodes"][ni]
        m = parent @ node_matrix(n)
        if "mesh" in n:
            for prim in doc["meshes"][n["mesh"]]["primitives"]:
                assert prim.get("mode", 4) == 4, "triangles only"
                at = prim["attributes"]
                p = accessor(at["POSITION"]).astype(np.float64)
                p = p @ m[:3, :3].T + m[:3, 3]
                idx = accessor(prim["indices"]).reshape(-1, 3).astype(np.uint32) \
                    if "indices" in prim else np.arange(len(p), dtype=np.uint32).reshape(-1, 3)
                if np.linalg.det(m[:3, :3]) < 0:
                    idx = idx[:, [0, 2, 1]]  # glTF: a mirroring transform flips the winding
                nrm = None
                if "NORMAL" in at:
                    nrm = accessor(at["NORMAL"]).astype(np.float64) @ np.linalg.inv(m[:3, :3])
                    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
                uv = accessor(at["TEXCOORD_0"]).astype(np.float64) if "TEXCOORD_0" in at else None
                shapes.append(dict(name=n.get("name", f"node{ni}"), positions=p, indices=idx,
                                   normals=nrm, uvs=uv, material=prim.get("material")))
        if "camera" in n:
            cameras.append((m, doc["cameras"][n["camera"]]))
        lt = n.get("extensions", {}).get("KHR_lights_punctual")
        if lt is not None:
            lights.append((m, light_defs[lt["light"]]))
        for c in n.get("children", []):
            visit(c, m)

    for ni in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        visit(ni, np.eye(4))
    return doc, shapes, cameras, lights


# --------------------------------------------------------------------------------------
# Mitsuba: set-up, the glTF material as a BSDF, the Whitted integrator, the conversion.
# --------------------------------------------------------------------------------------

LLVM_CANDIDATES = [
    "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1",
    "/usr/lib/x86_64-linux-gnu/libLLVM-19.so",
    "/usr/lib/llvm-19/lib/libLLVM.so.1",
    "/usr/lib/aarch64-linux-gnu/libLLVM.so.19.1",
]

mi = dr = None


def setup_mitsuba(variant):
    """Import Mitsuba with `variant`; the LLVM variants get LLVM 19 where installed
    (Dr.Jit would otherwise load the system's default libLLVM, which on Debian 12 is
    LLVM 15: too old for the kernels Mitsuba 3.9 generates)."""
    global mi, dr
    if not variant.endswith("_rgb") or variant.startswith("scalar"):
        sys.exit(f"variant {variant!r}: use an RGB JIT variant (llvm_ad_rgb or cuda_ad_rgb)")
    if variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ:
        for c in LLVM_CANDIDATES:
            if os.path.exists(c):
                os.environ["DRJIT_LIBLLVM_PATH"] = c
                break
    import drjit
    import mitsuba

    mi, dr = mitsuba, drjit
    mi.set_variant(variant)
    define_plugins()


def define_plugins():
    global GltfPBR, Whitted

    class GltfPBR(mi.BSDF):
        """glTF 2.0 metallic-roughness, the BRDF of the specification's Appendix B:
        f = (1 − F)·c_diff/π + F·D·V, c_diff = baseColor·(1 − metallic),
        F = F0 + (F90 − F0)(1 − ⟨v,h⟩)⁵, F0 = mix(F0_d, baseColor, metallic),
        F90 = mix(F90_d, 1, metallic), D = GGX(α = roughness²), V = height-correlated
        Smith. Two-sided (a back-side query is mirrored to the front). Roughness 0: the
        specular term is a delta mirror of weight F(⟨n,v⟩) (sampled only), the diffuse
        term stays."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.base = props.get_texture("base_color")
            self.factor = mi.Color3f(props.get("fr", 1.0), props.get("fg", 1.0), props.get("fb", 1.0))
            self.metallic = props.get("metallic", 1.0)
            self.roughness = props.get("roughness", 1.0)
            self.f0d = props.get("f0_dielectric", 0.04)
            self.f90d = props.get("f90_dielectric", 1.0)
            self.alpha = self.roughness ** 2
            self.smooth = self.roughness == 0.0
            both = mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
            lobes = [(mi.BSDFFlags.DeltaReflection if self.smooth else mi.BSDFFlags.GlossyReflection) | both]
            if self.metallic < 1.0:
                lobes.append(mi.BSDFFlags.DiffuseReflection | both)
            self.m_components = lobes
            flags = lobes[0]
            for f in lobes[1:]:
                flags = flags | f
            self.m_flags = flags

        def _color(self, si, active):
            return self.base.eval(si, active) * self.factor

        def _fresnel(self, base, c):
            m = self.metallic
            f0 = dr.lerp(mi.Color3f(self.f0d), base, m)
            f90 = self.f90d * (1 - m) + m
            x = 1 - dr.clip(c, 0.0, 1.0)
            x5 = dr.square(dr.square(x)) * x
            return f0 + (f90 - f0) * x5

        def eval(self, ctx, si, wo, active=True):
            flip = mi.Frame3f.cos_theta(si.wi) < 0
            wi = mi.Vector3f(si.wi.x, si.wi.y, dr.select(flip, -si.wi.z, si.wi.z))
            wo = mi.Vector3f(wo.x, wo.y, dr.select(flip, -wo.z, wo.z))
            ci, co = wi.z, wo.z
            ok = active & (ci > 0) & (co > 0)
            base = self._color(si, ok)
            h = dr.normalize(wi + wo)
            F = self._fresnel(base, dr.dot(wi, h))
            value = (1 - F) * base * ((1 - self.metallic) / dr.pi)
            if not self.smooth:
                a2 = self.alpha * self.alpha
                nh = h.z
                D = a2 / (dr.pi * dr.square(nh * nh * (a2 - 1) + 1))
                V = 0.5 / (co * dr.sqrt(ci * ci * (1 - a2) + a2) + ci * dr.sqrt(co * co * (1 - a2) + a2))
                value += F * D * V
            return dr.select(ok, value * co, 0.0)

        def pdf(self, ctx, si, wo, active=True):
            same = mi.Frame3f.cos_theta(si.wi) * mi.Frame3f.cos_theta(wo) > 0
            return dr.select(active & same, dr.abs(mi.Frame3f.cos_theta(wo)) / dr.pi, 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            bs = dr.zeros(mi.BSDFSample3f)
            ci = mi.Frame3f.cos_theta(si.wi)
            if self.smooth and (int(ctx.type_mask) & int(mi.BSDFFlags.DeltaReflection)):
                bs.wo = mi.reflect(si.wi)
                bs.pdf = 1.0
                bs.eta = 1.0
                bs.sampled_type = mi.UInt32(int(mi.BSDFFlags.DeltaReflection))
                bs.sampled_component = mi.UInt32(0)
                w = self._fresnel(self._color(si, active), dr.abs(ci))
                return bs, dr.select(active & (ci != 0), w, 0.0)
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
            wo = mi.Vector3f(wo.x, wo.y, dr.select(ci < 0, -wo.z, wo.z))
            bs.wo = wo
            bs.pdf = self.pdf(ctx, si, wo, active)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(int(mi.BSDFFlags.DiffuseReflection))
            bs.sampled_component = mi.UInt32(1)
            value = self.eval(ctx, si, wo, active)
            return bs, dr.select(active & (bs.pdf > 0), value / bs.pdf, 0.0)

        def to_string(self):
            return f"GltfPBR[metallic={self.metallic}, roughness={self.roughness}]"

    class Whitted(mi.SamplingIntegrator):
        """Whitted-style ray tracing as ashray does it: at every hit the emission seen,
        plus next-event estimation at surfaces with a non-delta lobe (every emitter:
        punctual ones once, emitters with area `light_samples` times); delta lobes
        (mirror, glass reflection/refraction by Fresnel) are followed by sampling them
        (unbiased for the Fresnel split) for up to `max_depth` bounces after the camera
        ray. No indirect diffuse or glossy light. Shadow rays are blocked by every
        surface (glass too: no caustics). Punctual lights get KHR_lights_punctual's
        range window and spot cone here (Mitsuba's own spot profile differs)."""

        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.max_depth = props.get("max_depth", MAX_DEPTH)
            self.light_samples = props.get("light_samples", 1)
            self.lights = []

        def aov_names(self):
            return []

        def falloff(self, meta, ds):
            f = mi.Float(1.0)
            if meta.get("range"):
                q = dr.square(ds.dist / meta["range"])
                f *= dr.clip(1 - q * q, 0.0, 1.0)
            if meta["kind"] == "spot":
                c = dr.dot(mi.Vector3f(*meta["direction"]), -ds.d)
                a = dr.clip(c * meta["scale"] + meta["offset"], 0.0, 1.0)
                f *= a * a
            return f

        def sample(self, scene, sampler, ray, medium=None, active=True):
            ctx = mi.BSDFContext()
            ctx_delta = mi.BSDFContext()
            ctx_delta.type_mask = int(mi.BSDFFlags.Delta)
            L = mi.Spectrum(0.0)
            beta = mi.Spectrum(1.0)
            active = mi.Bool(active)
            ray = mi.Ray3f(ray)
            for depth in range(self.max_depth + 1):
                si = scene.ray_intersect(ray, active)
                hit = active & si.is_valid()
                L += dr.select(hit, beta * si.emitter(scene, hit).eval(si, hit), 0.0)
                bsdf = si.bsdf(ray)
                flags = dr.select(hit, bsdf.flags(), 0)
                nee = hit & mi.has_flag(flags, mi.BSDFFlags.Smooth)
                ng = dr.select(dr.dot(si.n, ray.d) < 0, si.n, -si.n)
                for emitter, meta in self.lights:
                    k = self.light_samples if meta["kind"] == "area" else 1
                    acc = mi.Spectrum(0.0)
                    for _ in range(k):
                        ds, w = emitter.sample_direction(si, sampler.next_2d(nee), nee)
                        ok = nee & (ds.pdf > 0) & (dr.dot(ng, ds.d) > 0)
                        if meta["kind"] in ("point", "spot"):
                            w = w * self.falloff(meta, ds)
                        ok &= ~scene.ray_test(si.spawn_ray_to(ds.p), ok)
                        f = bsdf.eval(ctx, si, si.to_local(ds.d), ok)
                        acc += dr.select(ok, f * w, 0.0)
                    L += beta * acc * (1.0 / k)
                if depth == self.max_depth:
                    break
                delta = hit & mi.has_flag(flags, mi.BSDFFlags.Delta)
                bs, w = bsdf.sample(ctx_delta, si, sampler.next_1d(delta), sampler.next_2d(delta), delta)
                delta &= (bs.pdf > 0) & mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
                beta = dr.select(delta, beta * w, 0.0)
                ray = si.spawn_ray(si.to_world(bs.wo))
                active = delta & dr.any(beta > 0)
            return L, mi.Bool(True), []

    mi.register_bsdf("gltf_pbr", lambda props: GltfPBR(props))


def rgb(c):
    return {"type": "rgb", "value": [float(x) for x in c]}


# Refuse 0 < roughness < 0.25, where ashray's smooth-surface approximation departs from
# Appendix B by design (docs/oracle.md, "Known differences"); False renders Appendix B.
STRICT_ROUGHNESS = True

SAMPLER_WRAP = {10497: "repeat", 33071: "clamp", 33648: "mirror"}


def convert_material(doc, index, folder):
    """(Mitsuba BSDF dict, emitted radiance or None, one-sided emitter?) for a glTF
    material, following ashray's mapping (docs/oracle.md)."""
    m = doc["materials"][index] if index is not None else {"doubleSided": False}
    pbr = m.get("pbrMetallicRoughness", {})
    ext = m.get("extensions", {})
    base = pbr.get("baseColorFactor", [1, 1, 1, 1])[:3]
    metallic = pbr.get("metallicFactor", 1.0)
    rough = pbr.get("roughnessFactor", 1.0)
    ior = ext.get("KHR_materials_ior", {}).get("ior", 1.5)
    emission = None
    if any(c > 0 for c in m.get("emissiveFactor", [0, 0, 0])):
        s = ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
        emission = [c * s for c in m["emissiveFactor"]]
        if m.get("doubleSided", False):
            raise NotImplementedError("double-sided emitters (Mitsuba's area lights are one-sided)")
    tr = ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0.0)
    if tr > 0:
        assert tr == 1.0 and rough == 0.0, "only smooth, fully transmissive glass"
        return {"type": "dielectric", "int_ior": float(ior), "ext_ior": 1.0,
                "specular_transmittance": rgb(base)}, emission
    spec = ext.get("KHR_materials_specular", {})
    sf = spec.get("specularFactor", 1.0)
    scol = spec.get("specularColorFactor", [1, 1, 1])
    assert scol == [1, 1, 1], "specularColorFactor: not converted"
    f0d = min(((ior - 1) / (ior + 1)) ** 2, 1.0) * sf
    texture = None
    if "baseColorTexture" in pbr:
        t = doc["textures"][pbr["baseColorTexture"]["index"]]
        smp = doc.get("samplers", [{}])[t["sampler"]] if "sampler" in t else {}
        assert smp.get("wrapS", 10497) == smp.get("wrapT", 10497)
        assert smp.get("minFilter") in (9728, 9729), "textures without mipmaps only"
        assert smp.get("magFilter") == smp.get("minFilter")
        texture = {"type": "bitmap", "filename": str(folder / doc["images"][t["source"]]["uri"]),
                   "filter_type": "nearest" if smp.get("magFilter") == 9728 else "bilinear",
                   "wrap_mode": SAMPLER_WRAP[smp.get("wrapS", 10497)], "raw": False}
    if metallic == 0.0 and sf == 0.0 and texture is None:
        # No specular term at all (F0 = F90 = 0): Lambert.
        return {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": rgb(base)}}, emission
    assert rough == 0.0 or rough >= 0.25 or not STRICT_ROUGHNESS, \
        "0 < roughness < 0.25: ashray adds a mirror ray of the whole scene there (docs/oracle.md); not compared"
    return {"type": "gltf_pbr", "base_color": texture or rgb([1, 1, 1]),
            "fr": float(base[0]), "fg": float(base[1]), "fb": float(base[2]),
            "metallic": float(metallic), "roughness": float(rough),
            "f0_dielectric": float(f0d), "f90_dielectric": float(sf)}, emission


def mitsuba_scene(gltf_path, spp_per_pass, width=WIDTH, height=HEIGHT, sampler="independent"):
    """The Mitsuba scene of a glTF file and the integrator's light list metadata."""
    gltf_path = Path(gltf_path)
    doc, shapes, cameras, lights = read_gltf(gltf_path)
    scene = {"type": "scene"}
    for k, s in enumerate(shapes):
        bsdf, emission = convert_material(doc, s["material"], gltf_path.parent)
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(bsdf)
        if emission is not None:
            props["emitter"] = mi.load_dict({"type": "area", "radiance": rgb(emission)})
        has_n, has_uv = s["normals"] is not None, s["uvs"] is not None
        mesh = mi.Mesh(s["name"], len(s["positions"]), len(s["indices"]), props, has_n, has_uv)
        p = mi.traverse(mesh)

        def put(key, arr, dtype):
            p[key] = type(p[key])(np.ascontiguousarray(arr, dtype).ravel())  # the variant's buffer type

        put("vertex_positions", s["positions"], np.float32)
        put("faces", s["indices"], np.uint32)
        if has_n:
            put("vertex_normals", s["normals"], np.float32)
        if has_uv:
            put("vertex_texcoords", s["uvs"], np.float32)
        p.update()
        scene[f"shape_{k:03d}"] = mesh
    meta = {}
    for k, (m, lt) in enumerate(lights):
        color = np.array(lt.get("color", [1, 1, 1])) * lt.get("intensity", 1.0)
        pos = m[:3, 3].tolist()
        fwd = -m[:3, 2] / np.linalg.norm(m[:3, 2])  # the node's −Z
        key = f"punctual_{k}"
        if lt["type"] == "directional":
            scene[key] = {"type": "directional", "direction": fwd.tolist(), "irradiance": rgb(color)}
            meta[key] = {"kind": "directional"}
        else:
            scene[key] = {"type": "point", "position": pos, "intensity": rgb(color)}
            meta[key] = {"kind": lt["type"], "range": lt.get("range")}
            if lt["type"] == "spot":
                sp = lt.get("spot", {})
                ci = math.cos(sp.get("innerConeAngle", 0.0))
                co = math.cos(sp.get("outerConeAngle", math.pi / 4))
                scale = 1.0 / max(0.001, ci - co)
                meta[key].update(direction=fwd.tolist(), scale=scale, offset=-co * scale)
    cm, cam = cameras[0]
    assert cam["type"] == "perspective"
    # glTF cameras look down −Z with +Y up and +X right; Mitsuba's down +Z with +Y up
    # and +X to the left of the image: turn the node's frame by diag(−1, 1, −1).
    to_world = cm @ np.diag([-1.0, 1.0, -1.0, 1.0])
    scene["camera"] = {
        "type": "perspective",
        "fov_axis": "y",
        "fov": math.degrees(cam["perspective"]["yfov"]),
        "near_clip": 1e-3,
        "far_clip": 1e4,
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
        "sampler": {"type": sampler, "sample_count": spp_per_pass},
        "film": {"type": "hdrfilm", "width": width, "height": height,
                 "rfilter": {"type": "box"}, "pixel_format": "rgb",
                 "component_format": "float32"},
    }
    loaded = mi.load_dict(scene)
    lights_meta = []
    for e in loaded.emitters():
        lights_meta.append((e, meta.get(e.id(), {"kind": "area"})))
    return loaded, lights_meta


# --------------------------------------------------------------------------------------
# Rendering, noise, comparison
# --------------------------------------------------------------------------------------

PASS_SPP = 16
EPS = 1e-2
T_START = time.time()


def relmse(a, b):
    """mean over pixels and channels of (a − b)² / (b² + 1e-2), b the reference."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.mean((a - b) ** 2 / (b ** 2 + EPS)))


def channel_means(img):
    return [float(x) for x in np.asarray(img, np.float64).mean(axis=(0, 1))]


def ashray_args(name, s, out="OUT.exr", seed=None):
    args = ["render", f"tests/data/oracle/{name}.gltf", "-o", out, "--width", str(WIDTH),
            "--height", str(HEIGHT), "--spp", str(s["ashray_spp"]), "--light-samples",
            str(s["light_samples"]), "--max-depth", str(MAX_DEPTH), "--min-throughput", "0"]
    if seed is not None:
        args += ["--seed", str(seed)]
    return args


def render_reference(name, s, variant):
    """Two independent halves of s["ref_spp"] samples (seeds 0… and 1_000_000…)."""
    scene, lights = mitsuba_scene(OUT / f"{name}.gltf", PASS_SPP)
    integ = Whitted(mi.Properties())
    integ.max_depth = MAX_DEPTH
    integ.light_samples = s["light_samples"]
    integ.lights = lights
    passes = max(1, s["ref_spp"] // PASS_SPP // 2)
    halves = []
    t0 = time.time()
    for h in range(2):
        acc = np.zeros((HEIGHT, WIDTH, 3))
        for k in range(passes):
            img = mi.render(scene, integrator=integ, spp=PASS_SPP, seed=h * 1_000_000 + k)
            acc += np.array(img, np.float64)[:, :, :3]
        halves.append(acc / passes)
    seconds = time.time() - t0
    return halves, 2 * passes * PASS_SPP, seconds


def write_exr(path, img, half=True):
    bmp = mi.Bitmap(np.ascontiguousarray(img, np.float32), mi.Bitmap.PixelFormat.RGB)
    if half:
        bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float16, False)
    bmp.write(str(path))


def read_exr(path):
    return np.array(mi.Bitmap(str(path)), np.float64)[:, :, :3]


def make_refs(names, variant):
    settings = write_scenes(names)
    refs_path = OUT / "refs.json"
    refs = json.loads(refs_path.read_text()) if refs_path.exists() else {}
    refs.setdefault("scenes", {})
    refs.update({
        "generator": "scripts/make_refs.py",
        "mitsuba": mi.__version__,
        "drjit": dr.__version__,
        "variant": variant,
        "integrator": "Whitted (scripts/make_refs.py): emission + next-event estimation at "
                      "non-delta hits, delta lobes sampled, max_depth bounces after the camera ray",
        "width": WIDTH,
        "height": HEIGHT,
        "max_depth": MAX_DEPTH,
        "relmse": "mean over pixels and RGB channels of (a - b)^2 / (b^2 + 1e-2), b = reference",
    })
    for name in names:
        s = settings[name]
        halves, spp, seconds = render_reference(name, s, variant)
        ref = 0.5 * (halves[0] + halves[1])
        write_exr(OUT / f"{name}.exr", ref)
        stored = read_exr(OUT / f"{name}.exr")
        ma, mb, mr = channel_means(halves[0]), channel_means(halves[1]), channel_means(ref)
        between = relmse(halves[0], halves[1])
        refs["scenes"][name] = {
            "what": s["what"],
            "gltf": f"{name}.gltf",
            "reference": f"{name}.exr",
            "reference_format": "OpenEXR, RGB half float (linear radiance)",
            "spp": spp,
            "light_samples": s["light_samples"],
            "max_depth": MAX_DEPTH,
            "seeds": f"passes of {PASS_SPP} spp, seeds 0..{spp // PASS_SPP // 2 - 1} and "
                     f"1000000..{1000000 + spp // PASS_SPP // 2 - 1}",
            "render_seconds": round(seconds, 1),
            "channel_means": mr,
            "noise": {
                "relmse_between_halves": between,
                # E[(A − B)²] = 2σ²_half and σ²_full = σ²_half/2: the stored image's own
                # relMSE against the noise-free image is about a quarter of it.
                "relmse_reference_estimate": between / 4,
                "mean_rel_diff_between_halves": [(a - b) / r if r else 0.0 for a, b, r in zip(ma, mb, mr)],
                "half_float_relmse": relmse(stored, ref),
            },
            "ashray": {
                "args": ashray_args(name, s),
                "command": "ashray " + " ".join(ashray_args(name, s)),
                "spp": s["ashray_spp"],
                "light_samples": s["light_samples"],
                "max_depth": MAX_DEPTH,
                "min_throughput": 0,
            },
        }
        print(f"{name:13s} {spp:5d} spp  {seconds:6.1f} s  means {np.round(mr, 4)}  "
              f"relMSE(halves) {between:.2e}  mean diff {np.round(refs['scenes'][name]['noise']['mean_rel_diff_between_halves'], 5)}",
              flush=True)
        key = "make_refs_seconds" if set(names) == set(SCENES) else "last_partial_run_seconds"
        refs[key] = round(time.time() - T_START, 1)
        refs_path.write_text(json.dumps(refs, indent=1) + "\n")
    return refs


def compare(ashray, names, out_json, seeds=(0,)):
    """Render every scene with ashray (GPU default and --cpu) and compare."""
    refs = json.loads((OUT / "refs.json").read_text())
    rows = {}
    tmp = Path(tempfile.mkdtemp(prefix="oracle-"))
    for name in names:
        r = refs["scenes"][name]
        ref = read_exr(OUT / r["reference"])
        rm = channel_means(ref)
        rows[name] = {}
        for dev in ("gpu", "cpu"):
            for seed in (seeds if dev == "cpu" else seeds[:1]):
                out = tmp / f"{name}-{dev}-{seed}.exr"
                args = [a if a != "OUT.exr" else str(out) for a in r["ashray"]["args"]]
                if seed:
                    args += ["--seed", str(seed)]
                if dev == "cpu":
                    args.append("--cpu")
                t0 = time.time()
                res = subprocess.run([ashray, *args], cwd=ROOT, capture_output=True, text=True)
                dt = time.time() - t0
                if res.returncode != 0:
                    rows[name][f"{dev}{seed or ''}"] = {"error": res.stderr.strip()[-500:]}
                    print(name, dev, "FAILED", res.stderr.strip()[-300:], flush=True)
                    continue
                a = read_exr(out)
                am = channel_means(a)
                # Means without the pixels that see a bright emitter (reference above
                # 1.5 in some channel, and their neighbours): the Cornell lamp alone
                # holds two thirds of that image's sum.
                bright = ref.max(axis=2) > 1.5
                near = bright.copy()
                near[1:] |= bright[:-1]
                near[:-1] |= bright[1:]
                near[:, 1:] |= bright[:, :-1]
                near[:, :-1] |= bright[:, 1:]
                dim = ~near
                row = {
                    "mean_ratio": [x / y for x, y in zip(am, rm)],
                    "mean_ratio_dim": [float(x / y) for x, y in zip(a[dim].mean(axis=0), ref[dim].mean(axis=0))],
                    "dim_pixels": int(dim.sum()),
                    "relmse": relmse(a, ref),
                    "seconds": round(dt, 1),
                    "max_abs_diff": float(np.abs(a - ref).max()),
                    "pixels_over_10pct": int(np.sum(np.abs(a - ref).max(axis=2) > 0.1 * ref.max(axis=2) + 0.01)),
                }
                rows[name][f"{dev}{seed or ''}"] = row
                print(f"{name:13s} {dev}{seed or ''}  ratio {np.round(row['mean_ratio'], 4)}  "
                      f"relMSE {row['relmse']:.2e}  ({dt:.0f} s)", flush=True)
                np.save(tmp / f"{name}-{dev}-{seed}.npy", a)
        if "cpu" in rows[name] and "cpu1" in rows[name]:
            a0 = np.load(tmp / f"{name}-cpu-0.npy")
            a1 = np.load(tmp / f"{name}-cpu-1.npy")
            rows[name]["ashray_cpu_relmse_between_seeds"] = relmse(a0, a1)
    Path(out_json).write_text(json.dumps({"tmp": str(tmp), "scenes": rows}, indent=1) + "\n")
    return rows


def polygon_irradiance(p, n, verts, front):
    """Irradiance at p (normal n) from a uniform single-sided polygon of radiance 1
    whose front faces `front` (Lambert's formula; 0 where p is behind it)."""
    if np.dot(p - verts[0], front) <= 0:
        return 0.0
    r = [(v - p) / np.linalg.norm(v - p) for v in verts]
    e = 0.0
    for k in range(len(r)):
        a, b = r[k], r[(k + 1) % len(r)]
        c = np.cross(a, b)
        e += math.acos(np.clip(np.dot(a, b), -1, 1)) * np.dot(n, c) / np.linalg.norm(c)
    return abs(0.5 * e)


def selftest(variant):
    """The oracle against closed forms, through the same glTF → Mitsuba path: a Lambert
    floor under a point light (ρ/π · I cos θ / d²), under a spot light with a range (×
    the KHR cone and window), under a directional light (ρ/π · E cos θ) and under a
    single-sided quad lamp, in front and behind (Lambert's polygon formula). Camera rays
    are intersected with the floor analytically, using glTF's camera conventions."""
    tmp = Path(tempfile.mkdtemp(prefix="oracle-selftest-"))
    res = 48
    eye, target, fov = np.array([0.3, 2.0, 2.4]), np.array([0.0, 0.0, 0.0]), 50.0
    rho = 0.6
    lamp = [np.array(v) for v in ([-0.3, 0.9, -0.2], [0.5, 0.9, -0.2], [0.5, 0.9, 0.4], [-0.3, 0.9, 0.4])]
    spot_at, spot_to = np.array([0.4, 1.5, 0.3]), np.array([-0.2, 0.0, -0.1])
    sun_from = np.array([1.0, 2.0, 0.5])
    cases = {}
    for case in ("point", "spot", "directional", "lamp_down", "lamp_up"):
        g = Gltf(f"selftest_{case}")
        fl = g.material("floor", (rho, rho, rho), **LAMBERT)
        p, i, _ = floor_quad(3.0)
        g.add("floor", p, i, fl)
        if case == "point":
            g.light("point", (1, 1, 1), 2.0, translation=(0.2, 1.0, -0.3))
        elif case == "spot":
            g.light("spot", (1, 1, 1), 3.0, translation=spot_at,
                    rotation=look_rotation(spot_at, spot_to), range_=2.2, inner=10.0, outer=35.0)
        elif case == "directional":
            g.light("directional", (1, 1, 1), 1.5, translation=sun_from,
                    rotation=look_rotation(sun_from, (0, 0, 0)))
        else:
            lm = g.material("lamp", (0, 0, 0), emission=(1, 1, 1), double_sided=False, **LAMBERT)
            c = sum(lamp) / 4
            u, v = (lamp[1] - lamp[0]) / 2, (lamp[3] - lamp[0]) / 2
            if case == "lamp_up":
                u, v = v, u  # cross(u, v) = +Y: emits away from the floor (else −Y)
            p, i, _ = quad(c, u, v)
            g.add("lamp", p, i, lm)
        g.camera(eye, target, fov)
        cases[case] = g.write(tmp)
    # Analytic image: 4×4 sub-pixel points per pixel (Mitsuba's box filter averages
    # over the pixel).
    f = (target - eye) / np.linalg.norm(target - eye)
    w = -f
    u = np.cross([0, 1, 0], w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    t = math.tan(math.radians(fov) / 2)
    worst = {}
    for case, path in cases.items():
        scene, lights = mitsuba_scene(path, 64, res, res)
        integ = Whitted(mi.Properties())
        integ.lights, integ.light_samples = lights, 16
        img = np.zeros((res, res, 3))
        for k in range(4):
            img += np.array(mi.render(scene, integrator=integ, spp=64, seed=k), np.float64)[:, :, :3] / 4
        ana = np.zeros((res, res))
        mask = np.ones((res, res), bool)
        for jj in range(res):
            for ii in range(res):
                acc = 0.0
                for sy in range(4):
                    for sx in range(4):
                        a = t * (ii + (sx + 0.5) / 4 - res / 2) / (res / 2)
                        b = t * (res / 2 - (jj + (sy + 0.5) / 4)) / (res / 2)
                        d = a * u + b * v - w
                        d /= np.linalg.norm(d)
                        q = eye + (-eye[1] / d[1]) * d
                        ql = eye + ((0.9 - eye[1]) / d[1]) * d
                        if abs(q[0]) > 3 or abs(q[2]) > 3 or (
                                case.startswith("lamp") and -0.3 <= ql[0] <= 0.5 and -0.2 <= ql[2] <= 0.4):
                            mask[jj, ii] = False  # off the floor, or the lamp is seen
                            continue
                        n = np.array([0.0, 1.0, 0.0])
                        if case == "point":
                            l = np.array([0.2, 1.0, -0.3]) - q
                            r2 = l @ l
                            e = 2.0 * max(0.0, l[1] / math.sqrt(r2)) / r2
                        elif case == "spot":
                            l = spot_at - q
                            dd = math.sqrt(l @ l)
                            axis = (spot_to - spot_at) / np.linalg.norm(spot_to - spot_at)
                            ci, co = math.cos(math.radians(10)), math.cos(math.radians(35))
                            cone = np.clip((np.dot(axis, -l / dd) - co) / (ci - co), 0, 1) ** 2
                            win = np.clip(1 - (dd / 2.2) ** 4, 0, 1)
                            e = 3.0 * cone * win * max(0.0, l[1] / dd) / dd ** 2
                        elif case == "directional":
                            e = 1.5 * max(0.0, sun_from[1] / np.linalg.norm(sun_from))
                        else:
                            front = np.array([0, -1.0, 0]) if case == "lamp_down" else np.array([0, 1.0, 0])
                            e = polygon_irradiance(q, n, lamp, front)
                        acc += rho / math.pi * e / 16
                ana[jj, ii] = acc
        # Pixels next to an edge of the floor or the lamp are left out: the jittered
        # samples there may fall on the other side of the edge.
        inner = mask.copy()
        inner[1:, :] &= mask[:-1, :]
        inner[:-1, :] &= mask[1:, :]
        inner[:, 1:] &= mask[:, :-1]
        inner[:, :-1] &= mask[:, 1:]
        mask = inner
        m = img.mean(axis=2)[mask]
        ana = ana[mask]
        err = float(np.abs(m - ana).max() / max(ana.max(), 1e-9))
        ratio = float(m.mean() / ana.mean() - 1) if ana.mean() > 0 else float(m.mean())
        worst[case] = dict(pixels=int(mask.sum()), max_err_over_max=err, mean_ratio_minus_1=ratio)
        print(f"selftest {case:12s} {mask.sum():5d} floor pixels: max |Mitsuba − closed form| / max "
              f"= {err:.2e}, mean ratio − 1 = {ratio:+.2e}" + (" (absolute: nothing behind a "
              "single-sided lamp)" if ana.mean() == 0 else ""), flush=True)
    worst["gltf_pbr_vs_numpy"] = check_gltf_pbr()
    return worst


def appendix_b(base, metallic, rough, wi, wo):
    """glTF Appendix B, f·cos θ_o, straight from the specification's formulas (numpy)."""
    h = (wi + wo) / np.linalg.norm(wi + wo)
    a2 = rough ** 4
    f0 = 0.04 * (1 - metallic) + base * metallic
    F = f0 + (1 - f0) * (1 - abs(wi @ h)) ** 5
    nl, nv, nh = wo[2], wi[2], h[2]
    D = a2 * (nh > 0) / (math.pi * (nh * nh * (a2 - 1) + 1) ** 2)
    V = 0.5 / (nl * math.sqrt(nv * nv * (1 - a2) + a2) + nv * math.sqrt(nl * nl * (1 - a2) + a2))
    return ((1 - F) * base * (1 - metallic) / math.pi + F * D * V) * nl


def check_gltf_pbr():
    """The BSDF plugin against the numpy formula on random direction pairs, and the GGX
    lobe's normalisation ∫ D cos θ_h dω_h = 1 by quadrature."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for base, metallic, rough in [((0.8, 0.4, 0.2), 0.0, 0.5), ((1.0, 0.77, 0.34), 1.0, 0.5),
                                  ((0.6, 0.6, 0.62), 1.0, 0.3), ((0.2, 0.6, 0.2), 0.3, 1.0)]:
        bsdf = mi.load_dict({"type": "gltf_pbr", "base_color": rgb([1, 1, 1]), "fr": base[0],
                             "fg": base[1], "fb": base[2], "metallic": metallic, "roughness": rough})
        n = 256
        d = rng.normal(size=(2, n, 3))
        d /= np.linalg.norm(d, axis=2, keepdims=True)
        d[:, :, 2] = np.abs(d[:, :, 2])
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(d[0].T.astype(np.float32))
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        got = np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(d[1].T.astype(np.float32)))).T
        want = np.array([appendix_b(np.array(base), metallic, rough, d[0, k], d[1, k]) for k in range(n)])
        worst = max(worst, float(np.max(np.abs(got - want) / (np.abs(want) + 1e-3))))
    # ∫ D(h) cos θ_h dω_h over the hemisphere, α = 0.25 (roughness 0.5).
    a2 = 0.25 ** 2
    c = np.linspace(0, 1, 200001)
    D = a2 / (np.pi * (c * c * (a2 - 1) + 1) ** 2)
    norm = float(np.trapezoid(D * c, c) * 2 * np.pi)
    print(f"selftest gltf_pbr     eval vs Appendix B (numpy): max relative error {worst:.1e}; "
          f"∫D cos = {norm:.6f}", flush=True)
    return dict(max_rel_err=worst, ggx_normalisation=norm)


def sphere_mask(eye, target, fov, centre, radius, res=WIDTH):
    """Pixels whose centre ray (glTF camera conventions) hits the sphere."""
    f = np.asarray(target, float) - eye
    w = -f / np.linalg.norm(f)
    u = np.cross([0, 1, 0], w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    t = math.tan(math.radians(fov) / 2)
    jj, ii = np.mgrid[0:res, 0:res] + 0.5
    d = (t * (ii - res / 2) / (res / 2))[..., None] * u + (t * (res / 2 - jj) / (res / 2))[..., None] * v - w
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    oc = np.asarray(eye, float) - centre
    b = d @ oc
    return b * b - (oc @ oc - radius ** 2) > 0


def experiment(which, ashray):
    """ashray's approximations that the reference scenes stay clear of, measured
    (docs/oracle.md, "Known differences"). Writes nothing into the repository."""
    global STRICT_ROUGHNESS
    STRICT_ROUGHNESS = False
    tmp = Path(tempfile.mkdtemp(prefix=f"oracle-{which}-"))

    def run(g, light_samples, ref_spp, ashray_spp):
        path = g.write(tmp)
        scene, lights = mitsuba_scene(path, PASS_SPP)
        integ = Whitted(mi.Properties())
        integ.lights, integ.light_samples = lights, light_samples
        n = ref_spp // PASS_SPP
        ref = sum(np.array(mi.render(scene, integrator=integ, spp=PASS_SPP, seed=k), np.float64)[:, :, :3]
                  for k in range(n)) / n
        out = tmp / f"{g.name}.exr"
        subprocess.run([ashray, "render", str(path), "-o", str(out), "--width", str(WIDTH), "--height",
                        str(HEIGHT), "--spp", str(ashray_spp), "--light-samples", str(light_samples),
                        "--max-depth", str(MAX_DEPTH), "--min-throughput", "0", "--cpu"],
                       check=True, capture_output=True)
        return read_exr(out), ref

    if which == "highlight":
        # mirror_glass without its lamp shade: the point light now reaches the glass.
        g, _ = scene_mirror_glass()
        g.doc["scenes"][0]["nodes"] = [k for k, n in enumerate(g.doc["nodes"])
                                       if not n["name"].startswith("shade")]
        g.name = "noshade"
        a, ref = run(g, 1, 2048, 256)
        d = np.abs(a - ref).max(axis=2)
        bad = d > 0.05 + 0.1 * ref.max(axis=2)
        print(f"no shade: mean ratio {np.round(np.array(channel_means(a)) / channel_means(ref), 4)}, "
              f"relMSE {relmse(a, ref):.2e}; {bad.sum()} pixels off by more than 10 % + 0.05, "
              f"relMSE without them {relmse(a[~bad], ref[~bad]):.2e}")
        for j, i in zip(*np.nonzero(bad)):
            print(f"  pixel x={i} y={j}: ashray {np.round(a[j, i], 3)}, reference {np.round(ref[j, i], 3)}")
    elif which == "fade":
        mask = sphere_mask(np.array([0.0, 1.2, 4.3]), (0, 0.55, 0), 40, np.array([-1.15, 0.5, 0]), 0.5)
        for r in (0.0, 0.1, 0.2, 0.24, 0.25, 0.3):
            g, _ = scene_area_pbr()
            for m in g.doc["materials"]:
                if m["name"] == "rough_silver":
                    m["pbrMetallicRoughness"]["roughnessFactor"] = r
            g.name = f"fade_{r}"
            a, ref = run(g, 16, 512, 128)
            ra = a[mask].mean(axis=0) / ref[mask].mean(axis=0)
            print(f"silver roughness {r:.2f}: silver-ball pixels ({mask.sum()}) mean ashray / reference "
                  f"= {np.round(ra, 3)}; image relMSE {relmse(a, ref):.1e}", flush=True)
    else:
        sys.exit(f"unknown experiment {which!r} (highlight, fade)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated subset")
    ap.add_argument("--variant", default="llvm_ad_rgb", help="Mitsuba variant (an RGB JIT one)")
    ap.add_argument("--write-only", action="store_true", help="only write the glTF scenes")
    ap.add_argument("--compare", metavar="ASHRAY", help="ashray binary: render and compare")
    ap.add_argument("--compare-seeds", default="0", help="ashray seeds for --compare (the GPU "
                    "renders the first; 0,1: also measure ashray's own noise on the CPU)")
    ap.add_argument("--compare-out", default="/tmp/oracle-compare.json")
    ap.add_argument("--selftest", action="store_true", help="check the oracle against closed forms")
    ap.add_argument("--experiment", choices=["highlight", "fade"],
                    help="measure a known difference (needs --compare ASHRAY for the binary)")
    a = ap.parse_args()
    names = [n for n in a.scenes.split(",") if n]
    for n in names:
        if n not in SCENES:
            sys.exit(f"unknown scene {n!r} (have: {', '.join(SCENES)})")
    t0 = time.time()
    global T_START
    T_START = t0
    if a.write_only:
        write_scenes(names)
    else:
        setup_mitsuba(a.variant)
        if a.selftest:
            selftest(a.variant)
        elif a.experiment:
            experiment(a.experiment, a.compare or "ashray")
        elif a.compare:
            compare(a.compare, names, a.compare_out, tuple(int(s) for s in a.compare_seeds.split(",")))
        else:
            make_refs(names, a.variant)
    print(f"done in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
