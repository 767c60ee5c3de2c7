#!/usr/bin/env bash
# A Slurm job array that renders a scene's frames with dmap: every array task
# renders its shard of the frame list (--shard slurm), so the tasks together
# render every frame exactly once, whatever the array's size. Resubmitting after
# a failure or a cancelled task renders only the frames still missing
# (--skip-existing); finished frames are never rewritten.
#
#   sbatch --array=0-7 scenes/slurm/render-array.sbatch SCENE.json OUT_PATTERN [dmap render flags...]
#   sbatch --array=0-7 scenes/slurm/render-array.sbatch scenes/orbit.json 'frames/{name}.{frame:04d}.exr'
#
# DMAP (environment) names the program; default: dmap on PATH. Each task writes
# its batch report next to the frames: {pattern folder}/report.<task>.json.
#SBATCH --job-name=dmap-render
#SBATCH --output=dmap-render.%A_%a.log
#SBATCH --ntasks=1
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-N $0 SCENE OUT_PATTERN [dmap render flags...]" >&2
  exit 1
fi
scene=$1
pattern=$2
shift 2
dmap=${DMAP:-dmap}
threads=${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-0}}
threadFlag=()
if [ "$threads" -gt 0 ]; then threadFlag=(--threads "$threads"); fi
outdir=$(dirname "$pattern")
mkdir -p "$outdir"
exec "$dmap" "${threadFlag[@]}" render "$scene" -o "$pattern" --shard slurm --skip-existing \
  --report "$outdir/report.${SLURM_ARRAY_TASK_ID:-0}.json" "$@"
