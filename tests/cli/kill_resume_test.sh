#!/usr/bin/env bash
# Never lose data (docs/MODEL.md#failure-behaviour): a `basin run` killed with SIGKILL at any
# moment loses at most the runs in flight, and `basin run --resume` finishes it with /samples
# bit-identical to an uninterrupted run; SIGINT stops cleanly (exit 130) and leaves a resumable
# partial file; an existing output or partial file is never replaced without --overwrite.
#
# Usage: kill_resume_test.sh BASIN_EXE SCRATCH_DIR
# The kill moments are drawn from $RANDOM; set KILL_SEED to repeat a failing sequence.
set -uo pipefail

basin=${1:?usage: kill_resume_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: kill_resume_test.sh BASIN_EXE SCRATCH_DIR}
# The tests change into the scratch directory: make the executable's path absolute first.
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
if ! command -v "$basin" >/dev/null; then
  echo "$1: not an executable"
  echo "0 passed, 1 failed"
  exit 1
fi
here=$(cd "$(dirname "$0")" && pwd)
study="$here/../data/studies/kill.toml"
py=/usr/bin/python3
RANDOM=${KILL_SEED:-$$}
echo "kill moments drawn with KILL_SEED=${KILL_SEED:-$$}"

source "$(cd "$(dirname "$0")" && pwd)/../support/harness.sh"
enter_scratch "$scratch"


# Sets `jrows` to the rows stored in a journal (.partial) file, from the header layout
# documented in engine/io/journal.hpp: u32 record size at byte 12, u64 lengths of the config
# text and the engine version at 32 and 40, records from 48 + both lengths rounded up to 8;
# 0 when the file does not exist yet or its header is incomplete. The header is parsed once
# per file (cached in header_of), so that polling costs one stat.
declare -A header_of=()
journal_rows() {
  local f=$1 size rec cl el off
  jrows=0
  size=$(stat -c %s "$f" 2>/dev/null) || return 0
  if [[ -z ${header_of[$f]:-} ]]; then
    ((size >= 48)) || return 0
    rec=$(od -An -t u4 -j 12 -N 4 "$f" | tr -d ' ')
    cl=$(od -An -t u8 -j 32 -N 8 "$f" | tr -d ' ')
    el=$(od -An -t u8 -j 40 -N 8 "$f" | tr -d ' ')
    [[ -n $rec && -n $cl && -n $el && $rec -gt 0 ]] || return 0
    header_of[$f]="$rec $(((48 + cl + el + 7) / 8 * 8))"
  fi
  read -r rec off <<<"${header_of[$f]}"
  ((size > off)) && jrows=$(((size - off) / rec))
  return 0
}

# Compares every dataset of /samples of two results files bit for bit (dtype, shape and raw
# bytes, so that NaN payloads and signed zeros count too), and checks both files say complete.
same_samples() {
  "$py" - "$1" "$2" <<'EOF'
import sys
import h5py
a_path, b_path = sys.argv[1], sys.argv[2]
with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
    bad = []
    for f, p in ((a, a_path), (b, b_path)):
        if int(f.attrs["complete"]) != 1:
            bad.append(f"{p}: complete != 1")
    na, nb = sorted(a["samples"].keys()), sorted(b["samples"].keys())
    if na != nb:
        bad.append(f"dataset names differ: {na} vs {nb}")
    if not na:
        bad.append("no /samples datasets")
    for k in sorted(set(na) & set(nb)):
        x, y = a["samples"][k], b["samples"][k]
        if x.dtype != y.dtype or x.shape != y.shape:
            bad.append(f"{k}: {x.dtype}{x.shape} vs {y.dtype}{y.shape}")
        elif x[()].tobytes() != y[()].tobytes():
            bad.append(f"{k}: values differ")
    if int(a.attrs["n_samples"]) != int(b.attrs["n_samples"]):
        bad.append("n_samples differ")
    for m in bad:
        print("  " + m, file=sys.stderr)
    sys.exit(1 if bad else 0)
EOF
}

# Starts `basin run` in the background on OUT, waits until its journal holds at least TARGET
# rows, then sends SIGNAL. Sets `rc` to the exit status and `rows_at_signal` to the rows seen.
run_until() {
  local out=$1 target=$2 sig=$3
  shift 3
  # One lane (BASIN_SIMD=scalar: the same bits as the vector lanes, about 3x slower) keeps the
  # killed run going long enough for the polling below; the resumes use the vector lanes, so
  # every resume also checks that a study finished at another width is the same file.
  BASIN_SIMD=scalar "$basin" run "$study" -o "$out" --quiet "$@" >"$out.log" 2>&1 &
  local pid=$! rows=0
  while kill -0 "$pid" 2>/dev/null; do
    journal_rows "$out.partial"
    rows=$jrows
    ((rows >= target)) && break
    sleep 0.02
  done
  rows_at_signal=$rows
  kill -s "$sig" "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  rc=$?
}

total=$(sed -n 's/^samples *= *\([0-9]*\).*/\1/p' "$study")
[[ -n $total ]] || { echo "cannot read samples from $study"; echo "0 passed, 1 failed"; exit 1; }

# The uninterrupted reference.
start=$(date +%s.%N)
"$basin" run "$study" -o ref.h5 --quiet --threads 2 >ref.log 2>&1
rc=$?
secs=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
check "uninterrupted run exits 0 (rc $rc, $secs s for $total runs)" test "$rc" -eq 0
check "uninterrupted run leaves no partial or temporary file" \
  test ! -e ref.h5.partial -a ! -e ref.h5.tmp

# SIGKILL at three moments, spread over the run with some randomness: early, middle, late.
# The middle case is killed twice before it is finished; the late one resumes on 1 thread.
for frac in 10 45 75; do
  out=kill$frac.h5
  target=$((total * frac / 100 + RANDOM % (total / 10)))
  run_until "$out" "$target" KILL --threads 2
  check "SIGKILL near row $target (journal had $rows_at_signal rows): process died by the signal" \
    test "$rc" -eq 137
  check "SIGKILL came mid-run, after the journal had grown ($rows_at_signal rows)" \
    test "$rows_at_signal" -gt 0
  check "SIGKILL at row $rows_at_signal: no final file" test ! -e "$out"
  check "SIGKILL at row $rows_at_signal: the partial file remains" test -s "$out.partial"
  journal_rows "$out.partial"
  left=$jrows
  check "SIGKILL at row $rows_at_signal: journal holds a strict prefix ($left of $total rows)" \
    test "$left" -ge "$rows_at_signal" -a "$left" -lt "$total"
  if ((frac == 45)); then
    # Kill the resumed run as well, later on, and resume again.
    target2=$((left + (total - left) / 2))
    run_until "$out" "$target2" KILL --threads 2 --resume
    check "second SIGKILL of a resumed run (journal had $rows_at_signal rows) died by the signal" \
      test "$rc" -eq 137
    check "second SIGKILL: no final file" test ! -e "$out"
  fi
  threads=2
  ((frac == 75)) && threads=1
  "$basin" run "$study" -o "$out" --resume --quiet --threads $threads >"$out.resume.log" 2>&1
  rc=$?
  check "resume after SIGKILL (kill at ${frac}%, --threads $threads) exits 0 (rc $rc)" \
    test "$rc" -eq 0
  check "resume after SIGKILL (kill at ${frac}%) removes the partial file" test ! -e "$out.partial"
  check "resume after SIGKILL (kill at ${frac}%): /samples identical to the uninterrupted run" \
    same_samples "$out" ref.h5
done

# SIGINT: a clean stop with exit 130, a message saying how to resume, a resumable partial.
out=int.h5
target=$((total * 30 / 100 + RANDOM % (total / 5)))
run_until "$out" "$target" INT --threads 2
check "SIGINT near row $target exits 130 (rc $rc)" test "$rc" -eq 130
check "SIGINT: no final file" test ! -e "$out"
check "SIGINT: the partial file remains" test -s "$out.partial"
check "SIGINT: the message says how to finish (--resume)" grep -q -- "--resume" "$out.log"
journal_rows "$out.partial"
left=$jrows
check "SIGINT: in-flight runs were journaled ($left rows >= $rows_at_signal seen, < $total)" \
  test "$left" -ge "$rows_at_signal" -a "$left" -lt "$total"

# A partial file without --resume or --overwrite is refused and left as it was; so is a
# --resume with another config (here another seed) than the one the partial file was run with.
sum_before=$(md5sum <"$out.partial")
"$basin" run "$study" -o "$out" --quiet >refuse.log 2>&1
rc=$?
check "a partial file without --resume/--overwrite is refused with exit 2 (rc $rc)" test "$rc" -eq 2
check "the refusal names the partial file" grep -q -- "$out.partial" refuse.log
check "the refused partial file is unchanged" test "$(md5sum <"$out.partial")" = "$sum_before"
check "the refusal creates no final file" test ! -e "$out"
sed 's/^seed = .*/seed = 1980/' "$study" >other_seed.toml
"$basin" run other_seed.toml -o "$out" --resume --quiet >other.log 2>&1
rc=$?
check "--resume with another config than the partial file's is refused with exit 2 (rc $rc)" \
  test "$rc" -eq 2
check "the partial file is unchanged after that refusal" \
  test "$(md5sum <"$out.partial")" = "$sum_before"

"$basin" run "$study" -o "$out" --resume --quiet --threads 2 >"$out.resume.log" 2>&1
rc=$?
check "resume after SIGINT exits 0 (rc $rc)" test "$rc" -eq 0
check "resume after SIGINT: /samples identical to the uninterrupted run" same_samples "$out" ref.h5

# SIGTERM is handled like SIGINT: a resumable partial file, not a lost run.
out=term.h5
run_until "$out" $((total / 4)) TERM --threads 2
check "SIGTERM exits 143 (rc $rc)" test "$rc" -eq 143
check "SIGTERM: the partial file remains, no final file" test -s "$out.partial" -a ! -e "$out"

# Then the resumed run is SIGKILLed once every row is journaled: while the results file is
# written, or just after. Either the final file is already in place and complete, or it is
# absent and a second --resume writes it from the complete journal.
run_until "$out" "$total" KILL --threads 2 --resume
if [[ -e $out ]]; then
  check "SIGKILL after the last row (rc $rc): the final file that exists is complete and correct" \
    same_samples "$out" ref.h5
else
  check "SIGKILL after the last row (rc $rc): the partial file remains" test -s "$out.partial"
  "$basin" run "$study" -o "$out" --resume --quiet --threads 2 >"$out.resume.log" 2>&1
  rc=$?
  check "resume of a fully journaled run exits 0 (rc $rc)" test "$rc" -eq 0
  check "resume of a fully journaled run: /samples identical" same_samples "$out" ref.h5
fi
check "no temporary file is left beside $out" test ! -e "$out.tmp"

# An existing output is not overwritten without --overwrite: exit 2, file unchanged.
sum_before=$(md5sum <ref.h5)
mtime_before=$(stat -c %Y.%y ref.h5)
"$basin" run "$study" -o ref.h5 --quiet >exists.log 2>&1
rc=$?
check "an existing output without --overwrite is refused with exit 2 (rc $rc)" test "$rc" -eq 2
check "the refusal names the existing file and --overwrite" \
  grep -q "ref.h5.*--overwrite" exists.log
check "the existing output is unchanged" \
  test "$(md5sum <ref.h5)" = "$sum_before" -a "$(stat -c %Y.%y ref.h5)" = "$mtime_before"
check "the refusal creates no partial file" test ! -e ref.h5.partial
"$basin" run "$study" -o ref.h5 --resume --quiet >exists2.log 2>&1
rc=$?
# A complete output of the same study is an idempotent success (a resubmitted job): exit 0,
# "already complete", nothing rewritten.
check "--resume of a complete output of the same study: exit 0, nothing to do (rc $rc)" test "$rc" -eq 0
check "the complete output is still unchanged" \
  test "$(md5sum <ref.h5)" = "$sum_before" -a "$(stat -c %Y.%y ref.h5)" = "$mtime_before"
check "--resume of a complete output creates no partial file" test ! -e ref.h5.partial

finish
