"""Which sampled inputs drive failure (`basin sensitivity FILE.h5`, `python -m basin.sensitivity`).

For every input that varies over the runs (basin.derived.inputs: initial attitude errors,
|ω1(0)|, inertia moments, K, K_rel, kd, model misalignment, perturbation draws, the swept value)
it computes the AUC of the input between converged and failed runs,
AUC = P(X_converged > X_failed) + ½ P(tie) (the Mann–Whitney U over n_conv n_fail), with
DeLong's variance and a Wald interval at the given confidence (basin.stats.auc_delong), and
P(converged) in quantile bins along the input with Wilson intervals. AUC = 0.5: the input does
not separate the two groups; AUC > 0.5: converged runs have larger values; < 0.5: smaller.
Inputs are ranked by |AUC − 0.5|. "Failed" is every outcome other than converged.

Each interval covers 0.5 with probability about `confidence` for an input unrelated to the
outcome, so among m unrelated inputs about (1 − confidence)·m are flagged by chance (the
false-alarm rate per input, measured in tests/python/sensitivity_test.py). The Wald interval
needs both groups to be large enough: with fewer than MIN_PER_CLASS runs in either class no
input is flagged and the output says why (with 1 converged run against 1999 failed, DeLong's
variance of one placement value is 0 and nearly every input would be "significant").

With `--metric NAME` (a continuous per-run metric: err_n_rms_window, torque_peak, t_settle,
…, docs/STATISTICS.md) it ranks the inputs by their Spearman rank correlation with the metric
over the runs where the metric is defined, with the partial rank correlation (PRCC, each input
given all the others) beside it, both with percentile-bootstrap intervals from a fixed seed
(basin.stats.rank_correlations). An input is flagged when the interval of ρ excludes 0; fewer
than MIN_RUNS_METRIC runs flag nothing."""

import argparse
import json
import math
import sys

import numpy as np
import pandas as pd

from . import derived
from . import stats as _stats


# The fewest runs per outcome class for which the AUC's interval is used to flag an input.
MIN_PER_CLASS = 10
# The fewest runs with the metric defined for which rank correlations flag an input.
MIN_RUNS_METRIC = 20

# The continuous per-run metrics (as engine/model/metrics.cpp declares them): name →
# (/samples field, column or None, "max" for the largest of three columns, SI unit, over).
METRICS = {
    "err_n_final": ("err_n_final", None, "rad"),
    "err_m_final": ("err_m_final", None, "rad"),
    "err_n_rms_window": ("err_n_rms_window", None, "rad"),
    "err_m_rms_window": ("err_m_rms_window", None, "rad"),
    "err_n_max_window": ("err_n_max_window", None, "rad"),
    "err_m_max_window": ("err_m_max_window", None, "rad"),
    "t_settle": ("t_settle", None, "s"),
    "torque_peak": ("torque_peak", "max", "N*m"),
    "torque_peak_x": ("torque_peak", 0, "N*m"),
    "torque_peak_y": ("torque_peak", 1, "N*m"),
    "torque_peak_z": ("torque_peak", 2, "N*m"),
    "torque_rms": ("torque_rms", None, "N*m"),
    "control_effort": ("control_effort", None, "N*m*s"),
    "saturated_fraction": ("saturated_fraction", None, ""),
    "omega_rel_max": ("omega_rel_max", None, "rad/s"),
    "wheel_momentum_max": ("wheel_momentum_max", None, "N*m*s"),
    "wheel_momentum_peak": ("wheel_momentum_peak", "max", "N*m*s"),
    "wheel_momentum_peak_x": ("wheel_momentum_peak", 0, "N*m*s"),
    "wheel_momentum_peak_y": ("wheel_momentum_peak", 1, "N*m*s"),
    "wheel_momentum_peak_z": ("wheel_momentum_peak", 2, "N*m*s"),
    "momentum_limit_time": ("momentum_limit_time", None, "s"),
}


def metric_values(r, name):
    """The values of metric `name` per run [SI], NaN where it is not defined; raises KeyError
    for an unknown name and InvalidResults when the file does not store it."""
    field, col, _ = METRICS[name]
    v = np.asarray(r.field(field), dtype=float)
    if col == "max":
        return v.max(axis=1)
    return v[:, col] if col is not None else v


def analyse_metric(r, metric, confidence=0.95, replicates=None):
    """A DataFrame, one row per input ranked by |ρ|: input, label, units, rho, rho_low,
    rho_high, prcc, prcc_low, prcc_high, flagged (the interval of ρ excludes 0), direction;
    df.attrs: metric, n (runs with the metric defined), guard (why nothing is flagged, or
    None)."""
    import warnings

    y = metric_values(r, metric)
    ins = derived.inputs(r)
    x = np.column_stack([v for _, v, _, _ in ins]) if ins else np.empty((y.size, 0))
    kw = {} if replicates is None else {"replicates": replicates}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        c = _stats.rank_correlations(x, y, confidence, **kw)
    guard = None
    if c["n"] < MIN_RUNS_METRIC:
        guard = (f"only {c['n']} runs have {metric} defined (and every input finite); at least "
                 f"{MIN_RUNS_METRIC} are needed to flag an input")
    rows = []
    for j, (name, _, units, label) in enumerate(ins):
        rho = float(c["rho"][j])
        flagged = bool(guard is None and np.isfinite(rho)
                       and (c["rho_low"][j] > 0.0 or c["rho_high"][j] < 0.0))
        direction = ("" if not np.isfinite(rho) else
                     f"higher → larger {metric}" if rho > 0 else
                     f"higher → smaller {metric}" if rho < 0 else "none")
        rows.append(dict(input=name, label=label, units=units, rho=rho,
                         rho_low=float(c["rho_low"][j]), rho_high=float(c["rho_high"][j]),
                         prcc=float(c["prcc"][j]), prcc_low=float(c["prcc_low"][j]),
                         prcc_high=float(c["prcc_high"][j]), flagged=flagged,
                         direction=direction))
    cols = ["input", "label", "units", "rho", "rho_low", "rho_high", "prcc", "prcc_low",
            "prcc_high", "flagged", "direction"]
    df = pd.DataFrame(rows, columns=cols)
    if len(df):
        df["strength"] = df["rho"].abs()
        df = df.sort_values("strength", ascending=False, na_position="last", kind="mergesort")
        df = df.drop(columns="strength").reset_index(drop=True)
    df.attrs.update(metric=metric, units=METRICS[metric][2], n=c["n"], n_runs=int(y.size),
                    guard=guard, confidence=confidence)
    return df


def auc_guard(n_converged, n_failed):
    """Why the AUC of no input may be flagged at these group sizes, or None."""
    if n_converged == 0 or n_failed == 0:
        return "every run has the same outcome class (all converged or all failed)"
    if min(n_converged, n_failed) < MIN_PER_CLASS:
        return (f"too few runs in one class ({n_converged} converged, {n_failed} failed; at "
                f"least {MIN_PER_CLASS} of each are needed): no input is flagged")
    return None


def analyse(r, bins=10, confidence=0.95):
    """A DataFrame, one row per input ranked by |AUC − 0.5|: input, label, units, auc, ci_low,
    ci_high, se, n_converged, n_failed, separates (the CI excludes 0.5), direction; and in
    df.attrs["binned"] {input: DataFrame of binned P(converged)}."""
    conv = r.field("outcome") == 0
    guard = auc_guard(int(conv.sum()), int((~conv).sum()))
    rows, binned = [], {}
    for name, v, units, label in derived.inputs(r):
        a = _stats.auc_delong(v[conv], v[~conv], confidence)
        sep = bool(guard is None and np.isfinite(a["auc"])
                   and (a["ci_low"] > 0.5 or a["ci_high"] < 0.5))
        direction = ("" if not np.isfinite(a["auc"]) else
                     "higher → converged" if a["auc"] > 0.5 else
                     "lower → converged" if a["auc"] < 0.5 else "none")
        rows.append(dict(input=name, label=label, units=units, auc=a["auc"], ci_low=a["ci_low"],
                         ci_high=a["ci_high"], se=a["se"], n_converged=a["n_pos"],
                         n_failed=a["n_neg"], separates=sep, direction=direction))
        binned[name] = pd.DataFrame(_stats.binned_fraction(v, conv, bins, confidence))
    df = pd.DataFrame(rows, columns=["input", "label", "units", "auc", "ci_low", "ci_high", "se",
                                     "n_converged", "n_failed", "separates", "direction"])
    if len(df):
        df["strength"] = (df["auc"] - 0.5).abs()
        df = df.sort_values("strength", ascending=False, na_position="last", kind="mergesort")
        df = df.drop(columns="strength").reset_index(drop=True)
    df.attrs["binned"] = binned
    df.attrs["confidence"] = confidence
    df.attrs["n_converged"] = int(conv.sum())
    df.attrs["n_failed"] = int((~conv).sum())
    df.attrs["guard"] = guard
    return df


def _num(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


def to_json(r, df):
    out = {"schema": "basin-sensitivity", "schema_version": 1, "file": r.path,
           "study": r.name, "partial": bool(r.partial), "confidence": df.attrs["confidence"],
           "auc_definition": "P(X_converged > X_failed) + 0.5 P(tie); CI: DeLong, Wald",
           "n_converged": df.attrs["n_converged"], "n_failed": df.attrs["n_failed"],
           "min_per_class": MIN_PER_CLASS, "guard": df.attrs.get("guard"),
           "correlated": correlated_keys(r), "inputs": []}
    for rank, row in enumerate(df.itertuples(index=False), start=1):
        b = df.attrs["binned"][row.input]
        out["inputs"].append({
            "rank": rank, "input": row.input, "label": row.label, "units": row.units,
            "auc": _num(float(row.auc)), "ci_low": _num(float(row.ci_low)),
            "ci_high": _num(float(row.ci_high)), "se": _num(float(row.se)),
            "separates": bool(row.separates), "direction": row.direction,
            "binned": [{k: _num(float(v)) if k not in ("n", "k") else int(v)
                        for k, v in rec.items()} for rec in b.to_dict("records")],
        })
    return json.dumps(out, indent=1, allow_nan=False) + "\n"


def correlated_keys(r):
    """The keys of the study's [correlation] group ([] without one): their marginal AUC and rho
    carry the effect of the keys correlated with them (docs/PYTHON.md, "Correlated inputs")."""
    return list(((r.config or {}).get("correlation") or {}).get("keys", []))


def _correlation_note(r):
    keys = correlated_keys(r)
    if not keys:
        return []
    return [f"note: {', '.join(keys)} are drawn correlated ([correlation]): an input's AUC and rho "
            "include the effect of the inputs correlated with it (PRCC, with --metric, removes "
            "the monotone part)"]


def to_text(r, df):
    c = df.attrs["confidence"]
    lines = [f"{r.path}: which sampled inputs separate converged from failed runs",
             f"{df.attrs['n_converged']} converged, {df.attrs['n_failed']} failed"
             + (" (unfinished study: the journal's runs so far)" if r.partial else ""),
             f"AUC = P(input of a converged run > that of a failed run); {c:.0%} DeLong CI; "
             "* = CI excludes 0.5", ""]
    if df.attrs.get("guard"):
        lines.append(f"not flagged: {df.attrs['guard']}")
    lines += _correlation_note(r)
    hdr = f"{'rank':>4}  {'input':28s} {'AUC':>6}  {'CI':>15}  direction"
    lines += [hdr, "-" * len(hdr)]
    for i, row in enumerate(df.itertuples(index=False), start=1):
        if not math.isfinite(row.auc):
            lines.append(f"{i:>4}  {row.input:28s}      -")
            continue
        mark = "*" if row.separates else " "
        lines.append(f"{i:>4}  {row.input:28s} {row.auc:6.3f}{mark} [{row.ci_low:.3f}, "
                     f"{row.ci_high:.3f}]  {row.direction}")
    return "\n".join(lines) + "\n"


def metric_to_json(r, df):
    out = {"schema": "basin-sensitivity", "schema_version": 1, "file": r.path,
           "study": r.name, "partial": bool(r.partial), "confidence": df.attrs["confidence"],
           "metric": df.attrs["metric"], "units": df.attrs["units"], "n": df.attrs["n"],
           "n_runs": df.attrs["n_runs"], "min_runs": MIN_RUNS_METRIC, "guard": df.attrs["guard"],
           "correlated": correlated_keys(r),
           "method": "Spearman rank correlation and partial rank correlation; percentile "
                     f"bootstrap, {_stats.BOOTSTRAP_REPLICATES} resamples, seed "
                     f"{_stats.BOOTSTRAP_SEED}",
           "inputs": []}
    for rank, row in enumerate(df.itertuples(index=False), start=1):
        out["inputs"].append({
            "rank": rank, "input": row.input, "label": row.label, "units": row.units,
            **{k: _num(float(getattr(row, k))) for k in
               ("rho", "rho_low", "rho_high", "prcc", "prcc_low", "prcc_high")},
            "flagged": bool(row.flagged), "direction": row.direction})
    return json.dumps(out, indent=1, allow_nan=False) + "\n"


def metric_to_text(r, df):
    c, m = df.attrs["confidence"], df.attrs["metric"]
    lines = [f"{r.path}: which sampled inputs drive {m}",
             f"{df.attrs['n']} of {df.attrs['n_runs']} runs with {m} defined"
             + (" (unfinished study: the journal's runs so far)" if r.partial else ""),
             f"rho: Spearman rank correlation; PRCC: partial rank correlation given the other "
             f"inputs; {c:.0%} bootstrap CIs; * = CI of rho excludes 0", ""]
    if df.attrs["guard"]:
        lines.append(f"not flagged: {df.attrs['guard']}")
    lines += _correlation_note(r)
    hdr = f"{'rank':>4}  {'input':28s} {'rho':>6}  {'CI':>15}  {'PRCC':>6}  {'CI':>15}  direction"
    lines += [hdr, "-" * len(hdr)]
    for i, row in enumerate(df.itertuples(index=False), start=1):
        if not math.isfinite(row.rho):
            lines.append(f"{i:>4}  {row.input:28s}      -")
            continue
        mark = "*" if row.flagged else " "
        prcc = (f"{row.prcc:+6.3f}  [{row.prcc_low:+.3f}, {row.prcc_high:+.3f}]"
                if math.isfinite(row.prcc) else f"{'-':>6}  {'(a function of another)':>16}")
        lines.append(f"{i:>4}  {row.input:28s} {row.rho:+6.3f}{mark} [{row.rho_low:+.3f}, "
                     f"{row.rho_high:+.3f}]  {prcc}  {row.direction}")
    return "\n".join(lines) + "\n"


def figure(r, df, top=4):
    import matplotlib

    from . import plots  # noqa: F401 - selects the headless backend

    import matplotlib.pyplot as plt

    finite = df[np.isfinite(df["auc"])]
    k = min(top, len(finite))
    fig = plt.figure(figsize=(12, max(4.5, 0.32 * len(df) + 1.5)))
    gs = fig.add_gridspec(max(k, 1), 2, width_ratios=[1.1, 1.0])
    ax = fig.add_subplot(gs[:, 0])
    y = np.arange(len(finite))[::-1]
    colors = ["#d1495b" if s else "#7f7f7f" for s in finite["separates"]]
    for yy, a, lo, hi, col in zip(y, finite["auc"], finite["ci_low"], finite["ci_high"], colors):
        ax.errorbar([a], [yy], xerr=[[a - lo], [hi - a]], fmt="none", ecolor=col, capsize=3)
    ax.scatter(finite["auc"], y, c=colors, zorder=3)
    ax.axvline(0.5, color="k", linewidth=1.0, linestyle="--")
    ax.set_yticks(y)
    ax.set_yticklabels([f"{a} [{u}]" if u else a for a, u in zip(finite["input"], finite["units"])],
                       fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_xlabel(f"AUC, P(converged run's value > failed run's), {df.attrs['confidence']:.0%} "
                  "DeLong CI", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("inputs ranked by |AUC − 0.5| (red: CI excludes 0.5)", fontsize=9)
    for i in range(k):
        row = finite.iloc[i]
        b = df.attrs["binned"][row["input"]]
        a2 = fig.add_subplot(gs[i, 1])
        a2.fill_between(b["x_mid"], b["ci_low"], b["ci_high"], color="#7fa7d9", alpha=0.45,
                        linewidth=0)
        a2.plot(b["x_mid"], b["p"], "o-", color="#1f4e8c", markersize=3)
        a2.set_ylim(-0.03, 1.05)
        a2.set_ylabel("P(conv.)", fontsize=8)
        a2.set_xlabel(f"{row['label']}" + (f" [{row['units']}]" if row["units"] else ""),
                      fontsize=8)
        a2.tick_params(labelsize=7)
        a2.grid(alpha=0.3)
    if k == 0:
        ax.text(0.5, 0.5, "no input separates: one outcome class only", ha="center",
                transform=ax.transAxes, color="0.4")
    from .plots import title

    fig.suptitle(f"{title(r)}\nsensitivity: {df.attrs['n_converged']} converged, "
                 f"{df.attrs['n_failed']} failed", fontsize=9)
    fig.tight_layout()
    del matplotlib
    return fig


def main(argv=None):
    from . import output

    ap = argparse.ArgumentParser(prog="basin sensitivity",
                                 description="Rank the sampled inputs by how well they separate "
                                 "converged from failed runs (AUC with CI, binned P(converged)).")
    ap.add_argument("file", metavar="FILE.h5", help="results file or .partial journal")
    ap.add_argument("--json", action="store_true", help="JSON on stdout")
    ap.add_argument("--plot", metavar="FILE", help="write the figure (.svg, .pdf or .png)")
    ap.add_argument("--overwrite", action="store_true", help="let --plot replace an existing file")
    ap.add_argument("--bins", type=int, default=10, help="quantile bins per input (default 10)")
    ap.add_argument("--confidence", type=float, default=0.95, help="CI level (default 0.95)")
    ap.add_argument("--metric", metavar="NAME", choices=sorted(METRICS),
                    help="rank the inputs by their rank correlation with this continuous "
                    "metric instead of the AUC between converged and failed runs")
    # `basin sensitivity` claims the figure's file itself and passes its temporary's descriptor.
    ap.add_argument("--plot-fd", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    return output.run_command("basin sensitivity", _run, args, args.plot or args.file)


def _run(args):
    from . import output
    from .results import InvalidResults, open as open_results, require_runs

    if args.bins < 1 or not 0.0 < args.confidence < 1.0:
        sys.stderr.write("basin sensitivity: --bins must be >= 1 and --confidence in (0, 1)\n")
        return 2
    if args.plot:
        from .plots import plot_format

        try:
            fmt = plot_format(args.plot)
        except ValueError as e:
            sys.stderr.write(f"basin sensitivity: error: {e}\n")
            return 2
        if args.plot_fd is None:  # on its own: the figure's file is checked before the work
            output.release(args.plot, output.claim(args.plot, overwrite=args.overwrite,
                                                   inputs=(args.file,), what="figure",
                                                   option="--plot"))
    try:
        r = open_results(args.file)
        require_runs(r)
    except InvalidResults as e:
        sys.stderr.write(f"basin sensitivity: error: {e}\n")
        return 2
    except ImportError as e:
        sys.stderr.write(f"basin sensitivity: error: {e}\n")
        return 3
    if args.metric:
        if args.plot:
            sys.stderr.write("basin sensitivity: error: --plot is not drawn for --metric\n")
            return 2
        try:
            df = analyse_metric(r, args.metric, args.confidence)
        except InvalidResults as e:
            sys.stderr.write(f"basin sensitivity: error: {e} (the metric {args.metric} is not "
                             "stored in this file)\n")
            return 2
        sys.stdout.write(metric_to_json(r, df) if args.json else metric_to_text(r, df))
        return 0
    df = analyse(r, args.bins, args.confidence)
    if args.plot:
        from .plots import save

        fig = figure(r, df)
        if args.plot_fd is not None:
            output.write_fd(args.plot_fd, lambda fh: save(fig, fh, format=fmt), binary=True)
        else:
            save(fig, args.plot, overwrite=args.overwrite, inputs=(args.file,))
    sys.stdout.write(to_json(r, df) if args.json else to_text(r, df))
    return 0


if __name__ == "__main__":
    sys.exit(main())
