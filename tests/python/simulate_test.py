"""The compiled extension basin._core (docs/PYTHON.md): basin.simulate(study, index) returns the
record `basin run` stores for that sample, field by field and bit for bit (rows of both sweep
values, a rigid and a gyrostat study with perturbations, a results file of a study with a case
table as the study); basin.trajectory gives a uniform grid
from 0 to the run's end with units (torque included), ends in the record's final state, equals
`basin replay --trajectory` at the accepted steps, and V never rises along it for law (1.4)
with an exact model (the seed's V' <= 0), interpolation included; basin.equilibria agrees with
the file's /equilibria; a bad study raises ValueError.

Usage (ctest passes both): simulate_test.py BASIN_EXE SCRATCH_DIR"""

import csv
import os

import numpy as np

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402


def bits(v):
    a = np.asarray(v)
    return np.asarray(a, np.float64).tobytes() if a.dtype.kind == "f" else a.astype(np.int64).tobytes()


def compare(study, h5, rows, what):
    r = basin.open(h5)
    for row in rows:
        rec = r.record(row)
        sim = basin.simulate(study, rec["index"], rec.get("sweep_index", 0))
        check(set(sim) == set(rec), f"{what} row {row}: same fields ({set(sim) ^ set(rec)})")
        diff = [k for k in rec if k in sim and (np.shape(sim[k]) != np.shape(rec[k]) or bits(sim[k]) != bits(rec[k]))]
        check(diff == [], f"{what} row {row}: bit-identical to the file (differ: {diff})")
    return r


if not check(basin.engine.available(), "basin._core imports"):
    finish()

tiny = os.path.join(src, "tests", "data", "studies", "tiny.toml")
h5 = os.path.join(scratch, "tiny.h5")
p = run([exe, "run", tiny, "-o", h5, "--quiet", "--samples", "40"])
check(p.returncode == 0, f"basin run ({p.returncode}) {p.stderr}")
r = compare(tiny, h5, [0, 7, 39, 40, 63, 79], "tiny")
# The study as TOML text, and as the results file (its stored config), give the same record.
text = open(tiny).read().replace("samples = 100", "samples = 40")
a = basin.simulate(text, 7, 1)
b = basin.simulate(h5, 7, 1)
check(bits(a["t_end"]) == bits(b["t_end"]) and a["outcome"] == b["outcome"], "TOML text and results file as study")

hw = os.path.join(src, "tests", "data", "studies", "hardware.toml")
if os.path.exists(hw):
    h5hw = os.path.join(scratch, "hw.h5")
    p = run([exe, "run", hw, "-o", h5hw, "--quiet", "--samples", "6"])
    if check(p.returncode == 0, f"basin run hardware ({p.returncode}) {p.stderr}"):
        compare(hw, h5hw, range(min(6, basin.open(h5hw).n_rows)), "hardware (perturbations)")
# A study with a case table: the results file's stored config takes its table from where the
# study read it (checked against the recorded SHA-256), as `basin replay` does.
cases_dir = os.path.join(scratch, "cases")
os.makedirs(cases_dir, exist_ok=True)
with open(os.path.join(cases_dir, "cases.csv"), "w") as fh:
    fh.write("plant.inertia.x,plant.inertia_products.z,control.kd\n")
    for i in range(5):
        fh.write(f"{4.0 + 0.1 * i!r},{0.05 * i - 0.1!r},{1.0 + 0.2 * i!r}\n")
study_text = open(tiny).read().split("[sweep]")[0].replace("samples = 100", "samples = 5")
study_text = study_text.replace("[plant]\n", "[plant]\ninertia_products = [0.0, 0.0, 0.0]\n", 1)
with open(os.path.join(cases_dir, "study.toml"), "w") as fh:
    fh.write(study_text + "\n[cases]\nfile = \"cases.csv\"\n")
h5c = os.path.join(scratch, "cases.h5")
p = run([exe, "run", os.path.join(cases_dir, "study.toml"), "-o", h5c, "--quiet"])
if check(p.returncode == 0, f"basin run with a case table ({p.returncode}) {p.stderr}"):
    compare(h5c, h5c, range(5), "case table (the results file as study)")
    tr = basin.trajectory(h5c, 3, 0.5)
    check(np.array_equal(tr.attrs["record"]["omega_rel_final"], basin.open(h5c).record(3)["omega_rel_final"]),
          "case table: the trajectory ends in the record's final state")

gy = os.path.join(src, "data", "reference", "ref_gyrostat.toml")
h5gy = os.path.join(scratch, "gy.h5")
p = run([exe, "run", gy, "-o", h5gy, "--quiet", "--samples", "4"])
if check(p.returncode == 0, f"basin run gyrostat ({p.returncode}) {p.stderr}"):
    compare(gy, h5gy, range(4), "gyrostat")

# ---- trajectory
row = 45  # sweep row 1 (K_rel = 2.5), sample 5
rec = r.record(row)
dt = 0.25
tr = basin.trajectory(tiny if False else h5, rec["index"], dt, sweep_index=rec["sweep_index"])
t = tr["t"].to_numpy()
check(t[0] == 0.0 and np.allclose(np.diff(t[:-1]), dt, rtol=0, atol=1e-12), "uniform grid of step dt")
check(t[-1] == rec["t_end"] and t[-1] - t[-2] <= dt + 1e-12, f"ends at t_end ({t[-1]} vs {rec['t_end']})")
u = tr.attrs["units"]
check(u["t"] == "s" and u["omega_rel_x"] == "rad/s" and u["torque_z"] == "N*m" and u["V"] == "J"
      and u["err_n"] == "rad" and u["H_x"] == "N*m*s", f"units {u}")
check({"torque_x", "torque_y", "torque_z", "alpha_x", "beta_z", "nu", "V", "err_n", "err_m"} <= set(tr.columns),
      "columns")
last = tr.iloc[-1]
for name in ("alpha", "beta", "omega_rel"):
    got = np.array([last[f"{name}_{a}"] for a in "xyz"])
    check(np.array_equal(got, rec[f"{name}_final"]), f"last point = {name}_final of the record")
al = tr[["alpha_x", "alpha_y", "alpha_z"]].to_numpy()
drift = np.max(np.abs(np.linalg.norm(al, axis=1) - 1))
check(drift <= rec["invariant_drift"] * (1 + 1e-9) + 1e-15,
      f"|alpha| - 1 on the grid within the run's invariant drift ({drift:.1e} vs {rec['invariant_drift']:.1e})")
V = tr["V"].to_numpy()
rise = np.max(np.diff(V)) / V[0]
check(rise < 1e-6, f"V does not rise along the interpolated grid (max relative rise {rise:.2e})")
check(bits(tr.attrs["record"]["t_end"]) == bits(rec["t_end"]), "trajectory's run = the file's run")

# The accepted steps equal `basin replay --trajectory`'s CSV.
steps = basin.trajectory(h5, rec["index"], 1.0, sweep_index=rec["sweep_index"], steps=True)
csvp = os.path.join(scratch, "replay.csv")
p = run([exe, "replay", h5, str(row), "--trajectory", csvp])
check(p.returncode == 0, f"replay ({p.returncode}) {p.stderr}")
with open(csvp) as fh:
    rows = list(csv.DictReader(fh))
check(len(rows) == len(steps), f"as many accepted steps as replay ({len(steps)} vs {len(rows)})")
worst = 0.0
for col in ("t", "omega_rel_x", "alpha_z", "beta_y", "V", "err_n", "nu"):
    a = np.array([float(x[col]) for x in rows])
    worst = max(worst, float(np.max(np.abs(a - steps[col].to_numpy()))))
check(worst == 0.0, f"steps equal replay's CSV (max diff {worst:.1e})")
# The torque column is the torque the run applied: its peak over the accepted steps is the
# record's torque_peak (run/ takes the max over the same steps).
peak = np.array([np.max(np.abs(steps[f"torque_{a}"].to_numpy())) for a in "xyz"])
check(np.allclose(peak, rec["torque_peak"], rtol=1e-12, atol=0),
      f"max |torque_i| over the steps = torque_peak ({peak} vs {rec['torque_peak']})")
try:
    basin.trajectory(h5, 0, 0.0)
    check(False, "dt = 0 must raise")
except ValueError as e:
    check("dt" in str(e), f"dt = 0 raises ({e})")

# ---- equilibria
eq = basin.equilibria(tiny, sweep_index=1)
fe = r.equilibria[r.equilibria["sweep_index"] == 1]
check(len(eq) == len(fe), f"as many equilibria as the file's sweep row 1 ({len(eq)} vs {len(fe)})")
check(np.allclose(np.sort(eq["U"]), np.sort(fe["U"]), rtol=1e-9, atol=1e-9), "same U values")
check(int(eq["is_target"].sum()) == 1 and eq.attrs["units"]["U"] == "J", "one target, units")

# ---- errors
try:
    basin.simulate("[study]\nname = 1\n", 0)
    check(False, "a bad study must raise")
except ValueError as e:
    check("name" in str(e), f"bad study: ValueError ({str(e)[:80]})")
try:
    basin.simulate(tiny, 0, 5)
    check(False, "sweep_index out of range must raise")
except IndexError as e:
    check("sweep" in str(e), f"sweep_index out of range: IndexError ({e})")
finish()
