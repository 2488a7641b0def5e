#!/usr/bin/env bash
# `basin compare --paired A.h5 B.h5` end to end (docs/STATISTICS.md, "Paired comparison"): two
# small studies with the same seed that differ in control.kd, run with the built basin, then
# compared pair by pair. The test counts b and c (and the discordant rows) straight from the two
# files with h5py and requires the report to agree; replays a discordant row in both files;
# checks the exit codes 0 (a file against itself: b = c = 0), 1 (a clear difference), 2 (other
# seed, other samples, inputs changed in one row, bad usage) and 3 (unreadable or incomplete
# file), and that a changed inertia distribution is reported as not compared.
#
# Nothing here depends on sampling luck: the seed is fixed, and the differences tested for
# significance (kd = 1 against kd = 1.5 with a 100 s horizon: 17 of 60 pairs discordant, all one
# way, p = 1.5e-5; settling 28 s slower in all 43 common pairs) are far beyond alpha = 0.01.
#
# Usage: paired_compare_test.sh BASIN_EXE SCRATCH_DIR   (env BASIN_SOURCE_DIR: the source tree)
set -uo pipefail

basin=${1:?usage: paired_compare_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: paired_compare_test.sh BASIN_EXE SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
src=${BASIN_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
py=/usr/bin/python3

source "$here/../support/harness.sh"
enter_scratch "$scratch"

has() {
  if grep -Eq -- "$2" "$1"; then ok "$3"; else bad "$3: no /$2/ in $1: $(head -c 400 "$1")"; fi
}
# json_is FILE EXPRESSION DESCRIPTION: FILE is one JSON object `j` and EXPRESSION is true; the
# expression may use `h5py` and `count` (below).
json_is() {
  if "$py" -c 'import json, sys, h5py
def count(a, b):
    """(b, c, discordant rows) counted directly from two results files."""
    oa = h5py.File(a, "r")["samples/outcome"][:]
    ob = h5py.File(b, "r")["samples/outcome"][:]
    rows = [i for i in range(len(oa)) if (oa[i] == 0) != (ob[i] == 0)]
    return (int(((oa == 0) & (ob != 0)).sum()), int(((oa != 0) & (ob == 0)).sum()), rows)
j = json.load(open(sys.argv[1]))
sys.exit(0 if eval("(" + sys.argv[2] + ")") else 1)' "$1" "$2" 2>json_err.txt; then
    ok "$3"
  else
    bad "$3: \`$2\` is not true of $1: $(head -c 400 "$1") $(head -c 400 json_err.txt)"
  fi
}
run_study() {
  if ! "$basin" run "$1" -o "$2" --overwrite --quiet >/dev/null 2>run_err.txt; then
    bad "basin run $1: $(head -c 300 run_err.txt)"
    return 1
  fi
}

# --- the studies ----------------------------------------------------------------------------
# The quickstart case of studies/requirements_demo.toml, 60 samples, a 100 s horizon (where
# kd = 1 leaves 17 runs unsettled), without its requirements. B: kd = 1.5, the same seed.
# C: another seed. D: 59 samples. E: another inertia distribution (a paired study of the plant).
sed -e 's/^samples = 300/samples = 60/' -e 's/^t_final = 400.0/t_final = 100.0/' \
  -e '/^\[requirements\]/,$d' "$src/studies/requirements_demo.toml" >a.toml
sed 's/^kd = 1.0/kd = 1.5/' a.toml >b.toml
sed 's/^seed = 1979/seed = 1980/' b.toml >c.toml
sed 's/^samples = 60/samples = 59/' b.toml >d.toml
sed 's/^inertia = \[4.0, 5.0, 6.0\]/inertia = [4.0, 5.0, 6.5]/' a.toml >e.toml
for pair in a:b b:c b:d a:e; do
  if cmp -s "${pair%:*}.toml" "${pair#*:}.toml"; then bad "deriving ${pair#*:}.toml changed nothing"; fi
done
for f in a b c d e; do run_study $f.toml $f.h5; done

# --- a clear difference: exit 1, b and c as counted from the files ----------------------------
expect 1 "paired: kd = 1 against kd = 1.5 differs" compare --paired a.h5 b.h5
has out.txt "pairing: 60 pairs, seed 1979" "paired: the report states the pairs and the seed"
has out.txt "equal byte for byte in every pair: alpha0, beta0, omega_rel0, inertia" \
  "paired: the report names the fields compared byte for byte"
has out.txt "control.kd: A 1, B 1.5" "paired: the report names what the pairs compare"
has out.txt "verdict: DIFFERENT" "paired: verdict DIFFERENT"
expect 1 "paired --list 5" compare --paired --list 5 a.h5 b.h5
has out.txt "and [0-9]+ more \(--list N" "paired --list 5: the text lists 5 discordant pairs"
expect 1 "paired --json" compare --paired --json a.h5 b.h5
cp out.txt ab.json
json_is ab.json 'j["mode"] == "paired" and j["paired"] and j["verdict"] == "different"
                 and j["significant_any"] and j["alpha"] == 0.01' "paired --json: verdict different"
json_is ab.json '(j["rows"][0]["a_only"], j["rows"][0]["b_only"]) == count("a.h5", "b.h5")[:2]' \
  "paired --json: b and c equal the counts taken directly from the two files"
json_is ab.json '[p["row"] for p in j["discordant"]] == count("a.h5", "b.h5")[2]
                 and j["discordant_total"] == len(count("a.h5", "b.h5")[2])' \
  "paired --json: every discordant row is listed (no --list: all of them)"
json_is ab.json 'count("a.h5", "b.h5")[0] + count("a.h5", "b.h5")[1] > 0
                 and all(t["significant"] for t in j["tests"] if t["tested"])' \
  "paired --json: McNemar and Wilcoxon are both significant"
json_is ab.json 'j["rows"][0]["pairs"] == 60 and j["rows"][0]["t_settle"]["pairs"]
                 == j["rows"][0]["both"]' "paired --json: pair counts"
json_is ab.json 'all(p["outcome_a"] == h5py.File("a.h5")["samples/outcome"][p["row"]]
                     and p["outcome_b"] == h5py.File("b.h5")["samples/outcome"][p["row"]]
                     and p["index"] == h5py.File("a.h5")["samples/index"][p["row"]]
                     for p in j["discordant"])' \
  "paired --json: the discordant list has both outcomes and the sample index of each row"
expect 1 "paired --json --list 2" compare --paired --json --list 2 a.h5 b.h5
json_is out.txt 'len(j["discordant"]) == 2 and j["discordant_total"] > 2' \
  "paired --json --list 2 lists 2 and counts all"
expect 1 "paired --list 0" compare --paired --list 0 a.h5 b.h5
has out.txt "discordant pairs: [0-9]+ .*" "paired --list 0 still counts the discordant pairs"

# A listed row is the row `basin replay` takes, in both files.
row=$("$py" -c 'import json; print(json.load(open("ab.json"))["discordant"][0]["row"])')
expect 0 "replay the first discordant row in A" replay a.h5 "$row"
has out.txt "^row $row: .*not_settled|^row $row: .*converged" "replay A names the outcome"
expect 0 "replay the first discordant row in B" replay b.h5 "$row"

# --- a file against itself: b = c = 0, exit 0 -------------------------------------------------
expect 0 "paired: a file against itself" compare --paired --json a.h5 a.h5
json_is out.txt 'j["rows"][0]["a_only"] == 0 and j["rows"][0]["b_only"] == 0
                 and j["discordant"] == [] and j["verdict"] == "compatible"
                 and not any(t["tested"] for t in j["tests"])' \
  "paired: against itself b = c = 0, nothing to test, compatible"
expect 0 "paired: a file against itself (text)" compare --paired a.h5 a.h5
has out.txt "discordant pairs: none" "paired: against itself no discordant pair"

# --- a paired study of the plant: inertia is not compared, the rest is -------------------------
"$basin" compare --paired --json a.h5 e.h5 >out.txt 2>err.txt
rc=$?
if ((rc == 0 || rc == 1)); then ok "paired: another inertia distribution is paired (exit $rc)"; else
  bad "paired: another inertia distribution: exit $rc: $(head -c 300 err.txt)"
fi
json_is out.txt 'j["paired"] and j["checked_fields"] == ["alpha0", "beta0", "omega_rel0"]
                 and [u["field"] for u in j["unchecked_fields"]] == ["inertia"]
                 and "plant.inertia" in j["unchecked_fields"][0]["reason"]' \
  "paired: inertia drawn from another distribution is reported as not compared"

# --- not paired: exit 2 naming the first mismatch ---------------------------------------------
expect 2 "paired: another seed is refused" compare --paired b.h5 c.h5
has err.txt "seeds differ \(A 1979, B 1980\)" "paired: the refusal names the seeds"
has out.txt "verdict: UNPAIRED" "paired: the report says UNPAIRED"
expect 2 "paired --json: another seed" compare --paired --json b.h5 c.h5
json_is out.txt 'not j["paired"] and j["verdict"] == "unpaired" and "seed" in j["mismatch"]
                 and j["rows"] == [] and j["tests"] == []' "paired --json: verdict unpaired"
expect 2 "paired: another number of samples is refused" compare --paired a.h5 d.h5
has err.txt "A has 60 rows and B 59" "paired: the refusal names the row counts"
# One initial condition changed in one row (the file is otherwise B).
cp b.h5 tampered.h5
"$py" -c 'import h5py
with h5py.File("tampered.h5", "r+") as f:
    w = f["samples/omega_rel0"]
    v = w[17]
    v[1] += 1e-12
    w[17] = v'
expect 2 "paired: one changed omega_rel0 is refused" compare --paired a.h5 tampered.h5
has err.txt "row 17 \(sample 17 of sweep row 0\): omega_rel0 differs" \
  "paired: the refusal names the row and the field"

# --- usage and I/O ----------------------------------------------------------------------------
expect 2 "paired: --force does not apply" compare --paired --force a.h5 b.h5
expect 2 "compare: --list needs --paired" compare --list 3 a.h5 b.h5
expect 2 "paired: --alpha out of range" compare --paired --alpha 1.5 a.h5 b.h5
expect 2 "paired: a missing file" compare --paired a.h5 missing.h5
cp a.h5 incomplete.h5
"$py" -c 'import h5py; h5py.File("incomplete.h5", "r+").attrs["complete"] = 0'
expect 3 "paired: an incomplete file" compare --paired a.h5 incomplete.h5
has err.txt "incomplete" "paired: the error says the file is incomplete"

# --- a sweep: per row and pooled, Holm over all of them ----------------------------------------
sweep="$src/tests/data/studies/sweep.toml"
sed 's/values = \[0.0, 1.0, 1.0, 1.0\]/values = [0.0, 2.0, 2.0, 2.0]/' "$sweep" >sweep_b.toml
run_study "$sweep" sweep_a.h5 && run_study sweep_b.toml sweep_b.h5
expect 1 "paired: a sweep with another kd distribution" compare --paired --json sweep_a.h5 sweep_b.h5
json_is out.txt '[r["sweep_index"] for r in j["rows"]] == [0, 1, 2, None] and j["rows"][3]["pooled"]
                 and j["rows"][3]["pairs"] == 300 and len(j["tests"]) == 8
                 and sum(r["a_only"] for r in j["rows"][:3]) == j["rows"][3]["a_only"]
                 and (j["rows"][3]["a_only"], j["rows"][3]["b_only"])
                     == count("sweep_a.h5", "sweep_b.h5")[:2]' \
  "paired --json: three sweep rows and the pooled row, b and c as counted"
json_is out.txt 'all(t["p_adjusted"] >= t["p_value"] for t in j["tests"] if t["tested"])' \
  "paired --json: Holm-adjusted p-values"
finish
