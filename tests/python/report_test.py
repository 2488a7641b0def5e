"""`basin report` (docs/PYTHON.md#report): the HTML of a sweep study with requirements is one
self-contained file (no external references) with every section; rendered in headless
Chromium, every embedded figure loads (naturalWidth > 0, checked by a script injected into a
copy of the page); PNG and SVG embeddings both; the requirements verdict equals `basin check`;
exit 2 for a missing file and 3 when no usable Python is found; a `.partial` journal reports
its samples and says it is unfinished.

Usage (ctest passes both): report_test.py BASIN_EXE SCRATCH_DIR"""

import json
import os
import re
import shutil
import subprocess

from pysupport import check, finish, run, setup

exe, scratch, src = setup()

PROBE = """<script>
window.addEventListener('load', function () {
  var im = Array.prototype.slice.call(document.images);
  var ok = im.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var d = document.createElement('div');
  d.id = 'probe';
  d.setAttribute('data-loaded', ok + '/' + im.length);
  document.body.appendChild(d);
});
</script>"""


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


def render(html_path):
    """(loaded, total) images in headless Chromium, or None when it cannot run."""
    probe = html_path + ".probe.html"
    with open(html_path, encoding="utf-8") as fh:
        text = fh.read()
    with open(probe, "w", encoding="utf-8") as fh:
        fh.write(text.replace("</body>", PROBE + "</body>"))
    browser = chromium()
    if browser is None:
        return None
    p = subprocess.run([browser, "--headless", "--disable-gpu", "--no-sandbox",
                        "--virtual-time-budget=10000", "--dump-dom", "file://" + probe],
                       capture_output=True, text=True, timeout=180)
    m = re.search(r'id="probe" data-loaded="(\d+)/(\d+)"', p.stdout)
    return (int(m.group(1)), int(m.group(2))) if m else (0, -1)


study = os.path.join(src, "tests", "data", "studies", "tiny.toml")
h5 = os.path.join(scratch, "tiny.h5")
p = run([exe, "run", study, "-o", h5, "--quiet", "--samples", "60"])
check(p.returncode == 0, f"basin run ({p.returncode}) {p.stderr}")

out = os.path.join(scratch, "report.html")
p = run([exe, "report", h5, "-o", out])
check(p.returncode == 0 and os.path.isfile(out), f"basin report exits 0 ({p.returncode}) {p.stderr}")
html = open(out, encoding="utf-8").read()
for section in ("Study", "Outcomes", "Sweep over control.K_rel", "Basin maps", "Attractor census",
                "Settling time", "Requirements", "What drives failure", "Provenance"):
    check(f"<h2>{section}</h2>" in html, f"section {section}")
check(not re.search(r'(src|href)="(?!data:)', html), "self-contained: no external src/href")
n_img = html.count("<img ")
check(n_img >= 10, f"figures embedded ({n_img})")
check("Wilson CI" in html and "Clopper" in html, "outcomes with intervals")
check("p_converged_min = 0.1" in html, "the config as run is shown")
import basin  # noqa: E402
check(basin.open(h5).engine_version in html, "engine version in the provenance")
# The verdict is basin check's.
chk = run([exe, "check", h5, "--json"])
verdict = json.loads(chk.stdout)["pass"]
check(("all requirements met" in html) == verdict, f"verdict matches basin check ({verdict})")

res = render(out)
if res is None:
    print("note: no chromium on PATH; the rendering check is skipped (scripts/setup.sh installs it)")
    check(False, "chromium is installed (scripts/setup.sh)")
else:
    check(res[1] == n_img and res[0] == n_img, f"Chromium loads every figure ({res[0]}/{res[1]} of {n_img})")

# SVG embedding renders as well.
out_svg = os.path.join(scratch, "report_svg.html")
p = run([exe, "report", h5, "-o", out_svg, "--format", "svg"])
check(p.returncode == 0 and "data:image/svg+xml;base64," in open(out_svg).read(), f"--format svg ({p.stderr})")
if res is not None:
    n2 = open(out_svg).read().count("<img ")
    res2 = render(out_svg)
    check(res2 == (n2, n2), f"Chromium loads every SVG figure ({res2} of {n2})")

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
    if res is not None:
        n3 = open(jout).read().count("<img ")
        check(render(jout) == (n3, n3) and n3 >= 3, f"its figures load ({n3})")

# python -m basin.report, as a user of the package would call it.
out_py = os.path.join(scratch, "py.html")
p = run(["/usr/bin/python3", "-m", "basin.report", h5, "-o", out_py, "--basin", exe],
        env=dict(os.environ, PYTHONPATH=os.path.join(os.path.dirname(exe), "python")))
check(p.returncode == 0 and os.path.isfile(out_py), f"python -m basin.report ({p.returncode}) {p.stderr}")
finish()
