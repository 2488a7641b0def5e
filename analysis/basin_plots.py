#!/usr/bin/python3
"""Plots of a basin results file (docs/RESULTS.md): basin maps, the sweep curve, settle-time
CDFs and the attractor census, written as PNG files.

Usage: basin_plots.py FILE.h5 [-o OUTDIR] [--prefix NAME]

OUTDIR defaults to the directory of FILE.h5 and NAME to its stem, so results/theorem1.h5 gives
results/theorem1_sweep.png and so on. The list of files written goes to stdout, one per line.
Exit codes follow docs/MODEL.md#exit-codes: 0 success, 2 a missing or invalid input file, 3 a
runtime or I/O error (for instance an output directory that cannot be created).
"""

import os
import sys

# numpy, h5py and matplotlib are Debian packages that live under /usr/bin/python3 only; the
# `python3` first on PATH may be another interpreter without them. Re-executing under the system
# interpreter lets `python3 analysis/basin_plots.py` work whichever python3 the user has. The
# environment variable stops a second re-exec should the system interpreter lack them as well.
_SYSTEM_PYTHON = "/usr/bin/python3"
try:
    import numpy as np
    import h5py
    import matplotlib
except ImportError as _missing:
    _here = os.path.realpath(sys.executable) if sys.executable else ""
    if (
        os.environ.get("BASIN_PLOTS_REEXEC") is None
        and os.path.exists(_SYSTEM_PYTHON)
        and sys.executable != _SYSTEM_PYTHON
        and _here != os.path.realpath(_SYSTEM_PYTHON)
    ):
        os.environ["BASIN_PLOTS_REEXEC"] = "1"
        os.execv(_SYSTEM_PYTHON, [_SYSTEM_PYTHON, os.path.abspath(__file__)] + sys.argv[1:])
    sys.stderr.write(
        f"basin_plots: cannot import {_missing.name} under {sys.executable}; install numpy, "
        "h5py and matplotlib (Debian: apt-get install python3-numpy python3-h5py "
        "python3-matplotlib)\n"
    )
    sys.exit(3)

# The Agg backend renders to files without a display, so plots work on headless machines.
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

import argparse  # noqa: E402
import math  # noqa: E402
from statistics import NormalDist  # noqa: E402

try:
    import tomllib as _toml  # Python 3.11
except ImportError:  # pragma: no cover - older interpreters
    try:
        import toml as _toml
    except ImportError:
        _toml = None

OUTCOME_NAMES = [
    "converged",
    "spurious_equilibrium",
    "not_settled",
    "diverged",
    "integrator_failure",
    "timeout",
    "settled_off_target",
]

# Settle-time CDFs and census panels beyond these counts become unreadable; rows are then
# picked evenly over the sweep and the figure says so.
MAX_CDF_CURVES = 8
MAX_CENSUS_PANELS = 12

COLOR_TARGET = "#2a9d4b"
COLOR_SPURIOUS = "#d1495b"
COLOR_OTHER = "#8d8d8d"


class InvalidResults(Exception):
    """The input is missing or is not a basin results file (exit code 2)."""


# ----------------------------------------------------------------------------------------------
# Statistics and configuration helpers (importable, tested by tests/analysis/plots_test.py).


def wilson(k, n, confidence=0.95):
    """Wilson score interval of a binomial proportion k/n, as the engine computes it
    (analysis/stats.cpp), for fractions the file does not store (runs not at rest)."""
    if n <= 0:
        return (0.0, 1.0)
    z = NormalDist().inv_cdf(0.5 + 0.5 * confidence)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom
    lo, hi = max(0.0, centre - half), min(1.0, centre + half)
    # At k = 0 or k = n the bound is exactly 0 or 1; rounding must not move it.
    if k == 0:
        lo = 0.0
    if k == n:
        hi = 1.0
    return (lo, hi)


def parse_config(text):
    """The study config stored in the root attribute `config`, as a dict; None when it is absent
    or no TOML reader is available (the plots then simply omit what needs it)."""
    if not text or _toml is None:
        return None
    try:
        return _toml.loads(text)
    except Exception:  # noqa: BLE001 - any parse failure only costs the threshold lines
        return None


def _nominal_scalar(v):
    """Nominal value of a literal or distribution table, as Distribution::nominal() defines it
    (engine/sampling/distributions.cpp): uniform midpoint, clamped normal mean, lognormal
    median, first choice."""
    if isinstance(v, (int, float)):
        return float(v)
    if not isinstance(v, dict):
        return None
    kind = v.get("dist")
    try:
        if kind == "uniform":
            return 0.5 * (float(v["low"]) + float(v["high"]))
        if kind == "normal":
            mean = float(v["mean"])
            lo = float(v.get("low", -math.inf))
            hi = float(v.get("high", math.inf))
            return min(max(mean, lo), hi)
        if kind == "lognormal":
            return float(v["median"])
        if kind == "choice":
            return float(v["values"][0])
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    return None


def _nominal_vector(v):
    if isinstance(v, list) and len(v) == 3:
        comps = [_nominal_scalar(c) for c in v]
        return None if any(c is None for c in comps) else comps
    if isinstance(v, dict):
        c = _nominal_scalar(v)
        return None if c is None else [c, c, c]
    return None


def nominal_model_max_moment(cfg):
    """Largest principal moment of the controller's nominal inertia model: K_rel is K divided by
    it (engine/study/sample.cpp), so the seed's thresholds in K sit at 1x and 2x this value.
    With an exact or nominal model it is the plant's nominal inertia."""
    if not cfg:
        return None
    plant = cfg.get("plant", {})
    control = cfg.get("control", {})
    model = control.get("model_inertia", "exact")
    moments = _nominal_vector(model) if not isinstance(model, str) else None
    if moments is None:
        moments = _nominal_vector(plant.get("inertia"))
    if moments is None:
        return None
    return max(moments)


def seed_thresholds(parameter, cfg):
    """The seed's stability thresholds on the swept axis, as (value, label) pairs: V is positive
    definite for K > max(A, B, C) (eq. 1.6), and the seed claims a unique, globally stable
    target for K > K0 >= 2 max(A, B, C) (eq. 1.19). Empty for other parameters, or for K when
    the nominal inertia cannot be read from the stored config."""
    if parameter == "control.K_rel":
        scale, unit = 1.0, ""
        name = "K_rel"
    elif parameter == "control.K":
        scale = nominal_model_max_moment(cfg)
        if scale is None:
            return []
        unit = ""
        name = "K"
    else:
        return []
    fmt = (lambda x: f"{x:g}") if name == "K_rel" else (lambda x: f"{x:.4g}")
    return [
        (1.0 * scale, f"{name} = {fmt(1.0 * scale)}{unit}: V > 0 definite (1.6)"),
        (2.0 * scale, f"{name} = {fmt(2.0 * scale)}{unit}: seed's uniqueness claim (1.19)"),
    ]


QUANTITY_LABELS = {
    "err_n0": "initial error of n, err_n(0)",
    "err_m0": "initial error of m, err_m(0)",
    "angle0": "initial rotation angle from the target",
    "omega0_norm": "initial rate |ω1(0)|",
    "K_rel": "K_rel = K / max principal moment",
}

PARAMETER_LABELS = {
    "control.K_rel": "K_rel = K / max principal moment",
    "control.K": "K (λ = K ω0²)",
    "control.kd": "damping gain kd",
    "plant.inertia_scale": "plant inertia scale",
    "orbit.omega0": "orbital rate ω0",
    "initial.omega_sigma": "σ of initial ω1 components",
    "actuator.torque_max": "per-axis torque limit",
    "actuator.torque_max_norm": "torque norm limit",
    "actuator.wheel_torque_max": "wheel motor torque limit",
    "actuator.wheel_momentum_max": "wheel momentum limit",
    "control.period": "control period",
    "control.delay": "control delay",
    "sensor.attitude_noise_deg": "attitude noise σ per axis",
    "sensor.rate_noise": "rate noise σ per axis",
}


def _with_units(label, units):
    return f"{label} [{units}]" if units else label


def _attr_str(obj, name, default=""):
    v = obj.attrs.get(name, default)
    if isinstance(v, bytes):
        v = v.decode("utf-8", "replace")
    return str(v)


# ----------------------------------------------------------------------------------------------
# Reading.


def _dataset(f, path):
    if path not in f:
        raise InvalidResults(f"{f.filename}: dataset {path} is missing")
    obj = f[path]
    if not isinstance(obj, h5py.Dataset):
        raise InvalidResults(f"{f.filename}: {path} is not a dataset")
    return obj[()]


def open_results(path):
    if not os.path.exists(path):
        raise InvalidResults(f"{path}: no such file")
    if not os.path.isfile(path):
        raise InvalidResults(f"{path}: not a regular file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InvalidResults(f"{path}: not a readable HDF5 file ({e})") from e
    if _attr_str(f, "format") != "basin-results":
        f.close()
        raise InvalidResults(
            f"{path}: root attribute format is not \"basin-results\"; this is not a basin "
            "results file (write one with `basin run STUDY.toml -o FILE.h5`)"
        )
    return f


class Study:
    """What the plots need from one results file, read once."""

    def __init__(self, f):
        self.f = f
        self.filename = f.filename
        self.cfg = parse_config(_attr_str(f, "config"))
        self.complete = int(f.attrs.get("complete", 1))
        self.outcome = _dataset(f, "samples/outcome").astype(int)
        self.t_settle = _dataset(f, "samples/t_settle").astype(float)
        self.t_units = _attr_str(f["samples/t_settle"], "units", "s")
        n = self.outcome.shape[0]
        self.sweep_index = (
            _dataset(f, "samples/sweep_index").astype(int)
            if "samples/sweep_index" in f
            else np.zeros(n, dtype=int)
        )
        self.sweep = None
        if "sweep" in f:
            g = f["sweep"]
            self.sweep = {
                "parameter": _attr_str(g, "parameter"),
                "values": _dataset(f, "sweep/values").astype(float),
                "n": _dataset(f, "sweep/n").astype(int),
                "counts": _dataset(f, "sweep/counts").astype(int),
                "p": _dataset(f, "sweep/p_converged").astype(float),
                "lo": _dataset(f, "sweep/ci_low").astype(float),
                "hi": _dataset(f, "sweep/ci_high").astype(float),
                "confidence": float(g.attrs.get("confidence", 0.95)),
                "ci_method": _attr_str(g, "ci_method", "wilson"),
            }
        self.confidence = float(f["summary"].attrs.get("confidence", 0.95)) if "summary" in f else 0.95

    def title(self):
        name = os.path.basename(self.filename)
        if not self.cfg:
            return name
        c = self.cfg.get("control", {})
        law = c.get("law", "?")
        n, m = c.get("n"), c.get("m")
        tgt = ""
        if isinstance(n, list) and isinstance(m, list):
            tgt = f", n = {_vec(n)}, m = {_vec(m)}"
        return f"{name}: law {law}{tgt}"

    def sweep_label(self, s):
        if self.sweep is None:
            return "all runs"
        short = self.sweep["parameter"].split(".")[-1]
        return f"{short} = {self.sweep['values'][s]:g}"


def _vec(v):
    try:
        return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"
    except (TypeError, ValueError):
        return str(v)


# ----------------------------------------------------------------------------------------------
# Plots. Each returns the path it wrote.


def _save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _threshold_lines(ax, thresholds, ymax=1.0):
    styles = ["--", ":"]
    for i, (x, label) in enumerate(thresholds):
        ax.axvline(x, color="k", linestyle=styles[i % 2], linewidth=1.2, label=label)


def plot_basin_map(study, name, out):
    f = study.f
    base = f"basin_maps/{name}"
    g = f[base]
    xq = _attr_str(g, "x")
    yq = _attr_str(g, "y")
    x_edges = _dataset(f, base + "/x_edges").astype(float)
    x_units = _attr_str(f[base + "/x_edges"], "units")
    n = _dataset(f, base + "/n").astype(int)
    p = _dataset(f, base + "/p_converged").astype(float)
    conf = float(g.attrs.get("confidence", study.confidence))
    xlabel = _with_units(QUANTITY_LABELS.get(xq, xq), x_units)
    # The engine bins every run of the file, whatever its sweep row (engine/study/tables.cpp).
    pooled = " (all sweep rows pooled)" if study.sweep is not None else ""

    if not yq:
        lo = _dataset(f, base + "/ci_low").astype(float)
        hi = _dataset(f, base + "/ci_high").astype(float)
        centres = 0.5 * (x_edges[:-1] + x_edges[1:])
        widths = np.diff(x_edges)
        fig, ax = plt.subplots(figsize=(8, 4.8))
        # Bin counts on a second axis behind the fractions: a fraction's CI width is only
        # meaningful next to how many runs it rests on.
        axn = ax.twinx()
        axn.bar(centres, n, width=widths * 0.95, color="#c9d6e8", edgecolor="none", zorder=0,
                label="runs per bin")
        axn.set_ylabel("runs per bin", color="#5a7196")
        axn.tick_params(axis="y", colors="#5a7196")
        axn.set_ylim(0, max(1, n.max()) * 1.15)
        ax.set_zorder(axn.get_zorder() + 1)
        ax.patch.set_visible(False)
        ok = n > 0
        yerr = np.vstack([p[ok] - lo[ok], hi[ok] - p[ok]])
        ax.errorbar(centres[ok], p[ok], yerr=yerr, fmt="o", color="k", ecolor="k", capsize=3,
                    markersize=4, label=f"P(converged), {conf:.0%} Wilson CI")
        if xq == "K_rel":
            _threshold_lines(ax, seed_thresholds("control.K_rel", study.cfg))
        ax.set_xlim(x_edges[0], x_edges[-1])
        ax.set_ylim(-0.03, 1.05)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("P(converged)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = axn.get_legend_handles_labels()
        # Below the axes: inside, it would hide bins (loc="best" ignores the twin axis).
        fig.legend(h1 + h2, l1 + l2, loc="lower center", ncol=2, fontsize=8, framealpha=0.9)
        empty = int((~ok).sum())
        ax.set_title(f"{study.title()}\nbasin map {name}: {int(n.sum())} runs{pooled}"
                     + (f", {empty} empty bins" if empty else ""), fontsize=9)
    else:
        y_edges = _dataset(f, base + "/y_edges").astype(float)
        y_units = _attr_str(f[base + "/y_edges"], "units")
        ylabel = _with_units(QUANTITY_LABELS.get(yq, yq), y_units)
        # Rows of p are x bins and columns y bins; pcolormesh wants [y, x].
        masked = np.ma.masked_invalid(p.T)
        fig, ax = plt.subplots(figsize=(7, 5.8))
        cmap = plt.get_cmap("viridis").copy()
        cmap.set_bad("#eeeeee")
        mesh = ax.pcolormesh(x_edges, y_edges, masked, cmap=cmap, vmin=0.0, vmax=1.0,
                             shading="flat")
        cb = fig.colorbar(mesh, ax=ax)
        cb.set_label("P(converged)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        empty = int((n == 0).sum())
        ax.set_title(f"{study.title()}\nbasin map {name}: {int(n.sum())} runs{pooled}, "
                     f"{empty} of {n.size} bins empty (grey)", fontsize=9)
    fig.tight_layout(rect=(0, 0.1, 1, 1) if not yq else (0, 0, 1, 1))
    return _save(fig, out)


def plot_sweep(study, out):
    sw = study.sweep
    x, p, lo, hi = sw["values"], sw["p"], sw["lo"], sw["hi"]
    order = np.argsort(x)
    x, p, lo, hi = x[order], p[order], lo[order], hi[order]
    fig, ax = plt.subplots(figsize=(8, 4.8))
    ax.fill_between(x, lo, hi, color="#7fa7d9", alpha=0.45, linewidth=0,
                    label=f"{sw['confidence']:.0%} {sw['ci_method'].capitalize()} CI")
    ax.plot(x, p, "o-", color="#1f4e8c", label="P(converged)")
    thresholds = seed_thresholds(sw["parameter"], study.cfg)
    tc = critical_period_of(study)
    if tc is not None:
        thresholds = thresholds + [(tc, f"critical period {tc:.3g} s (spectral radius 1)")]
    _threshold_lines(ax, thresholds)
    units = ""
    if sw["parameter"] == "control.K" and "samples/K" in study.f:
        units = _attr_str(study.f["samples/K"], "units")
    elif sw["parameter"] == "control.kd" and "samples/kd" in study.f:
        units = _attr_str(study.f["samples/kd"], "units")
    elif sw["parameter"] == "orbit.omega0":
        units = "rad/s"
    else:
        units = perturbation_units(study, sw["parameter"])
    ax.set_xlabel(_with_units(PARAMETER_LABELS.get(sw["parameter"], sw["parameter"]), units))
    ax.set_ylabel("P(converged)")
    ax.set_ylim(-0.03, 1.05)
    span = (x.max() - x.min()) if x.size > 1 else 1.0
    xmin, xmax = x.min() - 0.05 * span, x.max() + 0.05 * span
    for tx, _ in thresholds:
        xmin, xmax = min(xmin, tx - 0.05 * span), max(xmax, tx + 0.05 * span)
    ax.set_xlim(xmin, xmax)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    ax.set_title(f"{study.title()}\nsweep over {sw['parameter']}: {int(sw['n'].sum())} runs, "
                 f"{int(sw['n'].min())}–{int(sw['n'].max())} per value", fontsize=9)
    fig.tight_layout()
    return _save(fig, out)


def perturbation_units(study, parameter):
    """Units of a swept perturbation parameter, from its recorded /samples dataset."""
    name = parameter.replace(".", "_")
    if f"samples/{name}" in study.f:
        return _attr_str(study.f[f"samples/{name}"], "units")
    return ""


def critical_period_of(study):
    """The swept period at which /sweep/spectral_radius crosses 1 (linear interpolation), for a
    control.period sweep; None otherwise."""
    if study.sweep is None or study.sweep["parameter"] != "control.period":
        return None
    if "sweep/spectral_radius" not in study.f:
        return None
    x = study.sweep["values"]
    rho = study.f["sweep/spectral_radius"][()].astype(float)
    order = np.argsort(x)
    x, rho = x[order], rho[order]
    for i in range(len(x) - 1):
        if np.isfinite(rho[i]) and np.isfinite(rho[i + 1]) and rho[i] < 1.0 <= rho[i + 1]:
            return float(x[i] + (1.0 - rho[i]) * (x[i + 1] - x[i]) / (rho[i + 1] - rho[i]))
    return None


def plot_sweep_metrics(study, out):
    """Per sweep row: settling time, final-window pointing RMS, and the actuator's time at its
    limits, against the swept value (results format 2)."""
    f, sw = study.f, study.sweep
    x = sw["values"]
    rows = range(len(x))
    conv = study.outcome == 0
    rest = conv | (study.outcome == 6)
    deg = 180.0 / math.pi
    rms = np.maximum(f["samples/err_n_rms_window"][()], f["samples/err_m_rms_window"][()]) * deg
    sat = f["samples/saturated_fraction"][()]
    has_mom = "samples/momentum_limit_time" in f
    mom = (f["samples/momentum_limit_time"][()] / np.maximum(f["samples/t_end"][()], 1e-300)
           if has_mom else None)

    def per_row(values, mask, q):
        outv = []
        for s in rows:
            v = values[(study.sweep_index == s) & mask]
            v = v[np.isfinite(v)]
            outv.append(np.quantile(v, q) if v.size else np.nan)
        return np.array(outv)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    a = axes[0]
    a.plot(x, per_row(study.t_settle, conv, 0.5), "o-", color="#1f4e8c", label="median")
    a.plot(x, per_row(study.t_settle, conv, 0.9), "s--", color="#7fa7d9", label="90th percentile")
    a.set_ylabel(_with_units("settling time of converged runs", study.t_units))
    a.legend(fontsize=8)
    a = axes[1]
    a.plot(x, per_row(rms, rest, 0.5), "o-", color="#8c1f4e", label="median")
    a.plot(x, per_row(rms, rest, 0.9), "s--", color="#d97fa7", label="90th percentile")
    a.set_ylabel("RMS pointing error, final window [deg]")
    if sw["parameter"].startswith("sensor."):
        a.set_xscale("log")
        a.set_yscale("log")
        xs = np.array([x.min(), x.max()])
        r0 = per_row(rms, rest, 0.5)
        if np.isfinite(r0[0]) and x[0] > 0:
            a.plot(xs, r0[0] * xs / x[0], ":", color="k", label="proportional to the sweep")
    a.legend(fontsize=8)
    a = axes[2]
    a.plot(x, per_row(sat, np.ones_like(conv), 0.5), "o-", color="#4e8c1f",
           label="time at a torque limit (median)")
    if has_mom:
        a.plot(x, per_row(mom, np.ones_like(conv), 0.5), "s--", color="#a7d97f",
               label="time at the wheel momentum limit (median)")
    a.set_ylabel("fraction of the run")
    a.set_ylim(-0.03, 1.03)
    a.legend(fontsize=8)
    units = perturbation_units(study, sw["parameter"])
    for a in axes:
        a.set_xlabel(_with_units(PARAMETER_LABELS.get(sw["parameter"], sw["parameter"]), units))
        a.grid(alpha=0.3)
    tc = critical_period_of(study)
    if tc is not None:
        for a in axes:
            a.axvline(tc, color="k", linestyle="--", linewidth=1.0)
    fig.suptitle(f"{study.title()}: per sweep value", fontsize=9)
    fig.tight_layout()
    return _save(fig, out)


def _pick_rows(rows, cap):
    """At most cap rows, evenly spread over the list and always keeping both ends."""
    if len(rows) <= cap:
        return list(rows)
    idx = np.unique(np.round(np.linspace(0, len(rows) - 1, cap)).astype(int))
    return [rows[i] for i in idx]


def plot_settle_cdf(study, out):
    conv = (study.outcome == 0) & np.isfinite(study.t_settle)
    n_rows = len(study.sweep["values"]) if study.sweep is not None else 1
    rows = list(range(n_rows))
    if study.sweep is not None:
        rows.sort(key=lambda s: study.sweep["values"][s])
    with_runs = [s for s in rows if np.any(conv & (study.sweep_index == s))]
    without = [s for s in rows if s not in with_runs]
    shown = _pick_rows(with_runs, MAX_CDF_CURVES)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(1, len(shown))))
    for c, s in zip(colors, shown):
        t = np.sort(study.t_settle[conv & (study.sweep_index == s)])
        frac = np.arange(1, t.size + 1) / t.size
        # A step starting at 0 so the curve reads as "fraction settled by time t".
        ax.step(np.concatenate([[0.0], t]), np.concatenate([[0.0], frac]), where="post",
                color=c, label=f"{study.sweep_label(s)} ({t.size} converged)")
    notes = []
    if len(shown) < len(with_runs):
        notes.append(f"{len(shown)} of {len(with_runs)} rows shown")
    if without:
        labels = ", ".join(study.sweep_label(s) for s in without[:4])
        notes.append("no converged runs: " + labels + ("…" if len(without) > 4 else ""))
    if not shown:
        ax.text(0.5, 0.5, "no converged runs", transform=ax.transAxes, ha="center",
                va="center", fontsize=14, color="0.4")
    else:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_xlabel(_with_units("settling time t_settle", study.t_units))
    ax.set_ylabel("fraction of converged runs settled by t")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlim(left=0.0)
    ax.grid(alpha=0.3)
    title = f"{study.title()}\nsettle-time CDF of converged runs"
    if notes:
        title += " (" + "; ".join(notes) + ")"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, out)


def plot_attractors(study, out):
    f = study.f
    have = "attractors" in f and "attractors/count" in f
    if have:
        count = _dataset(f, "attractors/count").astype(int)
        frac = _dataset(f, "attractors/fraction").astype(float)
        lo = _dataset(f, "attractors/ci_low").astype(float)
        hi = _dataset(f, "attractors/ci_high").astype(float)
        eq = _dataset(f, "attractors/equilibrium").astype(int)
        target = _dataset(f, "attractors/is_target").astype(int)
        a_sweep = (_dataset(f, "attractors/sweep_index").astype(int)
                   if "attractors/sweep_index" in f else np.zeros(count.shape[0], dtype=int))
        a_outcome = (_dataset(f, "attractors/outcome").astype(int)
                     if "attractors/outcome" in f else None)
    else:
        count = np.zeros(0, dtype=int)
        a_outcome = None
    eq_U = _dataset(f, "equilibria/U").astype(float) if "equilibria/U" in f else None
    eq_idx = (_dataset(f, "equilibria/morse_index").astype(int)
              if "equilibria/morse_index" in f else None)

    n_rows = len(study.sweep["values"]) if study.sweep is not None else 1
    rows = list(range(n_rows))
    if study.sweep is not None:
        rows.sort(key=lambda s: study.sweep["values"][s])
    shown = _pick_rows(rows, MAX_CENSUS_PANELS)
    ncol = min(len(shown), 4)
    nrow = int(math.ceil(len(shown) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(max(7.0, 3.6 * ncol + 0.6), 3.6 * nrow + 1.4),
                             sharey=True, squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= len(shown):
            ax.set_visible(False)
            continue
        s = shown[k]
        in_row = study.sweep_index == s
        n_run = int(in_row.sum())
        labels, vals, errs, colors = [], [], [], []
        sel = np.nonzero(a_sweep == s)[0] if count.size else []
        for i in sel:
            kind = ("target" if target[i]
                    else "off target" if a_outcome is not None and a_outcome[i] == 6
                    else "spurious")
            if eq[i] >= 0:
                extra = f"eq {eq[i]}"
                if eq_idx is not None and eq[i] < eq_idx.size:
                    extra += f", index {eq_idx[eq[i]]}"
                if eq_U is not None and eq[i] < eq_U.size:
                    extra += f"\nU = {eq_U[eq[i]]:.3g}"
            else:
                extra = "no equilibrium\nmatched"
            labels.append(f"{kind}\n{extra}")
            vals.append(frac[i])
            errs.append((frac[i] - lo[i], hi[i] - frac[i]))
            colors.append(COLOR_TARGET if target[i] else COLOR_SPURIOUS)
        # Runs that did not come to rest (outcomes 2-5) belong to no attractor; showing them
        # keeps the bars of a panel summing to one.
        other = int(np.sum(in_row & (study.outcome >= 2) & (study.outcome <= 5)))
        if other > 0 and n_run > 0:
            w = wilson(other, n_run, study.confidence)
            labels.append("not at rest\n(outcomes 2–5)")
            vals.append(other / n_run)
            errs.append((other / n_run - w[0], w[1] - other / n_run))
            colors.append(COLOR_OTHER)
        if vals:
            xs = np.arange(len(vals))
            e = np.array(errs).T
            ax.bar(xs, vals, color=colors, yerr=e, capsize=4, ecolor="k", width=0.7)
            # The value sits above the upper whisker so that the two never overlap.
            for x_, v, (_, up) in zip(xs, vals, errs):
                ax.text(x_, min(v + up + 0.015, 1.04), f"{v:.2f}", ha="center", va="bottom",
                        fontsize=7)
            ax.set_xticks(xs)
            ax.set_xticklabels(labels, fontsize=7)
            ax.set_xlim(-0.6, len(vals) - 0.4)
        else:
            msg = "no runs came to rest" if have else "the file has no /attractors table"
            ax.text(0.5, 0.5, msg, transform=ax.transAxes, ha="center", va="center",
                    color="0.4")
            ax.set_xticks([])
        ax.set_ylim(0.0, 1.12)
        ax.grid(axis="y", alpha=0.3)
        ax.set_title(f"{study.sweep_label(s)} ({n_run} runs)", fontsize=9)
        if k % ncol == 0:
            ax.set_ylabel("fraction of runs")
    handles = [Patch(color=COLOR_TARGET, label="target"),
               Patch(color=COLOR_SPURIOUS, label="spurious equilibrium"),
               Patch(color=COLOR_OTHER, label="not at rest"),
               Line2D([], [], color="k", label=f"{study.confidence:.0%} Wilson CI")]
    fig.legend(handles=handles, loc="lower center", fontsize=8, ncol=4, framealpha=0.9)
    title = (f"{study.title()}\nattractor census: fraction of runs per rest point\n"
             "eq = row of /equilibria, index = its Morse index, U = its potential")
    if len(shown) < len(rows):
        title += f"\n{len(shown)} of {len(rows)} sweep rows shown"
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return _save(fig, out)


# ----------------------------------------------------------------------------------------------


def _safe(name):
    return "".join(c if (c.isalnum() or c in "-_.") else "_" for c in name)


def make_plots(path, outdir=None, prefix=None):
    """Writes every plot of the results file at path; returns the list of files written."""
    f = open_results(path)
    try:
        study = Study(f)
        if not study.complete:
            sys.stderr.write(f"basin_plots: warning: {path} is incomplete (complete = 0); the "
                             "plots show the tables as stored; finish it with "
                             "`basin run STUDY.toml --resume`\n")
        outdir = outdir if outdir is not None else (os.path.dirname(os.path.abspath(path)))
        prefix = prefix if prefix is not None else os.path.splitext(os.path.basename(path))[0]
        try:
            os.makedirs(outdir, exist_ok=True)
        except OSError as e:
            raise RuntimeError(f"{outdir}: cannot create the output directory ({e})") from e
        stem = os.path.join(outdir, _safe(prefix))
        written = []
        if "basin_maps" in f:
            for name in sorted(f["basin_maps"].keys()):
                written.append(plot_basin_map(study, name, f"{stem}_basin_map_{_safe(name)}.png"))
        if study.sweep is not None:
            written.append(plot_sweep(study, f"{stem}_sweep.png"))
            if "samples/err_n_rms_window" in f:
                written.append(plot_sweep_metrics(study, f"{stem}_sweep_metrics.png"))
        written.append(plot_settle_cdf(study, f"{stem}_settle_cdf.png"))
        written.append(plot_attractors(study, f"{stem}_attractors.png"))
        return written
    finally:
        f.close()


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="basin_plots.py",
        description="PNG plots of a basin results file: basin maps, sweep curve with the "
        "seed's thresholds, settle-time CDF, attractor census.",
    )
    ap.add_argument("file", metavar="FILE.h5", help="results file written by `basin run`")
    ap.add_argument("-o", "--outdir", metavar="OUTDIR", default=None,
                    help="directory for the PNG files (default: the directory of FILE.h5)")
    ap.add_argument("--prefix", metavar="NAME", default=None,
                    help="file name prefix (default: the stem of FILE.h5)")
    args = ap.parse_args(argv)
    try:
        written = make_plots(args.file, args.outdir, args.prefix)
    except InvalidResults as e:
        sys.stderr.write(f"basin_plots: {e}\n")
        return 2
    except (RuntimeError, OSError) as e:
        sys.stderr.write(f"basin_plots: {e}\n")
        return 3
    try:
        for w in written:
            print(w)
        sys.stdout.flush()
    except BrokenPipeError:
        # A reader that stops early (`| head`) is not an error of the plots.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
