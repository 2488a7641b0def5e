"""The statistics the package computes itself: binomial intervals (as the engine computes them,
stats/stats.cpp) and the AUC of an input between converged and failed runs (Mann–Whitney)
with DeLong's confidence interval. One implementation, used by the plots, the report and
`basin sensitivity`."""

import math
from statistics import NormalDist

import numpy as np


def z_of(confidence):
    """Two-sided normal quantile of a confidence level (0.95 → 1.95996...)."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence} is not in (0, 1)")
    return NormalDist().inv_cdf(0.5 + 0.5 * confidence)


def wilson(k, n, confidence=0.95):
    """Wilson score interval (lo, hi) of a binomial proportion k/n, as the engine computes it;
    (nan, nan) for n = 0. Exact 0 at k = 0 and exact 1 at k = n."""
    if n <= 0:
        return (math.nan, math.nan)
    z = z_of(confidence)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(max(p * (1.0 - p) / n + z2 / (4.0 * n * n), 0.0)) / denom
    lo, hi = max(0.0, centre - half), min(1.0, centre + half)
    if k == 0:
        lo = 0.0
    if k == n:
        hi = 1.0
    return (lo, hi)


def wilson_arrays(k, n, confidence=0.95):
    """wilson() elementwise over arrays of counts; NaN where n = 0."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    lo = np.full(k.shape, np.nan)
    hi = np.full(k.shape, np.nan)
    for idx in np.ndindex(k.shape):
        if n[idx] > 0:
            lo[idx], hi[idx] = wilson(int(k[idx]), int(n[idx]), confidence)
    return lo, hi


def _midranks(x):
    """Ranks 1..n of x with ties given their mean rank."""
    order = np.argsort(x, kind="mergesort")
    xs = x[order]
    ranks = np.empty(x.size, dtype=float)
    # Boundaries of runs of equal values.
    edges = np.flatnonzero(np.diff(xs)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [x.size]])
    mid = 0.5 * (starts + ends - 1) + 1.0
    ranks[order] = np.repeat(mid, ends - starts)
    return ranks


def auc_delong(pos, neg, confidence=0.95):
    """AUC = P(X_pos > X_neg) + ½ P(X_pos = X_neg), the Mann–Whitney U statistic over
    n_pos n_neg, with DeLong's (1988) variance computed from midranks (Sun & Xu 2014) and the
    Wald interval AUC ± z sqrt(var) clipped to [0, 1].

    Returns dict(auc, ci_low, ci_high, se, n_pos, n_neg); NaN values when either group is
    empty. Ties (a discrete input) count one half, as in the U statistic."""
    pos = np.asarray(pos, dtype=float)
    neg = np.asarray(neg, dtype=float)
    pos = pos[np.isfinite(pos)]
    neg = neg[np.isfinite(neg)]
    m, n = pos.size, neg.size
    out = dict(auc=math.nan, ci_low=math.nan, ci_high=math.nan, se=math.nan, n_pos=m, n_neg=n)
    if m == 0 or n == 0:
        return out
    allv = np.concatenate([pos, neg])
    r_all = _midranks(allv)
    r_pos = _midranks(pos)
    r_neg = _midranks(neg)
    # Placement values: V10_i = fraction of negatives below positive i (ties ½), and
    # V01_j = fraction of positives above negative j.
    v10 = (r_all[:m] - r_pos) / n
    v01 = 1.0 - (r_all[m:] - r_neg) / m
    auc = float(v10.mean())
    s10 = float(np.var(v10, ddof=1)) if m > 1 else 0.0
    s01 = float(np.var(v01, ddof=1)) if n > 1 else 0.0
    se = math.sqrt(max(s10 / m + s01 / n, 0.0))
    z = z_of(confidence)
    out.update(auc=auc, se=se, ci_low=max(0.0, auc - z * se), ci_high=min(1.0, auc + z * se))
    return out


def binned_fraction(x, success, bins=10, confidence=0.95):
    """P(success) in quantile bins of x (equal counts; fewer bins when x has fewer distinct
    values): a DataFrame-ready dict of lists x_low, x_high, x_mid, n, k, p, ci_low, ci_high
    (Wilson)."""
    x = np.asarray(x, dtype=float)
    success = np.asarray(success, dtype=bool)
    ok = np.isfinite(x)
    x, success = x[ok], success[ok]
    res = dict(x_low=[], x_high=[], x_mid=[], n=[], k=[], p=[], ci_low=[], ci_high=[])
    if x.size == 0:
        return res
    distinct = np.unique(x)
    if distinct.size <= bins:
        groups = [(v, v, x == v) for v in distinct]
    else:
        edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
        groups = []
        for i in range(edges.size - 1):
            last = i == edges.size - 2
            sel = (x >= edges[i]) & ((x <= edges[i + 1]) if last else (x < edges[i + 1]))
            groups.append((edges[i], edges[i + 1], sel))
    for lo_x, hi_x, sel in groups:
        nn = int(sel.sum())
        if nn == 0:
            continue
        kk = int(success[sel].sum())
        lo, hi = wilson(kk, nn, confidence)
        res["x_low"].append(float(lo_x))
        res["x_high"].append(float(hi_x))
        res["x_mid"].append(float(np.median(x[sel])))
        res["n"].append(nn)
        res["k"].append(kk)
        res["p"].append(kk / nn)
        res["ci_low"].append(lo)
        res["ci_high"].append(hi)
    return res
