#!/usr/bin/env bash
# Side-by-side whole-process benchmark of dmap convert MESH against
# vdb_tool -mesh2ls (Debian libopenvdb-tools): the bunny (3674 triangles, resolution
# 256) and a 1M-triangle displaced torus (tests/bench/make_big_mesh.py), width 3.
# Usage: tests/bench/bench_mesh.sh [DMAP_EXE] [SCRATCH_DIR]   (needs hyperfine)
set -euo pipefail
D=$(realpath "${1:-build/dmap}")
here=$(cd "$(dirname "$0")" && pwd)
dir=${2:-/tmp/dmap_bench_mesh}
mkdir -p "$dir" && cd "$dir"
[ -f torus.ply ] || /usr/bin/python3 "$here/make_big_mesh.py" torus.ply >/dev/null
B="$here/../../scenes/bunny.ply"
hyperfine -N -w 1 -r 5 --export-json bench_bunny.json \
  -n "vdb_tool bunny" "vdb_tool -read $B -mesh2ls voxel=0.0387 width=3 -write vt_b.vdb" \
  -n "dmap bunny" "$D convert $B -o d_b.vdb --voxel-size 0.0387 --quiet" \
  -n "dmap bunny --mesh-engine openvdb" "$D convert $B -o o_b.vdb --voxel-size 0.0387 --mesh-engine openvdb --quiet"
hyperfine -N -w 0 -r 3 --export-json bench_torus.json \
  -n "vdb_tool torus 1M" "vdb_tool -read torus.ply -mesh2ls voxel=0.05 width=3 -write vt_t.vdb" \
  -n "dmap torus 1M" "$D convert torus.ply -o d_t.vdb --voxel-size 0.05 --quiet"
"$D" convert torus.ply -o d_t.vdb --voxel-size 0.05 --quiet --report d_t.json
