#!/usr/bin/env python3
"""Writes the malformed-glTF corpus of tests/data/malformed/ (run from the repo root).

Each file breaks one rule; tests/gltf_malformed.rs says what ashray must answer.
The base is a one-triangle glTF with an embedded base64 buffer."""
import base64, json, math, os, struct, sys

out = "tests/data/malformed"
os.makedirs(out, exist_ok=True)

def tri_buffer(positions, indices):
    data = b"".join(struct.pack("<3f", *p) for p in positions)
    idx = b"".join(struct.pack("<H", i) for i in indices)
    while len(idx) % 4:
        idx += b"\0"
    return data, idx

def doc(positions, indices, **over):
    pos, idx = tri_buffer(positions, indices)
    blob = pos + idx
    d = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
            {"buffer": 0, "byteOffset": len(pos), "byteLength": len(indices) * 2},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(positions), "type": "VEC3",
             "min": [min(p[k] for p in positions) for k in range(3)],
             "max": [max(p[k] for p in positions) for k in range(3)]},
            {"bufferView": 1, "componentType": 5123, "count": len(indices), "type": "SCALAR"},
        ],
    }
    d.update(over)
    return d

def write(name, d):
    with open(os.path.join(out, name), "w") as f:
        json.dump(d, f, indent=1, allow_nan=True)

TRI = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]

# 1. Accessor claims more vertices than its buffer view holds.
d = doc(TRI, [0, 1, 2]); d["accessors"][0]["count"] = 1000; write("accessor-out-of-range.gltf", d)
# 2. An index past the last vertex.
write("index-out-of-range.gltf", doc(TRI, [0, 1, 99]))
# 3. A NaN vertex (JSON min/max cannot say NaN, so the buffer does).
write("nan-position.gltf", doc([(0, 0, 0), (math.nan, 0, 0), (0, 1, 0)], [0, 1, 2]))
# 4. Degenerate triangles: zero area, a needle, duplicate vertices. Must render.
write("degenerate-triangles.gltf", doc(
    [(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 0, 0), (1e-7, 1, 0), (0, 1, 0), (0, 1, 0)],
    [0, 1, 2, 3, 4, 5, 5, 6, 6, 0, 1, 5]))
# 5. A node with a singular matrix (zero scale on x): its mesh is skipped with a warning.
d = doc(TRI, [0, 1, 2]); d["nodes"] = [{"mesh": 0, "matrix": [0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}, {"mesh": 0, "translation": [2, 0, 0]}]
d["scenes"] = [{"nodes": [0, 1]}]; write("singular-matrix.gltf", d)
# 6. A buffer that claims 2 GB but holds 48 bytes.
d = doc(TRI, [0, 1, 2]); d["buffers"][0]["byteLength"] = 2 ** 31; write("huge-bytelength.gltf", d)
# 7. A missing external .bin.
d = doc(TRI, [0, 1, 2]); d["buffers"][0]["uri"] = "missing.bin"; write("missing-bin.gltf", d)
# 8. A node that is its own child.
d = doc(TRI, [0, 1, 2]); d["nodes"][0]["children"] = [0]; write("cyclic-nodes.gltf", d)
# 8b. A node listed twice as a child (a DAG: the walk could blow up exponentially).
d = doc(TRI, [0, 1, 2]); d["nodes"] = [{"children": [1, 1]}, {"mesh": 0}]; write("shared-child.gltf", d)
# 9. An unsupported required extension.
d = doc(TRI, [0, 1, 2]); d["extensionsUsed"] = ["KHR_draco_mesh_compression"]; d["extensionsRequired"] = ["KHR_draco_mesh_compression"]
write("requires-draco.gltf", d)
# 10. A truncated .glb: the first 100 bytes of a valid one.
d = doc(TRI, [0, 1, 2])
pos, idx = tri_buffer(TRI, [0, 1, 2]); blob = pos + idx
d["buffers"][0].pop("uri")
js = json.dumps(d).encode()
while len(js) % 4:
    js += b" "
glb = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(js) + 8 + len(blob)) + struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(blob), b"BIN\0") + blob
with open(os.path.join(out, "valid.glb"), "wb") as f:
    f.write(glb)
with open(os.path.join(out, "truncated.glb"), "wb") as f:
    f.write(glb[:100])
# 11. Not glTF at all.
with open(os.path.join(out, "not-gltf.glb"), "wb") as f:
    f.write(b"this is not a glTF file\n")
# 12-15. Textures: a missing image file, an image that is not an image, a texture
# index past the end, and a texture on a primitive without TEXCOORD_0. The first two
# and the last render (the texture ignored or read at one point, with a warning).
def textured(uri, texture=0):
    d = doc(TRI, [0, 1, 2])
    d["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": texture}}}]
    d["meshes"][0]["primitives"][0]["material"] = 0
    d["textures"] = [{"source": 0}]
    d["images"] = [{"uri": uri}]
    return d
write("missing-image.gltf", textured("missing.png"))
write("corrupt-image.gltf", textured("data:image/png;base64," + base64.b64encode(b"not a png at all").decode()))
write("texture-index-out-of-range.gltf", textured("missing.png", texture=7))
# A valid 1x1 red RGBA PNG.
png = base64.b64encode(bytes.fromhex(
    "89504e470d0a1a0a0000000d49484452000000010000000108060000001f15c489"
    "0000000d49444154789c63f8cfc0f01f00050001ff89993d1d0000000049454e44ae426082")).decode()
write("no-texcoord.gltf", textured("data:image/png;base64," + png))
print("wrote", len(os.listdir(out)), "files to", out)
