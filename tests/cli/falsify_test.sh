#!/usr/bin/env bash
# basin falsify end to end: the --json schema (a list sorted by severity, each design with
# inertia 3x3, n, m, K, n_equilibria, n_minima, spurious_fraction, ci_low, ci_high), /falsify in
# the -o file, 1 vs 2 threads byte-identical, and the --write-study round trip: `basin run` of
# the written study reproduces falsify's fresh estimate exactly (same runs, same seed).
# The refinement methods (refine_method): deterministic over threads, never worse than the start,
# inside the supports; unknown methods exit 2 (file:line:column in a file).
#
# Usage: falsify_test.sh BASIN_EXE SCRATCH_DIR   (BASIN_SOURCE_DIR locates the data)
set -u
basin="$1"
scratch="$2"
studies="$(cd "$(dirname "$0")/../data/studies" && pwd)"
rm -rf "$scratch"
mkdir -p "$scratch"
cd "$scratch" || exit 1
failed=0
fail() {
  echo "FAIL: $*" >&2
  failed=$((failed + 1))
}

cp "$studies/falsify_space.toml" space.toml || exit 1

"$basin" falsify space.toml --threads 1 --json --quiet >one.json || fail "falsify --threads 1 exited $?"
"$basin" falsify space.toml --threads 2 --json --quiet -o out.h5 --write-study worst.toml >two.json ||
  fail "falsify --threads 2 exited $?"
cmp -s one.json two.json || fail "1 and 2 threads give different JSON"
"$basin" run worst.toml -o worst.h5 --quiet --threads 2 >/dev/null || fail "basin run of the written study exited $?"
"$basin" inspect --json worst.h5 >inspect.json || fail "inspect exited $?"

/usr/bin/python3 - <<'PY' || fail "JSON / HDF5 checks"
import json, sys, h5py
d = json.load(open("two.json"))
ok = True
def check(c, what):
    global ok
    if not c:
        print("FAIL:", what, file=sys.stderr); ok = False
for k in ["claim", "seed", "fresh_seed", "configs", "runs_per_config", "violating", "designs",
          "worst", "worst_fresh"]:
    check(k in d, "top-level key " + k)
check(d["claim"] == "unique_minimum", "claim")
des = d["designs"]
check(len(des) >= 40, "every design listed")
sev = [x["severity"] if x["severity"] is not None else -1 for x in des]
check(sev == sorted(sev, reverse=True), "sorted by severity")
for x in des:
    for k in ["inertia", "n", "m", "K", "n_equilibria", "n_minima", "spurious_fraction",
              "ci_low", "ci_high", "p_converged", "runs", "sample", "refined"]:
        check(k in x, "design key " + k)
    check(len(x["inertia"]) == 3 and all(len(r) == 3 for r in x["inertia"]), "inertia 3x3")
    check(len(x["n"]) == 3 and len(x["m"]) == 3, "n, m")
    check(isinstance(x["n_equilibria"], int) and x["n_equilibria"] >= 4, "n_equilibria")
    if x["runs"] > 0:
        check(x["ci_low"] <= x["spurious_fraction"] <= x["ci_high"], "CI brackets the fraction")
check(d["violating"] > 0 and d["worst"] is not None, "counterexamples found")
w = d["worst_fresh"]
i = json.load(open("inspect.json"))
check(i["n_samples"] == w["runs"] == 150, "the written study runs the fresh runs")
check(i["seed"] == d["fresh_seed"], "the written study has the fresh seed")
check(i["counts"]["converged"] == w["converged"], "basin run reproduces the fresh estimate "
      f"({i['counts']['converged']} vs {w['converged']})")
check(abs(i["p_converged"] - w["p_converged"]) == 0, "same P(converged)")
f = h5py.File("out.h5", "r")
g = f["/falsify"]
rows = len(des)
for k in ["sample", "moments", "inertia", "n", "m", "K", "n_equilibria", "n_minima",
          "spurious_fraction", "ci_low", "ci_high", "p_converged", "runs"]:
    check(k in g and g[k].shape[0] == rows, "/falsify/" + k)
check(g["inertia"].shape == (rows, 3, 3), "/falsify/inertia shape")
check(int(g.attrs["fresh_converged"]) == w["converged"], "/falsify fresh attrs")
check(int(f.attrs["format_version"]) >= 3, "format_version")
sys.exit(0 if ok else 1)
PY

# A sampled target in an ordinary run: /samples/n, m stored (orthonormal, principal axes of each
# run's inertia), replay reproduces a row bit for bit, the attractors are in target axes.
"$basin" run space.toml --samples 40 -o sampled.h5 --quiet >/dev/null || fail "run of the sampled-target study exited $?"
"$basin" replay sampled.h5 7 >replay.txt 2>&1 || fail "replay of a sampled-target row: $(cat replay.txt)"
grep -q "bit-identical" replay.txt || fail "replay did not reproduce: $(cat replay.txt)"
"$basin" inspect --json sampled.h5 >sampled.json || fail "inspect of the sampled-target file exited $?"
/usr/bin/python3 - <<'PY' || fail "sampled-target file checks"
import json, sys, h5py, numpy as np
f = h5py.File("sampled.h5", "r")
n, m, th = f["samples/n"][:], f["samples/m"][:], f["samples/inertia"][:]
ok = f["samples/n"].shape == (40, 3) and int(f.attrs["format_version"]) >= 3
for i in range(40):
    ok &= abs(np.linalg.norm(n[i]) - 1) < 1e-12 and abs(n[i] @ m[i]) < 1e-12
    for v in (n[i], m[i]):  # a principal axis: Theta v parallel to v
        w = th[i] @ v
        ok &= np.linalg.norm(w - (v @ w) * v) < 1e-12
ok &= json.load(open("sampled.json")).get("attractors_frame") == "target"
sys.exit(0 if ok else 1)
PY

# The refinement methods: each NLopt method is deterministic over threads, never returns a
# design worse than its start on the searched runs (the start is its first evaluation: the
# same sample without refinement), and stays in the design space (the supports).
"$basin" falsify space.toml --refine 0 --json --quiet >norefine.json || fail "falsify --refine 0 exited $?"
for method in bobyqa sbplx nelder_mead; do
  "$basin" falsify space.toml --refine-method "$method" --threads 1 --json --quiet >"$method.1.json" ||
    fail "falsify --refine-method $method exited $?"
  "$basin" falsify space.toml --refine-method "$method" --threads 2 --json --quiet >"$method.2.json" ||
    fail "falsify --refine-method $method --threads 2 exited $?"
  cmp -s "$method.1.json" "$method.2.json" || fail "$method: 1 and 2 threads give different JSON"
  /usr/bin/python3 - "$method" <<'PY' || fail "$method: refinement checks"
import json, sys
method = sys.argv[1]
base = {x["sample"]: x for x in json.load(open("norefine.json"))["designs"]}
refined = [x for x in json.load(open(method + ".1.json"))["designs"] if x["refined"]]
ok = len(refined) == 1
for x in refined:
    start = base[x["sample"]]
    ok &= x["severity"] >= start["severity"]
    ok &= all(0.05 <= v <= 1.0 for v in x["moments"]) and 2.05 <= x["K_rel"] <= 3.0
    print(f"{method}: sample {x['sample']}: severity {start['severity']} -> {x['severity']}, "
          f"moments {x['moments']}, K_rel {x['K_rel']:.4f}", file=sys.stderr)
sys.exit(0 if ok else 1)
PY
done
cmp -s nelder_mead.1.json one.json || fail "refine_method nelder_mead is the default"
"$basin" falsify space.toml --refine-method bobyqa --json >/dev/null 2>progress.txt ||
  fail "falsify --refine-method bobyqa (progress) exited $?"
grep -q "refine: sample .*bobyqa" progress.txt || fail "the progress does not name bobyqa: $(cat progress.txt)"
"$basin" falsify space.toml --refine-method simplex --quiet >/dev/null 2>err.txt
rc=$?
[ "$rc" -eq 2 ] || fail "--refine-method simplex: exit $rc, expected 2"
sed 's/^fresh_runs = 150/fresh_runs = 150\nrefine_method = "powell"/' space.toml >badmethod.toml
"$basin" falsify badmethod.toml --quiet >/dev/null 2>err.txt
rc=$?
[ "$rc" -eq 2 ] || fail "refine_method = \"powell\": exit $rc, expected 2"
grep -q 'badmethod.toml:[0-9]*:[0-9]*' err.txt || fail "refine_method = \"powell\": no file:line:column: $(cat err.txt)"

# Spaces falsify cannot search, and bad options: exit 2.
sed 's/model_inertia = "exact"/model_inertia = "nominal"/' space.toml >nominal.toml
"$basin" falsify nominal.toml --quiet >/dev/null 2>err.txt
rc=$?
[ "$rc" -eq 2 ] || fail "model_inertia nominal: exit $rc, expected 2"
grep -q 'model_inertia = "exact"' err.txt || fail "model_inertia nominal: message: $(cat err.txt)"
"$basin" falsify space.toml --p 0.9 --quiet >/dev/null 2>err.txt
rc=$?
[ "$rc" -eq 2 ] || fail "--p without --claim p_converged: exit $rc, expected 2"

if [ "$failed" -gt 0 ]; then
  echo "falsify_test: $failed failure(s)" >&2
  exit 1
fi
echo "falsify_test: all checks passed"
