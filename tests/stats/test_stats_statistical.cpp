// Validation of the statistical tests of stats/stats and of `basin compare` itself
// (docs/STATISTICS.md: "verdicts whose error rates are measured, not assumed"). For each test, R
// repetitions on synthetic data drawn from ONE distribution measure the false-alarm rate at A =
// 0.05, and repetitions on data with a known shift measure the power. Coverage of the intervals and
// of the order-statistic bound is computed exactly by enumeration where possible and checked by
// simulation otherwise.
//
// How the assertions can fail by chance (every generator has a fixed seed, so a given build
// either passes or fails deterministically; these are the probabilities over seeds):
//  * size_at_most(x, R, A) asserts that the two-sided 99.9 % Clopper–Pearson interval of the
//    rejection rate x/R reaches down to A. If the true size is ≤ A this fails with probability
//    ≤ 0.0005.
//  * not_too_conservative(x, R, f) asserts that the interval reaches up to f (well below the
//    size the test should have); false failure ≤ 0.0005 if the true size is ≥ f.
//  * power_at_least(x, R, q) asserts that the observed power x/R is ≥ q = 0.9; the shifts are
//    chosen so that the true power is ≥ 0.97 (measured 0.98–1.00), where a false failure has
//    probability ≤ P(Binom(150, 0.97) < 135) = 1.3e-5 for the smallest R used.
//  * coverage_at_least(x, R, c) asserts that the interval of a coverage rate reaches up to c;
//    false failure ≤ 0.0005 if the true coverage is ≥ c.
// With about 25 such assertions the chance of any false failure for a random seed is below
// 1.5 % (union bound).
#include <algorithm>
#include <array>
#include <boost/math/distributions/binomial.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "compare/compare.hpp"
#include "stats/stats.hpp"

using namespace basin;
using namespace basin::stats;

namespace {

constexpr double kA = 0.05;       // nominal level of every test here
constexpr double kCheck = 0.999;  // confidence of the interval each assertion uses

// Every measured rate is printed (visible with `ctest -V` or by running the executable), so
// that the numbers quoted in docs/STATISTICS.md can be measured again.
void report(const char* what, std::uint64_t x, std::uint64_t r) {
  const Interval ci = clopper_pearson(x, r, kCheck);
  std::printf("  %-12s %5llu / %5llu = %.4f  99.9%% CI [%.4f, %.4f]\n", what,
              static_cast<unsigned long long>(x), static_cast<unsigned long long>(r),
              double(x) / double(r), ci.low, ci.high);
}

void size_at_most(std::uint64_t x, std::uint64_t r, double a) {
  report("false alarm", x, r);
  const Interval ci = clopper_pearson(x, r, kCheck);
  INFO("rejections " << x << " / " << r << " = " << double(x) / double(r) << ", 99.9% CI ["
                     << ci.low << ", " << ci.high << "], nominal " << a);
  CHECK(ci.low <= a);
}

void not_too_conservative(std::uint64_t x, std::uint64_t r, double floor) {
  const Interval ci = clopper_pearson(x, r, kCheck);
  INFO("rejections " << x << " / " << r << ", 99.9% CI [" << ci.low << ", " << ci.high
                     << "], floor " << floor);
  CHECK(ci.high >= floor);
}

void power_at_least(std::uint64_t x, std::uint64_t r, double q) {
  report("power", x, r);
  INFO("detections " << x << " / " << r << " = " << double(x) / double(r) << ", required " << q);
  CHECK(double(x) >= q * double(r));
}

void coverage_at_least(std::uint64_t x, std::uint64_t r, double c) {
  report("coverage", x, r);
  const Interval ci = clopper_pearson(x, r, kCheck);
  INFO("covered " << x << " / " << r << " = " << double(x) / double(r) << ", 99.9% CI [" << ci.low
                  << ", " << ci.high << "], nominal " << c);
  CHECK(ci.high >= c);
}

std::uint64_t binomial(std::mt19937_64& rng, std::uint64_t n, double p) {
  return std::binomial_distribution<std::uint64_t>(n, p)(rng);
}

// Counts of n draws over the six outcome codes with probabilities `prob`.
basin::stats::OutcomeCounts multinomial(std::mt19937_64& rng, std::uint64_t n,
                                        const std::array<double, 6>& prob) {
  basin::stats::OutcomeCounts c{};
  std::discrete_distribution<int> d(prob.begin(), prob.end());
  for (std::uint64_t i = 0; i < n; ++i) ++c[static_cast<std::size_t>(d(rng))];
  return c;
}

std::vector<double> normals(std::mt19937_64& rng, std::size_t n, double mean) {
  std::normal_distribution<double> g(mean, 1.0);
  std::vector<double> v(n);
  for (double& x : v) x = g(rng);
  return v;
}

}  // namespace

TEST_CASE("Fisher exact test: exact size by enumeration never exceeds the level",
          "[stats][statistical]") {
  // size(p) = Σ_{k1,k2} P(k1) P(k2) 1[p-value ≤ A] under Binom(50, p) × Binom(50, p),
  // computed exactly: no randomness, so no false alarm. Fisher's test is conservative: its
  // size is below A, far below it near p = 0 or 1 (measured: 0.032 at p = 0.5, 0.021 at 0.8,
  // 0.0072 at 0.95), which is why `compare` needs somewhat more data to see a shift than an
  // asymptotically exact test would.
  for (double p : {0.5, 0.8, 0.95}) {
    const boost::math::binomial_distribution<double> b(50, p);
    double size = 0;
    for (std::uint64_t k1 = 0; k1 <= 50; ++k1) {
      for (std::uint64_t k2 = 0; k2 <= 50; ++k2) {
        if (fisher_exact(k1, 50, k2, 50).p_value <= kA) {
          size += boost::math::pdf(b, double(k1)) * boost::math::pdf(b, double(k2));
        }
      }
    }
    CAPTURE(p, size);
    std::printf("  Fisher exact size at n = 50, p = %.2f: %.4f\n", p, size);
    CHECK(size <= kA);
    if (p <= 0.8) CHECK(size >= 0.2 * kA);  // conservative, not degenerate
  }
}

TEST_CASE("Fisher exact test: false-alarm rate and power by simulation", "[stats][statistical]") {
  std::mt19937_64 rng(20240501);
  const std::uint64_t R = 2000;
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    const std::uint64_t k1 = binomial(rng, 200, 0.9), k2 = binomial(rng, 150, 0.9);
    rejections += fisher_exact(k1, 200, k2, 150).p_value <= kA;
  }
  size_at_most(rejections, R, kA);
  // Power: P(converged) 0.90 against 0.78 with 300 runs each (true power ≈ 0.98).
  const std::uint64_t R2 = 500;
  std::uint64_t detections = 0;
  for (std::uint64_t r = 0; r < R2; ++r) {
    const std::uint64_t k1 = binomial(rng, 300, 0.9), k2 = binomial(rng, 300, 0.78);
    detections += fisher_exact(k1, 300, k2, 300).p_value <= kA;
  }
  power_at_least(detections, R2, 0.9);
}

TEST_CASE("Outcome homogeneity: false-alarm rate and power, chi-squared regime",
          "[stats][statistical]") {
  // Expected counts ≥ 20: the chi-squared p-value is used; asymptotically exact, so the rate
  // should be close to A from both sides.
  std::mt19937_64 rng(314159);
  const std::array<double, 6> p0 = {0.70, 0.15, 0.10, 0.05, 0, 0};
  const std::uint64_t R = 2000;
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    const TestResult t = outcome_homogeneity(multinomial(rng, 400, p0), multinomial(rng, 400, p0));
    REQUIRE(t.detail.rfind("chi-squared", 0) == 0);
    rejections += t.p_value <= kA;
  }
  size_at_most(rejections, R, kA);
  not_too_conservative(rejections, R, 0.5 * kA);
  // Power against a shift of 0.15 out of the converged category (true power 0.98, measured
  // with scipy.stats.chi2_contingency over 1000 repetitions).
  const std::array<double, 6> p1 = {0.55, 0.22, 0.14, 0.09, 0, 0};
  const std::uint64_t R2 = 500;
  std::uint64_t detections = 0;
  for (std::uint64_t r = 0; r < R2; ++r) {
    detections +=
        outcome_homogeneity(multinomial(rng, 400, p1), multinomial(rng, 400, p0)).p_value <= kA;
  }
  power_at_least(detections, R2, 0.9);
}

TEST_CASE("Outcome homogeneity: false-alarm rate, Monte Carlo regime", "[stats][statistical]") {
  // Rare outcomes (expected counts down to 1.6): the Monte Carlo conditional test is used.
  // Its p-value (1 + #{X²* ≥ X²}) / (B + 1) is valid for every number B of tables, so the
  // repetitions here use B = 1999 to afford R = 2000 (the production B = 9999 only refines the
  // p-value; test_stats checks it against full enumeration). It is exact up to the
  // discreteness of X², so the rate is at most A and not far below it. Measured separately
  // over 5000 repetitions: 0.042 and 0.046 (B = 999, two seeds), 0.0485 (R = 2000, B = 9999).
  std::mt19937_64 rng(271828);
  const std::array<double, 6> p0 = {0.85, 0.08, 0.05, 0.02, 0, 0};
  const std::uint64_t R = 2000;
  std::uint64_t rejections = 0, monte_carlo = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    const TestResult t =
        outcome_homogeneity(multinomial(rng, 80, p0), multinomial(rng, 80, p0), 1999);
    monte_carlo += t.detail.rfind("Monte Carlo", 0) == 0;
    rejections += t.p_value <= kA;
  }
  // A few repetitions draw no run of the rarest outcome and then have all expected counts ≥ 5.
  CHECK(monte_carlo >= R * 95 / 100);
  size_at_most(rejections, R, kA);
  not_too_conservative(rejections, R, 0.25 * kA);
}

TEST_CASE("KS test: false-alarm rate and power, exact regime", "[stats][statistical]") {
  // 40 × 50 normal samples, exact p-values. D is discrete, so the size is the largest
  // attainable p-value ≤ A: close to, not above, A.
  std::mt19937_64 rng(1618);
  const std::uint64_t R = 2000;
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    rejections += ks_two_sample(normals(rng, 40, 0.0), normals(rng, 50, 0.0)).p_value <= kA;
  }
  size_at_most(rejections, R, kA);
  not_too_conservative(rejections, R, 0.5 * kA);
  // A shift of 1.0 standard deviation (true power ≈ 0.99).
  const std::uint64_t R2 = 500;
  std::uint64_t detections = 0;
  for (std::uint64_t r = 0; r < R2; ++r) {
    detections += ks_two_sample(normals(rng, 40, 1.0), normals(rng, 50, 0.0)).p_value <= kA;
  }
  power_at_least(detections, R2, 0.9);
}

TEST_CASE("KS test: false-alarm rate with heavy ties (conditional exact)", "[stats][statistical]") {
  // Settling times quantised to 0.25 s (about 12 distinct values in 70): the permutation
  // p-value conditional on the ties keeps the size near A, where the continuous null
  // distribution would make the test very conservative.
  std::mt19937_64 rng(4242);
  std::exponential_distribution<double> e(1.0);
  auto sample = [&](std::size_t n) {
    std::vector<double> v(n);
    for (double& x : v) x = std::floor(4.0 * e(rng)) / 4.0;
    return v;
  };
  const std::uint64_t R = 2000;
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r)
    rejections += ks_two_sample(sample(30), sample(40)).p_value <= kA;
  size_at_most(rejections, R, kA);
  not_too_conservative(rejections, R, 0.5 * kA);
}

TEST_CASE("KS test: false-alarm rate and power, asymptotic regime", "[stats][statistical]") {
  // 1100 × 1100 > kKsExactLimit: the Stephens-corrected Kolmogorov tail is used.
  std::mt19937_64 rng(5772);
  const std::uint64_t R = 1000;
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    const TestResult t = ks_two_sample(normals(rng, 1100, 0.0), normals(rng, 1100, 0.0));
    REQUIRE(t.detail.rfind("asymptotic", 0) == 0);
    rejections += t.p_value <= kA;
  }
  size_at_most(rejections, R, kA);
  not_too_conservative(rejections, R, 0.5 * kA);
  // A shift of 0.2 standard deviations (true power ≈ 0.99).
  const std::uint64_t R2 = 200;
  std::uint64_t detections = 0;
  for (std::uint64_t r = 0; r < R2; ++r) {
    detections += ks_two_sample(normals(rng, 1100, 0.2), normals(rng, 1100, 0.0)).p_value <= kA;
  }
  power_at_least(detections, R2, 0.9);
}

TEST_CASE("Interval coverage, exact by enumeration", "[stats][statistical]") {
  // coverage(p) = Σ_k P(k) 1[p ∈ CI(k)] over a grid of p. Clopper–Pearson is exact: its
  // coverage is ≥ nominal at every p (no tolerance beyond rounding). Wilson's is not
  // guaranteed: it oscillates around nominal with dips to about 0.93 (Brown, Cai & DasGupta,
  // Stat. Sci. 16, 2001); assert its mean over the grid ≥ nominal − 0.005 and its minimum ≥
  // 0.92 (measured with scipy: means 0.954, 0.952, 0.950 and minima 0.925, 0.933, 0.933
  // for n = 20, 59, 200).
  for (std::uint64_t n : {20u, 59u, 200u}) {
    double wilson_sum = 0, wilson_min = 1, cp_min = 1, lower_min = 1;
    int grid = 0;
    for (int g = 1; g <= 99; ++g, ++grid) {
      const double p = g / 100.0;
      const boost::math::binomial_distribution<double> b(double(n), p);
      double cw = 0, ccp = 0, clow = 0;
      for (std::uint64_t k = 0; k <= n; ++k) {
        const double pk = boost::math::pdf(b, double(k));
        const Interval w = wilson(k, n, 0.95);
        const Interval c = clopper_pearson(k, n, 0.95);
        if (w.low <= p && p <= w.high) cw += pk;
        if (c.low <= p && p <= c.high) ccp += pk;
        if (clopper_pearson_lower(k, n, 0.95) <= p) clow += pk;
      }
      wilson_sum += cw;
      wilson_min = std::min(wilson_min, cw);
      cp_min = std::min(cp_min, ccp);
      lower_min = std::min(lower_min, clow);
    }
    CAPTURE(n, wilson_sum / grid, wilson_min, cp_min, lower_min);
    std::printf(
        "  n = %3llu: Wilson mean %.4f min %.4f; Clopper-Pearson min %.4f; one-sided "
        "lower min %.4f\n",
        static_cast<unsigned long long>(n), wilson_sum / grid, wilson_min, cp_min, lower_min);
    CHECK(cp_min >= 0.95 - 1e-12);
    CHECK(lower_min >= 0.95 - 1e-12);  // the bound `basin check` uses
    CHECK(wilson_sum / grid >= 0.945);
    CHECK(wilson_min >= 0.92);
  }
}

TEST_CASE("Interval and order-statistic bound coverage by simulation", "[stats][statistical]") {
  std::mt19937_64 rng(8128);
  const std::uint64_t R = 2000;
  // The one-sided lower bound `check` uses for P(converged), at n = 59 and p = 0.95, where it
  // is tight: it misses p only when all 59 runs succeed (L = 0.9505 > 0.95), so the exact
  // coverage is 1 − 0.95^59 = 0.9515.
  std::uint64_t covered = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    covered += clopper_pearson_lower(binomial(rng, 59, 0.95), 59, 0.95) <= 0.95;
  }
  coverage_at_least(covered, R, 0.95);
  // Wilson two-sided at n = 100, p = 0.3, one of its dips: the exact coverage is 0.9372
  // (scipy enumeration), below nominal, and the simulation must agree with it.
  covered = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    const Interval w = wilson(binomial(rng, 100, 0.3), 100, 0.95);
    covered += w.low <= 0.3 && 0.3 <= w.high;
  }
  const Interval ci = clopper_pearson(covered, R, kCheck);
  report("coverage", covered, R);
  CHECK(ci.low <= 0.9372);
  CHECK(ci.high >= 0.9372);
  // The upper bound of the 0.9-quantile of 100 exponential settling times at 95 %: the true
  // quantile is ln 10; exact coverage is P(Binom(100, 0.9) ≤ 95) = 0.976.
  covered = 0;
  std::exponential_distribution<double> e(1.0);
  for (std::uint64_t r = 0; r < R; ++r) {
    std::vector<double> t(100);
    for (double& x : t) x = e(rng);
    covered += quantile_upper_bound(t, 0.9, 0.95) >= std::log(10.0);
  }
  coverage_at_least(covered, R, 0.95);
}

TEST_CASE("compare_studies: family-wise false-alarm rate and power over a sweep",
          "[stats][statistical]") {
  // End to end over compare_studies: two studies of the same three-row sweep, 300 runs per
  // row, outcome probabilities (0.85, 0.07, 0.05, 0.03) and lognormal settling times. Nine
  // p-values are Holm-corrected; the probability of any "different" verdict must be ≤ alpha.
  StudyConfig cfg;
  cfg.sweep = SweepSpec{basin::SweepParameter::K_rel, {1.0, 2.0, 3.0}, {}};
  const std::array<double, 6> p0 = {0.85, 0.07, 0.05, 0.03, 0, 0};
  std::mt19937_64 rng(1979);
  std::lognormal_distribution<double> settle(std::log(60.0), 0.3);
  auto study = [&](const std::array<double, 6>& row1_prob, double row2_scale) {
    StudyData d;
    d.config = cfg;
    d.sweep_values = cfg.sweep->values;
    for (std::int64_t s = 0; s < 3; ++s) {
      std::discrete_distribution<int> outcome(s == 1 ? row1_prob.begin() : p0.begin(),
                                              s == 1 ? row1_prob.end() : p0.end());
      for (int i = 0; i < 300; ++i) {
        const int o = outcome(rng);
        d.outcome.push_back(o);
        d.t_settle.push_back(o == 0 ? settle(rng) * (s == 2 ? row2_scale : 1.0) : std::nan(""));
        d.sweep_index.push_back(s);
      }
    }
    return d;
  };
  const double alpha = 0.05;
  const std::uint64_t R = 400;
  std::uint64_t false_alarms = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    const CompareReport rep = compare_studies(study(p0, 1.0), study(p0, 1.0), alpha);
    REQUIRE(rep.compatible);
    REQUIRE(rep.tests.size() == 9);
    false_alarms += rep.significant_any;
  }
  size_at_most(false_alarms, R, alpha);
  // Power: in row 1 P(converged) drops from 0.85 to 0.65, and separately in row 2 the
  // settling time grows by 25 %.
  const std::array<double, 6> p1 = {0.65, 0.15, 0.12, 0.08, 0, 0};
  const std::uint64_t R2 = 150;
  std::uint64_t found_p = 0, found_t = 0;
  for (std::uint64_t r = 0; r < R2; ++r) {
    const CompareReport a = compare_studies(study(p1, 1.0), study(p0, 1.0), alpha);
    bool hit = false;
    for (const CompareTest& t : a.tests) hit = hit || (t.significant && t.sweep_index == 1);
    found_p += hit;
    const CompareReport b = compare_studies(study(p0, 1.25), study(p0, 1.0), alpha);
    hit = false;
    for (const CompareTest& t : b.tests) {
      hit = hit || (t.significant && t.sweep_index == 2 && t.test == "t_settle");
    }
    found_t += hit;
  }
  power_at_least(found_p, R2, 0.9);
  power_at_least(found_t, R2, 0.9);
}
