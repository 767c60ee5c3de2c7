#!/usr/bin/python3
"""The numbers behind docs/blender.md, measured outside Blender on what
tests/blender_check.py saved from inside it (run by tests/blender_test.sh).

Usage: blender_measure.py WORK_DIR

WORK_DIR holds the files blender_test.sh made: ball.vdb (dmap's sphere, grid
"ball"), ball.json (its scene), blender_verts.npy / blender_moved.npy (Blender's
Volume to Mesh vertices, the Volume object as imported / moved by minus half a
voxel), volume.json, vdb_tool.obj (vdb_tool -ls2mesh of ball.vdb), shot.exr,
channels.json and pixels.npz (what the compositor gave for it), and for the axes cube_obj.npz (Blender's OBJ import),
cube_y.vdb (dmap convert of the OBJ), cube_z.vdb (`--up-axis z`) and cube_rotated.vdb
(the default conversion of the OBJ rotated (x, y, z) -> (x, -z, y)). Prints every
figure and exits 1 if any check fails.
"""
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pyopenvdb as vdb

work = sys.argv[1]
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL:", what)
    return ok


def path(name):
    return os.path.join(work, name)


def read_grid(file, name):
    grids, _ = vdb.readAll(file)
    g = [x for x in grids if x.name == name]
    assert len(g) == 1, "grid %s in %s" % (name, file)
    return g[0]


class Trilinear:
    """dmap's grid as OpenVDB defines it: value of voxel (i, j, k) at (i, j, k) * h,
    trilinear in between (what OpenVDB's BoxSampler and volumeToMesh read)."""

    def __init__(self, grid):
        t = grid.transform
        self.h = t.voxelSize()[0]
        check(np.allclose(t.voxelSize(), [self.h] * 3), "uniform voxels")
        check(np.allclose(t.indexToWorld((0, 0, 0)), (0, 0, 0)) and
              np.allclose(t.indexToWorld((1, 2, 3)), (self.h, 2 * self.h, 3 * self.h)),
              "transform is voxel centre (i, j, k) * h")
        lo, hi = grid.evalActiveVoxelBoundingBox()
        self.lo = np.array(lo) - 2
        dims = tuple(int(x) for x in np.array(hi) - self.lo + 3)
        self.a = np.zeros(dims, dtype=np.float32)
        grid.copyToArray(self.a, ijk=tuple(int(x) for x in self.lo))
        self.background = grid.background

    def __call__(self, p):
        q = np.asarray(p, dtype=np.float64) / self.h - self.lo
        i = np.floor(q).astype(int)
        t = q - i
        inside = np.all((i >= 0) & (i < np.array(self.a.shape) - 1), axis=1)
        i = np.clip(i, 0, np.array(self.a.shape) - 2)
        out = np.zeros(len(q))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = ((t[:, 0] if dx else 1 - t[:, 0]) * (t[:, 1] if dy else 1 - t[:, 1]) *
                         (t[:, 2] if dz else 1 - t[:, 2]))
                    out += w * self.a[i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz]
        return np.where(inside, out, self.background)


def fit_sphere(p):
    """Least-squares centre and radius: |p|^2 = 2 c.p + (r^2 - |c|^2)."""
    A = np.hstack([2 * p, np.ones((len(p), 1))])
    sol, *_ = np.linalg.lstsq(A, (p * p).sum(1), rcond=None)
    c = sol[:3]
    return c, math.sqrt(sol[3] + c @ c)


def read_obj_vertices(file):
    return np.array([[float(x) for x in l.split()[1:4]] for l in open(file) if l.startswith("v ")])


def matched(a, b):
    """Largest distance from a point of a to its nearest point of b, and whether the
    nearest points pair the two sets one to one."""
    nearest = np.empty(len(a), dtype=np.int64)
    dist = np.empty(len(a))
    for s in range(0, len(a), 512):
        d = np.linalg.norm(a[s:s + 512, None, :] - b[None, :, :], axis=2)
        nearest[s:s + 512] = d.argmin(1)
        dist[s:s + 512] = d.min(1)
    return dist.max(), len(a) == len(b) and len(np.unique(nearest)) == len(b)


# ---------------------------------------------------------------- Volume to Mesh
scene = json.load(open(path("ball.json")))["objects"][0]
centre = np.array(scene["source"]["sphere"]["center"], dtype=np.float64)
radius = float(scene["source"]["sphere"]["radius"])
h = float(scene["voxel_size"])
grid = read_grid(path("ball.vdb"), "ball")
field = Trilinear(grid)
check(abs(field.h - h) < 1e-12, "voxel size %g" % field.h)
info = json.load(open(path("volume.json")))
print("Blender %s: imported %r, grids %s, Volume to Mesh %s" % (
    info["blender"], info["object"], [(g["name"], g["data_type"]) for g in info["grids"]], info["mesh"]))
print("  bpy.data.volumes.load exists: %s (bpy.ops.object.volume_import is the call)" % info["bpy_data_volumes_has_load"])
gm = np.array(info["grids"][0]["matrix_object"])
check(np.allclose(gm, np.diag([h, h, h, 1.0])), "Blender's grid matrix is dmap's: scale h, no shift: %s" % gm.tolist())
check(np.allclose(np.array(info["object_matrix_world"]), np.eye(4)), "imported Volume object at identity")

raw = np.load(path("blender_verts.npy"))
moved = np.load(path("blender_moved.npy"))
ref = np.array(grid.convertToPolygons(isovalue=0.0, adaptivity=0.0)[0], dtype=np.float64)
tool = read_obj_vertices(path("vdb_tool.obj"))


def report(label, p):
    d_exact = (np.linalg.norm(p - centre, axis=1) - radius) / h
    d_grid = field(p) / h
    c, r = fit_sphere(p)
    shift = (c - centre) / h
    print("  %-34s %5d vertices: exact distance mean %+.4f, max |.| %.4f voxels; "
          "dmap grid (trilinear) mean %+.4f, max |.| %.4f voxels; fitted centre - centre "
          "(%+.4f, %+.4f, %+.4f) voxels, radius %+.4f voxels"
          % (label, len(p), d_exact.mean(), np.abs(d_exact).max(), d_grid.mean(), np.abs(d_grid).max(),
             *shift, (r - radius) / h))
    return d_exact, d_grid, shift


print("Sphere radius %g (%g voxels) at %s, voxel %g; distances in voxels:" % (radius, radius / h, centre.tolist(), h))
e_raw, g_raw, s_raw = report("Blender Volume to Mesh", raw)
e_mov, g_mov, s_mov = report("Blender, Volume moved by -h/2", moved)
dflt = info["modifier_defaults"]
print("  Volume to Mesh as added: %s -> %s; with grid %r: %s" % (
    dflt, info["mesh_with_defaults"], "ball", info["mesh_with_default_threshold"]))
check(dflt["grid_name"] == "density" and info["mesh_with_defaults"]["vertices"] == 0,
      "the modifier's default grid (density) meshes nothing of dmap's file: %s" % info["mesh_with_defaults"])
e_thr, _, _ = report("Blender, threshold %g (default)" % dflt["threshold"], np.load(path("blender_default_threshold.npy")))
check(dflt["threshold"] > 0 and abs(e_thr.mean() - dflt["threshold"] / h) < 0.02,
      "the default threshold puts the mesh %g world units outside: mean %+.4f voxels" % (dflt["threshold"], e_thr.mean()))
e_ref, g_ref, s_ref = report("pyopenvdb convertToPolygons", ref)
e_vt, g_vt, s_vt = report("vdb_tool -ls2mesh", tool)

check(len(raw) == len(ref) == len(tool), "one vertex set: Blender %d, pyopenvdb %d, vdb_tool %d"
      % (len(raw), len(ref), len(tool)))
check(np.abs(e_raw).max() < 1.0, "every Blender vertex within one voxel of the exact sphere: %.4f" % np.abs(e_raw).max())
check(np.abs(g_raw).max() < 1.0, "every Blender vertex within one voxel of dmap's zero level set: %.4f"
      % np.abs(g_raw).max())
# The offset is a translation by +h/2 along every axis (Blender 3.4 adds voxelSize/2 to
# OpenVDB's volumeToMesh vertices), not a radial one.
check(np.all(np.abs(s_raw - 0.5) < 0.02), "Blender's mesh is shifted by +h/2 on every axis: %s" % s_raw)
check(abs(e_raw.mean()) < 0.02, "no radial offset: mean exact distance %+.4f voxels" % e_raw.mean())
for label, e, g, s in (("moved Volume", e_mov, g_mov, s_mov), ("pyopenvdb", e_ref, g_ref, s_ref),
                       ("vdb_tool", e_vt, g_vt, s_vt)):
    check(np.abs(s).max() < 0.01, "%s: no shift: %s" % (label, s))
    check(np.abs(e).max() < 0.05, "%s: within 0.05 voxel of the sphere: %.4f" % (label, np.abs(e).max()))
    # volumeToMesh is a dual mesher: one vertex per cell, the mean of the cell's edge
    # crossings, so a vertex sits near, not on, the trilinear zero set.
    check(np.abs(g).max() < 0.02, "%s: within 0.02 voxel of dmap's trilinear zero set: %.4f" % (label, np.abs(g).max()))
diff = (raw.mean(0) - ref.mean(0)) / h
gap, paired = matched(raw - h / 2, ref)
print("  Blender - pyopenvdb: mean (%+.6f, %+.6f, %+.6f) voxels; Blender's vertices - h/2 are OpenVDB's "
      "within %.2e voxels (one to one: %s)" % (*diff, gap / h, paired))
check(paired and gap / h < 1e-4, "Blender's vertices are OpenVDB's plus h/2: %.2e, %s" % (gap / h, paired))
check(np.allclose(diff, 0.5, atol=1e-4), "mean shift Blender - OpenVDB is h/2: %s" % diff)
gap, paired = matched(tool, ref)
print("  vdb_tool - pyopenvdb: the same vertices within %.2e voxels (one to one: %s; vdb_tool writes 6 digits)"
      % (gap / h, paired))
check(paired and gap / h < 1e-3, "vdb_tool's mesh is pyopenvdb's: %.2e, %s" % (gap / h, paired))

# ---------------------------------------------------------------- renders
r = info["renders"]
px = r["camera"]["world_units_per_pixel"]
print("Cycles renders (CPU, %d^2, orthographic along -Z, %.3f voxels per pixel):" % (r["camera"]["resolution"], px / h))
for k, v in r.items():
    if k == "camera":
        continue
    c = v["centroid_world_xy"]
    off = "" if c is None else ", silhouette centroid - centre (%+.3f, %+.3f) voxels" % (
        (c[0] - centre[0]) / h, (c[1] - centre[1]) / h)
    print("  %-44s max alpha %.3f, %5d pixels covered%s" % (k, v["max_alpha"], v["covered_pixels"], off))
check(r["volume_no_material"]["max_alpha"] == 0.0, "a level-set Volume with no material renders nothing")
mesh_px = r["volume_to_mesh_default_surface"]["covered_pixels"]
disc_px = math.pi * (radius / px) ** 2
check(abs(mesh_px - disc_px) < 0.03 * disc_px, "the mesh covers the sphere's disc: %d of %.0f pixels" % (mesh_px, disc_px))
for k in ("volume_to_mesh_default_surface", "volume_material_density_where_negative"):
    c = np.array(r[k]["centroid_world_xy"])
    check(np.all(np.abs((c - centre[:2]) / h - 0.5) < 0.1), "%s: rendered +h/2 off: %s" % (k, (c - centre[:2]) / h))
    check(abs(r[k]["covered_pixels"] - mesh_px) < 0.02 * mesh_px, "%s covers the mesh's pixels" % k)
    c = np.array(r["moved_" + k]["centroid_world_xy"])
    check(np.all(np.abs((c - centre[:2]) / h) < 0.1), "moved_%s: rendered where dmap put it: %s" % (k, (c - centre[:2]) / h))
fog = r["density_grid_no_material"]
check(fog["covered_pixels"] > 1.2 * mesh_px, "a grid named density renders as fog beyond the surface: %d pixels"
      % fog["covered_pixels"])

# ---------------------------------------------------------------- EXR channels
def dump(file):
    info = subprocess.run(["oiiotool", "--info", "-v", file], capture_output=True, text=True, check=True).stdout
    names = [c.split(" (")[0] for c in re.search(r"channel list: (.*)", info).group(1).split(", ")]
    w, hh = (int(x) for x in re.search(r"(\d+) x\s+(\d+)", info).groups())
    out = subprocess.run(["oiiotool", "--dumpdata", file], capture_output=True, text=True, check=True).stdout
    a = np.zeros((hh, w, len(names)))
    for m in re.finditer(r"Pixel \((\d+), (\d+)\): ([^\n]*)", out):
        a[int(m.group(2)), int(m.group(1))] = [float(v) for v in m.group(3).split()]
    return {n: a[..., i] for i, n in enumerate(names)}


def same(x, y):
    return float(np.max(np.abs(x - y) / np.maximum(1.0, np.abs(y))))


original = dump(path("shot.exr"))
for tag, exr, expect_socket in (("", "shot.exr", {"dmap_error.V": "dmap_error", "dmap_irregular.V": "dmap_irregular"}),):
    ch = json.load(open(path("channels%s.json" % tag)))
    pix = np.load(path("pixels%s.npz" % tag))
    # The renamed copy's channels, compared with the pixels dmap wrote.
    src = {c: original[c] for c in ch["file_channels"]}
    print("%s in Blender's compositor (Image node): image %s; sockets %s" % (
        exr, ch["image"]["type"], ", ".join("%s (%s)" % (s["name"], s["type"]) for s in ch["sockets"])))
    for c in ch["file_channels"]:
        print("  %-18s -> %s" % (c, ch["arrived"].get(c) or "DROPPED: " + "; ".join(ch["dropped"][c])))
    want = {"R": ("Combined", 0), "G": ("Combined", 1), "B": ("Combined", 2), "A": ("Alpha", 0),
            "Z": ("Depth", 0), "N.X": ("N", 0), "N.Y": ("N", 1), "N.Z": ("N", 2)}
    want.update({c: (s, 0) for c, s in expect_socket.items()})
    check(pix["Combined"][..., 3].tolist() == pix["Alpha"][..., 0].tolist(), "%s: Combined's alpha is Alpha" % exr)
    for c, (sock, k) in want.items():
        check(ch["arrived"].get(c) == sock, "%s: %s arrives on %s: %s" % (exr, c, sock, ch["arrived"].get(c)))
        if sock in pix.files and c in src:
            err = same(pix[sock][..., k], src[c])
            check(err < 1e-6, "%s: socket %s[%d] holds %s pixel for pixel: %.2e" % (exr, sock, k, c, err))
    check(np.all(pix["N"][..., 3] == 1.0), "%s: the N socket's alpha is 1" % exr)
    depth = pix["Depth"][..., 0]
    miss = src["A"] == 0
    check(miss.any() and np.all(depth[miss] == 1e10), "%s: Depth is 1e10 where nothing was hit" % exr)
    print("  Depth: hits %.3f to %.3f world units, %d misses at %.0e" % (
        depth[~miss].min(), depth[~miss].max(), miss.sum(), depth[miss][0]))
    if True:  # every channel arrives (dmap_error.V / dmap_irregular.V since Blender dropped dmap.error)
        check(not ch["dropped"], "%s: nothing dropped: %s" % (exr, ch["dropped"]))
        irr = pix["dmap_irregular"][..., 0]
        err = pix["dmap_error"][..., 0]
        check((irr == 1).sum() > 10 and set(np.unique(irr)) <= {0.0, 1.0},
              "%s: dmap_irregular is 0/1 with %d irregular pixels" % (exr, (irr == 1).sum()))
        check(err.max() > 1.0, "%s: dmap_error carries the box edges' errors: max %.2f deg" % (exr, err.max()))
        print("  dmap_error: max %.2f deg; dmap_irregular: %d pixels flagged" % (err.max(), (irr == 1).sum()))

# ---------------------------------------------------------------- axes
obj = np.load(path("cube_obj.npz"))
print("OBJ import (bpy.ops.wm.obj_import, defaults): object rotation %s deg, %d vertices + face centres"
      % (np.round(np.degrees(obj["rotation_euler"]), 6).tolist(), len(obj["world"])))
local = obj["local"]
file_v = read_obj_vertices(path("cube.obj"))
check(np.allclose(local[:len(file_v)], file_v, atol=1e-5), "the importer keeps the file's vertices in mesh space")
rot = np.stack([local[:, 0], -local[:, 2], local[:, 1]], axis=1)
check(np.allclose(obj["world"], rot, atol=1e-4), "world = (x, -z, y) of the file: +90 deg about X")
for name, want_on in (("cube_y.vdb", False), ("cube_z.vdb", True)):
    g = read_grid(path(name), "surface")
    f = Trilinear(g)
    d = np.abs(f(obj["world"])) / f.h
    nv = len(file_v)
    print("  %s (dmap convert%s): |distance| at Blender's OBJ vertices max %.4f, face centres max %.1e "
          "voxels" % (name, " --up-axis z" if want_on else "", d[:nv].max(), d[nv:].max()))
    if want_on:
        check(d.max() < 1.0, "%s: Blender's OBJ lies on its zero level set: %.4f" % (name, d.max()))
    else:
        check(d.min() > 2.0, "%s (Y-up): Blender's imported OBJ is off it: %.4f" % (name, d.min()))
# --up-axis z is the rotation (x, y, z) -> (x, -z, y) of the mesh, nothing else: its
# grid is the default conversion of the rotated OBJ, voxel for voxel.
gz, gr = read_grid(path("cube_z.vdb"), "surface"), read_grid(path("cube_rotated.vdb"), "surface")
az, ar = Trilinear(gz), Trilinear(gr)
same_box = gz.evalActiveVoxelBoundingBox() == gr.evalActiveVoxelBoundingBox() and \
    gz.activeVoxelCount() == gr.activeVoxelCount()
diff = float(np.abs(az.a - ar.a).max()) if az.a.shape == ar.a.shape else float("inf")
print("  cube_z.vdb against the default conversion of the rotated OBJ: same active voxels %s, "
      "largest value difference %.2e voxels" % (same_box, diff / az.h))
check(same_box and diff / az.h < 1e-5, "--up-axis z is the rotated OBJ's grid: %s, %.2e" % (same_box, diff))

print("blender measure: %d failures" % len(failures))
sys.exit(1 if failures else 0)
