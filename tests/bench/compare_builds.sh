#!/usr/bin/env bash
# Do two dmap builds write the same files? Runs the same commands with each:
# every bundled scene converted (.vdb) and rendered (EXR, PNG); the benchmark
# sphere and cube (vdb_tool, 512^3) rendered from .vdb, float .nvdb and fp8
# .nvdb at 1920x1080; mesh and mask grids as the test suite builds them; then
# compares every output byte for byte (tests/bench/same_output.py: less the .vdb
# UUID and the EXR render time). Prints one line per file and a summary.
# Usage: tests/bench/compare_builds.sh OLD_DMAP NEW_DMAP [SCRATCH_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
scenes=$(cd "$here/../../scenes" && pwd)
old=$(realpath "$1") new=$(realpath "$2")
dir=${3:-/tmp/dmap_compare_builds}
mkdir -p "$dir/old" "$dir/new" "$dir/in"
cd "$dir/in"
[ -f s.vdb ] || vdb_tool -sphere dim=512 radius=1 -write s.vdb >/dev/null
[ -f c.vdb ] || vdb_tool -platonic faces=6 dim=512 -write c.vdb >/dev/null
aal=/usr/share/mricron/templates/aal.nii.gz
nib=/usr/lib/python3/dist-packages/nibabel/tests/data/standard.nii.gz
view="--eye 1.5,1.5,2.5 --look-at 0,0,0 --fov 44.8 --res 1920x1080 --quiet"

run_all() { # $1 = dmap, $2 = output folder
  local d=$1 o=$2 name
  for scene in "$scenes"/*.json; do
    name=$(basename "$scene" .json)
    "$d" convert "$scene" -o "$o/$name.vdb" --quiet
    "$d" render "$scene" -o "$o/$name.exr" --png "$o/$name.png" --quiet
  done
  for g in s c; do
    "$d" render $g.vdb -o "$o/bench_$g.exr" $view
    "$d" render $g.vdb -o "$o/bench_${g}_aov.exr" $view --float --aov depth,normal,error,irregular
    for e in float fp8; do
      "$d" convert $g.vdb -o "$o/${g}_$e.nvdb" --encoding $e --quiet
      "$d" render "$o/${g}_$e.nvdb" -o "$o/bench_${g}_$e.exr" $view
    done
  done
  "$d" convert "$scenes/bunny.ply" -o "$o/bunny_auto.vdb" --resolution 128 --quiet
  "$d" convert "$scenes/bunny.ply" -o "$o/bunny_winding.vdb" --resolution 96 --sign winding --quiet
  "$d" convert "$scenes/bunny.ply" -o "$o/bunny_openvdb.vdb" --resolution 96 --mesh-engine openvdb --quiet
  "$d" convert "$scenes/fig4_polygon_tetrahedron.obj" -o "$o/tet.vdb" --voxel-size 1 --quiet
  if [ -f "$aal" ]; then
    "$d" convert "$aal" -o "$o/aal_37.vdb" --label 37 --quiet
    for m in cesn-paper naive gaussian edt; do "$d" convert "$aal" -o "$o/aal_37_$m.vdb" --label 37 --method $m --quiet; done
  fi
  [ -f "$nib" ] && "$d" convert "$nib" -o "$o/nibabel.vdb" --quiet
  return 0
}

run_all "$old" "$dir/old"
run_all "$new" "$dir/new"
same=0 differ=0
for f in "$dir"/old/*; do
  n=$(basename "$f")
  if [ -f "$dir/new/$n" ] && /usr/bin/python3 "$here/same_output.py" "$f" "$dir/new/$n"; then
    same=$((same + 1)); echo "same    $n"
  else
    differ=$((differ + 1)); echo "DIFFERS $n"
  fi
done
echo "compare_builds: $same files the same, $differ differ"
[ "$differ" -eq 0 ]
