#!/usr/bin/env bash
# File bytes per active voxel of each encoding and .nvdb codec, and the write stage's
# time, on the R=1000 sphere (75 M active voxels) and the bundled bunny.
# Usage: tests/bench/bench_codecs.sh [DMAP] (prints a Markdown table)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
dmap=$(realpath "${1:-$root/build/dmap}")
dir=$(mktemp -d /tmp/dmap_codecs.XXXXXX)
trap 'rm -rf "$dir"' EXIT
printf '%s' '{"objects": [{"name": "s", "source": {"sphere": {"center": [0, 0, 0], "radius": 1000}}, "voxel_size": 1}]}' > "$dir/r1000.json"
echo "| input | encoding | file | codec | bytes / active voxel | write stage | max error (voxels) |"
echo "|---|---|---|---|---|---|---|"
for input in "$dir/r1000.json" "$root/scenes/bunny.json"; do
  for run in "float vdb -" "half vdb -" "float nvdb none" "float nvdb blosc" "fp16 nvdb none" "fp16 nvdb blosc" \
             "fp8 nvdb none" "fp8 nvdb zip" "fp8 nvdb blosc"; do
    set -- $run
    enc=$1 ext=$2 codec=$3
    flags=(--encoding "$enc")
    [ "$codec" != - ] && flags+=(--codec "$codec")
    "$dmap" convert "$input" -o "$dir/out.$ext" "${flags[@]}" --report "$dir/r.json" --quiet
    /usr/bin/python3 - "$dir/r.json" "$(basename "$input" .json)" "$enc" "$ext" "$codec" <<'P'
import json, sys
r = json.load(open(sys.argv[1]))
err = r["grids"][0]["error"]
print("| %s | %s | .%s | %s | %.3f | %.2f s | %s |" % (sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5],
      r["file_bytes_per_active_voxel"], r["stages"]["write"], "%.2e" % err["max_abs_voxels"] if err else "-"))
P
    rm -f "$dir/out.$ext"
  done
done
