// Statistics over run results. See stats.hpp for the contracts and docs/STATISTICS.md for the
// user-facing description of every test.
#include "stats/stats.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/hypergeometric.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/special_functions/beta.hpp>
#include <boost/math/special_functions/gamma.hpp>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

#include "model/random_bits.hpp"

namespace basin::stats {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kNotANumber = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

void check_confidence(double confidence, const char* who) {
  if (!(confidence > 0.0 && confidence < 1.0)) {
    throw std::invalid_argument(
        fmt::format("{}: confidence must be in (0, 1), got {}", who, confidence));
  }
}

void check_count(std::uint64_t k, std::uint64_t n, const char* who) {
  if (k > n) throw std::invalid_argument(fmt::format("{}: count {} exceeds n = {}", who, k, n));
}

// Boost's hypergeometric distribution takes `unsigned` parameters.
unsigned to_unsigned(std::uint64_t v, const char* who) {
  if (v > std::numeric_limits<unsigned>::max()) {
    throw std::invalid_argument(fmt::format("{}: count {} is too large", who, v));
  }
  return static_cast<unsigned>(v);
}

double ratio(std::uint64_t k, std::uint64_t n) {
  return static_cast<double>(k) / static_cast<double>(n);
}

// A uniform double in [0, 1) (model/random_bits.hpp), so that a seeded Monte Carlo p-value is
// the same on every platform.
double uniform01(std::mt19937_64& rng) {
  return unit_interval(rng());
}

// One draw of Hypergeom(successes K in a population of N, n drawn) by inversion with the
// probabilities visited outward from the mode (m, m+1, m−1, m+2, …): any fixed order of the
// support gives an exact sampler, and this one needs O(standard deviation) steps. The pmf at
// the mode comes from a table of ln k!; its neighbours from the ratio p(x+1)/p(x). The table
// keeps a draw at O(1) + O(sd) instead of one Boost pdf call (about 1 µs) per category and
// table.
// ln k!, tabulated up to a limit (32 MB) and computed beyond it.
class LogFactorial {
 public:
  explicit LogFactorial(std::uint64_t max_k) {
    table_.resize(static_cast<std::size_t>(std::min<std::uint64_t>(max_k, kTableLimit) + 1));
    for (std::size_t k = 0; k < table_.size(); ++k) {
      table_[k] = boost::math::lgamma(static_cast<double>(k) + 1.0);
    }
  }
  double operator()(unsigned k) const {
    return k < table_.size() ? table_[k] : boost::math::lgamma(static_cast<double>(k) + 1.0);
  }

 private:
  static constexpr std::uint64_t kTableLimit = std::uint64_t{1} << 22;
  std::vector<double> table_;
};

unsigned sample_hypergeometric(std::mt19937_64& rng, unsigned K, unsigned n, unsigned N,
                               const LogFactorial& lf) {
  const unsigned lo = n + K > N ? n + K - N : 0u;
  const unsigned hi = std::min(K, n);
  if (lo == hi) return lo;
  const auto mode = static_cast<unsigned>(
      std::clamp(std::floor((double(K) + 1.0) * (double(n) + 1.0) / (double(N) + 2.0)), double(lo),
                 double(hi)));
  // pmf(x) = C(K, x) C(N − K, n − x) / C(N, n).
  const double p_mode = std::exp(lf(K) - lf(mode) - lf(K - mode) + lf(N - K) - lf(n - mode) -
                                 lf(N - K - n + mode) - lf(N) + lf(n) + lf(N - n));
  double u = uniform01(rng) - p_mode;
  if (u < 0.0) return mode;
  const double Kd = K, nd = n, Nd = N;
  unsigned x_up = mode, x_down = mode;
  double p_up = p_mode, p_down = p_mode;
  for (;;) {
    bool moved = false;
    if (x_up < hi) {
      const double x = x_up;
      p_up *= (Kd - x) * (nd - x) / ((x + 1.0) * (Nd - Kd - nd + x + 1.0));
      ++x_up;
      u -= p_up;
      if (u < 0.0) return x_up;
      moved = true;
    }
    if (x_down > lo) {
      const double x = x_down;
      p_down *= x * (Nd - Kd - nd + x) / ((Kd - x + 1.0) * (nd - x + 1.0));
      --x_down;
      u -= p_down;
      if (u < 0.0) return x_down;
      moved = true;
    }
    // The support is exhausted and u is still ≥ 0 only by rounding (the pmf sums to 1 within
    // a few ulps): return the most probable value.
    if (!moved) return mode;
  }
}

}  // namespace

// ---- Binomial intervals -------------------------------------------------------------------

Interval wilson(std::uint64_t k, std::uint64_t n, double confidence) {
  check_confidence(confidence, "wilson");
  check_count(k, n, "wilson");
  if (n == 0) return {0.0, 1.0};
  const double z =
      boost::math::quantile(boost::math::normal_distribution<double>(), 0.5 + 0.5 * confidence);
  const double nd = static_cast<double>(n);
  const double p = ratio(k, n);
  const double z2n = z * z / nd;
  const double center = (p + 0.5 * z2n) / (1.0 + z2n);
  const double half = z / (1.0 + z2n) * std::sqrt(p * (1.0 - p) / nd + 0.25 * z2n / nd);
  // At k = 0 (k = n) the score interval touches 0 (1) exactly; say so instead of leaving a
  // rounding residue of the order of 1e-17.
  return {k == 0 ? 0.0 : std::max(0.0, center - half), k == n ? 1.0 : std::min(1.0, center + half)};
}

double clopper_pearson_lower(std::uint64_t k, std::uint64_t n, double confidence) {
  check_confidence(confidence, "clopper_pearson_lower");
  check_count(k, n, "clopper_pearson_lower");
  if (k == 0) return 0.0;
  // The lower bound p_L solves P(Binom(n, p_L) ≥ k) = 1 − confidence, i.e. the
  // (1 − confidence) quantile of Beta(k, n − k + 1).
  return boost::math::ibeta_inv(static_cast<double>(k), static_cast<double>(n - k + 1),
                                1.0 - confidence);
}

double clopper_pearson_upper(std::uint64_t k, std::uint64_t n, double confidence) {
  check_confidence(confidence, "clopper_pearson_upper");
  check_count(k, n, "clopper_pearson_upper");
  if (k == n) return 1.0;
  // The upper bound p_U solves P(Binom(n, p_U) ≤ k) = 1 − confidence, i.e. the confidence
  // quantile of Beta(k + 1, n − k).
  return boost::math::ibeta_inv(static_cast<double>(k + 1), static_cast<double>(n - k), confidence);
}

Interval clopper_pearson(std::uint64_t k, std::uint64_t n, double confidence) {
  check_confidence(confidence, "clopper_pearson");
  if (n == 0) return {0.0, 1.0};
  // Two one-sided bounds, each at level 1 − (1 − confidence)/2.
  const double one_sided = 0.5 + 0.5 * confidence;
  return {clopper_pearson_lower(k, n, one_sided), clopper_pearson_upper(k, n, one_sided)};
}

// ---- Quantiles ----------------------------------------------------------------------------

double quantile(std::vector<double> values, double p) {
  if (!(p >= 0.0 && p <= 1.0)) {
    throw std::invalid_argument(fmt::format("quantile: p must be in [0, 1], got {}", p));
  }
  std::erase_if(values, [](double v) { return std::isnan(v); });
  if (values.empty()) return kNotANumber;
  std::sort(values.begin(), values.end());
  // Type 7: h = (n − 1) p, interpolate between x_⌊h⌋ and x_⌊h⌋+1 (0-based).
  const double h = static_cast<double>(values.size() - 1) * p;
  const auto i = static_cast<std::size_t>(std::floor(h));
  if (i + 1 >= values.size()) return values.back();
  const double frac = h - static_cast<double>(i);
  if (frac == 0.0) return values[i];  // avoids inf − inf when x_i+1 = +inf
  return values[i] + frac * (values[i + 1] - values[i]);
}

double quantile_upper_bound(std::vector<double> values, double q, double confidence) {
  check_confidence(confidence, "quantile_upper_bound");
  if (!(q > 0.0 && q < 1.0)) {
    throw std::invalid_argument(
        fmt::format("quantile_upper_bound: q must be in (0, 1), got {}", q));
  }
  const std::size_t n = values.size();
  if (n == 0) return kInfinity;
  for (double& v : values) {
    if (std::isnan(v)) v = kInfinity;
  }
  std::sort(values.begin(), values.end());
  // X_(r) ≥ ξ_q unless at least r observations fall below ξ_q; the number below is
  // Binom(n, F(ξ_q⁻)) with F(ξ_q⁻) ≤ q, so P(X_(r) ≥ ξ_q) ≥ P(Binom(n, q) ≤ r − 1). The
  // smallest r meeting the confidence is found by bisection (the cdf increases with r).
  const boost::math::binomial_distribution<double> binom(static_cast<double>(n), q);
  auto covers = [&](std::size_t r) {
    return boost::math::cdf(binom, static_cast<double>(r - 1)) >= confidence;
  };
  if (!covers(n)) return kInfinity;
  std::size_t lo = 1, hi = n;  // covers(hi) holds
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (covers(mid)) {
      hi = mid;
    } else {
      lo = mid + 1;
    }
  }
  return values[hi - 1];
}

// ---- Two proportions ----------------------------------------------------------------------

TestResult fisher_exact(std::uint64_t k1, std::uint64_t n1, std::uint64_t k2, std::uint64_t n2) {
  check_count(k1, n1, "fisher_exact");
  check_count(k2, n2, "fisher_exact");
  TestResult res;
  res.name = "fisher_exact";
  if (n1 == 0 || n2 == 0) {
    res.statistic = 0.0;
    res.p_value = 1.0;
    res.detail = "an empty sample: nothing to test";
    return res;
  }
  res.statistic = ratio(k1, n1) - ratio(k2, n2);
  // Conditional on both margins, k1 ~ Hypergeom(r = k1 + k2 successes among N = n1 + n2,
  // n1 drawn). The two-sided p-value is the probability of every table at most as probable
  // as the observed one. The hypergeometric pmf is unimodal, so that set is the union of two
  // tails: the observed value's own tail and the part of the opposite tail found by bisection.
  const unsigned r = to_unsigned(k1 + k2, "fisher_exact");
  const unsigned nd = to_unsigned(n1, "fisher_exact");
  const unsigned N = to_unsigned(n1 + n2, "fisher_exact");
  const unsigned x = static_cast<unsigned>(k1);
  const boost::math::hypergeometric_distribution<double> dist(r, nd, N);
  const unsigned lo = nd + r > N ? nd + r - N : 0u;
  const unsigned hi = std::min(r, nd);
  const auto mode = static_cast<unsigned>(
      std::clamp(std::floor((double(r) + 1.0) * (double(nd) + 1.0) / (double(N) + 2.0)), double(lo),
                 double(hi)));
  // R's fisher.test treats probabilities within a relative 1e-7 of the observed one as equal,
  // so that tables that tie in exact arithmetic are not split by rounding.
  const double p_obs = boost::math::pdf(dist, x);
  const double threshold = p_obs * (1.0 + 1e-7);
  // The sample odds ratio, when it is defined (not 0/0: a column of the table is empty).
  const double odds_num = static_cast<double>(k1) * static_cast<double>(n2 - k2);
  const double odds_den = static_cast<double>(n1 - k1) * static_cast<double>(k2);
  res.detail = fmt::format("{}/{} vs {}/{}", k1, n1, k2, n2);
  if (odds_num > 0.0 || odds_den > 0.0) {
    res.detail += fmt::format("; sample odds ratio {:.4g}", odds_num / odds_den);
  }
  if (boost::math::pdf(dist, mode) <= threshold) {
    res.p_value = 1.0;  // the observed table is (one of) the most probable
    return res;
  }
  double p = 0.0;
  if (x < mode) {
    p = boost::math::cdf(dist, x);  // P(X ≤ x), summed directly in the left tail
    // The smallest y > mode with pmf(y) ≤ threshold (pmf decreases on [mode, hi]).
    if (boost::math::pdf(dist, hi) <= threshold) {
      unsigned a = mode, b = hi;  // pmf(a) > threshold ≥ pmf(b)
      while (b - a > 1) {
        const unsigned mid = a + (b - a) / 2;
        if (boost::math::pdf(dist, mid) <= threshold) {
          b = mid;
        } else {
          a = mid;
        }
      }
      p += boost::math::cdf(boost::math::complement(dist, b - 1));  // P(X ≥ b)
    }
  } else {
    p = boost::math::cdf(boost::math::complement(dist, x - 1));  // P(X ≥ x), x > mode ≥ lo
    // The largest y < mode with pmf(y) ≤ threshold (pmf increases on [lo, mode]).
    if (boost::math::pdf(dist, lo) <= threshold) {
      unsigned a = lo, b = mode;  // pmf(a) ≤ threshold < pmf(b)
      while (b - a > 1) {
        const unsigned mid = a + (b - a) / 2;
        if (boost::math::pdf(dist, mid) <= threshold) {
          a = mid;
        } else {
          b = mid;
        }
      }
      p += boost::math::cdf(dist, a);  // P(X ≤ a)
    }
  }
  res.p_value = std::min(1.0, p);
  return res;
}

Interval newcombe_difference(std::uint64_t k1, std::uint64_t n1, std::uint64_t k2, std::uint64_t n2,
                             double confidence) {
  check_confidence(confidence, "newcombe_difference");
  check_count(k1, n1, "newcombe_difference");
  check_count(k2, n2, "newcombe_difference");
  if (n1 == 0 || n2 == 0) return {-1.0, 1.0};
  // Newcombe (1998), method 10: combine the distances from each estimate to its own Wilson
  // limits in quadrature, the lower limit of p1 with the upper limit of p2 and vice versa.
  const Interval w1 = wilson(k1, n1, confidence);
  const Interval w2 = wilson(k2, n2, confidence);
  const double p1 = ratio(k1, n1), p2 = ratio(k2, n2), d = p1 - p2;
  const double lower = d - std::hypot(p1 - w1.low, w2.high - p2);
  const double upper = d + std::hypot(w1.high - p1, p2 - w2.low);
  return {std::max(-1.0, lower), std::min(1.0, upper)};
}

// ---- Outcome distributions ----------------------------------------------------------------

TestResult outcome_homogeneity(const OutcomeCounts& a, const OutcomeCounts& b,
                               std::uint64_t replicates) {
  TestResult res;
  res.name = "outcome_homogeneity";
  // Keep the categories seen in either sample.
  std::vector<std::uint64_t> ca, cb, col;
  for (std::size_t j = 0; j < a.size(); ++j) {
    if (a[j] + b[j] == 0) continue;
    ca.push_back(a[j]);
    cb.push_back(b[j]);
    col.push_back(a[j] + b[j]);
  }
  const std::uint64_t na = std::accumulate(ca.begin(), ca.end(), std::uint64_t{0});
  const std::uint64_t nb = std::accumulate(cb.begin(), cb.end(), std::uint64_t{0});
  if (na == 0 || nb == 0) {
    res.detail = "an empty sample: nothing to test";
    return res;
  }
  const std::size_t k = col.size();
  if (k < 2) {
    res.detail = "both samples have a single outcome, the same one";
    return res;
  }
  const std::uint64_t total = na + nb;
  const double Nd = static_cast<double>(total);
  std::vector<double> ea(k), eb(k);
  double min_expected = kInfinity;
  for (std::size_t j = 0; j < k; ++j) {
    ea[j] = static_cast<double>(na) * static_cast<double>(col[j]) / Nd;
    eb[j] = static_cast<double>(nb) * static_cast<double>(col[j]) / Nd;
    min_expected = std::min({min_expected, ea[j], eb[j]});
  }
  // Pearson's X² of a table with the observed margins, given its first row (the second row
  // is the column total minus it).
  auto chi2 = [&](const std::vector<std::uint64_t>& row_a) {
    double s = 0.0;
    for (std::size_t j = 0; j < k; ++j) {
      const double oa = static_cast<double>(row_a[j]);
      const double ob = static_cast<double>(col[j] - row_a[j]);
      s += (oa - ea[j]) * (oa - ea[j]) / ea[j] + (ob - eb[j]) * (ob - eb[j]) / eb[j];
    }
    return s;
  };
  res.statistic = chi2(ca);
  const auto df = static_cast<double>(k - 1);
  if (min_expected >= 5.0 || replicates == 0) {
    res.p_value = boost::math::cdf(
        boost::math::complement(boost::math::chi_squared_distribution<double>(df), res.statistic));
    res.detail = fmt::format("chi-squared, {} df, {} outcome categories", k - 1, k);
    if (min_expected < 5.0) {
      res.detail += fmt::format(
          "; approximate: smallest expected count {:.3g} < 5 and no Monte Carlo replicates",
          min_expected);
    }
    return res;
  }
  // Small expected counts: under H0, given the margins, the first row is multivariate
  // hypergeometric. Draw it category by category (each a univariate hypergeometric of the
  // remaining draws among the remaining population) and count tables at least as extreme.
  std::mt19937_64 rng(kHomogeneitySeed);
  const unsigned total_u = to_unsigned(total, "outcome_homogeneity");
  const LogFactorial log_factorial(total);
  std::vector<std::uint64_t> row(k);
  std::uint64_t extreme = 0;
  // R's chisq.test: a simulated X² within a relative 64 ulps of the observed counts as equal.
  const double bar = res.statistic * (1.0 - 64.0 * std::numeric_limits<double>::epsilon());
  for (std::uint64_t rep = 0; rep < replicates; ++rep) {
    unsigned remaining_pop = total_u;
    auto remaining_draw = static_cast<unsigned>(na);
    for (std::size_t j = 0; j + 1 < k; ++j) {
      const auto cj = static_cast<unsigned>(col[j]);
      const unsigned x =
          sample_hypergeometric(rng, cj, remaining_draw, remaining_pop, log_factorial);
      row[j] = x;
      remaining_draw -= x;
      remaining_pop -= cj;
    }
    row[k - 1] = remaining_draw;  // the last category takes what is left
    if (chi2(row) >= bar) ++extreme;
  }
  res.p_value = static_cast<double>(extreme + 1) / static_cast<double>(replicates + 1);
  res.detail = fmt::format(
      "Monte Carlo conditional test ({} tables, fixed seed): smallest expected count {:.3g} < 5, "
      "so the chi-squared approximation ({} df) is not used",
      replicates, min_expected, k - 1);
  return res;
}

// ---- Kolmogorov–Smirnov -------------------------------------------------------------------

double kolmogorov_q(double lambda) {
  if (std::isnan(lambda)) return kNotANumber;
  if (lambda <= 0.0) return 1.0;
  if (std::isinf(lambda)) return 0.0;
  if (lambda < 1.18) {
    // Jacobi theta form of the cdf: K(λ) = √(2π)/λ Σ exp(−(2k−1)²π²/(8λ²)). At λ = 1.18 the
    // ratio of successive terms is exp(−π²/λ²) < 1e-3, so a handful of terms suffice.
    const double c = -kPi * kPi / (8.0 * lambda * lambda);
    double sum = 0.0;
    for (int k = 1; k < 100; ++k) {
      const double odd = 2.0 * k - 1.0;
      const double term = std::exp(c * odd * odd);
      sum += term;
      if (term <= 1e-17 * sum) break;
    }
    const double cdf = std::sqrt(2.0 * kPi) / lambda * sum;
    return std::clamp(1.0 - cdf, 0.0, 1.0);
  }
  // Alternating series of the tail; at λ ≥ 1.18 its terms fall as exp(−2k²λ²) < 0.062^(k²).
  double sum = 0.0;
  for (int k = 1; k < 100; ++k) {
    const double term = std::exp(-2.0 * k * k * lambda * lambda);
    sum += (k % 2 == 1) ? term : -term;
    if (term <= 1e-17 * sum) break;
  }
  return std::clamp(2.0 * sum, 0.0, 1.0);
}

TestResult ks_two_sample(std::vector<double> a, std::vector<double> b) {
  TestResult res;
  res.name = "ks_two_sample";
  std::erase_if(a, [](double v) { return std::isnan(v); });
  std::erase_if(b, [](double v) { return std::isnan(v); });
  const std::size_t n1 = a.size(), n2 = b.size();
  if (n1 == 0 || n2 == 0) {
    res.detail = "an empty sample: nothing to test";
    return res;
  }
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  // Walk the pooled order one distinct value at a time. After a tie block, i and j count the
  // values ≤ v in each sample, and n1 n2 (F_a(v) − F_b(v)) = i n2 − j n1, an integer: D is
  // computed without rounding, and the exact recursion below compares integers.
  const auto n1i = static_cast<std::int64_t>(n1), n2i = static_cast<std::int64_t>(n2);
  std::vector<char> block_end(n1 + n2 + 1, 0);  // pooled positions that end a tie block
  std::int64_t d_int = 0;
  std::size_t i = 0, j = 0;
  bool ties = false;
  while (i < n1 || j < n2) {
    const double v = (j >= n2 || (i < n1 && a[i] <= b[j])) ? a[i] : b[j];
    const std::size_t i0 = i, j0 = j;
    while (i < n1 && a[i] == v) ++i;
    while (j < n2 && b[j] == v) ++j;
    if (i + j - i0 - j0 > 1) ties = true;
    block_end[i + j] = 1;
    d_int = std::max(
        d_int, std::abs(static_cast<std::int64_t>(i) * n2i - static_cast<std::int64_t>(j) * n1i));
  }
  const double n1d = static_cast<double>(n1), n2d = static_cast<double>(n2);
  res.statistic = static_cast<double>(d_int) / (n1d * n2d);
  if (d_int == 0) {
    res.p_value = 1.0;
    res.detail = "identical empirical distributions";
    return res;
  }
  if (n1 * n2 <= kKsExactLimit) {
    // Under H0 every assignment of the n1 + n2 pooled values to the two samples is equally
    // likely. Follow the assignment as a lattice path (i, j) that steps to (i+1, j) with
    // probability (n1 − i)/(N − i − j); the path realises D* ≥ D as soon as, at the end of a
    // tie block, |i n2 − j n1| ≥ n1 n2 D. That mass is removed and summed: it is the p-value,
    // accurate even when tiny (no 1 − (1 − p) cancellation).
    const std::size_t N = n1 + n2;
    std::vector<double> row(n2 + 1, 0.0), next(n2 + 1, 0.0);
    double p = 0.0;
    row[0] = 1.0;
    for (std::size_t ii = 0; ii <= n1; ++ii) {
      std::fill(next.begin(), next.end(), 0.0);
      for (std::size_t jj = 0; jj <= n2; ++jj) {
        // Arrivals from (ii, jj − 1) were added to row[jj] in this sweep already; arrivals
        // from (ii − 1, jj) in the previous one. Now test the point, then move on.
        double mass = row[jj];
        if (mass == 0.0) continue;
        const std::size_t k = ii + jj;
        if (block_end[k] && std::abs(static_cast<std::int64_t>(ii) * n2i -
                                     static_cast<std::int64_t>(jj) * n1i) >= d_int) {
          p += mass;
          continue;
        }
        if (k == N) continue;
        const double left = static_cast<double>(N - k);
        if (ii < n1) next[jj] += mass * static_cast<double>(n1 - ii) / left;
        if (jj < n2) row[jj + 1] += mass * static_cast<double>(n2 - jj) / left;
      }
      std::swap(row, next);
    }
    res.p_value = std::min(1.0, p);
    res.detail = fmt::format("exact permutation p-value, n = {} and {}{}", n1, n2,
                             ties ? ", conditional on the observed ties" : "");
    return res;
  }
  const double ne = n1d * n2d / (n1d + n2d);
  const double sq = std::sqrt(ne);
  res.p_value = kolmogorov_q((sq + 0.12 + 0.11 / sq) * res.statistic);
  res.detail =
      fmt::format("asymptotic Kolmogorov distribution with Stephens' correction, n = {} and {}{}",
                  n1, n2, ties ? "; ties present, so the p-value is conservative" : "");
  return res;
}

// ---- Multiple testing and planning --------------------------------------------------------

std::vector<double> holm(const std::vector<double>& p) {
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!std::isnan(p[i])) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t x, std::size_t y) { return p[x] < p[y]; });
  std::vector<double> adjusted(p.size(), kNotANumber);
  const std::size_t m = order.size();
  double running = 0.0;
  // The r-th smallest p (0-based) is compared with α/(m − r); scaling it by (m − r) and taking
  // the running maximum turns the step-down procedure into adjusted p-values.
  for (std::size_t r = 0; r < m; ++r) {
    const double scaled = std::min(1.0, static_cast<double>(m - r) * p[order[r]]);
    running = std::max(running, scaled);
    adjusted[order[r]] = running;
  }
  return adjusted;
}

std::uint64_t plan_runs(double p, double confidence, std::uint64_t failures) {
  check_confidence(confidence, "plan_runs");
  if (!(p > 0.0 && p < 1.0)) {
    throw std::invalid_argument(fmt::format("plan_runs: p must be in (0, 1), got {}", p));
  }
  // P(Binom(n, 1 − p) ≤ f) falls as n grows; find the first n where it is ≤ 1 − confidence by
  // doubling and then bisection.
  const double alpha = 1.0 - confidence;
  const auto fd = static_cast<double>(failures);
  auto enough = [&](std::uint64_t n) {
    const boost::math::binomial_distribution<double> binom(static_cast<double>(n), 1.0 - p);
    return boost::math::cdf(binom, fd) <= alpha;
  };
  std::uint64_t lo = failures + 1,
                hi = failures + 1;  // enough(lo − 1) is false: n ≤ f proves nothing
  while (!enough(hi)) {
    lo = hi + 1;
    if (hi > (std::uint64_t{1} << 52)) {
      throw std::invalid_argument("plan_runs: the requirement needs more than 2^52 runs");
    }
    hi *= 2;
  }
  while (lo < hi) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    if (enough(mid)) {
      hi = mid;
    } else {
      lo = mid + 1;
    }
  }
  return hi;
}

}  // namespace basin::stats
