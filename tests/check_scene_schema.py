#!/usr/bin/env python3
"""docs/scene.schema.json against a real validator (Debian's python3-jsonschema) and
against dmap's own parser: every bundled scene is valid; a scene using every key is
valid for both; every bad scene of the corpus (tests/bad_inputs) is refused by both,
except the checks JSON Schema cannot express, listed below with the reason.
Usage: check_scene_schema.py DMAP_EXE WORK_DIR"""
import glob, json, os, subprocess, sys

import jsonschema

dmap, work = sys.argv[1], sys.argv[2]
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.makedirs(work, exist_ok=True)
schema = json.load(open(os.path.join(root, "docs", "scene.schema.json")))
jsonschema.Draft202012Validator.check_schema(schema)
validator = jsonschema.Draft202012Validator(schema)
failures = []

def schema_ok(doc):
    return not list(validator.iter_errors(doc))

def dmap_ok(path):
    """Whether dmap parses and renders the scene (a tiny image)."""
    r = subprocess.run([dmap, "render", path, "-o", os.path.join(work, "x{frame:04d}.exr"), "--res", "8x8", "--quiet"],
                       capture_output=True, text=True)
    return r.returncode == 0, r.stderr.strip()

# 1. Every bundled scene.
scenes = sorted(glob.glob(os.path.join(root, "scenes", "*.json")) + glob.glob(os.path.join(root, "scenes", "animations", "*.json")))
assert len(scenes) >= 18, scenes
for f in scenes:
    errs = list(validator.iter_errors(json.load(open(f))))
    if errs:
        failures.append("%s: schema refuses a bundled scene: %s" % (f, errs[0].message))

# 2. A scene with every key: both accept it.
cube = os.path.join(root, "scenes", "fig4_polygon_cube.obj")
kitchen = {
    "objects": [
        {"name": "s", "source": {"sphere": {"center": [0, 0, 0], "radius": 1}}, "voxel_size": 0.25, "half_width": 3,
         "encoding": "fp8", "material": {"color": [1, 0.5, 0], "opacity": 0.5, "ambient": 0.1, "diffuse": 0.7,
                                         "specular": 0.2, "shininess": 20}, "normals": {"gaussian": 7},
         "motion": {"keys": [{"frame": 1, "translate": [0, 0, 0], "rotation_deg": [0, 0, 0]},
                             {"frame": 3, "translate": [1, 0, 0], "rotation_deg": [0, 90, 0]}],
                    "interpolation": "catmull-rom", "pivot": [0, 0, 0]}},
        {"name": "t", "source": {"torus": {"center": [3, 0, 0], "major_radius": 1, "minor_radius": 0.3, "axis": [0, 0, 1]}},
         "normals": "binary", "voxel_size": 0.1},
        {"name": "b", "source": {"box": {"center": [0, 3, 0], "size": [1, 2, 1], "rotation_deg": [10, 20, 30]}}, "voxel_size": 0.1},
        {"name": "h", "source": {"tetrahedron": {"center": [0, -3, 0], "edge": 1.5, "rotation_deg": [0, 0, 45]}}, "voxel_size": 0.1,
         "encoding": "half", "normals": "distance"},
        {"name": "m", "source": {"mesh": {"path": cube, "sign": "winding", "engine": "dmap"}}, "voxel_size": 0.1},
    ],
    "camera": {"projection": "perspective", "up": [0, 1, 0], "fov": 50,
               "keys": [{"frame": 1, "eye": [0, 0, 12], "look_at": [0, 0, 0], "fov": 50},
                        {"frame": 3, "eye": [0, 2, 12], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 40}],
               "interpolation": "linear"},
    "lights": [{"direction": [-1, -1, -1], "color": [1, 1, 1]}, {"direction": [1, 0, -1], "color": [0.3, 0.3, 0.3]}],
    "image": {"width": 16, "height": 16, "samples": 2, "background": [0, 0, 0, 1]},
    "frames": {"start": 1, "end": 3, "step": 2},
}
orbiting = {"objects": kitchen["objects"][:1], "camera": {"projection": "orthographic", "width": 8,
            "orbit": {"center": [0, 0, 0], "axis": [0, 1, 0], "radius": 10, "elevation_deg": 20, "start_deg": 0, "degrees": 360}},
            "frames": {"start": 1, "end": 2}}
for name, doc in (("kitchen.json", kitchen), ("orbit.json", orbiting)):
    path = os.path.join(work, name)
    json.dump(doc, open(path, "w"))
    if not schema_ok(doc):
        failures.append("%s: the schema refuses a valid scene: %s" % (name, list(validator.iter_errors(doc))[0].message))
    ok, err = dmap_ok(path)
    if not ok:
        failures.append("%s: dmap refuses a valid scene: %s" % (name, err))

# 3. The corpus's bad scenes: dmap refuses each (tests/test_bad_inputs_cli.cpp checks
#    how); the schema must too, but for what only the parser can check.
SEMANTIC = {
    "scene_torus_minor_big.json": "minor_radius < major_radius compares two values",
    "scene_torus_axis_zero.json": "a non-zero vector",
    "scene_light_direction_zero.json": "a non-zero vector",
    "scene_name_twice.json": "names unique across objects",
    "scene_frames_bad.json": "end >= start compares two values",
    "scene_mesh_missing_file.json": "a missing file, not a malformed scene",
    "scene_objects_empty.json": "a valid scene with nothing to convert",
}
corpus = sorted(glob.glob(os.path.join(root, "tests", "bad_inputs", "files", "scene_*.json")))
assert len(corpus) >= 50, len(corpus)
for f in corpus:
    base = os.path.basename(f)
    try:
        def no_constants(c):  # NaN, Infinity: not JSON (Python's reader takes them)
            raise ValueError(c)
        doc = json.loads(open(f, "rb").read().decode("utf-8"), parse_constant=no_constants)
        accepted = schema_ok(doc)
    except (ValueError, UnicodeDecodeError, RecursionError):
        accepted = False  # not JSON: no schema applies
    if accepted and base not in SEMANTIC:
        failures.append("%s: dmap refuses it but the schema accepts it" % base)
    if not accepted and base in SEMANTIC:
        failures.append("%s: listed as semantic-only, but the schema refuses it: update the list" % base)

for f in failures:
    print("FAIL", f)
print("scene schema: %d bundled scenes, %d bad scenes, %d failures" % (len(scenes), len(corpus), len(failures)))
sys.exit(1 if failures else 0)
