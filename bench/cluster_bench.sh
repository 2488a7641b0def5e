#!/usr/bin/env bash
# Cluster benchmarks (docs/CLUSTER.md#measured): not a test; run it on a quiet machine, alone.
#
#  1. MPI efficiency: `mpirun -n 2 basin run --threads 1` against one process with
#     `--threads 2`, on the kill-test study (law 1.4, mixed outcomes, no sweep) at SAMPLES runs;
#     REPEAT alternating runs of each variant, medians of the wall and the CPU time (user + sys,
#     ranks included); efficiency = T(1 process, 2 threads) / T(variant).
#  2. Merge overhead: a cheap study (one orbit's first second, so a run costs microseconds) of
#     MERGE_ROWS rows run as 4 shards, then `basin merge` timed; reported per million rows,
#     next to the time the unsharded run spends after its last run (tables and HDF5 file),
#     which is the work a merge repeats.
#
# Usage: bench/cluster_bench.sh [BASIN_EXE]
#        (env: SAMPLES=8000 REPEAT=3 MERGE_ROWS=1000000; MERGE_ROWS=0 skips the merge part,
#        EFFICIENCY=0 the MPI part)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
basin=${1:-$here/../build/basin}
basin="$(cd "$(dirname "$basin")" && pwd)/$(basename "$basin")"
samples=${SAMPLES:-8000}
repeat=${REPEAT:-3}
merge_rows=${MERGE_ROWS:-1000000}
work=$(mktemp -d /tmp/basin_cluster_bench.XXXXXX)
trap 'rm -rf "$work"' EXIT
cd "$work"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1

seconds() {  # runs "$@" and prints its wall time in seconds
  local t0 t1
  t0=$(date +%s.%N)
  "$@" >/dev/null 2>&1
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }'
}
timed() {  # runs "$@" and prints "wall cpu" (cpu = user + sys of it and every rank it waited for)
  rm -f out.h5 out.h5.partial
  /usr/bin/time -f "%e %U %S" -o t.txt "$@" >/dev/null 2>&1
  awk '{ printf "%.3f %.3f", $1, $2 + $3 }' t.txt
}
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)"
study="$here/../tests/data/studies/kill.toml"
# The variants alternate, so that a change of the machine's load hits all of them alike.
declare -A wall=() cpu=()
names=(single mpi1 mpi_default)
[[ ${EFFICIENCY:-1} == 0 ]] && repeat=0
for ((i = 0; i < repeat; i++)); do
  for v in "${names[@]}"; do
    case $v in
      single) r=$(timed "$basin" run "$study" --samples "$samples" -o out.h5 --quiet --threads 2) ;;
      mpi1) r=$(timed mpirun -n 2 "$basin" run "$study" --samples "$samples" -o out.h5 --quiet --threads 1) ;;
      mpi_default) r=$(timed mpirun -n 2 "$basin" run "$study" --samples "$samples" -o out.h5 --quiet) ;;
    esac
    wall[$v]+="${r% *} "
    cpu[$v]+="${r#* } "
  done
done
med() { tr ' ' '\n' <<<"$1" | grep . | median; }
if ((repeat > 0)); then
ws=$(med "${wall[single]}") cs=$(med "${cpu[single]}")
echo "MPI efficiency, $samples runs of tests/data/studies/kill.toml, median of $repeat alternating runs:"
echo "  wall times [s]: single ${wall[single]}| mpi -n 2 ${wall[mpi1]}| mpi default ${wall[mpi_default]}"
for v in "${names[@]}"; do
  w=$(med "${wall[$v]}") c=$(med "${cpu[$v]}")
  label=$v
  [[ $v == single ]] && label="1 process, --threads 2"
  [[ $v == mpi1 ]] && label="mpirun -n 2, --threads 1 per rank"
  [[ $v == mpi_default ]] && label="mpirun -n 2, default threads (2 per rank)"
  awk -v l="$label" -v w="$w" -v c="$c" -v ws="$ws" -v cs="$cs" 'BEGIN {
    printf "  %-42s wall %7.2f s  cpu %7.2f s   efficiency: wall %.2f, cpu %.2f\n", l, w, c, ws / w, cs / c }'
done
fi
((merge_rows > 0)) || exit 0

cat >cheap.toml <<'TOML'
# A study whose runs cost microseconds: the merge benchmark's rows.
[study]
name = "cheap"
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
K_rel = 2.0
kd = 1.0
model_inertia = "exact"

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }

[integrator]
method = "rk4"
fixed_step = 0.5
t_final = 1.0

[convergence]
angle_tol_deg = 3.0
rate_tol = 1e-2
dwell = 0.5
TOML
"$basin" run cheap.toml --samples "$merge_rows" -o whole.h5 --threads 2 --overwrite >whole.log 2>&1
for k in 1 2 3 4; do
  "$basin" run cheap.toml --samples "$merge_rows" --shard "$k/4" -o "part_$k.h5" --quiet \
    --threads 2 >/dev/null 2>&1
done
t_merge=$(seconds "$basin" merge merged.h5 part_1.h5 part_2.h5 part_3.h5 part_4.h5 --quiet)
# The unsharded run's own final phase: from its last run to the file (tables + HDF5 write).
"$basin" run cheap.toml --samples "$merge_rows" -o final.h5 --threads 2 >/dev/null 2>&1 &
pid=$!
rows=0
while kill -0 "$pid" 2>/dev/null; do
  [[ -e final.h5.partial ]] || { sleep 0.01; continue; }
  sz=$(stat -c %s final.h5.partial 2>/dev/null || echo 0)
  rec=$(od -An -t u4 -j 12 -N 4 final.h5.partial 2>/dev/null | tr -d ' ')
  if [[ -n $rec && $rec -gt 0 ]] && ((sz / rec >= merge_rows)); then break; fi
  sleep 0.01
done
t0=$(date +%s.%N)
# The tables are built before the temporary file is created, the HDF5 file written after.
while kill -0 "$pid" 2>/dev/null && [[ ! -e final.h5.tmp && ! -e final.h5 ]]; do sleep 0.01; done
t1=$(date +%s.%N)
wait "$pid"
t_final=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.3f", b - a }')
t_tables=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }')
part_mb=$(du -cm part_*.h5 | tail -1 | cut -f1)
echo "merge of 4 parts, $merge_rows rows ($part_mb MB of parts):"
awk -v t="$t_merge" -v f="$t_final" -v tt="$t_tables" -v n="$merge_rows" 'BEGIN {
  printf "  basin merge:                          %7.2f s  = %.2f s per million rows\n", t, t / n * 1e6
  printf "  unsharded run after its last run:     %7.2f s  = %.2f s per million rows\n", f, f / n * 1e6
  printf "    of which the tables:                %7.2f s, the HDF5 file and summary %.2f s\n", tt, f - tt
  printf "  merge overhead beyond the run itself: %7.2f s per million rows\n", (t - f) / n * 1e6
}'
echo "  identical to the unsharded run: $(h5diff -q whole.h5 merged.h5 /samples && echo yes || echo NO)"
