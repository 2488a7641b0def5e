"""`basin report` as a design review reads it (docs/PYTHON.md#report, docs/PLOTS.md), on the
non-sweep hardware study tests/data/studies/review.toml (torque limits, sampled control with a
delay, sensor noise and bias, a disturbance, requirements):

* the Study table lists every parameter that was set, read from config_resolved: ω0 and the
  eccentricity, the plant, the law's own gains only, the torque limit, period and delay, the
  sensors, the disturbance, the rule that decides the study (the window rule under noise, with
  its window and not the unused dwell), the horizon;
* one CDF per per-run metric (final-window pointing, torque, saturation, settle time), the
  settle-time requirement drawn on its CDF, and a verdict per requirement whose estimate and
  bound equal `basin check`'s;
* the command row is the command that wrote the file (root attribute command_line);
* the page is self-contained (plotly.js inlined once, nothing fetched) and in headless Chromium
  every figure draws without a script error, every point carrying its run row;
* without plotly the report falls back to static figures and says so;
* requirements in the quantile grammar ("err_n_rms_window.p99.73 <= 0.05 deg") parse with their
  units, pass and fail on the two sides of the measured bound, and are drawn; the
  order-statistic bound is the classic one (the 0.95 quantile needs 59 runs at 0.95);
* the attractor chart of 130 rest points shows the top 8, "other rest points" and the runs
  never at rest.

Exits 77 (skipped) after the other checks when chromium or plotly is missing.
Usage (ctest passes both): report_review_test.py BASIN_EXE SCRATCH_DIR"""

import json
import math
import os
import re
import shlex
import subprocess
import sys

from pysupport import check, finish, render, run, self_contained, setup, skip

exe, scratch, src = setup()

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import basin  # noqa: E402
from basin import interactive, metrics, plots, report, summary  # noqa: E402

study = os.path.join(src, "tests", "data", "studies", "review.toml")
h5 = os.path.join(scratch, "review.h5")
argv = [exe, "run", study, "-o", h5, "--quiet"]
p = run(argv)
check(p.returncode == 0, f"basin run ({p.returncode}) {p.stderr}")
r = basin.open(h5)
check(r.command_line is not None and shlex.split(r.command_line) == argv,
      f"command_line is the command that wrote the file ({r.command_line!r})")
check(r.convergence_rule == "window",
      f"the noisy study was judged by the window rule (convergence_rule {r.convergence_rule!r})")

out = os.path.join(scratch, "review.html")
p = run([exe, "report", h5, "-o", out])
check(p.returncode == 0 and os.path.isfile(out), f"basin report ({p.returncode}) {p.stderr}")
html = open(out, encoding="utf-8").read() if os.path.isfile(out) else ""


def study_rows(text):
    """The Study table as {key: value} (its first table after <h2>Study</h2>)."""
    part = text.split("<h2>Study</h2>", 1)[-1].split("</table>", 1)[0]
    rows = re.findall(r'<tr><td class="l">(.*?)</td><td class="l">(.*?)</td></tr>', part)
    return {re.sub(r"&nbsp;|<[^>]+>", "", k).strip(): v for k, v in rows}


rows = study_rows(html)
expect = {"omega0": "1 rad/s", "eccentricity": "0", "model": "rigid", "inertia": "[4, 5, 6] kg*m^2",
          "law": "full_state", "K": "13 kg*m^2", "kd": "3 N*m*s", "period": "0.05 s",
          "delay": "0.01 s", "torque_max": "uniform(low = 4, high = 8) N*m",
          "attitude_noise_deg": "0.005 deg (1σ per axis)",
          "rate_noise": "0.0001 rad/s (1σ per axis)", "torque_body": "[0.001, 0, 0] N*m",
          "rule": "window (auto: the loop is noisy or periodically forced)", "window": "10 s",
          "angle_tol_deg": "0.5 deg",
          "pointing_quantile": "0.95", "horizon t_final": "120 s", "t_settle_max": "60",
          "p_converged_min": "0.9"}
for k, v in expect.items():
    check(rows.get(k) == v, f"Study table: {k} = {v!r} (got {rows.get(k)!r})")
check("rate_bias" in rows and "normal(" in rows["rate_bias"], f"rate_bias {rows.get('rate_bias')}")
check("kp" not in rows and "dwell" not in rows,
      "only the law's gains (no kp), and the window rule's criteria (no unused dwell)")

# The same table under the instantaneous rule, and for quaternion_pd (no K), as for a file
# without the stored rule (convergence_rule None: resolved from the config).
cfg = json.loads(json.dumps(r.config))
cfg["sensor"] = {}
cfg["control"]["law"] = "quaternion_pd"
saved, r.config, r.convergence_rule = r.config, cfg, None
got = {k: v for _, items in summary.study_table(r) for k, v in items}
r.config, r.convergence_rule = saved, "window"
check(got.get("rule") == "instantaneous (auto: noise-free, unforced loop)" and "dwell" in got
      and "K" not in got and got.get("kp", "").startswith("not set: λ = K ω0² = 13"),
      f"instantaneous rule with its dwell; quaternion_pd shows kp, not K ({got})")

# Sections, the metric CDFs, requirements.
for section in ("Study", "Outcomes", "Basin maps", "Attractor census",
                "Pointing, torque and saturation", "Settling time", "Requirements", "Provenance"):
    check(f"<h2>{section}</h2>" in html, f"section {section}")
for m in ("err_n_rms_window", "err_m_rms_window", "err_n_max_window", "err_m_max_window",
          "torque_peak", "torque_rms", "saturated_fraction", "t_settle"):
    check(f"CDF of {m} over all runs" in html, f"a CDF of {m}")
check("requirement t_settle.p95 &lt;= 60 s" in html or "requirement t_settle.p95 <= 60 s" in html,
      "the settle-time requirement is drawn on its CDF")
chk = json.loads(run([exe, "check", h5, "--json"]).stdout)
settle = [v for v in chk["verdicts"] if v.get("quantile") is not None][0]
req = metrics.requirements(r.config)
check([q.text for q in req] == ["t_settle.p95 <= 60 s"], f"requirements parsed: {req}")
est, bound, ok = metrics.evaluate(req[0], metrics.values(r, "t_settle"), 0.95)
check(math.isclose(bound, settle["bound"], rel_tol=1e-12) and ok == settle["pass"]
      and math.isclose(est, settle["estimate"], rel_tol=1e-12),
      f"the per-metric estimate and bound are basin check's ({est}, {bound} vs {settle})")
verdict_part = html.split("<h2>Requirements</h2>", 1)[-1].split("<h2>", 1)[0]
check(f"{bound:.4g}" in verdict_part and ("FAIL" in verdict_part) == (not settle["pass"]),
      "the report shows the per-metric bound and verdict")

# Provenance: the real command.
prov = html.split("<h2>Provenance</h2>", 1)[-1]
m = re.search(r'<td class="l">command</td><td class="l">(.*?)</td>', prov)
import html as _html  # noqa: E402
check(m is not None and shlex.split(_html.unescape(m.group(1))) == argv,
      f"the command row is the command ({m.group(1) if m else None})")

# Self-contained, plotly.js once.
check(not self_contained(html), f"no external reference: {self_contained(html)[:3]}")
have_plotly = interactive.available()
if have_plotly:
    check(html.count("* plotly.js v") == 1, "plotly.js inlined exactly once")
    n_plot = html.count('class="plotly-graph-div"')
    check(n_plot == 9, f"9 interactive figures: 8 metric CDFs and the attitude sphere ({n_plot})")
    check("run row %{customdata[0]}" in html, "hover shows the run row")

# Chromium: every image loads, every plot draws, no script error, run indices on every point.
res = render(out)
if res is not None:
    check("failed" not in res, f"the probe reported: {res}")
    if "failed" not in res:
        check(res["images"][0] == res["images"][1] > 0, f"every image loads {res['images']}")
        check(res["plots"][0] == res["plots"][1], f"every plot draws {res['plots']}")
        check(res["indexed"] == res["plots"][1], f"every plot's points carry the run row {res}")
        check(not res["errors"], f"no script error: {res['errors'][:3]}")

    # The probe can fail: a page whose third figure's script breaks draws one plot fewer and
    # reports the error.
    broken = os.path.join(scratch, "broken.html")
    with open(broken, "w", encoding="utf-8") as fh:
        fh.write(re.sub(r'Plotly\.newPlot\((\s*"basin-plot-3")', r"Plotly.newPlotX(\1", html,
                        count=1))
    rb = render(broken)
    check("failed" not in rb and rb["plots"][0] == rb["plots"][1] - 1 and rb["errors"],
          f"a broken figure is caught ({rb})")

# Without plotly: static figures, and the page says so.
fallback = os.path.join(scratch, "fallback.html")
code = ("import sys; sys.modules['plotly'] = None\n"
        "from basin import report\n"
        f"sys.exit(report.main([{h5!r}, '-o', {fallback!r}, '--basin', {exe!r}]))")
p = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True,
                   env=dict(os.environ, PYTHONPATH=sys.path[0]))  # the package setup() chose
fb = open(fallback, encoding="utf-8").read() if os.path.isfile(fallback) else ""
check(p.returncode == 0 and "plotly is not installed" in fb and "plotly-graph-div" not in fb
      and fb.count("<img ") >= 13, f"fallback to static figures ({p.returncode}) {p.stderr[-300:]}")
if res is not None and fb:
    rf = render(fallback)
    check("failed" not in rf and rf["images"][0] == rf["images"][1] and not rf["errors"],
          f"the static report renders {rf}")

# The quantile grammar: units, both sides of the measured bound, lines on the figure.
q = metrics.parse_requirement("err_n_rms_window.p99.73 <= 0.05 deg")
check(q is not None and math.isclose(q.quantile, 0.9973) and math.isclose(q.bound_si, math.radians(0.05)),
      f"parse p99.73 in deg ({q})")
q = metrics.parse_requirement("t_settle.p95 <= 2 orbit", omega0=0.5)
check(q is not None and math.isclose(q.bound_si, 2 * 2 * math.pi / 0.5), f"orbits ({q})")
q = metrics.parse_requirement("torque_peak.max <= 50 mN*m")
check(q is not None and math.isclose(q.bound_si, 0.05) and q.quantile is None, f"mN*m ({q})")
for bad in ("err_n_rms_window.p99.73 <= 3 s", "err_n_rms_window.p100 <= 1 deg",
            "err_n_rms_window <= 1 deg", "torque_peak.max <= 1 furlong"):
    check(metrics.parse_requirement(bad) is None, f"refused: {bad}")
x = metrics.values(r, "err_n_rms_window")
upper = metrics.quantile_upper_bound(x, 0.95, 0.95)
check(upper == np.max(x), "60 runs: the 0.95 bound at 0.95 confidence is the largest (59 rule)")
check(metrics.quantile_upper_bound(x[:58], 0.95, 0.95) == math.inf, "58 runs: no bound")
above = metrics.parse_requirement(f"err_n_rms_window.p95 <= {math.degrees(upper) * 1.001} deg")
below = metrics.parse_requirement(f"err_n_rms_window.p95 <= {math.degrees(upper) * 0.999} deg")
check(metrics.evaluate(above, x, 0.95)[2] is True and metrics.evaluate(below, x, 0.95)[2] is False,
      "passes just above the bound, fails just below")
cfg = json.loads(json.dumps(r.config))
cfg["requirements"]["metrics"] = [above.text, "torque_peak.max <= 50 mN*m"]
r.config = cfg
reqs = metrics.requirements(r.config)
check([q.text for q in reqs] == ["t_settle.p95 <= 60 s", above.text, "torque_peak.max <= 50 mN*m"],
      f"the grammar's strings are read from [requirements] ({[q.text for q in reqs]})")
page = report.build(r, "png", None, static=True)
table = page.split("<h2>Requirements</h2>", 1)[-1].split("<h2>", 1)[0]


def verdict_of(text):
    """The verdict cell of a requirement's row in the per-metric table."""
    row = re.search(re.escape(_html.escape(text, quote=False)) + r"</td>(?:(?!<tr>).)*?"
                    r'class="(pass|fail)"', table)
    return row.group(1) if row else None


check(verdict_of(above.text) == "pass" and verdict_of("torque_peak.max <= 50 mN*m") == "fail",
      "the per-metric table gives each its verdict (torque_peak over 50 mN*m fails)")
err = metrics.BY_NAME["err_n_rms_window"]
fig = plots.metric_cdf(r, err, [above])
xs = [ln.get_xdata()[0] for ln in fig.axes[0].lines if ln.get_linestyle() == "--"]
check(len(xs) == 1 and math.isclose(xs[0], math.degrees(upper) * 1.001),
      f"the static CDF draws the bound at {math.degrees(upper) * 1.001} deg ({xs})")
plots.plt.close(fig)
if have_plotly:
    f2 = interactive.metric_cdf(r, err, [above])
    lines = [(sh.x0, sh.y0) for sh in f2.layout.shapes]
    check(any(math.isclose(x0, math.degrees(upper) * 1.001) for x0, _ in lines)
          and any(math.isclose(y0, 0.95) for _, y0 in lines if y0 is not None),
          f"the interactive CDF draws the bound and the quantile ({lines})")
r.config = saved

# The attractor census of 130 rest points: the top 8 (the target always among them, even when
# few runs reach it), the other 122 pooled, and the runs never at rest; 300 runs.
r.samples = pd.concat([r.samples] * 5, ignore_index=True)
outcome = np.zeros(len(r.samples), dtype=np.int8)
outcome[:50] = 2  # 50 runs never at rest
r._fields["outcome"] = outcome
counts = np.array([3] * 60 + [1] * 70)  # 60 rest points of 3 runs, 70 of 1 (the target one)
target = np.arange(130) == 129
at = pd.DataFrame({"sweep_index": 0, "count": counts, "fraction": counts / 300.0,
                   "ci_low": 0.0, "ci_high": 1.0, "is_target": target, "equilibrium": -1,
                   "outcome": np.where(target, 0, 1)})
r.attractors = at
bars = plots.attractor_bars(r, 0)
labels = [b[0] for b in bars]
check(len(bars) == plots.MAX_ATTRACTOR_BARS + 2, f"top 8 + other + not at rest ({len(bars)})")
check(sum(1 for b in bars if b[4] == plots.COLOR_TARGET) == 1, "the target keeps its bar")
check(labels[-2] == "other rest points\n(122 more)" and labels[-1].startswith("not at rest"),
      f"labels {labels[-2:]}")
check(math.isclose(bars[-2][1], (53 * 3 + 69) / 300.0) and math.isclose(bars[-1][1], 50 / 300.0),
      f"pooled fractions {bars[-2][1]}, {bars[-1][1]}")
check(math.isclose(sum(b[1] for b in bars), 1.0), f"the bars add up to 1 ({sum(b[1] for b in bars)})")
fig = plots.attractors(r)
n_bars = len(fig.axes[0].patches)
check(n_bars == plots.MAX_ATTRACTOR_BARS + 2, f"the chart draws 10 bars ({n_bars})")
plots.plt.close(fig)

if res is None:
    skip("no chromium on PATH, so the figures were not rendered (scripts/setup.sh installs it)")
if not have_plotly:
    skip("no plotly (python3-plotly), so the interactive figures were not checked")
finish()
