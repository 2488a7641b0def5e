#!/usr/bin/env bash
# The command line of `basin compare`, `basin check` and `basin plan` (docs/STATISTICS.md,
# docs/MODEL.md#command-line): exit codes (0 success, 1 a significant difference or a failed
# requirement, 2 bad usage or incompatible studies or no requirements, 3 a file that cannot be
# read), --json output that parses, and the run counts of `plan`.
#
# False-alarm rate: one comparison here expects "compatible" for the same study run with two
# fixed seeds; a correct engine fails it with probability <= 0.01 (Holm at alpha = 0.01) over
# the choice of seeds. The seeds are fixed, so the test is deterministic. Every other case is
# decided by the arguments alone, or by differences (K = 5 against K = 13, a settling time
# of 1 s against runs that settle in about 90 s) far beyond any sampling noise.
#
# Usage: compare_cli_test.sh BASIN_EXE SCRATCH_DIR   (env BASIN_SOURCE_DIR: the source tree)
set -uo pipefail

basin=${1:?usage: compare_cli_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: compare_cli_test.sh BASIN_EXE SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
src=${BASIN_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
demo="$src/studies/requirements_demo.toml"
py=/usr/bin/python3

source "$(cd "$(dirname "$0")" && pwd)/../support/harness.sh"
enter_scratch "$scratch"


# has FILE PATTERN DESCRIPTION: the file contains the (extended regular expression) pattern.
has() {
  if grep -Eq -- "$2" "$1"; then ok "$3"; else bad "$3: no /$2/ in $1: $(head -c 300 "$1")"; fi
}
# json_is FILE EXPRESSION DESCRIPTION: FILE parses as one JSON object `j` and the Python
# EXPRESSION over it (which may span lines) is true.
json_is() {
  if "$py" -c 'import json, sys
j = json.load(open(sys.argv[1]))
sys.exit(0 if eval("(" + sys.argv[2] + ")") else 1)' "$1" "$2" 2>json_err.txt; then
    ok "$3"
  else
    bad "$3: \`$2\` is not true of $1: $(head -c 300 "$1") $(head -c 300 json_err.txt)"
  fi
}
# derive SRC DST KEY=VALUE...: a copy of a study with the line `KEY = ...` set to VALUE; the
# key must occur exactly once.
derive() {
  local from=$1 to=$2
  shift 2
  cp "$from" "$to"
  local kv key value
  for kv in "$@"; do
    key=${kv%%=*}
    value=${kv#*=}
    if (($(grep -c "^$key = " "$to") != 1)); then
      bad "derive $to: \`$key = \` does not occur exactly once in $from"
      return 1
    fi
    sed -i "s|^$key = .*|$key = $value|" "$to"
  done
}
# run_study TOML OUT: a quiet `basin run`.
run_study() {
  if ! "$basin" run "$1" -o "$2" --overwrite --quiet >/dev/null 2>run_err.txt; then
    bad "basin run $1: $(head -c 300 run_err.txt)"
    return 1
  fi
}

if [[ ! -f $demo ]]; then
  bad "missing $demo"
  echo "$passed passed, $failed failed"
  exit 1
fi

# --- results files ------------------------------------------------------------------------
# The demo study (300 runs, about 0.3 s) with its own seed, with another seed, with K = 5
# (condition 1.6 fails, about half the runs end at a spurious equilibrium), and with
# requirements that cannot be met.
derive "$demo" a.toml "seed=101" && run_study a.toml a.h5
derive "$demo" b.toml "seed=202" && run_study b.toml b.h5
derive "$demo" k5.toml "seed=303" "K=5.0" && run_study k5.toml k5.h5
derive "$demo" fast.toml "t_settle_max=1.0" && run_study fast.toml fast.h5
derive "$demo" certain.toml "p_converged_min=1.0" && run_study certain.toml certain.h5
derive "$demo" noreq.toml && sed -i '/^\[requirements\]/,$d' noreq.toml && run_study noreq.toml noreq.h5
echo "not an HDF5 file" >text.h5
"$py" -c 'import h5py, sys; h5py.File(sys.argv[1], "w").create_group("foo")' other.h5

# --- compare: exit 0 ----------------------------------------------------------------------
expect 0 "compare: the same study with another seed is compatible" compare b.h5 a.h5
has out.txt "study.seed" "compare: the report lists the seed as a difference"
has out.txt "verdict: compatible" "compare: the report says compatible"
expect 0 "compare --json: same study, another seed" compare --json b.h5 a.h5
json_is out.txt 'j["verdict"] == "compatible" and j["compatible"] and not j["significant_any"]' \
  "compare --json: verdict compatible"
json_is out.txt '[(d["key"], d["fatal"]) for d in j["differences"]] == [("study.seed", False)]' \
  "compare --json: the seed is the only difference and it is not fatal"
json_is out.txt 'j["alpha"] == 0.01 and j["confidence"] == 0.99' "compare --json: default alpha"
json_is out.txt 'all(0 <= t["p_value"] <= t["p_adjusted"] <= 1 for t in j["tests"]
                     if t["p_value"] is not None)' "compare --json: p-values and Holm p-values"
expect 0 "compare: a file against itself" compare --json a.h5 a.h5
json_is out.txt 'j["differences"] == [] and all(t["p_value"] in (None, 1) for t in j["tests"])' \
  "compare --json: a file against itself has no differences and every p-value is 1"
# All seven outcome codes are counted: a file with outcome 6 (settled_off_target) once wrote
# past a six-code array.
expect 0 "compare: a file with outcome 6 against itself" \
  compare "$src/data/reference/ref_full_state.h5" "$src/data/reference/ref_full_state.h5"
has out.txt "4 outcome categories" "compare: outcome 6 is one of the categories tested"
expect 0 "compare --alpha 0.05" compare --json --alpha 0.05 b.h5 a.h5
json_is out.txt 'j["alpha"] == 0.05' "compare --json reports the --alpha it used"

# --- compare: exit 1 ----------------------------------------------------------------------
expect 1 "compare --force: K = 5 against K = 13 is significant" compare --force k5.h5 a.h5
has out.txt "DIFFERENT" "compare: the report says DIFFERENT"
expect 1 "compare --force --json: K = 5 against K = 13" compare --force --json k5.h5 a.h5
json_is out.txt 'j["verdict"] == "different" and j["forced"] and j["significant_any"]' \
  "compare --json: verdict different"
json_is out.txt 'any(t["test"] == "p_converged" and t["significant"] for t in j["tests"])' \
  "compare --json: P(converged) is significantly different"

# --- compare: exit 2 ----------------------------------------------------------------------
expect 2 "compare: a changed gain is refused without --force" compare k5.h5 a.h5
has out.txt "control.K" "compare: the refusal names control.K"
has err.txt "--force" "compare: the refusal suggests --force"
expect 2 "compare --json: a changed gain is refused" compare --json k5.h5 a.h5
json_is out.txt 'j["verdict"] == "incompatible" and not j["compatible"] and j["tests"] == []
                 and any(d["key"] == "control.K" and d["fatal"] for d in j["differences"])' \
  "compare --json: verdict incompatible, control.K fatal"
if [[ -f $src/data/sweep_krel_principal.h5 ]]; then
  expect 2 "compare --force: a sweep against a study without one (structural)" \
    compare --force a.h5 "$src/data/sweep_krel_principal.h5"
else
  bad "missing $src/data/sweep_krel_principal.h5 (data/make_baselines.sh makes it)"
fi
expect 2 "compare: one file only" compare a.h5
expect 2 "compare: no arguments" compare
expect 2 "compare: unknown option" compare --bogus b.h5 a.h5
for alpha in 0 1 1.5 -0.1 abc; do
  expect 2 "compare --alpha $alpha" compare --alpha "$alpha" b.h5 a.h5
done
has err.txt "alpha" "compare: the --alpha error names the option"

# --- compare: a missing file is exit 2, an unreadable one exit 3 --------------------------
expect 2 "compare: missing new file" compare missing.h5 a.h5
has err.txt "missing.h5" "compare: the error names the missing file"
expect 2 "compare: missing baseline" compare a.h5 missing.h5
expect 3 "compare: a text file" compare text.h5 a.h5
has err.txt "text.h5" "compare: the error names the unreadable file"
expect 3 "compare: an HDF5 file that is not a basin results file" compare a.h5 other.h5

# --- check --------------------------------------------------------------------------------
expect 0 "check: requirements_demo meets its requirements" check a.h5
has out.txt "PASS" "check: the report says PASS"
expect 0 "check --json" check --json a.h5
json_is out.txt 'j["pass"] and j["has_requirements"] and len(j["verdicts"]) == 2
                 and all(v["pass"] for v in j["verdicts"])' "check --json: both requirements pass"
json_is out.txt '[v["bound"] for v in j["verdicts"] if v["requirement"] == "p_converged_min"]
                 [0] >= 0.99' "check --json: the Clopper-Pearson lower bound is >= 0.99"
expect 1 "check: t_settle_max = 1 s cannot be met" check fast.h5
has out.txt "FAIL" "check: the report says FAIL"
expect 1 "check --json: t_settle_max = 1 s" check --json fast.h5
json_is out.txt 'not j["pass"] and [v["requirement"] for v in j["verdicts"] if not v["pass"]]
                 == ["t_settle_max"]' "check --json: only the settling-time requirement fails"
expect 1 "check: p_converged_min = 1 cannot be shown by finitely many runs" check certain.h5
expect 2 "check: a study without [requirements]" check noreq.h5
has err.txt "requirements" "check: the error says what to add"
expect 2 "check: missing file" check missing.h5
expect 3 "check: a text file" check text.h5
expect 2 "check: no file" check

# --- plan ---------------------------------------------------------------------------------
expect 0 "plan --p 0.99 --confidence 0.95" plan --p 0.99 --confidence 0.95
has out.txt "^299 runs" "plan: 299 runs for 0.99 at 95 %"
expect 0 "plan --p 0.95 --confidence 0.95" plan --p 0.95 --confidence 0.95
has out.txt "^59 runs" "plan: 59 runs for 0.95 at 95 %"
expect 0 "plan --p 0.95 (default confidence 0.95)" plan --p 0.95
has out.txt "^59 runs" "plan: the default confidence is 0.95"
expect 0 "plan --failures 1" plan --p 0.99 --confidence 0.95 --failures 1 --json
json_is out.txt 'j["runs"] == 473 and j["failures"] == 1' "plan --json: 473 runs with one failure"
for bad_args in "--p 0" "--p 1" "--p 1.5" "--p 0.99 --confidence 1" "--p 0.99 --confidence 0" \
  "--p abc" ""; do
  # shellcheck disable=SC2086  # the arguments are meant to split
  expect 2 "plan $bad_args" plan $bad_args
done

finish
