#!/usr/bin/python3
"""Compares two level-set .vdb files voxel by voxel (pyopenvdb, independent of dmap):
active voxel counts, and over voxels active in both: max and mean |a - b| in voxels,
the fraction within 1e-3 voxel, and sign disagreements.
Usage: /usr/bin/python3 tests/bench/compare_mesh_grids.py A.vdb B.vdb
"""
import sys
import numpy as np
import pyopenvdb as vdb

def load(path):
    grids = vdb.readAllGridMetadata(path)
    g = vdb.read(path, grids[0].name)
    vals = {}
    for it in g.citerOnValues():
        if it.count != 1:
            continue
        vals[it.min] = it.value
    return g, vals

ga, a = load(sys.argv[1])
gb, b = load(sys.argv[2])
vs = ga.transform.voxelSize()[0]
common = a.keys() & b.keys()
d = np.array([abs(a[k] - b[k]) for k in common]) / vs
sign = sum(1 for k in common if (a[k] < 0) != (b[k] < 0))
print("active A %d  B %d  ratio A/B %.4f" % (len(a), len(b), len(a) / max(1, len(b))))
print("common %d: max |A-B| %.3g voxel, mean %.3g, within 1e-3 voxel %.5f, sign disagreements %d"
      % (len(common), d.max(), d.mean(), float((d <= 1e-3).mean()), sign))
