"""basin.open on a real small study (docs/PYTHON.md): the samples DataFrame (one row per run,
vector fields as _x/_y/_z columns, outcome categorical with the names, the sweep value), the
tables, the xarray Dataset's named dimensions, agreement with the file read by h5py alone and
with the engine's own statistics; a copy of the file with the format-3 additions (outcome as an
HDF5 enum, dimension scales, config_resolved, overrides, per-row basin maps) reads alike and
takes the outcome names from the enum; and the `.partial` journal of an interrupted study reads
as the first rows of the finished file, bit for bit.

Usage (ctest passes both): reader_test.py BASIN_EXE SCRATCH_DIR"""

import os
import shutil
import signal
import subprocess
import time

import h5py
import numpy as np

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402

study = os.path.join(src, "tests", "data", "studies", "tiny.toml")
h5 = os.path.join(scratch, "tiny.h5")
p = run([exe, "run", study, "-o", h5, "--quiet", "--samples", "60"])
check(p.returncode == 0, f"basin run exits 0 ({p.returncode}) {p.stderr}")

r = basin.open(h5)
N = 120  # 60 samples x 2 sweep values
df = r.samples
check(df.shape[0] == N, f"one row per run ({df.shape})")
with h5py.File(h5, "r") as f:
    s = f["samples"]
    n_cols = 0
    # Format 3 labels the axes with dimension-scale datasets (run, xyz, xyz_col), which are
    # coordinates, not per-run fields.
    fields = {name: d for name, d in s.items() if not h5py.h5ds.is_scale(d.id)}
    for name, d in fields.items():
        n_cols += int(np.prod(d.shape[1:])) if d.ndim > 1 else 1
    check(df.shape[1] == n_cols + 1, f"columns = stored components + sweep_value ({df.shape[1]} vs {n_cols} + 1)")
    for name, d in fields.items():
        a = d[()]
        if name == "outcome":
            check(np.array_equal(df["outcome"].cat.codes.to_numpy(), a), "outcome codes")
        elif a.ndim == 1:
            check(np.array_equal(df[name].to_numpy(), a, equal_nan=True), f"column {name}")
        elif a.ndim == 2:
            for i, ax in enumerate("xyz"):
                check(np.array_equal(df[f"{name}_{ax}"].to_numpy(), a[:, i], equal_nan=True),
                      f"column {name}_{ax}")
        else:
            check(np.array_equal(df[f"{name}_xy"].to_numpy(), a[:, 0, 1]), f"column {name}_xy")
    sweep_values = f["sweep/values"][()]
    sw_idx = s["sweep_index"][()]
    summ = dict(f["summary"].attrs)
    sweep_lo = f["sweep/ci_low"][()]
check(list(df.columns[:4]) == ["index", "sweep_index", "sweep_value", "outcome"], "identity first")
check(str(df["outcome"].dtype) == "category", "outcome is categorical")
check(list(df["outcome"].cat.categories) == basin.OUTCOME_NAMES, "outcome names in code order")
check(np.array_equal(df["sweep_value"].to_numpy(), sweep_values[sw_idx]), "sweep value per run")
check(df.attrs["units"].get("omega_rel0_x") == "rad/s", "units of vector columns")
check(r.config["study"]["name"] == "tiny" and r.config["sweep"]["values"] == [1.0, 2.5],
      "config parsed from the stored TOML")
# Summary: counts equal the engine's; Wilson interval equal to the engine's.
check(int(r.summary.loc["converged", "count"]) == summ["count_converged"], "summary count")
check(abs(r.summary.loc["converged", "ci_low"] - summ["ci_low"]) < 1e-12, "Wilson = engine's")
check(r.summary.attrs["p_converged"] == summ["p_converged"], "summary attrs kept")
check(r.sweep is not None and list(r.sweep["value"]) == [1.0, 2.5], "sweep table")
check(np.allclose(r.sweep["ci_low"], sweep_lo, rtol=0, atol=0), "sweep CI as stored")
check(r.attractors is not None and {"alpha_x", "count", "fraction", "sweep_index"} <= set(r.attractors.columns),
      "attractors DataFrame")
check(r.equilibria is not None and "eigenvalue_0" in r.equilibria and
      r.equilibria["eigenvalue_0"].dtype.kind == "c", "equilibria with complex eigenvalues")
bt = r.outcome_table(by_sweep=True)
check(len(bt) == 2 * len(basin.OUTCOME_NAMES) and bt["count"].sum() == N, "per-row outcome table")

x = r.to_xarray()
check(x.sizes["run"] == N and x.sizes["xyz"] == 3 and x.sizes["sweep"] == 2,
      f"xarray dims run, xyz, sweep ({dict(x.sizes)})")
check(x["alpha0"].dims == ("run", "xyz") and x["inertia"].dims == ("run", "xyz", "xyz_col"),
      "vector and matrix dims")
check(x["sweep_p_converged"].dims == ("sweep",) and list(x["sweep"].values) == [1.0, 2.5],
      "sweep table on the sweep dimension")
check(x["outcome"].attrs["flag_meanings"].split()[0] == "converged", "CF flags of outcome")
rec = r.record(5)
check(rec["alpha0"].shape == (3,) and rec["inertia"].shape == (3, 3) and isinstance(rec["index"], int),
      "record(row) has the file's shapes")

# ---- Format 3 additions, written with h5py onto a copy.
f3 = os.path.join(scratch, "tiny_f3.h5")
shutil.copy(h5, f3)
names3 = list(basin.OUTCOME_NAMES)
names3[5] = "wall_clock_timeout"  # a name only the enum knows
with h5py.File(f3, "a") as f:
    f.attrs["format_version"] = 3
    f.attrs["config_resolved"] = f.attrs["config"] + "\n[extra]\nresolved = true\n"
    f.attrs["overrides"] = "--samples 60"
    s = f["samples"]
    codes = s["outcome"][()]
    del s["outcome"]
    et = h5py.enum_dtype({n: i for i, n in enumerate(names3)}, basetype="i1")
    s.create_dataset("outcome", data=codes.astype("i1"), dtype=et)
    # The engine writes format 3 itself; what a format-3 file has, the copy keeps, and what
    # an older engine's file lacks is added here.
    if "run" not in s:
        s["run"] = np.arange(N)
        s["run"].make_scale("run")
        s["xyz"] = np.arange(3)
        s["xyz"].make_scale("xyz")
        s["alpha0"].dims[0].attach_scale(s["run"])
        s["alpha0"].dims[1].attach_scale(s["xyz"])
    if "sweep" not in f["sweep"]:
        f["sweep"]["sweep"] = np.arange(2)
        f["sweep"]["sweep"].make_scale("sweep")
    g = f["basin_maps/err_n0"]
    nx = g["n"].shape[0]
    for k in ("n_rows", "converged_rows"):
        if k in g:
            del g[k]
    g["n_rows"] = np.vstack([g["n"][()], np.zeros(nx, dtype=np.int64)])
    g["converged_rows"] = np.vstack([g["converged"][()], np.zeros(nx, dtype=np.int64)])
r3 = basin.open(f3)
check(r3.format_version == 3, "format 3 file opens")
check(list(r3.samples["outcome"].cat.categories) == names3, "outcome names from the HDF5 enum")
check(np.array_equal(r3.samples["outcome"].cat.codes.to_numpy(), codes), "enum codes")
check("run" not in r3.fields() and "xyz" not in r3.fields(), "dimension scales are not fields")
check(r3.samples.shape == df.shape, f"same DataFrame shape ({r3.samples.shape})")
check(r3.config.get("extra", {}).get("resolved") is True, "config from config_resolved")
check(r3.overrides == "--samples 60", "overrides attribute")
check(len(r3.sweep.columns) == len(r.sweep.columns) and "sweep" not in r3.sweep.columns
      and "count_wall_clock_timeout" in r3.sweep.columns,
      "the sweep's scale is not a column; counts named by the enum")
bm = r3.basin_maps["err_n0"]
check(bm.n_rows is not None and bm.row(0)[0].sum() == bm.n.sum(), "per-row basin map counts read")
check(r3.to_xarray().sizes["run"] == N, "format 3 to_xarray")

# ---- A .partial journal: interrupt a longer study, read it, finish it, compare.
kill = os.path.join(src, "tests", "data", "studies", "kill.toml")
out = os.path.join(scratch, "kill.h5")
part = out + ".partial"
proc = subprocess.Popen([exe, "run", kill, "-o", out, "--quiet"], stdout=subprocess.DEVNULL,
                        stderr=subprocess.PIPE)
deadline = time.time() + 60
while time.time() < deadline and proc.poll() is None:
    if os.path.exists(part) and os.path.getsize(part) > 200_000:
        break
    time.sleep(0.05)
if proc.poll() is None:
    proc.send_signal(signal.SIGINT)
rc = proc.wait(60)
if check(rc == 130 and os.path.exists(part), f"SIGINT leaves a journal (rc {rc})"):
    rp = basin.open(part)
    check(rp.partial and not rp.complete, "journal opens as partial")
    check(0 < rp.n_rows < rp.n_total == 2000, f"journal rows {rp.n_rows} of {rp.n_total}")
    check("unfinished" in repr(rp), f"repr says so: {rp!r}")
    check(rp.attractors is None and rp.equilibria is None, "samples only")
    check(list(rp.samples["outcome"].cat.categories) == basin.OUTCOME_NAMES, "journal outcome names")
    # A flipped bit in record 3: the reader keeps records 0..2 and says why (the engine's rule).
    dmg = os.path.join(scratch, "damaged.partial")
    with open(part, "rb") as fh:
        raw = bytearray(fh.read())
    import struct
    _, _, stride, _, _, lc, lv = struct.unpack_from("<8sIIQQQQ", raw)
    data0 = (48 + lc + lv + 7) // 8 * 8
    raw[data0 + 3 * stride + 100] ^= 0x10
    with open(dmg, "wb") as fh:
        fh.write(raw)
    rd = basin.open(dmg)
    check(rd.n_rows == 3 and "checksum" in rd.notice, f"damaged record 3: {rd.n_rows} rows, {rd.notice!r}")
    # Torn last record (a write in flight) and no record at all.
    torn = os.path.join(scratch, "torn.partial")
    with open(torn, "wb") as fh:
        fh.write(bytes(raw[:data0 + 2 * stride + 100]))
    rt = basin.open(torn)
    check(rt.n_rows == 2 and "torn" in rt.notice, f"torn record ignored: {rt.n_rows} rows, {rt.notice!r}")
    empty = os.path.join(scratch, "empty.partial")
    with open(empty, "wb") as fh:
        fh.write(bytes(raw[:data0]))
    re_ = basin.open(empty)
    check(re_.n_rows == 0 and re_.samples.shape[0] == 0, "a journal without records opens empty")
    p = run([exe, "report", empty, "-o", os.path.join(scratch, "e.html")])
    check(p.returncode == 2 and "no finished run yet" in p.stderr, f"report of an empty journal: exit 2 ({p.returncode}) {p.stderr}")
    p = run([exe, "run", kill, "-o", out, "--quiet", "--resume"])
    check(p.returncode == 0, f"resume finishes ({p.returncode}) {p.stderr}")
    full = basin.open(out)
    n = rp.n_rows
    diff = [k for k in rp.fields()
            if np.asarray(rp.field(k)).tobytes() != np.asarray(full.field(k)[:n]).astype(rp.field(k).dtype).tobytes()]
    check(diff == [] and set(rp.fields()) == set(full.fields()),
          f"journal rows = the finished file's first rows, bit for bit (differ: {diff})")
else:
    print(proc.stderr.read().decode())

# Not a results file: InvalidResults naming it.
junk = os.path.join(scratch, "junk.h5")
with open(junk, "w") as fh:
    fh.write("junk\n")
for bad in (junk, os.path.join(scratch, "missing.h5")):
    try:
        basin.open(bad)
        check(False, f"{bad}: should raise")
    except basin.InvalidResults as e:
        check(os.path.basename(bad) in str(e), f"InvalidResults names the file: {e}")
finish()
