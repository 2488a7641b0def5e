"""Results format 3 is self-describing for xarray and netCDF (docs/RESULTS.md#dimensions).

Runs a small sweep study and opens /samples and /sweep with xarray through every installed
netCDF backend (h5netcdf, netcdf4): the dimensions must be the named ones (run, xyz, xyz_col;
sweep, outcome), with their labels, and the values equal to h5py's. Without either backend
it checks the dimension scales with h5py alone.

Usage (ctest passes both): xarray_dims_test.py BASIN_EXE SCRATCH_DIR
"""

import importlib.util
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

failed = 0


def check(cond, what):
    global failed
    print(("PASS: " if cond else "FAIL: ") + what)
    failed += 0 if cond else 1


exe, scratch = sys.argv[1], sys.argv[2]
src = os.environ.get("BASIN_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
out = os.path.join(scratch, "sweep.h5")
r = subprocess.run([exe, "run", os.path.join(src, "data", "reference", "ref_sweep_rk4.toml"),
                    "-o", out, "--samples", "20", "-q"], capture_output=True, text=True)
check(r.returncode == 0, f"basin run exit {r.returncode}: {r.stderr.strip()}")
if r.returncode != 0:
    sys.exit(1)

with h5py.File(out, "r") as f:
    n = f["samples/outcome"].shape[0]
    outcome = f["samples/outcome"][()]
    alpha0 = f["samples/alpha0"][()]
    values = f["sweep/values"][()]
    names = list(h5py.check_enum_dtype(f["samples/outcome"].dtype))
    check(f.attrs["overrides"] == "--samples 20", f"overrides = {f.attrs['overrides']!r}")
    for path, want in [("samples/alpha0", ["run", "xyz"]),
                       ("samples/inertia", ["run", "xyz", "xyz_col"]),
                       ("samples/outcome", ["run"]), ("sweep/counts", ["sweep", "outcome"]),
                       ("sweep/p_converged", ["sweep"])]:
        got = [d[0].name.split("/")[-1] if len(d) else None for d in f[path].dims]
        check(got == want, f"h5py: {path} dimension scales {got} == {want}")

backends = [b for b in ("h5netcdf", "netCDF4") if importlib.util.find_spec(b) is not None]
if importlib.util.find_spec("xarray") is None:
    backends = []
print("netCDF backends:", backends or "none (h5py checks only)")
for b in backends:
    import xarray as xr

    engine = b.lower()
    with xr.open_dataset(out, group="samples", engine=engine) as ds:
        check(dict(ds.sizes) == {"run": n, "xyz": 3, "xyz_col": 3}, f"{engine}: /samples dims "
              f"{dict(ds.sizes)}")
        check(ds["alpha0"].dims == ("run", "xyz"), f"{engine}: alpha0 dims {ds['alpha0'].dims}")
        check(ds["inertia"].dims == ("run", "xyz", "xyz_col"), f"{engine}: inertia dims")
        check(list(ds["xyz"].values) == ["x", "y", "z"], f"{engine}: xyz labels")
        check(np.array_equal(ds["run"].values, np.arange(n)), f"{engine}: run == 0..N-1")
        check(np.array_equal(ds["outcome"].values, outcome), f"{engine}: outcome codes equal")
        check(np.array_equal(ds["alpha0"].values, alpha0), f"{engine}: alpha0 equal")
    with xr.open_dataset(out, group="sweep", engine=engine) as ds:
        check(ds["counts"].dims == ("sweep", "outcome"), f"{engine}: counts dims "
              f"{ds['counts'].dims}")
        check(np.array_equal(ds["sweep"].values, values), f"{engine}: sweep == values")
        check(list(ds["outcome"].values) == names, f"{engine}: outcome labels = enum names")

print("failed:", failed)
sys.exit(1 if failed else 0)
