#!/usr/bin/env bash
# The scaling study (docs/performance.md, "From 1e5 to 1e9 active voxels"): spheres of
# radius R voxels, half-width 3, from about 1e5 to 7e8 active voxels (R=3600, 9.8e8, with
# DMAP_SCALE_BILLION=1: ~5 GB of disk per file, ~12 GB of memory). Per radius, side by
# side on the same machine in one run:
#   convert: dmap convert (float .vdb) and vdb_tool -sphere (the peer), seconds and peak RSS;
#   files:   bytes per active voxel of float .vdb, half .vdb, fp8 .nvdb (blosc, the default);
#   render:  dmap render and vdb_render of dmap's .vdb, 1920x1080, the same view
#            (eye at 3.33 R on +z, looking at the centre), seconds and peak RSS.
# Writes OUT/scale.csv and OUT/scale.png (matplotlib). Usage:
#   tests/bench/bench_scale.sh [DMAP] [OUT_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
dmap=$(realpath "${1:-$root/build/dmap}")
out=$(realpath -m "${2:-/tmp/dmap_scale}")
mkdir -p "$out"
work=$(mktemp -d /tmp/dmap_scale_work.XXXXXX)
trap 'rm -rf "$work"' EXIT
radii="15 50 150 500 1500 2500"
[ "${DMAP_SCALE_BILLION:-0}" = 1 ] && radii="$radii 3600"
measure() { # LABEL CMD...: appends "seconds peak_kb" of the command to $work/m
  /usr/bin/time -f "%e %M" -o "$work/t" "$@" >/dev/null 2>"$work/err" || { cat "$work/err" >&2; exit 1; }
  cat "$work/t"
}
echo "radius,active_voxels,dmap_convert_s,dmap_convert_kb,vdb_tool_convert_s,vdb_tool_convert_kb,vdb_bytes_per_voxel,half_vdb_bytes_per_voxel,fp8_nvdb_bytes_per_voxel,dmap_render_s,dmap_render_kb,vdb_render_s,vdb_render_kb,dmap_render_stage_s,leaves_decoded,leaves" > "$out/scale.csv"
for r in $radii; do
  printf '{"objects": [{"name": "s", "source": {"sphere": {"center": [0, 0, 0], "radius": %s}}, "voxel_size": 1}]}' "$r" > "$work/s.json"
  read -r dc dck < <(measure "$dmap" convert "$work/s.json" -o "$work/s.vdb" --report "$work/c.json" --quiet)
  read -r vc vck < <(measure vdb_tool -sphere voxel=1 radius="$r" width=3 -write "$work/v.vdb")
  rm -f "$work/v.vdb"
  "$dmap" convert "$work/s.json" -o "$work/h.vdb" --encoding half --report "$work/h.json" --quiet
  rm -f "$work/h.vdb"
  "$dmap" convert "$work/s.json" -o "$work/q.nvdb" --encoding fp8 --report "$work/q.json" --quiet
  rm -f "$work/q.nvdb"
  eye=$(python3 -c "print(3.33 * $r)")
  read -r dr drk < <(measure "$dmap" render "$work/s.vdb" -o "$work/d.exr" --eye 0,0,"$eye" --look-at 0,0,0 --fov 44.8 \
                       --res 1920x1080 --quiet --report "$work/r.json")
  read -r vr vrk < <(measure vdb_render "$work/s.vdb" "$work/v.exr" -translate 0,0,"$eye" -lookat 0,0,0 -res 1920x1080)
  rm -f "$work/s.vdb"
  /usr/bin/python3 - "$work" "$r" "$dc" "$dck" "$vc" "$vck" "$dr" "$drk" "$vr" "$vrk" >> "$out/scale.csv" <<'P'
import json, sys
w = sys.argv[1]
c, h, q, r = (json.load(open(w + "/" + n)) for n in ("c.json", "h.json", "q.json", "r.json"))
built = r.get("work", {}).get("built", {})
skipped = r.get("work", {}).get("skipped", {})
decoded = built.get("leaves_decoded", "")
print(",".join(str(x) for x in [sys.argv[2], c["grids"][0]["active_voxels"], *sys.argv[3:7],
      round(c["file_bytes_per_active_voxel"], 3), round(h["file_bytes_per_active_voxel"], 3),
      round(q["file_bytes_per_active_voxel"], 3), *sys.argv[7:11], round(r["render_seconds"], 3), decoded,
      skipped.get("leaves", "").split(" of ")[-1].split(" ")[0] if "leaves" in skipped else decoded]))
P
  tail -1 "$out/scale.csv"
done
/usr/bin/python3 "$here/plot_scale.py" "$out/scale.csv" "$out/scale.png"
