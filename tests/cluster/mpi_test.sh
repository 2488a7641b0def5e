#!/usr/bin/env bash
# One study over MPI ranks (docs/CLUSTER.md): `mpirun -n P basin run` at P = 2 and 3 writes the
# file of a single-process run (/samples byte-identical, tables equal up to created_utc), also
# for a shard; errors found before any work end the whole job with exit 2 instead of hanging;
# a job whose worker rank is killed with SIGKILL mid-way, or whose mpirun gets SIGTERM, leaves
# a journal with the finished runs, and `mpirun ... --resume` finishes it with the same file.
#
# Skipped (exit 77, shown by ctest as skipped) when mpirun is missing or this basin was built
# without MPI (BASIN_MPI=OFF). As root, Open MPI needs OMPI_ALLOW_RUN_AS_ROOT; 2 cores need
# --oversubscribe for 3 ranks.
#
# Usage: mpi_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail

basin=${1:?usage: mpi_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: mpi_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../support/harness.sh"
source "$here/common.sh"
require_mpi "$basin"
export OMPI_MCA_rmaps_base_oversubscribe=1  # 3 ranks on 2 cores
tiny="$here/../data/studies/tiny.toml"        # 100 samples × 2 sweep values
kill_study="$here/../data/studies/kill.toml"  # 2000 samples, a few seconds
enter_scratch "$scratch"

mpi() { timeout 300 mpirun "$@"; }

"$basin" run "$tiny" -o ref.h5 --quiet --threads 2 >/dev/null 2>&1
check "single-process reference" test -s ref.h5
for p in 2 3; do
  mpi -n $p "$basin" run "$tiny" -o "mpi_$p.h5" --threads 1 >"mpi_$p.log" 2>&1
  rc=$?
  check "mpirun -n $p basin run exits 0 (rc $rc)" test $rc -eq 0
  check "mpirun -n $p equals the single-process run" same_results ref.h5 "mpi_$p.h5"
  check "mpirun -n $p leaves no journal" test ! -e "mpi_$p.h5.partial"
done
check "mpirun -n 2: the summary is printed once" test "$(grep -c '^outcomes:' mpi_2.log)" -eq 1

# A shard under MPI is the same part file as without.
"$basin" run "$tiny" --shard 2/3 -o part_2.h5 --quiet >/dev/null 2>&1
mpi -n 2 "$basin" run "$tiny" --shard 2/3 -o mpi_part_2.h5 --quiet --threads 1 >/dev/null 2>&1
check "mpirun -n 2 --shard 2/3 writes the same part" same_results part_2.h5 mpi_part_2.h5

# Refused before any work: the job ends with exit 2 and the message, never hangs.
mpi -n 2 "$basin" run "$tiny" -o mpi_2.h5 --quiet >exists.log 2>&1
rc=$?
check "mpirun on an existing output exits 2 (rc $rc)" test $rc -eq 2
check "mpirun on an existing output: the message says so" grep -q "output file exists" exists.log
mpi -n 2 "$basin" run "$here/no_such_study.toml" -o none.h5 --quiet >missing.log 2>&1
rc=$?
check "mpirun on a missing config exits 2 (rc $rc)" test $rc -eq 2

# Kill a worker rank mid-way with SIGKILL; Open MPI then ends the job. The journal keeps the
# runs rank 0 had journaled; --resume (over MPI again) finishes with the same file.
"$basin" run "$kill_study" -o kill_ref.h5 --quiet --threads 2 >/dev/null 2>&1
# The killed jobs run with one lane (BASIN_SIMD=scalar: about 3x slower than the vector lanes,
# with the same bits) so that they are still running when the signal comes.
BASIN_SIMD=scalar mpirun -n 2 "$basin" run "$kill_study" -o kill.h5 --quiet --threads 1 \
  >kill.log 2>&1 &
launcher=$!
victim=""
for _ in $(seq 1 1000); do
  size=$(stat -c %s kill.h5.partial 2>/dev/null || echo 0)
  if ((size > 400000)); then
    for c in $(pgrep -P "$launcher"); do
      if tr '\0' '\n' <"/proc/$c/environ" 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=1"; then
        victim=$c
      fi
    done
    break
  fi
  sleep 0.01
done
check "found the worker rank's process" test -n "$victim"
[[ -n $victim ]] && kill -KILL "$victim"
wait "$launcher"
rc=$?
check "the job ends when a rank is killed (rc $rc)" test $rc -ne 0
check "killed job: no results file" test ! -e kill.h5
check "killed job: the journal remains" test -s kill.h5.partial
mpi -n 2 "$basin" run "$kill_study" -o kill.h5 --resume --threads 1 >resume.log 2>&1
rc=$?
check "mpirun --resume after the kill exits 0 (rc $rc)" test $rc -eq 0
now=$(sed -n 's/.* runs (\([0-9]*\) now).*/\1/p' resume.log)
check "the resume ran only the missing runs (${now:-?} of 2000)" test -n "$now" -a "${now:-2000}" -lt 2000
check "killed and resumed MPI job equals the single-process run" same_results kill_ref.h5 kill.h5

# SIGTERM to mpirun (what scancel and a time limit send): the job ends, the journal stays, and
# --resume finishes it to the same file. Open MPI takes up to a few seconds to end the ranks,
# so this job is six times as long.
"$basin" run "$kill_study" --samples 12000 -o term_ref.h5 --quiet --threads 2 >/dev/null 2>&1
BASIN_SIMD=scalar mpirun -n 2 "$basin" run "$kill_study" --samples 12000 -o term.h5 --quiet \
  --threads 1 >term.log 2>&1 &
launcher=$!
for _ in $(seq 1 1000); do
  size=$(stat -c %s term.h5.partial 2>/dev/null || echo 0)
  ((size > 400000)) && break
  sleep 0.01
done
kill -TERM "$launcher"
wait "$launcher"
rc=$?
check "SIGTERM to mpirun ends the job (rc $rc)" test $rc -ne 0 -a ! -e term.h5
check "SIGTERM to mpirun: the journal remains" test -s term.h5.partial
mpi -n 2 "$basin" run "$kill_study" --samples 12000 -o term.h5 --resume --quiet --threads 1 \
  >term_resume.log 2>&1
rc=$?
check "mpirun --resume after SIGTERM exits 0 (rc $rc)" test $rc -eq 0
check "SIGTERMed and resumed MPI job equals the single-process run" same_results term_ref.h5 term.h5

finish
