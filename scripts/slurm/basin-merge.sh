#!/bin/bash
# The merge of a job array of shards (docs/CLUSTER.md), submitted with afterany so that it runs
# whether or not every task succeeded:
#   sbatch --dependency=afterany:$jid scripts/slurm/basin-merge.sh
# Every part present: merge them. Parts missing (a task failed, hit its time limit, or its node
# died): resubmit just those tasks (they resume their journals) and this script after them, at
# most MAX_ROUNDS times; then give up, naming the shards and their logs.
#SBATCH --job-name=basin-merge
#SBATCH --ntasks=1
#SBATCH --time=01:00:00
#SBATCH --output=shards/basin-merge-%j.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
BASIN=${BASIN:-./build/basin}
SHARDS=${SHARDS:-100}
PARTS=${PARTS:-shards}
OUT=${OUT:-results/my_campaign.h5}
MAX_ROUNDS=${MAX_ROUNDS:-3}
ROUND=${BASIN_MERGE_ROUND:-0}
# The scripts' directory, relative to the submit directory (SLURM runs a copy of this file
# from its spool, so $0 does not say where the scripts are).
SCRIPTS=${SCRIPTS:-scripts/slurm}
# A part appears under its name only when its shard is complete (basin renames it into place).
missing=()
for ((k = 1; k <= SHARDS; k++)); do
  [[ -f $PARTS/part_$k.h5 ]] || missing+=("$k")
done
if ((${#missing[@]} == 0)); then
  parts=()
  for ((k = 1; k <= SHARDS; k++)); do parts+=("$PARTS/part_$k.h5"); done
  exec "$BASIN" merge "$OUT" "${parts[@]}" --quiet
fi
list=$(IFS=,; echo "${missing[*]}")
if ((ROUND >= MAX_ROUNDS)); then
  echo "basin-merge: shards $list are still missing after $ROUND resubmissions;" \
    "see $PARTS/basin-*_<shard>.log" >&2
  exit 1
fi
echo "basin-merge: shards $list are missing; resubmitting them (round $((ROUND + 1)))" >&2
jid=$(sbatch --parsable --array="$list" "$SCRIPTS/basin-array.sh")
sbatch --dependency="afterany:$jid" --export="ALL,BASIN_MERGE_ROUND=$((ROUND + 1))" \
  "$SCRIPTS/basin-merge.sh"
