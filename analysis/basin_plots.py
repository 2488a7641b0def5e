#!/usr/bin/python3
"""Plots of a basin results file (docs/PLOTS.md): basin maps per sweep row, the map on the
attitude sphere, the sweep curve, per-row metrics, settle-time CDFs and the attractor census,
as PNG, SVG or PDF files. The figures are the Python package's (python/basin/plots.py); this
script only names and writes them.

Usage: basin_plots.py FILE.h5 [-o OUTDIR] [--prefix NAME] [--format png|svg|pdf]

OUTDIR defaults to the directory of FILE.h5 and NAME to its stem, so results/theorem1.h5 gives
results/theorem1_sweep.png and so on. The list of files written goes to stdout, one per line.
Exit codes follow docs/MODEL.md#exit-codes: 0 success, 2 a missing or invalid input file, 3 a
runtime or I/O error (for instance an output directory that cannot be created).
"""

import os
import sys

# numpy, h5py, pandas and matplotlib are Debian packages that live under /usr/bin/python3 only;
# the `python3` first on PATH may be another interpreter without them. Re-executing under the
# system interpreter lets `python3 analysis/basin_plots.py` work whichever python3 the user has.
# The environment variable stops a second re-exec should the system interpreter lack them too.
_SYSTEM_PYTHON = "/usr/bin/python3"
try:
    import h5py  # noqa: F401
    import matplotlib  # noqa: F401
    import numpy  # noqa: F401
    import pandas  # noqa: F401
except ImportError as _missing:
    _here = os.path.realpath(sys.executable) if sys.executable else ""
    if (
        os.environ.get("BASIN_PLOTS_REEXEC") is None
        and os.path.exists(_SYSTEM_PYTHON)
        and sys.executable != _SYSTEM_PYTHON
        and _here != os.path.realpath(_SYSTEM_PYTHON)
    ):
        os.environ["BASIN_PLOTS_REEXEC"] = "1"
        os.execv(_SYSTEM_PYTHON, [_SYSTEM_PYTHON, os.path.abspath(__file__)] + sys.argv[1:])
    sys.stderr.write(
        f"basin_plots: cannot import {_missing.name} under {sys.executable}; install numpy, "
        "h5py, pandas and matplotlib (Debian: apt-get install python3-numpy python3-h5py "
        "python3-pandas python3-matplotlib)\n"
    )
    sys.exit(3)

# The package of this source tree, unless one is importable already (pip install ./python).
try:
    import basin  # noqa: E402
except ImportError:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
    import basin  # noqa: E402

import argparse  # noqa: E402

from basin import plots  # noqa: E402
from basin.config import parse as parse_config  # noqa: E402,F401 - re-exported for tests
from basin.config import seed_thresholds  # noqa: E402,F401
from basin.stats import wilson  # noqa: E402,F401


def make_plots(path, outdir=None, prefix=None, fmt="png"):
    """Writes every plot of the results file at path; returns the list of files written."""
    r = basin.open(path)
    basin.results.require_runs(r)
    if not r.complete and not r.partial:
        sys.stderr.write(f"basin_plots: warning: {path} is incomplete (complete = 0); the plots "
                         "show the tables as stored; finish it with `basin run STUDY.toml "
                         "--resume`\n")
    if r.partial:
        sys.stderr.write(f"basin_plots: note: {path} is the journal of an unfinished study "
                         f"({r.n_rows} of {r.n_total} runs): figures of its samples only\n")
    outdir = outdir if outdir is not None else os.path.dirname(os.path.abspath(path))
    prefix = prefix if prefix is not None else os.path.splitext(os.path.basename(path))[0]
    try:
        os.makedirs(outdir, exist_ok=True)
    except OSError as e:
        raise RuntimeError(f"{outdir}: cannot create the output directory ({e})") from e
    return plots.write_all(r, outdir, prefix, fmt)


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="basin_plots.py",
        description="Plots of a basin results file: basin maps per sweep row, the attitude "
        "sphere, sweep curve with the seed's thresholds, settle-time CDF, attractor census.",
    )
    ap.add_argument("file", metavar="FILE.h5", help="results file written by `basin run`")
    ap.add_argument("-o", "--outdir", metavar="OUTDIR", default=None,
                    help="directory for the files (default: the directory of FILE.h5)")
    ap.add_argument("--prefix", metavar="NAME", default=None,
                    help="file name prefix (default: the stem of FILE.h5)")
    ap.add_argument("--format", choices=plots.FORMATS, default="png",
                    help="png (default), svg or pdf")
    args = ap.parse_args(argv)
    try:
        written = make_plots(args.file, args.outdir, args.prefix, args.format)
    except basin.InvalidResults as e:
        sys.stderr.write(f"basin_plots: {e}\n")
        return 2
    except (RuntimeError, OSError, ImportError) as e:
        sys.stderr.write(f"basin_plots: {e}\n")
        return 3
    try:
        for w in written:
            print(w)
        sys.stdout.flush()
    except BrokenPipeError:
        # A reader that stops early (`| head`) is not an error of the plots.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
