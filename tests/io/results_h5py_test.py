"""Independent reader check of the results file layout (docs/MODEL.md#results-file,
docs/RESULTS.md).

Runs `basin run studies/quickstart.toml --samples 40` and reads the file with h5py alone (not
with basin's own reader), checking field by field what docs/RESULTS.md promises a user:
names, shapes, dtypes, units, the root attributes, and the physical sanity of the values
(outcome codes, unit attitude vectors, NaN settle times exactly where a run did not
converge, summary counts that add up). It then cross-checks the same file with `h5dump -H`
when that tool is installed, so that the layout is not only what h5py makes of it.

Usage (ctest passes both): results_h5py_test.py BASIN_EXE SCRATCH_DIR
Prints "N passed, M failed" and exits 1 if anything failed.
"""

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib

import h5py
import numpy as np

N = 40
OUTCOME_NAMES = ["converged", "spurious_equilibrium", "not_settled", "diverged",
                 "integrator_failure", "timeout"]

passed = 0
failed = 0


def check(cond, what):
    global passed, failed
    if cond:
        passed += 1
    else:
        failed += 1
        print("FAIL:", what)


def finish():
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


def as_str(v):
    return v.decode() if isinstance(v, bytes) else str(v)


# Every /samples dataset of a rigid study without a sweep:
# name -> (trailing shape, dtype kind: 'f' float / 'i' signed integer, units or None).
SAMPLES = {
    "index": ((), "i", None),
    "alpha0": ((3,), "f", None),
    "beta0": ((3,), "f", None),
    "omega_rel0": ((3,), "f", "rad/s"),
    "inertia": ((3, 3), "f", "kg*m^2"),
    "model_inertia": ((3, 3), "f", "kg*m^2"),
    "K": ((), "f", "kg*m^2"),
    "kd": ((), "f", "N*m*s"),
    "kp": ((), "f", "N*m"),
    "outcome": ((), "i", None),
    "certified": ((), "i", None),
    "t_settle": ((), "f", "s"),
    "t_end": ((), "f", "s"),
    "err_n_final": ((), "f", "rad"),
    "err_m_final": ((), "f", "rad"),
    "V0": ((), "f", "J"),
    "V_final": ((), "f", "J"),
    "invariant_drift": ((), "f", None),
    "alpha_final": ((3,), "f", None),
    "beta_final": ((3,), "f", None),
    "omega_rel_final": ((3,), "f", "rad/s"),
    "omega_rel_max": ((), "f", "rad/s"),
    "window_start": ((), "f", "s"),
    "err_n_rms_window": ((), "f", "rad"),
    "err_m_rms_window": ((), "f", "rad"),
    "err_n_max_window": ((), "f", "rad"),
    "err_m_max_window": ((), "f", "rad"),
    "torque_peak": ((3,), "f", "N*m"),
    "torque_rms": ((), "f", "N*m"),
    "control_effort": ((), "f", "N*m*s"),
    "saturated_fraction": ((), "f", None),
    "n_steps": ((), "i", None),
    "n_rhs": ((), "i", None),
}
GYROSTAT_ONLY = ["wheel_inertia", "wheel_momentum0", "wheel_momentum_final", "wheel_momentum_max",
                 "wheel_momentum_peak", "momentum_limit_time"]
SWEEP_ONLY = ["sweep_index"]


def main():
    if len(sys.argv) != 3:
        print("usage: results_h5py_test.py BASIN_EXE SCRATCH_DIR")
        sys.exit(2)
    exe, scratch = sys.argv[1], sys.argv[2]
    src = os.environ.get("BASIN_SOURCE_DIR",
                         os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    study = os.path.join(src, "studies", "quickstart.toml")
    os.makedirs(scratch, exist_ok=True)
    out = os.path.join(scratch, "q.h5")

    argv = [exe, "run", study, "-o", out, "--samples", str(N), "--overwrite", "--quiet"]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    check(proc.returncode == 0, f"basin run exited {proc.returncode}: {proc.stderr.strip()}")
    if proc.returncode != 0 or not os.path.exists(out):
        finish()
    check(not os.path.exists(out + ".partial"), "the journal is removed after a complete run")

    with open(study, "rb") as f:
        config_bytes = f.read()
    config = tomllib.loads(config_bytes.decode())

    with h5py.File(out, "r") as h:
        check_root(h, config_bytes.decode(), config)
        # The command that wrote the file, as a shell takes it back.
        cmd = as_str(h.attrs.get("command_line", ""))
        check(shlex.split(cmd) == argv, f"command_line is the command ({cmd!r})")
        rule = as_str(h.attrs.get("convergence_rule", ""))
        check(rule in ("window", "instantaneous"), f"convergence_rule is a rule ({rule!r})")
        check_samples(h)
        check_summary(h)
        check_tables(h)
    check_h5dump(out)
    finish()


def check_root(h, config_text, config):
    a = h.attrs
    for name in ["format", "format_version", "engine_version", "created_utc", "config", "seed",
                 "n_samples", "complete"]:
        check(name in a, f"root attribute {name} present")
    check(as_str(a.get("format", "")) == "basin-results", "format == basin-results")
    check(int(a.get("format_version", -1)) == 4, "format_version == 4")
    check(len(as_str(a.get("engine_version", ""))) > 0, "engine_version non-empty")
    check(re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", as_str(a.get("created_utc", "")))
          is not None, "created_utc is ISO 8601 UTC")
    check(as_str(a.get("config", "")) == config_text, "config attribute equals the study file")
    check(int(a.get("seed", -1)) == config["study"]["seed"], "seed equals the config's")
    check(int(a.get("n_samples", -1)) == N, "n_samples == --samples")
    check(int(a.get("complete", -1)) == 1, "complete == 1")
    for g in ["samples", "summary", "equilibria", "attractors", "diagnostics"]:
        check(g in h and isinstance(h[g], h5py.Group), f"group /{g} present")


def check_samples(h):
    if "samples" not in h:
        return
    s = h["samples"]
    for name, (trail, kind, units) in SAMPLES.items():
        if name not in s:
            check(False, f"/samples/{name} present")
            continue
        d = s[name]
        check(d.shape == (N,) + trail, f"/samples/{name} shape {d.shape} == {(N,) + trail}")
        check(d.dtype.kind == kind, f"/samples/{name} dtype {d.dtype} is kind {kind}")
        if kind == "f":
            check(d.dtype.itemsize == 8, f"/samples/{name} is float64")
        got_units = as_str(d.attrs["units"]) if "units" in d.attrs else None
        check(got_units == units, f"/samples/{name} units {got_units!r} == {units!r}")
        check("description" in d.attrs and len(as_str(d.attrs["description"])) > 0,
              f"/samples/{name} has a description")
        check(d.chunks is not None and d.chunks[0] <= 4096,
              f"/samples/{name} chunked along rows ({d.chunks})")
        check(d.compression == "gzip" and d.shuffle, f"/samples/{name} deflate + shuffle")
    for name in GYROSTAT_ONLY + SWEEP_ONLY:
        check(name not in s, f"/samples/{name} absent in a rigid study without a sweep")
    check("wall_seconds" not in s, "wall_seconds is not in /samples (not reproducible)")
    check("diagnostics" in h and "wall_seconds" in h["diagnostics"]
          and h["diagnostics/wall_seconds"].shape == (N,), "/diagnostics/wall_seconds [N]")
    # Format 3: the dimension scales run, xyz and xyz_col beside the fields.
    scales = {"run", "xyz", "xyz_col"}
    check(set(s.keys()) == set(SAMPLES) | scales, f"no unexpected datasets in /samples: "
          f"{sorted(set(s.keys()) ^ (set(SAMPLES) | scales))}")
    check("run" in s and np.array_equal(s["run"][()], np.arange(N)), "/samples/run == 0..N-1")
    for name, d in s.items():
        if name in scales:
            continue
        want = ["run", "xyz", "xyz_col"][:d.ndim]
        names = [dim[0].name.split("/")[-1] if len(dim) else None for dim in d.dims]
        check(names == want, f"/samples/{name} dimension scales {names} == {want}")
    enum = h5py.check_enum_dtype(s["outcome"].dtype) if "outcome" in s else None
    # code 6 from results format 2, codes 7 and 8 from format 4
    names = OUTCOME_NAMES + ["settled_off_target", "drifting", "settled_on_forced_orbit"]
    check(enum is not None and list(enum) == names and list(enum.values()) ==
          list(range(len(names))), f"/samples/outcome is an enum of the outcome names: "
          f"{enum}")

    if not all(n in s for n in ["outcome", "alpha0", "beta0", "t_settle", "index"]):
        return
    outcome = s["outcome"][()]
    check(outcome.dtype.itemsize in (1, 4), "outcome is int8 or int32")
    check(np.all((outcome >= 0) & (outcome <= 5)), f"outcome codes in 0..5: {np.unique(outcome)}")
    check(np.array_equal(s["index"][()], np.arange(N)), "index == 0..N-1 in order")
    a0, b0 = s["alpha0"][()], s["beta0"][()]
    check(np.allclose(np.linalg.norm(a0, axis=1), 1.0, rtol=0, atol=1e-12), "|alpha0| == 1")
    check(np.allclose(np.linalg.norm(b0, axis=1), 1.0, rtol=0, atol=1e-12), "|beta0| == 1")
    check(np.allclose(np.einsum("ij,ij->i", a0, b0), 0.0, atol=1e-12), "alpha0 . beta0 == 0")
    ts = s["t_settle"][()]
    check(np.array_equal(np.isnan(ts), outcome != 0), "t_settle is NaN exactly where outcome != 0")
    conv = outcome == 0
    te = s["t_end"][()]
    check(np.all(ts[conv] >= 0) and np.all(ts[conv] <= te[conv]),
          "0 <= t_settle <= t_end for converged runs")
    inertia = s["inertia"][()]
    check(np.allclose(inertia, np.transpose(inertia, (0, 2, 1))), "inertia matrices symmetric")
    check(np.all(np.linalg.eigvalsh(inertia) > 0), "inertia matrices positive definite")
    cert = s["certified"][()]
    check(np.all((cert == 0) | (cert == 1)) and np.all(cert[~conv] == 0),
          "certified is 0/1 and only for converged runs")
    check(np.all(s["n_steps"][()] > 0) and np.all(s["n_rhs"][()] >= s["n_steps"][()]),
          "n_rhs >= n_steps > 0")


def check_summary(h):
    if "summary" not in h or "samples" not in h or "outcome" not in h["samples"]:
        return
    a = h["summary"].attrs
    outcome = h["samples/outcome"][()]
    total = 0
    for code, name in enumerate(OUTCOME_NAMES):
        key = "count_" + name
        check(key in a, f"/summary attribute {key}")
        if key in a:
            total += int(a[key])
            check(int(a[key]) == int(np.sum(outcome == code)),
                  f"/summary {key} == count of outcome {code} in /samples")
    check(total == N, f"/summary counts sum to n_samples ({total} vs {N})")
    for key in ["p_converged", "ci_low", "ci_high", "ci_method", "confidence"]:
        check(key in a, f"/summary attribute {key}")
    if all(k in a for k in ["p_converged", "ci_low", "ci_high"]):
        p = float(a["p_converged"])
        check(abs(p - np.mean(outcome == 0)) < 1e-15, "p_converged == mean(outcome == 0)")
        check(float(a["ci_low"]) <= p <= float(a["ci_high"]), "ci_low <= p_converged <= ci_high")


def check_tables(h):
    n = N
    if "equilibria" in h:
        e = h["equilibria"]
        for name in ["alpha", "beta", "U", "morse_index", "n_unstable", "is_target"]:
            check(name in e, f"/equilibria/{name} present")
        if all(x in e for x in ["alpha", "beta", "U", "morse_index", "n_unstable", "is_target"]):
            k = e["U"].shape[0]
            check(e["alpha"].shape == (k, 3) and e["beta"].shape == (k, 3), "/equilibria [k,3]")
            for name in ["morse_index", "n_unstable", "is_target"]:
                check(e[name].shape == (k,) and e[name].dtype.kind == "i",
                      f"/equilibria/{name} [k] integer")
            check(int(np.sum(e["is_target"][()])) >= 1, "the target is among the equilibria")
            check(np.allclose(np.linalg.norm(e["alpha"][()], axis=1), 1.0), "|alpha| == 1")
    if "attractors" in h and "samples" in h:
        at = h["attractors"]
        names = ["alpha", "beta", "count", "fraction", "ci_low", "ci_high", "equilibrium",
                 "is_target"]
        for name in names:
            check(name in at, f"/attractors/{name} present")
        if all(x in at for x in names):
            c = at["count"].shape[0]
            check(at["alpha"].shape == (c, 3) and at["beta"].shape == (c, 3), "/attractors [c,3]")
            outcome = h["samples/outcome"][()]
            at_rest = int(np.sum((outcome == 0) | (outcome == 1)))
            check(int(np.sum(at["count"][()])) == at_rest,
                  "attractor counts sum to the runs that came to rest (outcome 0 or 1)")
            check(np.allclose(at["fraction"][()], at["count"][()] / n), "fraction == count / N")
            k = h["equilibria/U"].shape[0] if "equilibria/U" in h else 0
            eq = at["equilibrium"][()]
            check(np.all((eq >= -1) & (eq < k)), "attractor equilibrium is a row of /equilibria or -1")
    if "basin_maps" in h:
        for name, g in h["basin_maps"].items():
            if "n" in g:
                check(int(np.sum(g["n"][()])) <= n, f"/basin_maps/{name}: binned runs <= N")


def check_h5dump(path):
    tool = shutil.which("h5dump")
    if tool is None:
        print("note: h5dump not installed; skipping the h5dump cross-check")
        return
    proc = subprocess.run([tool, "-H", path], capture_output=True, text=True, timeout=120)
    check(proc.returncode == 0, f"h5dump -H exits 0 ({proc.stderr.strip()})")
    root_text = proc.stdout
    # Only /samples, so that a table's column of the same name (/attractors/outcome) is not
    # mistaken for the sample dataset.
    proc = subprocess.run([tool, "-H", "-g", "/samples", path], capture_output=True, text=True,
                          timeout=120)
    check(proc.returncode == 0, f"h5dump -H -g /samples exits 0 ({proc.stderr.strip()})")
    text = proc.stdout

    def header_of(name):
        # The block h5dump prints for DATASET "name" up to its DATASPACE line.
        m = re.search(r'DATASET "' + re.escape(name) + r'" \{\s*DATATYPE\s+(\S+)\s*'
                      r'DATASPACE\s+SIMPLE \{ \( ([0-9, ]+) \)', text)
        return (m.group(1), tuple(int(x) for x in m.group(2).split(","))) if m else None

    for name, (trail, kind, _) in SAMPLES.items():
        hd = header_of(name)
        check(hd is not None, f"h5dump shows dataset {name}")
        if hd is None:
            continue
        dtype, dims = hd
        check(dims == (N,) + trail, f"h5dump: {name} dims {dims} == {(N,) + trail}")
        want = "H5T_IEEE_F64LE" if kind == "f" else r"H5T_STD_I(8|32|64)LE"
        if name == "outcome":
            want = '"/outcome_t"'  # format 3: the committed enum type (checked below)
        check(re.fullmatch(want, dtype) is not None, f"h5dump: {name} type {dtype} ~ {want}")
    hd = header_of("outcome")
    check(hd is not None and hd[0] == '"/outcome_t"', f"h5dump: outcome is the named type "
          f"/outcome_t: {hd}")
    for attr in ["format", "format_version", "config", "complete", "seed", "n_samples"]:
        check(f'ATTRIBUTE "{attr}"' in root_text, f"h5dump shows root attribute {attr}")
    proc = subprocess.run([tool, "-a", "/complete", path], capture_output=True, text=True,
                          timeout=60)
    check(proc.returncode == 0 and re.search(r"\(0\): 1\b", proc.stdout) is not None,
          "h5dump -a /complete reads 1")


if __name__ == "__main__":
    main()
