#!/usr/bin/env python3
"""Writes the project's own small glTF scenes into scenes/ (run from the repository root).

Every scene has one embedded base64 buffer (float positions, uint16 indices) and a perspective
camera on a node; y is up and floors lie at y = 0. Lights are KHR_lights_punctual.

scenes/step_pyramid.gltf: three stacked square slabs (boxes), the upper two through a node
hierarchy with TRS transforms (translation, a rotation about y, uniform scale) and one matrix
node, three materials and a camera. Small enough to read by eye, and it exercises every part of
the loader the built-in scene does not.

The others are axis-aligned quads and boxes placed in world coordinates (their nodes have no
transform; lights and cameras are placed by translation and rotation), and every material in them
is a rough dielectric (metallic 0, roughness 0.8) except the mirrors (metallic 1, roughness 0):
  no_lights.gltf        a floor and a box; no lights, nothing smooth or metallic
  lights_behind.gltf    a floor seen from above, and a point, a spot and a directional light all
                        on its far side (below it, or shining upwards)
  spot_and_point.gltf   a floor and three boxes under a spot, a point light with a range and a
                        slanted directional light, each of its own colour
  one_mirror.gltf       a floor, a box and one flat vertical mirror quad, one point light
  facing_mirrors.gltf   two parallel mirrors 1 apart facing each other, a box between them
  shadow_gap.gltf       a 20x20 floor and a 1x1 occluder 0.001 above it under a point light
"""
import base64
import json
import math
import struct

GENERATOR = "canopy tools/make_scenes.py"

# A box's 8 corners in x-major order (index = 4*x + 2*y + z, 0 = low, 1 = high) and its 6 faces
# as corner quads, wound so that every triangle faces outward.
BOX_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def box(lo, hi):
    """Positions and indices of the axis-aligned box [lo, hi] (12 triangles)."""
    corners = [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    indices = []
    for a, b, c, d in BOX_FACES:
        indices += [a, b, c, a, c, d]
    return corners, indices


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def normalize(v):
    n = math.sqrt(dot(v, v))
    return tuple(x / n for x in v)


def quad(corner, u, v, normal):
    """Positions and indices of the parallelogram corner + s*u + t*v (s, t in [0, 1]); 2 triangles
    wound to face `normal` (which must be u x v or its opposite)."""
    n = cross(u, v)
    assert abs(abs(dot(normalize(n), normalize(normal))) - 1) < 1e-9, "normal is not perpendicular to the quad"
    positions = [corner, add(corner, u), add(add(corner, u), v), add(corner, v)]
    indices = [0, 1, 2, 0, 2, 3] if dot(n, normal) > 0 else [0, 2, 1, 0, 3, 2]
    return positions, indices


def quat_from_matrix(m):
    """Unit quaternion (x, y, z, w) of the rotation matrix m[row][col]."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2 * math.sqrt(tr + 1)
        q = ((m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4)
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2 * math.sqrt(1 + m[0][0] - m[1][1] - m[2][2])
        q = (s / 4, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s)
    elif m[1][1] > m[2][2]:
        s = 2 * math.sqrt(1 + m[1][1] - m[0][0] - m[2][2])
        q = ((m[0][1] + m[1][0]) / s, s / 4, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s)
    else:
        s = 2 * math.sqrt(1 + m[2][2] - m[0][0] - m[1][1])
        q = ((m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, s / 4, (m[1][0] - m[0][1]) / s)
    return normalize(q)


def rotate(q, v):
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    u, w = q[:3], q[3]
    t = tuple(2 * c for c in cross(u, v))
    return add(add(v, tuple(w * c for c in t)), cross(u, t))


def look_rotation(forward, up=(0.0, 1.0, 0.0)):
    """The node rotation (x, y, z, w) that turns local -z to `forward` and local +y as near `up`
    as it can: how glTF aims cameras and lights. Rounded to 6 decimals for readable files."""
    f = normalize(forward)
    if abs(dot(f, normalize(up))) > 0.999:
        # Straight down (up): local +y to -z (+z), a plain quarter turn about x.
        up = (0.0, 0.0, -1.0 if f[1] < 0 else 1.0)
    z = tuple(-c for c in f)
    x = normalize(cross(up, z))
    y = cross(z, x)
    q = quat_from_matrix([[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]])
    q = tuple(round(c, 6) + 0.0 for c in q)  # + 0.0 turns -0.0 into 0.0
    got = normalize(rotate(normalize(q), (0.0, 0.0, -1.0)))
    assert dot(got, f) > 1 - 1e-9, (forward, got)
    return list(q)


class Gltf:
    """Collects one scene's geometry, materials, nodes, cameras and lights, and writes it as a
    .gltf with a single embedded buffer. Lists are public: a scene may append its own dicts."""

    def __init__(self):
        self.blob = b""
        self.buffer_views = []
        self.accessors = []
        self.meshes = []
        self.materials = []
        self.nodes = []
        self.roots = []
        self.cameras = []
        self.lights = []

    def _view(self, data, target):
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.buffer_views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data), "target": target})
        self.blob += data
        return len(self.buffer_views) - 1

    def geometry(self, positions, indices):
        """Accessors (positions, indices) for one triangle list."""
        pos = self._view(b"".join(struct.pack("<3f", *p) for p in positions), 34962)
        self.accessors.append({"bufferView": pos, "componentType": 5126, "count": len(positions), "type": "VEC3",
                               "min": [min(p[k] for p in positions) for k in range(3)],
                               "max": [max(p[k] for p in positions) for k in range(3)]})
        idx = self._view(b"".join(struct.pack("<H", i) for i in indices), 34963)
        self.accessors.append({"bufferView": idx, "componentType": 5123, "count": len(indices), "type": "SCALAR"})
        return len(self.accessors) - 2, len(self.accessors) - 1

    def mesh(self, name, geometry, material):
        pos, idx = geometry
        self.meshes.append({"name": name, "primitives": [{"attributes": {"POSITION": pos}, "indices": idx,
                                                          "material": material}]})
        return len(self.meshes) - 1

    def material(self, name, color, metallic=0.0, roughness=0.8):
        self.materials.append({"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": list(color) + [1.0], "metallicFactor": metallic, "roughnessFactor": roughness}})
        return len(self.materials) - 1

    def node(self, node, root=True):
        self.nodes.append(node)
        if root:
            self.roots.append(len(self.nodes) - 1)
        return len(self.nodes) - 1

    def shape(self, name, geometry, material):
        """A root node drawing `geometry` (positions, indices) in world coordinates."""
        return self.node({"name": name, "mesh": self.mesh(name, self.geometry(*geometry), material)})

    def camera(self, eye, target, yfov=0.8):
        self.cameras.append({"type": "perspective", "perspective": {"yfov": yfov, "aspectRatio": 1.333, "znear": 0.01}})
        return self.node({"name": "camera", "camera": len(self.cameras) - 1, "translation": list(eye),
                          "rotation": look_rotation(sub(target, eye))})

    def light(self, name, kind, color, intensity, position=None, direction=None, **fields):
        """A KHR_lights_punctual light on its own root node, at `position` (point, spot) and with
        its -z aimed along `direction`, the way the light travels (spot, directional); `fields`
        go into the light as they are (range, spot)."""
        self.lights.append(dict({"name": name, "type": kind, "color": list(color), "intensity": intensity}, **fields))
        node = {"name": name}
        if position is not None:
            node["translation"] = list(position)
        if direction is not None:
            node["rotation"] = look_rotation(direction)
        node["extensions"] = {"KHR_lights_punctual": {"light": len(self.lights) - 1}}
        return self.node(node)

    def write(self, path):
        gltf = {
            "asset": {"version": "2.0", "generator": GENERATOR},
            "scene": 0,
            "scenes": [{"nodes": self.roots}],
            "nodes": self.nodes,
            "cameras": self.cameras,
            "meshes": self.meshes,
            "materials": self.materials,
            "buffers": [{"byteLength": len(self.blob),
                         "uri": "data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()}],
            "bufferViews": self.buffer_views,
            "accessors": self.accessors,
        }
        if self.lights:
            gltf["extensionsUsed"] = ["KHR_lights_punctual"]
            gltf["extensions"] = {"KHR_lights_punctual": {"lights": self.lights}}
        with open(path, "w") as f:
            json.dump(gltf, f, indent=1)
            f.write("\n")


def floor(g, size, material, name="floor"):
    """A size x size quad at y = 0, centred on the origin, facing +y."""
    h = size / 2
    return g.shape(name, quad((-h, 0.0, -h), (0.0, 0.0, size), (size, 0.0, 0.0), (0, 1, 0)), material)


def block(g, name, center_x, center_z, size, height, material):
    """A box standing on the floor: size x height x size, centred at (center_x, center_z)."""
    h = size / 2
    return g.shape(name, box((center_x - h, 0.0, center_z - h), (center_x + h, height, center_z + h)), material)


def step_pyramid():
    g = Gltf()
    slab = g.geometry(*box((-1, -1, -1), (1, 1, 1)))  # one unit box, scaled by the nodes
    for m in range(3):
        g.mesh("slab", slab, m)
    g.materials = [
        {"name": "sandstone", "pbrMetallicRoughness": {"baseColorFactor": [0.76, 0.6, 0.42, 1], "metallicFactor": 0}},
        {"name": "slate", "pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.35, 0.4, 1], "metallicFactor": 0}},
        {"name": "copper", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.64, 0.54, 1], "metallicFactor": 1,
                                                    "roughnessFactor": 0.3}},
    ]
    g.node({"name": "base", "mesh": 0, "scale": [2.0, 0.25, 2.0], "children": [1]})
    g.node({"name": "middle", "translation": [0.0, 2.0, 0.0],
            "rotation": [0.0, math.sin(math.pi / 16), 0.0, math.cos(math.pi / 16)], "children": [2, 3]}, root=False)
    g.node({"name": "middle slab", "mesh": 1, "scale": [0.7, 1.0, 0.7]}, root=False)
    g.node({"name": "top slab", "mesh": 2, "matrix": [0.4, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0.4, 0, 0, 2, 0, 1]}, root=False)
    g.cameras.append({"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.333, "znear": 0.1}})
    g.node({"name": "camera", "camera": 0, "translation": [4.5, 4.0, 6.0], "rotation": [-0.2105, 0.3265, 0.0755, 0.9182]})
    g.write("scenes/step_pyramid.gltf")


def no_lights():
    g = Gltf()
    floor(g, 4.0, g.material("floor", (0.7, 0.7, 0.7)))
    block(g, "box", 0.0, 0.0, 1.0, 1.0, g.material("box", (0.8, 0.3, 0.2)))
    g.camera((1.5, 2.5, 4.5), (0.0, 0.4, 0.0))
    g.write("scenes/no_lights.gltf")


def lights_behind():
    # The camera sees only the floor's top (+y) side; every light is on its far side: the point
    # and the spot below it, the spot and the directional light shining away from it.
    g = Gltf()
    floor(g, 4.0, g.material("floor", (0.7, 0.7, 0.7)))
    g.light("point below", "point", (1.0, 1.0, 1.0), 1.0, position=(0.0, -1.0, 0.0))
    g.light("spot below", "spot", (1.0, 1.0, 1.0), 4.0, position=(0.0, -2.0, 0.0), direction=(0.0, -1.0, 0.0),
            spot={"innerConeAngle": 0.3, "outerConeAngle": 0.6})
    g.light("sun from below", "directional", (1.0, 1.0, 1.0), 1.0, direction=(0.0, 1.0, 0.0))
    g.camera((0.0, 3.2, 2.4), (0.0, 0.0, 0.0))
    g.write("scenes/lights_behind.gltf")


def spot_and_point():
    g = Gltf()
    floor(g, 6.0, g.material("floor", (0.7, 0.7, 0.7)))
    block(g, "box under the spot", -1.2, 0.0, 0.8, 0.8, g.material("red", (0.8, 0.25, 0.2)))
    block(g, "tall box", 1.2, -0.6, 0.6, 1.2, g.material("green", (0.3, 0.7, 0.3)))
    block(g, "small box", 0.2, 1.2, 0.5, 0.5, g.material("blue", (0.25, 0.35, 0.8)))
    g.light("spot", "spot", (1.0, 0.8, 0.5), 5.0, position=(-1.2, 3.0, 0.0), direction=(0.0, -1.0, 0.0),
            spot={"innerConeAngle": 0.3, "outerConeAngle": 0.5})
    g.light("point", "point", (0.5, 0.7, 1.0), 2.0, position=(2.5, 1.0, 1.5), range=3.0)
    g.light("sun", "directional", (0.9, 1.0, 0.8), 0.5, direction=(-0.5, -1.0, -0.3))
    g.camera((2.0, 3.5, 5.0), (0.0, 0.3, 0.0))
    g.write("scenes/spot_and_point.gltf")


def one_mirror():
    # The mirror stands in the plane z = -1.5 facing +z; the camera looks at it obliquely from the
    # front right, so it shows the floor and the box (which stands between them) reflected. A
    # reflection off one flat quad can never reach that quad again.
    g = Gltf()
    floor(g, 6.0, g.material("floor", (0.7, 0.7, 0.7)))
    block(g, "box", -0.3, -0.4, 0.8, 0.8, g.material("box", (0.8, 0.3, 0.2)))
    mirror = g.material("mirror", (0.9, 0.9, 0.9), metallic=1.0, roughness=0.0)
    g.shape("mirror", quad((-1.5, 0.0, -1.5), (3.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0, 0, 1)), mirror)
    g.light("lamp", "point", (1.0, 0.95, 0.85), 6.0, position=(1.0, 2.5, 1.5))
    g.camera((2.5, 1.4, 3.5), (-0.3, 0.6, -0.9))
    g.write("scenes/one_mirror.gltf")


def facing_mirrors():
    # Mirrors in the planes x = -0.5 (facing +x) and x = +0.5 (facing -x). The camera stands in the
    # corridor between them, looking down it nearly level and towards the right mirror at a slant,
    # so its rays bounce from mirror to mirror as deep as any limit allows.
    g = Gltf()
    floor(g, 4.0, g.material("floor", (0.7, 0.7, 0.7)))
    mirror = g.material("mirror", (0.95, 0.95, 0.95), metallic=1.0, roughness=0.0)
    g.shape("left mirror", quad((-0.5, 0.0, -2.0), (0.0, 0.0, 4.0), (0.0, 2.0, 0.0), (1, 0, 0)), mirror)
    g.shape("right mirror", quad((0.5, 0.0, -2.0), (0.0, 0.0, 4.0), (0.0, 2.0, 0.0), (-1, 0, 0)), mirror)
    block(g, "box", 0.0, -0.8, 0.3, 0.3, g.material("box", (0.8, 0.3, 0.2)))
    g.light("lamp", "point", (1.0, 1.0, 1.0), 1.5, position=(0.0, 1.6, 0.5))
    g.camera((-0.3, 1.0, 1.8), (0.5, 0.9, 1.1))
    g.write("scenes/facing_mirrors.gltf")


def shadow_gap():
    # The occluder's shadow falls on the floor 0.001 below it: a shadow ray from there must not
    # start above the occluder.
    g = Gltf()
    floor(g, 20.0, g.material("floor", (0.7, 0.7, 0.7)))
    g.shape("occluder", quad((-0.5, 0.001, -0.5), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0, 1, 0)),
            g.material("occluder", (0.8, 0.3, 0.2)))
    g.light("lamp", "point", (1.0, 1.0, 1.0), 25.0, position=(0.0, 5.0, 0.0))
    g.camera((0.0, 3.0, 3.0), (0.0, 0.0, 0.0))
    g.write("scenes/shadow_gap.gltf")


if __name__ == "__main__":
    step_pyramid()
    no_lights()
    lights_behind()
    spot_and_point()
    one_mirror()
    facing_mirrors()
    shadow_gap()
