"""basin's rare-event estimators against closed forms and an independent implementation.

The limit states have probabilities known in closed form: a half-space in 10 dimensions,
P(a.U >= beta) = Phi(-beta), at 1e-6 and 1e-9, and the complement of a ball in 6 dimensions,
P(|U|^2 >= c) = P(chi2_6 >= c), at 1e-6. Each is estimated by basin's subset simulation and
cross-entropy importance sampling (basin.rare_event: the code `basin estimate` runs) and by
OpenTURNS 1.20's SubsetSampling and NAIS (Debian python3-openturns), an implementation written
apart from basin's. Every estimate must lie within 3 of its own standard deviations (on the log
scale, from its reported c.o.v.) of the exact value, and basin's must agree with OpenTURNS'
within 3 combined standard deviations. With calibrated c.o.v.s each such check fails with
probability about 0.3 %; the seeds are fixed, so the outcome is reproducible. Cross-entropy
IS fits one Gaussian and is not run on the ball's complement (a failure set all around the
origin: docs/STATISTICS.md#rare-failures says so). Exit 77 without OpenTURNS.
"""

import math
import sys

import numpy as np

from pysupport import check, finish, setup, skip

exe, scratch, src = setup()
import basin  # noqa: E402

try:
    import openturns as ot
except ImportError:
    skip("python3-openturns is not installed (scripts/setup.sh installs it)")

ot.Log.Show(ot.Log.NONE)


def log_sd(cov):
    return math.sqrt(math.log1p(cov * cov))


def half_space(d, p):
    beta = ot.Normal().computeQuantile(p, True)[0]
    a = np.full(d, 1.0 / math.sqrt(d))
    expr = "(" + "+".join(f"x{i}" for i in range(d)) + f")/sqrt({d})"
    return {"name": f"half-space d={d} P={p:g}", "d": d, "exact": p,
            "g": lambda u: u @ a - beta, "ot": (expr, beta), "ce": True}


def ball_complement(d, p):
    c = ot.ChiSquare(d).computeQuantile(p, True)[0]
    expr = "+".join(f"x{i}^2" for i in range(d))
    return {"name": f"ball complement d={d} P={p:g}", "d": d, "exact": p,
            "g": lambda u: np.einsum("ij,ij->i", u, u) - c, "ot": (expr, c), "ce": False}


def openturns_estimates(case, seed):
    d = case["d"]
    expr, threshold = case["ot"]
    f = ot.SymbolicFunction([f"x{i}" for i in range(d)], [expr])
    event = ot.ThresholdEvent(ot.CompositeRandomVector(f, ot.RandomVector(ot.Normal(d))),
                              ot.GreaterOrEqual(), threshold)
    out = {}
    ot.RandomGenerator.SetSeed(seed)
    ss = ot.SubsetSampling(event)
    ss.setMaximumOuterSampling(1000)
    ss.setConditionalProbability(0.1)
    ss.run()
    r = ss.getResult()
    out["OpenTURNS SubsetSampling"] = (r.getProbabilityEstimate(), r.getCoefficientOfVariation(),
                                       r.getOuterSampling() * r.getBlockSize())
    if case["ce"]:
        ot.RandomGenerator.SetSeed(seed)
        nais = ot.NAIS(event, 0.1)
        nais.setMaximumOuterSampling(1000)
        nais.run()
        r = nais.getResult()
        out["OpenTURNS NAIS"] = (r.getProbabilityEstimate(), r.getCoefficientOfVariation(),
                                 r.getOuterSampling() * r.getBlockSize())
    return out


def basin_estimates(case, seed):
    out = {}
    methods = ["subset_simulation"] + (["cross_entropy_is"] if case["ce"] else [])
    for m in methods:
        e = basin.rare_event(case["g"], case["d"], method=m, seed=seed)
        out["basin " + m] = (e["p"], e["cov"], e["evaluations"])
    return out


print(f"{'limit state':<30} {'estimator':<30} {'P':>11} {'c.o.v.':>7} {'runs':>6}  z")
for case in (half_space(10, 1e-6), half_space(10, 1e-9), ball_complement(6, 1e-6)):
    ours = basin_estimates(case, seed=20261224)
    theirs = openturns_estimates(case, seed=20261224)
    exact = case["exact"]
    for name, (p, cov, runs) in {**ours, **theirs}.items():
        z = abs(math.log(p / exact)) / log_sd(cov) if p > 0 else math.inf
        print(f"{case['name']:<30} {name:<30} {p:11.4g} {cov:7.3f} {runs:6d}  {z:.2f}")
        check(z <= 3.0, f"{case['name']}: {name} gives {p:.4g} (c.o.v. {cov:.3f}), "
                        f"{z:.2f} standard deviations from the exact {exact:g}")
        check(runs <= 10000, f"{case['name']}: {name} used {runs} runs (at most 10^4)")
    p_ot, cov_ot, _ = theirs["OpenTURNS SubsetSampling"]
    for name, (p, cov, _) in ours.items():
        z = abs(math.log(p / p_ot)) / math.hypot(log_sd(cov), log_sd(cov_ot))
        check(z <= 3.0, f"{case['name']}: {name} ({p:.4g}) and OpenTURNS SubsetSampling "
                        f"({p_ot:.4g}) differ by {z:.2f} combined standard deviations")

# The binding refuses what it cannot run, naming it.
for bad, what in ((dict(method="mcmc"), "method"), (dict(dimension=0), "dimension")):
    kw = dict(g=lambda u: u[:, 0] - 5.0, dimension=2, method="subset_simulation")
    kw.update(bad)
    try:
        basin.rare_event(**kw)
        check(False, f"rare_event accepted a bad {what}")
    except ValueError as e:
        check(what in str(e), f"rare_event: the message names the {what}: {e}")
try:
    basin.rare_event(lambda u: np.zeros(3), 2)
    check(False, "rare_event accepted scores of the wrong shape")
except ValueError as e:
    check("one score per point" in str(e), f"rare_event: wrong shape named: {e}")
finish()
