#!/usr/bin/env bash
# Benchmark (not a test): cost of an analytic narrow band grows with the surface
# area. Doubling a sphere's radius in voxels should multiply active voxels and
# time by about 4 (area), not 8 (volume). Usage: tests/bench/bench_scaling.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
dmap=$(cd "$build" && pwd)/dmap
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
for r in 64 128 256 512; do
  echo "{\"objects\": [{\"source\": {\"sphere\": {\"radius\": $r}}}]}" > r$r.json
  "$dmap" convert r$r.json -o r$r.vdb --report r$r.report.json --quiet
  python3 - "$r" r$r.report.json <<'PY'
import json, sys
r, rep = sys.argv[1], json.load(open(sys.argv[2]))
g = rep["grids"][0]
print(f"radius {r:>4} voxels: {g['active_voxels']:>10} active voxels, distance stage {g['stages']['distance']:.4f} s")
PY
done
hyperfine --warmup 1 --runs 5 -N --export-markdown scaling.md \
  "$dmap convert r128.json -o r128.vdb --quiet" "$dmap convert r256.json -o r256.vdb --quiet" \
  "$dmap convert r512.json -o r512.vdb --quiet" >/dev/null
cat scaling.md
