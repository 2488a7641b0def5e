// Statistics over run results: binomial confidence intervals, quantiles, two-sample tests,
// multiple-testing correction and run planning. Pure functions of their arguments, no I/O and
// no global state, safe to call from any thread.
//
// The distributions come from Boost.Math (binomial, beta via ibeta_inv, hypergeometric,
// chi-squared, normal). Boost 1.74 has no Kolmogorov distribution, so kolmogorov_q below
// implements its two classical series itself. docs/STATISTICS.md explains every test, its
// assumptions and how `basin compare`, `basin check` and `basin plan` use them.
//
// Conventions: `confidence` is in (0, 1) (e.g. 0.95); a count k is at most its n. Arguments
// outside their domain throw std::invalid_argument (a programming error of the caller or
// invalid user input that the CLI edge should have rejected).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "model/keywords.hpp"

namespace basin::stats {

struct Interval {
  double low = 0, high = 1;
};

// Two-sided Wilson score interval for a binomial proportion k/n. n = 0 gives [0, 1].
Interval wilson(std::uint64_t k, std::uint64_t n, double confidence);

// Two-sided exact (Clopper–Pearson) interval: each tail has probability at most
// (1 − confidence)/2. Computed with boost::math::ibeta_inv. n = 0 gives [0, 1].
Interval clopper_pearson(std::uint64_t k, std::uint64_t n, double confidence);
// One-sided exact bounds: P(p < lower) ≤ 1 − confidence, P(p > upper) ≤ 1 − confidence.
// lower is 0 for k = 0, upper is 1 for k = n. Example: k = n = 59 at 0.95 gives
// lower = 0.05^(1/59) = 0.95048, which is why 59 clean runs demonstrate "95 % at 95 %".
double clopper_pearson_lower(std::uint64_t k, std::uint64_t n, double confidence);
double clopper_pearson_upper(std::uint64_t k, std::uint64_t n, double confidence);

// Sample quantile with linear interpolation between order statistics (Hyndman–Fan type 7,
// the default of R, numpy and Excel). NaN values are ignored; +inf is a value like any other.
// Returns NaN for an empty sample. p in [0, 1].
double quantile(std::vector<double> values, double p);

struct TestResult {
  std::string name;
  double statistic = 0;
  double p_value = 1;
  std::string detail;  // how the p-value was obtained, and notes (e.g. small expected counts)
};

// Two-sided Fisher exact test of p1 = p2 for k1/n1 against k2/n2, conditional on the total
// number of successes (hypergeometric null, boost::math::hypergeometric_distribution). The
// two-sided p-value sums all tables no more probable than the observed one (relative
// tolerance 1e-7, as in R's fisher.test). statistic = k1/n1 − k2/n2. Conservative: its size
// is at most, and often well below, the nominal level.
TestResult fisher_exact(std::uint64_t k1, std::uint64_t n1, std::uint64_t k2, std::uint64_t n2);

// Confidence interval of p1 − p2 by Newcombe's hybrid score method (Newcombe 1998, method 10),
// built from the two Wilson intervals. An empty sample gives [−1, 1].
Interval newcombe_difference(std::uint64_t k1, std::uint64_t n1, std::uint64_t k2, std::uint64_t n2,
                             double confidence);

// Number of Monte Carlo tables of outcome_homogeneity when its expected counts are small.
inline constexpr std::uint64_t kHomogeneityReplicates = 9999;
// Fixed seed of those tables, so that a comparison is reproducible.
inline constexpr std::uint64_t kHomogeneitySeed = 0x6261'7369'6e31'3937ULL;

// Test that two samples have the same distribution over the six outcome codes (2 × K
// contingency table; categories empty in both samples are dropped). statistic = Pearson's X²
// with K − 1 degrees of freedom. When every expected count is ≥ 5 the p-value is the
// chi-squared tail (boost::math::chi_squared). Otherwise the asymptotics cannot be trusted and
// the p-value is a Monte Carlo conditional test: `replicates` random tables with the observed
// margins (multivariate hypergeometric, seeded with kHomogeneitySeed), p = (1 + #{X²* ≥ X²})
// / (replicates + 1) — exactly valid for any number of replicates, as R's
// chisq.test(simulate.p.value = TRUE). `detail` says which one was used.
// Runs per outcome code (model/keywords.hpp).
using OutcomeCounts = std::array<std::uint64_t, kOutcomeCount>;
TestResult outcome_homogeneity(const OutcomeCounts& a, const OutcomeCounts& b,
                               std::uint64_t replicates = kHomogeneityReplicates);

// Survival function of the Kolmogorov distribution, Q(λ) = P(K > λ)
//   = 2 Σ_{k≥1} (−1)^{k−1} exp(−2k²λ²)                      (λ ≥ 1.18)
//   = 1 − (√(2π)/λ) Σ_{k≥1} exp(−(2k−1)² π² / (8λ²))         (λ < 1.18)
// (both series converge fast on their side). Not in Boost 1.74, so implemented here.
double kolmogorov_q(double lambda);

// Two-sample Kolmogorov–Smirnov test, two-sided. statistic D = sup |F_a − F_b| with ties
// handled (the ECDFs are compared only after whole tie blocks). NaN values are dropped.
// The p-value P(D* ≥ D) is
//  * exact when n_a·n_b ≤ kKsExactLimit: the permutation distribution of the labels,
//    conditional on the pooled tie pattern, by the lattice-path recursion (without ties this
//    is the classical exact null distribution, as scipy.stats.ks_2samp(method='exact'));
//  * otherwise asymptotic: Q((√nₑ + 0.12 + 0.11/√nₑ) D), nₑ = n_a n_b/(n_a + n_b)
//    (Stephens' small-sample correction), which is conservative under ties.
// An empty sample gives D = 0, p = 1. The recursion costs O(n_a n_b) operations (about 2 ms
// at the limit), so the exact p-value is used far beyond the 10^4 cells scipy's default does.
inline constexpr std::uint64_t kKsExactLimit = 1000000;
TestResult ks_two_sample(std::vector<double> a, std::vector<double> b);

// Holm–Bonferroni step-down adjusted p-values, in the order of p. Rejecting every hypothesis
// with adjusted p ≤ α controls the family-wise error rate at α. NaN entries stay NaN and do
// not count as hypotheses.
std::vector<double> holm(const std::vector<double>& p);

// Smallest number of runs n such that observing at most `failures` failures in n runs
// demonstrates P(success) ≥ p at the given confidence, i.e. P(Binom(n, 1 − p) ≤ failures)
// ≤ 1 − confidence (the one-sided Clopper–Pearson lower bound of (n − failures)/n is ≥ p).
// 0 failures: 95 %/95 % → 59, 99 %/95 % → 299. p, confidence in (0, 1).
std::uint64_t plan_runs(double p, double confidence, std::uint64_t failures);

// One-sided upper confidence bound for the q-quantile ξ_q of the distribution a sample came
// from: the order statistic X_(r) with the smallest r such that P(Binom(n, q) ≤ r − 1) ≥
// confidence, so P(X_(r) ≥ ξ_q) ≥ confidence for any distribution (conservative when it is
// discrete). Returns +inf when no r ≤ n suffices (n too small: n < ln(1−c)/ln(q) for the
// maximum). NaN values count as +inf (a value that is unknown is taken as the worst case).
double quantile_upper_bound(std::vector<double> values, double q, double confidence);

}  // namespace basin::stats
