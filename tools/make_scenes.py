#!/usr/bin/env python3
"""Writes the project's own small glTF scenes into scenes/ (run from the repository root).

scenes/step_pyramid.gltf: three stacked square slabs (boxes), the upper two through a node
hierarchy with TRS transforms (translation, a rotation about y, uniform scale) and one matrix
node, an embedded base64 buffer, uint16 indices, three materials and a perspective camera
on a node. Small enough to read by eye, and it exercises every part of the loader the
built-in scene does not.
"""
import base64
import json
import math
import struct

# A unit box [-1,1]^3: 8 corners, 12 triangles, faces outward.
corners = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
indices = []
for a, b, c, d in faces:
    indices += [a, b, c, a, c, d]

positions = b"".join(struct.pack("<3f", *p) for p in corners)
index_bytes = b"".join(struct.pack("<H", i) for i in indices)
blob = positions + index_bytes
uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()

half = math.sqrt(0.5)
gltf = {
    "asset": {"version": "2.0", "generator": "canopy tools/make_scenes.py"},
    "scene": 0,
    "scenes": [{"nodes": [0, 4]}],
    "nodes": [
        {"name": "base", "mesh": 0, "scale": [2.0, 0.25, 2.0], "children": [1]},
        {"name": "middle", "translation": [0.0, 2.0, 0.0], "rotation": [0.0, math.sin(math.pi / 16), 0.0, math.cos(math.pi / 16)],
         "children": [2, 3]},
        {"name": "middle slab", "mesh": 1, "scale": [0.7, 1.0, 0.7]},
        {"name": "top slab", "mesh": 2,
         "matrix": [0.4, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0.4, 0, 0, 2, 0, 1]},
        {"name": "camera", "camera": 0, "translation": [4.5, 4.0, 6.0],
         "rotation": [-0.2105, 0.3265, 0.0755, 0.9182]},
    ],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.333, "znear": 0.1}}],
    "meshes": [
        {"name": "slab", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": m}]}
        for m in range(3)
    ],
    "materials": [
        {"name": "sandstone", "pbrMetallicRoughness": {"baseColorFactor": [0.76, 0.6, 0.42, 1], "metallicFactor": 0}},
        {"name": "slate", "pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.35, 0.4, 1], "metallicFactor": 0}},
        {"name": "copper", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.64, 0.54, 1], "metallicFactor": 1,
                                                    "roughnessFactor": 0.3}},
    ],
    "buffers": [{"byteLength": len(blob), "uri": uri}],
    "bufferViews": [
        {"buffer": 0, "byteOffset": 0, "byteLength": len(positions), "target": 34962},
        {"buffer": 0, "byteOffset": len(positions), "byteLength": len(index_bytes), "target": 34963},
    ],
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3", "min": [-1, -1, -1], "max": [1, 1, 1]},
        {"bufferView": 1, "componentType": 5123, "count": len(indices), "type": "SCALAR"},
    ],
}

with open("scenes/step_pyramid.gltf", "w") as f:
    json.dump(gltf, f, indent=1)
    f.write("\n")
