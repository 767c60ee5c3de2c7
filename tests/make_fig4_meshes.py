#!/usr/bin/python3
"""Writes the paper's Figure 4 polygon models as OBJ files into scenes/.

The cube (edge 30) and the regular tetrahedron (edge 30) are centred at (32, 32, 32)
and rotated by rotation_deg = [45, 45, 0] (about x, then y, then z: R = Rz Ry Rx),
exactly like the analytic `box` / `tetrahedron` sources of core/analytic/shapes.h, so a test
can compare the two grids voxel by voxel. Faces are outward (counter-clockwise seen
from outside); the cube is written as quads so the reader's triangulation is used.
Run: /usr/bin/python3 tests/make_fig4_meshes.py
"""
import math, os

CENTRE = (32.0, 32.0, 32.0)
EDGE = 30.0
ROT = (45.0, 45.0, 0.0)

def rot(deg):
    rx, ry, rz = (math.radians(d) for d in deg)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    Ry = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    Rz = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]
    mul = lambda A, B: [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return mul(Rz, mul(Ry, Rx))

def place(v):
    R = rot(ROT)
    return tuple(CENTRE[i] + sum(R[i][j] * v[j] for j in range(3)) for i in range(3))

def write(path, comment, verts, faces):
    with open(path, "w") as f:
        f.write("# " + comment + "\n")
        for v in verts:
            f.write("v %.17g %.17g %.17g\n" % place(v))
        for face in faces:
            f.write("f " + " ".join(str(i + 1) for i in face) + "\n")

here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scenes")
h = EDGE / 2
cube = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]  # index = 4*ix + 2*iy + iz
quads = [(0, 1, 3, 2), (4, 6, 7, 5),   # -x, +x
         (0, 4, 5, 1), (2, 3, 7, 6),   # -y, +y
         (0, 2, 6, 4), (1, 5, 7, 3)]   # -z, +z
write(os.path.join(here, "fig4_polygon_cube.obj"),
      "Figure 4 polygon cube: edge 30, centre (32,32,32), rotation_deg [45,45,0] (tests/make_fig4_meshes.py)",
      cube, quads)
s = EDGE / (2 * math.sqrt(2))
tet = [(s, s, s), (s, -s, -s), (-s, s, -s), (-s, -s, s)]
tris = [(1, 3, 2), (0, 2, 3), (0, 3, 1), (0, 1, 2)]  # face i is opposite vertex i, outward
write(os.path.join(here, "fig4_polygon_tetrahedron.obj"),
      "Figure 4 polygon tetrahedron: edge 30, centre (32,32,32), rotation_deg [45,45,0] (tests/make_fig4_meshes.py)",
      tet, tris)
