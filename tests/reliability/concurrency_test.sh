#!/usr/bin/env bash
# Two processes on one output never lose or mix data (docs/MODEL.md#failure-behaviour): while a
# `basin run -o X` runs, a second `run -o X`, `run -o X --resume` and `run -o X --overwrite`
# are each refused (exit 2, "another basin process"), the first run's journal is never
# deleted, and the first run ends with a file bit-identical to an undisturbed run. A resume
# after the first was killed (its lock released with it) completes normally.
set -uo pipefail
source "$(dirname "$0")/common.sh"

study="$studies/tiny.toml"
args=(--samples 4000 --threads 2 --quiet)  # 8000 runs
# The first run uses one lane (the same bits, about 3x slower than the vector lanes: about 1.2 s
# on 2 cores), so that it is still running while the others are refused.
slow=(env BASIN_SIMD=scalar)

"$basin" run "$study" -o ref.h5 "${args[@]}" >/dev/null 2>&1 || bad "reference run failed"

for second in plain resume overwrite; do
  rm -f X.h5 X.h5.partial
  "${slow[@]}" "$basin" run "$study" -o X.h5 "${args[@]}" >first.out 2>first.err &
  first=$!
  if ! wait_rows X.h5.partial 200; then
    bad "$second: the first run journaled nothing"
    kill -KILL $first 2>/dev/null
    wait $first 2>/dev/null
    continue
  fi
  extra=()
  [[ $second == resume ]] && extra=(--resume)
  [[ $second == overwrite ]] && extra=(--overwrite)
  "$basin" run "$study" -o X.h5 "${args[@]}" "${extra[@]}" >second.out 2>second.err
  rc=$?
  still_running=0
  kill -0 $first 2>/dev/null && still_running=1
  rows_now=$(journal_rows X.h5.partial)
  wait $first
  rc1=$?
  if ((still_running == 0)); then
    bad "$second: the first run ended before the second started (the test proves nothing)"
  elif ((rc == 2)) && grep -q "another basin process" second.err; then
    ok "$second: a second writer is refused while the first runs (exit 2, names the lock)"
  else
    bad "$second: second writer exit $rc; stderr: $(head -c 300 second.err)"
  fi
  if ((still_running == 1 && rows_now > 0)); then
    ok "$second: the first run's journal is still there after the refusal ($rows_now rows)"
  else
    bad "$second: the first run's journal is gone after the second writer"
  fi
  if ((rc1 == 0)) && same_samples X.h5 ref.h5; then
    ok "$second: the first run completes, bit-identical to an undisturbed run"
  else
    bad "$second: first run exit $rc1 or its file differs; stderr: $(head -c 300 first.err)"
  fi
  [[ -e X.h5.lock ]] && bad "$second: the lock file is left behind" || ok "$second: lock released"
done

# A killed writer releases its lock with its life: the journal it left is resumed at once.
rm -f X.h5 X.h5.partial
"${slow[@]}" "$basin" run "$study" -o X.h5 "${args[@]}" >/dev/null 2>&1 &
first=$!
wait_rows X.h5.partial 300
kill -KILL $first
wait $first 2>/dev/null
stale=$([[ -e X.h5.lock ]] && echo "its lock file left behind" || echo "no lock file left")
"$basin" run "$study" -o X.h5 "${args[@]}" --resume >/dev/null 2>resume.err
rc=$?
if ((rc == 0)) && same_samples X.h5 ref.h5; then
  ok "after SIGKILL of the holder ($stale), --resume completes bit-identically"
else
  bad "resume after SIGKILL: exit $rc; $(head -c 300 resume.err)"
fi

# Two fresh runs started together: exactly one wins, the other is refused, nothing is mixed.
rm -f X.h5 X.h5.partial X.h5.lock
"$basin" run "$study" -o X.h5 "${args[@]}" >/dev/null 2>a.err &
a=$!
"$basin" run "$study" -o X.h5 "${args[@]}" >/dev/null 2>b.err &
b=$!
wait $a
ra=$?
wait $b
rb=$?
if { ((ra == 0 && rb == 2)) || ((ra == 2 && rb == 0)); } && same_samples X.h5 ref.h5; then
  ok "two writers started at once: one completes (bit-identical), the other exits 2"
else
  bad "two writers at once: exits $ra and $rb; $(head -c 200 a.err) $(head -c 200 b.err)"
fi
finish
