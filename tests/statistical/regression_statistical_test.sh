#!/usr/bin/env bash
# The statistical regression suite (docs/MODEL.md#statistical-regression-tests): every baseline
# study in data/studies/ is run again with a different seed and `basin compare`d with its
# stored baseline data/NAME.h5. A correct engine draws the new runs from the same distribution
# as the baseline's, so compare must answer "compatible" (exit 0). A regression of the engine
# (dynamics, integrator, outcome rules, sampling) that changes P(converged), the outcome
# distribution or the settling time makes it answer "different" (exit 1).
#
# False-alarm rate. Each comparison is Holm-corrected at alpha = 0.01 over all its tests and
# sweep rows, so for a correct engine it says "different" with probability <= 0.01 (Fisher's
# exact test is conservative, so less). The suite makes k = 3 such comparisons; by the union
# bound a correct engine fails the suite with probability <= 3 x 0.01 = 0.03. The seeds are
# FIXED, so the suite is deterministic: the 0.03 is over the choice of seeds. It applies
# afresh whenever a change legitimately alters the random draws or the numerics (the new runs
# are then a new independent sample). So when the suite fails after a change that should not
# alter the results, look at the size of the difference (compare prints its CI) and at the
# Holm p-values: a false alarm is typically one p-value just below 0.01, a regression is not.
#
# The suite must be able to fail, so it also runs negative controls that compare must detect:
#   1. quickstart with K = 5 < max(A, B, C) = 6: condition (1.6) fails and about half of the
#      runs end at a spurious equilibrium. compare refuses the changed gain as fatal (exit 2);
#      with --force it must find P(converged) different (exit 1).
#   2. theorem2_gyrostat with kd = 1.05 instead of 1.0: every run still converges (Theorem 2)
#      but settles faster; with --force only the settling-time test may find it.
#   3. quickstart integrated at rtol = 1e-3, atol = 1e-5 instead of 1e-9, 1e-12: a difference
#      compare classes as harmless (a warning), so it is compared without --force, and it
#      stands for an integrator regression. The loose integration shifts the settling times
#      (and misclassifies a few runs); compare must say "different".
# With the fixed seeds the controls are deterministic too; their decisive p-values (data/
# README.md) are below 1e-11 against the 0.01 needed, so they have a wide margin.
#
# Usage: regression_statistical_test.sh BASIN_EXE SCRATCH_DIR   (env BASIN_SOURCE_DIR: the
# source tree, for data/; default: two levels up from this script)
set -uo pipefail

basin=${1:?usage: regression_statistical_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: regression_statistical_test.sh BASIN_EXE SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
src=${BASIN_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
data="$src/data"
py=/usr/bin/python3

source "$(cd "$(dirname "$0")" && pwd)/../support/harness.sh"
enter_scratch "$scratch"


# derive SRC DST KEY=VALUE...: copies a study config and sets each top-level-style line
# `KEY = ...` to `KEY = VALUE`. Each key must occur on exactly one line of SRC (so that `K`
# cannot silently miss, or hit `K_rel`), and the new line must be there afterwards.
derive() {
  local from=$1 to=$2
  shift 2
  cp "$from" "$to" || return 1
  local kv key value count
  for kv in "$@"; do
    key=${kv%%=*}
    value=${kv#*=}
    count=$(grep -c "^$key = " "$to")
    if ((count != 1)); then
      bad "derive $to: \`$key = \` occurs $count times in $from, expected once"
      return 1
    fi
    sed -i "s|^$key = .*|$key = $value|" "$to"
    grep -qx "$key = $value" "$to" || { bad "derive $to: could not set $key = $value"; return 1; }
  done
}

# run_study TOML OUT: runs a study quietly; the summary goes to OUT.txt.
run_study() {
  local start=$EPOCHREALTIME
  "$basin" run "$1" -o "$2" --overwrite --quiet >"$2.txt" 2>"$2.err"
  local rc=$?
  echo "  ran $1 in $(awk -v a="$start" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }') s"
  if ((rc != 0)); then
    bad "basin run $1: exit $rc: $(head -c 300 "$2.err")"
    return 1
  fi
}

# report JSON [significant=TEST...] [not_significant=TEST...] [differences=KEY,...]: prints
# every p-value of a compare --json report and checks it. `significant=T` needs test T to be
# significant in at least one sweep row, `not_significant=T` in none; `differences=` lists the
# config keys that must differ (exactly these). Exit 1 when a check fails.
report() {
  "$py" - "$@" <<'EOF'
import json, sys

path, checks = sys.argv[1], sys.argv[2:]
with open(path) as f:
    rep = json.load(f)
ok = True
for t in rep["tests"]:
    no_sweep = t["sweep_index"] is None or t["sweep_index"] < 0
    row = "" if no_sweep else f" [{rep['sweep_parameter']} = {t['sweep_value']:g}]"
    p, q = t["p_value"], t["p_adjusted"]
    if p is None:
        print(f"    {t['test']}{row}: not tested ({t['detail']})")
    else:
        verdict = "DIFFERENT" if t["significant"] else "same"
        print(f"    {t['test']}{row}: {t['method']} p = {p:.4g}, Holm p = {q:.4g}: {verdict}")
for c in checks:
    kind, _, arg = c.partition("=")
    if kind == "differences":
        want = sorted(k for k in arg.split(",") if k)
        got = sorted(d["key"] for d in rep["differences"])
        if want != got:
            print(f"    differences are {got}, expected {want}")
            ok = False
        for d in rep["differences"]:
            print(f"    config differs in {d['key']} (fatal: {d['fatal']}): "
                  f"new {d['new']}, baseline {d['baseline']}")
        continue
    sig = [t["significant"] for t in rep["tests"] if t["test"] == arg and t["p_value"] is not None]
    if not sig:
        print(f"    no {arg} test was run")
        ok = False
    elif kind == "significant" and not any(sig):
        print(f"    expected {arg} to be significant")
        ok = False
    elif kind == "not_significant" and any(sig):
        print(f"    expected {arg} not to be significant")
        ok = False
sys.exit(0 if ok else 1)
EOF
}

# compare_expect WANT NAME NEW BASE [--force] -- CHECKS...: runs compare (JSON), checks its
# exit code and the report.
compare_expect() {
  local want=$1 name=$2 neu=$3 base=$4
  shift 4
  local flags=() shown
  while (($# > 0)) && [[ $1 != -- ]]; do
    flags+=("$1")
    shift
  done
  (($# > 0)) && shift
  shown="basin compare${flags[*]:+ ${flags[*]}}"
  "$basin" compare --json "${flags[@]}" "$neu" "$base" >"$name.json" 2>"$name.err"
  local rc=$?
  if ((rc != want)); then
    bad "$name: $shown $neu $base: exit $rc, expected $want;" \
      "stderr: $(head -c 300 "$name.err")"
    "$basin" compare "${flags[@]}" "$neu" "$base" | sed 's/^/    /'
    return 1
  fi
  if report "$name.json" "$@"; then
    ok "$name: $shown exits $rc"
  else
    bad "$name: the report of $shown (exit $rc) fails its checks"
  fi
}

# --- the regression tests: same study, different seed ------------------------------------
# name:seed. Each seed differs from the baselines' 1979 and from each other, and is fixed.
regressions=(quickstart:20231 theorem2_gyrostat:20232 sweep_krel_principal:20233)
for entry in "${regressions[@]}"; do
  name=${entry%%:*}
  seed=${entry#*:}
  study="$data/studies/$name.toml"
  base="$data/$name.h5"
  if [[ ! -f $study || ! -f $base ]]; then
    bad "$name: missing $study or $base (data/make_baselines.sh regenerates the baselines)"
    continue
  fi
  echo "regression $name (seed $seed against the baseline's seed):"
  derive "$study" "$name.toml" "seed=$seed" || continue
  run_study "$name.toml" "$name.h5" || continue
  # The seed is the only difference, and compare must treat it as harmless (exit 0, not 2).
  compare_expect 0 "regression_$name" "$name.h5" "$base" -- "differences=study.seed"
done

# --- negative controls: real changes that compare must detect -----------------------------
echo "negative control 1: quickstart with K = 5 (below condition 1.6):"
if derive "$data/studies/quickstart.toml" k_low.toml "seed=20234" "K=5.0" &&
  run_study k_low.toml k_low.h5; then
  # A changed gain changes the study: compare refuses it without --force.
  compare_expect 2 control_k_refused k_low.h5 "$data/quickstart.h5" -- \
    "differences=control.K,study.seed"
  compare_expect 1 control_k_forced k_low.h5 "$data/quickstart.h5" --force -- \
    "significant=p_converged"
fi

echo "negative control 2: theorem2_gyrostat with kd = 1.05:"
if derive "$data/studies/theorem2_gyrostat.toml" kd_high.toml "seed=20235" "kd=1.05" &&
  run_study kd_high.toml kd_high.h5; then
  compare_expect 1 control_kd_forced kd_high.h5 "$data/theorem2_gyrostat.h5" --force -- \
    "significant=t_settle" "not_significant=p_converged"
fi

echo "negative control 3: quickstart at rtol = 1e-3, atol = 1e-5:"
if derive "$data/studies/quickstart.toml" loose.toml "seed=20236" "rtol=1e-3" "atol=1e-5" &&
  run_study loose.toml loose.h5; then
  compare_expect 1 control_loose_tolerance loose.h5 "$data/quickstart.h5" -- \
    "differences=integrator.atol,integrator.rtol,study.seed" "significant=t_settle"
fi

finish
