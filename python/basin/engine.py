"""The engine in-process, through the compiled extension basin._core (python/basin_core.cpp):
one sample's record, its trajectory, the nominal equilibria. `study` is a path to a study TOML
file, a path to a results file (its stored config is used), or TOML text."""

import importlib
import importlib.util
import os

import numpy as np
import pandas as pd

_core_module = None


def core():
    """The compiled extension: basin._core next to the package (a CMake build's
    build/python/basin/), else the one BASIN_CORE names (that directory, or the .so itself),
    else that of the source tree's default build (build/python/basin/ beside python/).
    Raises ImportError with what to do when there is none."""
    global _core_module
    if _core_module is not None:
        return _core_module
    try:
        _core_module = importlib.import_module("basin._core")
        return _core_module
    except ImportError as first:
        # BASIN_CORE, else the default build of the source tree this package is in
        # (python/basin/ → build/python/basin/, as scripts/build.sh makes it).
        here = os.path.dirname(os.path.abspath(__file__))
        where = os.environ.get("BASIN_CORE", "") or os.path.join(
            here, "..", "..", "build", "python", "basin")
        cand = []
        if os.path.isdir(where):
            cand = [os.path.join(where, f) for f in sorted(os.listdir(where))
                    if f.startswith("_core") and f.endswith(".so")]
        elif where:
            cand = [where]
        for c in cand:
            spec = importlib.util.spec_from_file_location("basin._core", c)
            if spec is None:
                continue
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _core_module = mod
            return mod
        raise ImportError(
            "basin._core (the compiled engine) is not available: build it with CMake "
            "(pybind11-dev installed; `cmake --build build --target basin_core`) and put "
            "build/python on PYTHONPATH, or set BASIN_CORE to build/python/basin "
            f"({first})") from first


def available():
    try:
        core()
        return True
    except ImportError:
        return False


def study_text(study):
    """(TOML text, source name, user) of a study given as a path (TOML or results file) or text:
    user is True for a study file or text, which the engine checks with every rule `basin run`
    applies, and False for the config stored in a results file (read as `basin replay` does)."""
    s = os.fspath(study) if isinstance(study, os.PathLike) else study
    if not isinstance(s, str):
        raise TypeError("study must be a path or TOML text")
    if "\n" not in s and os.path.isfile(s):
        with open(s, "rb") as fh:
            head = fh.read(8)
        if head in (b"\x89HDF\r\n\x1a\n",) or head == b"BASINJNL":
            from .results import open as open_results

            r = open_results(s)
            return r.config_text, s + ":config", False
        with open(s, encoding="utf-8") as fh:
            return fh.read(), s, True
    if "\n" not in s and (s.endswith(".toml") or s.endswith(".h5")):
        raise FileNotFoundError(f"{s}: no such study file")
    return s, "<string>", True


def simulate(study, index, sweep_index=0):
    """Runs sample `index` of sweep row `sweep_index` in-process and returns its record as
    {field: value}: the same fields, shapes and bits as row sweep_index * samples + index of the
    results file `basin run` writes (Results.record(row)); outcome as its code."""
    text, source, user = study_text(study)
    return core().simulate(text, source, int(index), int(sweep_index), user)


TRAJECTORY_UNITS = {
    "t": "s", "omega_rel": "rad/s", "alpha": "", "beta": "", "H": "N*m*s", "nu": "rad",
    "V": "J", "err_n": "rad", "err_m": "rad", "torque": "N*m",
}


def trajectory(study, index, dt, sweep_index=0, steps=False):
    """The trajectory of sample `index` of sweep row `sweep_index` on a uniform grid of step
    `dt` (from t = 0 to the run's end; `steps=True` gives the integrator's accepted steps
    instead), as a DataFrame with columns t, omega_rel_x.., alpha_x.., beta_x.., H_x.., nu, V,
    err_n, err_m, torque_x..; df.attrs["units"] maps each column to its unit (SI; a study with
    omega0 = 1 works in orbital time units) and df.attrs["record"] is the run's record."""
    text, source, user = study_text(study)
    out = core().trajectory(text, source, int(index), int(sweep_index), float(dt), bool(steps),
                            user)
    df = pd.DataFrame({k: np.asarray(v) for k, v in out["columns"].items()})
    units = {}
    for c in df.columns:
        base = c if c in TRAJECTORY_UNITS else c.rsplit("_", 1)[0]
        units[c] = TRAJECTORY_UNITS.get(base, "")
    df.attrs["units"] = units
    df.attrs["record"] = out["record"]
    df.attrs["accepted_steps"] = out["n_steps"]
    df.attrs["omega0"] = out["omega0"]
    return df


def equilibria(study, sweep_index=0, starts=500, seed=1):
    """Relative equilibria of the nominal configuration (what `basin equilibria` prints), as a
    DataFrame: alpha_x.., beta_x.., U, morse_index, n_unstable, n_stable, n_neutral, is_target,
    residual, degenerate, target_distance, eigenvalue_0..5 (complex)."""
    text, source, user = study_text(study)
    rows = []
    for e in core().equilibria(text, source, int(sweep_index), int(starts), int(seed), user):
        row = {}
        for k in ("alpha", "beta"):
            for i, a in enumerate("xyz"):
                row[f"{k}_{a}"] = float(e[k][i])
        for k in ("U", "morse_index", "n_unstable", "n_stable", "n_neutral", "is_target",
                  "residual", "degenerate", "target_distance", "sweep_index"):
            row[k] = e[k]
        for i, z in enumerate(e["eigenvalues"]):
            row[f"eigenvalue_{i}"] = complex(z)
        rows.append(row)
    df = pd.DataFrame(rows)
    df.attrs["units"] = {"U": "J", "residual": "rad/s^2", "target_distance": "rad",
                         **{f"eigenvalue_{i}": "1/s" for i in range(6)}}
    return df
