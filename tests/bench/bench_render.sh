#!/usr/bin/env bash
# Side-by-side whole-process benchmark of dmap render against vdb_render (Debian
# libopenvdb-tools): same .vdb files, 1920x1080, 1 sample, the same view.
# Usage: tests/bench/bench_render.sh [DMAP_EXE] [SCRATCH_DIR]   (needs hyperfine)
set -euo pipefail
D=$(realpath "${1:-build/dmap}")
dir=${2:-/tmp/dmap_bench_render}
mkdir -p "$dir" && cd "$dir"
[ -f s.vdb ] || vdb_tool -sphere dim=512 radius=1 -write s.vdb >/dev/null
[ -f c.vdb ] || vdb_tool -platonic faces=6 dim=512 -write c.vdb >/dev/null
for g in s c; do
  for e in float fp8; do [ -f ${g}_$e.nvdb ] || "$D" convert $g.vdb -o ${g}_$e.nvdb --encoding $e --quiet; done
done
V="-translate 1.5,1.5,2.5 -lookat 0,0,0 -res 1920x1080"
M="--eye 1.5,1.5,2.5 --look-at 0,0,0 --fov 44.8 --res 1920x1080 --quiet"
hyperfine -N -w 1 -r 3 --export-json bench_render.json \
  -n "vdb_render sphere" "vdb_render s.vdb vr_s.exr $V" \
  -n "dmap sphere .vdb" "$D render s.vdb -o d_s.exr $M" \
  -n "dmap sphere float .nvdb" "$D render s_float.nvdb -o d_sf.exr $M" \
  -n "dmap sphere fp8 .nvdb" "$D render s_fp8.nvdb -o d_s8.exr $M" \
  -n "vdb_render cube" "vdb_render c.vdb vr_c.exr $V" \
  -n "dmap cube .vdb" "$D render c.vdb -o d_c.exr $M" \
  -n "dmap cube float .nvdb" "$D render c_float.nvdb -o d_cf.exr $M" \
  -n "dmap cube fp8 .nvdb" "$D render c_fp8.nvdb -o d_c8.exr $M"
