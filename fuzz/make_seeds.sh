#!/usr/bin/env bash
# fuzz/make_seeds.sh DMAP DMAP_FUZZ_SEEDS [OUT]: (re)writes the seed corpora,
# fuzz/corpus/<target>/ (default OUT), small valid files of every kind a reader
# takes: text formats here, .vdb through `dmap convert`, the binary ones through
# dmap's writers (dmap_fuzz_seeds, fuzz/make_seeds.cpp).
set -euo pipefail
dmap=$1 seeds=$2
out=${3:-$(dirname "$0")/corpus}
mkdir -p "$out"/{scene,vdb,nvdb,ply,obj,stl,off,om,nii,nii_gz,nrrd,nhdr,raw,exr}
# (OpenMesh's stream plumbing leaks by design: the project's LeakSanitizer suppressions)
LSAN_OPTIONS=suppressions=$(cd "$(dirname "$0")/.." && pwd)/.ci/lsan.supp:print_suppressions=0 "$seeds" "$out"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

# Scenes: every kind of object source, camera, lights, frames.
cat > "$out/scene/sphere.json" <<'J'
{"objects": [{"name": "ball", "source": {"sphere": {"center": [1, 2, 3], "radius": 2}}, "voxel_size": 0.5, "encoding": "fp8"}]}
J
cat > "$out/scene/all.json" <<'J'
{"camera": {"eye": [0, 0, 10], "look_at": [0, 0, 0], "fov": 40},
 "objects": [{"source": {"torus": {"major_radius": 2, "minor_radius": 0.5}}, "material": {"color": [1, 0, 0]}},
             {"source": {"box": {"center": [0, 0, 0], "size": [1, 2, 3]}}, "half_width": 2},
             {"source": {"tetrahedron": {"edge": 1}}},
             {"source": {"mesh": "m.obj"}, "sign": "winding"},
             {"source": {"mask": "m.nii", "labels": [1, 2]}}]}
J
cp scenes/animations/*.json "$out/scene/" 2>/dev/null || true

# .vdb: float, half, a level set with tiles; written by dmap.
printf '%s' '{"objects": [{"name": "s", "source": {"sphere": {"center": [4, 4, 4], "radius": 1.5}}, "voxel_size": 1, "half_width": 1}]}' > "$tmp/s.json"
"$dmap" convert "$tmp/s.json" -o "$out/vdb/sphere_float.vdb" >/dev/null
"$dmap" convert "$tmp/s.json" -o "$out/vdb/sphere_half.vdb" --encoding half >/dev/null
# .nvdb with NanoVDB's file codecs (the uncompressed ones come from dmap_fuzz_seeds).
"$dmap" convert "$tmp/s.json" -o "$out/nvdb/sphere_fp8_zip.nvdb" --encoding fp8 --codec zip >/dev/null
"$dmap" convert "$tmp/s.json" -o "$out/nvdb/sphere_float_blosc.nvdb" --encoding float --codec blosc >/dev/null
# OpenVDB's own writer (Debian's pyopenvdb): its default compression, and grids of
# other value types beside a level set (read by OpenVDB's reader only).
/usr/bin/python3 - "$out/vdb/sphere_float.vdb" "$out/vdb/openvdb_multi.vdb" <<'P'
import sys, pyopenvdb as vdb
g = vdb.read(sys.argv[1], 's')
v = vdb.Vec3SGrid(); v.name = 'vel'; v.fill((0, 0, 0), (3, 3, 3), (1, 2, 3))
b = vdb.BoolGrid(); b.name = 'mask'; b.fill((0, 0, 0), (9, 2, 2), True)
f = vdb.FloatGrid(); f.name = 'fog'; f.fill((8, 0, 0), (8, 1, 1), 0.5)
vdb.write(sys.argv[2], grids=[g, v, b, f])
P

# Meshes as text: a tetrahedron per format (binary PLY/STL and OM come from dmap_fuzz_seeds).
cat > "$out/obj/tet.obj" <<'M'
# tetrahedron
v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
vn 0 0 1
vt 0 0
f 1 3 2
f 1 2 4
f 1 4 3
f 2/1/1 3/1/1 4/1/1
M
# A tetrahedron's vertices and faces, the body of the OFF and ASCII PLY seeds.
tet_body='0 0 0
1 0 0
0 1 0
0 0 1
3 0 2 1
3 0 1 3
3 0 3 2
3 1 2 3'
printf 'OFF\n4 4 6\n%s\n' "$tet_body" > "$out/off/tet.off"
printf 'ply\nformat ascii 1.0\ncomment dmap seed\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n%s\n' "$tet_body" > "$out/ply/tet_ascii.ply"
cat > "$out/stl/tet_ascii.stl" <<'M'
solid tet
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 0 1 0
  vertex 1 0 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 0 1
 endloop
endfacet
endsolid tet
M

# Masks: NIfTI-1 (uint8, int16 and float32; .nii and .nii.gz), NRRD attached and
# detached (raw and gzip), raw volumes (the fuzz_raw prefix: dims, type).
python3 - "$out" <<'P'
import gzip, struct, sys, os
out = sys.argv[1]
def nifti(dims, code, bitpix, data, pixdim=(1, 1, 1), sform=True):
    h = bytearray(352)
    struct.pack_into('<i', h, 0, 348)
    struct.pack_into('<8h', h, 40, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
    struct.pack_into('<hh', h, 70, code, bitpix)
    struct.pack_into('<8f', h, 76, 1, pixdim[0], pixdim[1], pixdim[2], 1, 1, 1, 1)
    struct.pack_into('<f', h, 108, 352)                 # vox_offset
    struct.pack_into('<ff', h, 112, 1, 0)               # scl_slope, scl_inter
    struct.pack_into('<hh', h, 252, 1, 1 if sform else 0)  # qform_code, sform_code
    struct.pack_into('<4f', h, 280, pixdim[0], 0, 0, -1)
    struct.pack_into('<4f', h, 296, 0, pixdim[1], 0, -2)
    struct.pack_into('<4f', h, 312, 0, 0, pixdim[2], -3)
    h[344:348] = b'n+1\0'
    return bytes(h) + data
def ball(n, fmt):
    c = (n - 1) / 2
    v = [1 if (x - c) ** 2 + (y - c) ** 2 + (z - c) ** 2 <= (n / 3) ** 2 else 0
         for z in range(n) for y in range(n) for x in range(n)]
    return struct.pack('<%d%s' % (len(v), fmt), *v)
def w(path, data):
    with open(os.path.join(out, path), 'wb') as f: f.write(data)
w('nii/ball_u8.nii', nifti((6, 6, 6), 2, 8, ball(6, 'B')))
w('nii/ball_i16.nii', nifti((5, 5, 5), 4, 16, ball(5, 'h'), pixdim=(0.5, 0.5, 1)))
w('nii/ball_f32_qform.nii', nifti((4, 4, 4), 16, 32, ball(4, 'f'), sform=False))
w('nii_gz/ball_u8.nii.gz', gzip.compress(nifti((6, 6, 6), 2, 8, ball(6, 'B')), mtime=0))
w('nii_gz/ball_f32.nii.gz', gzip.compress(nifti((4, 4, 4), 16, 32, ball(4, 'f')), mtime=0))
head = lambda t, enc, extra='': ('NRRD0004\ntype: %s\ndimension: 3\nsizes: 5 5 5\nspacings: 1 1 2\n'
                                 'encoding: %s\nendian: little\n%s' % (t, enc, extra)).encode()
w('nrrd/ball_u8.nrrd', head('uint8', 'raw') + b'\n' + ball(5, 'B'))
w('nrrd/ball_f32_gz.nrrd', head('float', 'gzip') + b'\n' + gzip.compress(ball(5, 'f'), mtime=0))
w('nrrd/ball_space.nrrd', b'NRRD0005\ntype: uint16\ndimension: 3\nsizes: 4 4 4\nspace: left-posterior-superior\n'
  b'space directions: (1,0,0) (0,1,0) (0,0,1.5)\nspace origin: (1,2,3)\nencoding: raw\nendian: big\n\n'
  + struct.pack('>64H', *struct.unpack('<64B', ball(4, 'B'))))
# detached: header, "\n\n\n", then the data file's bytes (fuzz/fuzz_mask.cpp)
w('nhdr/ball_u8.nhdr', head('uint8', 'raw', 'data file: data.raw\n') + b'\n\n\n' + ball(5, 'B'))
w('nhdr/ball_gz.nhdr', head('short', 'gzip', 'data file: data.raw\n') + b'\n\n\n' + gzip.compress(ball(5, 'h'), mtime=0))
w('raw/ball_u8.raw', struct.pack('<3HB', 5, 5, 5, 0) + ball(5, 'B'))
w('raw/ball_u16.raw', struct.pack('<3HB', 4, 4, 4, 1) + ball(4, 'H'))
w('raw/ball_f32.raw', struct.pack('<3HB', 4, 4, 4, 2) + ball(4, 'f'))
P
echo "make_seeds: $(find "$out" -type f | wc -l) seeds in $out"
