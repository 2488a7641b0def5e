#!/usr/bin/env bash
# Signals at random moments (docs/MODEL.md#failure-behaviour), with 2 threads: SIGINT and
# SIGTERM stop a study within a second, even while long runs are in flight (every run polls
# the stop flag), exit 130 / 143, and leave a journal that `--resume` finishes; a sequence of
# interrupts and resumes ends with /samples bit-identical to an uninterrupted run.
# The moments are drawn from $RANDOM; SIGNAL_SEED=N repeats a sequence.
set -uo pipefail
source "$(dirname "$0")/common.sh"
RANDOM=${SIGNAL_SEED:-$$}
echo "signal moments drawn with SIGNAL_SEED=${SIGNAL_SEED:-$$}"

now() { date +%s%N; }
signals=0
slowest=0

# interrupt_once STUDY OUT EXTRA_ARGS...: starts a run, sends SIGINT or SIGTERM after a random
# 0.15-0.6 s, and checks exit code and latency. Sets `done` to 1 if the run finished first.
interrupt_once() {
  local study=$1 out=$2
  shift 2
  # One lane (BASIN_SIMD=scalar: the same bits as the vector lanes, about 3x slower) keeps the
  # study running for the signal; the references and the final resumes use the vector lanes.
  BASIN_SIMD=scalar "$basin" run "$study" -o "$out" --threads 2 --quiet "$@" >/dev/null 2>sig.err &
  local pid=$! sig want
  sleep "0.$((RANDOM % 45 + 15))"  # 0.15-0.59 s: after the handlers are installed
  if ((RANDOM % 2)); then sig=INT want=130; else sig=TERM want=143; fi
  local t0
  t0=$(now)
  if ! kill -$sig $pid 2>/dev/null; then
    wait $pid
    done=1
    return
  fi
  wait $pid
  local rc=$? ms=$((($(now) - t0) / 1000000))
  signals=$((signals + 1))
  ((ms > slowest)) && slowest=$ms
  done=0
  if ((rc == 0)) || { ((rc == want)) && same_samples "$out" "$out" 2>/dev/null; }; then
    done=1 # the signal came while the file was written or after: the study is complete
  elif ((rc == want)) && [[ ! -e $out.partial ]]; then
    : # the signal came before the study started (while the process started): nothing to resume
  elif ((rc != want)); then
    bad "SIG$sig: exit $rc, expected $want; $(head -c 200 sig.err)"
  elif ((ms > 1000)); then
    bad "SIG$sig: the study took $ms ms to stop (more than 1 s)"
  elif ! grep -q -- "--resume" sig.err; then
    bad "SIG$sig: the message does not say how to resume: $(head -c 200 sig.err)"
  fi
}

# Long runs (about a second each) in flight: the stop flag must cut them short.
slow="$studies/slow_runs.toml"
"$basin" run "$slow" -o slow_ref.h5 --threads 2 --quiet >/dev/null 2>&1 || bad "reference failed"
for k in 1 2; do
  rm -f slow.h5 slow.h5.partial
  interrupt_once "$slow" slow.h5
  "$basin" run "$slow" -o slow.h5 --threads 2 --quiet --resume >/dev/null 2>&1
  check "slow runs, interrupt $k then --resume: bit-identical to the reference" same_samples slow.h5 slow_ref.h5
done

# Sequences of interrupts and resumes of an 8000-run study (about 1.2 s with one lane).
tiny="$studies/tiny.toml"
"$basin" run "$tiny" -o ref.h5 --samples 4000 --threads 2 --quiet >/dev/null 2>&1 || bad "reference failed"
for seq in 1 2 3 4; do
  rm -f X.h5 X.h5.partial
  extra=()
  for step in 1 2 3 4 5 6; do
    interrupt_once "$tiny" X.h5 --samples 4000 "${extra[@]}"
    ((done)) && break
    extra=(--resume)
  done
  [[ -e X.h5 ]] || "$basin" run "$tiny" -o X.h5 --samples 4000 --threads 2 --quiet --resume >/dev/null 2>&1
  check "sequence $seq ($step interrupts/resumes): bit-identical to an uninterrupted run" same_samples X.h5 ref.h5
done
echo "$signals signals sent; the slowest stop took $slowest ms"
((signals >= 6)) && ok "at least 6 signals landed while a study ran ($signals)" || bad "only $signals signals landed"
finish
