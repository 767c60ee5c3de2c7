#!/usr/bin/env bash
# A Slurm job array that converts a folder of assets with dmap: every array task
# converts its shard of the inputs (--shard slurm), so the tasks together convert
# every input exactly once, whatever the array's size. Resubmitting after a
# failure or a cancelled task converts only the outputs still missing or damaged
# (--skip-existing); finished files are never rewritten.
#
#   sbatch --array=0-7 scenes/slurm/convert-array.sbatch OUT_PATTERN INPUT... [-- dmap convert flags...]
#   sbatch --array=0-7 scenes/slurm/convert-array.sbatch 'grids/{name}.vdb' assets/*.ply -- --voxel-size 0.01
#
# DMAP (environment) names the program; default: dmap on PATH. Each task writes
# its batch report next to the outputs: {pattern folder}/report.<task>.json.
#SBATCH --job-name=dmap-convert
#SBATCH --output=dmap-convert.%A_%a.log
#SBATCH --ntasks=1
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-N $0 OUT_PATTERN INPUT... [-- dmap convert flags...]" >&2
  exit 1
fi
pattern=$1
shift
inputs=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do inputs+=("$1"); shift; done
[ $# -gt 0 ] && shift # the --
dmap=${DMAP:-dmap}
threads=${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-0}}
threadFlag=()
if [ "$threads" -gt 0 ]; then threadFlag=(--threads "$threads"); fi
outdir=$(dirname "$pattern")
mkdir -p "$outdir"
exec "$dmap" "${threadFlag[@]}" convert "${inputs[@]}" -o "$pattern" --shard slurm --skip-existing --quiet \
  --report "$outdir/report.${SLURM_ARRAY_TASK_ID:-0}.json" "$@"
