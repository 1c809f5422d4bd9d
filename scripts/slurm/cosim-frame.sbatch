#!/bin/bash
# One shard of `pmsim cosim frame` per Slurm array task (docs/frame.md "Shards").
#   sbatch --array=0-3 scripts/slurm/cosim-frame.sbatch SCENE OUTROOT [pmsim cosim frame flags]
# then, when the array is done (e.g. `sbatch --dependency=afterok:JOBID --wrap ...`):
#   pmsim merge OUTROOT/shard-* --out OUTROOT/frame
# The array's task count is the shard count N; each task runs groups g with g mod N == task id.
# PMSIM (default: pmsim on PATH) names the binary.
#SBATCH --job-name=pmsim-frame
#SBATCH --cpus-per-task=2
#SBATCH --output=pmsim-frame-%A_%a.out
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-(N-1) $0 SCENE OUTROOT [flags]" >&2
  exit 2
fi
scene=$1
root=$2
shift 2
: "${SLURM_ARRAY_TASK_ID:?run as a job array: sbatch --array=0-(N-1) ...}"
n=${SLURM_ARRAY_TASK_COUNT:-1}
i=$SLURM_ARRAY_TASK_ID
exec "${PMSIM:-pmsim}" cosim frame "$scene" --shard "$i/$n" --out "$root/shard-$i" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
