#!/usr/bin/env bash
# The conventions every subcommand shares (engine/cli/options.hpp, docs/MODEL.md#command-line):
# --version at the top level and in every subcommand, -j for --threads and -q for --quiet,
# `-` for a study config read from stdin wherever a config is read, and a missing results
# file is exit 2 (bad input, like a missing config) with a message naming it, while a file
# that exists but is not a results file stays exit 3.
#
# Usage: conventions_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail

basin=${1:?usage: conventions_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: conventions_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
source "$here/../support/harness.sh"
enter_scratch "$scratch"

has() {
  if grep -Eq -- "$2" "$1"; then ok "$3"; else bad "$3: no /$2/ in $1: $(head -c 300 "$1")"; fi
}

# --- --version everywhere -------------------------------------------------------------------
expect 0 "basin --help" --help
subcommands=$(sed -n '/^Subcommands:/,$p' out.txt | sed -n 's/^  \([a-z][a-z_-]*\) .*/\1/p')
[[ -n $subcommands ]] || bad "no subcommands found in basin --help"
expect 0 "basin --version" --version
version=$(cat out.txt)
[[ $version =~ ^basin\ [0-9] ]] && ok "basin --version: $version" || bad "version '$version'"
for c in $subcommands; do
  expect 0 "basin $c --version" "$c" --version
  [[ $(cat out.txt) == "$version" ]] && ok "basin $c --version prints '$version'" ||
    bad "basin $c --version printed '$(cat out.txt)'"
done

# --- -j and -q ------------------------------------------------------------------------------
cat >tiny.toml <<'TOML'
[study]
name = "tiny"
samples = 8
seed = 3
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
[integrator]
t_final = 30.0
TOML
expect 0 "run -j 1 -q" run tiny.toml -o j1.h5 -j 1 -q
test ! -s err.txt && ok "-q: nothing on stderr" || bad "-q: stderr: $(head -c 300 err.txt)"
expect 0 "run --threads 2 --quiet" run tiny.toml -o j2.h5 --threads 2 --quiet
/usr/bin/python3 - j1.h5 j2.h5 <<'PY' && ok "-j 1 and --threads 2 give the same samples" ||
import sys, h5py, numpy as np
a, b = (h5py.File(p, "r") for p in sys.argv[1:])
for k in a["samples"]:
    assert a["samples"][k][()].tobytes() == b["samples"][k][()].tobytes(), k
assert a.attrs["overrides"] == "" and a.attrs["config_resolved"] == b.attrs["config_resolved"]
PY
  bad "-j 1 and --threads 2 differ"
expect 2 "run -j 0 is refused" run tiny.toml -o j0.h5 -j 0 -q
run_help=$("$basin" run --help)
[[ $run_help == *"-j,--threads"* && $run_help == *"-q,--quiet"* ]] &&
  ok "run --help lists -j,--threads and -q,--quiet" || bad "run --help: $run_help"

# --- `-` reads the config from stdin --------------------------------------------------------
"$basin" validate - <tiny.toml >out.txt 2>err.txt && ok "validate - (stdin)" ||
  bad "validate -: $(cat err.txt)"
has out.txt "valid" "validate - says valid"
"$basin" run - -o stdin.h5 -q <tiny.toml >out.txt 2>err.txt && ok "run - (stdin)" ||
  bad "run -: $(cat err.txt)"
/usr/bin/python3 - j1.h5 stdin.h5 <<'PY' && ok "run - gives the same samples as the file" ||
import sys, h5py, numpy as np
a, b = (h5py.File(p, "r") for p in sys.argv[1:])
for k in a["samples"]:
    assert a["samples"][k][()].tobytes() == b["samples"][k][()].tobytes(), k
PY
  bad "run - differs from run tiny.toml"
"$basin" equilibria - <tiny.toml >out.txt 2>err.txt && ok "equilibria - (stdin)" ||
  bad "equilibria -: $(cat err.txt)"
printf '[study]\nsamples = "many"\n' | "$basin" validate - >out.txt 2>err.txt
rc=$?
((rc == 2)) && ok "validate - of a bad config: exit 2" || bad "validate - bad config: exit $rc"
has err.txt "<stdin>:2" "the error names <stdin> and the line"

# --- a missing results file is exit 2 -------------------------------------------------------
for args in "inspect absent.h5" "inspect absent.h5 --json" "replay absent.h5 0" \
  "check absent.h5" "compare absent.h5 j1.h5" "compare j1.h5 absent.h5" \
  "compare --paired absent.h5 j1.h5"; do
  # shellcheck disable=SC2086
  expect 2 "$args: missing file" $args
  has err.txt "absent\.h5: no such results file" "$args: the message names the file"
done
mkdir adir
expect 2 "inspect a directory" inspect adir
echo "not hdf5" >notes.h5
expect 3 "inspect a file that is not HDF5 (exists: I/O error)" inspect notes.h5

# --- inspect reads the files of older formats (data/*.h5 are format 1) ---------------------
for f in "$root"/data/*.h5 "$root"/data/reference/ref_sweep_rk4.h5; do
  name=$(basename "$f")
  expect 0 "inspect $name" inspect "$f"
  expect 0 "inspect --json $name" inspect "$f" --json
  /usr/bin/python3 - out.txt <<'PY' && ok "inspect --json $name: schema 2, nine outcome counts" ||
import json, sys
d = json.load(open(sys.argv[1]))
assert d["schema_version"] == 2 and d["study"], d
summary = d["pooled"] if "sweep" in d else d
assert len(summary["counts"]) == 9 and "p_converged" in summary, summary
assert "sweep" not in d or ("p_converged" not in d and
                            all(len(r["counts"]) == 9 and "t_settle_p50" in r
                                for r in d["sweep"]["rows"])), d
PY
    bad "inspect --json $name: $(head -c 300 out.txt)"
done
finish
