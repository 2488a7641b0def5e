#!/usr/bin/env bash
# A [sweep] range of 10^6 values (docs/MODEL.md#failure-behaviour) validates and runs in flat
# memory: the peak RSS of `basin run` over its first second and a half stays below 150 MB
# (one configuration per sweep row would need 10^6 copies of the 8 MB list of values), and a
# SIGINT then leaves a resumable journal. A SIGINT while the tables of a 20000-row sweep are
# built (its equilibrium search takes about a minute) stops it within a second too.
set -uo pipefail
source "$(dirname "$0")/common.sh"

study="$studies/big_sweep.toml"
expect 0 "a 10^6-value sweep validates" validate "$study"
grep -q "runs: 1000000" out.txt && ok "validate counts 10^6 runs" || bad "validate: $(head -c 300 out.txt)"
"$basin" run "$study" -o big.h5 --threads 2 --quiet >/dev/null 2>err.txt &
pid=$!
sleep 1.5
hwm=$(sed -n 's/^VmHWM:[[:space:]]*\([0-9]*\) kB/\1/p' /proc/$pid/status 2>/dev/null)
kill -INT $pid 2>/dev/null
wait $pid
rc=$?
rows=$(journal_rows big.h5.partial)
echo "peak RSS after 1.5 s: ${hwm:-?} kB; $rows rows journaled; exit $rc"
if [[ -n $hwm ]] && ((hwm < 150000)); then
  ok "peak RSS ${hwm} kB < 150 MB"
else
  bad "peak RSS ${hwm:-unknown} kB (exit $rc: $(head -c 200 err.txt))"
fi
((rc == 130 && rows > 0)) && ok "SIGINT: exit 130 with $rows rows journaled" || bad "exit $rc, $rows rows"

sed 's/count = 1000000/count = 20000/' "$study" >sweep20k.toml
"$basin" run sweep20k.toml -o s20k.h5 --threads 2 --quiet >/dev/null 2>err.txt &
pid=$!
if wait_rows s20k.h5.partial 20000 30; then
  sleep 0.5 # into the table phase
  t0=$(date +%s%N)
  kill -INT $pid
  wait $pid
  rc=$?
  ms=$((($(date +%s%N) - t0) / 1000000))
  if ((rc == 130 && ms < 1000)) && [[ ! -e s20k.h5 ]]; then
    ok "SIGINT while the tables are built: exit 130 after $ms ms, every row kept for --resume"
  else
    bad "SIGINT in the table phase: exit $rc after $ms ms; $(head -c 200 err.txt)"
  fi
else
  kill -KILL $pid 2>/dev/null
  bad "the 20000-row sweep did not journal its rows in 30 s"
fi
finish
