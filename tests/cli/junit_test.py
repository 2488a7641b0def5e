"""`basin check --junit` and `basin compare --junit` (docs/MODEL.md#requirements): the XML is
well-formed JUnit (xml.etree parses it; testsuites > testsuite > testcase, counts that match),
with one testcase per requirement and sweep row, or per compared metric, and a <failure> for
each failed one. Also `check --require` (the command-line grammar) and its errors, and that
`compare --force` reports "compatible": false with the overridden keys.

Usage (ctest passes both): junit_test.py BASIN_EXE SCRATCH_DIR
"""

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

failed = 0


def check(cond, what):
    global failed
    print(("PASS: " if cond else "FAIL: ") + what)
    failed += 0 if cond else 1


exe, scratch = os.path.abspath(sys.argv[1]), sys.argv[2]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
os.chdir(scratch)


def basin(*args, stdin=None):
    return subprocess.run([exe, *args], capture_output=True, text=True, input=stdin)


def junit(path):
    """The parsed report, checked for the JUnit structure; returns the testcase elements."""
    root = ET.parse(path).getroot()
    check(root.tag == "testsuites", f"{path}: root <testsuites>")
    suites = root.findall("testsuite")
    check(len(suites) == 1, f"{path}: one <testsuite>")
    cases = suites[0].findall("testcase")
    fails = [c for c in cases if c.find("failure") is not None]
    check(int(suites[0].get("tests")) == len(cases), f"{path}: tests= counts the testcases")
    check(int(suites[0].get("failures")) == len(fails), f"{path}: failures= counts <failure>")
    for c in cases:
        check(c.get("name") and c.get("classname"), f"{path}: testcase {c.get('name')} named")
    for c in fails:
        check(bool(c.find("failure").get("message")), f"{path}: failure of {c.get('name')} has "
              "a message")
    return cases


# A small K_rel sweep (as data/reference/ref_sweep_rk4.toml): at K_rel = 0.7 about one run in
# ten converges, at 2.5 every run.
study = """
[study]
name = "junit_sweep"
samples = 30
seed = 7
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
kd = 1.5
[initial]
attitude = { dist = "ball", max_angle_deg = 120 }
[integrator]
method = "rk4"
fixed_step = 0.02
t_final = 60.0
[convergence]
angle_tol_deg = 1.0
rate_tol = 1e-3
dwell = 5.0
[sweep]
parameter = "control.K_rel"
values = [0.7, 2.5]
[requirements]
p_converged_min = 0.5
confidence = 0.95
"""
open("s.toml", "w").write(study)
r = basin("run", "s.toml", "-o", "a.h5", "-q")
check(r.returncode == 0, f"run: exit {r.returncode} {r.stderr}")
r = basin("run", "s.toml", "-o", "b.h5", "-q", "--samples", "40")
check(r.returncode == 0, f"run b: exit {r.returncode} {r.stderr}")

# check --junit with the stored requirement: K_rel = 0.7 fails (its runs mostly do not
# converge in 60 s), K_rel = 2.5 passes.
r = basin("check", "a.h5", "--junit", "check.xml")
check(r.returncode == 1, f"check: exit {r.returncode} (a requirement fails)")
cases = junit("check.xml")
check(len(cases) == 2, f"check: one testcase per requirement and row ({len(cases)})")
names = [c.get("name") for c in cases]
check(any("K_rel = 0.7" in n for n in names) and any("K_rel = 2.5" in n for n in names),
      f"check: testcases name the sweep rows: {names}")
failing = [c.get("name") for c in cases if c.find("failure") is not None]
check(failing == [n for n in names if "0.7" in n], f"check: the K_rel = 0.7 row fails: {failing}")
msg = cases[0].find("failure").get("message") if failing else ""
check("lower bound" in msg and ">= 0.5" in msg, f"check: the failure message says why: {msg}")

# --require replaces the stored requirements; the grammar and its errors.
r = basin("check", "a.h5", "--require", "p_converged >= 0.01", "--junit", "req.xml")
check(r.returncode == 0, f"check --require loose: exit {r.returncode} {r.stderr}")
cases = junit("req.xml")
check(len(cases) == 2 and all(c.find("failure") is None for c in cases),
      f"check --require p_converged >= 0.01: 2 rows, both pass ({len(cases)})")
# The median settling time of K_rel = 0.7, where most runs never settle, is infinite: that row
# fails however loose the bound, the other passes.
r = basin("check", "a.h5", "--require", "t_settle_p50<=1e9", "--junit", "t50.xml", "--json")
check(r.returncode == 1, f"check --require t_settle_p50: exit {r.returncode} {r.stderr}")
j = json.loads(r.stdout)
qs = [v.get("quantile") for v in j.get("verdicts", [])]
check(qs == [0.5, 0.5], f"check --require t_settle_p50: quantile 0.5 in both rows ({qs})")
cases = junit("t50.xml")
failing = [c.get("name") for c in cases if c.find("failure") is not None]
check(len(failing) == 1 and "K_rel = 0.7" in failing[0], f"t_settle_p50: only 0.7 fails: {failing}")
r = basin("check", "a.h5", "--require", "p_converged>=0.999", "--require", "confidence=0.9",
          "--junit", "strict.xml")
check(r.returncode == 1, f"check --require strict: exit {r.returncode}")
cases = junit("strict.xml")
check(sum(c.find("failure") is not None for c in cases) == 2, "check --require strict: 2 fail")
for bad_req, why in [("p_converged>0.5", "not a requirement"), ("p_converged>=1.5", "[0, 1]"),
                     ("t_settle_p95<=-3", "t_settle_max"), ("speed<=3", "not a requirement")]:
    r = basin("check", "a.h5", "--require", bad_req, "--junit", "never.xml")
    check(r.returncode == 2 and why in r.stderr, f"check --require {bad_req!r}: exit 2 naming "
          f"{why!r}: {r.returncode} {r.stderr.strip()}")
check(not os.path.exists("never.xml"), "a refused --require writes no report")

# compare --junit: one testcase per metric and row, plus the config check.
r = basin("compare", "b.h5", "a.h5", "--junit", "cmp.xml")
check(r.returncode in (0, 1), f"compare: exit {r.returncode} {r.stderr}")
cases = junit("cmp.xml")
tests = [c for c in cases if c.get("name") != "configs comparable"]
check(len(tests) >= 4, f"compare: a testcase per metric and row ({len(tests)})")
check(any("K_rel = 0.7" in c.get("name") for c in tests), "compare: testcases name the rows")
check((r.returncode == 1) == any(c.find("failure") is not None for c in tests),
      "compare: a <failure> exactly when the exit code says different")

# A K study against K = 13: refused (a failed config testcase), then forced.
no_sweep = study.replace("[sweep]\nparameter = \"control.K_rel\"\nvalues = [0.7, 2.5]\n", "")
open("k5.toml", "w").write(no_sweep.replace("junit_sweep", "k5").replace("[control]\n",
                                                                          "[control]\nK = 5.0\n"))
open("k13.toml", "w").write(no_sweep.replace("junit_sweep", "k13").replace("seed = 7", "seed = 8"))
check(basin("run", "k5.toml", "-o", "k5.h5", "-q").returncode == 0, "run k5")
check(basin("run", "k13.toml", "-o", "k13.h5", "-q").returncode == 0, "run k13")
r = basin("compare", "k5.h5", "k13.h5", "--junit", "refused.xml")
check(r.returncode == 2, f"compare of K = 5 and 13: exit 2 ({r.returncode})")
cases = junit("refused.xml")
check(len(cases) == 1 and cases[0].find("failure") is not None,
      "compare refused: one failed 'configs comparable' testcase")
r = basin("compare", "k5.h5", "k13.h5", "--force", "--json", "--junit", "forced.xml")
j = json.loads(r.stdout)
check(j["compatible"] is False and j["forced"] is True, f"compare --force: compatible false, "
      f"forced true ({j['compatible']}, {j['forced']})")
check("control.K" in j["overridden"], f"compare --force: overridden lists control.K: "
      f"{j['overridden']}")
check(j["verdict"] != "compatible", f"compare --force: verdict {j['verdict']}")
cases = junit("forced.xml")
comp = [c for c in cases if c.get("name") == "configs comparable"][0]
out = comp.find("system-out")
check(out is not None and "control.K" in out.text, "compare --force: the config testcase lists "
      "the overridden keys")

print("failed:", failed)
sys.exit(1 if failed else 0)
