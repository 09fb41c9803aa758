#!/usr/bin/env python3
"""Writes tests/data/fuzz-found/ (run from the repo root): small reductions of the
failures tests/fuzz.rs found. README.md says what each must give."""
import base64, copy, json, math, os, shutil, struct

out = "tests/data/fuzz-found"
os.makedirs(os.path.join(out, "outside"), exist_ok=True)


def pack(fmt, rows):
    return b"".join(struct.pack(fmt, *r) for r in rows)


def pad4(b):
    return b + b"\0" * (-len(b) % 4)


def doc(positions, extra_attrs=None):
    """A one-triangle glTF, its buffer embedded; extra_attrs: name -> (type, fmt, rows)."""
    blob = b""
    views, accs, attrs = [], [], {}

    def add(data, ty, count, **kw):
        nonlocal blob
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob += pad4(data)
        accs.append(dict({"bufferView": len(views) - 1, "componentType": 5126,
                          "count": count, "type": ty}, **kw))
        return len(accs) - 1

    fin = [p for p in positions if all(math.isfinite(c) for c in p)] or [(0, 0, 0)]
    attrs["POSITION"] = add(pack("<3f", positions), "VEC3", len(positions),
                            min=[min(p[k] for p in fin) for k in range(3)],
                            max=[max(p[k] for p in fin) for k in range(3)])
    for name, (ty, fmt, rows) in (extra_attrs or {}).items():
        attrs[name] = add(pack(fmt, rows), ty, len(rows))
    idx = len(accs)
    views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": 6})
    blob += pad4(struct.pack("<3H", 0, 1, 2))
    accs.append({"bufferView": len(views) - 1, "componentType": 5123, "count": 3, "type": "SCALAR"})
    return {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": attrs, "indices": idx}]}],
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": views,
        "accessors": accs,
    }


def write(name, d):
    with open(os.path.join(out, name), "w") as f:
        json.dump(d, f, indent=1)


TRI = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]

# Panics in the gltf crates.
d = doc(TRI)
d["images"] = [{"bufferView": 0}]
d["textures"] = [{"source": 0}]
d["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
d["meshes"][0]["primitives"][0]["material"] = 0
write("image-bufferview-without-mimetype.gltf", d)

d = doc(TRI)
d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 7
write("attribute-accessor-past-the-end.gltf", d)

d = doc(TRI)
d["cameras"] = [{"type": "perspective", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 100}}]
d["nodes"].append({"camera": 0, "translation": [0.3, 0.3, 3]})
d["scenes"][0]["nodes"].append(1)
write("camera-perspective-without-perspective.gltf", d)

d = copy.deepcopy(d)
d["cameras"] = [{"type": "orthographic", "perspective": {"yfov": 0.8, "znear": 0.1}}]
write("camera-orthographic-without-orthographic.gltf", d)

# Tangent generation (normal map, no TANGENT) on bad geometry: a panic in mikktspace.
# (The NaN hang and the tangents.rs panic are the fuzzer's own GLBs, copied as found.)
nrm = ("VEC3", "<3f", [(0, 0, 1)] * 3)
uv = ("VEC2", "<2f", [(0, 0), (1, 0), (0, 1)])
d = doc([(0.25, 0.25, 0.25)] * 3, {"NORMAL": nrm, "TEXCOORD_0": uv})
d["images"] = [{"uri": "checker.png"}]
d["textures"] = [{"source": 0}]
d["materials"] = [{"normalTexture": {"index": 0}}]
d["meshes"][0]["primitives"][0]["material"] = 0
write("normal-map-on-degenerate-triangle.gltf", d)
shutil.copy("tests/data/oracle/checker.png", os.path.join(out, "checker.png"))

# Errors that do not name the file.
d = doc(TRI)
d["cameras"] = [{"type": "perspective", "perspective": {"yfov": -1, "znear": 0.1}}]
d["nodes"].append({"camera": 0, "translation": [0.3, 0.3, 3]})
d["scenes"][0]["nodes"].append(1)
write("camera-yfov-negative.gltf", d)

d = doc(TRI)
d["accessors"][0]["min"][2] = 3.4028235e38
write("bounds-min-3e38-no-camera.gltf", d)

# URIs that are not files of the scene folder: devices, and files outside it.
d = doc(TRI)
d["buffers"][0]["uri"] = "/dev/zero"
write("buffer-uri-dev-zero.gltf", d)
d["buffers"][0]["uri"] = "/dev/urandom"
write("buffer-uri-dev-urandom.gltf", d)

p = pack("<3f", TRI) + pad4(struct.pack("<3H", 0, 1, 2))
with open(os.path.join(out, "tri.bin"), "wb") as f:
    f.write(p)
d = doc(TRI)
for name, uri in [("buffer-uri-parent.gltf", "../tri.bin"),
                  ("buffer-uri-percent-parent.gltf", "%2e%2e/tri.bin"),
                  ("buffer-uri-etc-passwd.gltf", "../../../../../../../../../../etc/passwd")]:
    d["buffers"][0]["uri"] = uri
    write(os.path.join("outside", name), d)
d = doc(TRI, {"TEXCOORD_0": uv})
d["images"] = [{"uri": "../checker.png"}]
d["textures"] = [{"source": 0}]
d["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
d["meshes"][0]["primitives"][0]["material"] = 0
write(os.path.join("outside", "image-uri-parent.gltf"), d)
