#!/usr/bin/env bash
# SIGTERM and SIGINT while each writer works (tests/reliability/writers.sh;
# docs/MODEL.md#failure-behaviour): every writer handles them the way `basin run` does. It
# stops, says it was interrupted, exits 143 (SIGTERM) or 130 (SIGINT), and leaves nothing under
# the output's name, no temporary and no lock; or, when the signal comes after its work, exits
# 0 with a complete output. `report` and `sensitivity` stop their Python child too: nothing
# appears after basin has exited. `falsify` stops on Ctrl-C like `run`.
# Each writer gets a SIGTERM and a SIGINT at random moments ($RANDOM; SIGNAL_SEED=N repeats
# them) of a window in which it is at work on inputs big enough to take a while (its Python, for
# report and sensitivity; the search, for falsify): those are required to be caught at work.
set -uo pipefail
source "$(dirname "$0")/common.sh"
source "$here/writers.sh"
RANDOM=${SIGNAL_SEED:-$$}
echo "signal moments drawn with SIGNAL_SEED=${SIGNAL_SEED:-$$}"
prepare_writers

# Bigger inputs, so that the signal finds the writer at work: parts of 100000 cheap runs for
# merge, a trajectory of 200000 steps for replay, 3000 designs for falsify.
cat >cheap.toml <<'TOML'
[study]
name = "cheap"
samples = 100000
seed = 1
[plant]
inertia = [4.0, 5.0, 6.0]
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = 2.0
[initial]
attitude = "uniform"
[integrator]
method = "rk4"
fixed_step = 0.5
t_final = 1.0
TOML
"$basin" run cheap.toml --shard 1/2 -o p1.h5 --quiet --overwrite >/dev/null 2>&1 || bad "cheap shard 1"
"$basin" run cheap.toml --shard 2/2 -o p2.h5 --quiet --overwrite >/dev/null 2>&1 || bad "cheap shard 2"
# The same study, one sample, a horizon of 2000 s in 200000 fixed steps, no early stop.
sed -e 's/^name = "cheap"/name = "long"/' -e 's/^samples = 100000/samples = 1/' \
  -e 's/^fixed_step = 0.5/fixed_step = 0.01/' -e 's/^t_final = 1.0/t_final = 2000.0/' cheap.toml >long.toml
printf '[convergence]\nearly_stop = false\n' >>long.toml
"$basin" run long.toml -o long.h5 --quiet >/dev/null 2>&1 || bad "the long run failed"
in_replay() { fresh long.h5 in_replay.h5; }
in_run() { fresh cheap.toml in_run.toml; }
sed -e 's/^configs = 6/configs = 3000/' fz.toml >fz_big.toml
in_falsify_o() { fresh fz_big.toml in_falsify_o.toml; }
in_falsify_ws() { fresh fz_big.toml in_falsify_ws.toml; }

# The window of each writer's signal [ms]: inside its work for the slow ones.
declare -A WINDOW=([run]="30 300" [merge]="30 400" [replay]="30 300" [falsify_o]="100 800"
  [falsify_ws]="100 800" [report]="300 1500" [check]="30 60" [compare]="30 60"
  [sensitivity]="200 900")
for w in "${writers[@]}"; do
  sfx=${OUT_SUFFIX[$w]}
  in=$(in_$w)
  read -r lo hi <<<"${WINDOW[$w]}"
  interrupted=0
  for sig in TERM INT; do
    out="sig_$sig.$sfx"
    if [[ $sig == INT ]]; then want=130; else want=143; fi
    (EXEC=exec "run_$w" "$in" "$out") >/dev/null 2>err.txt &
    pid=$! # basin's own: it replaces the subshell
    ms=$((lo + RANDOM % (hi - lo + 1)))
    sleep "$(printf '%d.%03d' $((ms / 1000)) $((ms % 1000)))"
    kill -$sig $pid 2>/dev/null
    wait $pid
    rc=$?
    if ((rc == 0)); then
      check "$w: SIG$sig after the work: exit 0, a complete output" "valid_$w" "$out"
    elif ((rc == want)); then
      interrupted=$((interrupted + 1))
      grep -q "interrupted" err.txt && ok "$w: SIG$sig at ${ms} ms: exit $rc, says it was interrupted" ||
        bad "$w: SIG$sig at ${ms} ms: exit $rc without a word (killed, not handled?): $(head -c 200 err.txt)"
      check "$w: SIG$sig at ${ms} ms: nothing under the output's names" wrote_nothing "$out"
      if [[ $w == report || $w == sensitivity ]]; then
        sleep 1 # a Python child that outlived basin would write now
        check "$w: SIG$sig: still nothing a second later" wrote_nothing "$out"
      fi
    else
      bad "$w: SIG$sig at ${ms} ms: exit $rc, expected $want or 0; $(head -c 200 err.txt)"
    fi
    rm -f "$out" "$out".*
  done
  case $w in report | sensitivity | falsify_o | falsify_ws)
    ((interrupted == 2)) && ok "$w: both signals caught it at work" ||
      bad "$w: only $interrupted of 2 signals caught it at work" ;;
  esac
  rm -f "$in"
done
finish
