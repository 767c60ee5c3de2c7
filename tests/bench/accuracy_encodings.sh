#!/usr/bin/env bash
# Accuracy table (not a test): measured error of every encoding on the paper's
# analytic scenes, from dmap convert's reports. Usage: tests/bench/accuracy_encodings.sh BUILD_DIR
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dmap=$(cd "${1:-build}" && pwd)/dmap
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "| scene | object | active voxels | float max / mean | half max / mean | fp16 max / mean | fp8 max / mean |"
echo "|---|---|---|---|---|---|---|"
for scene in "$here"/../../scenes/fig1*.json "$here"/../../scenes/fig3*.json "$here"/../../scenes/fig4_cube.json "$here"/../../scenes/fig4_tetrahedron.json; do
  name=$(basename "$scene" .json)
  row=""
  for enc in float:vdb half:vdb fp16:nvdb fp8:nvdb; do
    e=${enc%%:*}; ext=${enc##*:}
    "$dmap" convert "$scene" -o "$work/$name.$e.$ext" --encoding "$e" --report "$work/$name.$e.json" --quiet
  done
  /usr/bin/python3 - "$work" "$name" <<'PY'
import json, sys
work, name = sys.argv[1], sys.argv[2]
cells = []
for e in ("float", "half", "fp16", "fp8"):
    g = json.load(open(f"{work}/{name}.{e}.json"))["grids"][0]
    err = g["error"]
    cells.append(f"{err['max_abs_voxels']:.2e} / {err['mean_abs_voxels']:.2e}")
g = json.load(open(f"{work}/{name}.float.json"))["grids"][0]
print(f"| {name} | {g['name']} | {g['active_voxels']} | " + " | ".join(cells) + " |")
PY
done
