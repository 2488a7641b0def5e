#!/usr/bin/env bash
# Studies that stop when decided (docs/STATISTICS.md#studies-that-stop-when-decided):
# `basin run --until RULE` stops at the first block of 100 runs where the rule holds, judged by
# anytime-valid confidence sequences. The stop row is a function of the rows alone (1 and 2
# threads stop at the same row and write the same /samples); the file records the rule, the
# blocks and the final interval; the journal stays, so `--resume` continues under a tighter
# rule (its first rows unchanged) or without one to the end (the same /samples as a plain run
# of all the samples). `check` judges a stopped file by the sequences and agrees with what the
# runner stopped on; `compare` of stopped files is anytime-valid. Rules a study cannot follow
# are exit 2 before any work.
#
# Usage: until_test.sh BASIN_EXE SCRATCH_DIR   (env BASIN_SOURCE_DIR: the source tree)
set -uo pipefail

basin=${1:?usage: until_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: until_test.sh BASIN_EXE SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
src=${BASIN_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
py=/usr/bin/python3

source "$here/../support/harness.sh"
enter_scratch "$scratch"

# tests/data/studies/tiny.toml without its sweep, at K_rel = 1.5: mixed outcomes, fast runs.
sed -e '/^\[sweep\]/,/^values/d' -e 's/^kd = 1.0/kd = 1.0\nK_rel = 1.5/' \
  "$src/tests/data/studies/tiny.toml" >u.toml
sed -e 's/^samples = 100/samples = 800/' u.toml >u800.toml

# attrs FILE EXPR MSG: EXPR over `a` (the root attributes) and `s` (/samples/outcome).
attrs() {
  if "$py" -c 'import sys, h5py
f = h5py.File(sys.argv[1], "r")
a = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
s = f["/samples/outcome"][()]
sys.exit(0 if eval(sys.argv[2]) else 1)' "$1" "$2" 2>py_err.txt; then
    ok "$3"
  else
    bad "$3: \`$2\` is not true of $1 ($(head -c 300 py_err.txt))"
  fi
}
# same_samples A B [ROWS]: every /samples dataset of A equals B's (its first ROWS rows).
same_samples() {
  "$py" -c 'import sys, h5py
a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
n = int(sys.argv[3]) if len(sys.argv) > 3 else None
for k in a["/samples"]:
    x, y = a["/samples"][k][()], b["/samples"][k][()]
    if n is not None: x, y = x[:n], y[:n]
    if x.shape != y.shape or x.dtype != y.dtype or x.tobytes() != y.tobytes(): sys.exit(1)' "$@"
}

# ---- A halfwidth rule, on 1 and 2 threads -------------------------------------------------
expect 0 "run --until halfwidth, 1 thread" run u800.toml -o one.h5 --threads 1 --quiet \
  --until "p_converged.halfwidth <= 0.08"
grep -q "stopped: the rule held" err.txt && ok "run says it stopped" ||
  bad "no stop message: $(head -c 300 err.txt)"
attrs one.h5 'a["n_samples"] % 100 == 0 and 0 < a["n_samples"] < 800 and len(s) == a["n_samples"]' \
  "stopped at a block boundary before the samples"
attrs one.h5 'a["stopping_rules"] == "p_converged.halfwidth <= 0.08" and a["stopping_met"] == 1 and a["stopping_block"] == 100 and a["stopping_blocks"] * 100 == a["n_samples"] and a["stopping_samples_max"] == 800' \
  "the file records the rule, the blocks and the samples"
attrs one.h5 '(a["stopping_p_converged_high"] - a["stopping_p_converged_low"]) / 2 <= 0.08 and a["stopping_p_converged_low"] <= (s == 0).mean() <= a["stopping_p_converged_high"]' \
  "the recorded interval meets the rule and holds the estimate"
attrs one.h5 '"--until" in a["overrides"] and "samples = " + str(a["n_samples"]) in a["config_resolved"]' \
  "overrides name the rule; the resolved config has the rows run"
check "the journal stays beside a stopped study" test -f one.h5.partial
pkg=$(dirname "$basin")/python
[[ -d $pkg/basin ]] || pkg=$src/python
PYTHONPATH=$pkg "$py" -c 'import sys, basin
r = basin.open(sys.argv[1])
s = r.stopping
sys.exit(0 if s["rules"] == "p_converged.halfwidth <= 0.08" and s["met"] == 1 and s["samples_max"] == 800 and r.n_rows == s["blocks"] * 100 else 1)' one.h5 &&
  ok "the Python package reads the stopping attributes" || bad "basin.open(one.h5).stopping"
expect 0 "the same, 2 threads" run u800.toml -o two.h5 --threads 2 --quiet \
  --until "p_converged.halfwidth <= 0.08"
check "1 and 2 threads stop at the same row with the same /samples" same_samples one.h5 two.h5
n1=$("$py" -c 'import h5py, sys; print(h5py.File(sys.argv[1], "r").attrs["n_samples"])' one.h5)

# ---- Resume under a tighter rule, then to the end ----------------------------------------
cp one.h5 keep.h5
expect 0 "resume under a tighter rule" run u800.toml -o one.h5 --quiet --resume \
  --until "p_converged.halfwidth <= 0.05"
attrs one.h5 "a['n_samples'] > $n1 and a['stopping_rules'] == 'p_converged.halfwidth <= 0.08; p_converged.halfwidth <= 0.05'" \
  "the resumed study ran further and records both rules"
check "the resumed study's first rows are the stopped study's" same_samples keep.h5 one.h5 "$n1"
expect 0 "resume without a rule runs to the end" run u800.toml -o one.h5 --quiet --resume
check "the journal is gone once the study is complete" test ! -e one.h5.partial
attrs one.h5 'a["n_samples"] == 800 and a["stopping_rules"].endswith("(none: to the end)") and a["stopping_met"] == 0' \
  "the complete file still says it was looked at"
expect 0 "a plain run of all the samples" run u800.toml -o plain.h5 --quiet
check "stop, resume, resume to the end: the same /samples as a plain run" same_samples one.h5 plain.h5
expect 0 "resume of the complete file: nothing to do" run u800.toml -o one.h5 --resume
grep -q "already complete" err.txt && ok "it says so" || bad "resume: $(head -c 300 err.txt)"

# ---- check and compare on stopped files ---------------------------------------------------
# tiny's requirement p_converged_min = 0.1 at 90 %: decided quickly.
expect 0 "run --until decided" run u800.toml -o dec.h5 --quiet --until decided
attrs dec.h5 'a["n_samples"] < 800 and a["stopping_met"] == 1' "decided before the samples ran out"
"$basin" check dec.h5 >check.txt 2>&1
rc=$?
((rc == 0)) && ok "check passes the decided study (exit 0)" || bad "check exit $rc: $(cat check.txt)"
grep -q "anytime-valid" check.txt && ok "check uses the sequences" || bad "check: $(cat check.txt)"
"$basin" check dec.h5 --json >check.json
"$py" -c 'import json, sys; j = json.load(open(sys.argv[1])); sys.exit(0 if j["sequential"] and j["pass"] else 1)' check.json &&
  ok "check --json says sequential" || bad "check --json: $(head -c 300 check.json)"
expect 0 "compare of two stopped files" compare one.h5 dec.h5
grep -q "anytime-valid" out.txt && ok "compare of stopped files is anytime-valid" ||
  bad "compare: $(head -c 600 out.txt)"
expect 0 "compare --sequential of plain files" compare plain.h5 plain.h5 --sequential --json
"$py" -c 'import json, sys
j = json.load(open(sys.argv[1]))
t = [x for x in j["tests"] if x["test"] == "p_converged"][0]
sys.exit(0 if j["sequential"] and t["method"] == "confidence_sequence" and t["p_value"] == 1 else 1)' out.txt &&
  ok "compare --sequential: the sequence test, p = 1 for equal studies" ||
  bad "compare --sequential: $(head -c 600 out.txt)"

# ---- Refused before any work --------------------------------------------------------------
expect 2 "an unknown rule" run u800.toml -o bad1.h5 --until "p_converged.width <= 0.1"
grep -q "halfwidth" err.txt && ok "the message says how to write it" || bad "$(cat err.txt)"
expect 2 "a half-width out of range" run u800.toml -o bad2.h5 --until "p_converged.halfwidth <= 0.7"
sed -e '/^\[requirements\]/,$d' u800.toml >noreq.toml
expect 2 "decided without requirements" run noreq.toml -o bad3.h5 --until decided
printf '\n[requirements]\nmetrics = ["omega_rel_max.max <= 1 rad/s"]\n' >>noreq.toml
expect 2 "decided on a sample maximum" run noreq.toml -o bad4.h5 --until decided
expect 2 "a sweep" run "$src/tests/data/studies/tiny.toml" -o bad5.h5 \
  --until "p_converged.halfwidth <= 0.1"
expect 2 "a shard" run u800.toml --shard 1/2 -o bad6.h5 --until "p_converged.halfwidth <= 0.1"
check "nothing was written by a refused run" test -z "$(ls bad*.h5* 2>/dev/null)"

finish
