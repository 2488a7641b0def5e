"""`basin sensitivity` (docs/PYTHON.md#sensitivity): on a study where K_rel is drawn below and
above 1 (below 1 the Lyapunov function is not positive definite, (1.6), and runs come to rest
at spurious equilibria), K_rel is ranked first with an AUC CI above 0.5 (converged runs have
the larger K_rel), and P(converged) rises along it; an input with no effect (a plant moment
drawn within ±0.025 %) has a CI that covers 0.5. The DeLong interval's false-alarm rate is
measured on 2000 synthetic null inputs of the same group sizes: it must be 5 % ± 1.5 %
(binomial 3σ at n = 2000 is ±1.5 %). Drawn with a correlation of 0.95 to K_rel, the null input
separates through it, and the output names the correlated keys. Text, JSON and figure outputs;
exit codes.

Usage (ctest passes both): sensitivity_test.py BASIN_EXE SCRATCH_DIR"""

import json
import os

import numpy as np

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402
from basin import stats  # noqa: E402

STUDY = """
[study]
name = "sensitivity_planted"
samples = 300
seed = 2024

[orbit]
omega0 = 1.0

[plant]
model = "rigid"
inertia = [{ dist = "uniform", low = 3.999, high = 4.001 }, 5.0, 6.0]

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = { dist = "uniform", low = 0.3, high = 1.7 }
kd = 1.0
model_inertia = "exact"

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.05 }

[integrator]
method = "dopri5"
rtol = 1e-6
atol = 1e-9
t_final = 80.0

[convergence]
angle_tol_deg = 3.0
rate_tol = 1e-2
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
df = basin.sensitivity.analyse(r)
n_conv, n_fail = df.attrs["n_converged"], df.attrs["n_failed"]
print(f"{n_conv} converged, {n_fail} failed")
print(df[["input", "auc", "ci_low", "ci_high", "separates"]].to_string())
check(n_conv > 30 and n_fail > 30, "both outcome classes present")
top = df.iloc[0]
check(top["input"] in ("K_rel", "K"), f"the planted driver ranks first ({top['input']})")
kr = df[df["input"] == "K_rel"].iloc[0]
check(kr["ci_low"] > 0.5 and kr["auc"] > 0.8, f"K_rel AUC {kr['auc']:.3f} [{kr['ci_low']:.3f}, {kr['ci_high']:.3f}] > 0.5")
check(kr["direction"] == "higher → converged", "direction")
null = df[df["input"] == "inertia_xx"]
if check(len(null) == 1, "the null input (inertia_xx) is analysed"):
    nr = null.iloc[0]
    check(nr["ci_low"] <= 0.5 <= nr["ci_high"] and not nr["separates"],
          f"null input's CI covers 0.5: {nr['auc']:.3f} [{nr['ci_low']:.3f}, {nr['ci_high']:.3f}]")
b = df.attrs["binned"]["K_rel"]
check(b["p"].iloc[0] < 0.5 < b["p"].iloc[-1] and b["n"].sum() == r.n_rows,
      f"binned P(converged) rises along K_rel ({b['p'].iloc[0]:.2f} -> {b['p'].iloc[-1]:.2f})")
check(all(x not in set(df["input"]) for x in ("control_effort", "t_settle", "n_rhs")), "outputs are not inputs")

# The AUC itself against a direct O(n^2) count, ties included.
rng = np.random.default_rng(5)
xa, xb = rng.integers(0, 6, 40).astype(float), rng.integers(0, 6, 31).astype(float)
direct = np.mean([(1.0 if a > b_ else 0.5 if a == b_ else 0.0) for a in xa for b_ in xb])
check(abs(stats.auc_delong(xa, xb)["auc"] - direct) < 1e-12, "AUC = Mann–Whitney count with ties")

# False-alarm rate of the DeLong interval under the null, at this study's group sizes.
trials, alarms = 2000, 0
for _ in range(trials):
    x = rng.normal(size=n_conv + n_fail)
    a = stats.auc_delong(x[:n_conv], x[n_conv:])
    alarms += int(a["ci_low"] > 0.5 or a["ci_high"] < 0.5)
rate = alarms / trials
print(f"false-alarm rate of the 95% DeLong interval on null inputs: {rate:.3%} ({alarms}/{trials})")
check(abs(rate - 0.05) <= 0.015, f"false-alarm rate {rate:.3%} within 5% ± 1.5%")

# ---- the subcommand: text, JSON, figure
p = run([exe, "sensitivity", h5])
check(p.returncode == 0 and "K_rel" in p.stdout.splitlines()[6], f"text output ranks K_rel first ({p.returncode})\n{p.stdout}{p.stderr}")
svg = os.path.join(scratch, "sens.svg")
p = run([exe, "sensitivity", h5, "--json", "--plot", svg])
check(p.returncode == 0, f"--json --plot exits 0 ({p.stderr})")
try:
    j = json.loads(p.stdout)
    check(j["schema"] == "basin-sensitivity" and j["inputs"][0]["input"] in ("K_rel", "K")
          and j["inputs"][0]["ci_low"] > 0.5 and j["inputs"][0]["binned"], "JSON content")
except ValueError as e:
    check(False, f"JSON parses ({e})")
check(os.path.isfile(svg) and open(svg).read(200).lstrip().startswith("<?xml"), "SVG figure written")
check(j["correlated"] == [], "JSON: no correlated keys without [correlation]")

# Correlated inputs: the null moment drawn with a correlation of 0.95 to K_rel now separates
# through its partner (its marginal AUC is K_rel's effect), and the output says so.
ctoml = os.path.join(scratch, "correlated.toml")
with open(ctoml, "w") as fh:
    fh.write(STUDY.replace('"sensitivity_planted"', '"sensitivity_correlated"')
             + '\n[correlation]\nkeys = ["plant.inertia.x", "control.K_rel"]\n'
               'matrix = [[1.0, 0.95], [0.95, 1.0]]\n')
ch5 = os.path.join(scratch, "correlated.h5")
p = run([exe, "run", ctoml, "-o", ch5, "--quiet"])
if check(p.returncode == 0, f"basin run correlated ({p.returncode}) {p.stderr}"):
    cdf = basin.sensitivity.analyse(basin.open(ch5))
    cn = cdf[cdf["input"] == "inertia_xx"].iloc[0]
    check(cn["separates"], f"the correlated null input separates through K_rel: {cn['auc']:.3f}")
    p = run([exe, "sensitivity", ch5])
    check(p.returncode == 0 and "note: plant.inertia.x, control.K_rel are drawn correlated" in p.stdout,
          f"the text names the correlated keys\n{p.stdout}")
    p = run([exe, "sensitivity", ch5, "--json"])
    check(p.returncode == 0 and json.loads(p.stdout)["correlated"] == ["plant.inertia.x", "control.K_rel"],
          "JSON lists the correlated keys")
p = run([exe, "sensitivity", os.path.join(scratch, "missing.h5")])
check(p.returncode == 2 and "missing.h5" in p.stderr, f"missing file: exit 2 ({p.returncode})")
env = dict(os.environ, BASIN_PYTHON="/nonexistent/python3")
p = run([exe, "sensitivity", h5], env=env)
check(p.returncode == 3 and "BASIN_PYTHON" in p.stderr, f"no usable Python: exit 3 ({p.returncode}) {p.stderr}")
finish()
