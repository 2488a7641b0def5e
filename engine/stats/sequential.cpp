#include "stats/sequential.hpp"

#include <algorithm>
#include <boost/math/special_functions/beta.hpp>
#include <cmath>
#include <stdexcept>

#include "model/math.hpp"

namespace basin::stats {

namespace {

double log_beta(double a, double b) {
  return std::lgamma(a) + std::lgamma(b) - std::lgamma(a + b);
}

}  // namespace

double bernoulli_log_evidence(std::uint64_t successes, std::uint64_t n, double p,
                              MixturePrior prior) {
  if (successes > n) throw std::invalid_argument("confidence sequence: successes > n");
  const double s = static_cast<double>(successes), f = static_cast<double>(n - successes);
  // −S ln p − F ln(1 − p), with 0·ln 0 = 0 at the ends.
  double nll = 0.0;
  if (s > 0.0) nll -= p > 0.0 ? s * std::log(p) : -INFINITY;
  if (f > 0.0) nll -= p < 1.0 ? f * std::log1p(-p) : -INFINITY;
  return log_beta(prior.a + s, prior.b + f) - log_beta(prior.a, prior.b) + nll;
}

Interval bernoulli_confidence_sequence(std::uint64_t successes, std::uint64_t n, double alpha,
                                       MixturePrior prior) {
  if (!(alpha > 0.0 && alpha < 1.0)) throw std::invalid_argument("confidence sequence: alpha");
  if (n == 0) return {0.0, 1.0};
  const double bound = std::log(1.0 / alpha);
  const double mle = static_cast<double>(successes) / static_cast<double>(n);
  auto inside = [&](double p) { return bernoulli_log_evidence(successes, n, p, prior) < bound; };
  // The evidence is convex in p with its minimum (≤ 0) at the MLE: one crossing on each side.
  auto edge = [&](double out, double in) {
    if (inside(out)) return out;
    for (int it = 0; it < 200 && std::abs(in - out) > 1e-15; ++it) {
      const double mid = 0.5 * (in + out);
      (inside(mid) ? in : out) = mid;
    }
    return in;
  };
  return {edge(0.0, mle), edge(1.0, mle)};
}

Interval difference_confidence_sequence(std::uint64_t k_a, std::uint64_t n_a, std::uint64_t k_b,
                                        std::uint64_t n_b, double alpha, MixturePrior prior) {
  const Interval a = bernoulli_confidence_sequence(k_a, n_a, 0.5 * alpha, prior);
  const Interval b = bernoulli_confidence_sequence(k_b, n_b, 0.5 * alpha, prior);
  return {a.low - b.high, a.high - b.low};
}

SequentialVerdict sequential_verdict(std::uint64_t successes, std::uint64_t n, double q,
                                     double alpha) {
  if (n == 0) return SequentialVerdict::undecided;
  const stats::Interval c = bernoulli_confidence_sequence(successes, n, alpha);
  if (c.low >= q) return SequentialVerdict::pass;
  if (c.high < q) return SequentialVerdict::fail;
  return SequentialVerdict::undecided;
}

const char* verdict_name(SequentialVerdict v) {
  switch (v) {
    case SequentialVerdict::pass:
      return "pass";
    case SequentialVerdict::fail:
      return "fail";
    case SequentialVerdict::undecided:
      break;
  }
  return "undecided";
}

SequentialQuantileBound sequential_quantile_bound(std::vector<double> x, double q, double alpha) {
  for (double& e : x)
    if (std::isnan(e)) e = kInf;
  std::sort(x.begin(), x.end());
  const std::uint64_t n = x.size();
  // The lower end of C_n(j of n) grows with j: the least j that reaches q, by bisection.
  const auto enough = [&](std::uint64_t j) {
    return bernoulli_confidence_sequence(j, n, alpha).low >= q;
  };
  if (n == 0 || !enough(n)) return {kInf, n + 1};
  std::uint64_t lo = 0, hi = n;  // enough(hi), !enough(lo) (j = 0 never reaches q > 0)
  while (hi - lo > 1) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    (enough(mid) ? hi : lo) = mid;
  }
  return {x[hi - 1], hi};
}

}  // namespace basin::stats
