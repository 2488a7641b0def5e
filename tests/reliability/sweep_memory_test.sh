#!/usr/bin/env bash
# A [sweep] range of 10^6 values (docs/MODEL.md#failure-behaviour) validates and runs in flat
# memory: the peak RSS of `basin run` over its first second and a half stays below 150 MB
# (one configuration per sweep row would need 10^6 copies of the 8 MB list of values), and a
# SIGINT then leaves a resumable journal.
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
finish
