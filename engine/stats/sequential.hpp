// Anytime-valid inference: confidence sequences that may be looked at after every block of runs
// and stopped whenever one likes, at no cost in error rate (docs/STATISTICS.md#anytime-valid).
//
// For a Bernoulli proportion p (P(converged), a failure rate) basin uses the beta-binomial
// mixture martingale (Robbins 1970; Howard, Ramdas, McAuliffe & Sekhon, Ann. Stat. 49 (2021)
// 1055, §3): with S successes in n runs and a Beta(a, b) mixing density,
//
//   M_n(p) = B(a + S, b + n − S) / B(a, b) / (p^S (1 − p)^(n − S)),
//
// a nonnegative martingale with M_0 = 1 under the true p. Ville's inequality gives
// P(∃ n: M_n(p) ≥ 1/α) ≤ α, so C_n = {p : M_n(p) < 1/α} covers p at every n at once with
// probability ≥ 1 − α. C_n is an interval around S/n (M_n is 1 or below at the MLE), found by
// bisection on each side. A fixed-sample interval (Wilson, Clopper–Pearson) does not have this
// property: checked after every block its coverage falls well below its level.
//
// For a difference of two independent proportions the sequence is the difference of the two
// sequences at α/2 each (a union bound): conservative but valid at every n.
#pragma once

#include <cstdint>
#include <vector>

#include "stats/stats.hpp"

namespace basin::stats {

// The mixture of M_n (Jeffreys' Beta(1/2, 1/2) unless given).
struct MixturePrior {
  double a = 0.5, b = 0.5;
};

// C_n for S = `successes` of n runs at level 1 − alpha. n = 0 gives [0, 1].
Interval bernoulli_confidence_sequence(std::uint64_t successes, std::uint64_t n, double alpha,
                                       MixturePrior prior = {});

// ln M_n(p): the evidence against p (≥ ln(1/α) rejects it at level α, at any n).
double bernoulli_log_evidence(std::uint64_t successes, std::uint64_t n, double p,
                              MixturePrior prior = {});

// A sequence for p_A − p_B from two independent streams, valid at every (n_A, n_B).
Interval difference_confidence_sequence(std::uint64_t k_a, std::uint64_t n_a, std::uint64_t k_b,
                                        std::uint64_t n_b, double alpha, MixturePrior prior = {});

// What a sequence says of "P(success) >= q" after `successes` of `n` runs at level
// 1 − alpha: passed (its lower end is at least q), failed (its upper end is below q), or not
// decided yet (`basin run --until decided`).
enum class SequentialVerdict : std::uint8_t { undecided, pass, fail };
SequentialVerdict sequential_verdict(std::uint64_t successes, std::uint64_t n, double q,
                                     double alpha);
const char* verdict_name(SequentialVerdict v);  // "undecided", "pass", "fail"

// The anytime-valid upper bound of the q-quantile of `x` (NaN counts as +inf): x_(j) for the
// least j whose sequence C_n(j of n) has its lower end at or above q (`least` = j), +inf
// (and `least` = n + 1) when no j is enough. "The q-quantile <= v" passes exactly when the bound
// is <= v, which is sequential_verdict's pass for the indicator x <= v.
struct SequentialQuantileBound {
  double bound = 0.0;
  std::uint64_t least = 0;
};
SequentialQuantileBound sequential_quantile_bound(std::vector<double> x, double q, double alpha);

}  // namespace basin::stats
