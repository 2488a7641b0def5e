"""The study report: one self-contained HTML file (`basin report FILE.h5 -o report.html`,
`python -m basin.report`), which can be mailed or archived alone. Figures are interactive
(basin.interactive: plotly, plotly.js inlined once, each point a run with its row for `basin
replay`) when plotly is installed, else static matplotlib images embedded as data: URIs (PNG
or SVG), and the page says which. Sections: study (every parameter the resolved config sets,
basin.summary), outcomes with CIs, sweep (curve with CI band and thresholds, per-row metrics),
basin maps and the attitude sphere, the attractor census (top rest points and the rest
pooled) and equilibria, the CDFs of the per-run metrics (final-window pointing, torque,
saturation) and of the settle time with the requirement lines (basin.metrics), the
requirements verdict (`basin check --json` of the basin executable, and per metric), what
drives failure (basin.sensitivity), provenance (engine version, creation time, the command
that wrote the file, the config as run and resolved)."""

import argparse
import base64
import html
import io
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np

from . import interactive as _interactive
from . import metrics as _metrics_mod
from . import output, plots
from . import sensitivity as _sens
from . import summary as _summary
from .results import InvalidResults, open as open_results, require_runs

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.8em}table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}th{background:#f3f3f3}
td.l,th.l{text-align:left}figure{margin:1em 0}figure img{max-width:100%;height:auto;
border:1px solid #eee}figcaption{font-size:.85em;color:#555}pre{background:#f7f7f7;
padding:.8em;overflow-x:auto;font-size:.8em;max-height:30em}.pass{color:#1a7f37;font-weight:600}
.fail{color:#c62828;font-weight:600}.note{background:#fff8e1;border-left:4px solid #f0b400;
padding:.5em .8em}
"""


def _e(x):
    return html.escape(str(x))


def _f(x, spec=".4g"):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return _e(x)
    return "–" if not math.isfinite(x) else format(x, spec)


def embed(fig, fmt="png"):
    """A Figure as an <img> with a data: URI (PNG at 110 dpi or SVG); closes the figure."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110, bbox_inches="tight")  # nothing cut off
    plots.plt.close(fig)
    mime = "image/svg+xml" if fmt == "svg" else "image/png"
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:{mime};base64,{data}">'


def _figure(fig, caption, fmt):
    return f"<figure>{embed(fig, fmt)}<figcaption>{_e(caption)}</figcaption></figure>"


def _table(headers, rows, left=1):
    h = "".join(f'<th class="{"l" if i < left else ""}">{_e(c)}</th>' for i, c in enumerate(headers))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>'
                                    for i, c in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def find_basin():
    """The basin executable for `basin check`: BASIN_EXE, else `basin` on PATH; None if none."""
    exe = os.environ.get("BASIN_EXE")
    if exe and os.access(exe, os.X_OK):
        return exe
    return shutil.which("basin")


def requirements_verdict(r, basin_exe):
    """(html) the verdict of `basin check --json` on the file, or why there is none."""
    req = (r.config or {}).get("requirements")
    if not req:
        return "<p>The study states no <code>[requirements]</code>.</p>"
    if r.partial:
        return "<p class=note>Not evaluated: an unfinished study (journal) is no evidence.</p>"
    if not basin_exe:
        return ("<p class=note>Not evaluated: no basin executable found (set BASIN_EXE or put "
                "basin on PATH; <code>basin report</code> passes its own).</p>")
    try:
        p = subprocess.run([basin_exe, "check", r.path, "--json"], capture_output=True,
                           text=True, timeout=600)
        rep = json.loads(p.stdout)
    except (OSError, subprocess.SubprocessError, ValueError) as e:
        return f"<p class=note>Not evaluated: <code>basin check</code> failed ({_e(e)}).</p>"
    rows = []
    for v in rep.get("verdicts", []):
        ok = v.get("pass")
        rows.append([
            _e(v.get("requirement")),
            "" if v.get("sweep_value") is None else _f(v["sweep_value"], "g"),
            _e(v.get("n")), _e(v.get("converged")), _f(v.get("required")),
            "" if v.get("quantile") is None else _f(v["quantile"], "g"),
            _f(v.get("estimate")), _f(v.get("bound")),
            f'<span class="{"pass" if ok else "fail"}">{"pass" if ok else "FAIL"}</span>'])
    verdict = rep.get("pass")
    head = (f'<p>Verdict at {_f(rep.get("confidence"), "g")} confidence: '
            f'<span class="{"pass" if verdict else "fail"}">'
            f'{"all requirements met" if verdict else "NOT all requirements demonstrated"}'
            "</span> (<code>basin check</code>: one-sided Clopper–Pearson bound for "
            "P(converged), order-statistic bound for the settle-time quantile).</p>")
    return head + _table(["requirement", "sweep value", "n", "converged", "required", "quantile",
                          "estimate", "bound", "verdict"], rows)


class Figures:
    """How the report draws: interactive plotly figures when plotly is there and not refused
    (`static`), else matplotlib images embedded as `fmt` (png or svg). `note` says which."""

    def __init__(self, fmt="png", static=False):
        self.fmt = fmt
        self.interactive = not static and _interactive.available()
        self.count = 0
        if self.interactive:
            self.note = (f"Interactive figures (plotly {_interactive.version()}, plotly.js inlined "
                         "once in this page): hover a point for its run row, which "
                         "<code>basin replay FILE ROW</code> re-runs; drag to zoom, double-click "
                         "to reset.")
        elif static:
            self.note = f"Static figures ({fmt.upper()}, matplotlib), as asked (--static)."
        else:
            self.note = (f"Static figures ({fmt.upper()}, matplotlib): plotly is not installed, "
                         "so the figures are not interactive and carry no run index (Debian: "
                         "<code>apt-get install python3-plotly</code>).")

    def head(self):
        return _interactive.script() if self.interactive else ""

    def static(self, fig, caption):
        return _figure(fig, caption, self.fmt)

    def either(self, make_interactive, make_static, caption):
        """An interactive figure when possible, else the static one."""
        if not self.interactive:
            return _figure(make_static(), caption, self.fmt)
        self.count += 1
        body = _interactive.div(make_interactive(), f"basin-plot-{self.count}")
        return f"<figure>{body}<figcaption>{_e(caption)}</figcaption></figure>"


def _header(r):
    out = [f"<h1>basin report: {_e(r.name)}</h1>", f"<p>{_e(os.path.abspath(r.path))}</p>"]
    if r.partial:
        out.append(f"<p class=note>Unfinished study: this is the journal of a running or "
                   f"interrupted study, {r.n_rows} of {r.n_total} runs; tables and the "
                   f"requirements verdict exist only in the complete file. {_e(r.notice)}</p>")
    elif not r.complete:
        out.append("<p class=note>The file is marked incomplete (complete = 0): do not trust "
                   "it.</p>")
    return out


def _study(r):
    out = ["<h2>Study</h2>"]
    if not r.config_resolved_text:
        out.append("<p class=note>The file has no resolved config (written before results "
                   "format 3): the table shows the config as written, without its defaults.</p>")
    rows = []
    for group, items in _summary.study_table(r):
        rows.append([f"<b>{_e(group)}</b>", ""])
        rows += [[f"&nbsp;&nbsp;{_e(k)}", _e(v)] for k, v in items]
    out.append(_table(["parameter", "value (as run: config_resolved)"], rows, left=2))
    for w in r.warnings:
        out.append(f"<p class=note>basin validate warned: {_e(w)}</p>")
    if r.forced_orbit is not None and len(r.forced_orbit):
        rows = []
        for _, row in r.forced_orbit.iterrows():
            ok = bool(row.get("converged", 0))
            rows.append([_e(int(row["sweep_index"])), _f(row["period"], "g"),
                         _f(math.degrees(row["err_n_max"]), ".4g") if ok else "not found",
                         _f(math.degrees(row["err_m_max"]), ".4g") if ok else "",
                         _f(row["multiplier_max"], ".4f") if ok else ""])
        out.append("<h3>Forced periodic orbit (the target's reference motion)</h3>")
        out.append(_table(["sweep row", "period [s]", "err_n max [deg]", "err_m max [deg]",
                           "largest |Floquet multiplier|"], rows))
    return out


def _outcomes(r):
    out = ["<h2>Outcomes</h2>"]
    conf = r.confidence
    rows = []
    for name, row in r.summary.iterrows():
        rows.append([_e(name), _e(int(row["count"])), _f(row["fraction"], ".4f"),
                     f"[{_f(row['ci_low'], '.4f')}, {_f(row['ci_high'], '.4f')}]"])
    out.append(_table(["outcome", "runs", "fraction", f"{conf:.0%} Wilson CI"], rows))
    sa = r.summary_attrs
    if "cp_low" in sa:
        out.append(f"<p>P(converged) = {_f(sa.get('p_converged'), '.4f')}; Clopper–Pearson "
                   f"[{_f(sa['cp_low'], '.4f')}, {_f(sa['cp_high'], '.4f')}]; settle time p50 / "
                   f"p95 / max = {_f(sa.get('t_settle_p50'))} / {_f(sa.get('t_settle_p95'))} / "
                   f"{_f(sa.get('t_settle_max'))} {_e(sa.get('t_settle_units', 's'))}"
                   + (" (all sweep rows pooled; per row below)" if r.sweep is not None else "")
                   + ".</p>")
    return out


def _sweep(r, figs):
    if r.sweep is None or "p_converged" not in r.sweep:
        return []
    conf = r.confidence
    made = dict(plots.figures(r))
    out = [f"<h2>Sweep over {_e(r.sweep_parameter)}</h2>",
           figs.static(made["sweep"](r), "P(converged) per swept value with its CI band and "
                       "the thresholds that apply (seed's bounds, critical period).")]
    rows = []
    for _, row in r.sweep.iterrows():
        rows.append([_f(row["value"], "g"), _e(int(row["n"])), _f(row["p_converged"], ".4f"),
                     f"[{_f(row['ci_low'], '.4f')}, {_f(row['ci_high'], '.4f')}]",
                     _f(row.get("t_settle_p50", float("nan"))),
                     _f(row.get("t_settle_p95", float("nan")))])
    out.append(_table(["value", "n", "P(converged)", f"{conf:.0%} Wilson CI",
                       "t_settle p50", "t_settle p95"], rows))
    if "sweep_metrics" in made:
        out.append(figs.static(made["sweep_metrics"](r), "Per swept value: settling time, "
                               "final-window pointing, time at actuator limits."))
    return out


def _maps(r, figs):
    out = ["<h2>Basin maps</h2>"]
    for name in sorted(r.basin_maps):
        out.append(figs.static(plots.basin_map(r, name), f"basin map {name}: P(converged) over "
                               "initial conditions" + (", per sweep row" if r.sweep is not None
                                                       else "")))
    caption = "Initial pointing direction of n in the orbital frame, coloured by outcome."
    if r.sweep is None:
        out.append(figs.either(lambda: _interactive.attitude_sphere(r),
                               lambda: plots.attitude_sphere(r), caption))
    else:
        out.append(figs.static(plots.attitude_sphere(r), caption + " One panel per sweep row."))
    return out


def _census(r, figs):
    if r.partial:
        return []
    out = ["<h2>Attractor census</h2>",
           figs.static(plots.attractors(r), f"Where runs came to rest, per sweep row: the "
                       f"{plots.MAX_ATTRACTOR_BARS} most populated rest points, the others "
                       "pooled, and the runs never at rest.")]
    eq = r.equilibria
    if eq is not None and len(eq):
        rows = []
        col = lambda k, i: eq[k].iloc[i] if k in eq else 0  # noqa: E731
        for i in range(min(len(eq), 24)):
            rows.append([_e(i), _e(int(col("sweep_index", i))),
                         "(" + ", ".join(_f(col(f"alpha_{a}", i), ".3f") for a in "xyz") + ")",
                         "(" + ", ".join(_f(col(f"beta_{a}", i), ".3f") for a in "xyz") + ")",
                         _f(col("U", i)), _e(int(col("morse_index", i))),
                         _e(int(col("n_unstable", i))), "yes" if col("is_target", i) else ""])
        out.append(_table(["#", "sweep row", "alpha", "beta", "U", "Morse index",
                           "unstable", "target"], rows, left=4))
        if len(eq) > 24:
            out.append(f"<p>{len(eq) - 24} more rows in /equilibria.</p>")
    return out


def _metric_figure(r, figs, m, reqs):
    mine = [q for q in reqs if q.metric == m.name]
    caption = (f"{m.label}: fraction of all runs at or below x, per sweep row"
               + (", with the requirement (dashed: bound, dotted: quantile)" if mine else "")
               + (". A run that did not converge never settles, so the curve ends at "
                  "P(converged)." if m.settle else "."))
    return figs.either(lambda: _interactive.metric_cdf(r, m, mine),
                       lambda: plots.metric_cdf(r, m, mine), caption)


def _metrics(r, figs, reqs):
    ms = _metrics_mod.available(r)
    out = ["<h2>Pointing, torque and saturation</h2>",
           "<p>Per-run metrics over all runs (the final window is the last "
           "<code>convergence.window</code> of each run; docs/RESULTS.md).</p>",
           _distribution_table(r, ms)]
    for m in ms:
        if not m.settle:
            out.append(_metric_figure(r, figs, m, reqs))
    out.append("<h2>Settling time</h2>")
    settle = _metrics_mod.BY_NAME["t_settle"]
    if any(m.name == "t_settle" for m in ms):
        out.append(_metric_figure(r, figs, settle, reqs))
    return out


QUANTILES = (("mean", None), ("p50", 0.5), ("p95", 0.95), ("p99", 0.99), ("p99.73", 0.9973),
             ("max", 1.0))


def _distribution_table(r, ms):
    """mean, p50, p95, p99, p99.73, max of each metric over the runs that have a value (type 7
    quantiles, as `basin inspect`)."""
    rows = []
    for m in ms:
        v = _metrics_mod.values(r, m.name)
        v = v[np.isfinite(v)] * m.scale
        cells = [f"<code>{_e(m.name)}</code>", _e(m.unit), _e(v.size)]
        for name, q in QUANTILES:
            if not v.size:
                cells.append("–")
            elif q is None:
                cells.append(_f(np.mean(v)))
            else:
                cells.append(_f(_metrics_mod.quantile(v, q)))
        rows.append(cells)
    return _table(["metric", "unit", "runs with a value"] + [n for n, _ in QUANTILES], rows)


def _requirements(r, reqs, basin_exe):
    out = ["<h2>Requirements</h2>", requirements_verdict(r, basin_exe)]
    if not reqs:
        return out
    conf = float((r.config or {}).get("requirements", {}).get("confidence", 0.95))
    rows = []
    for q in reqs:
        m = _metrics_mod.BY_NAME.get(q.metric)
        x = _metrics_mod.values(r, q.metric)
        if x is None or m is None:
            rows.append([_e(q.text), "", "", "", "", "metric not in the file"])
            continue
        est, bound, ok = _metrics_mod.evaluate(q, x, conf)
        verdict = ("–" if ok is None else
                   f'<span class="{"pass" if ok else "fail"}">{"pass" if ok else "FAIL"}</span>')
        rows.append([_e(q.text), _e(x.size), _f(est * m.scale), _f(bound * m.scale),
                     _e(m.unit), verdict])
    out.append(f"<p>Per metric, all sweep rows pooled: the sample statistic and, for a "
               f"quantile, its one-sided order-statistic bound at {conf:g} confidence "
               "(distribution-free; a run without a value counts as above every bound). "
               "<code>basin check</code> above decides the study.</p>")
    out.append(_table(["requirement", "runs", "estimate", f"{conf:g} bound", "unit",
                       "verdict"], rows))
    return out


def _drivers(r, figs):
    out = ["<h2>What drives failure</h2>"]
    df = _sens.analyse(r)
    conf = r.confidence
    if len(df) and df.attrs["n_converged"] and df.attrs["n_failed"]:
        out.append(figs.static(_sens.figure(r, df), "AUC of each sampled input between "
                               "converged and failed runs (DeLong CI) and P(converged) along the "
                               "strongest."))
        rows = [[_e(row.input), _f(row.auc, ".3f"),
                 f"[{_f(row.ci_low, '.3f')}, {_f(row.ci_high, '.3f')}]",
                 "yes" if row.separates else "", _e(row.direction)]
                for row in df.head(12).itertuples()]
        out.append(_table(["input", "AUC", f"{conf:.0%} CI", "separates", "direction"], rows))
    else:
        out.append("<p>Every run has the same outcome class; no input separates them.</p>")
    return out


def _provenance(r, figs):
    if r.command_line:
        command = r.command_line
    elif r.partial:
        command = "not recorded in a journal (the complete file records it)"
    else:
        command = "not recorded (a file written before basin recorded its command line)"
    prov = [("engine version", r.engine_version), ("results format", r.format_version),
            ("created (UTC)", r.created_utc), ("seed", r.seed),
            ("command-line overrides", r.overrides or "none recorded"),
            ("command", command),
            ("report by", f"basin Python package, {sys.executable}")]
    out = ["<h2>Provenance</h2>",
           _table(["", ""], [[_e(k), _e(v)] for k, v in prov], left=2),
           f"<p>{figs.note}</p>",
           "<h3>Config as run</h3><pre>" + _e(r.config_text) + "</pre>"]
    if r.config_resolved_text:
        out.append("<h3>Resolved config (every default written out)</h3><pre>"
                   + _e(r.config_resolved_text) + "</pre>")
    return out


def build(r, fmt="png", basin_exe=None, static=False):
    """The report of Results r as an HTML string: interactive figures (plotly) unless `static`
    or plotly is missing, else matplotlib images as fmt (png or svg)."""
    figs = Figures(fmt, static)
    reqs = _metrics_mod.requirements(r.config)
    body = _header(r) + [f"<p class=figs>{figs.note}</p>"]
    body += _study(r) + _outcomes(r) + _sweep(r, figs) + _maps(r, figs) + _census(r, figs)
    body += _metrics(r, figs, reqs) + _requirements(r, reqs, basin_exe) + _drivers(r, figs)
    body += _provenance(r, figs)
    head = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
            f"<title>basin report: {_e(r.name)}</title><style>{CSS}</style>",
            figs.head() if figs.count else "", "</head><body>"]
    return "\n".join(head + body + ["</body></html>\n"])


def write(r, path, fmt="png", basin_exe=None, overwrite=True, static=False):
    """Writes the report of r (a Results or a path) to path through basin.output (a temporary
    beside it, renamed into place when whole; never through a link, never onto r's file or a
    non-regular file); returns path. overwrite=False refuses an existing file."""
    if not hasattr(r, "samples"):
        r = open_results(r)
    text = build(r, fmt, basin_exe if basin_exe is not None else find_basin(), static)
    return output.write(path, lambda fh: fh.write(text), overwrite=overwrite, inputs=(r.path,),
                        what="HTML report")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="basin report",
                                 description="Write a self-contained HTML report of a results "
                                 "file (figures embedded).")
    ap.add_argument("file", metavar="FILE.h5", help="results file (or a .partial journal)")
    ap.add_argument("-o", "--output", metavar="report.html",
                    help="output file (default: FILE with the suffix .html)")
    ap.add_argument("--format", choices=["png", "svg"], default="png",
                    help="how static figures are embedded (default png)")
    ap.add_argument("--static", action="store_true", help="static figures only (matplotlib), "
                    "even when plotly is installed")
    ap.add_argument("--basin", metavar="EXE", help="basin executable for the requirements "
                    "verdict (default: BASIN_EXE, else basin on PATH)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    # `basin report` claims the output itself and passes its temporary's descriptor.
    ap.add_argument("--output-fd", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    return output.run_command("basin report", _run, args, args.output or args.file)


def _run(args):
    out = args.output or (os.path.splitext(args.file)[0] + ".html")
    if args.output_fd is None:  # on its own: the output is checked before the work
        output.release(out, output.claim(out, overwrite=args.overwrite, inputs=(args.file,),
                                         what="HTML report"))
    try:
        r = open_results(args.file)
        require_runs(r)
    except InvalidResults as e:
        sys.stderr.write(f"basin report: error: {e}\n")
        return 2
    except ImportError as e:
        sys.stderr.write(f"basin report: error: {e}\n")
        return 3
    text = build(r, args.format, args.basin or find_basin(), args.static)
    if args.output_fd is not None:
        output.write_fd(args.output_fd, lambda fh: fh.write(text))
        return 0
    output.write(out, lambda fh: fh.write(text), overwrite=args.overwrite, inputs=(args.file,),
                 what="HTML report")
    print(out)
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
