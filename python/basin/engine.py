"""The engine in-process, through the compiled extension basin._core (python/basin_core.cpp):
one sample's record, its trajectory, the nominal equilibria. `study` is a path to a study TOML
file, a path to a results file (its stored config is used), or TOML text."""

import os

import numpy as np
import pandas as pd

from .extension import available, core  # noqa: F401 - basin.engine.core() is public

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _file_head(s):
    """The first 8 bytes of the file `s` names (a path, not TOML text), else None."""
    if not isinstance(s, str) or "\n" in s or not os.path.isfile(s):
        return None
    with open(s, "rb") as fh:
        return fh.read(8)


def study_text(study):
    """(TOML text, source name, user) of a study given as a path (TOML or results file) or text:
    user is True for a study file or text, which the engine checks with every rule `basin run`
    applies, and False for the config stored in a results file (read as `basin replay` does)."""
    s = os.fspath(study) if isinstance(study, os.PathLike) else study
    if not isinstance(s, str):
        raise TypeError("study must be a path or TOML text")
    head = _file_head(s)
    if head is not None:
        if head in (HDF5_SIGNATURE, b"BASINJNL"):
            from .results import open as open_results

            r = open_results(s)
            return r.config_text, s + ":config", False
        with open(s, encoding="utf-8") as fh:
            return fh.read(), s, True
    if "\n" not in s and (s.endswith(".toml") or s.endswith(".h5")):
        raise FileNotFoundError(f"{s}: no such study file")
    return s, "<string>", True


def results_path(study):
    """The path of `study` when it is an HDF5 results file (its stored config's case table is
    attached from there), else ""."""
    s = os.fspath(study) if isinstance(study, os.PathLike) else study
    return s if _file_head(s) == HDF5_SIGNATURE else ""


def simulate(study, index, sweep_index=0):
    """Runs sample `index` of sweep row `sweep_index` in-process and returns its record as
    {field: value}: the same fields, shapes and bits as row sweep_index * samples + index of the
    results file `basin run` writes (Results.record(row)); outcome as its code."""
    text, source, user = study_text(study)
    return core().simulate(text, source, int(index), int(sweep_index), user, results_path(study))


TRAJECTORY_UNITS = {
    "t": "s", "omega_rel": "rad/s", "alpha": "", "beta": "", "H": "N*m*s", "nu": "rad",
    "V": "J", "err_n": "rad", "err_m": "rad", "torque": "N*m", "omega_rel_meas": "rad/s",
    "alpha_meas": "", "beta_meas": "",
}


def trajectory(study, index, dt, sweep_index=0, steps=False):
    """The trajectory of sample `index` of sweep row `sweep_index` on a uniform grid of step
    `dt` (from t = 0 to the run's end; `steps=True` gives the integrator's accepted steps
    instead), as a DataFrame with columns t, omega_rel_x.., alpha_x.., beta_x.., H_x.., nu, V,
    err_n, err_m, torque_x.. (the torque the actuators apply from t on: under sampled-data
    control the held torque through the limits, zero before the first switch), omega_rel_meas_x..,
    alpha_meas_x.., beta_meas_x.. (what the controller measured last: its last sample, sensor
    noise included; the true state under continuous control); df.attrs["units"] maps each
    column to its unit (SI; a study with omega0 = 1 works in orbital time units) and
    df.attrs["record"] is the run's record."""
    text, source, user = study_text(study)
    out = core().trajectory(text, source, int(index), int(sweep_index), float(dt), bool(steps),
                            user, results_path(study))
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


class FalsifyResult:
    """What `basin.falsify` found (docs/PYTHON.md#falsify): `designs`, one row per design in
    report order (worst first; vectors as `moments_x..z`, `n_x..z`, `m_x..z`), with
    `designs.attrs["units"]`; `summary`, the /falsify table's attributes (claim, seeds, counts,
    the worst design's fresh estimate); `worst_study`, the worst design as a ready study TOML
    whose `basin run` makes exactly the fresh runs (None when no design was measured);
    `seconds`."""

    def __init__(self, d):
        cols, units = d["columns"], d["units"]
        data, col_units = {}, {}
        for name, v in cols.items():
            a = np.asarray(v)
            if a.ndim == 1:
                data[name] = a
                col_units[name] = units.get(name, "")
            elif a.ndim == 2 and a.shape[1] == 3:
                for i, c in enumerate("xyz"):
                    data[f"{name}_{c}"] = a[:, i]
                    col_units[f"{name}_{c}"] = units.get(name, "")
            # the 3x3 inertia of the principal frame is diag(moments): not repeated here
        self.designs = pd.DataFrame(data)
        self.designs.attrs["units"] = col_units
        self.summary = dict(d["attrs"])
        self.worst_study = d["worst_study"]
        self.seconds = d["seconds"]

    def __repr__(self):
        s = self.summary
        return (f"FalsifyResult(claim={s.get('claim')!r}, designs={len(self.designs)}, "
                f"violating={s.get('violating')}, counterexamples={s.get('counterexamples')})")


def falsify(study, configs=None, runs_per_config=None, refine=None, refine_method=None,
            refine_designs=None, fresh_runs=None, claim=None, p=None, seed=None, threads=0,
            quiet=True, study_name="worst_design"):
    """`basin falsify` in-process (docs/MODEL.md#falsify): the study's distributions over
    inertia, target and gains as a design space, an equilibrium census of every design, Monte
    Carlo on the violating ones, refinement of the worst and a fresh estimate. The keyword
    arguments override the study's [falsify] keys and are checked as the command checks them
    (ValueError naming the key). Returns a FalsifyResult; `study_name` names the worst-design
    study. Progress on stderr unless quiet."""
    text, source, user = study_text(study)
    if not user:
        raise ValueError(f"{source}: falsify takes a study (a TOML file or text), not a results "
                         "file")
    overrides = {"configs": configs, "runs_per_config": runs_per_config, "refine": refine,
                 "refine_designs": refine_designs, "fresh_runs": fresh_runs, "claim": claim,
                 "p": p, "seed": seed, "refine_method": refine_method}
    return FalsifyResult(core().falsify(text, source, overrides, int(threads), bool(quiet),
                                        study_name))


def rare_event(g, dimension, method="subset_simulation", samples_per_level=1000, seed=1,
               confidence=0.95):
    """basin's estimator of a small probability P(g(U) >= 0), U standard normal in R^dimension
    (docs/STATISTICS.md#rare-failures): method "subset_simulation" or "cross_entropy_is", the
    same code `basin estimate` runs over a study's image. g takes an (n, dimension) array and
    returns the n scores (failure: g >= 0; make it a continuous margin). Returns a dict with p,
    cov, ci_low, ci_high (at `confidence`), evaluations (points scored), and the levels'
    thresholds, conditional probabilities and c.o.v. A pure function of seed."""
    def batch(u):
        return np.asarray(g(u), dtype=float).reshape(-1)
    return core().rare_event(str(method), int(dimension), batch, int(samples_per_level),
                             int(seed), float(confidence))
