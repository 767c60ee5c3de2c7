#!/usr/bin/env bash
# A real single-node Slurm, started here and stopped at the end whatever happens:
# munged, slurmctld and slurmd under a temporary folder (one node: this machine,
# proctrack/linuxproc, no cgroups). A 16-frame orbit goes in as
# `sbatch --array=0-3 --wait scenes/slurm/render-array.sbatch`; then every frame
# must exist exactly once and equal the single-process render of that frame
# value for value. Gives up after DMAP_SLURM_TIMEOUT seconds (default 240).
# Usage: tests/slurm_array_test.sh DMAP_EXE. Exit 77 (skipped) without Slurm or root.
set -euo pipefail
dmap=$(readlink -f "$1")
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
limit=${DMAP_SLURM_TIMEOUT:-240}
for b in munged slurmctld slurmd sbatch sinfo scontrol; do
  if ! command -v "$b" >/dev/null; then
    echo "skipped: $b is not installed (Debian packages slurmctld slurmd slurm-client munge)"
    exit 77
  fi
done
if [ "$(id -u)" -ne 0 ]; then echo "skipped: slurmd must run as root here"; exit 77; fi

work=$(mktemp -d /tmp/dmap_slurm.XXXXXX)
chmod 700 "$work"
pids=()
cleanup() {
  set +e
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  for _ in 1 2 3 4 5 6 7 8 9 10; do
    alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive = 0 ] && break
    sleep 0.3
  done
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  rm -rf "$work"
}
trap cleanup EXIT
deadline=$((SECONDS + limit))
fail() {
  echo "slurm test: $*" >&2
  for f in "$work"/*.log; do [ -f "$f" ] && { echo "--- $f" >&2; tail -20 "$f" >&2; }; done
  exit 1
}

# munge: a fresh key and socket of our own.
dd if=/dev/urandom of="$work/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge.key"
munged --foreground --force --key-file="$work/munge.key" --socket="$work/munge.sock" \
  --pid-file="$work/munged.pid" --log-file="$work/munged.log" --seed-file="$work/munged.seed" \
  > "$work/munged.out.log" 2>&1 &
pids+=($!)

# Ports of our own, so a Slurm already on this machine is not disturbed.
port=$((20000 + $$ % 20000))
cpus=$(nproc)
mkdir -p "$work/state" "$work/spool" "$work/out"
cat > "$work/slurm.conf" <<EOF
ClusterName=dmapci
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$work/munge.sock
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
NodeName=dmapnode NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=ci Nodes=dmapnode Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf
for _ in $(seq 50); do [ -S "$work/munge.sock" ] && break; sleep 0.1; done
[ -S "$work/munge.sock" ] || fail "munged did not start"
slurmctld -D -i -f "$SLURM_CONF" > "$work/slurmctld.out.log" 2>&1 &
pids+=($!)
slurmd -D -N dmapnode -f "$SLURM_CONF" > "$work/slurmd.out.log" 2>&1 &
pids+=($!)
until [ "$(sinfo -h -n dmapnode -o %t 2>/dev/null)" = "idle" ]; do
  [ $SECONDS -lt $deadline ] || fail "the node did not become idle in ${limit} s"
  sleep 0.5
done

# The job array, and the same frames in one process.
cat > "$work/orbit.json" <<'EOF'
{"frames": {"start": 1, "end": 16},
 "camera": {"fov": 40, "orbit": {"center": [0, 0, 0], "axis": [0, 1, 0], "radius": 4, "elevation_deg": 20}},
 "image": {"width": 96, "height": 64},
 "objects": [{"name": "ring", "voxel_size": 0.04,
              "source": {"torus": {"center": [0, 0, 0], "major_radius": 1, "minor_radius": 0.35}}}]}
EOF
cd "$work"
export DMAP=$dmap
left=$((deadline - SECONDS))
[ $left -gt 5 ] || fail "no time left for the job"
if ! timeout "$left" sbatch --wait --quiet --array=0-3 --chdir="$work" --output="$work/task.%a.log" \
     "$root/scenes/slurm/render-array.sbatch" "$work/orbit.json" "$work/out/ring.{frame:02d}.exr"; then
  fail "sbatch --wait failed or timed out"
fi
"$dmap" render "$work/orbit.json" -o "$work/one.{frame:02d}.exr" --quiet

n=$(ls "$work"/out/ring.*.exr | wc -l)
[ "$n" = 16 ] || fail "$n frames in out/, expected 16"
/usr/bin/python3 - "$work" <<'PY' || fail "the shards' reports do not cover frames 1..16 once each"
import glob, json, sys
frames = [f["frame"] for r in glob.glob(sys.argv[1] + "/out/report.*.json") for f in json.load(open(r))["frames"]]
assert sorted(frames) == list(range(1, 17)), sorted(frames)
assert len(glob.glob(sys.argv[1] + "/out/report.*.json")) == 4
PY
for f in $(seq -w 1 16); do
  /usr/bin/python3 "$here/bench/same_output.py" "$work/out/ring.$f.exr" "$work/one.$f.exr" >/dev/null ||
    fail "frame $f of the job array differs from the single-process render"
done
echo "slurm test: 16 frames from a 4-task job array, each equal to the single-process render"

# A folder of assets converted on a 3-task array: five shapes, each converted once,
# each file equal to the single-process conversion of that input.
mkdir -p "$work/assets" "$work/grids"
for n in 1 2 3 4 5; do
  printf '{"objects": [{"name": "s%s", "voxel_size": 0.1, "source": {"sphere": {"center": [0, %s, 0], "radius": 0.%s}}}]}' \
    "$n" "$n" "$((n + 3))" > "$work/assets/shape$n.json"
done
left=$((deadline - SECONDS))
[ $left -gt 5 ] || fail "no time left for the convert job"
if ! timeout "$left" sbatch --wait --quiet --array=0-2 --chdir="$work" --output="$work/ctask.%a.log" \
     "$root/scenes/slurm/convert-array.sbatch" "$work/grids/{name}.vdb" "$work"/assets/shape*.json -- --half-width 2; then
  fail "sbatch --wait (convert) failed or timed out"
fi
n=$(ls "$work"/grids/shape*.vdb | wc -l)
[ "$n" = 5 ] || fail "$n grids in grids/, expected 5"
/usr/bin/python3 - "$work" <<'PY' || fail "the convert shards' reports do not cover the five inputs once each"
import glob, json, sys
jobs = [j["input"] for r in glob.glob(sys.argv[1] + "/grids/report.*.json") for j in json.load(open(r))["jobs"]]
assert sorted(jobs) == sorted(glob.glob(sys.argv[1] + "/assets/shape*.json")), jobs
PY
for n in 1 2 3 4 5; do
  "$dmap" convert "$work/assets/shape$n.json" -o "$work/one$n.vdb" --half-width 2 --quiet
  /usr/bin/python3 - "$work/grids/shape$n.vdb" "$work/one$n.vdb" <<'PY' || fail "grid $n of the convert array differs from the single-process conversion"
import sys, pyopenvdb as vdb
a, b = vdb.readAll(sys.argv[1])[0][0], vdb.readAll(sys.argv[2])[0][0]
assert a.name == b.name and a.activeVoxelCount() == b.activeVoxelCount() > 0
ca, cb = a.getConstAccessor(), b.getConstAccessor()
for it in a.citerOnValues():
    assert cb.probeValue(it.min) == (it.value, True), it.min
PY
done
echo "slurm test: 5 assets from a 3-task convert array, each equal to the single-process conversion"
