#!/usr/bin/python3
"""Independent readers agree with our files.

Usage: check_independent_readers.py DMAP_EXE SCRATCH_DIR

.vdb: Debian's python3-openvdb (pyopenvdb) reads class, voxel size, background,
metadata and values; values equal the exact analytic distance to float (or half)
rounding, interior reads -background. .nvdb: Debian's nanovdb_validate accepts
float, fp16 and fp8 files.
"""
import json
import math
import os
import shutil
import subprocess
import sys

import pyopenvdb as vdb

dmap, scratch = sys.argv[1], sys.argv[2]
os.makedirs(scratch, exist_ok=True)
failures = 0
checks = 0


def check(ok, what):
    global failures, checks
    checks += 1
    if not ok:
        failures += 1
        print("FAIL:", what)


center, radius, vs = (1.5, -2.25, 3.0), 9.0, 0.5
scene = os.path.join(scratch, "ball.json")
with open(scene, "w") as f:
    json.dump({"objects": [{"name": "ball", "voxel_size": vs, "half_width": 3,
                            "source": {"sphere": {"center": center, "radius": radius}}}]}, f)


def exact(ijk):
    p = [c * vs for c in ijk]
    return math.dist(p, center) - radius


for enc, tol in (("float", 2.0 ** -24 * 1.5), ("half", 2.0 ** -11 * 1.5 + 1e-7)):
    out = os.path.join(scratch, "ball_%s.vdb" % enc)
    subprocess.run([dmap, "convert", scene, "-o", out, "--encoding", enc, "--quiet"], check=True)
    grids, meta = vdb.readAll(out)
    check(len(grids) == 1, "one grid")
    g = grids[0]
    check(g.name == "ball", "name")
    check(g.gridClass == vdb.GridClass.LEVEL_SET, "class is level set: %s" % g.gridClass)
    check(abs(g.transform.voxelSize()[0] - vs) < 1e-12, "voxel size")
    check(abs(g.background - 1.5) < 1e-7, "background = half-width * voxel size")
    check(g["dmap:half_width"] == 3.0, "dmap:half_width metadata")
    check(str(g["dmap:source"]).startswith("sphere"), "dmap:source metadata")
    check("dmap:version" in g.metadata and "dmap:max_error" in g.metadata, "version and max_error metadata")
    acc = g.getConstAccessor()
    n = 0
    for i in range(-20, 24):
        for j in range(-24, 20):
            for k in range(-14, 30, 3):
                d = exact((i, j, k))
                v, active = acc.probeValue((i, j, k))
                if abs(d) < 1.5:
                    n += 1
                    check(active and abs(v - d) <= tol, "value at %s: %g vs %g (%s)" % ((i, j, k), v, d, enc))
                else:
                    check(not active and v == (-1.5 if d < 0 else 1.5), "outside band at %s: %g" % ((i, j, k), v))
    check(n > 500, "sampled %d band voxels" % n)

validate = shutil.which("nanovdb_validate")
nprint = shutil.which("nanovdb_print")
for enc in ("float", "fp16", "fp8"):
    for codec in ("none", "zip", "blosc"):
        out = os.path.join(scratch, "ball_%s_%s.nvdb" % (enc, codec))
        subprocess.run([dmap, "convert", scene, "-o", out, "--encoding", enc, "--codec", codec, "--quiet"], check=True)
        if validate:
            r = subprocess.run([validate, "-v", out], capture_output=True, text=True)
            # nanovdb_validate exits 0 even on garbage; its verbose verdict line is the answer.
            check(r.returncode == 0 and 'Grid named "ball": passed' in r.stdout and "failed" not in r.stdout,
                  "nanovdb_validate %s %s: %s %s" % (enc, codec, r.stdout, r.stderr))
        else:
            print("nanovdb_validate not installed; skipped")
        if nprint:
            r = subprocess.run([nprint, out], capture_output=True, text=True)
            # its table names the codec the file was written with
            check(r.returncode == 0 and (" %s " % codec.upper()) in r.stdout, "nanovdb_print %s %s: %s" % (enc, codec, r.stdout))

print("%d passed, %d failed" % (checks - failures, failures))
sys.exit(1 if failures else 0)
