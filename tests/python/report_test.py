"""`basin report` (docs/PYTHON.md#report): the HTML of a sweep study with requirements is one
self-contained file (no external references) with every section; rendered in headless
Chromium, every embedded image loads and every interactive figure draws without a script
error (pysupport.render: a script injected into a copy of the page); PNG and SVG embeddings
both, and --static; the requirements verdict equals `basin check`;
exit 2 for a missing file and 3 when no usable Python is found; a `.partial` journal reports
its samples and says it is unfinished. Without chromium the rendering is not checked and the
test exits 77 (skipped) after the other checks.

Usage (ctest passes both): report_test.py BASIN_EXE SCRATCH_DIR"""

import json
import os
import re
import subprocess

from pysupport import check, finish, render, run, self_contained, setup, skip

exe, scratch, src = setup()

def figures_load(path):
    """(ok, what) for a page: every image loaded and every plotly figure drawn in headless
    Chromium, without a script error; None without chromium."""
    res = render(path)
    if res is None:
        return None
    if "failed" in res:
        return False, res["failed"]
    (li, ti), (dp, tp) = res["images"], res["plots"]
    ok = li == ti and dp == tp and not res["errors"] and ti + tp > 0
    return ok, f"images {li}/{ti}, plots {dp}/{tp}, errors {res['errors'][:3]}"


study = os.path.join(src, "tests", "data", "studies", "tiny.toml")
h5 = os.path.join(scratch, "tiny.h5")
p = run([exe, "run", study, "-o", h5, "--quiet", "--samples", "60"])
check(p.returncode == 0, f"basin run ({p.returncode}) {p.stderr}")

out = os.path.join(scratch, "report.html")
p = run([exe, "report", h5, "-o", out])
check(p.returncode == 0 and os.path.isfile(out), f"basin report exits 0 ({p.returncode}) {p.stderr}")
html = open(out, encoding="utf-8").read()
for section in ("Study", "Outcomes", "Sweep over control.K_rel", "Basin maps", "Attractor census",
                "Pointing, torque and saturation", "Settling time", "Requirements",
                "What drives failure", "Provenance"):
    check(f"<h2>{section}</h2>" in html, f"section {section}")
check(not self_contained(html), f"self-contained: no external reference {self_contained(html)[:3]}")
n_img = html.count("<img ")
n_plot = html.count('class="plotly-graph-div"')
check(n_img + n_plot >= 12, f"figures embedded ({n_img} images, {n_plot} interactive)")
check("Wilson CI" in html and "Clopper" in html, "outcomes with intervals")
check("p_converged_min = 0.1" in html, "the config as run is shown")
import basin  # noqa: E402
check(basin.open(h5).engine_version in html, "engine version in the provenance")
# The verdict is basin check's.
chk = run([exe, "check", h5, "--json"])
verdict = json.loads(chk.stdout)["pass"]
check(("all requirements met" in html) == verdict, f"verdict matches basin check ({verdict})")

res = figures_load(out)
if res is not None:
    check(res[0], f"Chromium draws every figure of the report: {res[1]}")

# SVG embedding renders as well.
out_svg = os.path.join(scratch, "report_svg.html")
p = run([exe, "report", h5, "-o", out_svg, "--format", "svg", "--static"])
svg = open(out_svg).read() if os.path.isfile(out_svg) else ""
check(p.returncode == 0 and "data:image/svg+xml;base64," in svg, f"--format svg ({p.stderr})")
check("plotly-graph-div" not in svg and "Static figures (SVG" in svg, "--static: no plotly figure")
if res is not None:
    res2 = figures_load(out_svg)
    check(res2[0], f"Chromium loads every SVG figure: {res2[1]}")

# Errors.
p = run([exe, "report", os.path.join(scratch, "nope.h5")])
check(p.returncode == 2 and "nope.h5" in p.stderr, f"missing file: exit 2 ({p.returncode})")
p = run([exe, "report", h5, "-o", out, "--overwrite"],
        env=dict(os.environ, BASIN_PYTHON="/bin/false"))
check(p.returncode == 3 and "no usable Python" in p.stderr, f"unusable BASIN_PYTHON: exit 3 ({p.returncode}) {p.stderr}")
junk = os.path.join(scratch, "junk.h5")
with open(junk, "w") as fh:
    fh.write("junk")
p = run([exe, "report", junk])
check(p.returncode == 2 and "junk.h5" in p.stderr, f"not a results file: exit 2 ({p.returncode})")

# The journal of an interrupted study: its samples, and the page says it is unfinished.
import signal  # noqa: E402
import time  # noqa: E402

kill = os.path.join(src, "tests", "data", "studies", "kill.toml")
kout = os.path.join(scratch, "kill.h5")
proc = subprocess.Popen([exe, "run", kill, "-o", kout, "--quiet"], stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL)
deadline = time.time() + 60
while time.time() < deadline and proc.poll() is None:
    if os.path.exists(kout + ".partial") and os.path.getsize(kout + ".partial") > 100_000:
        break
    time.sleep(0.05)
if proc.poll() is None:
    proc.send_signal(signal.SIGINT)
proc.wait(60)
if check(os.path.exists(kout + ".partial"), "an interrupted study leaves a journal"):
    jout = os.path.join(scratch, "journal.html")
    p = run([exe, "report", kout + ".partial", "-o", jout])
    check(p.returncode == 0 and "Unfinished study" in open(jout).read(),
          f"a journal reports as unfinished ({p.returncode}) {p.stderr}")
    if res is not None and os.path.isfile(jout):
        res3 = figures_load(jout)
        check(res3[0], f"its figures load: {res3[1]}")

# python -m basin.report, as a user of the package would call it.
out_py = os.path.join(scratch, "py.html")
p = run(["/usr/bin/python3", "-m", "basin.report", h5, "-o", out_py, "--basin", exe],
        env=dict(os.environ, PYTHONPATH=os.path.join(os.path.dirname(exe), "python")))
check(p.returncode == 0 and os.path.isfile(out_py), f"python -m basin.report ({p.returncode}) {p.stderr}")
if res is None:
    skip("no chromium on PATH, so the figures were not rendered (scripts/setup.sh installs it)")
finish()
