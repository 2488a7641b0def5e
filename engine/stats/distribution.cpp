// Distribution-free statistics of a continuous metric. See distribution.hpp for the contracts
// and docs/STATISTICS.md for the user-facing description.
#include "stats/distribution.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace basin::stats {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kNotANumber = std::numeric_limits<double>::quiet_NaN();

void check_level(double p, double confidence, const char* who) {
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument(
        fmt::format("{}: confidence must be in (0, 1), got {}", who, confidence));
  if (!(p > 0.0 && p < 1.0))
    throw std::invalid_argument(fmt::format("{}: p must be in (0, 1), got {}", who, p));
}

std::vector<double> finite_or_inf(const std::vector<double>& v) {
  std::vector<double> out;
  out.reserve(v.size());
  for (double x : v)
    if (!std::isnan(x)) out.push_back(x);
  return out;
}

// Type-7 quantile of a sorted sample without NaN (stats::quantile without its copy and sort).
double sorted_quantile(const std::vector<double>& s, double p) {
  if (s.empty()) return kNotANumber;
  const double h = p * static_cast<double>(s.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, s.size() - 1);
  if (s[lo] == s[hi]) return s[lo];  // also keeps inf − inf out
  return s[lo] + (h - static_cast<double>(lo)) * (s[hi] - s[lo]);
}

}  // namespace

QuantileCI quantile_ci(const std::vector<double>& sorted, double p, double confidence) {
  check_level(p, confidence, "quantile_ci");
  QuantileCI q;
  q.p = p;
  q.estimate = sorted_quantile(sorted, p);
  q.low = -kInfinity;
  q.high = kInfinity;
  const std::size_t n = sorted.size();
  if (n == 0) return q;
  const double tail = 0.5 * (1.0 - confidence);
  const boost::math::binomial_distribution<double> binom(static_cast<double>(n), p);
  const auto cdf = [&](std::size_t k) { return boost::math::cdf(binom, static_cast<double>(k)); };
  // Lower end: the largest l ≥ 1 with P(B ≤ l − 1) ≤ tail; the cdf increases with l, so
  // bisect over [1, n] (l = 1 qualifies exactly when (1 − p)^n ≤ tail).
  if (cdf(0) <= tail) {
    std::size_t lo = 1, hi = n;  // cdf(lo − 1) ≤ tail
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo + 1) / 2;
      if (cdf(mid - 1) <= tail)
        lo = mid;
      else
        hi = mid - 1;
    }
    q.low = sorted[lo - 1];
    q.low_bounded = true;
  }
  // Upper end: the smallest u ≤ n with P(B ≥ u) = 1 − P(B ≤ u − 1) ≤ tail.
  const auto upper_ok = [&](std::size_t u) { return 1.0 - cdf(u - 1) <= tail; };
  if (upper_ok(n)) {
    std::size_t lo = 1, hi = n;  // upper_ok(hi)
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if (upper_ok(mid))
        hi = mid;
      else
        lo = mid + 1;
    }
    q.high = sorted[hi - 1];
    q.high_bounded = true;
  }
  return q;
}

std::uint64_t min_n_two_sided(double p, double confidence) {
  check_level(p, confidence, "min_n_two_sided");
  const double tail = 0.5 * (1.0 - confidence);
  const double worst = std::max(p, 1.0 - p);  // the end that needs more runs
  return static_cast<std::uint64_t>(std::ceil(std::log(tail) / std::log(worst) - 1e-12));
}

MetricSummary summarize(std::vector<double> values, double confidence) {
  MetricSummary s;
  const std::size_t all = values.size();
  values = finite_or_inf(values);
  std::sort(values.begin(), values.end());
  s.n = values.size();
  s.n_undefined = all - values.size();
  s.mean = s.max = kNotANumber;
  if (!values.empty()) {
    double sum = 0.0;
    for (double v : values) sum += v;
    s.mean = sum / static_cast<double>(values.size());
    s.max = values.back();
  }
  for (double p : kReportedQuantiles) s.quantiles.push_back(quantile_ci(values, p, confidence));
  return s;
}

ExceedanceTest quantile_bound_test(const std::vector<double>& values, double q, double bound,
                                   double confidence) {
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument(
        fmt::format("quantile_bound_test: confidence must be in (0, 1), got {}", confidence));
  if (!(q > 0.0 && q <= 1.0))
    throw std::invalid_argument(fmt::format("quantile_bound_test: q must be in (0, 1], got {}", q));
  ExceedanceTest t;
  t.n = values.size();
  for (double v : values) t.exceedances += std::isnan(v) || v > bound;
  if (t.n == 0) return t;  // nothing shows the requirement
  if (q == 1.0) {          // the sample maximum: no confidence
    t.any_allowed = true;
    t.allowed = 0;
    t.p_value = t.exceedances == 0 ? 0.0 : 1.0;
    t.pass = t.exceedances == 0;
    return t;
  }
  const boost::math::binomial_distribution<double> binom(static_cast<double>(t.n), 1.0 - q);
  const auto cdf = [&](std::uint64_t e) { return boost::math::cdf(binom, static_cast<double>(e)); };
  const double alpha = 1.0 - confidence;
  t.p_value = cdf(t.exceedances);
  t.pass = t.p_value <= alpha;
  t.any_allowed = cdf(0) <= alpha;
  if (t.any_allowed) {
    std::uint64_t lo = 0, hi = t.n;  // cdf(lo) ≤ alpha
    while (lo < hi) {
      const std::uint64_t mid = lo + (hi - lo + 1) / 2;
      if (cdf(mid) <= alpha)
        lo = mid;
      else
        hi = mid - 1;
    }
    t.allowed = lo;
  }
  return t;
}

Interval bootstrap_quantile_difference(const std::vector<double>& a_in,
                                       const std::vector<double>& b_in, double p, double confidence,
                                       std::uint64_t replicates, std::uint64_t seed) {
  if (!(confidence > 0.0 && confidence < 1.0) || !(p >= 0.0 && p <= 1.0) || replicates == 0)
    throw std::invalid_argument("bootstrap_quantile_difference: p in [0, 1], confidence in (0, 1)");
  const std::vector<double> a = finite_or_inf(a_in), b = finite_or_inf(b_in);
  if (a.empty() || b.empty()) return {kNotANumber, kNotANumber};
  std::mt19937_64 rng(seed);
  const auto draw = [&rng](const std::vector<double>& x, std::vector<double>& out) {
    out.resize(x.size());
    for (double& v : out) v = x[static_cast<std::size_t>(rng() % x.size())];
    std::sort(out.begin(), out.end());
  };
  std::vector<double> ra, rb, diffs;
  diffs.reserve(replicates);
  for (std::uint64_t k = 0; k < replicates; ++k) {
    draw(a, ra);
    draw(b, rb);
    diffs.push_back(sorted_quantile(ra, p) - sorted_quantile(rb, p));
  }
  // inf − inf of two resamples with an infinite quantile is no difference: left out.
  diffs.erase(std::remove_if(diffs.begin(), diffs.end(), [](double d) { return std::isnan(d); }),
              diffs.end());
  std::sort(diffs.begin(), diffs.end());
  return {sorted_quantile(diffs, 0.5 * (1.0 - confidence)),
          sorted_quantile(diffs, 0.5 * (1.0 + confidence))};
}

TestResult mann_whitney(std::vector<double> a, std::vector<double> b) {
  TestResult r;
  r.name = "mann_whitney";
  a = finite_or_inf(a);
  b = finite_or_inf(b);
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  if (a.empty() || b.empty()) {
    r.statistic = kNotANumber;
    r.detail = "an empty sample";
    return r;
  }
  // Midranks of the pooled sample; the tie groups give the variance correction.
  std::vector<std::pair<double, int>> pooled;
  for (double x : a) pooled.emplace_back(x, 0);
  for (double x : b) pooled.emplace_back(x, 1);
  std::sort(pooled.begin(), pooled.end());
  double rank_sum_a = 0.0, ties = 0.0;
  for (std::size_t i = 0; i < pooled.size();) {
    std::size_t j = i;
    while (j < pooled.size() && pooled[j].first == pooled[i].first) ++j;
    const double mid = 0.5 * static_cast<double>(i + 1 + j);
    const double t = static_cast<double>(j - i);
    ties += t * t * t - t;
    for (std::size_t k = i; k < j; ++k)
      if (pooled[k].second == 0) rank_sum_a += mid;
    i = j;
  }
  const double u = rank_sum_a - na * (na + 1.0) / 2.0;
  const double n = na + nb;
  const double var = na * nb / 12.0 * ((n + 1.0) - ties / (n * (n - 1.0)));
  r.statistic = u / (na * nb);
  if (!(var > 0.0)) {
    r.p_value = 1.0;
    r.detail = "every value tied";
    return r;
  }
  const double z = std::max(0.0, std::abs(u - na * nb / 2.0) - 0.5) / std::sqrt(var);
  const boost::math::normal_distribution<double> normal;
  r.p_value = std::min(1.0, 2.0 * boost::math::cdf(boost::math::complement(normal, z)));
  r.detail = fmt::format("normal approximation with tie and continuity corrections, z = {:.4g}", z);
  return r;
}

}  // namespace basin::stats
