"""The venv route of docs/PYTHON.md: `/usr/bin/python3 -m venv --system-site-packages`,
`pip install --no-build-isolation --no-deps ./python` (offline), then the installed package
reads a results file, finds the build's extension through BASIN_CORE, and its console script
basin-report writes a report.

Usage (ctest passes both): venv_install_test.py BASIN_EXE SCRATCH_DIR"""

import os

from pysupport import check, finish, run, setup

exe, scratch, src = setup()
venv = os.path.join(scratch, "venv")
p = run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", venv])
if not check(p.returncode == 0, f"venv created ({p.returncode}) {p.stderr}"):
    finish()
py = os.path.join(venv, "bin", "python")
# From a copy: a setuptools build writes build/ and *.egg-info beside pyproject.toml.
import shutil  # noqa: E402

pkg = os.path.join(scratch, "python")
shutil.copytree(os.path.join(src, "python"), pkg, symlinks=True,
                ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__", "*.so"))
p = run([py, "-m", "pip", "install", "--no-build-isolation", "--no-deps", "--no-index", "-q", pkg],
        timeout=300)
check(p.returncode == 0, f"pip install ./python ({p.returncode}) {p.stderr[-500:]}")
h5 = os.path.join(scratch, "tiny.h5")
p = run([exe, "run", os.path.join(src, "tests", "data", "studies", "tiny.toml"), "-o", h5,
         "--quiet", "--samples", "20"])
check(p.returncode == 0, f"basin run ({p.returncode})")
env = dict(os.environ, BASIN_CORE=os.path.join(os.path.dirname(exe), "python", "basin"))
env.pop("PYTHONPATH", None)
code = ("import basin, sys; r = basin.open(sys.argv[1]); "
        "print(basin.__file__); print(r.samples.shape[0]); "
        "print(basin.simulate(sys.argv[1], 3)['index'])")
p = run([py, "-c", code, h5], env=env, cwd=scratch)
lines = p.stdout.split()
check(p.returncode == 0 and len(lines) == 3 and venv in lines[0], f"installed package imports from the venv ({p.stdout} {p.stderr})")
check(lines[1:] == ["40", "3"] if len(lines) == 3 else False, f"reads the file and runs a sample via BASIN_CORE ({lines})")
out = os.path.join(scratch, "r.html")
p = run([os.path.join(venv, "bin", "basin-report"), h5, "-o", out, "--basin", exe], env=env, cwd=scratch)
check(p.returncode == 0 and os.path.getsize(out) > 10000, f"basin-report console script ({p.returncode}) {p.stderr}")
finish()
