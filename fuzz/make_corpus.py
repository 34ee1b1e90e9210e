#!/usr/bin/env python3
"""Writes the fuzzers' seed corpora (Python 3 standard library only).

    python3 fuzz/make_corpus.py OUT [--shared DIR] [--max-shared-bytes N]

OUT/scene   seeds for fuzz_scene: the project's scenes/*.gltf and *.glb, the models in the shared
            scenes folder (DIR, default $CANOPY_SHARED_SCENES or ../shared/scenes beside the
            repository; skipped when absent) no larger than N bytes (default 1,000,000), and
            small generated scenes, each as .gltf (base64 buffer) and as .glb (BIN chunk):
            indexed (u8, u16, u32) and not, strips and fans, interleaved strides, a node tree
            (TRS and matrix), a camera, point/spot/directional lights, materials with
            KHR_materials_specular/_ior/_emissive_strength, sparse accessors, a bufferView
            with no buffer, and a .gltf whose buffer is the file itself (uri "in.gltf", the
            name fuzz_scene gives its input).
OUT/ray_io  seeds for fuzz_ray_io: binary rays (32-byte records) and hits (16-byte), and text
            files of both, with inf, nan, 4294967295, tabs, CRLF and blank lines.
"""
import argparse
import base64
import json
import math
import os
import pathlib
import shutil
import struct

ROOT = pathlib.Path(__file__).resolve().parent.parent


def glb(doc, bin_chunk=b""):
    """A binary glTF: header, JSON chunk (space-padded), optional BIN chunk (zero-padded)."""
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    out = struct.pack("<II", len(js), 0x4E4F534A) + js
    if bin_chunk:
        bin_chunk += b"\0" * (-len(bin_chunk) % 4)
        out += struct.pack("<II", len(bin_chunk), 0x004E4942) + bin_chunk
    return struct.pack("<4sII", b"glTF", 2, 12 + len(out)) + out


def model(buf, views, accessors, meshes, nodes, scene_nodes, **extra):
    """A glTF document around one buffer. Returns (gltf JSON text with a data URI, glb bytes)."""
    doc = {"asset": {"version": "2.0", "generator": "canopy fuzz/make_corpus.py"},
           "scene": 0, "scenes": [{"nodes": scene_nodes}], "nodes": nodes, "meshes": meshes,
           "accessors": accessors, "bufferViews": views}
    doc.update(extra)
    as_gltf = dict(doc, buffers=[{"byteLength": len(buf),
                                  "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}])
    as_glb = dict(doc, buffers=[{"byteLength": len(buf)}])
    return json.dumps(as_gltf, indent=1).encode(), glb(as_glb, buf)


def f32(values):
    return struct.pack("<%df" % len(values), *values)


QUAD = [0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0]  # 4 vertices, 48 bytes


def pos_accessor(view, count, offset=0):
    return {"bufferView": view, "byteOffset": offset, "componentType": 5126, "count": count, "type": "VEC3",
            "min": [0, 0, 0], "max": [1, 1, 0]}


def generated():
    """(name, bytes) of the small generated scenes."""
    out = {}

    def add(name, pair):
        out[name + ".gltf"], out[name + ".glb"] = pair

    # One triangle, not indexed.
    buf = f32(QUAD[:9])
    add("triangle", model(buf, [{"buffer": 0, "byteLength": 36}], [pos_accessor(0, 3)],
                          [{"primitives": [{"attributes": {"POSITION": 0}}]}], [{"mesh": 0}], [0]))

    # A quad indexed with each index type, two triangles.
    for ctype, fmt, name in ((5121, "B", "u8"), (5123, "H", "u16"), (5125, "I", "u32")):
        idx = struct.pack("<6" + fmt, 0, 1, 2, 0, 2, 3)
        idx += b"\0" * (-len(idx) % 4)
        buf = f32(QUAD) + idx
        add("quad_" + name, model(
            buf, [{"buffer": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": len(idx)}],
            [pos_accessor(0, 4), {"bufferView": 1, "componentType": ctype, "count": 6, "type": "SCALAR"}],
            [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}], [{"mesh": 0}], [0]))

    # Strip and fan over the quad's vertices; points and lines (no surface) beside them.
    buf = f32(QUAD)
    prims = [{"attributes": {"POSITION": 0}, "mode": m} for m in (5, 6, 0, 1, 2, 3)]
    add("strip_fan_points_lines", model(buf, [{"buffer": 0, "byteLength": 48}], [pos_accessor(0, 4)],
                                        [{"primitives": prims}], [{"mesh": 0}], [0]))

    # Interleaved positions and normals (byteStride 24), two accessors on one view.
    inter = []
    for i in range(4):
        inter += QUAD[3 * i:3 * i + 3] + [0, 0, 1]
    buf = f32(inter)
    add("interleaved", model(
        buf, [{"buffer": 0, "byteLength": len(buf), "byteStride": 24, "target": 34962}],
        [pos_accessor(0, 4), dict(pos_accessor(0, 4, 12), min=[0, 0, 1], max=[0, 0, 1])],
        [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "mode": 6}]}], [{"mesh": 0}], [0]))

    # A node tree (TRS, matrix, children), two meshes, materials with extensions, a camera and
    # one light of each kind on their own nodes.
    buf = f32(QUAD)
    s = math.sqrt(0.5)
    nodes = [
        {"children": [1, 2, 3, 4, 5], "translation": [0, 1, 0]},
        {"mesh": 0, "rotation": [0, s, 0, s], "scale": [2, 2, 2]},
        {"mesh": 1, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 3, 0, 0, 1], "children": [6]},
        {"camera": 0, "translation": [0, 0, 5]},
        {"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0, 3, 0]},
        {"extensions": {"KHR_lights_punctual": {"light": 1}}, "rotation": [-s, 0, 0, s]},
        {"extensions": {"KHR_lights_punctual": {"light": 2}}},
    ]
    materials = [
        {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1], "metallicFactor": 0,
                                                 "roughnessFactor": 0.8}},
        {"name": "mirror", "pbrMetallicRoughness": {"metallicFactor": 1, "roughnessFactor": 0},
         "emissiveFactor": [1, 1, 1],
         "extensions": {"KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 0.5, 0]},
                        "KHR_materials_ior": {"ior": 1.33},
                        "KHR_materials_emissive_strength": {"emissiveStrength": 2}}},
    ]
    lights = {"lights": [
        {"type": "point", "color": [1, 1, 1], "intensity": 10, "range": 5},
        {"type": "spot", "intensity": 3, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}},
        {"type": "directional", "name": "sun", "color": [1, 0.9, 0.8], "intensity": 2},
    ]}
    add("tree_camera_lights_materials", model(
        buf, [{"buffer": 0, "byteLength": 48}], [pos_accessor(0, 4)],
        [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 5, "material": 0}]},
         {"primitives": [{"attributes": {"POSITION": 0}, "mode": 6, "material": 1}]}],
        nodes, [0],
        materials=materials,
        cameras=[{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1, "aspectRatio": 1.5}},
                 {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}],
        extensionsUsed=["KHR_lights_punctual", "KHR_materials_specular", "KHR_materials_ior",
                        "KHR_materials_emissive_strength"],
        extensions={"KHR_lights_punctual": lights}))

    # A sparse accessor (refused) and an accessor with no buffer view (refused).
    buf = f32(QUAD) + struct.pack("<II", 1, 2) + f32([5, 5, 5])
    sparse = dict(pos_accessor(0, 3), sparse={"count": 1, "indices": {"bufferView": 1, "componentType": 5125},
                                               "values": {"bufferView": 2}})
    add("sparse", model(buf, [{"buffer": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 4},
                              {"buffer": 0, "byteOffset": 56, "byteLength": 12}], [sparse],
                        [{"primitives": [{"attributes": {"POSITION": 0}}]}], [{"mesh": 0}], [0]))
    add("no_buffer_view", model(f32(QUAD[:9]), [{"buffer": 0, "byteLength": 36}],
                                [{"componentType": 5126, "count": 3, "type": "VEC3"}],
                                [{"primitives": [{"attributes": {"POSITION": 0}}]}], [{"mesh": 0}], [0]))

    # A .gltf whose external buffer is the file itself: fuzz_scene writes its input as in.gltf.
    # Three "vertices" are read from the first 36 bytes of the JSON text (finite floats or not).
    doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}], "buffers": [{"byteLength": 0, "uri": "in.gltf"}]}
    text = b"{}"
    while len(text) != doc["buffers"][0]["byteLength"]:  # tinygltf wants byteLength = the file's size
        doc["buffers"][0]["byteLength"] = len(text)
        text = json.dumps(doc).encode()
    out["self_buffer.gltf"] = text
    return out


def ray_seeds():
    inf, nan = float("inf"), float("nan")
    rays = [(0, 0, 0, 0, 0, -1, 0, inf), (1.5, -2, 3, 0.1, 0.2, 0.3, 1e-4, 100),
            (nan, 0, 0, 1, 0, 0, 0, inf), (0, 0, 0, 0, 0, 0, 2, 1), (inf, -inf, 1e-45, 3.4e38, -0.0, 1, 0, 1)]
    hits = [(1.25, 7, 0.25, 0.5), (inf, 0xFFFFFFFF, 0.0, 0.0), (0.0, 0, 1.0, 0.0), (nan, 123456789, -0.0, 1e-40)]
    out = {
        "rays.bin": b"".join(struct.pack("<8f", *r) for r in rays),
        "hits.bin": b"".join(struct.pack("<fIff", *h) for h in hits),
        "one_ray.bin": struct.pack("<8f", *rays[1]),
        "one_hit.bin": struct.pack("<fIff", *hits[0]),
    }
    def text(v):
        return str(v) if isinstance(v, int) else ("%.9g" % v)
    out["rays.txt"] = "".join(" ".join(text(x) for x in r) + "\n" for r in rays).encode()
    out["hits.txt"] = "".join(" ".join(text(x) for x in h) + "\n" for h in hits).encode()
    out["rays_odd_spacing.txt"] = b"\n  0\t0 0  0 0 -1 0 inf\r\n\r\n1e-3 -nan NAN +1 -INF 0x1p3 .5 1e40\n\t\n"
    out["hits_edges.txt"] = b"inf 4294967295 0 0\n0 +0 0 0\r\n-1e-50 00042 1e-45 nan\n"
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--shared", type=pathlib.Path,
                    default=pathlib.Path(os.environ.get("CANOPY_SHARED_SCENES", ROOT.parent / "shared" / "scenes")))
    ap.add_argument("--max-shared-bytes", type=int, default=1_000_000)
    args = ap.parse_args()

    scene_dir, ray_dir = args.out / "scene", args.out / "ray_io"
    for d in (scene_dir, ray_dir):
        d.mkdir(parents=True, exist_ok=True)
    counts = {"project": 0, "shared": 0, "generated": 0}
    for f in sorted((ROOT / "scenes").iterdir()):
        if f.suffix.lower() in (".gltf", ".glb"):
            shutil.copyfile(f, scene_dir / ("project_" + f.name))
            counts["project"] += 1
    if args.shared.is_dir():
        for f in sorted(args.shared.iterdir()):
            if f.suffix.lower() in (".gltf", ".glb") and f.stat().st_size <= args.max_shared_bytes:
                shutil.copyfile(f, scene_dir / ("shared_" + f.name))
                counts["shared"] += 1
    else:
        print("make_corpus: no shared scenes at %s (skipped)" % args.shared)
    for name, data in generated().items():
        (scene_dir / ("gen_" + name)).write_bytes(data)
        counts["generated"] += 1
    for name, data in ray_seeds().items():
        (ray_dir / name).write_bytes(data)
    print("make_corpus: %s: %d project, %d shared, %d generated scenes; %s: %d ray/hit files" % (
        scene_dir, counts["project"], counts["shared"], counts["generated"], ray_dir, len(ray_seeds())))


if __name__ == "__main__":
    main()
