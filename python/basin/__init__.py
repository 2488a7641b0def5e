"""basin: read, plot and report basin Monte Carlo results; run samples in-process.

    import basin
    r = basin.open("results/quickstart.h5")      # Results: r.samples is a DataFrame
    basin.plots.figures(r)                       # matplotlib figures
    basin.report.write(r, "report.html")         # the self-contained HTML report

See docs/PYTHON.md."""

from . import config, stats  # noqa: F401
from .config import OUTCOME_NAMES  # noqa: F401
from .engine import equilibria, falsify, rare_event, simulate, trajectory  # noqa: F401
from .results import BasinMap, InvalidResults, Results, open  # noqa: F401,A001

__version__ = "0.1.0"


def __getattr__(name):
    # plots, report, interactive and sensitivity import matplotlib; load them when first used.
    if name in ("plots", "report", "sensitivity", "derived", "interactive", "metrics",
                "summary"):
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(name)
