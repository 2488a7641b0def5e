// stats/distribution: order-statistic intervals of quantiles, the exceedance test of a quantile
// bound, the Mann–Whitney test and the bootstrap interval of a quantile difference. Reference
// values: the classical table of the median interval (n = 10: ranks 2 and 9 at 95 %), closed
// forms, and scipy 1.10.1 (Debian 12's /usr/bin/python3) for Mann–Whitney. Coverage checks use
// fixed seeds; each states its false-alarm rate.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "model/metrics.hpp"
#include "stats/distribution.hpp"
#include "stats/stats.hpp"

using namespace basin::stats;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

std::vector<double> iota_sample(std::size_t n) {
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<double>(i + 1);
  return v;
}

std::vector<double> uniform_sample(std::mt19937_64& rng, std::size_t n) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> v(n);
  for (double& x : v) x = u(rng);
  return v;
}

}  // namespace

TEST_CASE("quantile_ci: the classical ranks of the median interval", "[stats][distribution]") {
  // n = 10, 95 %: P(Binom(10, 1/2) <= 1) = 11/1024 <= 0.025 < P(<= 2) = 56/1024, so [x_(2), x_(9)].
  const QuantileCI q = quantile_ci(iota_sample(10), 0.5, 0.95);
  CHECK(q.low == 2.0);
  CHECK(q.high == 9.0);
  CHECK(q.low_bounded);
  CHECK(q.high_bounded);
  CHECK(q.estimate == 5.5);
}

TEST_CASE("quantile_ci: too few runs leave the upper end of a high quantile open",
          "[stats][distribution]") {
  CHECK(min_n_two_sided(0.9973, 0.95) == 1365);  // ln(0.025)/ln(0.9973) = 1364.6
  CHECK(min_n_two_sided(0.99, 0.95) == 368);     // 367.04
  CHECK(min_n_two_sided(0.5, 0.95) == 6);        // 0.5^6 = 0.0156 <= 0.025 < 0.5^5
  const QuantileCI small = quantile_ci(iota_sample(1364), 0.9973, 0.95);
  CHECK_FALSE(small.high_bounded);
  CHECK(std::isinf(small.high));
  CHECK(small.low_bounded);
  const QuantileCI enough = quantile_ci(iota_sample(1365), 0.9973, 0.95);
  CHECK(enough.high_bounded);
  CHECK(enough.high == 1365.0);
  // At n = 5 the median has neither end: 0.5^5 = 0.031 > 0.025.
  const QuantileCI five = quantile_ci(iota_sample(5), 0.5, 0.95);
  CHECK_FALSE(five.low_bounded);
  CHECK_FALSE(five.high_bounded);
  const QuantileCI empty = quantile_ci({}, 0.5, 0.95);
  CHECK(std::isnan(empty.estimate));
}

TEST_CASE("quantile_ci covers the true quantile at least at its confidence (statistical)",
          "[stats][distribution][statistical]") {
  // Uniform(0, 1): xi_p = p. 2000 samples of n = 400 per level, seed fixed. The interval is
  // exact-conservative, so the miss rate is at most 5 %; the check allows 5 % + 3 standard
  // errors (0.0146), which a correct implementation exceeds with probability < 0.2 %.
  std::mt19937_64 rng(20261224);
  for (double p : {0.5, 0.95, 0.99}) {
    int miss = 0;
    const int reps = 2000;
    for (int r = 0; r < reps; ++r) {
      std::vector<double> x = uniform_sample(rng, 400);
      std::sort(x.begin(), x.end());
      const QuantileCI q = quantile_ci(x, p, 0.95);
      miss += !(q.low <= p && p <= q.high);
    }
    INFO("p = " << p << ", misses " << miss << " of " << reps);
    CHECK(miss <= static_cast<int>(reps * (0.05 + 0.0146)));
  }
}

TEST_CASE("summarize: over the defined values, NaN counted apart", "[stats][distribution]") {
  std::vector<double> v = iota_sample(100);
  v.push_back(std::numeric_limits<double>::quiet_NaN());
  const MetricSummary s = summarize(v, 0.95);
  CHECK(s.n == 100);
  CHECK(s.n_undefined == 1);
  CHECK_THAT(s.mean, WithinAbs(50.5, 1e-12));
  CHECK(s.max == 100.0);
  REQUIRE(s.quantiles.size() == kReportedQuantiles.size());
  CHECK_THAT(s.quantiles[0].estimate, WithinAbs(50.5, 1e-12));
  CHECK(s.quantiles[1].p == 0.95);
}

TEST_CASE("quantile_bound_test: the exceedance count decides as the order-statistic bound",
          "[stats][distribution]") {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const std::size_t n = 20 + static_cast<std::size_t>(rng() % 3000);
    const std::vector<double> x = uniform_sample(rng, n);
    for (double q : {0.5, 0.9, 0.95, 0.99, 0.9973}) {
      const double bound = 0.8 + 0.2 * std::uniform_real_distribution<double>(0, 1)(rng);
      const ExceedanceTest t = quantile_bound_test(x, q, bound, 0.95);
      const double ub = quantile_upper_bound(x, q, 0.95);
      INFO("n " << n << " q " << q << " bound " << bound << " exceed " << t.exceedances);
      CHECK(t.pass == (ub <= bound));
      CHECK(t.pass == (t.any_allowed && t.exceedances <= t.allowed));
    }
  }
}

TEST_CASE("quantile_bound_test: known counts, the maximum and undefined values",
          "[stats][distribution]") {
  // q = 0.95, n = 59: P(Binom(59, 0.05) <= 0) = 0.95^59 = 0.0485 <= 0.05: no exceedance passes.
  std::vector<double> x = iota_sample(59);
  ExceedanceTest t = quantile_bound_test(x, 0.95, 59.0, 0.95);
  CHECK(t.pass);
  CHECK(t.exceedances == 0);
  CHECK(t.allowed == 0);
  CHECK_THAT(t.p_value, WithinRel(std::pow(0.95, 59), 1e-10));
  t = quantile_bound_test(x, 0.95, 58.5, 0.95);  // one above: P(B <= 1) = 0.19 > 0.05
  CHECK_FALSE(t.pass);
  // n = 58 is too small for even zero exceedances: 0.95^58 = 0.051.
  t = quantile_bound_test(iota_sample(58), 0.95, 1e9, 0.95);
  CHECK_FALSE(t.any_allowed);
  CHECK_FALSE(t.pass);
  // The maximum: no confidence, pass exactly when nothing exceeds.
  CHECK(quantile_bound_test(iota_sample(3), 1.0, 3.0, 0.95).pass);
  CHECK_FALSE(quantile_bound_test(iota_sample(3), 1.0, 2.9, 0.95).pass);
  // An undefined value counts as an exceedance.
  x.back() = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(quantile_bound_test(x, 1.0, 1e9, 0.95).pass);
  CHECK_FALSE(quantile_bound_test(x, 0.95, 1e9, 0.95).pass);
}

TEST_CASE(
    "quantile_bound_test: a failing requirement passes at most 1 - c of the time "
    "(statistical)",
    "[stats][distribution][statistical]") {
  // Uniform(0, 1) with the bound at the true 0.95-quantile minus 0.002 (the requirement fails
  // slightly): the pass rate must stay below 5 %; 3000 repetitions of n = 1000, the check
  // allows 5 % + 3 standard errors (0.0119), false alarm < 0.2 %.
  std::mt19937_64 rng(99);
  int passes = 0;
  const int reps = 3000;
  for (int r = 0; r < reps; ++r)
    passes += quantile_bound_test(uniform_sample(rng, 1000), 0.95, 0.948, 0.95).pass;
  INFO("passes " << passes << " of " << reps);
  CHECK(passes <= static_cast<int>(reps * (0.05 + 0.0119)));
}

TEST_CASE("mann_whitney: scipy's asymptotic p-value", "[stats][distribution]") {
  // scipy.stats.mannwhitneyu(a, b, method='asymptotic', use_continuity=True): U = 20,
  // p = 0.015057384619984437.
  const std::vector<double> a{1.2, 3.4, 2.2, 5.1, 0.3, 4.4, 2.9, 3.3, 1.1, 0.7};
  const std::vector<double> b{2.5, 4.1, 6.0, 3.9, 5.5, 2.2, 4.8, 3.6, 5.0, 6.2, 4.4};
  const TestResult r = mann_whitney(a, b);
  CHECK_THAT(r.statistic, WithinAbs(20.0 / 110.0, 1e-12));
  CHECK_THAT(r.p_value, WithinRel(0.015057384619984437, 1e-9));
  CHECK(std::isnan(mann_whitney({}, b).statistic));
}

TEST_CASE("bootstrap_quantile_difference: reproducible, and covers a known shift",
          "[stats][distribution]") {
  std::mt19937_64 rng(3);
  std::vector<double> a = uniform_sample(rng, 500), b = uniform_sample(rng, 500);
  for (double& x : a) x += 1.0;
  const Interval i1 = bootstrap_quantile_difference(a, b, 0.5, 0.95);
  const Interval i2 = bootstrap_quantile_difference(a, b, 0.5, 0.95);
  CHECK(i1.low == i2.low);
  CHECK(i1.high == i2.high);
  CHECK(i1.low < 1.0);
  CHECK(i1.high > 1.0);
  CHECK(i1.high - i1.low < 0.2);
}

TEST_CASE("metric bounds: the grammar, units and messages", "[stats][metrics]") {
  std::string error;
  auto b = basin::parse_metric_bound("err_n_rms_window.p99.73 <= 0.05 deg", error);
  REQUIRE(b);
  CHECK(b->metric == "err_n_rms_window");
  CHECK_THAT(b->q, WithinAbs(0.9973, 1e-15));
  CHECK(b->value == 0.05);
  CHECK(b->unit == "deg");
  b = basin::parse_metric_bound("torque_peak.max<=5 mN*m", error);
  REQUIRE(b);
  CHECK(b->q == 1.0);
  CHECK(basin::quantile_label(0.9973) == "p99.73");
  CHECK(basin::quantile_label(0.95) == "p95");
  CHECK(basin::quantile_label(1.0) == "max");
  CHECK(*basin::unit_factor(basin::MetricDimension::time, "orbit", 5400.0) == 5400.0);
  CHECK_FALSE(basin::parse_metric_bound("err_n_rms_window.p95 <= 0.05 N*m", error));
  CHECK(error.find("deg") != std::string::npos);
  CHECK_FALSE(basin::parse_metric_bound("err_n_rms_window.p95 <= 0.05", error));
  CHECK_FALSE(basin::parse_metric_bound("pointing.p95 <= 0.05 deg", error));
  CHECK(error.find("unknown metric") != std::string::npos);
  CHECK_FALSE(basin::parse_metric_bound("t_settle.p100 <= 5 s", error));
  CHECK(basin::parse_metric_bound("saturated_fraction.p95 <= 0.1", error));
}

TEST_CASE("mann_whitney: its false-alarm rate under the null is alpha (statistical)",
          "[stats][distribution][statistical]") {
  // Two samples of one continuous distribution (n = 40 and 60), 4000 repetitions, seed fixed:
  // the rejection rate at 0.05 must lie within 5 % ± 1.03 % (3 standard errors), which a correct
  // test leaves with probability < 0.3 % (the normal approximation is good at these sizes).
  std::mt19937_64 rng(2468);
  std::normal_distribution<double> g(0.0, 1.0);
  int rejections = 0;
  const int reps = 4000;
  for (int r = 0; r < reps; ++r) {
    std::vector<double> a(40), b(60);
    for (double& x : a) x = g(rng);
    for (double& x : b) x = g(rng);
    rejections += mann_whitney(a, b).p_value <= 0.05;
  }
  INFO("rejections " << rejections << " of " << reps);
  CHECK(std::abs(rejections / static_cast<double>(reps) - 0.05) <= 0.0103);
}
