#!/usr/bin/env bash
# Shards for job arrays (docs/CLUSTER.md): `basin run --shard K/N` parts merged by `basin merge`
# equal the unsharded run (/samples byte-identical, tables equal up to created_utc) at several
# N; a missing shard, a duplicated shard, a part of another study (seed, --samples) and a file
# that is not a part are exit 2 with a message naming the rows and the command that fills
# them; that command then completes the merge; a shard killed with SIGKILL resumes with
# --resume, and not as another shard.
#
# Usage: shard_merge_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail

basin=${1:?usage: shard_merge_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: shard_merge_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../support/harness.sh"
source "$here/common.sh"
tiny="$here/../data/studies/tiny.toml"  # 100 samples × 2 sweep values
kill_study="$here/../data/studies/kill.toml"  # 2000 samples, no sweep, a few seconds
enter_scratch "$scratch"
cp "$tiny" tiny.toml

expect 0 "unsharded reference run" run tiny.toml -o ref.h5 --quiet --threads 2

# N = 3 (uneven shards: 33, 33, 34 samples of each sweep value) and N = 7, parts given in any
# order; N = 1 is the whole study as one part.
for n in 3 7 1; do
  rm -f part_*.h5
  for ((k = 1; k <= n; k++)); do
    expect 0 "shard $k/$n runs" run tiny.toml --shard "$k/$n" -o "part_$k.h5" --quiet --threads 2
  done
  parts=$(ls part_*.h5 | sort -r)
  # shellcheck disable=SC2086
  expect 0 "merge of $n shards" merge "merged_$n.h5" $parts --quiet
  check "merge of $n shards equals the unsharded run" same_results ref.h5 "merged_$n.h5"
  check "merge of $n shards leaves no scratch journal" test ! -e "merged_$n.h5.merging"
done

# The parts of N = 3 again, for the error cases.
rm -f part_*.h5
for k in 1 2 3; do "$basin" run tiny.toml --shard "$k/3" -o "part_$k.h5" --quiet >/dev/null 2>&1; done
check "a part file says which shard and rows it holds" "$py" - part_2.h5 <<'PYEOF'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    p = f["part"]
    ok = (p.attrs["shard"] == "2/3" and int(p.attrs["samples_per_sweep"]) == 100
          and int(p.attrs["study_rows"]) == 200 and list(p["row_begin"][()]) == [33, 133]
          and list(p["row_end"][()]) == [66, 166] and int(f.attrs["n_samples"]) == 66
          and "config" in f.attrs and "seed" in f.attrs and "engine_version" in f.attrs)
sys.exit(0 if ok else 1)
PYEOF

expect 2 "inspect of a part file" inspect part_2.h5
check "inspect of a part file says to merge it" grep -q "is part 2/3 of a sharded study" err.txt
expect 2 "merge with shard 2/3 missing" merge out.h5 part_1.h5 part_3.h5
check "missing shard: the message names the missing rows" grep -q "rows 33..65" err.txt
check "missing shard: and the rows of the second sweep value" grep -q "rows 133..165" err.txt
check "missing shard: the message gives the command that fills them" \
  grep -q "basin run tiny.toml --shard 2/3 -o part_2.h5" err.txt
check "missing shard: no output written" test ! -e out.h5
# Run exactly the command the message gives, then merge again.
mv part_2.h5 saved_part_2.h5
cmd=$(grep -o "basin run tiny.toml --shard 2/3 -o part_2.h5" err.txt | head -1)
"$basin" ${cmd#basin } --quiet >/dev/null 2>&1
check "the command of the message writes the missing part" test -s part_2.h5
expect 0 "merge after filling the missing shard" merge out.h5 part_1.h5 part_2.h5 part_3.h5 --quiet
check "merge after filling the missing shard equals the unsharded run" same_results ref.h5 out.h5

expect 2 "merge with a duplicated shard" merge dup.h5 part_1.h5 part_2.h5 saved_part_2.h5 part_3.h5
check "duplicated shard: the message names the rows and both files" \
  grep -q "rows 33..65 are in both part_2.h5 (shard 2/3) and saved_part_2.h5 (shard 2/3)" err.txt
check "duplicated shard: no output written" test ! -e dup.h5
expect 2 "merge with the same part given twice" merge dup.h5 part_1.h5 part_1.h5 part_2.h5 part_3.h5

sed 's/^seed = 4242/seed = 4243/' tiny.toml >other_seed.toml
"$basin" run other_seed.toml --shard 2/3 -o other_2.h5 --quiet >/dev/null 2>&1
expect 2 "merge with a part of another study (seed)" merge wrong.h5 part_1.h5 other_2.h5 part_3.h5
check "wrong study: the message names both files and the difference" \
  grep -q "part_1.h5 and other_2.h5 are parts of different studies" err.txt
"$basin" run tiny.toml --shard 2/3 --samples 90 -o samples_2.h5 --quiet >/dev/null 2>&1
expect 2 "merge with a part of another --samples" merge wrong.h5 part_1.h5 samples_2.h5 part_3.h5
check "wrong --samples: the message says so" grep -q "samples per sweep value" err.txt
expect 2 "merge with a results file that is not a part" merge wrong.h5 part_1.h5 ref.h5 part_3.h5
check "not a part: the message says so" grep -q "not a part file" err.txt
check "wrong parts: no output written" test ! -e wrong.h5
expect 2 "merge refuses an existing output" merge out.h5 part_1.h5 part_2.h5 part_3.h5
expect 2 "merge refuses to write over one of the parts" \
  merge part_1.h5 part_1.h5 part_2.h5 part_3.h5 --overwrite
expect 2 "--shard 0/3 is a usage error" run tiny.toml --shard 0/3 -o bad.h5
expect 2 "--shard 4/3 is a usage error" run tiny.toml --shard 4/3 -o bad.h5
expect 2 "more shards than samples is refused" run tiny.toml --shard 1/101 -o bad.h5

# A shard is resumable like a run: SIGKILL mid-way, --resume, merge.
expect 0 "unsharded reference of the kill study" run "$kill_study" -o kill_ref.h5 --quiet --threads 2
BASIN_SIMD=scalar "$basin" run "$kill_study" --shard 1/2 -o kpart_1.h5 --quiet --threads 2 \
  >/dev/null 2>&1 &  # one lane: still running when killed
pid=$!
for _ in $(seq 1 400); do
  size=$(stat -c %s kpart_1.h5.partial 2>/dev/null || echo 0)
  ((size > 200000)) && break
  sleep 0.01
done
kill -KILL "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
rc=$?
check "shard killed with SIGKILL mid-way (rc $rc)" test "$rc" -eq 137 -a ! -e kpart_1.h5
check "killed shard left its journal" test -s kpart_1.h5.partial
expect 2 "the journal of shard 1/2 is not resumed as shard 2/2" \
  run "$kill_study" --shard 2/2 -o kpart_1.h5 --resume --quiet
check "wrong-shard resume: the message names the shards" grep -q "shard 2/2" err.txt
expect 0 "killed shard resumes" run "$kill_study" --shard 1/2 -o kpart_1.h5 --resume --quiet
expect 0 "second shard of the kill study" run "$kill_study" --shard 2/2 -o kpart_2.h5 --quiet
expect 0 "merge of the resumed shard" merge kill_merged.h5 kpart_1.h5 kpart_2.h5 --quiet
check "resumed shard merged equals the unsharded run" same_results kill_ref.h5 kill_merged.h5

finish
