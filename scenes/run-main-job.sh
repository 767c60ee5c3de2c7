#!/usr/bin/env bash
# The main job: every bundled scene converted to .vdb (with its report and
# `dmap info`), then rendered; every animation in scenes/animations/ rendered
# frame by frame in one process. Usage: scenes/run-main-job.sh [BUILD_DIR] [OUT_DIR]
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
# Animations: every frame in one process per scene (docs/batch.md).
mkdir -p "$out/animations"
for scene in "$here"/animations/*.json; do
  name=$(basename "$scene" .json)
  echo "== $name (animation)"
  "$dmap" render "$scene" -o "$out/animations/{name}.{frame:04d}.exr" --report "$out/animations/$name.render.json"
done
echo "main job: outputs in $out"
