"""Kept time series in Python (docs/PYTHON.md, docs/RESULTS.md#trajectories): a study keeping its
20 worst runs by err_n_rms_window opens with r.trajectories holding those 20 rows, each a
DataFrame whose last point is the row's final state in r.samples bit for bit, with units; the
torque is zero before the control delay; trajectory_xarray gives the same series on dimension
time; `basin inspect` lists them; and basin.trajectory and `basin replay --trajectory` carry the
applied torque and the measured state. Exit 77 (skipped) when numpy, h5py or pandas is missing.

Usage (ctest passes both): kept_trajectories_test.py BASIN_EXE SCRATCH_DIR"""

import csv
import os
import sys

try:
    import h5py  # noqa: F401
    import numpy as np
    import pandas  # noqa: F401
except ImportError as e:
    print(f"skipped: {e}")
    sys.exit(77)

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402

with open(os.path.join(src, "tests", "data", "studies", "hardware.toml")) as fh:
    text = fh.read()
text = text.replace("samples = 40", "samples = 50")
text += '\n[output]\ntrajectories = { select = "worst 20 by err_n_rms_window" }\n'
study = os.path.join(scratch, "kept.toml")
with open(study, "w") as fh:
    fh.write(text)
h5 = os.path.join(scratch, "kept.h5")
p = run([exe, "run", study, "-o", h5, "--quiet", "--threads", "2"])
check(p.returncode == 0, f"basin run exits 0 ({p.returncode}) {p.stderr}")

r = basin.open(h5)
rows = sorted(r.trajectories)
worst = list(np.argsort(-r.samples["err_n_rms_window"].to_numpy(), kind="stable")[:20])
check(len(rows) == 20, f"20 kept series ({len(rows)})")
check(rows == sorted(int(i) for i in worst), "the 20 worst rows by err_n_rms_window")
check(r.trajectories_attrs.get("select") == "worst 20 by err_n_rms_window", "the selection")


def bits(a):
    return np.asarray(a, np.float64).tobytes()


for row in rows:
    df = r.trajectories[row]
    rec = r.record(row)
    last = df.iloc[-1]
    for name in ("omega_rel", "alpha", "beta"):
        got = np.array([last[f"{name}_{a}"] for a in "xyz"])
        check(bits(got) == bits(rec[f"{name}_final"]), f"row {row}: last point = {name}_final")
    check(bits(last["t"]) == bits(rec["t_end"]), f"row {row}: ends at t_end")
    check(df.columns[0] == "t", "t first")
    check(df.attrs["group"]["index"] == rec["index"], f"row {row}: its sample index")
    check(df["torque_x"].iloc[0] == 0.0 and df["torque_y"].iloc[0] == 0.0,
          f"row {row}: no torque before the delay")

df = r.trajectories[rows[0]]
u = df.attrs["units"]
check(u["t"] == "s" and u["torque_x"] == "N*m" and u["omega_rel_meas_z"] == "rad/s"
      and u["err_n"] == "rad" and u["V"] == "J", f"units {u}")
check("H_x" not in df.columns, "no wheel momentum on a rigid plant")

try:
    import xarray  # noqa: F401
    have_xarray = True
except ImportError:
    have_xarray = False
if have_xarray:
    ds = r.trajectory_xarray(rows[0])
    check(ds["torque"].dims == ("time", "xyz"), f"torque on (time, xyz) {ds['torque'].dims}")
    check(ds["torque"].attrs.get("units") == "N*m", "units on the variable")
    check(np.array_equal(ds["time"].to_numpy(), df["t"].to_numpy()), "time coordinate = t")
    check(np.array_equal(ds["alpha_meas"].to_numpy()[:, 2], df["alpha_meas_z"].to_numpy()),
          "the same values as the DataFrame")
    check(list(r.to_xarray().attrs["trajectory_rows"]) == rows, "to_xarray names the kept rows")

p = run([exe, "inspect", h5])
check(p.returncode == 0 and "kept trajectories" in p.stdout
      and "worst 20 by err_n_rms_window" in p.stdout, f"inspect lists them: {p.stdout[-600:]}")
check(all(f" {row} " in p.stdout for row in rows), "inspect names every kept row")

# basin.trajectory and replay --trajectory carry the applied torque and the measurement.
row = rows[0]
rec = r.record(row)
tr = basin.trajectory(h5, rec["index"], 0.001, sweep_index=rec.get("sweep_index", 0))
early = tr[tr["t"] < 0.01]
check(len(early) > 0 and (early[["torque_x", "torque_y", "torque_z"]].to_numpy() == 0).all(),
      "basin.trajectory: zero torque before the delay")
check({"omega_rel_meas_x", "alpha_meas_y", "beta_meas_z"} <= set(tr.columns), "measured columns")
csv_path = os.path.join(scratch, "row.csv")
p = run([exe, "replay", h5, str(row), "--trajectory", csv_path])
check(p.returncode == 0, f"replay exits 0: {p.stderr}")
with open(csv_path) as fh:
    lines = list(csv.DictReader(fh))
check(float(lines[0]["torque_x"]) == 0.0 and "beta_meas_z" in lines[0], "CSV columns")
stored = r.trajectories[row]
check(len(lines) == len(stored), f"CSV rows = the stored series ({len(lines)} vs {len(stored)})")
check(all(float(lines[i]["torque_z"]) == stored["torque_z"].iloc[i] for i in range(len(lines))),
      "the CSV torque is the stored torque")

finish()
