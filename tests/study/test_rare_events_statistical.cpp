// The rare-event estimators (study/rare_events.hpp) on limit states whose failure probability
// is known in closed form (docs/STATISTICS.md#rare-failures): a half-space in 10 dimensions,
// P = Φ(−β), at 1e-4, 1e-6 and 1e-9, and for subset simulation a series system of two
// half-spaces (two disjoint failure modes), P = 1 − Φ(β)².
//
// Each check repeats an estimator with independent seeds and requires (a) the exact value
// inside enough of the 95 % intervals and (b) the mean reported coefficient of variation within
// 30 % of the spread of the estimates. Cross-entropy IS is repeated 20 times, (a) at least 18
// (for calibrated intervals a false alarm with probability P(Bin(20, 0.95) ≤ 17) = 0.075);
// subset simulation, whose estimates are skewed, 100 times, (a) at least 90 (P(Bin(100, 0.95)
// ≤ 89) = 0.028); (b) fails with about 0.05 over the choice of seeds. The seeds are fixed, so
// the test is deterministic.
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/normal.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <numeric>
#include <vector>

#include "study/rare_events.hpp"

using namespace basin;

namespace {

double Phi(double x) {
  return boost::math::cdf(boost::math::normal(), x);
}

// g(u) = a·u − β with |a| = 1: failure is a half-space at distance β from the origin.
BatchScore half_space(int d, double beta) {
  Point a = Point::Ones(d) / std::sqrt(static_cast<double>(d));
  return [a, beta](const std::vector<Point>& u, std::vector<double>& g) {
    for (std::size_t i = 0; i < u.size(); ++i) g[i] = a.dot(u[i]) - beta;
  };
}

// g(u) = max(u_1, u_2) − β: fails when either of two independent components does.
BatchScore series_system(double beta) {
  return [beta](const std::vector<Point>& u, std::vector<double>& g) {
    for (std::size_t i = 0; i < u.size(); ++i) g[i] = std::max(u[i][0], u[i][1]) - beta;
  };
}

// g(u) = |u|² − c: failure outside a ball, P = P(χ²_d ≥ c), a nonlinear limit state with no
// design point (every direction fails alike).
BatchScore sum_of_squares(double c) {
  return [c](const std::vector<Point>& u, std::vector<double>& g) {
    for (std::size_t i = 0; i < u.size(); ++i) g[i] = u[i].squaredNorm() - c;
  };
}

// `reps` repetitions (seeds 1000, 1001, ...): (a) at least `min_covered` of their intervals
// cover the exact value, (b) the mean reported c.o.v. is within 30 % of their spread.
template <class Estimate>
void check_repetitions(double exact, std::uint64_t max_runs, Estimate&& estimate, int reps = 20,
                       int min_covered = 18) {
  std::vector<double> p, cov;
  int covered = 0;
  std::uint64_t runs = 0;
  for (int rep = 0; rep < reps; ++rep) {
    const RareEstimate e = estimate(1000 + static_cast<std::uint64_t>(rep));
    p.push_back(e.p);
    cov.push_back(e.cov);
    covered += e.ci_low <= exact && exact <= e.ci_high ? 1 : 0;
    runs = std::max(runs, e.evaluations);
  }
  const double n = static_cast<double>(reps);
  const double mean = std::accumulate(p.begin(), p.end(), 0.0) / n;
  double var = 0.0;
  for (double x : p) var += (x - mean) * (x - mean);
  const double spread = std::sqrt(var / (n - 1.0)) / mean;
  const double reported = std::accumulate(cov.begin(), cov.end(), 0.0) / n;
  INFO("exact " << exact << ", mean estimate " << mean << ", intervals covering " << covered << "/"
                << reps << ", reported c.o.v. " << reported << ", spread " << spread
                << ", runs per estimate " << runs);
  CHECK(covered >= min_covered);
  CHECK(std::abs(reported / spread - 1.0) <= 0.3);
  CHECK(runs <= max_runs);
}

}  // namespace

TEST_CASE("subset simulation: a half-space at 1e-4, 1e-6 and 1e-9", "[statistical][rare]") {
  for (const double target : {1e-4, 1e-6, 1e-9}) {
    const double beta = -boost::math::quantile(boost::math::normal(), target);
    const double exact = Phi(-beta);
    // 100 repetitions: the spread of 20 subset estimates, skewed at these levels, is too
    // uncertain for (b) (0.32 at 1e-6 over seeds 1000-1019 against 0.51 over 400 seeds).
    check_repetitions(
        exact, 10000,
        [&](std::uint64_t seed) {
          SubsetOptions o;
          o.seed = seed;
          return subset_simulation(10, half_space(10, beta), o);
        },
        100, 90);
  }
}

TEST_CASE("subset simulation: a series system of two disconnected modes is covered",
          "[statistical][rare]") {
  // The chains never cross between the two modes, so the share of each mode drawn at level 0
  // persists through the levels: the levels' estimates are correlated through their shared
  // ancestors. Au & Beck's per-level δ² = Σ δ_i² does not see it (its intervals covered 14 of
  // 20 here, 316 of 400 over seeds 7000-7399); the genealogy's c.o.v. with the t interval on
  // its effective lineages does (docs/STATISTICS.md#rare-failures).
  const double beta = 3.9;
  check_repetitions(
      1.0 - Phi(beta) * Phi(beta), 10000,
      [&](std::uint64_t seed) {
        SubsetOptions o;
        o.seed = seed;
        return subset_simulation(6, series_system(beta), o);
      },
      100, 90);
}

TEST_CASE("cross-entropy importance sampling: a half-space at 1e-4, 1e-6 and 1e-9",
          "[statistical][rare]") {
  for (const double target : {1e-4, 1e-6, 1e-9}) {
    const double beta = -boost::math::quantile(boost::math::normal(), target);
    const double exact = Phi(-beta);
    check_repetitions(exact, 10000, [&](std::uint64_t seed) {
      CrossEntropyOptions o;
      o.seed = seed;
      return cross_entropy_is(10, half_space(10, beta), o);
    });
  }
}

TEST_CASE("subset simulation: a chi-square tail (sum of squares) at 1e-6 and 1e-9 is unbiased",
          "[statistical][rare]") {
  // A limit state of another shape than the half-spaces: the complement of a ball in 6
  // dimensions, P = P(χ²_6 ≥ c), with no design point (every direction fails alike). The mean
  // of 20 estimates must be within 3 of their standard errors of the exact value (false alarm
  // 0.003 per level) with at most 1e4 runs. The c.o.v. is underestimated here, a limit of the
  // per-level c.o.v. like the series system's (docs/STATISTICS.md#rare-failures): when this
  // was written the 95 % intervals covered 16 and 17 of 20 at 1e-6 and 1e-9, with a reported
  // c.o.v. of 0.39 and 0.52 against a spread of 0.48 and 0.90.
  const boost::math::chi_squared chi2(6.0);
  for (const double target : {1e-6, 1e-9}) {
    const double c = boost::math::quantile(boost::math::complement(chi2, target));
    std::vector<double> p;
    std::uint64_t runs = 0;
    for (std::uint64_t rep = 0; rep < 20; ++rep) {
      SubsetOptions o;
      o.seed = 1000 + rep;
      const RareEstimate e = subset_simulation(6, sum_of_squares(c), o);
      p.push_back(e.p);
      runs = std::max(runs, e.evaluations);
    }
    const double mean = std::accumulate(p.begin(), p.end(), 0.0) / 20.0;
    double var = 0.0;
    for (double x : p) var += (x - mean) * (x - mean);
    const double se = std::sqrt(var / 19.0 / 20.0);
    INFO("exact " << target << ", mean " << mean << ", standard error " << se << ", runs " << runs);
    CHECK(std::abs(mean - target) <= 3.0 * se);
    CHECK(runs <= 10000);
  }
}

TEST_CASE("rare-event estimates are pure functions of the seed", "[rare]") {
  const auto g = half_space(4, 4.0);
  SubsetOptions o;
  o.seed = 7;
  const RareEstimate a = subset_simulation(4, g, o), b = subset_simulation(4, g, o);
  CHECK(a.p == b.p);
  CHECK(a.evaluations == b.evaluations);
  CrossEntropyOptions c;
  c.seed = 7;
  CHECK(cross_entropy_is(4, g, c).p == cross_entropy_is(4, g, c).p);
}
