"""`basin sensitivity --metric NAME` (docs/PYTHON.md#sensitivity) and the minimum-count guard of
every sensitivity test.

A planted study: every run converges from a start within 0.1° of the target, with the initial
rate drawn N(0, 0.05²) per axis and kd = 3, so the peak torque is set by the initial rate (the
kd ω term, about 0.2 N·m, against a stiffness term below 0.03 N·m): |ω1(0)| must rank first for
torque_peak with a bootstrap interval of ρ that excludes 0, and an input with no effect (a plant
moment drawn within ±0.025 %) must have an interval that covers 0.

The false-alarm rate of the intervals is measured on synthetic null inputs (200 seeds × 5
inputs, n = 200, 400 resamples): it must be 5 % ± 2.1 % (3σ of a binomial rate at 1000
inputs). The guard: with 1 converged run against the rest, the AUC flags no input and says why;
with fewer than 20 runs where the metric is defined, rank correlations flag none.

Usage (ctest passes both): sensitivity_metric_test.py BASIN_EXE SCRATCH_DIR"""

import json
import os

import numpy as np

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402
from basin import sensitivity, stats  # noqa: E402

STUDY = """
[study]
name = "sensitivity_metric_planted"
samples = 200
seed = 77

[plant]
model = "rigid"
inertia = [{ dist = "uniform", low = 3.999, high = 4.001 }, 5.0, 6.0]

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = 13.0
kd = 3.0

[initial]
attitude = { dist = "ball", max_angle_deg = 0.1 }
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.05 }

[integrator]
method = "dopri5"
rtol = 1e-8
atol = 1e-11
t_final = 60.0

[convergence]
angle_tol_deg = 0.5
rate_tol = 1e-3
dwell = 2.0
"""
toml = os.path.join(scratch, "planted.toml")
with open(toml, "w") as fh:
    fh.write(STUDY)
h5 = os.path.join(scratch, "planted.h5")
p = run([exe, "run", toml, "-o", h5, "--quiet"])
if not check(p.returncode == 0, f"basin run ({p.returncode}) {p.stderr}"):
    finish()

r = basin.open(h5)
df = sensitivity.analyse_metric(r, "torque_peak")
print(df[["input", "rho", "rho_low", "rho_high", "prcc", "prcc_low", "prcc_high", "flagged"]]
      .to_string())
check(df.attrs["n"] == r.n_rows and df.attrs["guard"] is None, "every run has torque_peak")
top = df.iloc[0]
check(top["input"] == "omega0_norm", f"the planted driver ranks first ({top['input']})")
check(top["rho_low"] > 0.0 and top["flagged"],
      f"its interval excludes 0: {top['rho']:.3f} [{top['rho_low']:.3f}, {top['rho_high']:.3f}]")
check(top["direction"] == "higher → larger torque_peak", "direction")
null = df[df["input"] == "inertia_xx"]
if check(len(null) == 1, "the null input (inertia_xx) is analysed"):
    nr = null.iloc[0]
    check(nr["rho_low"] <= 0.0 <= nr["rho_high"] and not nr["flagged"],
          f"the null input's interval covers 0: {nr['rho']:.3f} [{nr['rho_low']:.3f}, "
          f"{nr['rho_high']:.3f}]")
again = sensitivity.analyse_metric(r, "torque_peak")
check(np.array_equal(again["rho_low"].to_numpy(), df["rho_low"].to_numpy()),
      "the bootstrap is reproducible (fixed seed)")

# ---- the false-alarm rate on null inputs
alarms = alarms_prcc = total = 0
for seed in range(200):
    rng = np.random.default_rng(5000 + seed)
    x = rng.normal(size=(200, 5))
    y = np.exp(rng.normal(size=200))
    c = stats.rank_correlations(x, y, replicates=400, seed=seed)
    alarms += int(np.sum((c["rho_low"] > 0) | (c["rho_high"] < 0)))
    alarms_prcc += int(np.sum((c["prcc_low"] > 0) | (c["prcc_high"] < 0)))
    total += 5
rate, rate_p = alarms / total, alarms_prcc / total
print(f"false-alarm rate on null inputs: rho {rate:.2%} ({alarms}/{total}), PRCC {rate_p:.2%}")
check(abs(rate - 0.05) <= 0.021, f"rho false-alarm rate {rate:.2%} within 5% ± 2.1%")
check(abs(rate_p - 0.05) <= 0.021, f"PRCC false-alarm rate {rate_p:.2%} within 5% ± 2.1%")

# ---- the guards
conv = r.field("outcome").copy()
r._fields["outcome"] = np.where(np.arange(conv.size) == 0, 0, 2).astype(conv.dtype)
g = sensitivity.analyse(r)
check(g.attrs["guard"] is not None and "too few runs in one class" in g.attrs["guard"]
      and not g["separates"].any(), f"1 converged run: no input flagged ({g.attrs['guard']})")
text = sensitivity.to_text(r, g)
check("not flagged: too few runs in one class" in text, "the text says why nothing is flagged")
r._fields["outcome"] = conv
few = r._fields["torque_rms"].copy()
r._fields["torque_rms"] = np.where(np.arange(few.size) < 15, few, np.nan)
m = sensitivity.analyse_metric(r, "torque_rms", replicates=50)
check(m.attrs["guard"] is not None and not m["flagged"].any(),
      f"15 runs with the metric: nothing flagged ({m.attrs['guard']})")
r._fields["torque_rms"] = few

# ---- the subcommand
p = run([exe, "sensitivity", h5, "--metric", "torque_peak"])
check(p.returncode == 0 and "omega0_norm" in p.stdout.splitlines()[6],
      f"text ranks omega0_norm first ({p.returncode})\n{p.stdout}{p.stderr}")
p = run([exe, "sensitivity", h5, "--metric", "torque_peak", "--json"])
try:
    j = json.loads(p.stdout)
    check(j["metric"] == "torque_peak" and j["units"] == "N*m" and j["guard"] is None
          and j["inputs"][0]["input"] == "omega0_norm" and j["inputs"][0]["rho_low"] > 0,
          "JSON content")
except ValueError as e:
    check(False, f"JSON parses ({e}) {p.stderr}")
p = run([exe, "sensitivity", h5, "--metric", "pointing"])
check(p.returncode == 2 and "unknown metric" in p.stderr, f"unknown metric: exit 2 ({p.returncode})")
p = run([exe, "sensitivity", h5, "--metric", "wheel_momentum_max"])
check(p.returncode == 2 and "not stored" in p.stderr, f"a metric the file lacks: exit 2 ({p.returncode}) {p.stderr}")
if (conv == 0).all():
    p = run([exe, "sensitivity", h5])
    check(p.returncode == 0 and "not flagged: every run has the same outcome class" in p.stdout,
          f"every run converged: the AUC says so ({p.returncode})\n{p.stdout}")
finish()
