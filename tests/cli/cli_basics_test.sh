#!/usr/bin/env bash
# The command line (docs/MODEL.md#command-line): help texts, exit codes (0 success, 1 a check
# failed, 2 bad usage or invalid input, 3 runtime or I/O error), messages that name the file,
# and `inspect --json` output that parses as JSON on stdout.
#
# Usage: cli_basics_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail

basin=${1:?usage: cli_basics_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: cli_basics_test.sh BASIN_EXE SCRATCH_DIR}
# The tests change into the scratch directory: make the executable's path absolute first.
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
if ! command -v "$basin" >/dev/null; then
  echo "$1: not an executable"
  echo "0 passed, 1 failed"
  exit 1
fi
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
data="$here/../data"
py=/usr/bin/python3

source "$(cd "$(dirname "$0")" && pwd)/../support/harness.sh"
enter_scratch "$scratch"

# has FILE PATTERN DESCRIPTION: the file contains the (extended regular expression) pattern.
has() {
  if grep -Eq -- "$2" "$1"; then ok "$3"; else bad "$3: no /$2/ in $1: $(head -c 300 "$1")"; fi
}

# --- help ---------------------------------------------------------------------------------
expect 0 "basin --help" --help
has out.txt "Usage" "basin --help prints a usage line"
cp out.txt help.txt
for c in run validate inspect replay; do
  has help.txt "^ +$c " "basin --help lists \`$c\`"
done
expect 0 "basin --version" --version
has out.txt "^basin [0-9]" "basin --version prints the version"

# Every subcommand that --help lists explains itself.
subcommands=$(sed -n '/^Subcommands:/,$p' help.txt | sed -n 's/^  \([a-z][a-z_-]*\) .*/\1/p')
[[ -n $subcommands ]] || bad "no subcommands found in basin --help"
for c in $subcommands; do
  expect 0 "basin $c --help" "$c" --help
  has out.txt "Usage" "basin $c --help prints a usage line"
done
expect 0 "basin run --help" run --help
for opt in -o --threads --samples --resume --overwrite --quiet; do
  has out.txt "$opt" "basin run --help documents $opt"
done
expect 0 "basin replay --help" replay --help
has out.txt "--trajectory" "basin replay --help documents --trajectory"
expect 0 "basin inspect --help" inspect --help
has out.txt "--json" "basin inspect --help documents --json"

# --- bad usage: exit 2 ----------------------------------------------------------------------
expect 2 "no subcommand" 
expect 2 "unknown subcommand" frobnicate
expect 2 "unknown option" run --bogus "$root/studies/quickstart.toml"
expect 2 "run without a study" run
expect 2 "validate without a study" validate
expect 2 "inspect without a file" inspect
expect 2 "replay without an index" replay some.h5
expect 2 "replay with a non-numeric index" replay some.h5 abc
expect 2 "run --threads 0" run "$root/studies/quickstart.toml" --threads 0 -o t0.h5
expect 2 "run --samples 0" run "$root/studies/quickstart.toml" --samples 0 -o s0.h5
test ! -e t0.h5 -a ! -e t0.h5.partial -a ! -e s0.h5 -a ! -e s0.h5.partial &&
  ok "bad usage creates no output" || bad "bad usage created an output file"

# --- validate -------------------------------------------------------------------------------
expect 0 "basin validate studies/quickstart.toml" validate "$root/studies/quickstart.toml"
has out.txt "valid" "validate says the quickstart is valid"
has out.txt "2000" "validate prints the number of runs of the quickstart"
for f in "$data"/studies/*.toml; do
  expect 0 "basin validate tests/data/studies/$(basename "$f")" validate "$f"
done
expect 2 "validate a config with a negative gain" validate "$data/invalid_configs/K_negative.toml"
has err.txt "K_negative.toml:[0-9]+:[0-9]+" "the message names file:line:column"
has err.txt "control\.K" "the message names the key"
expect 2 "validate a missing config" validate missing.toml
has err.txt "missing\.toml" "the message names the missing config"
expect 2 "run an invalid config" run "$data/invalid_configs/K_negative.toml" -o bad.h5
test ! -e bad.h5 -a ! -e bad.h5.partial && ok "an invalid config creates no output" ||
  bad "an invalid config created an output file"

# --- run, inspect ---------------------------------------------------------------------------
study="$data/studies/dispersed.toml"
expect 0 "run a small study quietly" run "$study" -o small.h5 --samples 40 --threads 2 --quiet
test ! -s err.txt && ok "--quiet: nothing on stderr" ||
  bad "--quiet printed: $(head -c 300 err.txt)"
has out.txt "converged" "run prints the summary on stdout"
test -s small.h5 -a ! -e small.h5.partial && ok "run leaves the final file and no partial" ||
  bad "run did not leave exactly the final file"
expect 0 "run with progress" run "$study" -o small2.h5 --samples 40 --threads 2
has err.txt "40/40" "progress on stderr (not a terminal) shows done/total"
has err.txt "runs/s" "progress shows the rate"
has err.txt "small2\.h5" "the closing line names the output file"

expect 0 "inspect a results file" inspect small.h5
has out.txt "P\(converged\)" "inspect prints P(converged)"
has out.txt "runs: 40" "inspect prints the number of runs"
expect 0 "inspect --json" inspect small.h5 --json
test ! -s err.txt && ok "inspect --json: nothing on stderr" || bad "inspect --json wrote to stderr"
json_ok() {
  "$py" - out.txt <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["n_samples"] == 40, d["n_samples"]
assert d["complete"] is True
assert sum(d["counts"].values()) == 40, d["counts"]
assert set(d["counts"]) == {"converged", "spurious_equilibrium", "not_settled", "diverged",
                            "integrator_failure", "timeout", "settled_off_target", "drifting",
                            "settled_on_forced_orbit"}, d["counts"]
p = d["p_converged"]
assert abs(p - d["counts"]["converged"] / 40) < 1e-12, p
assert d["ci_low"] <= p <= d["ci_high"], (d["ci_low"], p, d["ci_high"])
EOF
}
json_ok && ok "inspect --json parses as JSON with consistent counts" ||
  bad "inspect --json output is not the summary"
"$py" -c 'import json,sys; json.load(sys.stdin)' <out.txt &&
  ok "inspect --json: json.load(stdin)" ||
  bad "inspect --json: json.load(stdin) failed"

# --- runtime and I/O errors: exit 3, naming the file --------------------------------------
echo "this is not HDF5" >notes.h5
expect 3 "inspect a non-HDF5 file" inspect notes.h5
has err.txt "notes\.h5" "the message names the non-HDF5 file"
expect 3 "inspect --json a non-HDF5 file" inspect notes.h5 --json
test ! -s out.txt && ok "inspect --json of a bad file prints nothing on stdout" ||
  bad "inspect --json of a bad file printed on stdout"
expect 2 "inspect a missing file (bad input, like a missing config)" inspect absent.h5
has err.txt "absent\.h5" "the message names the missing file"
"$py" -c 'import h5py; f = h5py.File("foreign.h5", "w"); f["x"] = [1, 2, 3]'
expect 3 "inspect an HDF5 file that is not a basin results file" inspect foreign.h5
has err.txt "foreign\.h5" "the message names the foreign file"
expect 3 "replay a non-HDF5 file" replay notes.h5 0
has err.txt "notes\.h5" "the replay message names the file"
expect 2 "replay an index past the end" replay small.h5 40
has err.txt "small\.h5" "the out-of-range message names the file"
has err.txt "40" "the out-of-range message names the index"
expect 0 "replay the last row" replay small.h5 39

finish
