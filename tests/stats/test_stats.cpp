// Exact known values of stats/stats. Reference numbers come from independent sources, named
// next to each: scipy 1.10.1 (Debian 12's /usr/bin/python3), mpmath 1.2.1 at 40 digits
// (bisection on the regularized incomplete beta function, independent of Boost), closed
// forms, Newcombe (1998) Table II, and brute-force enumerations written out in this file.
// The script that printed the scipy/mpmath numbers is reproduced in docs/STATISTICS.md.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "compare/compare.hpp"
#include "stats/stats.hpp"

using namespace basin::stats;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

const double kInfinity = std::numeric_limits<double>::infinity();

// P(Binom(n, p) ≥ k) by direct summation in long double: an implementation independent of
// Boost's incomplete beta, to check the defining equation of the Clopper–Pearson bounds.
long double binom_upper_tail(std::uint64_t k, std::uint64_t n, long double p) {
  long double sum = 0.0L;
  for (std::uint64_t x = k; x <= n; ++x) {
    const long double log_pmf = std::lgamma(static_cast<long double>(n) + 1) -
                                std::lgamma(static_cast<long double>(x) + 1) -
                                std::lgamma(static_cast<long double>(n - x) + 1) +
                                static_cast<long double>(x) * std::log(p) +
                                static_cast<long double>(n - x) * std::log1p(-p);
    sum += std::exp(log_pmf);
  }
  return sum;
}

}  // namespace

TEST_CASE("Clopper-Pearson one-sided bounds match mpmath and their defining equation", "[stats]") {
  // 59 successes in 59 runs: lower bound 0.05^(1/59) = 0.950492..., just above 0.95. This is
  // the classical "59 runs for 95/95" of acceptance testing.
  const double l59 = clopper_pearson_lower(59, 59, 0.95);
  CHECK(l59 >= 0.95);
  CHECK_THAT(l59, WithinRel(std::pow(0.05, 1.0 / 59.0), 1e-13));
  CHECK_THAT(l59, WithinRel(0.95049239011177307, 1e-13));  // mpmath
  CHECK(clopper_pearson_lower(58, 58, 0.95) < 0.95);       // 58 are not enough
  CHECK_THAT(clopper_pearson_lower(299, 299, 0.95), WithinRel(0.99003085320710073, 1e-13));
  CHECK(clopper_pearson_lower(298, 298, 0.95) < 0.99);
  CHECK_THAT(clopper_pearson_upper(0, 59, 0.95), WithinRel(0.049507609888226933, 1e-12));

  // mpmath references (k, n, confidence, lower, upper).
  struct Row {
    std::uint64_t k, n;
    double c, lower, upper;
  };
  const Row rows[] = {
      {7, 20, 0.95, 0.17731091757444915, 0.55803451131548868},
      {990, 1000, 0.95, 0.9830968248794375, 0.99456485985529323},
      {3, 10, 0.99, 0.047506998951161265, 0.7028835276794626},
      {1, 1000, 0.9, 0.00010535496543362297, 0.0038841043983972373},
  };
  for (const Row& r : rows) {
    CAPTURE(r.k, r.n, r.c);
    const double lo = clopper_pearson_lower(r.k, r.n, r.c);
    const double hi = clopper_pearson_upper(r.k, r.n, r.c);
    CHECK_THAT(lo, WithinRel(r.lower, 1e-11));
    CHECK_THAT(hi, WithinRel(r.upper, 1e-11));
    // P(X ≥ k | p_L) = 1 − c and P(X ≤ k | p_U) = 1 − c.
    CHECK_THAT(static_cast<double>(binom_upper_tail(r.k, r.n, lo)), WithinRel(1.0 - r.c, 1e-9));
    CHECK_THAT(static_cast<double>(1.0L - binom_upper_tail(r.k + 1, r.n, hi)),
               WithinRel(1.0 - r.c, 1e-9));
  }
  CHECK(clopper_pearson_lower(0, 10, 0.95) == 0.0);
  CHECK(clopper_pearson_upper(10, 10, 0.95) == 1.0);
}

TEST_CASE("Two-sided Clopper-Pearson and Wilson intervals", "[stats]") {
  // scipy.stats.beta.ppf(0.025, k, n-k+1) and beta.ppf(0.975, k+1, n-k).
  Interval cp = clopper_pearson(7, 20, 0.95);
  CHECK_THAT(cp.low, WithinRel(0.15390920478454118, 1e-11));
  CHECK_THAT(cp.high, WithinRel(0.5921885345328282, 1e-11));
  cp = clopper_pearson(0, 10, 0.95);
  CHECK(cp.low == 0.0);
  CHECK_THAT(cp.high, WithinRel(0.3084971078187608, 1e-11));
  cp = clopper_pearson(10, 10, 0.95);
  CHECK_THAT(cp.low, WithinRel(0.6915028921812392, 1e-11));
  CHECK(cp.high == 1.0);
  cp = clopper_pearson(45, 50, 0.95);
  CHECK_THAT(cp.low, WithinRel(0.7818646335657977, 1e-11));
  CHECK_THAT(cp.high, WithinRel(0.9667249064109775, 1e-11));

  // Wilson: the closed form evaluated with numpy and scipy.stats.norm.ppf(0.975).
  Interval w = wilson(7, 20, 0.95);
  CHECK_THAT(w.low, WithinRel(0.18119182410108206, 1e-12));
  CHECK_THAT(w.high, WithinRel(0.5671457233147638, 1e-12));
  w = wilson(81, 263, 0.95);
  CHECK_THAT(w.low, WithinRel(0.2552885198782742, 1e-12));
  CHECK_THAT(w.high, WithinRel(0.36620957698280004, 1e-12));
  w = wilson(0, 10, 0.95);
  CHECK(w.low == 0.0);
  CHECK_THAT(w.high, WithinRel(0.2775327998628892, 1e-12));
  w = wilson(10, 10, 0.95);
  CHECK_THAT(w.low, WithinRel(0.7224672001371107, 1e-12));
  CHECK(w.high == 1.0);

  // No data: the whole unit interval.
  CHECK(wilson(0, 0, 0.95).low == 0.0);
  CHECK(wilson(0, 0, 0.95).high == 1.0);
  CHECK(clopper_pearson(0, 0, 0.95).high == 1.0);
  CHECK_THROWS_AS(wilson(3, 2, 0.95), std::invalid_argument);
  CHECK_THROWS_AS(clopper_pearson(1, 2, 1.0), std::invalid_argument);
}

TEST_CASE("Newcombe hybrid score interval of a difference reproduces Newcombe 1998", "[stats]") {
  // Newcombe, Stat. Med. 17 (1998) 873-890, Table II, method 10 (four decimals).
  struct Row {
    std::uint64_t k1, n1, k2, n2;
    double low, high;
  };
  const Row rows[] = {
      {56, 70, 48, 80, 0.0524, 0.3339}, {9, 10, 3, 10, 0.1705, 0.8090},
      {6, 7, 2, 7, 0.0582, 0.8062},     {5, 56, 0, 29, -0.0381, 0.1926},
      {0, 10, 0, 20, -0.1611, 0.2775},  {0, 10, 0, 10, -0.2775, 0.2775},
      {10, 10, 0, 20, 0.6791, 1.0000},  {10, 10, 0, 10, 0.6075, 1.0000},
  };
  for (const Row& r : rows) {
    CAPTURE(r.k1, r.n1, r.k2, r.n2);
    const Interval d = newcombe_difference(r.k1, r.n1, r.k2, r.n2, 0.95);
    CHECK_THAT(d.low, WithinAbs(r.low, 5e-5));
    CHECK_THAT(d.high, WithinAbs(r.high, 5e-5));
  }
  const Interval empty = newcombe_difference(0, 0, 3, 5, 0.95);
  CHECK(empty.low == -1.0);
  CHECK(empty.high == 1.0);
}

TEST_CASE("Fisher exact test matches scipy.stats.fisher_exact", "[stats]") {
  struct Row {
    std::uint64_t k1, n1, k2, n2;
    double p;
  };
  // scipy.stats.fisher_exact([[k1, n1-k1], [k2, n2-k2]]) (two-sided).
  const Row rows[] = {
      {3, 4, 1, 4, 0.48571428571428565},  // Fisher's tea-tasting table
      {7, 12, 2, 10, 0.09907120743034056},     {0, 10, 5, 10, 0.032507739938080496},
      {95, 100, 85, 100, 0.03172003908631055}, {990, 1000, 975, 1000, 0.015749705522146405},
      {1, 5, 0, 7, 0.4166666666666667},        {50, 60, 50, 60, 1.0},
      {20, 25, 10, 30, 0.0009342831570495044}, {9990, 10000, 9960, 10000, 2.333672117179714e-05},
  };
  for (const Row& r : rows) {
    CAPTURE(r.k1, r.n1, r.k2, r.n2);
    const TestResult t = fisher_exact(r.k1, r.n1, r.k2, r.n2);
    CHECK_THAT(t.p_value, WithinRel(r.p, 1e-9));
    CHECK_THAT(t.statistic, WithinAbs(static_cast<double>(r.k1) / static_cast<double>(r.n1) -
                                          static_cast<double>(r.k2) / static_cast<double>(r.n2),
                                      1e-15));
    // The test is symmetric in the two samples and in success/failure.
    CHECK_THAT(fisher_exact(r.k2, r.n2, r.k1, r.n1).p_value, WithinRel(r.p, 1e-9));
    CHECK_THAT(fisher_exact(r.n1 - r.k1, r.n1, r.n2 - r.k2, r.n2).p_value, WithinRel(r.p, 1e-9));
  }
  CHECK(fisher_exact(0, 0, 3, 5).p_value == 1.0);
  CHECK(fisher_exact(10, 10, 10, 10).p_value == 1.0);
}

TEST_CASE("Holm adjusted p-values", "[stats]") {
  // By hand: sorted 0.005, 0.01, 0.03, 0.04 scaled by 4, 3, 2, 1 → 0.02, 0.03, 0.06, 0.04,
  // running maximum → 0.02, 0.03, 0.06, 0.06.
  const std::vector<double> adj = holm({0.01, 0.04, 0.03, 0.005});
  REQUIRE(adj.size() == 4);
  CHECK_THAT(adj[0], WithinRel(0.03, 1e-15));
  CHECK_THAT(adj[1], WithinRel(0.06, 1e-15));
  CHECK_THAT(adj[2], WithinRel(0.06, 1e-15));
  CHECK_THAT(adj[3], WithinRel(0.02, 1e-15));
  // NaN is not a hypothesis (m = 2 here): 0.2 · 2 = 0.4, then max(0.4, 0.6 · 1) = 0.6.
  const std::vector<double> adj2 = holm({0.6, std::nan(""), 0.2});
  CHECK_THAT(adj2[0], WithinRel(0.6, 1e-15));
  CHECK(std::isnan(adj2[1]));
  CHECK_THAT(adj2[2], WithinRel(0.4, 1e-15));
  // Capped at 1.
  const std::vector<double> adj3 = holm({0.6, 0.9, 0.8});
  CHECK(adj3[0] == 1.0);
  CHECK(adj3[1] == 1.0);
  CHECK(adj3[2] == 1.0);
  CHECK(holm({}).empty());
}

TEST_CASE("plan_runs gives the success-run numbers", "[stats]") {
  CHECK(plan_runs(0.95, 0.95, 0) == 59);
  CHECK(plan_runs(0.99, 0.95, 0) == 299);
  // Brute force with scipy.stats.binom.cdf(f, n, 1-p) <= 1-c, n counted up from f+1.
  CHECK(plan_runs(0.99, 0.95, 1) == 473);
  CHECK(plan_runs(0.99, 0.95, 2) == 628);
  CHECK(plan_runs(0.9, 0.9, 3) == 65);
  CHECK(plan_runs(0.999, 0.99, 0) == 4603);
  CHECK(plan_runs(0.999, 0.99, 5) == 13105);
  // Consistency with the bound `basin check` uses: n runs with f failures demonstrate p, and
  // one run fewer does not.
  for (std::uint64_t f : {0u, 1u, 4u}) {
    const std::uint64_t n = plan_runs(0.98, 0.9, f);
    CHECK(clopper_pearson_lower(n - f, n, 0.9) >= 0.98);
    CHECK(clopper_pearson_lower(n - 1 - f, n - 1, 0.9) < 0.98);
  }
  CHECK_THROWS_AS(plan_runs(1.0, 0.95, 0), std::invalid_argument);
}

TEST_CASE("Quantiles and the order-statistic upper bound", "[stats]") {
  // numpy.quantile(v, p) (linear, type 7).
  const std::vector<double> v = {3, 1, 4, 1, 5, 9, 2, 6};
  CHECK(quantile(v, 0.0) == 1.0);
  CHECK(quantile(v, 0.1) == 1.0);
  CHECK_THAT(quantile(v, 0.25), WithinRel(1.75, 1e-15));
  CHECK_THAT(quantile(v, 0.5), WithinRel(3.5, 1e-15));
  CHECK_THAT(quantile(v, 0.9), WithinRel(6.8999999999999995, 1e-14));
  CHECK(quantile(v, 1.0) == 9.0);
  CHECK(std::isnan(quantile({}, 0.5)));
  CHECK(quantile({1.0, std::nan(""), 3.0}, 0.5) == 2.0);
  CHECK(quantile({1.0, kInfinity}, 0.0) == 1.0);
  CHECK(quantile({1.0, kInfinity}, 1.0) == kInfinity);

  // Order statistic index r: the smallest r with scipy.stats.binom.cdf(r-1, n, q) >= c.
  std::vector<double> x(100);
  std::iota(x.begin(), x.end(), 1.0);  // X_(r) = r
  CHECK(quantile_upper_bound(x, 0.9, 0.95) == 96.0);
  std::vector<double> x59(59);
  std::iota(x59.begin(), x59.end(), 1.0);
  CHECK(quantile_upper_bound(x59, 0.95, 0.95) == 59.0);  // the maximum of 59 runs
  x59.pop_back();
  CHECK(quantile_upper_bound(x59, 0.95, 0.95) == kInfinity);  // 58 cannot bound it
  std::vector<double> x1000(1000);
  std::iota(x1000.begin(), x1000.end(), 1.0);
  CHECK(quantile_upper_bound(x1000, 0.95, 0.99) == 966.0);
  std::vector<double> x30(30);
  std::iota(x30.begin(), x30.end(), 1.0);
  CHECK(quantile_upper_bound(x30, 0.5, 0.95) == 20.0);
  // Unknown values count as +inf, and the bound lands on one of them when too many.
  x[99] = std::nan("");
  CHECK(quantile_upper_bound(x, 0.9, 0.95) == 96.0);
  for (int i = 90; i < 100; ++i) x[static_cast<std::size_t>(i)] = kInfinity;
  CHECK(quantile_upper_bound(x, 0.9, 0.95) == kInfinity);
}

TEST_CASE("Kolmogorov distribution matches scipy.special.kolmogorov", "[stats]") {
  struct Row {
    double x, q;
  };
  const Row rows[] = {
      {0.3, 0.9999906941986655},    {0.5, 0.9639452436648751},     {0.8, 0.5441424115741981},
      {1.0, 0.26999967167735456},   {1.1799, 0.12351204971188676}, {1.18, 0.1234538094297657},
      {1.36, 0.049485876755377876}, {1.63, 0.009846364888486529},  {2.0, 0.0006709252557796953},
      {3.0, 3.045995948942526e-08},
  };
  for (const Row& r : rows) {
    CAPTURE(r.x);
    CHECK_THAT(kolmogorov_q(r.x), WithinRel(r.q, 1e-12));
  }
  CHECK(kolmogorov_q(0.0) == 1.0);
  CHECK(kolmogorov_q(kInfinity) == 0.0);
}

TEST_CASE("KS exact p-values match scipy.stats.ks_2samp(method='exact')", "[stats]") {
  // Samples drawn by numpy (default_rng(1979)), rounded to 4 decimals, no ties.
  const std::vector<double> a = {-0.0457, -0.1095, -1.5403, 0.5081, 0.9842,  -0.2226,
                                 1.3463,  -1.4287, 0.2606,  1.0185, -1.1544, -0.6982};
  const std::vector<double> b = {2.8163, -0.7089, 1.0225, 0.0794, 1.9347, -0.0963, 0.4946, 0.1446,
                                 1.0555, 2.2414,  1.5999, 2.1227, 1.3519, 0.3508,  0.9992};
  TestResult t = ks_two_sample(a, b);
  CHECK_THAT(t.statistic, WithinRel(0.45, 1e-14));
  CHECK_THAT(t.p_value, WithinRel(0.10103107135009143, 1e-9));
  CHECK_THAT(ks_two_sample(b, a).p_value, WithinRel(0.10103107135009143, 1e-9));

  const std::vector<double> a2 = {0.61, 0.29, 0.06,  0.59,  -1.73, -0.74, 0.51, -0.56, 0.39,
                                  1.64, 0.05, -0.06, 0.64,  -0.82, 0.37,  1.77, 1.09,  -1.28,
                                  2.36, 1.31, 1.05,  -0.32, -0.4,  1.06,  -2.47};
  const std::vector<double> b2 = {2.2,  1.66, 1.38, 0.2,  0.36,  0.0,   0.96, 1.56, 0.44, 1.5,
                                  -0.3, 0.66, 2.31, 3.29, -0.27, -0.37, 0.38, 0.7,  0.52, -0.71};
  t = ks_two_sample(a2, b2);
  CHECK_THAT(t.statistic, WithinRel(0.23, 1e-14));
  CHECK_THAT(t.p_value, WithinRel(0.5286364448145011, 1e-9));

  // Shifted integer grids: x = 0..n1-1, y = x + 0.5 + n1/2.
  struct Row {
    int n1, n2;
    double d, p;
  };
  const Row rows[] = {{5, 5, 0.6, 0.35714285714285715},
                      {10, 8, 0.6, 0.04986516751222633},
                      {30, 30, 0.5333333333333333, 0.0002933405491362055}};
  for (const Row& r : rows) {
    std::vector<double> x, y;
    for (int i = 0; i < r.n1; ++i) x.push_back(i);
    for (int i = 0; i < r.n2; ++i) y.push_back(i + 0.5 + r.n1 / 2);
    t = ks_two_sample(x, y);
    CAPTURE(r.n1, r.n2);
    CHECK_THAT(t.statistic, WithinRel(r.d, 1e-14));
    CHECK_THAT(t.p_value, WithinRel(r.p, 1e-9));
  }
  CHECK(ks_two_sample({}, {1.0}).p_value == 1.0);
  CHECK(ks_two_sample({1.0, 2.0}, {2.0, 1.0}).p_value == 1.0);
}

TEST_CASE("KS exact p-value with ties equals brute-force permutation enumeration", "[stats]") {
  // Pooled values with heavy ties; every one of the C(11, 5) = 462 assignments of 5 values to
  // sample a is enumerated and D recomputed from scratch by evaluating both ECDFs at every
  // pooled value. The p-value is the fraction of assignments with D* ≥ D (to 1e-12).
  const std::vector<double> pooled = {1, 1, 1, 2, 2, 3, 3, 3, 3, 4, 5};
  const std::vector<double> a = {1, 1, 2, 3, 5};
  const std::vector<double> b = {1, 2, 3, 3, 3, 4};
  auto d_of = [&](const std::vector<double>& x, const std::vector<double>& y) {
    double d = 0.0;
    for (double v : pooled) {
      const double fx =
          static_cast<double>(std::count_if(x.begin(), x.end(), [&](double z) { return z <= v; })) /
          static_cast<double>(x.size());
      const double fy =
          static_cast<double>(std::count_if(y.begin(), y.end(), [&](double z) { return z <= v; })) /
          static_cast<double>(y.size());
      d = std::max(d, std::abs(fx - fy));
    }
    return d;
  };
  const double d_obs = d_of(a, b);
  int total = 0, extreme = 0;
  for (unsigned mask = 0; mask < (1u << pooled.size()); ++mask) {
    if (__builtin_popcount(mask) != 5) continue;
    std::vector<double> x, y;
    for (std::size_t i = 0; i < pooled.size(); ++i) ((mask >> i) & 1u ? x : y).push_back(pooled[i]);
    ++total;
    if (d_of(x, y) >= d_obs - 1e-12) ++extreme;
  }
  REQUIRE(total == 462);
  const TestResult t = ks_two_sample(a, b);
  CHECK_THAT(t.statistic, WithinRel(d_obs, 1e-14));
  CHECK_THAT(t.p_value, WithinRel(static_cast<double>(extreme) / total, 1e-12));
  CHECK(t.detail.find("ties") != std::string::npos);
}

TEST_CASE("KS asymptotic branch uses the Stephens-corrected Kolmogorov tail", "[stats]") {
  // 1001 × 1001 > kKsExactLimit: the p-value must be Q((√nₑ + 0.12 + 0.11/√nₑ) D).
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> a(1001), b(1001);
  for (double& v : a) v = g(rng);
  for (double& v : b) v = g(rng) + 0.1;
  const TestResult t = ks_two_sample(a, b);
  const double sq = std::sqrt(1001.0 * 1001.0 / 2002.0);
  CHECK_THAT(t.p_value, WithinRel(kolmogorov_q((sq + 0.12 + 0.11 / sq) * t.statistic), 1e-14));
  CHECK(t.detail.find("asymptotic") != std::string::npos);
  // Near the limit the two branches agree: 1000 × 1000 is exact, and its p-value is within a
  // few percent of the asymptotic one for the same data.
  a.pop_back();
  b.pop_back();
  const TestResult exact = ks_two_sample(a, b);
  REQUIRE(exact.detail.find("exact") != std::string::npos);
  const double sq2 = std::sqrt(500.0);
  CHECK_THAT(exact.p_value,
             WithinRel(kolmogorov_q((sq2 + 0.12 + 0.11 / sq2) * exact.statistic), 0.05));
}

TEST_CASE("Outcome homogeneity: chi-squared with large counts matches scipy", "[stats]") {
  // scipy.stats.chi2_contingency([[900, 60, 40], [870, 75, 55]], correction=False).
  const TestResult t = outcome_homogeneity({900, 60, 40, 0, 0, 0, 0}, {870, 75, 55, 0, 0, 0, 0});
  CHECK_THAT(t.statistic, WithinRel(4.543562295569432, 1e-12));
  CHECK_THAT(t.p_value, WithinRel(0.10312832960345357, 1e-10));
  CHECK(t.detail.find("chi-squared, 2 df") != std::string::npos);
  // One category only, or an empty sample: nothing to test.
  CHECK(outcome_homogeneity({10, 0, 0, 0, 0, 0, 0}, {20, 0, 0, 0, 0, 0, 0}).p_value == 1.0);
  CHECK(outcome_homogeneity({0, 0, 0, 0, 0, 0, 0}, {20, 3, 0, 0, 0, 0, 0}).p_value == 1.0);
}

TEST_CASE("Outcome homogeneity: Monte Carlo p-value agrees with full enumeration", "[stats]") {
  // Small counts (expected counts < 5): the exact conditional p-value is the probability,
  // under the multivariate hypergeometric law of row a given the margins, of all tables
  // with X² ≥ the observed one. Enumerated here over every row a = (x0, x1, x2).
  const basin::stats::OutcomeCounts a = {12, 1, 0, 2, 0, 0, 0};
  const basin::stats::OutcomeCounts b = {8, 4, 0, 3, 0, 1, 0};
  const std::vector<double> col = {20, 5, 5, 1};  // nonempty categories: 0, 1, 3, 5
  const double na = 15, nb = 16, N = 31;
  auto lchoose = [](double n, double k) {
    return std::lgamma(n + 1) - std::lgamma(k + 1) - std::lgamma(n - k + 1);
  };
  auto chi2 = [&](const std::vector<double>& row) {
    double s = 0;
    for (std::size_t j = 0; j < col.size(); ++j) {
      const double ea = na * col[j] / N, eb = nb * col[j] / N;
      s +=
          (row[j] - ea) * (row[j] - ea) / ea + (col[j] - row[j] - eb) * (col[j] - row[j] - eb) / eb;
    }
    return s;
  };
  const double obs = chi2({12, 1, 2, 0});
  double p_exact = 0, p_total = 0;
  for (int x0 = 0; x0 <= 20; ++x0)
    for (int x1 = 0; x1 <= 5; ++x1)
      for (int x2 = 0; x2 <= 5; ++x2) {
        const int x3 = 15 - x0 - x1 - x2;
        if (x3 < 0 || x3 > 1) continue;
        const std::vector<double> row = {double(x0), double(x1), double(x2), double(x3)};
        const double prob = std::exp(lchoose(20, x0) + lchoose(5, x1) + lchoose(5, x2) +
                                     lchoose(1, x3) - lchoose(N, na));
        p_total += prob;
        if (chi2(row) >= obs * (1 - 1e-12)) p_exact += prob;
      }
  REQUIRE_THAT(p_total, WithinAbs(1.0, 1e-12));
  const TestResult t = outcome_homogeneity(a, b);
  CHECK_THAT(t.statistic, WithinRel(obs, 1e-12));
  CHECK(t.detail.find("Monte Carlo") != std::string::npos);
  // 9999 replicates: the Monte Carlo p-value has standard deviation √(p(1−p)/9999) ≤ 0.005;
  // allow 4.5 of them (a false failure of this fixed-seed check has probability < 1e-5).
  const double sd = std::sqrt(p_exact * (1 - p_exact) / 9999.0);
  CAPTURE(p_exact, t.p_value);
  CHECK_THAT(t.p_value, WithinAbs(p_exact, 4.5 * sd + 1e-4));
  // Deterministic: the same data give the same p-value.
  CHECK(outcome_homogeneity(a, b).p_value == t.p_value);
}

// ---- compare/compare on synthetic StudyData ----------------------------------------------

namespace {

basin::StudyData synthetic(const basin::StudyConfig& cfg, const std::vector<int>& outcomes,
                           const std::vector<double>& t_settle) {
  basin::StudyData d;
  d.path = "synthetic.h5";
  d.config = cfg;
  d.outcome.assign(outcomes.begin(), outcomes.end());
  d.t_settle = t_settle;
  d.sweep_index.assign(outcomes.size(), 0);
  return d;
}

}  // namespace

TEST_CASE("config_differences classifies what changes the study", "[stats][compare]") {
  basin::StudyConfig a, b;
  CHECK(basin::config_differences(a, b).empty());
  b.seed = 7;
  b.integrator.method = basin::Method::rkf78;
  b.samples = 5000;
  auto diffs = basin::config_differences(a, b);
  REQUIRE(diffs.size() == 3);
  for (const auto& d : diffs) CHECK_FALSE(d.fatal);
  b.K = basin::Distribution::literal_of(20.0);
  b.convergence.angle_tol *= 2.0;
  diffs = basin::config_differences(a, b);
  int fatal = 0;
  for (const auto& d : diffs) fatal += d.fatal;
  CHECK(fatal == 2);
  // A sweep on one side only: the rows cannot be paired, not even with --force.
  basin::StudyConfig c;
  c.sweep = basin::SweepSpec{basin::SweepParameter::K_rel, {1.0, 2.0}, {}};
  diffs = basin::config_differences(c, a);
  REQUIRE(diffs.size() == 1);
  CHECK(diffs[0].key == "sweep.parameter");
  CHECK(diffs[0].structural);
}

TEST_CASE("compare_studies refuses fatal differences unless forced", "[stats][compare]") {
  basin::StudyConfig a, b;
  b.law = basin::Law::rate_free;
  const std::vector<int> o = {0, 0, 0, 1, 0, 0, 2, 0};
  const std::vector<double> t = {5, 6, 7, NAN, 8, 9, NAN, 10};
  const auto na = synthetic(a, o, t), nb = synthetic(b, o, t);
  const basin::CompareReport refused = basin::compare_studies(na, nb, 0.01);
  CHECK_FALSE(refused.compatible);
  CHECK(refused.tests.empty());
  CHECK(basin::report_json(refused).find("\"verdict\":\"incompatible\"") != std::string::npos);
  const basin::CompareReport forced = basin::compare_studies(na, nb, 0.01, true);
  CHECK(forced.compatible);
  REQUIRE(forced.tests.size() == 3);
  // Identical data: nothing is different, every p-value is 1.
  CHECK_FALSE(forced.significant_any);
  for (const auto& test : forced.tests) CHECK(test.p_value == 1.0);
}

TEST_CASE("compare_studies finds a clear difference and Holm-adjusts", "[stats][compare]") {
  basin::StudyConfig cfg;
  std::vector<int> oa(200, 0), ob(200, 0);
  std::vector<double> ta(200), tb(200);
  for (int i = 0; i < 200; ++i) {
    ta[static_cast<std::size_t>(i)] = 10.0 + i * 0.1;
    tb[static_cast<std::size_t>(i)] = 30.0 + i * 0.1;  // settles 20 s later: D = 1
  }
  for (int i = 0; i < 40; ++i) ob[static_cast<std::size_t>(i)] = 1;  // 40 spurious in b
  for (int i = 0; i < 40; ++i) tb[static_cast<std::size_t>(i)] = NAN;
  const basin::CompareReport rep =
      basin::compare_studies(synthetic(cfg, oa, ta), synthetic(cfg, ob, tb), 0.01);
  REQUIRE(rep.tests.size() == 3);
  CHECK(rep.significant_any);
  const std::vector<double> adj =
      holm({rep.tests[0].p_value, rep.tests[1].p_value, rep.tests[2].p_value});
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(rep.tests[i].p_adjusted == adj[i]);
    CHECK(rep.tests[i].significant);
  }
  REQUIRE(rep.proportions.size() == 1);
  CHECK(rep.proportions[0].ci_diff.low > 0.0);  // p_new − p_base = 0.2 > 0
  CHECK(basin::format_report(rep).find("verdict: DIFFERENT") != std::string::npos);
}

TEST_CASE("check_requirements uses the exact one-sided bounds", "[stats][compare]") {
  basin::StudyConfig cfg;
  basin::RequirementsSpec req;
  req.p_converged_min = 0.95;
  req.confidence = 0.95;
  req.t_settle_quantile = 0.9;
  req.t_settle_max = 100.0;
  // 59 of 59 converged, settling at 1..59 s: P(converged) lower bound 0.9505 ≥ 0.95 passes;
  // the 0.9-quantile's 95 % upper bound is X_(58) = 58 s (smallest r with
  // P(Binom(59, 0.9) ≤ r − 1) ≥ 0.95, scipy.stats.binom) ≤ 100 s passes.
  std::vector<int> o(59, 0);
  std::vector<double> t(59);
  std::iota(t.begin(), t.end(), 1.0);
  basin::CheckReport rep = basin::check_requirements(synthetic(cfg, o, t), req);
  REQUIRE(rep.has_requirements);
  REQUIRE(rep.verdicts.size() == 2);
  CHECK(rep.verdicts[0].pass);
  CHECK_THAT(rep.verdicts[0].bound, WithinRel(0.95049239011177307, 1e-12));
  CHECK(rep.verdicts[1].bound == 58.0);
  CHECK(rep.pass_all);
  // One failure among 59: the lower bound drops below 0.95 and the check fails; the
  // non-converged run counts as t_settle = +inf, which leaves X_(58) = 59 s finite.
  o[0] = 1;
  t[0] = NAN;
  rep = basin::check_requirements(synthetic(cfg, o, t), req);
  CHECK_FALSE(rep.verdicts[0].pass);
  CHECK(rep.verdicts[1].bound == 59.0);
  CHECK(rep.verdicts[1].pass);
  CHECK_FALSE(rep.pass_all);
  CHECK(basin::check_json(rep).find("\"pass\":false}") != std::string::npos);
  // Too many runs that never settled: the upper bound is +inf.
  for (std::size_t i = 0; i < 10; ++i) o[i] = 2;
  rep = basin::check_requirements(synthetic(cfg, o, t), req);
  CHECK(rep.verdicts[1].bound == kInfinity);
  CHECK_FALSE(rep.verdicts[1].pass);
  // No requirements stated.
  CHECK_FALSE(basin::check_requirements(synthetic(cfg, o, t), {}).has_requirements);
}
