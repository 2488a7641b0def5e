#!/usr/bin/env bash
# Case tables ([cases] file, docs/MODEL.md#case-tables): a 500-row table (CSV, 17 significant
# digits) round-trips into /samples bit for bit, on 1 and 2 threads alike; every row replays bit
# for bit; the HDF5 form of the same table gives the same file; every bad table (an unknown or
# misspelt column, a non-number, a missing cell, a value out of its key's range, a row count
# other than study.samples) is refused with exit 2 before any work, naming the file, the row and
# the column; a resume with a changed table, `basin estimate` and `basin falsify` are refused.
#
# Usage: cases_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail

basin=${1:?usage: cases_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: cases_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
py=/usr/bin/python3
source "$(cd "$(dirname "$0")" && pwd)/../support/harness.sh"
enter_scratch "$scratch"

# The study: everything the table does not fix is drawn (the inertia's misalignment stays off,
# kd and the wheel-less plant are literals), so the rows differ only where the table says.
mkdir -p tables
cat >study.toml <<'TOML'
[study]
name = "cases"
seed = 7

[plant]
inertia = [{ dist = "uniform", low = 3.5, high = 4.5 }, 5.0, 6.0]

[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = { dist = "uniform", low = 10.0, high = 20.0 }
kd = { dist = "uniform", low = 0.5, high = 1.5 }

[initial]
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.05 }

[actuator]
torque_max = 1.0

[disturbance]
torque_body = [0.0, 1e-4, 0.0]

[integrator]
method = "dopri5"
rtol = 1e-6
atol = 1e-9
t_final = 30.0

[convergence]
angle_tol_deg = 3.0
rate_tol = 1e-2
dwell = 2.0

[cases]
file = "tables/cases.csv"
TOML

# 500 rows, written with 17 significant digits (every double reads back to itself).
$py - <<'PY'
import numpy as np
rng = np.random.default_rng(11)
n = 500
cols = {
    "plant.inertia.x": rng.uniform(3.6, 4.4, n),
    "plant.inertia.y": rng.uniform(4.6, 5.4, n),
    "plant.inertia.z": rng.uniform(5.6, 6.4, n),
    "initial.omega_rel.x": rng.normal(0, 0.05, n),
    "initial.omega_rel.z": rng.normal(0, 0.05, n),
    "control.K": rng.uniform(8, 20, n),
    "actuator.torque_max": rng.uniform(0.05, 2.0, n),
    "disturbance.torque_body.y": rng.uniform(-1e-3, 1e-3, n),
}
q = rng.normal(size=(n, 4))
q /= np.linalg.norm(q, axis=1)[:, None]
for i in range(4):
    cols[f"initial.attitude.q{i}"] = q[:, i]
names = list(cols)
with open("tables/cases.csv", "w") as f:
    f.write("# a case table: one row per run\n" + ",".join(names) + "\n")
    for r in range(n):
        f.write(",".join(format(cols[k][r], ".17g") for k in names) + "\n")
import h5py
with h5py.File("tables/cases.h5", "w") as h:
    for k in names:
        h[k] = np.array([float(format(v, ".17g")) for v in cols[k]])
PY

expect 0 "a 500-row case table runs on one thread" run study.toml -o j1.h5 -j 1 --quiet
expect 0 "and on two" run study.toml -o j2.h5 -j 2 --quiet
check "1 and 2 threads give identical /samples" $py - j1.h5 j2.h5 <<'PY'
import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1]), h5py.File(sys.argv[2])
names = set(a["samples"]) | set(b["samples"])
bad = [k for k in names if k in ("wall_seconds",) or k not in a["samples"] or k not in b["samples"]
       or a["samples"][k][()].tobytes() != b["samples"][k][()].tobytes()]
bad = [k for k in bad if k != "wall_seconds"]
sys.exit(1 if bad else 0)
PY
check "samples default to the table's rows; hash and path recorded" $py - j1.h5 <<'PY'
import sys, h5py, hashlib, os
f = h5py.File(sys.argv[1])
sha = hashlib.sha256(open("tables/cases.csv", "rb").read()).hexdigest()
ok = (f.attrs["n_samples"] == 500 and f.attrs["cases_sha256"] == sha
      and f.attrs["cases_file"] == os.path.abspath("tables/cases.csv"))
sys.exit(0 if ok else 1)
PY
check "the stored inputs equal the table's cells bit for bit" $py - j1.h5 <<'PY'
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1])
s = f["samples"]
lines = [l for l in open("tables/cases.csv").read().splitlines() if l and not l.startswith("#")]
names = lines[0].split(",")
t = {k: np.array([float(l.split(",")[i]) for l in lines[1:]]) for i, k in enumerate(names)}
def same(x, y): return np.asarray(x, dtype=np.float64).tobytes() == np.asarray(y, dtype=np.float64).tobytes()
inertia = s["inertia"][()].reshape(500, 9)
checks = [
    same(inertia[:, 0], t["plant.inertia.x"]), same(inertia[:, 4], t["plant.inertia.y"]),
    same(inertia[:, 8], t["plant.inertia.z"]),
    same(s["omega_rel0"][:, 0], t["initial.omega_rel.x"]),
    same(s["omega_rel0"][:, 2], t["initial.omega_rel.z"]),
    same(s["K"][()], t["control.K"]),
    same(s["actuator_torque_max"][()].reshape(-1), t["actuator.torque_max"]),
    same(s["disturbance_torque_body"][:, 1], t["disturbance.torque_body.y"]),
]
# The keys the table leaves alone are drawn: omega_rel.y and kd vary from row to row.
checks.append(np.std(s["omega_rel0"][:, 1]) > 0.01 and np.std(s["kd"][()]) > 0.1)
# The attitude: alpha0 = R(q) n with n = e3, beta0 = R(q) m with m = e2 (to rounding).
w, x, y, z = (t[f"initial.attitude.q{i}"] for i in range(4))
alpha = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
beta = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], axis=1)
checks.append(np.max(np.abs(s["alpha0"][()] - alpha)) < 1e-14)
checks.append(np.max(np.abs(s["beta0"][()] - beta)) < 1e-14)
print(checks)
sys.exit(0 if all(checks) else 1)
PY

# Every row replays bit for bit.
fails=0
for ((row = 0; row < 500; row++)); do
  "$basin" replay j1.h5 "$row" >replay.txt 2>&1 || { fails=$((fails + 1)); cat replay.txt; }
done
((fails == 0)) && ok "every one of the 500 rows replays bit for bit" ||
  bad "$fails of the 500 rows did not replay"

# The HDF5 form of the table gives the same runs (the cells are the same doubles).
sed 's#tables/cases.csv#tables/cases.h5#' study.toml >study_h5.toml
expect 0 "the same table as HDF5 runs" run study_h5.toml -o h5.h5 -j 2 --quiet
check "and gives the same /samples" $py - j1.h5 h5.h5 <<'PY'
import sys, h5py
a, b = h5py.File(sys.argv[1]), h5py.File(sys.argv[2])
bad = [k for k in a["samples"] if k != "wall_seconds" and a["samples"][k][()].tobytes() != b["samples"][k][()].tobytes()]
sys.exit(1 if bad else 0)
PY

# Shards of a case study merge into the whole study's file.
expect 0 "shard 1/2 of the case study runs" run study.toml --shard 1/2 -o part1.h5 --quiet
expect 0 "shard 2/2 too" run study.toml --shard 2/2 -o part2.h5 --quiet
expect 0 "and the parts merge" merge merged.h5 part1.h5 part2.h5
check "into the same /samples and hash as the whole run" $py - j1.h5 merged.h5 <<'PY'
import sys, h5py
a, b = h5py.File(sys.argv[1]), h5py.File(sys.argv[2])
bad = [k for k in a["samples"] if k != "wall_seconds" and a["samples"][k][()].tobytes() != b["samples"][k][()].tobytes()]
sys.exit(1 if bad or a.attrs["cases_sha256"] != b.attrs["cases_sha256"] else 0)
PY

# A replay needs the table the study ran with.
cp tables/cases.csv tables/saved.csv
sed -i '3s/^\([^,]*\),/\1 ,/' tables/cases.csv  # the same numbers, other bytes
expect 2 "a replay with a changed table is refused" replay j1.h5 3
check "naming the change" grep -q "case table has changed" err.txt
cp tables/saved.csv tables/cases.csv

# compare tells two tables of the same name apart by their content (the recorded SHA-256).
$py - <<'PY'
lines = open("tables/cases.csv").read().splitlines()
row = 2  # after the comment and the header: the first row
cells = lines[row].split(",")
cells[0] = repr(float(cells[0]) * 1.01)  # plant.inertia.x, still physical
lines[row] = ",".join(cells)
open("tables/cases.csv", "w").write("\n".join(lines) + "\n")
PY
check "(the edit of the table worked)" bash -c '! cmp -s tables/cases.csv tables/saved.csv'
expect 0 "the study with one cell changed runs" run study.toml -o changed.h5 -j 2 --quiet
cp tables/saved.csv tables/cases.csv
"$basin" compare j1.h5 changed.h5 >cmp.txt 2>&1
check "compare names the changed table (same name, other hash)" grep -q "cases.file.*sha256" cmp.txt
"$basin" compare j1.h5 j2.h5 >cmp_same.txt 2>&1
check "  and not the same table" bash -c '! grep -q "cases.file" cmp_same.txt'

# Bad tables: exit 2 before any work, naming the file, the row and the column.
bad_table() {  # NAME EDIT(python over rows) FRAGMENT...
  local name=$1 edit=$2
  shift 2
  $py - "$name" "$edit" <<'PY'
import sys
name, edit = sys.argv[1], sys.argv[2]
lines = open("tables/saved.csv").read().splitlines()
header, rows = lines[1].split(","), [l.split(",") for l in lines[2:]]
exec(edit)
open(f"tables/{name}.csv", "w").write("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
PY
  sed "s#tables/cases.csv#tables/$name.csv#" study.toml >"bad_$name.toml"
  rm -f bad.h5
  expect 2 "table $name is refused" run "bad_$name.toml" -o bad.h5 --quiet
  local frag
  for frag in "tables/$name.csv" "$@"; do
    grep -qF -- "$frag" err.txt && ok "  $name: names '$frag'" ||
      bad "  $name: stderr lacks '$frag': $(cat err.txt)"
  done
  [[ ! -e bad.h5 && ! -e bad.h5.partial ]] && ok "  $name: no output" || bad "  $name: wrote output"
}
bad_table misspelt 'header[5] = "contrl.K"' "header row, column contrl.K" "unknown key" \
  "did you mean \`control.K\`"
bad_table unknown 'header[0] = "plant.mass"' "header row, column plant.mass" "unknown key"
bad_table text 'rows[41][2] = "six"' "row 41" "column plant.inertia.z" "not a number"
bad_table missing 'rows[7][3] = ""' "row 7" "column initial.omega_rel.x" "missing cell"
bad_table short 'rows[9] = rows[9][:-1]' "row 9" "column initial.attitude.q3" "missing cell"
bad_table negative_K 'rows[12][5] = "-3"' "row 12" "column control.K" "out of range"
bad_table torque 'rows[30][6] = "0"' "row 30" "column actuator.torque_max" "out of range"
bad_table inertia 'rows[2][0] = "1e13"' "row 2" "column plant.inertia.x" "out of range"
bad_table not_drawn 'header[6] = "actuator.torque_max_norm"' "column actuator.torque_max_norm" \
  "does not set"
bad_table quaternion 'rows[5][8] = "2"' "row 5" "initial.attitude.q0" "unit quaternion"
bad_table nan 'rows[3][1] = "nan"' "row 3" "column plant.inertia.y" "not a finite number"

sed 's/^seed = 7$/seed = 7\nsamples = 400/' study.toml >bad_samples.toml
expect 2 "study.samples other than the table's rows is refused" run bad_samples.toml -o bad.h5 --quiet
check "  naming the table and both counts" grep -q "tables/cases.csv: has 500 rows, but study.samples = 400" err.txt
expect 2 "--samples other than the table's rows is refused" run study.toml -o bad.h5 --samples 10 --quiet
check "  naming the table" grep -q "case table" err.txt
expect 2 "basin validate refuses a bad table too" validate bad_misspelt.toml
expect 0 "basin validate accepts the good one" validate study.toml
expect 2 "basin estimate refuses a study with a case table" estimate study.toml --failure "outcome != converged"
check "  saying why" grep -q "case table" err.txt
expect 2 "basin falsify refuses a study with a case table" falsify study.toml
check "  saying why" grep -q "case table" err.txt

# A sweep runs every case in each sweep row; a sweep of a key the table fixes is refused.
cat study.toml >sweep.toml
printf '\n[sweep]\nparameter = "control.kd"\nvalues = [0.5, 2.0]\n' >>sweep.toml
expect 0 "a sweep with a case table runs each case in every sweep row" run sweep.toml -o sweep.h5 -j 2 --quiet
check "  1000 rows, each sweep row's inputs the table's" $py - sweep.h5 <<'PY'
import sys, h5py, numpy as np
s = h5py.File(sys.argv[1])["samples"]
K, si = s["K"][()], s["sweep_index"][()]
ok = len(K) == 1000 and K[si == 0].tobytes() == K[si == 1].tobytes()
sys.exit(0 if ok else 1)
PY
sed 's/parameter = "control.kd"/parameter = "control.K"/' sweep.toml >sweep_K.toml
expect 2 "a sweep of a key the table fixes is refused" run sweep_K.toml -o bad.h5 --quiet
check "  naming the column" grep -q "column control.K: the study sweeps control.K" err.txt

# A resume with a changed table is refused: interrupt a run (a journal without its file), then
# change the table.
cat study.toml >slow.toml
sed -i -e 's/^t_final = 30.0$/t_final = 3000.0/' \
  -e 's/^dwell = 2.0$/dwell = 2.0\nearly_stop = false/' slow.toml
"$basin" run slow.toml -o slow.h5 -j 1 --quiet &
pid=$!
for _ in $(seq 1 100); do [[ -s slow.h5.partial ]] && break; sleep 0.1; done
sleep 0.5
kill -INT "$pid" 2>/dev/null
wait "$pid"
if [[ -e slow.h5.partial ]]; then
  ok "an interrupted run left its journal"
  sed -i '3s/^\([^,]*\),/\1 ,/' tables/cases.csv
  expect 2 "a resume with a changed table is refused" run slow.toml -o slow.h5 --resume --quiet
  check "  saying the table has changed" grep -q "the table has changed" err.txt
  cp tables/saved.csv tables/cases.csv
else
  bad "the interrupted run left no journal"
fi

finish
