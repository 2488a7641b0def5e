"""Per-sweep-row basin maps (results format 3, docs/RESULTS.md#basin_mapsname).

The rows of a sweep share their initial conditions, so a map pooled over the rows mixes their
basins. For the reference K_rel sweep (data/reference/ref_sweep_rk4.h5, which the reference
identity test keeps equal to a fresh run) every map has n_rows and converged_rows of shape
[s, bins...] that sum over the rows to the pooled n and converged; each row's map counts that
row's runs (all of them for a map whose range covers every sample, and its converged runs
equal the row's /sweep count); the per-row counts binned over the initial angles are the same
in every row (the same initial conditions) while the converged counts differ (K_rel 0.7 vs
2.5); the pooled counts carry the `pooled` attribute; and a study without a sweep has no
per-row counts.

Usage (ctest passes both): basin_map_rows_test.py BASIN_EXE SCRATCH_DIR
"""

import os
import sys

import h5py
import numpy as np

failed = 0


def check(cond, what):
    global failed
    print(("PASS: " if cond else "FAIL: ") + what)
    failed += 0 if cond else 1


src = os.environ.get("BASIN_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
ref = os.path.join(src, "data", "reference")
with h5py.File(os.path.join(ref, "ref_sweep_rk4.h5"), "r") as f:
    s = f["sweep/values"].shape[0]
    per_row_n = f["sweep/n"][()]
    per_row_conv = f["sweep/counts"][()][:, 0]
    for name, m in f["basin_maps"].items():
        n, c = m["n"][()], m["converged"][()]
        nr, cr = m["n_rows"][()], m["converged_rows"][()]
        check(nr.shape == (s,) + n.shape and cr.shape == nr.shape,
              f"{name}: n_rows, converged_rows of shape {nr.shape} = (s,) + {n.shape}")
        check(np.array_equal(nr.sum(axis=0), n) and np.array_equal(cr.sum(axis=0), c),
              f"{name}: the rows sum to the pooled n and converged")
        check(np.all(cr <= nr), f"{name}: converged <= runs in every bin of every row")
        check("pooled" in m["n"].attrs and "pooled" in m["converged"].attrs,
              f"{name}: the pooled counts say so")
        if name in ("err_n0", "err_m0", "angle0", "err_n0_err_m0"):
            # Ranges covering every initial condition, binned over what every row shares.
            flat_n = nr.reshape(s, -1)
            check(np.array_equal(flat_n.sum(axis=1), per_row_n),
                  f"{name}: each row's map holds all its runs")
            check(all(np.array_equal(flat_n[0], flat_n[k]) for k in range(s)),
                  f"{name}: the same initial conditions in every row")
            check(np.array_equal(cr.reshape(s, -1).sum(axis=1), per_row_conv),
                  f"{name}: each row's converged runs equal /sweep counts[:, 0]")
            check(not np.array_equal(cr[0], cr[-1]),
                  f"{name}: the rows' basins differ (K_rel {f['sweep/values'][0]} vs "
                  f"{f['sweep/values'][-1]})")
with h5py.File(os.path.join(ref, "ref_exact.h5"), "r") as f:
    check(all("n_rows" not in m and "pooled" not in m["n"].attrs
              for m in f["basin_maps"].values()), "no sweep: no per-row counts, nothing pooled")
print("failed:", failed)
sys.exit(1 if failed else 0)
