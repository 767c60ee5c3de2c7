#!/usr/bin/python3
"""Writes a closed, manifold, displaced torus of about a million triangles as binary PLY
(the benchmark's synthetic "big" mesh; no Debian package ships a real scan that size).

Usage: /usr/bin/python3 tests/bench/make_big_mesh.py OUT.ply [NU NV]
NU x NV quads (default 1000 x 500 -> 1,000,000 triangles), major radius 10, minor 3,
the tube radius displaced by 0.3 sin(7u) cos(5v) (world units).
"""
import math, struct, sys
import numpy as np

out = sys.argv[1]
nu = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
nv = int(sys.argv[3]) if len(sys.argv) > 3 else 500
u = np.linspace(0, 2 * np.pi, nu, endpoint=False)[:, None]
v = np.linspace(0, 2 * np.pi, nv, endpoint=False)[None, :]
r = 3.0 + 0.3 * np.sin(7 * u) * np.cos(5 * v)
x = (10.0 + r * np.cos(v)) * np.cos(u)
y = (10.0 + r * np.cos(v)) * np.sin(u)
z = r * np.sin(v) + 0 * u
pts = np.stack([x, y, z], axis=-1).reshape(-1, 3).astype("<f4")
i = np.arange(nu)[:, None]
j = np.arange(nv)[None, :]
a = i * nv + j
b = ((i + 1) % nu) * nv + j
c = ((i + 1) % nu) * nv + (j + 1) % nv
d = i * nv + (j + 1) % nv
t1 = np.stack([a, b, c], axis=-1).reshape(-1, 3)
t2 = np.stack([a, c, d], axis=-1).reshape(-1, 3)
tris = np.concatenate([t1, t2])
faces = np.zeros(len(tris), dtype=[("n", "u1"), ("i", "<i4", (3,))])
faces["n"] = 3
faces["i"] = tris
with open(out, "wb") as f:
    f.write(("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
             "property float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n"
             % (len(pts), len(tris))).encode("ascii"))
    f.write(pts.tobytes())
    f.write(faces.tobytes())
print("make_big_mesh.py: %s: %d vertices, %d triangles" % (out, len(pts), len(tris)))
