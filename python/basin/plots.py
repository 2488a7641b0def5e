"""Figures of a basin Results (matplotlib): basin maps (per sweep row), the map on the attitude
sphere, the sweep curve with CI band and the seed's thresholds, per-row metrics, the settle-time
CDF with the requirement line, the CDF of every per-run metric with its requirement lines, and
the attractor census (the top rest points and the rest pooled). Each function returns a Figure;
`figures(r)` returns all that apply as (name, Figure) pairs and `save(fig, path)` writes one as
SVG, PDF or PNG (by the file's suffix or `format`)."""

import math
import os
import textwrap

import matplotlib

if os.environ.get("MPLBACKEND") is None:
    matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from . import derived  # noqa: E402
from . import metrics as _metrics  # noqa: E402
from . import stats as _stats  # noqa: E402
from .config import PARAMETER_LABELS, QUANTITY_LABELS, seed_thresholds, with_units  # noqa: E402

FORMATS = ("png", "svg", "pdf")
MAX_CURVES = 8  # curves in one axes before rows are picked evenly
MAX_PANELS = 12  # panels of small multiples before rows are picked evenly
MAX_SPHERE_POINTS = 20000
MAX_ATTRACTOR_BARS = 8  # rest points with a bar of their own in a census panel

COLOR_TARGET = "#2a9d4b"
COLOR_SPURIOUS = "#d1495b"
COLOR_OTHER = "#8d8d8d"
COLOR_OTHER_REST = "#e8a0aa"
OUTCOME_COLORS = ["#2a9d4b", "#d1495b", "#e9a03b", "#6a3d9a", "#000000", "#8d8d8d", "#1f78b4",
                  "#b15928", "#33a02c"]


def plot_format(path, format=None):  # noqa: A002 - matplotlib's own argument name
    """The format of a figure file: `format`, else its suffix (png without one); ValueError for
    anything but png, svg and pdf."""
    fmt = format or os.path.splitext(path)[1].lstrip(".").lower() or "png"
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: use one of {', '.join(FORMATS)}")
    return fmt


def save(fig, path, format=None, dpi=110, overwrite=True, inputs=()):  # noqa: A002
    """Writes fig as png, svg or pdf (from `format`, else from the suffix) and closes it;
    returns path. `path` is a file name, written through basin.output (a temporary renamed
    into place when whole, never through a link, never onto one of `inputs` or a non-regular
    file; overwrite=False refuses an existing file), or a binary file object (then `format` is
    needed unless png)."""
    try:
        if hasattr(path, "write"):
            fig.savefig(path, format=format or "png", dpi=dpi, bbox_inches="tight")
            return path
        from . import output

        fmt = plot_format(path, format)
        return output.write(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi,
                                                          bbox_inches="tight"),
                            overwrite=overwrite, inputs=inputs, what="figure", binary=True)
    finally:
        plt.close(fig)


def title(r):
    name = os.path.basename(r.path)
    c = (r.config or {}).get("control", {})
    law = c.get("law", "?")
    n, m = c.get("n"), c.get("m")
    tgt = ""
    if isinstance(n, list) and isinstance(m, list):
        tgt = f", n = {_vec(n)}, m = {_vec(m)}"
    part = " (unfinished: journal)" if r.partial else ""
    return f"{name}{part}: law {law}{tgt}"


def wrap_title(text, width_in, fontsize=9):
    """text with each line wrapped to fit a figure width_in inches wide at fontsize points."""
    chars = max(30, int(width_in * 72.0 / (0.55 * fontsize)))
    return "\n".join(textwrap.fill(line, chars) for line in text.split("\n"))


def _vec(v):
    try:
        return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"
    except (TypeError, ValueError):
        return str(v)


def _pick(rows, cap):
    """At most cap rows, evenly spread over the list and always keeping both ends."""
    if len(rows) <= cap:
        return list(rows)
    idx = np.unique(np.round(np.linspace(0, len(rows) - 1, cap)).astype(int))
    return [rows[i] for i in idx]


def _rows_sorted(r):
    rows = list(range(r.n_sweep))
    if r.sweep is not None:
        rows.sort(key=lambda s: r.sweep_value(s))
    return rows


def _threshold_lines(ax, thresholds):
    styles = ["--", ":", "-."]
    for i, (x, label) in enumerate(thresholds):
        ax.axvline(x, color="k", linestyle=styles[i % 3], linewidth=1.2, label=label)


def sweep_units(r):
    p = r.sweep_parameter or ""
    if p == "control.K":
        return r.units.get("K", "")
    if p == "control.kd":
        return r.units.get("kd", "")
    if p == "orbit.omega0":
        return "rad/s"
    return r.units.get(p.replace(".", "_"), "")


def sweep_axis_label(r):
    return with_units(PARAMETER_LABELS.get(r.sweep_parameter, r.sweep_parameter), sweep_units(r))


# ------------------------------------------------------------------------------------------
# Basin maps


MAP_QUANTITY = {
    "err_n0": derived.err_n0,
    "err_m0": derived.err_m0,
    "angle0": derived.angle0,
    "omega0_norm": derived.omega0_norm,
    "K_rel": derived.K_rel,
}


def map_rows(r, bm):
    """Per-sweep-row (n, converged) arrays of a basin map: the file's `n_rows`/`converged_rows`
    when it has them, else binned here from /samples with the map's edges (bins closed on the
    left, the last also on the right, as the engine bins). None when a quantity is unknown."""
    if bm.n_rows is not None and bm.converged_rows is not None:
        return np.asarray(bm.n_rows), np.asarray(bm.converged_rows)
    if bm.x not in MAP_QUANTITY or (bm.y and bm.y not in MAP_QUANTITY):
        return None
    conv = r.field("outcome") == 0
    sw = r.samples["sweep_index"].to_numpy()
    qx = MAP_QUANTITY[bm.x](r)

    def bins(q, edges):
        i = np.searchsorted(edges, q, side="right") - 1
        i[q == edges[-1]] = edges.size - 2
        ok = (i >= 0) & (i < edges.size - 1) & np.isfinite(q)
        return i, ok

    ix, okx = bins(qx, np.asarray(bm.x_edges))
    nx = len(bm.x_edges) - 1
    S = r.n_sweep
    if not bm.y:
        n = np.zeros((S, nx), dtype=np.int64)
        k = np.zeros((S, nx), dtype=np.int64)
        np.add.at(n, (sw[okx], ix[okx]), 1)
        np.add.at(k, (sw[okx], ix[okx]), conv[okx].astype(np.int64))
        return n, k
    qy = MAP_QUANTITY[bm.y](r)
    iy, oky = bins(qy, np.asarray(bm.y_edges))
    ny = len(bm.y_edges) - 1
    ok = okx & oky
    n = np.zeros((S, nx, ny), dtype=np.int64)
    k = np.zeros((S, nx, ny), dtype=np.int64)
    np.add.at(n, (sw[ok], ix[ok], iy[ok]), 1)
    np.add.at(k, (sw[ok], ix[ok], iy[ok]), conv[ok].astype(np.int64))
    return n, k


def basin_map(r, name):
    """One basin map. Without a sweep: P(converged) per bin with its Wilson CI (1-D) or as an
    image (2-D). With a sweep: one curve (1-D) or one panel (2-D) per sweep row, because rows
    share initial conditions and a pooled map hides what the swept value does."""
    bm = r.basin_maps[name]
    conf = bm.confidence
    x_edges = np.asarray(bm.x_edges, float)
    xlabel = with_units(QUANTITY_LABELS.get(bm.x, bm.x), bm.x_units)
    per_row = map_rows(r, bm) if r.sweep is not None else None
    rows = _rows_sorted(r)
    source = ""
    if per_row is not None:
        source = (" (per sweep row, from the file)" if bm.n_rows is not None
                  else " (per sweep row, binned from /samples)")
    elif r.sweep is not None:
        source = " (all sweep rows pooled)"

    if not bm.y:
        centres = 0.5 * (x_edges[:-1] + x_edges[1:])
        fig, ax = plt.subplots(figsize=(8, 4.8))
        if per_row is None:
            n = np.asarray(bm.n)
            p = np.asarray(bm.p, float)
            lo, hi = np.asarray(bm.ci_low, float), np.asarray(bm.ci_high, float)
            axn = ax.twinx()
            axn.bar(centres, n, width=np.diff(x_edges) * 0.95, color="#c9d6e8", edgecolor="none",
                    zorder=0, label="runs per bin")
            axn.set_ylabel("runs per bin", color="#5a7196")
            axn.tick_params(axis="y", colors="#5a7196")
            axn.set_ylim(0, max(1, n.max()) * 1.15)
            ax.set_zorder(axn.get_zorder() + 1)
            ax.patch.set_visible(False)
            ok = n > 0
            ax.errorbar(centres[ok], p[ok], yerr=np.vstack([p[ok] - lo[ok], hi[ok] - p[ok]]),
                        fmt="o", color="k", capsize=3, markersize=4,
                        label=f"P(converged), {conf:.0%} Wilson CI")
            total = int(n.sum())
        else:
            n_all, k_all = per_row
            shown = _pick(rows, MAX_CURVES)
            colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(1, len(shown))))
            for c, s in zip(colors, shown):
                n, k = n_all[s], k_all[s]
                ok = n > 0
                p = np.where(ok, k / np.maximum(n, 1), np.nan)
                lo, hi = _stats.wilson_arrays(k, n, conf)
                ax.fill_between(centres, lo, hi, color=c, alpha=0.18, linewidth=0, step=None)
                ax.plot(centres[ok], p[ok], "o-", color=c, markersize=3,
                        label=f"{r.sweep_label(s)} ({int(n.sum())} runs)")
            if len(shown) < len(rows):
                ax.plot([], [], " ", label=f"{len(shown)} of {len(rows)} rows shown")
            total = int(n_all.sum())
        if bm.x == "K_rel":
            _threshold_lines(ax, seed_thresholds("control.K_rel", r.config))
        ax.set_xlim(x_edges[0], x_edges[-1])
        ax.set_ylim(-0.03, 1.05)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("P(converged)")
        ax.grid(alpha=0.3)
        handles, labels = [], []
        for a in fig.axes:
            h, lab = a.get_legend_handles_labels()
            handles += h
            labels += lab
        fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, framealpha=0.9)
        ax.set_title(f"{title(r)}\nbasin map {name}: {total} runs{source}", fontsize=9)
        fig.tight_layout(rect=(0, 0.14, 1, 1))
        return fig

    y_edges = np.asarray(bm.y_edges, float)
    ylabel = with_units(QUANTITY_LABELS.get(bm.y, bm.y), bm.y_units)
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("#eeeeee")
    if per_row is None:
        panels = [(None, np.asarray(bm.n), np.asarray(bm.p, float))]
    else:
        n_all, k_all = per_row
        panels = []
        for s in _pick(rows, MAX_PANELS):
            n, k = n_all[s], k_all[s]
            panels.append((s, n, np.where(n > 0, k / np.maximum(n, 1), np.nan)))
    ncol = min(len(panels), 4)
    nrow = int(math.ceil(len(panels) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol + 1.2, 3.8 * nrow + 1.0),
                             squeeze=False)
    mesh = None
    for ax, (s, n, p) in zip(axes.flat, panels):
        mesh = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(np.asarray(p).T), cmap=cmap,
                             vmin=0.0, vmax=1.0, shading="flat")
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        lab = "all runs" if s is None else r.sweep_label(s)
        ax.set_title(f"{lab}: {int(n.sum())} runs, {int((n == 0).sum())} of {n.size} bins empty",
                     fontsize=8)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.colorbar(mesh, ax=axes.ravel().tolist(), label="P(converged)")
    fig.suptitle(f"{title(r)}\nbasin map {name}{source}; grey: empty bin", fontsize=9)
    return fig


def attitude_sphere(r):
    """The initial pointing direction of the body axis n in the orbital frame, one dot per run
    coloured by outcome, on a Lambert azimuthal equal-area projection centred on the target
    (n along the orbital z axis): the centre is the target pointing, the rim its antipode, and
    equal areas hold equal numbers of uniformly drawn attitudes. One panel per sweep row."""
    v = derived.pointing_orbital(r)
    code = r.field("outcome").astype(int)
    sw = r.samples["sweep_index"].to_numpy()
    X, Y = derived.equal_area(v)
    rows = _pick(_rows_sorted(r), 6)
    ncol = min(len(rows), 3)
    nrow = int(math.ceil(len(rows) / ncol))
    width = max(6.4, 4.3 * ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(width, 4.3 * nrow + 1.3), squeeze=False)
    rng = np.random.default_rng(0)
    present = sorted(set(code.tolist()))
    for ax, s in zip(axes.flat, rows):
        idx = np.flatnonzero(sw == s)
        if idx.size > MAX_SPHERE_POINTS:
            idx = np.sort(rng.choice(idx, MAX_SPHERE_POINTS, replace=False))
        # Failures on top: they are the rarer, interesting points.
        for c in sorted(present, key=lambda c: (c != 0, c)):
            sel = idx[code[idx] == c]
            ax.scatter(X[sel], Y[sel], s=6, color=OUTCOME_COLORS[c % len(OUTCOME_COLORS)],
                       linewidths=0, alpha=0.8)
        t = np.linspace(0, 2 * np.pi, 200)
        for deg in (45, 90, 135, 180):
            rr = 2.0 * math.sin(math.radians(deg) / 2.0)
            ax.plot(rr * np.cos(t), rr * np.sin(t), color="0.6" if deg < 180 else "k",
                    linewidth=0.6 if deg < 180 else 1.0)
            if deg < 180:
                ax.text(rr * 0.707, rr * 0.707, f"{deg}°", fontsize=7, color="0.4")
        ax.plot([0], [0], "+", color="k", markersize=10)
        ax.set_aspect("equal")
        ax.set_xlim(-2.08, 2.08)
        ax.set_ylim(-2.08, 2.08)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("toward orbital x (left-right), orbital y (up-down)", fontsize=7)
        ax.set_title(f"{r.sweep_label(s)} ({int(np.sum(sw == s))} runs)", fontsize=9)
    for ax in list(axes.flat)[len(rows):]:
        ax.set_visible(False)
    handles = [Line2D([], [], marker="o", linestyle="", color=OUTCOME_COLORS[c % len(OUTCOME_COLORS)],
                      label=f"{r.outcome_names[c]} ({int(np.sum(code == c))})") for c in present]
    fig.legend(handles=handles, loc="lower center", ncol=min(max(2, int(width // 2.2)),
                                                              len(handles)), fontsize=8)
    fig.suptitle(wrap_title(f"{title(r)}\ninitial pointing of n in the orbital frame "
                            "(equal-area, centre = target, rim = opposite; circles: angle from "
                            "the target)", width), fontsize=9)
    legend_rows = math.ceil(len(handles) / min(max(2, int(width // 2.2)), len(handles)))
    fig.tight_layout(rect=(0, 0.03 + 0.035 * legend_rows, 1, 0.95 if nrow == 1 else 0.97))
    return fig


# ------------------------------------------------------------------------------------------
# Sweep


def critical_period(r):
    """The swept period at which /sweep/spectral_radius crosses 1 (linear interpolation), for a
    control.period sweep; None otherwise."""
    if r.sweep is None or r.sweep_parameter != "control.period":
        return None
    if "spectral_radius" not in r.sweep:
        return None
    x = r.sweep["value"].to_numpy()
    rho = r.sweep["spectral_radius"].to_numpy(float)
    o = np.argsort(x)
    x, rho = x[o], rho[o]
    for i in range(len(x) - 1):
        if np.isfinite(rho[i]) and np.isfinite(rho[i + 1]) and rho[i] < 1.0 <= rho[i + 1]:
            return float(x[i] + (1.0 - rho[i]) * (x[i + 1] - x[i]) / (rho[i + 1] - rho[i]))
    return None


def sweep_thresholds(r):
    th = seed_thresholds(r.sweep_parameter, r.config)
    tc = critical_period(r)
    if tc is not None:
        th = th + [(tc, f"critical period {tc:.3g} s (spectral radius 1)")]
    return th


def sweep_curve(r):
    sw = r.sweep
    x = sw["value"].to_numpy(float)
    p, lo, hi = (sw[c].to_numpy(float) for c in ("p_converged", "ci_low", "ci_high"))
    o = np.argsort(x)
    x, p, lo, hi = x[o], p[o], lo[o], hi[o]
    conf = float(sw.attrs.get("confidence", r.confidence))
    method = str(sw.attrs.get("ci_method", "wilson"))
    fig, ax = plt.subplots(figsize=(8, 4.8))
    ax.fill_between(x, lo, hi, color="#7fa7d9", alpha=0.45, linewidth=0,
                    label=f"{conf:.0%} {method.capitalize()} CI")
    ax.plot(x, p, "o-", color="#1f4e8c", label="P(converged)")
    th = sweep_thresholds(r)
    _threshold_lines(ax, th)
    ax.set_xlabel(sweep_axis_label(r))
    ax.set_ylabel("P(converged)")
    ax.set_ylim(-0.03, 1.05)
    span = (x.max() - x.min()) if x.size > 1 else 1.0
    xmin, xmax = x.min() - 0.05 * span, x.max() + 0.05 * span
    for tx, _ in th:
        xmin, xmax = min(xmin, tx - 0.05 * span), max(xmax, tx + 0.05 * span)
    ax.set_xlim(xmin, xmax)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    n = sw["n"].to_numpy()
    ax.set_title(f"{title(r)}\nsweep over {r.sweep_parameter}: {int(n.sum())} runs, "
                 f"{int(n.min())}–{int(n.max())} per value", fontsize=9)
    fig.tight_layout()
    return fig


def sweep_metrics(r):
    """Per sweep row: settling time, final-window pointing RMS, the actuator's time at its
    limits, against the swept value (results format 2)."""
    x = r.sweep["value"].to_numpy(float)
    out = r.field("outcome")
    conv = out == 0
    rest = conv | (out == 6)
    sw = r.samples["sweep_index"].to_numpy()
    deg = 180.0 / math.pi
    rms = np.maximum(r.field("err_n_rms_window"), r.field("err_m_rms_window")) * deg
    sat = r.field("saturated_fraction")
    has_mom = "momentum_limit_time" in r.fields()
    mom = r.field("momentum_limit_time") / np.maximum(r.field("t_end"), 1e-300) if has_mom else None
    every = np.ones_like(conv)

    def per_row(values, mask, q):
        res = []
        for s in range(len(x)):
            v = values[(sw == s) & mask]
            v = v[np.isfinite(v)]
            res.append(np.quantile(v, q) if v.size else np.nan)
        return np.array(res)

    tset = r.field("t_settle")
    tu = r.units.get("t_settle", "s")
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    a = axes[0]
    a.plot(x, per_row(tset, conv, 0.5), "o-", color="#1f4e8c", label="median")
    a.plot(x, per_row(tset, conv, 0.9), "s--", color="#7fa7d9", label="90th percentile")
    a.set_ylabel(with_units("settling time of converged runs", tu))
    a.legend(fontsize=8)
    a = axes[1]
    r0 = per_row(rms, rest, 0.5)
    a.plot(x, r0, "o-", color="#8c1f4e", label="median")
    a.plot(x, per_row(rms, rest, 0.9), "s--", color="#d97fa7", label="90th percentile")
    a.set_ylabel("RMS pointing error, final window [deg]")
    if (r.sweep_parameter or "").startswith("sensor.") and np.all(x > 0):
        a.set_xscale("log")
        a.set_yscale("log")
        xs = np.array([x.min(), x.max()])
        if np.isfinite(r0[0]):
            a.plot(xs, r0[0] * xs / x[0], ":", color="k", label="proportional to the sweep")
    a.legend(fontsize=8)
    a = axes[2]
    a.plot(x, per_row(sat, every, 0.5), "o-", color="#4e8c1f",
           label="time at a torque limit (median)")
    if has_mom:
        a.plot(x, per_row(mom, every, 0.5), "s--", color="#a7d97f",
               label="time at the wheel momentum limit (median)")
    a.set_ylabel("fraction of the run")
    a.set_ylim(-0.03, 1.03)
    a.legend(fontsize=8)
    tc = critical_period(r)
    for a in axes:
        a.set_xlabel(sweep_axis_label(r))
        a.grid(alpha=0.3)
        if tc is not None:
            a.axvline(tc, color="k", linestyle="--", linewidth=1.0)
    fig.suptitle(f"{title(r)}: per sweep value", fontsize=9)
    fig.tight_layout()
    return fig


def settle_requirement(r):
    """(time, fraction) of the study's settle-time requirement ([requirements] t_settle_max at
    quantile t_settle_quantile, MODEL.md), or None."""
    req = (r.config or {}).get("requirements", {})
    t = req.get("t_settle_max")
    if t is None:
        return None
    return float(t), float(req.get("t_settle_quantile", 0.95))


def settle_cdf(r):
    tset = r.field("t_settle")
    conv = (r.field("outcome") == 0) & np.isfinite(tset)
    sw = r.samples["sweep_index"].to_numpy()
    rows = _rows_sorted(r)
    with_runs = [s for s in rows if np.any(conv & (sw == s))]
    without = [s for s in rows if s not in with_runs]
    shown = _pick(with_runs, MAX_CURVES)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(1, len(shown))))
    for c, s in zip(colors, shown):
        t = np.sort(tset[conv & (sw == s)])
        n_row = int(np.sum(sw == s))
        # Fraction of ALL runs of the row settled by t: a failed run never settles, so the
        # curve ends at P(converged), and the requirement (a quantile of all runs) reads off it.
        frac = np.arange(1, t.size + 1) / n_row
        ax.step(np.concatenate([[0.0], t]), np.concatenate([[0.0], frac]), where="post",
                color=c, label=f"{r.sweep_label(s)} ({t.size} of {n_row} converged)")
    req = settle_requirement(r)
    if req is not None:
        t_req, q = req
        ax.axvline(t_req, color="#d1495b", linestyle="--", linewidth=1.3,
                   label=f"requirement: {q:.0%} of runs settled by {t_req:g} {r.units.get('t_settle', 's')}")
        ax.axhline(q, color="#d1495b", linestyle=":", linewidth=1.0)
    notes = []
    if len(shown) < len(with_runs):
        notes.append(f"{len(shown)} of {len(with_runs)} rows shown")
    if without:
        notes.append("no converged runs: " + ", ".join(r.sweep_label(s) for s in without[:4])
                     + ("…" if len(without) > 4 else ""))
    if not shown:
        ax.text(0.5, 0.5, "no converged runs", transform=ax.transAxes, ha="center", va="center",
                fontsize=14, color="0.4")
    if shown or req is not None:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_xlabel(with_units("settling time t_settle", r.units.get("t_settle", "s")))
    ax.set_ylabel("fraction of all runs settled by t")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlim(left=0.0)
    ax.grid(alpha=0.3)
    t_ = f"{title(r)}\nsettle-time CDF (converged runs; the rest never settle)"
    if notes:
        t_ += " (" + "; ".join(notes) + ")"
    ax.set_title(t_, fontsize=9)
    fig.tight_layout()
    return fig


def cdf_curves(r, metric):
    """The empirical CDF of a metric (basin.metrics.Metric) per sweep row (at most MAX_CURVES,
    spread evenly) as [(sweep row, label, x, F, rows)]: x the row's finite values in the shown
    unit, sorted; F the fraction of ALL the row's runs at or below x (a run without a value,
    t_settle of a run that did not converge, never counts, so the curve ends below 1); rows
    the /samples row of each point (what `basin replay FILE ROW` re-runs)."""
    v = _metrics.values(r, metric.name)
    sw = r.samples["sweep_index"].to_numpy()
    out = []
    for s in _pick(_rows_sorted(r), MAX_CURVES):
        idx = np.flatnonzero(sw == s)
        ok = idx[np.isfinite(v[idx])]
        order = ok[np.argsort(v[ok], kind="stable")]
        x = v[order] * metric.scale
        frac = np.arange(1, order.size + 1) / max(1, idx.size)
        lab = f"{r.sweep_label(s)}: {order.size} of {idx.size} runs"
        out.append((s, lab, x, frac, order))
    return out


def metric_axis(metric):
    return with_units(f"{metric.name}: {metric.label}", metric.unit)


def metric_cdf(r, metric, reqs=()):
    """The CDF of one per-run metric over all runs, one step curve per sweep row, with a red
    dashed line at the bound of each requirement on it and a dotted one at its quantile."""
    curves = cdf_curves(r, metric)
    fig, ax = plt.subplots(figsize=(8, 4.6))
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(1, len(curves))))
    for c, (_, lab, x, frac, _) in zip(colors, curves):
        if x.size:
            ax.step(np.concatenate([[x[0]], x]), np.concatenate([[0.0], frac]), where="post",
                    color=c, label=lab)
    pos = np.concatenate([cv[2] for cv in curves]) if curves else np.array([])
    pos = pos[pos > 0]
    if pos.size and pos.max() / pos.min() > 300.0:
        ax.set_xscale("log")
    for q in reqs:
        ax.axvline(q.shown_bound(), color="#d1495b", linestyle="--", linewidth=1.3,
                   label=f"requirement {q.text}")
        if q.quantile is not None:
            ax.axhline(q.quantile, color="#d1495b", linestyle=":", linewidth=1.0)
    if not pos.size and not any(cv[2].size for cv in curves):
        ax.text(0.5, 0.5, "no run has a value", transform=ax.transAxes, ha="center",
                va="center", fontsize=13, color="0.4")
    ax.set_xlabel(metric_axis(metric))
    ax.set_ylabel("fraction of all runs ≤ x")
    ax.set_ylim(0.0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_title(wrap_title(f"{title(r)}\nCDF of {metric.name} over all runs", 8), fontsize=9)
    fig.tight_layout()
    return fig


def _attractor_label(row, at, eq):
    kind = ("target" if row["is_target"] else
            "off target" if "outcome" in at and row["outcome"] == 6 else "spurious")
    e = int(row["equilibrium"])
    if e < 0:
        return f"{kind}\nno equilibrium\nmatched"
    extra = f"eq {e}"
    if eq is not None and e < len(eq):
        extra += f", index {int(eq['morse_index'].iloc[e])}\nU = {eq['U'].iloc[e]:.3g}"
    return f"{kind}\n{extra}"


def attractor_bars(r, s, top=MAX_ATTRACTOR_BARS):
    """The bars of sweep row s's census as (label, fraction, ci_low, ci_high, colour): its `top`
    most populated rest points (the target always among them when runs reached it), one bar
    "other rest points" pooling the rest, and one for the runs never at rest (outcomes 2–5);
    fractions of the row's runs with Wilson intervals, so the bars add up to 1."""
    at, eq = r.attractors, r.equilibria
    have = at is not None and "count" in at
    out = r.field("outcome")
    sw = r.samples["sweep_index"].to_numpy()
    n_run = int(np.sum(sw == s))
    conf = r.confidence
    sel = []
    if have:
        sel = list(at.index[at["sweep_index"] == s] if "sweep_index" in at else at.index)
    sel.sort(key=lambda i: (-int(at.loc[i, "count"]), not bool(at.loc[i, "is_target"])))
    keep = sel[:top]
    target = [i for i in sel if at.loc[i, "is_target"]]
    if target and target[0] not in keep:
        keep = keep[:top - 1] + [target[0]] if top > 0 else [target[0]]
    rest = [i for i in sel if i not in keep]
    bars = []
    for i in keep:
        row = at.loc[i]
        bars.append((_attractor_label(row, at, eq), float(row["fraction"]), float(row["ci_low"]),
                     float(row["ci_high"]), COLOR_TARGET if row["is_target"] else COLOR_SPURIOUS))

    def pooled(k, label, color):
        if k > 0 and n_run > 0:
            lo, hi = _stats.wilson(k, n_run, conf)
            bars.append((label, k / n_run, lo, hi, color))

    pooled(int(sum(int(at.loc[i, "count"]) for i in rest)),
           f"other rest points\n({len(rest)} more)", COLOR_OTHER_REST)
    pooled(int(np.sum((sw == s) & (out >= 2) & (out <= 5))), "not at rest\n(outcomes 2–5)",
           COLOR_OTHER)
    return bars


def attractors(r, top=MAX_ATTRACTOR_BARS):
    """One panel per sweep row (at most MAX_PANELS) of attractor_bars: the `top` rest points,
    the others pooled, and the runs never at rest."""
    have = r.attractors is not None and "count" in r.attractors
    sw = r.samples["sweep_index"].to_numpy()
    rows = _rows_sorted(r)
    shown = _pick(rows, MAX_PANELS)
    ncol = min(len(shown), 4)
    nrow = int(math.ceil(len(shown) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(max(7.0, 3.6 * ncol + 0.6), 3.6 * nrow + 1.4),
                             sharey=True, squeeze=False)
    conf = r.confidence
    for k, ax in enumerate(axes.flat):
        if k >= len(shown):
            ax.set_visible(False)
            continue
        s = shown[k]
        bars = attractor_bars(r, s, top)
        if bars:
            xs = np.arange(len(bars))
            vals = np.array([b[1] for b in bars])
            errs = np.array([(b[1] - b[2], b[3] - b[1]) for b in bars]).T
            ax.bar(xs, vals, color=[b[4] for b in bars], yerr=errs, capsize=4, ecolor="k",
                   width=0.7)
            for x_, v, up in zip(xs, vals, errs[1]):
                ax.text(x_, min(v + up + 0.015, 1.04), f"{v:.2f}", ha="center", va="bottom",
                        fontsize=7)
            ax.set_xticks(xs)
            ax.set_xticklabels([b[0] for b in bars], fontsize=7, rotation=30 if len(bars) > 5
                               else 0, ha="right" if len(bars) > 5 else "center")
            ax.set_xlim(-0.6, len(bars) - 0.4)
        else:
            msg = "no runs came to rest" if have else "no /attractors table"
            ax.text(0.5, 0.5, msg, transform=ax.transAxes, ha="center", va="center", color="0.4")
            ax.set_xticks([])
        ax.set_ylim(0.0, 1.12)
        ax.grid(axis="y", alpha=0.3)
        ax.set_title(f"{r.sweep_label(s)} ({int(np.sum(sw == s))} runs)", fontsize=9)
        if k % ncol == 0:
            ax.set_ylabel("fraction of runs")
    handles = [Patch(color=COLOR_TARGET, label="target"),
               Patch(color=COLOR_SPURIOUS, label="spurious or off-target rest point"),
               Patch(color=COLOR_OTHER_REST, label=f"other rest points (beyond the top {top})"),
               Patch(color=COLOR_OTHER, label="not at rest"),
               Line2D([], [], color="k", label=f"{conf:.0%} Wilson CI")]
    fig.legend(handles=handles, loc="lower center", fontsize=8, ncol=3, framealpha=0.9)
    t_ = (f"{title(r)}\nattractor census: fraction of runs per rest point (the {top} most "
          "populated, the rest pooled)\neq = row of /equilibria, index = its Morse index, "
          "U = its potential")
    if len(shown) < len(rows):
        t_ += f"\n{len(shown)} of {len(rows)} sweep rows shown"
    fig.suptitle(t_, fontsize=9)
    fig.tight_layout(rect=(0, 0.09, 1, 1))
    return fig


# ------------------------------------------------------------------------------------------


def safe_name(name):
    return "".join(c if (c.isalnum() or c in "-_.") else "_" for c in name)


def figures(r):
    """Every figure that applies to r, as a list of (name, function) pairs in report order;
    call function(r) for the Figure (figures are built one at a time to bound memory)."""
    out = []
    if r.sweep is not None and "p_converged" in r.sweep:
        out.append(("sweep", sweep_curve))
        if "err_n_rms_window" in r.fields() and "saturated_fraction" in r.fields():
            out.append(("sweep_metrics", sweep_metrics))
    for name in sorted(r.basin_maps):
        out.append((f"basin_map_{safe_name(name)}", lambda rr, nm=name: basin_map(rr, nm)))
    out.append(("attitude_sphere", attitude_sphere))
    out.append(("settle_cdf", settle_cdf))
    reqs = _metrics.requirements(r.config)
    for m in _metrics.available(r):
        if not m.settle:  # settle_cdf draws t_settle
            out.append((f"metric_{m.name}", lambda rr, mm=m: metric_cdf(
                rr, mm, [q for q in reqs if q.metric == mm.name])))
    if not r.partial:
        out.append(("attractors", attractors))
    return out


def write_all(r, outdir, prefix, fmt="png"):
    """Writes every figure of r as OUTDIR/PREFIX_<name>.<fmt>; returns the paths."""
    os.makedirs(outdir, exist_ok=True)
    paths = []
    for name, make in figures(r):
        paths.append(save(make(r), os.path.join(outdir, f"{safe_name(prefix)}_{name}.{fmt}"), fmt))
    return paths
