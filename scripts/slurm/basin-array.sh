#!/bin/bash
# One shard of a study per task of a SLURM job array (docs/CLUSTER.md). Submit with
#   mkdir -p shards && jid=$(sbatch --parsable --array=1-100 scripts/slurm/basin-array.sh)
#   sbatch --dependency=afterany:$jid scripts/slurm/basin-merge.sh
# Edit the four settings below (or export them). The task index is the shard number K, and the
# number of shards N is fixed here, not taken from the array's size: a resubmission of some
# tasks (--array=7,42) must run shards 7 and 42 of the same N.
#SBATCH --job-name=basin-shards
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=16
#SBATCH --time=02:00:00
#SBATCH --output=shards/basin-%A_%a.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
BASIN=${BASIN:-./build/basin}
STUDY=${STUDY:-studies/my_campaign.toml}
SHARDS=${SHARDS:-100}
PARTS=${PARTS:-shards}
K=${SLURM_ARRAY_TASK_ID:?run as a task of a job array (sbatch --array=1-$SHARDS)}
# --resume: a requeued or resubmitted task continues its journal, and one whose part is already
# complete exits 0 at once ("already complete"), so the whole array can always be resubmitted.
threads=()
[[ -n ${SLURM_CPUS_PER_TASK:-} ]] && threads=(--threads "$SLURM_CPUS_PER_TASK")
"$BASIN" run "$STUDY" --shard "$K/$SHARDS" -o "$PARTS/part_$K.h5" "${threads[@]}" --quiet --resume
