"""The per-run metrics a design review reads (final-window pointing, torque, saturation, settle
time, wheel momentum), the requirements on them that a study states, and what a sample says
about such a requirement.

A metric is one number per run, read from /samples (docs/RESULTS.md): a per-axis field
(`torque_peak`, `wheel_momentum_peak`) counts by its largest axis. A requirement is parsed from
the study's `[requirements]` (its `config_resolved`): every string of the form

    METRIC.STAT OP BOUND [UNIT]      e.g. "err_n_rms_window.p99.73 <= 0.05 deg"

with STAT one of pNN (a quantile in percent: p50, p95, p99.73), max, min, mean, OP one of
<=, <, >=, >, and UNIT one of UNITS (the metric's SI unit when left out), wherever it stands
in the section (a string value or a list of them), and the settle-time pair `t_settle_max` /
`t_settle_quantile`. A quantile bound "Q-quantile <= b" holds at confidence c when the
order-statistic upper bound of the Q-quantile (the smallest order statistic X_(j) with
P(Binom(n, Q) < j) >= c) is at most b; basin check is what decides a study."""

import math
import re
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Metric:
    name: str  # the /samples field, or the per-run scalar made from it
    label: str
    si_unit: str  # the unit of the stored value
    unit: str  # the unit it is shown in
    scale: float  # shown = stored * scale
    settle: bool = False  # NaN unless converged: a CDF of all runs ends at P(converged)


DEG = 180.0 / math.pi
METRICS = [
    Metric("err_n_rms_window", "RMS of err_n over the final window", "rad", "deg", DEG),
    Metric("err_m_rms_window", "RMS of err_m over the final window", "rad", "deg", DEG),
    Metric("err_n_max_window", "max of err_n over the final window", "rad", "deg", DEG),
    Metric("err_m_max_window", "max of err_m over the final window", "rad", "deg", DEG),
    Metric("torque_peak", "peak applied torque (largest axis)", "N*m", "N*m", 1.0),
    Metric("torque_rms", "RMS applied torque |M|", "N*m", "N*m", 1.0),
    Metric("saturated_fraction", "fraction of the run at an actuator limit", "", "", 1.0),
    Metric("t_settle", "settling time", "s", "s", 1.0, settle=True),
    Metric("wheel_momentum_peak", "peak wheel momentum (largest wheel)", "N*m*s", "N*m*s", 1.0),
]
BY_NAME = {m.name: m for m in METRICS}

# Units a bound may be given in, as (dimension, factor to SI). "orbit" is 2π/ω0 seconds.
UNITS = {
    "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "urad": ("rad", 1e-6), "µrad": ("rad", 1e-6),
    "deg": ("rad", 1.0 / DEG), "arcmin": ("rad", 1.0 / DEG / 60.0),
    "arcsec": ("rad", 1.0 / DEG / 3600.0),
    "N*m": ("N*m", 1.0), "mN*m": ("N*m", 1e-3), "uN*m": ("N*m", 1e-6), "µN*m": ("N*m", 1e-6),
    "N*m*s": ("N*m*s", 1.0), "mN*m*s": ("N*m*s", 1e-3),
    "s": ("s", 1.0), "ms": ("s", 1e-3), "min": ("s", 60.0), "h": ("s", 3600.0),
    "orbit": ("s", None), "orbits": ("s", None),
    "%": ("", 0.01), "": ("", 1.0),
}

_GRAMMAR = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\.(p\d+(?:\.\d+)?|max|min|mean)\s*"
                      r"(<=|<|>=|>)\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S*)\s*$")


@dataclass(frozen=True)
class Requirement:
    text: str  # as the study states it
    metric: str
    stat: str  # "p99.73", "max", "min", "mean"
    op: str
    bound_si: float  # the bound in the metric's stored unit

    @property
    def quantile(self):
        """The quantile in (0, 1) of a pNN requirement, else None."""
        return float(self.stat[1:]) / 100.0 if self.stat.startswith("p") else None

    def shown_bound(self):
        m = BY_NAME.get(self.metric)
        return self.bound_si * (m.scale if m else 1.0)


def parse_requirement(text, omega0=1.0):
    """The Requirement a string states, or None when it is not of the grammar (or its unit does
    not fit the metric)."""
    mt = _GRAMMAR.match(text) if isinstance(text, str) else None
    if not mt:
        return None
    name, stat, op, value, unit = mt.groups()
    if stat.startswith("p") and not 0.0 < float(stat[1:]) < 100.0:
        return None
    m = BY_NAME.get(name)
    si = m.si_unit if m else None
    if unit not in UNITS:
        return None
    dim, factor = UNITS[unit]
    if unit == "":
        dim, factor = si if si is not None else "", 1.0
    if factor is None:  # orbits
        factor = 2.0 * math.pi / omega0
    if si is not None and dim != si:
        return None
    return Requirement(text.strip(), name, stat, op, float(value) * factor)


def _strings(v):
    if isinstance(v, str):
        yield v
    elif isinstance(v, list):
        for x in v:
            yield from _strings(x)
    elif isinstance(v, dict):
        for x in v.values():
            yield from _strings(x)


def requirements(cfg):
    """Every metric requirement the config's [requirements] states, in order: the settle-time
    pair first, then each string of the grammar."""
    cfg = cfg or {}
    req = cfg.get("requirements", {}) or {}
    omega0 = float((cfg.get("orbit", {}) or {}).get("omega0", 1.0) or 1.0)
    out = []
    if req.get("t_settle_max") is not None:
        q = float(req.get("t_settle_quantile", 0.95))
        out.append(Requirement(f"t_settle.p{100 * q:g} <= {float(req['t_settle_max']):g} s",
                               "t_settle", f"p{100 * q:g}", "<=", float(req["t_settle_max"])))
    for s in _strings(req):
        r = parse_requirement(s, omega0)
        if r is not None:
            out.append(r)
    return out


def values(r, name, mask=None):
    """The metric of every run (stored units; per-axis fields by their largest axis), or None
    when the file does not have it."""
    if name not in r.fields():
        return None
    v = np.asarray(r.field(name), float)
    if v.ndim > 1:
        v = np.max(np.abs(v.reshape(v.shape[0], -1)), axis=1)
    return v if mask is None else v[mask]


def available(r):
    """The METRICS the file has, in report order."""
    return [m for m in METRICS if values(r, m.name) is not None]


def binom_cdf(k, n, q):
    """P(Binom(n, q) <= k) for k = 0..n as an array (log-space terms, exact to rounding)."""
    j = np.arange(n + 1, dtype=float)
    lg = np.array([math.lgamma(x + 1.0) for x in range(n + 1)])
    logpmf = lg[n] - lg - lg[::-1] + j * math.log(q) + (n - j) * math.log1p(-q)
    return np.minimum(np.cumsum(np.exp(logpmf)), 1.0)


def quantile(x, q):
    """The sample q-quantile with linear interpolation between order statistics (Hyndman–Fan
    type 7, as the engine's stats::quantile and `basin inspect`); NaN values are left out, +inf
    is a value like any other; NaN for an empty sample."""
    x = np.sort(np.asarray(x, float)[~np.isnan(np.asarray(x, float))])
    if x.size == 0:
        return math.nan
    h = (x.size - 1) * q
    lo = int(math.floor(h))
    if lo + 1 >= x.size or h == lo:
        return float(x[lo])
    if math.isinf(x[lo + 1]):
        return math.inf
    return float(x[lo] + (h - lo) * (x[lo + 1] - x[lo]))


def quantile_upper_bound(x, q, confidence):
    """The order-statistic upper confidence bound of the q-quantile of x (finite values; NaN
    counts as +inf: a run that never settles is above every bound), inf when n is too small."""
    x = np.sort(np.where(np.isnan(x), np.inf, x))
    n = x.size
    if n == 0:
        return math.inf
    cdf = binom_cdf(n, n, q)  # cdf[j-1] = P(Binom(n, q) <= j - 1) = P(Binom < j)
    j = int(np.searchsorted(cdf, confidence)) + 1  # smallest j with P(Binom < j) >= c
    return float(x[j - 1]) if j <= n else math.inf


def evaluate(req, x, confidence):
    """(estimate, bound, verdict) of a requirement on the metric values x of the runs it covers
    (stored units; NaN, a run that never settled, counts as +inf). A quantile: the sample
    quantile (type 7) and its one-sided order-statistic bound (the upper bound for <=, the lower
    for >=); max, min, mean: the sample value, bound = estimate.
    verdict is True, False, or None when nothing can be said (no runs)."""
    x = np.asarray(x, float)
    if x.size == 0:
        return math.nan, math.nan, None
    xs = np.where(np.isnan(x), np.inf, x)
    upper = req.op in ("<=", "<")
    q = req.quantile
    if q is not None:
        est = quantile(xs, q)
        bound = (quantile_upper_bound(xs, q, confidence) if upper
                 else -quantile_upper_bound(-xs, 1.0 - q, confidence))
    else:
        est = float({"max": np.max, "min": np.min, "mean": np.mean}[req.stat](xs))
        bound = est
    ok = {"<=": bound <= req.bound_si, "<": bound < req.bound_si,
          ">=": bound >= req.bound_si, ">": bound > req.bound_si}[req.op]
    return est, bound, bool(ok)
