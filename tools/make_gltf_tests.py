#!/usr/bin/env python3
"""Writes the glTF files the tests read (tests/gltf/) and the malformed ones
(tests/bad_scenes/*.gltf, *.glb), with the Python standard library only: a glTF writer
independent of the Rust reader under test. Run from the repository root:

    python3 tools/make_gltf_tests.py

The files are committed; the tests never run this script.
"""
import base64
import json
import math
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
GOOD = os.path.join(ROOT, "tests", "gltf")
BAD = os.path.join(ROOT, "tests", "bad_scenes")


def f32s(values):
    return struct.pack("<%df" % len(values), *values)


def u16s(values):
    b = struct.pack("<%dH" % len(values), *values)
    return b + b"\0" * (-len(b) % 4)


class Builder:
    """One buffer, appended view by view."""

    def __init__(self):
        self.data = b""
        self.views = []
        self.accessors = []

    def add(self, payload, count, type_, component, target=None, minmax=None, normalized=False):
        offset = len(self.data)
        self.data += payload + b"\0" * (-len(payload) % 4)
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(payload)}
        if target:
            view["target"] = target
        self.views.append(view)
        acc = {
            "bufferView": len(self.views) - 1,
            "componentType": component,
            "count": count,
            "type": type_,
        }
        if minmax:
            acc["min"], acc["max"] = minmax
        if normalized:
            acc["normalized"] = True
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def positions(self, pts):
        flat = [c for p in pts for c in p]
        lo = [min(p[i] for p in pts) for i in range(3)]
        hi = [max(p[i] for p in pts) for i in range(3)]
        return self.add(f32s(flat), len(pts), "VEC3", 5126, 34962, (lo, hi))

    def indices(self, idx):
        return self.add(u16s(idx), len(idx), "SCALAR", 5123, 34963)

    def buffer(self, uri=True):
        b = {"byteLength": len(self.data)}
        if uri:
            b["uri"] = "data:application/octet-stream;base64," + base64.b64encode(self.data).decode()
        return b


def quat_axis_angle(axis, degrees):
    h = math.radians(degrees) / 2
    n = math.sqrt(sum(a * a for a in axis))
    return [axis[0] / n * math.sin(h), axis[1] / n * math.sin(h), axis[2] / n * math.sin(h), math.cos(h)]


def plane(b, half):
    """The square [-h, h] x {0} x [-h, h], counter-clockwise from +y, as verity's plane."""
    v = [(-half, 0.0, -half), (-half, 0.0, half), (half, 0.0, half), (half, 0.0, -half)]
    return {
        "primitives": [
            {
                "attributes": {"POSITION": b.positions(v)},
                "indices": b.indices([0, 1, 2, 0, 2, 3]),
                "material": 0,
            }
        ]
    }


def gltf(b, nodes, meshes, extra=None, uri=True):
    doc = {
        "asset": {"version": "2.0", "generator": "verity tools/make_gltf_tests.py"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes))) if extra is None or "roots" not in extra else extra.pop("roots")}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [
            {
                "name": "grey",
                "pbrMetallicRoughness": {
                    "baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.7,
                },
                "doubleSided": True,
            }
        ],
        "buffers": [b.buffer(uri)],
        "bufferViews": b.views,
        "accessors": b.accessors,
    }
    if extra:
        doc.update(extra)
    return doc


def write(path, doc):
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def glb(doc, bin_data):
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    bin_data += b"\0" * (-len(bin_data) % 4)
    body = struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(bin_data), b"BIN\0") + bin_data
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


LIGHTS = {
    "KHR_lights_punctual": {
        "lights": [
            {"name": "point", "type": "point", "color": [1.0, 0.5, 0.25], "intensity": 5.0, "range": 4.0},
            {
                "name": "spot",
                "type": "spot",
                "color": [1.0, 1.0, 1.0],
                "intensity": 20.0,
                "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5},
            },
            {"name": "sun", "type": "directional", "color": [0.5, 1.0, 1.0], "intensity": 2.0},
        ]
    }
}


def lights_over_plane():
    """A 20 m plane, a point light (range 4 m) at (0, 2, 0), a spot at (3, 3, 0) turned to
    look down (-90 degrees about x), a directional light turned -60 degrees about x (it
    travels along (0, -sin 60, -cos 60)), and a camera looking down from (0, 8, 0)."""
    b = Builder()
    nodes = [
        {"name": "floor", "mesh": 0},
        {"name": "point", "translation": [0.0, 2.0, 0.0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {
            "name": "spot",
            "translation": [3.0, 3.0, 0.0],
            "rotation": quat_axis_angle([1, 0, 0], -90),
            "extensions": {"KHR_lights_punctual": {"light": 1}},
        },
        {
            "name": "sun",
            "rotation": quat_axis_angle([1, 0, 0], -60),
            "extensions": {"KHR_lights_punctual": {"light": 2}},
        },
        {
            "name": "eye",
            "translation": [0.0, 8.0, 0.0],
            "rotation": quat_axis_angle([1, 0, 0], -90),
            "camera": 0,
        },
    ]
    doc = gltf(
        b,
        nodes,
        [plane(b, 10.0)],
        {
            "extensionsUsed": ["KHR_lights_punctual"],
            "extensions": LIGHTS,
            "cameras": [{"name": "down", "type": "perspective", "perspective": {"yfov": 1.2, "znear": 0.1, "aspectRatio": 1.3333}}],
        },
    )
    write(os.path.join(GOOD, "lights_over_plane.gltf"), doc)


def hierarchy():
    """Node transforms that do not commute: a parent (translation (1, 2, 3), rotation 90
    degrees about y) with a child (translation (0, 0, 1), rotation 90 degrees about x,
    scale (2, 1, 1)) holding one triangle, and a sibling given as a matrix (translation
    (-5, 0, 0), scale 3) holding the same triangle; a camera at (1, 2, 10) turned 30 degrees
    about y and then 10 degrees about its own x (parent y, child x)."""
    b = Builder()
    tri = {
        "primitives": [
            {"attributes": {"POSITION": b.positions([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)])}, "material": 0}
        ]
    }
    nodes = [
        {"name": "parent", "translation": [1.0, 2.0, 3.0], "rotation": quat_axis_angle([0, 1, 0], 90), "children": [1]},
        {
            "name": "child",
            "translation": [0.0, 0.0, 1.0],
            "rotation": quat_axis_angle([1, 0, 0], 90),
            "scale": [2.0, 1.0, 1.0],
            "mesh": 0,
        },
        {"name": "matrix", "matrix": [3, 0, 0, 0, 0, 3, 0, 0, 0, 0, 3, 0, -5, 0, 0, 1], "mesh": 0},
        {"name": "rig", "translation": [1.0, 2.0, 10.0], "rotation": quat_axis_angle([0, 1, 0], 30), "children": [4]},
        {"name": "cam", "rotation": quat_axis_angle([1, 0, 0], 10), "camera": 0},
    ]
    doc = gltf(
        b,
        nodes,
        [tri],
        {
            "roots": [0, 2, 3],
            "cameras": [{"name": "view", "type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1, "zfar": 100.0}}],
        },
    )
    write(os.path.join(GOOD, "hierarchy.gltf"), doc)


def toml_twin():
    """The scene of tests/gltf/twin.toml as glTF: the plane scaled to 4 m, a point light
    and a spot, a camera from a node; the materials with the same glTF keys."""
    b = Builder()
    nodes = [
        {"name": "floor", "mesh": 0},
        {"name": "point", "translation": [-1.0, 1.5, 0.5], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {
            "name": "spot",
            "translation": [1.0, 2.0, 0.0],
            "rotation": quat_axis_angle([1, 0, 0], -90),
            "extensions": {"KHR_lights_punctual": {"light": 1}},
        },
        {"name": "eye", "translation": [0.0, 3.0, 6.0], "rotation": quat_axis_angle([1, 0, 0], -30), "camera": 0},
    ]
    lights = {
        "KHR_lights_punctual": {
            "lights": [
                {"type": "point", "color": [1.0, 0.8, 0.6], "intensity": 4.0, "range": 5.0},
                {"type": "spot", "intensity": 15.0, "spot": {"innerConeAngle": 0.25, "outerConeAngle": 0.45}},
            ]
        }
    }
    doc = gltf(
        b,
        nodes,
        [plane(b, 4.0)],
        {
            "extensionsUsed": ["KHR_lights_punctual"],
            "extensions": lights,
            "cameras": [{"type": "perspective", "perspective": {"yfov": math.radians(40.0), "znear": 0.1}}],
        },
    )
    write(os.path.join(GOOD, "twin.gltf"), doc)
    # The same as a .glb with its buffer in the binary chunk.
    data = b.data
    doc_glb = json.loads(json.dumps(doc))
    doc_glb["buffers"] = [{"byteLength": len(data)}]
    with open(os.path.join(GOOD, "twin.glb"), "wb") as f:
        f.write(glb(doc_glb, data))


def png_rgb(width, height, rows):
    """An 8-bit RGB PNG (rows: lists of (r, g, b)), with zlib and struct only."""
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    raw = b"".join(b"\0" + bytes(c for px in row for c in px) for row in rows)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


# The metal-rough grid: GRID x GRID spheres of radius RADIUS, SPACING apart in the plane
# z = 0; sphere (i, j) at x = (i - 2) SPACING, y = (j - 2) SPACING has metallic i / 4 (B of
# its texture block) and roughness 0.2 + 0.2 j (G), each as the nearest 8-bit value.
GRID = 5
RADIUS = 0.4
SPACING = 1.0
BLOCK = 4
MR_NLON, MR_NLAT = 32, 16


def mr_values(i, j):
    """(metallic, roughness) of sphere (i, j) as the texture stores them (k / 255)."""
    return round(255 * i / (GRID - 1)), round(255 * (0.2 + 0.2 * j))


def uv_sphere(radius, nlon, nlat):
    """Vertices (position, normal) and counter-clockwise (from outside) triangles."""
    verts = []
    for a in range(nlat + 1):
        theta = math.pi * a / nlat
        for b in range(nlon + 1):
            phi = 2 * math.pi * b / nlon
            n = (math.sin(theta) * math.sin(phi), math.cos(theta), math.sin(theta) * math.cos(phi))
            verts.append(([radius * c for c in n], n))
    tris = []
    row = nlon + 1
    for a in range(nlat):
        for b in range(nlon):
            p, q = a * row + b, (a + 1) * row + b
            if a != 0:
                tris += [p, q, p + 1]
            if a != nlat - 1:
                tris += [p + 1, q, q + 1]
    return verts, tris


def metal_rough_spheres():
    """A stand-in for Khronos's MetalRoughSpheres (not reachable from this machine): 5 x 5
    UV spheres (32 x 16 segments, radius 0.4 m, 1 m apart in z = 0) whose metallic rises
    along +x (0, 0.25, ..., 1) and roughness along +y (0.2, 0.4, ..., 1), both through one
    metallicRoughnessTexture (B = metal, G = roughness, R = 255 as an unused occlusion; one
    4 x 4 texel block per sphere, every vertex of a sphere at its block's centre) times
    factors 1, a base colour factor, and a camera at (0, 0, 9) looking down -z. Two files
    share one binary buffer (metal_rough_spheres.bin): metal_rough_spheres.gltf (base
    colour (0.85, 0.6, 0.3), a point light at (3, 3, 6) of 60 cd) and
    metal_rough_spheres_white.gltf (base colour 1, no light: its furnace version)."""
    b = Builder()
    verts, tris = uv_sphere(RADIUS, MR_NLON, MR_NLAT)
    pos = b.positions([v[0] for v in verts])
    nrm = b.add(f32s([c for v in verts for c in v[1]]), len(verts), "VEC3", 5126, 34962)
    idx = b.indices(tris)
    meshes, nodes = [], []
    size = GRID * BLOCK
    for j in range(GRID):
        for i in range(GRID):
            u = (BLOCK * i + BLOCK / 2) / size
            v = (BLOCK * j + BLOCK / 2) / size
            uv = [round(65535 * u), round(65535 * v)] * len(verts)
            acc = b.add(u16s(uv), len(verts), "VEC2", 5123, 34962, normalized=True)
            meshes.append(
                {
                    "name": "sphere_m%d_r%d" % (i, j),
                    "primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": acc}, "indices": idx, "material": 0}],
                }
            )
            nodes.append({"name": "sphere_m%d_r%d" % (i, j), "mesh": len(meshes) - 1, "translation": [(i - 2) * SPACING, (j - 2) * SPACING, 0.0]})
    rows = []
    for y in range(size):
        row = []
        for x in range(size):
            metal, rough = mr_values(x // BLOCK, y // BLOCK)
            row.append((255, rough, metal))
        rows.append(row)
    texture = "data:image/png;base64," + base64.b64encode(png_rgb(size, size, rows)).decode()
    with open(os.path.join(GOOD, "metal_rough_spheres.bin"), "wb") as f:
        f.write(b.data)
    camera_node = {"name": "eye", "translation": [0.0, 0.0, 9.0], "camera": 0}
    for white in (False, True):
        doc_nodes = [dict(n) for n in nodes] + [camera_node]
        doc = {
            "asset": {"version": "2.0", "generator": "verity tools/make_gltf_tests.py"},
            "scene": 0,
            "nodes": doc_nodes,
            "meshes": meshes,
            "materials": [
                {
                    "name": "metal_rough",
                    "pbrMetallicRoughness": {
                        "baseColorFactor": [1.0, 1.0, 1.0, 1.0] if white else [0.85, 0.6, 0.3, 1.0],
                        "metallicFactor": 1.0,
                        "roughnessFactor": 1.0,
                        "metallicRoughnessTexture": {"index": 0},
                    },
                }
            ],
            "textures": [{"source": 0, "sampler": 0}],
            "samplers": [{"wrapS": 33071, "wrapT": 33071}],
            "images": [{"uri": texture}],
            "cameras": [{"name": "front", "type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 1.0}}],
            "buffers": [{"byteLength": len(b.data), "uri": "metal_rough_spheres.bin"}],
            "bufferViews": b.views,
            "accessors": b.accessors,
        }
        if not white:
            doc["nodes"].append({"name": "lamp", "translation": [3.0, 3.0, 6.0], "extensions": {"KHR_lights_punctual": {"light": 0}}})
            doc["extensionsUsed"] = ["KHR_lights_punctual"]
            doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"name": "lamp", "type": "point", "intensity": 60.0}]}}
        doc["scenes"] = [{"nodes": list(range(len(doc["nodes"])))}]
        write(os.path.join(GOOD, "metal_rough_spheres_white.gltf" if white else "metal_rough_spheres.gltf"), doc)


def bad():
    """Malformed files, each with one thing wrong (tests/bad_scenes/gltf.expect says what
    the message must name)."""
    def base():
        b = Builder()
        doc = gltf(
            b,
            [{"name": "floor", "mesh": 0}, {"name": "eye", "translation": [0, 1, 5], "camera": 0}],
            [plane(b, 1.0)],
            {"cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}]},
        )
        return b, doc

    b, doc = base()
    full = glb(dict(doc, buffers=[{"byteLength": len(b.data)}]), b.data)
    with open(os.path.join(BAD, "truncated.glb"), "wb") as f:
        f.write(full[: len(full) // 2])

    b, doc = base()
    short = b.data[:40]
    doc["buffers"] = [{"byteLength": len(short), "uri": "data:application/octet-stream;base64," + base64.b64encode(short).decode()}]
    write(os.path.join(BAD, "short_buffer.gltf"), doc)

    b, doc = base()
    doc["buffers"] = [{"byteLength": len(b.data), "uri": "no_such_buffer.bin"}]
    write(os.path.join(BAD, "missing_buffer.gltf"), doc)

    b, doc = base()
    doc["meshes"][0]["primitives"][0]["mode"] = 0
    write(os.path.join(BAD, "points_primitive.gltf"), doc)

    b, doc = base()
    doc["meshes"][0]["primitives"][0]["mode"] = 1
    write(os.path.join(BAD, "lines_primitive.gltf"), doc)

    b, doc = base()
    doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    write(os.path.join(BAD, "required_extension.gltf"), doc)

    # JSON has no NaN: a number beyond f32 becomes inf, and inf * 0 = NaN in the transform.
    b, doc = base()
    doc["nodes"][0]["matrix"] = [1e39, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    write(os.path.join(BAD, "nan_transform.gltf"), doc)

    b, doc = base()
    b2 = Builder()
    v = [(-1.0, 0.0, -1.0), (-1.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 0.0, -1.0)]
    pos = b2.positions(v)
    idx = b2.indices([0, 1, 2, 0, 2, 7])
    doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos}, "indices": idx, "material": 0}]}]
    doc["buffers"] = [b2.buffer()]
    doc["bufferViews"] = b2.views
    doc["accessors"] = b2.accessors
    write(os.path.join(BAD, "index_out_of_range.gltf"), doc)

    b, doc = base()
    doc["extensionsUsed"] = ["KHR_lights_punctual"]
    doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "spot", "intensity": 3.0}]}}
    doc["nodes"].append({"name": "lamp", "translation": [0, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}})
    doc["scenes"][0]["nodes"].append(2)
    write(os.path.join(BAD, "spot_without_spot.gltf"), doc)

    b, doc = base()
    del doc["cameras"]
    del doc["nodes"][1]["camera"]
    write(os.path.join(BAD, "no_camera.gltf"), doc)

    # Found by tools/fuzz.rs: gltf-json's validation indexed a POSITION accessor past the
    # end and panicked.
    b, doc = base()
    doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 4294967295
    write(os.path.join(BAD, "position_accessor_out_of_range.gltf"), doc)


if __name__ == "__main__":
    os.makedirs(GOOD, exist_ok=True)
    lights_over_plane()
    hierarchy()
    toml_twin()
    metal_rough_spheres()
    bad()
