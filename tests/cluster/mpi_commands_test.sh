#!/usr/bin/env bash
# Commands under an MPI launcher (docs/CLUSTER.md): `mpirun -n 2 basin merge` writes the merged
# file once and exits 0 (rank 0 merges, the other ranks do nothing); `mpirun -n 2 basin
# falsify` does not run the search twice: it is refused (exit 2) saying to run it as one
# process; `mpirun -n 2 basin run --resume` of a complete output of the same study exits 0 at
# once ("already complete"), the worker ranks released, no hang.
# Skipped (exit 77) without mpirun or in a build without MPI, like mpi_test.sh.
# Usage: mpi_commands_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail
basin=${1:?usage: mpi_commands_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: mpi_commands_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../support/harness.sh"
source "$here/common.sh"
require_mpi "$basin"
tiny="$here/../data/studies/tiny.toml"
enter_scratch "$scratch"
mpi() { timeout 300 mpirun "$@"; }

for k in 1 2; do "$basin" run "$tiny" --shard "$k/2" -o "p$k.h5" --quiet >/dev/null 2>&1 || bad "shard $k"; done
"$basin" merge ref.h5 p1.h5 p2.h5 --quiet >/dev/null 2>&1 || bad "the merge without MPI failed"
mpi -n 2 "$basin" merge m.h5 p1.h5 p2.h5 --quiet >out.txt 2>err.txt
rc=$?
((rc == 0)) && ok "mpirun -n 2 basin merge: exit 0" || bad "mpirun -n 2 merge: exit $rc; $(head -c 300 err.txt)"
check "the merged file equals the one of a plain merge" same_results m.h5 ref.h5
[[ $(grep -c '^file: ' out.txt) == 1 ]] && ok "the summary is printed once" || bad "stdout: $(cat out.txt)"

"$basin" run "$tiny" -o whole.h5 --quiet >/dev/null 2>&1 || bad "the whole run failed"
cp whole.h5 whole.orig
mpi -n 2 "$basin" run "$tiny" -o whole.h5 --resume >out.txt 2>err.txt
rc=$?
((rc == 0)) && grep -q "already complete" err.txt && ok "mpirun -n 2 run --resume of a complete output: exit 0, already complete" ||
  bad "mpirun --resume of a complete output: exit $rc; $(head -c 300 err.txt)"
check "... the output is untouched" cmp -s whole.h5 whole.orig

cp "$here/../data/studies/falsify_tiny.toml" fz.toml
mpi -n 2 "$basin" falsify fz.toml --quiet >out.txt 2>err.txt
rc=$?
((rc == 2)) && ok "mpirun -n 2 basin falsify: refused (exit 2)" || bad "mpirun -n 2 falsify: exit $rc"
[[ $(grep -c '^claim ' out.txt) == 0 ]] && ok "the search did not run" || bad "stdout: $(head -c 300 out.txt)"
grep -q "one process" err.txt && ok "says to run it as one process" || bad "stderr: $(head -c 300 err.txt)"
finish
