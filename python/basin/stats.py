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


def _rank_columns(a):
    """Midranks along axis −2 of an array [..., n, k] (ties get their mean rank)."""
    try:
        from scipy.stats import rankdata

        return rankdata(a, axis=-2)
    except ImportError:  # the package needs only numpy; scipy is faster
        flat = a.reshape(-1, a.shape[-2], a.shape[-1])
        out = np.empty(flat.shape)
        for b in range(flat.shape[0]):
            for j in range(flat.shape[2]):
                out[b, :, j] = _midranks(flat[b, :, j])
        return out.reshape(a.shape)


def _rank_correlations_batch(ranks):
    """For ranks [B, n, k + 1] (the metric last): Spearman ρ of each input with the metric and
    the partial rank correlation (PRCC) of each input given every other input, −P_jy /
    sqrt(P_jj P_yy) with P the inverse of the rank correlation matrix; arrays [B, k], NaN where
    a column is constant or the matrix is singular."""
    bsz, n, k1 = ranks.shape
    k = k1 - 1
    z = ranks - ranks.mean(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = z / np.sqrt((z * z).sum(axis=1, keepdims=True))
        c = np.einsum("bni,bnj->bij", z, z)
    rho = c[:, :k, k]
    prcc = np.full((bsz, k), math.nan)
    good = np.all(np.isfinite(c), axis=(1, 2))
    if n > k + 2 and good.any():
        cg = c[good]
        # A singular matrix (an input that is a function of the others) gives no PRCC.
        ok = np.linalg.cond(cg) < 1e12
        if ok.any():
            p = np.linalg.inv(cg[ok])
            diag = np.einsum("bii->bi", p)
            with np.errstate(invalid="ignore"):
                vals = -p[:, :k, k] / np.sqrt(diag[:, :k] * diag[:, k:])
            idx = np.flatnonzero(good)[ok]
            prcc[idx] = vals
    return rho, prcc


def _independent_columns(ranks):
    """A mask of the columns of ranks [n, k] that are not (to 1e-9) a monotone function of an
    earlier kept column."""
    k = ranks.shape[1]
    keep = np.ones(k, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.corrcoef(ranks, rowvar=False).reshape(k, k)
    for j in range(k):
        if not np.isfinite(c[j, j]):
            keep[j] = False
            continue
        for i in range(j):
            if keep[i] and abs(c[i, j]) > 1.0 - 1e-9:
                keep[j] = False
                break
    return keep


BOOTSTRAP_REPLICATES = 1000
BOOTSTRAP_SEED = 20261224


def rank_correlations(x, y, confidence=0.95, replicates=BOOTSTRAP_REPLICATES,
                      seed=BOOTSTRAP_SEED):
    """Spearman rank correlation and partial rank correlation of each input column of x
    (shape [n, k]) with the metric y (shape [n]), over the rows where every value is finite,
    with percentile-bootstrap intervals at `confidence`: `replicates` resamples of the rows with
    replacement, ranks recomputed in each, generated from a fixed seed (so an analysis is
    reproducible). Returns dict(n, rho, rho_low, rho_high, prcc, prcc_low, prcc_high), arrays of
    length k."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
    data = np.column_stack([x[ok], y[ok]])
    n, k = data.shape[0], x.shape[1]
    nan = np.full(k, math.nan)
    out = dict(n=int(n), rho=nan, rho_low=nan, rho_high=nan, prcc=nan, prcc_low=nan,
               prcc_high=nan)
    if n < 3 or k == 0:
        return out
    ranks = _rank_columns(data[None])
    # The partial correlation given an input that is a function of another (K and K_rel at a
    # fixed inertia, a plant moment and K under K_rel) is undefined: such an input (its rank
    # correlation with an earlier one is ±1 to 1e-9) is left out of every PRCC and has none.
    keep = _independent_columns(ranks[0, :, :k])
    cols = np.append(np.flatnonzero(keep), k)
    rho, _ = _rank_correlations_batch(ranks)
    _, prcc_kept = _rank_correlations_batch(ranks[:, :, cols])
    prcc = np.full((1, k), math.nan)
    prcc[:, keep] = prcc_kept
    rng = np.random.default_rng(seed)
    lo_q, hi_q = 0.5 * (1.0 - confidence), 0.5 * (1.0 + confidence)
    boot_rho, boot_prcc = [], []
    chunk = max(1, min(replicates, 2_000_000 // max(1, n * (k + 1))))  # bounded memory
    done = 0
    while done < replicates:
        b = min(chunk, replicates - done)
        sample = data[rng.integers(0, n, (b, n))]
        rb = _rank_columns(sample)
        r_b, _ = _rank_correlations_batch(rb)
        p_b = np.full((b, k), math.nan)
        p_b[:, keep] = _rank_correlations_batch(rb[:, :, cols])[1]
        boot_rho.append(r_b)
        boot_prcc.append(p_b)
        done += b
    boot_rho, boot_prcc = np.concatenate(boot_rho), np.concatenate(boot_prcc)
    with np.errstate(invalid="ignore"):
        out.update(rho=rho[0], prcc=prcc[0],
                   rho_low=np.nanquantile(boot_rho, lo_q, axis=0),
                   rho_high=np.nanquantile(boot_rho, hi_q, axis=0),
                   prcc_low=np.nanquantile(boot_prcc, lo_q, axis=0),
                   prcc_high=np.nanquantile(boot_prcc, hi_q, axis=0))
    return out
