#!/usr/bin/python3
"""Writes the Stanford bunny (npm package `bunny`: exports.positions, exports.cells)
as a binary little-endian PLY.

Usage: /usr/bin/python3 tests/make_bunny.py OUT.ply [bunny-X.Y.Z.tgz]
Without a tarball it runs `npm pack bunny` in a temporary folder (needs npm and the
registry). The bunny is the low-resolution version the package ships (1839 vertices, 3674
triangles, closed and manifold, so dmap's --sign auto picks flood).
"""
import io, json, os, re, struct, subprocess, sys, tarfile, tempfile

def load_tgz(path):
    with tarfile.open(path, "r:gz") as t:
        return t.extractfile("package/index.js").read().decode("utf-8")

def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    if len(sys.argv) > 2:
        js = load_tgz(sys.argv[2])
    else:
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run(["npm", "pack", "bunny", "--silent"], cwd=tmp, check=True, stdout=subprocess.DEVNULL)
            tgz = [f for f in os.listdir(tmp) if f.endswith(".tgz")]
            if not tgz:
                sys.exit("make_bunny.py: npm pack bunny produced no tarball")
            js = load_tgz(os.path.join(tmp, tgz[0]))
    arrays = dict(re.findall(r"exports\.(\w+)\s*=\s*(\[.*?\]\])", js, re.S))
    pos, cells = json.loads(arrays["positions"]), json.loads(arrays["cells"])
    body = io.BytesIO()
    for p in pos:
        body.write(struct.pack("<3f", *p))
    for c in cells:
        body.write(struct.pack("<B3i", 3, *c))
    header = ("ply\nformat binary_little_endian 1.0\ncomment Stanford bunny from the npm package bunny\n"
              "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
              "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % (len(pos), len(cells)))
    tmp = out + ".tmp"
    with open(tmp, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(body.getvalue())
    os.replace(tmp, out)
    print("make_bunny.py: %s: %d vertices, %d triangles" % (out, len(pos), len(cells)))

main()
