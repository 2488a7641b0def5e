#!/usr/bin/env bash
# Peak resident memory of `basin run` as the number of samples grows (the requirement: "memory
# stays flat as samples grow"; results in docs/TESTING.md). Runs one short study (law 1.4,
# t_final = 20 s, so each run is cheap and the per-sample bookkeeping dominates) at each sample
# count on 2 threads, under GNU time, and prints the peak RSS, the wall time and the size of
# the results file.
#
# Usage: bench/rss.sh [BASIN_EXE] [SAMPLE_COUNTS...]
#   BASIN_EXE      default: build/basin
#   SAMPLE_COUNTS  default: 100000 1000000 (1e6 takes a few minutes on 2 cores)
# Environment: THREADS (default 2), KEEP=1 keeps the scratch directory, CONVERGING=1 starts
#   every run within 1 deg of the target at rest, so that every run converges (most within a
#   few steps) and the memory the summary keeps per converged run (its settling time) shows.
# Needs GNU time (/usr/bin/time, Debian package `time`; scripts/setup.sh installs it).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
basin=${1:-$here/../build/basin}
shift || true
counts=("$@")
((${#counts[@]})) || counts=(100000 1000000)
threads=${THREADS:-2}

if [[ ! -x $basin ]]; then
  echo "rss.sh: $basin is not an executable; build first (scripts/build.sh)" >&2
  exit 2
fi
[[ -x /usr/bin/time ]] || { echo "rss.sh: needs GNU time: apt-get install time" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/tmp}/basin_rss.XXXXXX")
[[ ${KEEP:-0} == 1 ]] || trap 'rm -rf "$work"' EXIT

cat >"$work/rss.toml" <<'EOF'
# bench/rss.sh: a short study whose runs are cheap, so that memory per sample shows.
[study]
name = "rss"
samples = 1000
seed = 1

[orbit]
omega0 = 1.0

[plant]
model = "rigid"
inertia = [4.0, 5.0, 6.0]

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = 13.0
kd = 1.0

[initial]
attitude = ATTITUDE
omega_rel = { dist = "normal", mean = 0.0, sigma = OMEGA_SIGMA }

[integrator]
method = "dopri5"
rtol = 1e-8
atol = 1e-11
t_final = 20.0

[convergence]
angle_tol_deg = 0.5
rate_tol = 1e-3
dwell = 5.0
EOF

if [[ ${CONVERGING:-0} == 1 ]]; then
  sed -i -e 's/ATTITUDE/{ dist = "ball", max_angle_deg = 1.0 }/' -e 's/OMEGA_SIGMA/0.0001/' \
    "$work/rss.toml"
else
  sed -i -e 's/ATTITUDE/"uniform"/' -e 's/OMEGA_SIGMA/0.1/' "$work/rss.toml"
fi

printf '%-10s %8s %14s %12s %14s %12s\n' \
  samples threads "peak RSS [MB]" "wall [s]" "runs/s" "file [MB]"
for n in "${counts[@]}"; do
  out="$work/rss_$n.h5"
  /usr/bin/time -v -o "$work/time_$n.txt" "$basin" run "$work/rss.toml" -o "$out" \
    --samples "$n" --threads "$threads" --quiet >"$work/run_$n.log" 2>&1 || {
    echo "rss.sh: basin run --samples $n failed:" >&2
    cat "$work/run_$n.log" "$work/time_$n.txt" >&2
    exit 3
  }
  rss_kb=$(sed -n 's/^[[:space:]]*Maximum resident set size (kbytes): //p' "$work/time_$n.txt")
  wall=$(sed -n 's/^[[:space:]]*Elapsed (wall clock) time ([^)]*): //p' "$work/time_$n.txt")
  # h:mm:ss or m:ss → seconds.
  secs=$(echo "$wall" | awk -F: '{ s = 0; for (i = 1; i <= NF; i++) s = s * 60 + $i; print s }')
  size=$(stat -c %s "$out")
  awk -v n="$n" -v th="$threads" -v kb="$rss_kb" -v s="$secs" -v b="$size" 'BEGIN {
    printf "%-10s %8s %14.1f %12.1f %14.0f %12.1f\n", n, th, kb / 1024, s, n / s, b / 1048576 }'
  # The outcome mix, so that what the study exercised is on record with its memory.
  "$basin" inspect "$out" --json | /usr/bin/python3 -c '
import json, sys
d = json.load(sys.stdin)
print("           outcomes:", ", ".join(f"{k} {v}" for k, v in d["counts"].items() if v))' || true
  rm -f "$out"
done
