"""The results file says what each /samples field is (docs/RESULTS.md, "What a field is"): every
dataset carries a `role` (identity, input, output), and a field a perturbation draws carries the
`perturbation` section that drew it. The analysis finds the sampled inputs from those attributes,
not from name prefixes: a perturbation field renamed to a name no prefix rule knows is still an
input of `derived.inputs`, and an output that happens to start with a perturbation's prefix is
not one. Files from before format 4 (no attributes) still read, by the old prefix rule.

Usage (ctest passes both): derived_roles_test.py BASIN_EXE SCRATCH_DIR"""

import os
import shutil

import h5py

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402
from basin import derived  # noqa: E402

STUDY = """
[study]
name = "roles"
samples = 12
seed = 11

[orbit]
omega0 = 1.0

[plant]
model = "rigid"
inertia = [4.0, 5.0, 6.0]

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = 1.5
kd = 1.0
model_inertia = "exact"
period = 0.1

[disturbance]
torque_body = [{ dist = "normal", mean = 0.0, sigma = 1e-3 }, 0.0, 0.0]

[sensor]
rate_bias = { dist = "normal", mean = 0.0, sigma = 1e-4 }

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.05 }

[integrator]
method = "dopri5"
rtol = 1e-7
atol = 1e-10
t_final = 60.0

[convergence]
angle_tol_deg = 3.0
rate_tol = 1e-2
window = 5.0
"""
toml = os.path.join(scratch, "roles.toml")
with open(toml, "w") as fh:
    fh.write(STUDY)
h5 = os.path.join(scratch, "roles.h5")
p = run([exe, "run", toml, "-o", h5, "--quiet"])
check(p.returncode == 0, f"basin run: {p.returncode} {p.stderr}")

r = basin.open(h5)
fields = r.fields()
check(set(r.roles) == set(fields), f"every /samples field has a role: missing "
      f"{sorted(set(fields) - set(r.roles))}")
check(set(r.roles.values()) <= {"identity", "input", "output"},
      f"roles are identity/input/output: {sorted(set(r.roles.values()))}")
check(r.roles.get("index") == "identity", f"index is identity: {r.roles.get('index')}")
check(r.roles.get("outcome") == "output", f"outcome is output: {r.roles.get('outcome')}")
check(r.roles.get("alpha0") == "input", f"alpha0 is input: {r.roles.get('alpha0')}")
for name in derived.OUTPUTS:
    if name in r.roles:
        check(r.roles[name] != "input", f"{name}: listed as an output, file says input")
drawn = derived.perturbation_inputs(r)
check(r.perturbation_of.get("disturbance_torque_body") == "disturbance",
      f"disturbance_torque_body drawn by [disturbance]: {r.perturbation_of}")
check(r.perturbation_of.get("sensor_rate_bias") == "sensor",
      f"sensor_rate_bias drawn by [sensor]: {r.perturbation_of}")
check("disturbance_torque_body" in drawn and "sensor_rate_bias" in drawn,
      f"perturbation_inputs finds both: {drawn}")
labels = [name for name, *_ in derived.inputs(r)]
check(any(n.startswith("disturbance_torque_body") for n in labels),
      f"derived.inputs lists the disturbance torque: {labels}")

# Rename the perturbation's dataset to a name no prefix rule knows, keeping its attributes: it is
# still an input, because the file says so.
renamed = os.path.join(scratch, "renamed.h5")
shutil.copy(h5, renamed)
with h5py.File(renamed, "r+") as f:
    f["samples"].move("disturbance_torque_body", "body_torque_x")
r2 = basin.open(renamed)
check("body_torque_x" in derived.perturbation_inputs(r2),
      f"a renamed perturbation field is still an input: {derived.perturbation_inputs(r2)}")
check(any(n.startswith("body_torque_x") for n, *_ in derived.inputs(r2)),
      "derived.inputs follows the attribute, not the name")

# An output given a perturbation's prefix stays an output (its role says so).
with h5py.File(renamed, "r+") as f:
    f["samples"].move("t_settle", "sensor_t_settle")
r3 = basin.open(renamed)
check("sensor_t_settle" not in derived.perturbation_inputs(r3),
      "an output with a perturbation's prefix is not an input")

# A file without the attributes (before format 4) falls back to the prefixes.
old = os.path.join(scratch, "old.h5")
shutil.copy(h5, old)
with h5py.File(old, "r+") as f:
    for ds in f["samples"].values():
        for a in ("role", "perturbation"):
            if a in ds.attrs:
                del ds.attrs[a]
r4 = basin.open(old)
check(not r4.roles and not r4.perturbation_of, "no attributes read from an old file")
check(set(derived.perturbation_inputs(r4)) >= {"disturbance_torque_body", "sensor_rate_bias"},
      f"old files: prefix rule: {derived.perturbation_inputs(r4)}")

finish()
