#!/usr/bin/env bash
# Benchmark (not a test): dmap convert vs vdb_tool -sphere, the same sphere
# (radius 1, dim 512 -> voxel size 1/253, half-width 3), whole-process time incl.
# the write, side by side with hyperfine. Usage: tests/bench/bench_convert_sphere.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
dmap=$(cd "$build" && pwd)/dmap
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
# vdb_tool's dim=512 spans the sphere plus its band: voxel = 2 r / (dim - 2 width) = 1/253.
cat > sphere.json <<'JSON'
{ "objects": [ { "name": "sphere", "voxel_size": 0.003952569328248501, "half_width": 3,
                 "source": { "sphere": { "center": [0, 0, 0], "radius": 1 } } } ] }
JSON
vdb_tool -sphere dim=512 radius=1 width=3 -write peer.vdb >/dev/null
"$dmap" convert sphere.json -o ours.vdb --quiet
echo "active voxels: vdb_tool $(vdb_print peer.vdb | grep -o '[0-9,]* active' | head -1), dmap $("$dmap" info ours.vdb --json | grep -o '"active_voxels": [0-9]*')"
hyperfine --warmup 2 --runs ${RUNS:-10} --export-markdown bench.md \
  -n "vdb_tool -sphere" "vdb_tool -sphere dim=512 radius=1 width=3 -write peer.vdb" \
  -n "dmap convert" "$dmap convert sphere.json -o ours.vdb --quiet"
cat bench.md
for threads in 1 2; do
  echo "threads=$threads:"
  hyperfine --warmup 1 --runs 5 -N "$dmap --threads $threads convert sphere.json -o ours.vdb --quiet" 2>/dev/null | grep -E "Time"
done
