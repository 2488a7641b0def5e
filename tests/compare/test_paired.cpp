// The statistics of `basin compare --paired` (compare/paired.hpp) against known values:
// hand-computed small cases, scipy 1.10.1 (printed by /usr/bin/python3 with the calls quoted at
// each case), a published interval (Fagerland, Lydersen & Laake, "Statistical analysis of
// contingency tables", 2017, ch. 8, via the R package contingencytables) and brute-force
// enumerations written here. Then compare_paired on synthetic paired data.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "compare/paired.hpp"
#include "stats/stats.hpp"

using namespace basin;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

// Two-sided p-value of W+ over all 2^n sign assignments of the midranks of |d| (zeros dropped),
// by enumeration: the definition of the conditional exact test.
double wilcoxon_brute_force(const std::vector<double>& d) {
  std::vector<double> x;
  for (double v : d)
    if (v != 0.0) x.push_back(v);
  const std::size_t n = x.size();
  std::vector<double> rank(n);
  for (std::size_t i = 0; i < n; ++i) {
    double below = 0, equal = 0;
    for (std::size_t j = 0; j < n; ++j) {
      below += std::fabs(x[j]) < std::fabs(x[i]);
      equal += std::fabs(x[j]) == std::fabs(x[i]);
    }
    rank[i] = below + (equal + 1.0) / 2.0;
  }
  double w = 0;
  for (std::size_t i = 0; i < n; ++i) w += x[i] > 0 ? rank[i] : 0.0;
  double le = 0, ge = 0;
  const std::uint64_t total = std::uint64_t{1} << n;
  for (std::uint64_t mask = 0; mask < total; ++mask) {
    double s = 0;
    for (std::size_t i = 0; i < n; ++i) s += (mask >> i & 1) ? rank[i] : 0.0;
    le += s <= w;
    ge += s >= w;
  }
  return std::min(1.0, 2.0 * std::min(le, ge) / static_cast<double>(total));
}

// Median of every Walsh average by forming them all.
double hodges_lehmann_brute_force(const std::vector<double>& d) {
  std::vector<double> w;
  for (std::size_t i = 0; i < d.size(); ++i)
    for (std::size_t j = i; j < d.size(); ++j) w.push_back(0.5 * (d[i] + d[j]));
  std::sort(w.begin(), w.end());
  const std::size_t m = w.size();
  return m % 2 ? w[m / 2] : 0.5 * (w[m / 2 - 1] + w[m / 2]);
}

}  // namespace

TEST_CASE("McNemar exact p-value: hand-computed cases and scipy.stats.binomtest", "[paired]") {
  // By hand: b = 5, c = 0: 2 P(X <= 0) = 2/32; b = 1, c = 4: 2 (1 + 5)/32; b = 10, c = 2:
  // 2 (1 + 12 + 66)/4096; b = c: 1; no discordant pair: 1.
  CHECK(paired::mcnemar_exact(5, 0).p_value == 0.0625);
  CHECK(paired::mcnemar_exact(0, 5).p_value == 0.0625);
  CHECK_THAT(paired::mcnemar_exact(1, 4).p_value, WithinRel(12.0 / 32.0, 1e-14));
  CHECK_THAT(paired::mcnemar_exact(10, 2).p_value, WithinRel(158.0 / 4096.0, 1e-14));
  CHECK(paired::mcnemar_exact(3, 3).p_value == 1.0);
  CHECK(paired::mcnemar_exact(4, 3).p_value == 1.0);
  CHECK(paired::mcnemar_exact(0, 0).p_value == 1.0);
  CHECK(paired::mcnemar_exact(7, 2).statistic == 7.0);
  // scipy.stats.binomtest(b, b + c, 0.5).pvalue
  CHECK_THAT(paired::mcnemar_exact(0, 7).p_value, WithinRel(0.015625, 1e-12));
  CHECK_THAT(paired::mcnemar_exact(130, 100).p_value, WithinRel(0.05561357778139239, 1e-9));
  CHECK_THAT(paired::mcnemar_exact(40, 10).p_value, WithinRel(2.3861331676755526e-05, 1e-9));
  CHECK_THAT(paired::mcnemar_exact(1000, 1100).p_value, WithinRel(0.030720707864242486, 1e-9));
}

TEST_CASE("Newcombe paired interval: published value and the independent case", "[paired]") {
  // Cavo et al. 2012 (Fagerland et al. 2017, ch. 8): table [[59, 6], [16, 80]], Newcombe
  // square-and-add: estimate -0.0621, 95% CI -0.1186 to -0.0046.
  const stats::Interval ci = paired::newcombe_paired_difference(59, 6, 16, 80, 0.95);
  CHECK_THAT(ci.low, WithinAbs(-0.1186, 5e-5));
  CHECK_THAT(ci.high, WithinAbs(-0.0046, 5e-5));
  // Bentur et al. 2009, [[1, 1], [7, 12]] (ad - bc = 5 > n/2: the correction applies); the
  // formula evaluated in Python: -0.506920226686141, -0.02555912416485978.
  const stats::Interval ci2 = paired::newcombe_paired_difference(1, 1, 7, 12, 0.95);
  CHECK_THAT(ci2.low, WithinAbs(-0.506920226686141, 1e-12));
  CHECK_THAT(ci2.high, WithinAbs(-0.02555912416485978, 1e-12));
  // With 0 <= ad - bc <= n/2 (here 13 * 18 - 17 * 12 = 30 = n/2) the correlation term vanishes, and
  // the interval is Newcombe's hybrid score interval of two independent samples of n.
  const stats::Interval indep = stats::newcombe_difference(30, 60, 25, 60, 0.99);
  const stats::Interval pair = paired::newcombe_paired_difference(13, 17, 12, 18, 0.99);
  CHECK_THAT(pair.low, WithinAbs(indep.low, 1e-14));
  CHECK_THAT(pair.high, WithinAbs(indep.high, 1e-14));
  // Identical outcomes in every pair: a point estimate of 0, an interval that contains it.
  const stats::Interval same = paired::newcombe_paired_difference(50, 0, 0, 10, 0.95);
  CHECK(same.low <= 0.0);
  CHECK(same.high >= 0.0);
  CHECK(paired::newcombe_paired_difference(0, 0, 0, 0, 0.95).low == -1.0);
}

TEST_CASE("Wilcoxon signed-rank exact p-value: hand-computed and scipy", "[paired]") {
  // n = 5, all positive: W+ = 15, P(W+ >= 15) = 1/32, p = 2/32.
  stats::TestResult r = paired::wilcoxon_signed_rank({1, 2, 3, 4, 5});
  CHECK(r.statistic == 15.0);
  CHECK(r.p_value == 0.0625);
  // One negative smallest difference: W+ = 14, {1..5} and {2..5} reach 14: p = 2 * 2/32.
  r = paired::wilcoxon_signed_rank({-1, 2, 3, 4, 5});
  CHECK(r.statistic == 14.0);
  CHECK(r.p_value == 0.125);
  // Zeros are dropped: the same as above.
  CHECK(paired::wilcoxon_signed_rank({0, -1, 2, 0, 3, 4, 5}).p_value == 0.125);
  // Symmetric: p = 1.
  CHECK(paired::wilcoxon_signed_rank({-1, 1}).p_value == 1.0);
  CHECK(paired::wilcoxon_signed_rank({}).p_value == 1.0);
  CHECK(paired::wilcoxon_signed_rank({0, 0, 0}).p_value == 1.0);
  // scipy.stats.wilcoxon(d, method='exact') with d = np.round(default_rng(11).normal(0.3, 1, 20),
  // 6): statistic (min(W+, W-)) 35, pvalue 0.0072956085205078125.
  const std::vector<double> d = {0.334193,  1.659748, 1.524721, -0.210307, 0.00203,
                                 -0.227384, 0.869726, 0.243936, 1.046886,  -1.547325,
                                 1.866549,  0.203568, 0.980378, 0.163434,  -0.079099,
                                 0.76311,   1.124514, 0.09747,  0.147214,  0.985699};
  r = paired::wilcoxon_signed_rank(d);
  CHECK(210.0 - r.statistic == 35.0);  // W- = n(n+1)/2 - W+
  CHECK_THAT(r.p_value, WithinRel(0.0072956085205078125, 1e-12));
  CHECK(r.detail.find("exact") != std::string::npos);
}

TEST_CASE("Wilcoxon exact p-value with ties equals the enumeration of all sign assignments",
          "[paired]") {
  std::mt19937_64 rng(20260);
  for (int rep = 0; rep < 20; ++rep) {
    std::vector<double> d;
    std::uniform_int_distribution<int> value(-4, 6);
    const int n = 6 + rep % 9;  // up to 14 values, heavy ties and some zeros
    for (int i = 0; i < n; ++i) d.push_back(0.5 * value(rng));
    INFO("repetition " << rep);
    CHECK_THAT(paired::wilcoxon_signed_rank(d).p_value, WithinAbs(wilcoxon_brute_force(d), 1e-13));
  }
}

TEST_CASE("Wilcoxon normal approximation matches scipy with ties, zeros and correction",
          "[paired]") {
  // d2 = np.round(default_rng(11) after the 20 draws above .normal(0.2, 1, 80), 1): 4 zeros,
  // 76 nonzero (> 50: normal approximation), many ties.
  // scipy.stats.wilcoxon(d2, method='approx', correction=True): statistic 1137.0,
  // pvalue 0.09172672464971753.
  const std::vector<double> d2 = {
      -0.7, -1.3, 0.6,  -0.5, -1.7, -0.6, -0.3, -1.0, -1.3, 0.2,  1.1,  -0.0, -0.5, 0.6,
      0.9,  -0.1, 0.7,  1.2,  -0.0, -0.6, 0.5,  0.4,  1.3,  -1.1, -0.5, -0.6, -1.5, 0.3,
      0.7,  -0.5, 1.6,  1.0,  0.8,  0.6,  1.2,  -1.1, 0.8,  0.8,  -1.6, 0.5,  -0.1, 1.0,
      -0.2, 0.2,  0.5,  -0.7, 0.8,  0.1,  0.7,  -0.3, 1.3,  0.8,  0.0,  0.8,  1.5,  2.0,
      -1.4, 1.1,  0.7,  0.1,  -0.8, 1.5,  -1.1, 0.8,  1.5,  -1.4, -0.1, -1.1, 0.4,  1.7,
      2.2,  -1.6, -0.4, 0.9,  1.8,  0.6,  -0.5, 0.5,  0.2,  -0.0};
  REQUIRE(d2.size() == 80);
  const stats::TestResult r = paired::wilcoxon_signed_rank(d2);
  CHECK(std::min(r.statistic, 76.0 * 77.0 / 2.0 - r.statistic) == 1137.0);
  CHECK_THAT(r.p_value, WithinRel(0.09172672464971753, 1e-9));
  CHECK(r.detail.find("normal approximation") != std::string::npos);
  CHECK(r.detail.find("4 zero differences dropped") != std::string::npos);
}

TEST_CASE("Hodges-Lehmann estimate equals the median of all Walsh averages", "[paired]") {
  // {1, 2, 3}: averages 1, 1.5, 2, 2, 2.5, 3, median 2.
  CHECK(paired::hodges_lehmann({3, 1, 2}) == 2.0);
  CHECK(paired::hodges_lehmann({5}) == 5.0);
  CHECK(paired::hodges_lehmann({-1, 1}) == 0.0);
  CHECK(std::isnan(paired::hodges_lehmann({})));
  std::mt19937_64 rng(77);
  std::normal_distribution<double> normal(0.3, 2.0);
  std::uniform_int_distribution<int> small(-3, 3);
  for (int rep = 0; rep < 30; ++rep) {
    std::vector<double> d;
    const int n = 1 + rep * 7;
    for (int i = 0; i < n; ++i) d.push_back(rep % 3 == 0 ? double(small(rng)) : normal(rng));
    INFO("repetition " << rep << ", n = " << n);
    CHECK(paired::hodges_lehmann(d) == hodges_lehmann_brute_force(d));
  }
}

namespace {

// Synthetic paired data: `rows` sweep rows of n pairs; pair outcome drawn from the four cells.
PairedData synthetic(std::size_t rows, std::size_t n, const std::vector<int>& outcomes,
                     const std::vector<double>& t_settle) {
  PairedData p;
  p.data.path = "synthetic.h5";
  for (std::size_t s = 0; s < rows; ++s) {
    if (rows > 1) p.data.sweep_values.push_back(double(s));
    for (std::size_t i = 0; i < n; ++i) {
      p.data.sweep_index.push_back(static_cast<std::int64_t>(s));
      p.index.push_back(static_cast<std::int64_t>(i));
    }
  }
  p.data.outcome.assign(outcomes.begin(), outcomes.end());
  p.data.t_settle = t_settle;
  return p;
}

PairingCheck paired_ok() {
  PairingCheck c;
  c.paired = true;
  return c;
}

}  // namespace

TEST_CASE("compare_paired counts b and c, lists the discordant pairs and Holm-adjusts",
          "[paired][compare]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // Two sweep rows of 4 pairs. Row 0: (conv, conv), (conv, not), (conv, not), (not, not);
  // row 1: (not, conv), (conv, conv), (conv, conv), (conv, conv).
  const std::vector<int> oa = {0, 0, 0, 2, 2, 0, 0, 0};
  const std::vector<int> ob = {0, 1, 2, 2, 0, 0, 0, 0};
  const std::vector<double> ta = {10, 11, 12, nan, nan, 20, 21, 22};
  const std::vector<double> tb = {9, nan, nan, nan, 30, 20, 25, 19};
  const PairedData a = synthetic(2, 4, oa, ta), b = synthetic(2, 4, ob, tb);
  const PairedReport rep = compare_paired(a, b, 0.05, paired_ok());
  REQUIRE(rep.rows.size() == 3);  // two rows and the pooled one
  CHECK(rep.rows[0].both == 1);
  CHECK(rep.rows[0].a_only == 2);
  CHECK(rep.rows[0].b_only == 0);
  CHECK(rep.rows[0].neither == 1);
  CHECK(rep.rows[1].a_only == 0);
  CHECK(rep.rows[1].b_only == 1);
  CHECK(rep.rows[1].both == 3);
  CHECK(rep.rows[2].sweep_index == -1);
  CHECK(rep.rows[2].a_only == 2);
  CHECK(rep.rows[2].b_only == 1);
  CHECK(rep.rows[2].pairs == 8);
  // Settling-time differences t_A - t_B: row 0 {1}; row 1 {0, -4, 3}: median 0, HL over
  // {0, -4, 3}: Walsh averages -4, -2, -0.5, 0, 1.5, 3: median (-0.5 + 0)/2 = -0.25.
  CHECK(rep.rows[0].settle_pairs == 1);
  CHECK(rep.rows[1].settle_pairs == 3);
  CHECK(rep.rows[1].settle_nonzero == 2);
  CHECK(rep.rows[1].median_difference == 0.0);
  CHECK(rep.rows[1].hodges_lehmann == -0.25);
  REQUIRE(rep.discordant.size() == 3);
  CHECK(rep.discordant[0].row == 1);
  CHECK(rep.discordant[1].row == 2);
  CHECK(rep.discordant[2].row == 4);
  CHECK(rep.discordant[2].sweep_index == 1);
  CHECK(rep.discordant[2].index == 0);
  CHECK(rep.discordant[2].outcome_a == 2);
  CHECK(rep.discordant[2].outcome_b == 0);
  REQUIRE(rep.tests.size() == 6);
  CHECK(rep.tests[0].p_value == paired::mcnemar_exact(2, 0).p_value);  // 0.5
  CHECK(rep.tests[2].p_value == 1.0);                                  // b = 0, c = 1
  std::vector<double> p;
  for (const CompareTest& t : rep.tests) p.push_back(t.p_value);
  const std::vector<double> adj = stats::holm(p);
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (std::isnan(adj[i]))
      CHECK(std::isnan(rep.tests[i].p_adjusted));
    else
      CHECK(rep.tests[i].p_adjusted == adj[i]);
  }
  CHECK_FALSE(rep.significant_any);
  // The text lists at most N discordant pairs; the JSON all of them without a limit.
  const std::string text = format_paired(rep, 2);
  CHECK(text.find("... and 1 more") != std::string::npos);
  const std::string json = paired_json(rep, std::nullopt);
  CHECK(json.find("\"discordant_total\":3") != std::string::npos);
  CHECK(json.find("\"row\":4") != std::string::npos);
  CHECK(paired_json(rep, 1).find("\"row\":2") == std::string::npos);
}

TEST_CASE("compare_paired: a study against itself and a clear difference", "[paired][compare]") {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::size_t n = 200;
  std::vector<int> oa(n), ob(n);
  std::vector<double> ta(n), tb(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double x = u(rng);
    oa[i] = x < 0.9 ? 0 : 2;
    ob[i] = x < 0.6 ? 0 : 2;  // B converges on a subset of A's samples
    ta[i] = oa[i] == 0 ? 50 + 10 * u(rng) : std::numeric_limits<double>::quiet_NaN();
    tb[i] = ob[i] == 0 ? ta[i] + 5 : std::numeric_limits<double>::quiet_NaN();
  }
  const PairedData a = synthetic(1, n, oa, ta), b = synthetic(1, n, ob, tb);
  const PairedReport self = compare_paired(a, a, 0.01, paired_ok());
  REQUIRE(self.rows.size() == 1);
  CHECK(self.rows[0].a_only == 0);
  CHECK(self.rows[0].b_only == 0);
  CHECK(self.discordant.empty());
  CHECK(std::isnan(self.tests[0].p_value));  // no discordant pair: not a hypothesis
  CHECK(std::isnan(self.tests[1].p_value));  // every difference is zero
  CHECK_FALSE(self.significant_any);
  const PairedReport diff = compare_paired(a, b, 0.01, paired_ok());
  CHECK(diff.rows[0].b_only == 0);
  CHECK(diff.rows[0].a_only > 40);
  CHECK(diff.tests[0].significant);
  CHECK(diff.tests[1].significant);  // t_B = t_A + 5 in every pair
  CHECK_THAT(diff.rows[0].hodges_lehmann, WithinAbs(-5.0, 1e-12));
  CHECK(diff.significant_any);
  // Not paired: no rows, no tests.
  PairingCheck no;
  no.mismatch = "the seeds differ";
  const PairedReport unpaired = compare_paired(a, b, 0.01, no);
  CHECK(unpaired.rows.empty());
  CHECK(unpaired.tests.empty());
  CHECK(paired_json(unpaired, std::nullopt).find("\"verdict\":\"unpaired\"") != std::string::npos);
}

TEST_CASE("Hodges-Lehmann interval: the exact ranks of the signed-rank table", "[paired]") {
  // n = 10 at 95 %: P(W+ <= 8) = 25/1024 = 0.0244 <= 0.025 < P(W+ <= 9) = 0.0322, so k = 9 and
  // the interval is [W_(9), W_(47)] of the 55 Walsh averages (Hollander & Wolfe's table: 47).
  // The averages of these d were sorted by Python: W_(9) = 0.1, W_(47) = 2.2.
  const std::vector<double> d{1.5, -0.3, 2.2, 0.7, 3.1, -1.2, 0.4, 1.9, 2.8, 0.1};
  const basin::stats::Interval ci = basin::paired::hodges_lehmann_interval(d, 0.95);
  CHECK(ci.low == 0.1);
  CHECK(ci.high == 2.2);
  const double hl = basin::paired::hodges_lehmann(d);
  CHECK(ci.low <= hl);
  CHECK(hl <= ci.high);
  // n = 5: P(W+ <= 0) = 1/32 > 0.025, no finite interval.
  const auto five = basin::paired::hodges_lehmann_interval({1, 2, 3, 4, 5}, 0.95);
  CHECK(std::isinf(five.low));
  CHECK(std::isinf(five.high));
}

TEST_CASE("Hodges-Lehmann interval covers the centre at least at its confidence (statistical)",
          "[paired][statistical]") {
  // Symmetric differences N(0.3, 1), n = 80 (the normal-approximation branch above 50) and
  // n = 30 (exact), 1500 repetitions each, seed fixed: the miss rate must stay below 5 % + 3
  // standard errors (0.0169); a correct implementation exceeds it with probability < 0.2 %.
  std::mt19937_64 rng(424242);
  std::normal_distribution<double> g(0.3, 1.0);
  for (std::size_t n : {30u, 80u}) {
    int miss = 0;
    for (int r = 0; r < 1500; ++r) {
      std::vector<double> d(n);
      for (double& x : d) x = g(rng);
      const auto ci = basin::paired::hodges_lehmann_interval(d, 0.95);
      miss += !(ci.low <= 0.3 && 0.3 <= ci.high);
    }
    INFO("n = " << n << ": " << miss << " misses of 1500");
    CHECK(miss <= static_cast<int>(1500 * (0.05 + 0.0169)));
  }
}
