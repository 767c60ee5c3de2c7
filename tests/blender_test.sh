#!/usr/bin/env bash
# Blender as a consumer of dmap's files (docs/blender.md), headless, no GPU.
#   1. dmap converts an off-centre sphere (radius 20 voxels) to ball.vdb and renders a
#      sphere-and-box scene to shot.exr with every AOV;
#   2. Blender (tests/blender_check.py) imports the .vdb as a Volume, meshes it with a
#      Volume to Mesh modifier (threshold 0, Grid, adaptivity 0), renders it with
#      Cycles, loads the EXR in the compositor and imports an OBJ with its defaults;
#   3. /usr/bin/python3 (tests/blender_measure.py) measures Blender's vertices against
#      the exact sphere and dmap's grid, against OpenVDB's own meshers (pyopenvdb,
#      vdb_tool), and the compositor's pixels against the EXR (oiiotool);
#   4. oiiotool --info lists the EXR's channels and camera matrices;
#   5. Blender aborts on a truncated .vdb (why dmap's writes are atomic).
# Usage: tests/blender_test.sh DMAP_EXE. Exit 77 (skipped) without blender, 1 on a
# failure, 0 when every check passed. Prints the measured figures.
set -euo pipefail
dmap=$(readlink -f "$1")
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
if ! command -v blender >/dev/null; then
  echo "skipped: blender is not installed (Debian package blender)"
  exit 77
fi
for b in oiiotool vdb_tool; do
  command -v "$b" >/dev/null || { echo "blender test: $b is missing (openimageio-tools, libopenvdb-tools)" >&2; exit 1; }
done
work=$(mktemp -d /tmp/dmap_blender.XXXXXX)
trap 'rm -rf "$work"' EXIT
fail() { echo "blender test: $*" >&2; exit 1; }
export BLENDER_USER_CONFIG="$work/config" BLENDER_USER_SCRIPTS="$work/scripts"

# 1. dmap's outputs. Radius 10 at voxel 0.5: 20 voxels, centre off the lattice.
cat >"$work/ball.json" <<'EOF'
{ "objects": [ { "name": "ball", "voxel_size": 0.5, "half_width": 3,
                 "source": { "sphere": { "center": [3.3, -1.7, 2.15], "radius": 10 } } } ] }
EOF
cat >"$work/shot.json" <<'EOF'
{ "objects": [
    { "name": "ball", "voxel_size": 0.5, "source": { "sphere": { "center": [3.3, -1.7, 2.15], "radius": 10 } } },
    { "name": "box", "voxel_size": 0.5,
      "source": { "box": { "center": [22, 0, 0], "size": 12, "rotation_deg": [30, 40, 0] } } } ],
  "image": { "width": 160, "height": 120 } }
EOF
"$dmap" convert "$work/ball.json" -o "$work/ball.vdb" --quiet
"$dmap" render "$work/shot.json" -o "$work/shot.exr" --aov depth,normal,error,irregular --quiet
# A grid named "density" (which dmap refuses to write): what Blender does with it.
/usr/bin/python3 - "$work" <<'EOF'
import sys, pyopenvdb as vdb
g = vdb.readAll(sys.argv[1] + "/ball.vdb")[0][0]
g.name = "density"
vdb.write(sys.argv[1] + "/density.vdb", grids=[g])
EOF
vdb_tool -quiet -read "$work/ball.vdb" -ls2mesh adapt=0 -write "$work/vdb_tool.obj" >/dev/null 2>&1 ||
  vdb_tool -read "$work/ball.vdb" -ls2mesh adapt=0 -write "$work/vdb_tool.obj" >/dev/null

# The axes: Blender's OBJ importer turns Y-up files to Z-up. cube_y.vdb is dmap's
# default conversion, cube_z.vdb the `--up-axis z` one meant to line up with the
# imported OBJ, cube_rotated.vdb the default conversion of a copy of the OBJ rotated
# (x, y, z) -> (x, -z, y) here: what --up-axis z is specified to write.
cp "$root/scenes/fig4_polygon_cube.obj" "$work/cube.obj"
"$dmap" convert "$work/cube.obj" -o "$work/cube_y.vdb" --voxel-size 1 --quiet
"$dmap" convert --help | grep -q -- "--up-axis" || fail "dmap convert has no --up-axis"
"$dmap" convert "$work/cube.obj" -o "$work/cube_z.vdb" --voxel-size 1 --up-axis z --quiet
/usr/bin/python3 - "$work/cube.obj" "$work/cube_rotated.obj" <<'EOF'
import sys
with open(sys.argv[1]) as f, open(sys.argv[2], "w") as out:
    for line in f:
        if line.startswith("v "):
            x, y, z = (float(v) for v in line.split()[1:4])
            line = "v %.17g %.17g %.17g\n" % (x, -z, y)
        out.write(line)
EOF
"$dmap" convert "$work/cube_rotated.obj" -o "$work/cube_rotated.vdb" --voxel-size 1 --quiet

# 2. Blender.
start=$SECONDS
run_blender() {
  local log=$1; shift
  if ! blender -b --factory-startup --python-exit-code 1 --python "$here/blender_check.py" -- "$@" >"$log" 2>&1; then
    cat "$log"
    fail "blender_check.py failed ($*)"
  fi
  grep '^blender_check:' "$log" || true
}
run_blender "$work/blender1.log" --vdb "$work/ball.vdb" --grid ball \
  --mesh-out "$work/blender_verts.npy" --corrected-out "$work/blender_moved.npy" \
  --default-threshold-out "$work/blender_default_threshold.npy" \
  --volume-out "$work/volume.json" --renders --density-vdb "$work/density.vdb" \
  --exr "$work/shot.exr" --exr-out "$work/channels.json" --exr-pixels "$work/pixels.npz" \
  --obj "$work/cube.obj" --obj-out "$work/cube_obj.npz"
# docs/conventions.md: why dmap's writes are atomic. Blender 3.4 aborts on a .vdb
# cut short (an uncaught openvdb::KeyError while importing it).
head -c 20000 "$work/ball.vdb" >"$work/truncated.vdb"
set +e
(ulimit -c 0; cd "$work" && blender -b --factory-startup --python-exit-code 1 --python "$here/blender_check.py" -- \
  --vdb "$work/truncated.vdb" --grid ball --mesh-out "$work/truncated.npy") >"$work/blender3.log" 2>&1
rc=$?
set -e
grep -q "terminate called after throwing" "$work/blender3.log" && [ $rc -eq 134 ] ||
  { cat "$work/blender3.log"; fail "a truncated .vdb no longer aborts Blender (exit $rc): update docs/conventions.md"; }
echo "blender: a truncated .vdb (20000 of $(stat -c %s "$work/ball.vdb") bytes) aborts it: exit $rc," \
  "$(grep -o "what():.*" "$work/blender3.log" | head -1)"
echo "blender: $((SECONDS - start)) s for the two runs"

# 3. The measurements.
/usr/bin/python3 "$here/blender_measure.py" "$work" || fail "measurements failed"

# 4. oiiotool: N.X etc. are layer.channel names; the camera attributes are matrices.
info=$(oiiotool --info -v "$work/shot.exr")
xml=$(oiiotool --info:format=xml -v "$work/shot.exr")
echo "$info" | grep "channel list"
for c in "R (half)" "A (half)" "Z (float)" "N.X (float)" "N.Y (float)" "N.Z (float)" "dmap_error.V (float)" "dmap_irregular.V (half)"; do
  echo "$info" | grep "channel list" | grep -qF "$c" || fail "oiiotool: no channel $c"
done
for m in worldToCamera worldToNDC; do
  echo "$xml" | grep -q "<attrib name=\"$m\" type=\"matrix\">" || fail "oiiotool: $m is not a matrix attribute"
  echo "$info" | grep -q "^ *$m: " || fail "oiiotool --info -v does not list $m"
  echo "oiiotool: $m is a matrix: $(echo "$xml" | grep -o "<attrib name=\"$m\"[^>]*>[^<]*" | sed 's/.*>//')"
done
echo "blender test: ok"
