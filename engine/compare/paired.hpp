// `basin compare --paired A.h5 B.h5`: two studies that share the seed draw the same initial
// conditions for sample i (common random numbers), so sample i of A and sample i of B form a
// pair that differs only in what the two studies change (a law, a gain, a perturbation). The
// paired tests use that: McNemar's exact test on converged / not per pair and the Wilcoxon
// signed-rank test on the paired settling times, Holm-corrected over the sweep rows.
// docs/STATISTICS.md ("Paired comparison") explains the checks and the decisions for users.
//
// The statistics (namespace basin::paired) are pure functions of their arguments, like those of
// stats/stats.hpp, whose intervals and Holm correction they reuse; loading and the pairing
// check read the two results files.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "compare/compare.hpp"
#include "stats/stats.hpp"

namespace basin {
namespace paired {

// McNemar's exact test of "A and B converge equally often" from the discordant pairs: b pairs
// where only A converged, c where only B did. Under the null hypothesis b is Binom(b + c, 1/2)
// given b + c, and the two-sided p-value is min(1, 2 P(X ≤ min(b, c))), which for p = 1/2 is
// the sum of every outcome at most as probable as the observed one (scipy.stats.binomtest and
// R's binom.test give the same). No mid-p. statistic = b. b + c = 0 gives p = 1.
stats::TestResult mcnemar_exact(std::uint64_t b, std::uint64_t c);

// Confidence interval of p_A − p_B = (b − c)/n for paired proportions by Newcombe's
// square-and-add method with Wilson intervals and the correlation correction of Newcombe
// (1998, "Improved confidence intervals for the difference between binomial proportions based
// on paired data", method 10). `both` = a, `a_only` = b, `b_only` = c, `neither` = d of the
// paired 2 × 2 table. n = 0 gives [−1, 1].
stats::Interval newcombe_paired_difference(std::uint64_t both, std::uint64_t a_only,
                                           std::uint64_t b_only, std::uint64_t neither,
                                           double confidence);

// Up to this many nonzero differences the Wilcoxon p-value is exact.
inline constexpr std::size_t kWilcoxonExactLimit = 50;

// Wilcoxon signed-rank test of "the paired differences d are symmetric about 0", two-sided.
// Zero differences are dropped (Wilcoxon's convention, scipy's zero_method = "wilcox"); the
// others are ranked by |d| with midranks for ties. statistic = W+, the sum of the ranks of the
// positive differences. The p-value is
//  * exact for n ≤ kWilcoxonExactLimit nonzero differences: the distribution of W+ over the 2^n
//    sign assignments of the observed (mid)ranks, by a recursion over the ranks — with ties it
//    is the exact distribution conditional on the tie pattern; without ties it equals
//    scipy.stats.wilcoxon(d, method='exact'): p = min(1, 2 min(P(W+ ≤ w), P(W+ ≥ w)));
//  * otherwise the normal approximation with the tie correction of the variance and a
//    continuity correction of 1/2: z = max(0, |W+ − n(n+1)/4| − 1/2) / σ,
//    σ² = n(n+1)(2n+1)/24 − Σ(t³ − t)/48 over tie groups of size t, p = 2 (1 − Φ(z)), as
//    scipy.stats.wilcoxon(d, method='approx', correction=True).
// NaN values are dropped. No nonzero difference gives W+ = 0, p = 1.
stats::TestResult wilcoxon_signed_rank(const std::vector<double>& d);

// Hodges–Lehmann estimate of the centre of a symmetric distribution: the median of the
// n(n + 1)/2 Walsh averages (d_i + d_j)/2, i ≤ j (zeros included). Computed in O(n log n +
// 64 n) by bisection over the ordered doubles, without forming the averages. NaN for an empty
// sample; NaN values are dropped.
double hodges_lehmann(std::vector<double> d);

// Distribution-free interval of the centre of a symmetric distribution that goes with the
// Hodges–Lehmann estimate (Hollander & Wolfe, Nonparametric Statistical Methods, 3.2): with the
// N = n(n + 1)/2 ordered Walsh averages W_(1) ≤ … ≤ W_(N) and k the largest rank with
// P(W+ ≤ k − 1) ≤ (1 − c)/2 under the null distribution of the signed-rank statistic (exact for
// n ≤ kWilcoxonExactLimit, otherwise k = ⌊N/2 − z σ⌋ with σ² = n(n+1)(2n+1)/24), the interval
// is [W_(k), W_(N−k+1)]. Without such a k (n ≤ 5 at 95 %) it is [−inf, +inf]. Zeros are kept, as
// for the estimate; NaN values are dropped; an empty sample gives [NaN, NaN].
stats::Interval hodges_lehmann_interval(std::vector<double> d, double confidence);

}  // namespace paired

// What the paired comparison reads from one results file: the outcome data of `compare` and
// the sample index of every row (the pairing key is (sweep_index, index)).
struct PairedData {
  StudyData data;
  std::vector<std::int64_t> index;  // /samples/index
};

// Reads a complete results file (as load_study_data, whose errors it throws) and its index.
PairedData load_paired_data(const std::string& h5_path);

// Whether two files are paired, and what the check compared.
struct PairingCheck {
  bool paired = false;
  std::string mismatch;                     // the first reason they are not paired
  std::vector<std::string> checked_fields;  // /samples fields compared byte for byte per pair
  struct Unchecked {
    std::string field;   // e.g. "inertia"
    std::string reason;  // e.g. "plant.inertia differs: it is part of what the pair compares"
  };
  std::vector<Unchecked> unchecked_fields;  // sampled inputs left out of the check, and why
};

// The pairing check: the same seed, the same sweep parameter and number of sweep values, the
// same number of rows and the same (sweep_index, index) in every row, and, in every row, the
// initial conditions alpha0, beta0, omega_rel0 byte for byte; also inertia, wheel_inertia and
// wheel_momentum0 when both files store them and both configs draw them from the same
// distribution (their config keys are equal), since the same seed must then draw the same
// values. The inputs are compared in blocks straight from the two files (memory stays flat).
// Throws std::runtime_error when a file cannot be read.
PairingCheck check_pairing(const PairedData& a, const PairedData& b);

// One paired 2 × 2 table of converged / not, with its intervals, and the paired settling times.
struct PairedRow {
  int sweep_index = -1;  // -1: the whole study (without a sweep), or all rows pooled
  double sweep_value_a = 0.0, sweep_value_b = 0.0;
  std::uint64_t pairs = 0;
  std::uint64_t both = 0, a_only = 0, b_only = 0, neither = 0;  // a_only = b, b_only = c
  stats::Interval ci_a, ci_b;  // Clopper–Pearson of P_A and P_B at `confidence`
  stats::Interval ci_diff;     // Newcombe paired interval of P_A − P_B at `confidence`
  // Settling times of the pairs where both converged, d = t_A − t_B [s].
  std::uint64_t settle_pairs = 0, settle_nonzero = 0;
  double median_difference = 0.0, hodges_lehmann = 0.0;  // [s]; NaN without pairs
};

// A pair whose outcomes disagree on converged / not: `row` is the row of /samples in both files,
// the ROW of `basin replay A.h5 ROW` and `basin replay B.h5 ROW`.
struct DiscordantPair {
  std::uint64_t row = 0;
  int sweep_index = 0;
  std::int64_t index = 0;
  int outcome_a = 0, outcome_b = 0;
  double t_settle_a = 0.0, t_settle_b = 0.0;  // NaN unless converged
};

struct PairedReport {
  std::string a_path, b_path;
  double alpha = 0.01;
  double confidence = 0.99;  // of the intervals: 1 − alpha
  std::uint64_t seed = 0;
  PairingCheck pairing;
  // Every config field that differs: what the pair compares (or a warning for computation).
  std::vector<Difference> differences;
  std::string criteria_a, criteria_b;  // criteria_text of each study
  std::string sweep_parameter;
  // One row per sweep row; with a sweep also the pooled row (sweep_index -1) last.
  std::vector<PairedRow> rows;
  // "p_converged" (mcnemar_exact) and "t_settle" (wilcoxon_signed_rank) of every row, Holm-
  // adjusted together; sweep_index -1 is the whole study or the pooled rows.
  std::vector<CompareTest> tests;
  std::vector<DiscordantPair> discordant;  // every discordant pair, in row order
  // The Wilcoxon signed-rank test of every continuous metric but t_settle (model/metrics.hpp)
  // over the pairs where both runs define it, per row as `rows`, with the Hodges–Lehmann
  // estimate of A − B and its interval (CompareTest::shifts, "hodges_lehmann"); Holm-adjusted
  // together with `tests`.
  std::vector<CompareTest> metric_tests;
  bool significant_any = false;
};

// Runs the paired tests when `pairing.paired`; otherwise returns the report with no rows, no
// tests and no pairs. alpha in (0, 1).
PairedReport compare_paired(const PairedData& a, const PairedData& b, double alpha,
                            PairingCheck pairing);
// The readable report; lists at most `list` discordant pairs.
std::string format_paired(const PairedReport& report, std::size_t list);
// Stable JSON, one object; lists at most `list` discordant pairs (all without a limit).
std::string paired_json(const PairedReport& report, std::optional<std::size_t> list);

}  // namespace basin
