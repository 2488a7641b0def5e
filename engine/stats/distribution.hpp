// Distribution-free statistics of one continuous per-run metric: quantiles with confidence
// intervals from order statistics, a quantile bound decided by the count of runs that exceed
// it, and the two-sample Mann–Whitney test with a bootstrap interval of a quantile difference.
// Pure functions of their arguments (the bootstrap is seeded by the caller), safe from any
// thread. docs/STATISTICS.md ("Distributions of a metric", "Requirements on a metric") says
// how `basin inspect`, `basin check` and `basin compare` use them.
//
// Conventions as in stats/stats.hpp: `confidence` in (0, 1); arguments outside their domain
// throw std::invalid_argument.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "stats/stats.hpp"

namespace basin::stats {

// One quantile of a sample with its two-sided distribution-free confidence interval.
struct QuantileCI {
  double p = 0.5;         // the quantile's level, in (0, 1)
  double estimate = 0.0;  // stats::quantile (type 7); NaN for an empty sample
  // [X_(l), X_(u)], the equal-tailed order-statistic interval: l is the largest rank with
  // P(Binom(n, p) ≤ l − 1) ≤ (1 − c)/2, u the smallest with P(Binom(n, p) ≥ u) ≤ (1 − c)/2.
  // Then P(X_(l) ≤ ξ_p ≤ X_(u)) ≥ c for any distribution. When no rank l ≥ 1 (no u ≤ n)
  // qualifies the sample is too small for that end: it is −inf (+inf) and low_bounded
  // (high_bounded) is false.
  double low = 0.0, high = 0.0;
  bool low_bounded = false, high_bounded = false;
};

// Order-statistic interval of the p-quantile of a sorted sample without NaN (as QuantileCI).
QuantileCI quantile_ci(const std::vector<double>& sorted, double p, double confidence);

// The smallest n for which quantile_ci at p has both ends bounded: (1 − p)^n ≤ (1 − c)/2 and
// p^n ≤ (1 − c)/2. 0.9973 at 0.95 needs n ≥ 1365; 0.99 at 0.95 needs 368.
std::uint64_t min_n_two_sided(double p, double confidence);

// The quantile levels `basin inspect` reports for every metric.
inline constexpr std::array<double, 4> kReportedQuantiles{0.5, 0.95, 0.99, 0.9973};

// The distribution of a metric over the runs where it is defined (NaN values are left out and
// counted in n_undefined).
struct MetricSummary {
  std::uint64_t n = 0;                // finite or infinite values
  std::uint64_t n_undefined = 0;      // NaN values (the metric is not defined for that run)
  double mean = 0.0, max = 0.0;       // NaN for n = 0; mean is +inf when a value is
  std::vector<QuantileCI> quantiles;  // at kReportedQuantiles
};
MetricSummary summarize(std::vector<double> values, double confidence);

// "Quantile q of the distribution is at most `bound`", decided by the exceedances
// E = #{X_i > bound} among the n runs, NaN counting as an exceedance (an unknown value is the
// worst case). Under the hypothesis that the requirement fails, P(X > bound) ≥ 1 − q and E is
// at least Binom(n, 1 − q) stochastically, so passing when P(Binom(n, 1 − q) ≤ E) ≤ 1 − c
// wrongly passes a failing requirement with probability at most 1 − c (the one-sided
// Clopper–Pearson upper bound of P(X > bound) is below 1 − q). It is the same verdict as
// comparing quantile_upper_bound with the bound. q = 1 is the sample maximum: pass when E = 0,
// without a confidence (p_value 0 or 1).
struct ExceedanceTest {
  std::uint64_t n = 0, exceedances = 0;
  std::uint64_t allowed = 0;  // the largest E that passes (0 with nothing allowed)
  bool any_allowed = false;   // false when even E = 0 fails (n too small for q at c)
  double p_value = 1.0;       // P(Binom(n, 1 − q) ≤ E)
  bool pass = false;
};
ExceedanceTest quantile_bound_test(const std::vector<double>& values, double q, double bound,
                                   double confidence);

// Number of bootstrap resamples of mann_whitney's quantile-difference intervals.
inline constexpr std::uint64_t kBootstrapReplicates = 2000;
inline constexpr std::uint64_t kBootstrapSeed = 0x6d77'6274'7374'3235ULL;

// Percentile-bootstrap interval of quantile_p(a) − quantile_p(b): each sample resampled with
// replacement `replicates` times (a fixed seed, so a comparison is reproducible), the interval
// the (1 − c)/2 and (1 + c)/2 quantiles of the resampled differences. NaN values are dropped;
// an empty sample gives [NaN, NaN].
Interval bootstrap_quantile_difference(const std::vector<double>& a, const std::vector<double>& b,
                                       double p, double confidence,
                                       std::uint64_t replicates = kBootstrapReplicates,
                                       std::uint64_t seed = kBootstrapSeed);

// Two-sided Mann–Whitney (Wilcoxon rank-sum) test of "P(A > B) = P(B > A)", by the normal
// approximation of U with the tie correction of its variance and a continuity correction of
// 1/2 (scipy.stats.mannwhitneyu(method='asymptotic', use_continuity=True)). statistic =
// P(A > B) + ½ P(A = B), the U of A over n_a n_b (0.5: no shift). NaN values are dropped; an
// empty sample gives statistic NaN and p = 1. Valid for n_a, n_b ≥ 8 or so, which the caller
// requires (kMinPerGroup).
inline constexpr std::uint64_t kMinPerGroup = 8;
TestResult mann_whitney(std::vector<double> a, std::vector<double> b);

}  // namespace basin::stats
