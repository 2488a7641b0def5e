"""Shared by tests/python/*_test.py: the arguments ctest passes (BASIN_EXE SCRATCH_DIR), the
package of this build (build/python: the sources linked, with basin._core), checks, running."""

import os
import shutil
import subprocess
import sys

PASSED = 0
FAILED = 0


def setup():
    """(basin executable, fresh scratch dir, source dir); puts the build's package first on
    sys.path, so `import basin` gets this tree's package with its compiled extension."""
    if len(sys.argv) != 3:
        print(f"usage: {os.path.basename(sys.argv[0])} BASIN_EXE SCRATCH_DIR")
        sys.exit(2)
    exe, scratch = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    src = os.environ.get("BASIN_SOURCE_DIR") or os.path.abspath(
        os.path.join(os.path.dirname(__file__), "..", ".."))
    build_py = os.path.join(os.path.dirname(exe), "python")
    sys.dont_write_bytecode = True
    sys.path.insert(0, build_py if os.path.isdir(os.path.join(build_py, "basin"))
                    else os.path.join(src, "python"))
    if os.path.isdir(scratch):
        shutil.rmtree(scratch)
    os.makedirs(scratch)
    return exe, scratch, src


def check(ok, what):
    global PASSED, FAILED
    if ok:
        PASSED += 1
    else:
        FAILED += 1
        print("FAIL:", what, flush=True)
    return ok


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def finish():
    print(f"{PASSED} passed, {FAILED} failed")
    sys.exit(1 if FAILED else 0)


def skip(why):
    """Exit 77 (ctest: skipped) saying why: a tool the test needs is missing on this machine.
    Failures found before are still a failure."""
    print(f"{PASSED} passed, {FAILED} failed")
    if FAILED:
        sys.exit(1)
    print(f"skipped: {why}")
    sys.exit(77)


def chromium():
    """The headless browser (scripts/setup.sh installs chromium), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


# Injected first into <head>: collects the page's script errors, failed promises and
# console.error calls, before any of the page's own scripts run.
ERRORS_PROBE = """<script>window.__basinErrors = [];
window.addEventListener('error', function (e) { window.__basinErrors.push('error: ' + (e.message || e)); });
window.addEventListener('unhandledrejection', function (e) { window.__basinErrors.push('rejection: ' + e.reason); });
(function () { var ce = console.error; console.error = function () {
  window.__basinErrors.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
  return ce.apply(console, arguments); }; })();
</script>"""

# Appended to <body>: a second after load, counts the images that loaded, the plotly figures
# that drew (a layout, an SVG, and a trace for each of their data), the figures whose every
# marker trace carries a per-point run index (customdata as long as x), and the errors.
LOAD_PROBE = """<script>
window.addEventListener('load', function () { setTimeout(function () {
  var im = Array.prototype.slice.call(document.images);
  var ok = im.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var plots = Array.prototype.slice.call(document.querySelectorAll('.plotly-graph-div'));
  var drawn = 0, indexed = 0;
  plots.forEach(function (d) {
    var data = d.data || [];
    if (d._fullLayout && d.querySelector('svg.main-svg') &&
        d.querySelectorAll('.scatterlayer .trace, .barlayer .trace').length >= data.length &&
        data.length > 0) drawn++;
    var marked = data.filter(function (t) { return (t.mode || '').indexOf('markers') >= 0; });
    if (marked.length && marked.every(function (t) {
          return t.customdata && t.customdata.length === t.x.length; })) indexed++;
  });
  var p = document.createElement('div');
  p.id = 'probe';
  p.setAttribute('data-loaded', ok + '/' + im.length);
  p.setAttribute('data-plots', drawn + '/' + plots.length + '/' + indexed);
  p.setAttribute('data-errors', encodeURIComponent(JSON.stringify(window.__basinErrors)));
  document.body.appendChild(p);
}, 1000); });
</script>"""


def render(html_path):
    """What headless Chromium makes of a page: a dict with images (loaded, total), plots
    (drawn, total, with a run index on every point), errors (list of str); None without
    chromium; {"failed": reason} when the probe did not report."""
    import json
    import re
    import urllib.parse

    browser = chromium()
    if browser is None:
        return None
    probe = os.path.abspath(html_path) + ".probe.html"
    with open(html_path, encoding="utf-8") as fh:
        text = fh.read()
    text = text.replace("<head>", "<head>" + ERRORS_PROBE, 1).replace("</body>",
                                                                      LOAD_PROBE + "</body>")
    with open(probe, "w", encoding="utf-8") as fh:
        fh.write(text)
    p = subprocess.run([browser, "--headless", "--disable-gpu", "--no-sandbox",
                        "--virtual-time-budget=30000", "--dump-dom", "file://" + probe],
                       capture_output=True, text=True, timeout=300)
    m = re.search(r'id="probe" data-loaded="(\d+)/(\d+)" data-plots="(\d+)/(\d+)/(\d+)" '
                  r'data-errors="([^"]*)"', p.stdout)
    if not m:
        return {"failed": f"no probe in the DOM (exit {p.returncode}) {p.stderr[-300:]}"}
    g = m.groups()
    return {"images": (int(g[0]), int(g[1])), "plots": (int(g[2]), int(g[3])),
            "indexed": int(g[4]), "errors": json.loads(urllib.parse.unquote(g[5]))}


def self_contained(html):
    """The external references of a page (src=, href=, url( outside its scripts, a <script
    src>, a <link>): an empty list for a page that needs nothing but itself."""
    import re

    outside = re.sub(r"<script\b[^>]*>.*?</script>", "", html, flags=re.S)
    bad = re.findall(r'(?:src|href)\s*=\s*["\'](?!data:|#)[^"\']*', outside)
    bad += re.findall(r"<script\b[^>]*\bsrc\s*=", html) + re.findall(r"<link\b", html)
    bad += re.findall(r"url\((?!['\"]?data:)[^)]*\)", outside)
    return bad
