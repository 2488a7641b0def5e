#!/usr/bin/env bash
# A job array that fails in part and is resubmitted (docs/CLUSTER.md), without SLURM: a stand-in
# `sbatch` runs each job of scripts/slurm/basin-array.sh and basin-merge.sh at once, as SLURM
# would once its dependencies are met, and can make a task die mid-way (SIGKILL once its
# journal holds some rows, as a node failure does).
#  * `--resume` of a complete output of the same study is an idempotent success: exit 0,
#    "already complete", the file untouched, for a part and for an unsharded output; of another
#    study, or another --samples, it is exit 2 and the file is untouched.
#  * The array with shard 2 killed, then the merge job (afterany): the merge finds part 2
#    missing, resubmits only task 2 (which resumes its journal) and itself, and merges; the
#    merged file equals the unsharded run.
#  * The whole array resubmitted after it finished: every task exits 0 at once and no part
#    changes.
# Usage: resubmit_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail
basin=${1:?usage: resubmit_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: resubmit_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
source "$here/../support/harness.sh"
source "$here/common.sh"
tiny="$here/../data/studies/tiny.toml"
study="$here/../data/studies/kill.toml" # 2000 samples, a few seconds
enter_scratch "$scratch"

# ---- --resume of a complete output ----------------------------------------------------------
"$basin" run "$tiny" --shard 1/2 -o part.h5 --quiet >/dev/null 2>&1 || bad "shard 1/2 failed"
cp part.h5 part.orig
expect 0 "--resume of a complete part of the same study" run "$tiny" --shard 1/2 -o part.h5 --quiet --resume
grep -q "already complete" out.txt err.txt && ok "says it is already complete" || bad "says: $(cat out.txt err.txt)"
check "the part is untouched" cmp -s part.h5 part.orig
check "no journal was made" test ! -e part.h5.partial
expect 2 "--resume of a complete part as another shard" run "$tiny" --shard 2/2 -o part.h5 --quiet --resume
expect 2 "--resume of a complete part with another --samples" run "$tiny" --shard 1/2 -o part.h5 --quiet --resume --samples 60
check "the part is still untouched" cmp -s part.h5 part.orig
"$basin" run "$tiny" -o whole.h5 --quiet >/dev/null 2>&1 || bad "the whole run failed"
cp whole.h5 whole.orig
expect 0 "--resume of a complete unsharded output of the same study" run "$tiny" -o whole.h5 --resume
grep -q "already complete" out.txt err.txt && ok "says it is already complete" || bad "says: $(cat out.txt err.txt)"
check "the output is untouched" cmp -s whole.h5 whole.orig
sed -e 's/^seed = 4242/seed = 4243/' "$tiny" >other.toml
expect 2 "--resume of a complete output of another study" run other.toml -o whole.h5 --quiet --resume
check "the output is still untouched" cmp -s whole.h5 whole.orig

# ---- the SLURM templates, with a stand-in sbatch --------------------------------------------
mkdir -p bin shards results
cat >bin/sbatch <<'EOF'
#!/bin/bash
# Stand-in for sbatch: runs the job now (its dependencies, being earlier jobs of this test, have
# ended), each array task in turn, and prints a job id. A task whose number is in $FAIL_ONCE
# (a file) dies by SIGKILL once its journal holds 5 records, the first time it runs.
array="" script=""
for a; do
  case $a in
    --array=*) array=${a#--array=} ;;
    --export=*) IFS=, read -ra kv <<<"${a#--export=}"
      for e in "${kv[@]}"; do [[ $e == *=* ]] && export "${e?}"; done ;;
    -*) ;;
    *) script=$a ;;
  esac
done
n=$(($(cat jobs 2>/dev/null || echo 0) + 1))
echo $n >jobs
echo "job $n: ${array:+array $array of }$script" >>sbatch.log
if [[ -n $array ]]; then
  tasks=()
  IFS=, read -ra items <<<"$array"
  for it in "${items[@]}"; do
    if [[ $it == *-* ]]; then tasks+=($(seq "${it%-*}" "${it#*-}")); else tasks+=("$it"); fi
  done
  for k in "${tasks[@]}"; do
    if grep -qx "$k" fail_once 2>/dev/null; then
      sed -i "/^$k\$/d" fail_once
      SLURM_ARRAY_TASK_ID=$k SLURM_CPUS_PER_TASK=1 bash "$script" >>"task_$k.log" 2>&1 &
      pid=$!
      for ((i = 0; i < 1000; i++)); do
        [[ -e shards/part_$k.h5.partial ]] && (($(stat -c %s "shards/part_$k.h5.partial") > 8192)) && break
        sleep 0.01
      done
      pkill -KILL -P $pid
      kill -KILL $pid 2>/dev/null
      wait $pid 2>/dev/null
      echo "task $k: killed" >>sbatch.log
    else
      SLURM_ARRAY_TASK_ID=$k SLURM_CPUS_PER_TASK=1 bash "$script" >>"task_$k.log" 2>&1
      echo "task $k: exit $?" >>sbatch.log
    fi
  done
else
  bash "$script" >>"job_$n.log" 2>&1
  echo "job $n: exit $?" >>sbatch.log
fi
echo $n
EOF
chmod +x bin/sbatch
mkdir -p scripts/slurm
cp "$src/scripts/slurm/basin-array.sh" "$src/scripts/slurm/basin-merge.sh" scripts/slurm/
export PATH="$PWD/bin:$PATH" BASIN="$basin" STUDY="$study" SHARDS=3 PARTS=shards OUT=results/merged.h5

"$basin" run "$study" -o ref.h5 --quiet >/dev/null 2>&1 || bad "the unsharded reference run failed"
echo 2 >fail_once
jid=$(sbatch --parsable --array=1-3 scripts/slurm/basin-array.sh)
check "the first round: shard 2 died, leaving its journal" test -e shards/part_2.h5.partial -a ! -e shards/part_2.h5
check "... shards 1 and 3 are complete" test -f shards/part_1.h5 -a -f shards/part_3.h5
sbatch --dependency="afterany:$jid" scripts/slurm/basin-merge.sh >/dev/null
cat sbatch.log
grep -q "array 2 of" sbatch.log && ok "the merge job resubmitted only task 2" || bad "sbatch calls: $(cat sbatch.log)"
check "the merged file is there" test -f results/merged.h5
check "the merged file equals the unsharded run" same_results results/merged.h5 ref.h5
check "no journal is left" test ! -e shards/part_2.h5.partial

# The whole array again, after everything finished.
for k in 1 2 3; do cp "shards/part_$k.h5" "part_$k.orig"; done
: >sbatch.log
sbatch --parsable --array=1-3 scripts/slurm/basin-array.sh >/dev/null
[[ $(grep -c "exit 0" sbatch.log) == 3 ]] && ok "the whole array resubmitted: every task exits 0" ||
  bad "resubmitted array: $(cat sbatch.log) $(tail -n 3 task_*.log)"
for k in 1 2 3; do check "part $k is untouched" cmp -s "shards/part_$k.h5" "part_$k.orig"; done
grep -q "already complete" task_1.log && ok "the tasks say their parts are already complete" ||
  bad "task 1 says: $(tail -n 2 task_1.log)"
finish
