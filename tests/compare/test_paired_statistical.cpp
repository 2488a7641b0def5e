// Error rates of the paired tests of `basin compare --paired` (compare/paired.hpp), measured on
// synthetic pairs under the null hypothesis (false alarms) and under a known shift (power), at
// level A = 0.05; docs/STATISTICS.md ("Paired comparison") quotes the numbers this prints.
//
// How the assertions can fail by chance (every generator has a fixed seed, so a build either
// passes or fails deterministically; these are probabilities over seeds):
//  * rate_matches(x, R, s): the two-sided 99.9 % Clopper–Pearson interval of x/R contains s, the
//    exact size computed here by enumeration: false failure ≤ 0.001.
//  * size_at_most(x, R, A): that interval reaches down to A; false failure ≤ 0.0005 when the
//    true size is ≤ A.
//  * power_at_least(x, R, 0.9): x/R ≥ 0.9 where the true power is ≥ 0.97 (McNemar: 0.9915 exactly;
//    Wilcoxon: about 0.98): false failure ≤ P(Binom(300, 0.97) < 270) < 1e-4.
// With 7 random assertions the chance of any false failure for a random seed is below 0.5 %.
#include <boost/math/distributions/binomial.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "compare/paired.hpp"
#include "stats/stats.hpp"

using namespace basin;

namespace {

constexpr double kA = 0.05;

stats::Interval interval_of(const char* what, std::uint64_t x, std::uint64_t r) {
  const stats::Interval ci = stats::clopper_pearson(x, r, 0.999);
  std::printf("  %-12s %5llu / %5llu = %.4f  99.9%% CI [%.4f, %.4f]\n", what, (unsigned long long)x,
              (unsigned long long)r, double(x) / double(r), ci.low, ci.high);
  return ci;
}

void rate_matches(std::uint64_t x, std::uint64_t r, double exact) {
  const stats::Interval ci = interval_of("rejections", x, r);
  INFO(x << " / " << r << ", 99.9% CI [" << ci.low << ", " << ci.high << "], exact " << exact);
  CHECK(ci.low <= exact);
  CHECK(ci.high >= exact);
}

void size_at_most(std::uint64_t x, std::uint64_t r, double a) {
  const stats::Interval ci = interval_of("false alarm", x, r);
  INFO(x << " / " << r << ", 99.9% CI [" << ci.low << ", " << ci.high << "], level " << a);
  CHECK(ci.low <= a);
}

void power_at_least(std::uint64_t x, std::uint64_t r, double q) {
  interval_of("power", x, r);
  INFO(x << " / " << r << ", required " << q);
  CHECK(double(x) >= q * double(r));
}

// One pair's cell: 0 both converged, 1 only A, 2 only B, 3 neither.
std::vector<int> pair_cells(std::mt19937_64& rng, std::size_t n, const std::vector<double>& prob) {
  std::discrete_distribution<int> cell(prob.begin(), prob.end());
  std::vector<int> v(n);
  for (int& c : v) c = cell(rng);
  return v;
}

// Of R simulated studies of n pairs with cell probabilities `prob`, how many McNemar's exact
// test rejects at A.
std::uint64_t mcnemar_rejections(std::mt19937_64& rng, std::uint64_t R, std::size_t n,
                                 const std::vector<double>& prob) {
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    std::uint64_t b = 0, c = 0;
    for (int cell : pair_cells(rng, n, prob)) {
      b += cell == 1;
      c += cell == 2;
    }
    rejections += paired::mcnemar_exact(b, c).p_value <= kA;
  }
  return rejections;
}

// Exact rejection rate of McNemar's exact test with n pairs whose discordance probability is q,
// a share `share_a` of the discordant pairs being "only A": Σ_m P(b + c = m) Σ_b P(b | m)
// 1[p(b, m − b) ≤ A]. With share_a = 1/2 (H0) this is the size, otherwise the power.
double mcnemar_rejection_rate(std::uint64_t n, double q, double share_a) {
  const boost::math::binomial_distribution<double> discordant(double(n), q);
  double size = 0.0;
  for (std::uint64_t m = 1; m <= n; ++m) {
    const boost::math::binomial_distribution<double> split(double(m), share_a);
    double reject = 0.0;
    for (std::uint64_t b = 0; b <= m; ++b)
      if (paired::mcnemar_exact(b, m - b).p_value <= kA)
        reject += boost::math::pdf(split, double(b));
    size += boost::math::pdf(discordant, double(m)) * reject;
  }
  return size;
}

// Exact size of the exact Wilcoxon test for n continuous differences: the null distribution of
// W+ (subsets of {1..n} by their sum) and the p-value of every w.
double wilcoxon_exact_size(std::size_t n) {
  const std::size_t total = n * (n + 1) / 2;
  std::vector<double> p(total + 1, 0.0);
  p[0] = 1.0;
  for (std::size_t r = 1; r <= n; ++r)
    for (std::size_t s = total; s + 1 > 0; --s) p[s] = 0.5 * (p[s] + (s >= r ? p[s - r] : 0.0));
  double size = 0.0, below = 0.0;
  for (std::size_t w = 0; w <= total; ++w) {
    const double le = below + p[w];
    double ge = 0.0;
    for (std::size_t v = w; v <= total; ++v) ge += p[v];
    if (std::min(1.0, 2.0 * std::min(le, ge)) <= kA) size += p[w];
    below = le;
  }
  return size;
}

}  // namespace

TEST_CASE("McNemar exact test: false-alarm rate equals its exact size, and power",
          "[paired][statistical]") {
  // 300 pairs: both converge 0.80, neither 0.10, only A 0.05, only B 0.05 (H0: P_A = P_B).
  const double size = mcnemar_rejection_rate(300, 0.10, 0.5);
  std::printf("  McNemar exact size, n = 300, P(discordant) = 0.1, A = 0.05: %.4f\n", size);
  CHECK(size <= kA);  // an exact test: never above the level
  std::mt19937_64 rng(11);
  const std::uint64_t R = 2000;
  const std::uint64_t rejections = mcnemar_rejections(rng, R, 300, {0.80, 0.05, 0.05, 0.10});
  rate_matches(rejections, R, size);
  // Power: only A 0.08 against only B 0.02 (P_A − P_B = 0.06) in 500 pairs; exact power from
  // the same sum with share_a = 0.8.
  const double power = mcnemar_rejection_rate(500, 0.10, 0.8);
  std::printf("  McNemar exact power, n = 500, P(only A) = 0.08, P(only B) = 0.02: %.4f\n", power);
  CHECK(power >= 0.97);
  const std::uint64_t R2 = 300;
  const std::uint64_t detections = mcnemar_rejections(rng, R2, 500, {0.80, 0.08, 0.02, 0.10});
  rate_matches(detections, R2, power);
  CHECK(double(detections) >= 0.9 * double(R2));
}

TEST_CASE("Wilcoxon signed-rank: false-alarm rates (exact and normal regimes) and power",
          "[paired][statistical]") {
  std::mt19937_64 rng(1979);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::uint64_t R = 2000;
  // Exact regime: 30 continuous differences symmetric about 0.
  const double size30 = wilcoxon_exact_size(30);
  std::printf("  Wilcoxon exact size, n = 30, A = 0.05: %.4f\n", size30);
  CHECK(size30 <= kA);
  std::uint64_t rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    std::vector<double> d(30);
    for (double& x : d) x = g(rng);
    rejections += paired::wilcoxon_signed_rank(d).p_value <= kA;
  }
  rate_matches(rejections, R, size30);
  // Normal regime with heavy ties and zeros: 120 differences rounded to 0.5 s.
  rejections = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    std::vector<double> d(120);
    for (double& x : d) x = 0.5 * std::round(2.0 * g(rng));
    rejections += paired::wilcoxon_signed_rank(d).p_value <= kA;
  }
  size_at_most(rejections, R, kA);
  // Power: a shift of 0.4 standard deviations in 100 pairs.
  const std::uint64_t R2 = 300;
  std::uint64_t detections = 0;
  for (std::uint64_t r = 0; r < R2; ++r) {
    std::vector<double> d(100);
    for (double& x : d) x = 0.4 + g(rng);
    detections += paired::wilcoxon_signed_rank(d).p_value <= kA;
  }
  power_at_least(detections, R2, 0.9);
}

TEST_CASE("compare_paired: family-wise false-alarm rate over three sweep rows and the pooled row",
          "[paired][statistical]") {
  // Two studies of three sweep rows of 200 pairs, the same law of pairs in A and B (the cells
  // 0.8 / 0.05 / 0.05 / 0.1, settling-time differences symmetric about 0): 8 p-values, Holm at
  // A; the probability of any "different" verdict must be ≤ A.
  std::mt19937_64 rng(2026);
  std::normal_distribution<double> g(0.0, 3.0);
  std::uniform_real_distribution<double> base(40.0, 80.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t rows = 3, n = 200;
  const std::uint64_t R = 400;
  PairingCheck ok;
  ok.paired = true;
  std::uint64_t false_alarms = 0;
  for (std::uint64_t r = 0; r < R; ++r) {
    PairedData a, b;
    a.data.sweep_values = b.data.sweep_values = {1.0, 2.0, 3.0};
    for (std::size_t s = 0; s < rows; ++s) {
      for (int cell : pair_cells(rng, n, {0.80, 0.05, 0.05, 0.10})) {
        const bool ca = cell == 0 || cell == 1, cb = cell == 0 || cell == 2;
        const double t = base(rng);
        for (PairedData* p : {&a, &b}) {
          const bool conv = p == &a ? ca : cb;
          p->data.outcome.push_back(conv ? 0 : 2);
          p->data.t_settle.push_back(conv ? t + g(rng) : nan);
          p->data.sweep_index.push_back(static_cast<std::int64_t>(s));
          p->index.push_back(static_cast<std::int64_t>(p->index.size() % n));
        }
      }
    }
    const PairedReport rep = compare_paired(a, b, kA, ok);
    REQUIRE(rep.tests.size() == 8);
    false_alarms += rep.significant_any;
  }
  size_at_most(false_alarms, R, kA);
}
