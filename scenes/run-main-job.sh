#!/usr/bin/env bash
# The main job: every bundled scene converted to .vdb (with its report and
# `dmap info`), then rendered. Usage: scenes/run-main-job.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../build}
out=${2:-$here/../out}
dmap="$build/dmap"
mkdir -p "$out"
# The bunny PLY is committed (70 KB); regenerate it from npm if it is missing.
[ -f "$here/bunny.ply" ] || /usr/bin/python3 "$here/../tests/make_bunny.py" "$here/bunny.ply"
for scene in "$here"/*.json; do
  name=$(basename "$scene" .json)
  echo "== $name"
  "$dmap" convert "$scene" -o "$out/$name.vdb" --report "$out/$name.convert.json"
  "$dmap" info "$out/$name.vdb"
  "$dmap" render "$scene" -o "$out/$name.exr" --png "$out/$name.png" --report "$out/$name.render.json"
done
echo "main job: outputs in $out"
