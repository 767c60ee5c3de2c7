#!/usr/bin/env bash
# Benchmark (not a test): batch rendering of a 120-frame 1920x1080 orbit of the
# benchmark sphere (.vdb, vdb_tool -sphere dim=512 radius=1), 1 sample.
#  1. dmap, all 120 frames in one process (/usr/bin/time: wall, peak memory);
#  2. dmap, one process per frame (`dmap render s.vdb` with the same 120
#     cameras as flags: the direct reader, the fastest single-frame path);
#  3. vdb_render, one process per frame with the same cameras (-translate
#     -lookat -up; its default lens is dmap's --fov 44.8), on every 10th frame
#     (12 frames), as per-frame time;
#  4. peak memory of one process for 12 and for 120 frames.
# Usage: tests/bench/bench_batch.sh [DMAP_EXE] [SCRATCH_DIR]
set -euo pipefail
D=$(realpath "${1:-build/dmap}")
dir=${2:-/tmp/dmap_bench_batch}
mkdir -p "$dir" && cd "$dir"
[ -f s.vdb ] || vdb_tool -sphere dim=512 radius=1 -write s.vdb >/dev/null
cat > orbit.json <<'EOF'
{"frames": {"start": 1, "end": 120},
 "camera": {"fov": 44.8, "orbit": {"center": [0, 0, 0], "axis": [0, 1, 0], "radius": 3.2, "elevation_deg": 25}},
 "image": {"width": 1920, "height": 1080},
 "objects": [{"name": "sphere", "source": {"vdb": {"path": "s.vdb"}}}]}
EOF
rm -rf one many vr && mkdir -p one many vr
# The cameras, as dmap places them (its report), for the per-frame runs.
/usr/bin/time -f "%e s wall, %M KB peak" -o one.time "$D" render orbit.json -o 'one/{frame:04d}.exr' --quiet --report one.json
python3 - <<'PY' > cameras.txt
import json, re
for f in json.load(open("one.json"))["frames"]:
    m = re.search(r"eye=(\S+) look_at=(\S+) up=(\S+)", f["camera"])
    print(f["frame"], *m.groups())
PY
t0=$(date +%s.%N)
while read -r f eye look up; do
  "$D" render s.vdb -o "many/$f.exr" --eye "$eye" --look-at "$look" --up "$up" --fov 44.8 --res 1920x1080 --quiet
done < cameras.txt
t1=$(date +%s.%N)
while read -r f eye look up; do
  [ $((f % 10)) = 0 ] || continue
  vdb_render s.vdb "vr/$f.exr" -translate "$eye" -lookat "$look" -up "$up" -res 1920x1080 >/dev/null
done < cameras.txt
t2=$(date +%s.%N)
/usr/bin/time -f "%e s wall, %M KB peak" -o twelve.time "$D" render orbit.json -o 'one/{frame:04d}.exr' --frames 1-12 --quiet
python3 - "$t0" "$t1" "$t2" <<'PY'
import json, sys
t0, t1, t2 = map(float, sys.argv[1:])
r = json.load(open("one.json"))
one = r["totals"]["seconds"]
t = r["totals"]
print("dmap one process, 120 frames: %.2f s (%s); prepare %.3f s, render %.2f s, write %.2f s; %.4f s per frame"
      % (one, open("one.time").read().strip(), t["prepare_seconds"], t["render_seconds"], t["write_seconds"], one / 120))
print("dmap 12 frames, one process: %s" % open("twelve.time").read().strip())
print("dmap 120 processes: %.2f s, %.4f s per frame; one process is %.2fx faster" % (t1 - t0, (t1 - t0) / 120, (t1 - t0) / one))
vr = (t2 - t1) / 12
print("vdb_render, one process per frame: %.3f s per frame (12 frames); dmap's batch is %.1fx faster per frame"
      % (vr, vr / (one / 120)))
PY
