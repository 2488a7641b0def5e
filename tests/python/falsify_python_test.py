"""`basin.falsify` (docs/PYTHON.md#falsify) is `basin falsify` in-process: on the same study and
overrides it ranks the same designs with the same numbers as the command's /falsify table (-o),
its worst-design study is the command's --write-study file but for the comment naming the
command, that study's `basin run` reproduces the fresh estimate, and bad overrides raise
ValueError naming the key, as the command refuses them (exit 2).

Usage (ctest passes both): falsify_python_test.py BASIN_EXE SCRATCH_DIR"""

import json
import os
import shutil

import h5py
import numpy as np

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
import basin  # noqa: E402

toml = os.path.join(scratch, "space.toml")
shutil.copy(os.path.join(src, "tests", "data", "studies", "falsify_space.toml"), toml)
out = os.path.join(scratch, "cli.h5")
worst_cli = os.path.join(scratch, "worst.toml")
p = run([exe, "falsify", toml, "--quiet", "--threads", "2", "--runs-per-config", "20",
         "-o", out, "--write-study", worst_cli])
check(p.returncode == 0, f"basin falsify: {p.returncode} {p.stderr[-300:]}")

res = basin.falsify(toml, runs_per_config=20, threads=2, study_name="worst")
check(len(res.designs) > 0, f"designs: {len(res.designs)}")
with h5py.File(out, "r") as f:
    g = f["falsify"]
    for name in g:
        a = g[name][()]
        if a.ndim == 1:
            b = res.designs[name].to_numpy()
        elif a.ndim == 2:
            b = np.stack([res.designs[f"{name}_{c}"].to_numpy() for c in "xyz"], axis=1)
        else:
            continue  # the 3x3 inertia is diag(moments)
        check(a.shape == b.shape and np.array_equal(a, b, equal_nan=True),
              f"/falsify/{name} equals basin.falsify's column")
    for k, v in g.attrs.items():
        w = res.summary.get(k)
        same = (w == v) or (isinstance(v, float) and np.isnan(v) and np.isnan(w))
        check(same, f"/falsify@{k}: {v} vs {w}")
    check(res.designs.attrs["units"].get("K") == g["K"].attrs.get("units"), "units carried")


def body(text):  # the study without the comment lines naming the command
    return "\n".join(line for line in text.splitlines() if not line.startswith("#   "))


with open(worst_cli) as fh:
    cli_text = fh.read()
check(res.worst_study is not None and body(res.worst_study) == body(cli_text),
      "the worst-design study equals --write-study's (but the command line)")
py_worst = os.path.join(scratch, "worst_py.toml")
with open(py_worst, "w") as fh:
    fh.write(res.worst_study)
h5 = os.path.join(scratch, "worst.h5")
p = run([exe, "run", py_worst, "-o", h5, "--quiet"])
check(p.returncode == 0, f"basin run of the Python worst study: {p.stderr[-300:]}")
r = basin.open(h5)
conv = int((r.field("outcome") == 0).sum())
check(conv == res.summary["fresh_converged"] and len(r.field("outcome")) == res.summary["fresh_runs"],
      f"basin run of the study reproduces the fresh estimate: {conv}/{len(r.field('outcome'))} vs "
      f"{res.summary['fresh_converged']}/{res.summary['fresh_runs']}")

# refine_method reaches the search: the JSON of `basin falsify --refine-method sbplx` and the
# Python result agree design by design.
p = run([exe, "falsify", toml, "--quiet", "--runs-per-config", "20", "--refine-method", "sbplx",
         "--json"])
check(p.returncode == 0, f"basin falsify --refine-method sbplx: {p.returncode} {p.stderr[-300:]}")
cli = json.loads(p.stdout)["designs"] if p.returncode == 0 else []
py = basin.falsify(toml, runs_per_config=20, refine_method="sbplx").designs
check(len(cli) == len(py) and all(
    c["sample"] == s and (c["severity"] == v or (c["severity"] is None and np.isnan(v)))
    and c["moments"][1] == m
    for c, s, v, m in zip(cli, py["sample"], py["severity"], py["moments_y"])),
    "refine_method sbplx: basin.falsify equals basin falsify --json")

for kw, key in [({"configs": 0}, "falsify.configs"), ({"fresh_runs": 0}, "falsify.fresh_runs"),
                ({"p": 0.9}, "falsify.p"), ({"claim": "nonsense"}, "falsify.claim"),
                ({"claim": "p_converged", "p": 1.5}, "falsify.p"),
                ({"seed": 2**63}, "falsify.seed"),
                ({"refine_method": "powell"}, "falsify.refine_method")]:
    try:
        basin.falsify(toml, **kw)
        check(False, f"{kw} raises")
    except ValueError as e:
        check(key in str(e), f"{kw}: ValueError names {key}: {e}")
try:
    basin.falsify(toml, study_name="no spaces")
    check(False, "a bad study_name raises")
except ValueError as e:
    check("study_name" in str(e), f"study_name: {e}")
finish()
