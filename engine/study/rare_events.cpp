#include "study/rare_events.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "model/math.hpp"
#include "sampling/rng.hpp"

namespace basin {

namespace {

// Philox streams of the estimators' own points (sampling/rng.hpp, Stream), never a sample's.
constexpr auto kSubsetStart = static_cast<std::uint64_t>(Stream::subset_start);  // index: sample
constexpr auto kSubsetChain =  // index: chain, substream: (level, step)
    static_cast<std::uint64_t>(Stream::subset_chain);
constexpr auto kCeLevel = static_cast<std::uint64_t>(Stream::cross_entropy);  // substream: level
constexpr auto kCeFinal = static_cast<std::uint64_t>(Stream::cross_entropy_final);

double normal_quantile(double p) {
  return boost::math::quantile(boost::math::normal(), p);
}

Point standard_normal(Rng& rng, int d) {
  Point u(d);
  for (int k = 0; k < d; ++k) u[k] = rng.normal();
  return u;
}

// The value at fraction q of the sorted scores (the empirical quantile the levels use: the
// threshold above which N·p0 of the N points lie).
double threshold_of(std::vector<double> g, std::size_t above) {
  std::sort(g.begin(), g.end());
  const std::size_t i = g.size() - above;  // g[i] is the smallest of the `above` largest
  // The midpoint between the last point below and the first above keeps exactly `above`
  // points at or over it when they are distinct.
  return i > 0 ? 0.5 * (g[i - 1] + g[i]) : g[0];
}

// γ of one level (Au & Beck 2001, eq. 29): the correlation of the failure indicator along the
// chains, from chains of equal length `steps` (chain j's points are rows j·steps … ).
double chain_correlation(const std::vector<char>& hit, std::size_t chains, std::size_t steps,
                         double p) {
  if (steps < 2 || p <= 0.0 || p >= 1.0) return 0.0;
  const double n = static_cast<double>(chains * steps);
  const double r0 = p * (1.0 - p);
  double gamma = 0.0;
  for (std::size_t k = 1; k < steps; ++k) {
    double sum = 0.0;
    for (std::size_t j = 0; j < chains; ++j)
      for (std::size_t l = 0; l + k < steps; ++l)
        sum += hit[j * steps + l] && hit[j * steps + l + k] ? 1.0 : 0.0;
    const double rk = sum / (n - static_cast<double>(k * chains)) - p * p;
    gamma += 2.0 * (1.0 - static_cast<double>(k) / static_cast<double>(steps)) * rk / r0;
  }
  return std::max(0.0, gamma);
}

// Modified Metropolis (Au & Beck 2001): each coordinate of `cur` moves by its own
// accept/reject against the standard normal density, so a chain keeps N(0, I) restricted to
// its level once the caller keeps only candidates inside it.
Point metropolis_candidate(const Point& cur, double sd, Rng& rng) {
  Point c = cur;
  for (Eigen::Index k = 0; k < cur.size(); ++k) {
    const double xi = cur[k] + sd * rng.normal();
    const double ratio = std::exp(0.5 * (cur[k] * cur[k] - xi * xi));
    if (rng.uniform01() < ratio) c[k] = xi;
  }
  return c;
}

// The c.o.v. of subset simulation's P̂ = Π p̂_i from its genealogy (the estimator of splitting
// and particle methods that groups the points by their level-0 ancestor; Chan & Lai, Ann.
// Stat. 41 (2013) 2877; Lee & Whiteley, Biometrika 105 (2018) 609). Every point of every level
// descends from one level-0 point r, and the N roots are independent (the thresholds taken as
// fixed). With A_ri the points of level i above its threshold that descend from r and M_ri all
// of r's points at level i (M_r0 = 1), p̂_i = Σ_r A_ri / N and Σ_r M_ri = N, so by the delta
// method ln P̂ = Σ_i ln p̂_i has the variance Var_r(z_r)/N with z_r = Σ_i (A_ri/p̂_i − M_ri),
// whose mean over the roots is 0. This counts the chains' correlation within a level and the
// levels' correlation through their shared ancestors, which Au & Beck's δ² = Σ δ_i² leaves
// out; with independent chains it is that δ² (each root's chain splits as a binomial).
double lineage_cov(const std::vector<double>& z) {
  const double n = static_cast<double>(z.size());
  double sum2 = 0.0;
  for (const double v : z) sum2 += v * v;
  return std::sqrt(sum2 / (n * (n - 1.0)));
}

// Kish's effective number of level-0 ancestors among the failed points of the last level,
// (Σ_r A_r)² / Σ_r A_r² with A_r the failed points that descend from root r: how many
// independent lineages the estimate and its c.o.v. rest on.
double effective_lineages(const std::vector<std::size_t>& root, const std::vector<char>& hit) {
  std::vector<double> a(root.size(), 0.0);
  for (std::size_t i = 0; i < root.size(); ++i) a[root[i]] += hit[i] ? 1.0 : 0.0;
  double s1 = 0.0, s2 = 0.0;
  for (const double x : a) {
    s1 += x;
    s2 += x * x;
  }
  return s2 > 0.0 ? s1 * s1 / s2 : 0.0;
}

// One level of subset simulation: the `chains` points of (u, s) above b, in order, seed chains
// of `steps` points each by modified Metropolis at scale sd, which replace (u, s); `root` follows
// the points' level-0 ancestors. Returns the candidates accepted inside the level.
std::size_t next_level(int level, double b, std::size_t chains, std::size_t steps, double sd,
                       const BatchScore& g, const SubsetOptions& opt, std::vector<Point>& u,
                       std::vector<double>& s, std::vector<std::size_t>& root, RareEstimate& e) {
  const std::size_t N = u.size();
  std::vector<std::size_t> seeds;
  for (std::size_t i = 0; i < N && seeds.size() < chains; ++i)
    if (s[i] >= b) seeds.push_back(i);
  std::vector<Point> next(N);
  std::vector<double> next_s(N);
  std::vector<std::size_t> next_root(N);
  for (std::size_t j = 0; j < chains; ++j) {
    next[j * steps] = u[seeds[j]];
    next_s[j * steps] = s[seeds[j]];
    for (std::size_t k = 0; k < steps; ++k) next_root[j * steps + k] = root[seeds[j]];
  }
  // The chains advance in lockstep: one batch of candidates per step, one per chain.
  std::vector<Point> cand(chains);
  std::vector<double> cand_s(chains);
  std::size_t accepted = 0;  // candidates inside the level
  for (std::size_t step = 1; step < steps; ++step) {
    for (std::size_t j = 0; j < chains; ++j) {
      Rng rng(opt.seed, j, kSubsetChain,
              (static_cast<std::uint64_t>(level) << 32) | static_cast<std::uint64_t>(step));
      cand[j] = metropolis_candidate(next[j * steps + step - 1], sd, rng);
    }
    g(cand, cand_s);
    e.evaluations += chains;
    for (std::size_t j = 0; j < chains; ++j) {
      const std::size_t at = j * steps + step;
      const bool in = cand_s[j] >= b;
      accepted += in && cand[j] != next[at - 1] ? 1 : 0;  // moved, inside the level
      next[at] = in ? cand[j] : next[at - 1];
      next_s[at] = in ? cand_s[j] : next_s[at - 1];
    }
  }
  u = std::move(next);
  s = std::move(next_s);
  root = std::move(next_root);
  return accepted;
}

}  // namespace

double interval_dof(const RareEstimate& e) {
  return e.lineages > 0.0 ? std::max(1.0, e.lineages - 1.0) : kInf;
}

void set_confidence_interval(RareEstimate& e) {
  lognormal_interval(e.p, e.cov, e.confidence, e.ci_low, e.ci_high, interval_dof(e));
}

void lognormal_interval(double p, double cov, double confidence, double& low, double& high,
                        double dof) {
  if (!(p > 0.0) || !std::isfinite(cov)) {
    low = 0.0;
    high = p > 0.0 ? 1.0 : 0.0;
    return;
  }
  // ln p̂ = ln P − σ²/2 + σZ with σ² = ln(1 + cov²) (mean P, c.o.v. cov): so P lies in
  // p̂ · exp(σ²/2 ∓ zσ) with the probability asked for.
  const double s = std::sqrt(std::log1p(cov * cov));
  const double q = 0.5 + 0.5 * confidence;
  const double z = std::isfinite(dof)
                       ? boost::math::quantile(boost::math::students_t(std::max(dof, 1.0)), q)
                       : normal_quantile(q);
  low = p * std::exp(0.5 * s * s - z * s);
  high = std::min(1.0, p * std::exp(0.5 * s * s + z * s));
}

RareEstimate subset_simulation(int d, const BatchScore& g, const SubsetOptions& opt) {
  const std::size_t N = opt.samples_per_level;
  const auto chains = static_cast<std::size_t>(std::llround(opt.p0 * static_cast<double>(N)));
  if (!(opt.p0 > 0.0 && opt.p0 < 1.0) || chains < 1 || N % chains != 0 || d < 1)
    throw std::invalid_argument("subset simulation: need 0 < p0 < 1 with N·p0 a divisor of N");
  const std::size_t steps = N / chains;  // points per chain, its seed included
  RareEstimate e;
  e.method = "subset_simulation";
  e.confidence = opt.confidence;

  // Level 0: plain Monte Carlo.
  std::vector<Point> u(N);
  for (std::size_t i = 0; i < N; ++i) {
    Rng rng(opt.seed, i, kSubsetStart);
    u[i] = standard_normal(rng, d);
  }
  std::vector<double> s(N);
  g(u, s);
  e.evaluations += N;
  double p_product = 1.0, cov2 = 0.0;
  // The genealogy: root[i] is the level-0 point that point i descends from, and z[r] the root's
  // term of the delta method, Σ_levels (A_r/p̂ − M_r) (see lineage_cov).
  std::vector<std::size_t> root(N);
  for (std::size_t i = 0; i < N; ++i) root[i] = i;
  std::vector<double> z(N, 0.0);
  double sd = opt.proposal_sd;  // the proposal's scale at this level (adapted when asked)
  std::vector<char> hit(N, 0);  // the previous level's indicator, in chain order
  for (int level = 0;; ++level) {
    double b = threshold_of(s, chains);
    const bool last = b >= 0.0 || level + 1 >= opt.max_levels;
    if (last) b = 0.0;
    std::size_t above = 0;
    for (std::size_t i = 0; i < N; ++i) {
      hit[i] = s[i] >= b ? 1 : 0;
      above += static_cast<std::size_t>(hit[i]);
    }
    // The fraction at or above b: p0 when the scores are distinct, more when points tie at
    // the cut, as the chains' repeated points (rejected moves) do in a narrow level; taking p0
    // there would bias P down by the share of the ties at every level.
    const double pi = static_cast<double>(above) / static_cast<double>(N);
    // Level 0 is independent sampling; later levels are correlated along the chains.
    const double gamma = level == 0 ? 0.0 : chain_correlation(hit, chains, steps, pi);
    const double cov_i =
        pi > 0.0 ? std::sqrt((1.0 - pi) / (pi * static_cast<double>(N)) * (1.0 + gamma)) : kInf;
    e.thresholds.push_back(b);
    e.conditional.push_back(pi);
    e.level_cov.push_back(cov_i);
    p_product *= pi;
    cov2 += cov_i * cov_i;
    for (std::size_t i = 0; i < N && pi > 0.0; ++i) z[root[i]] += (hit[i] ? 1.0 / pi : 0.0) - 1.0;
    if (last) {
      e.lineages = effective_lineages(root, hit);
      e.reached = threshold_of(s, chains) >= 0.0 || pi > 0.0;
      for (std::size_t i = 0; i < N; ++i)
        if (s[i] >= 0.0) {
          e.failures.push_back(u[i]);
          e.failure_scores.push_back(s[i]);
        }
      break;
    }
    const std::size_t accepted = next_level(level, b, chains, steps, sd, g, opt, u, s, root, e);
    if (opt.adapt_proposal) {
      // Towards the acceptance 0.44 of a one-dimensional random walk (Papaioannou et al.,
      // Prob. Eng. Mech. 41 (2015) 89): a chain that never moves repeats its seed, and the
      // level then holds a tenth of the distinct points it should.
      const double a = static_cast<double>(accepted) / static_cast<double>(chains * (steps - 1));
      sd = std::clamp(sd * std::exp(2.0 * (a - 0.44)), 0.05, opt.proposal_sd);
    }
  }
  e.p = p_product;
  e.cov_levels = std::sqrt(cov2);
  e.cov = p_product > 0.0 ? lineage_cov(z) : kInf;
  set_confidence_interval(e);  // a t on the effective lineages (interval_dof)
  return e;
}

RareEstimate cross_entropy_is(int d, const BatchScore& g, const CrossEntropyOptions& opt) {
  const std::size_t N = opt.samples_per_level;
  if (N < 10 || !(opt.rho > 0.0 && opt.rho < 1.0) || d < 1)
    throw std::invalid_argument("cross-entropy IS: need N >= 10 and 0 < rho < 1");
  RareEstimate e;
  e.method = "cross_entropy_is";
  e.confidence = opt.confidence;
  Point mu = Point::Zero(d), sd = Point::Ones(d);
  // log φ(u) − log q(u) for the current density q = N(μ, diag sd²).
  auto log_weight = [&](const Point& u, const Point& m, const Point& s) {
    double w = 0.0;
    for (int k = 0; k < d; ++k) {
      const double z = (u[k] - m[k]) / s[k];
      w += -0.5 * u[k] * u[k] + 0.5 * z * z + std::log(s[k]);
    }
    return w;
  };
  std::vector<Point> u(N);
  std::vector<double> s(N);
  const auto elite =
      static_cast<std::size_t>(std::max(1.0, std::floor(opt.rho * static_cast<double>(N))));
  for (int level = 0; level < opt.max_levels; ++level) {
    for (std::size_t i = 0; i < N; ++i) {
      Rng rng(opt.seed, i, kCeLevel, static_cast<std::uint64_t>(level));
      Point z = standard_normal(rng, d);
      u[i] = mu + sd.cwiseProduct(z);
    }
    g(u, s);
    e.evaluations += N;
    const double b = std::min(0.0, threshold_of(s, elite));
    std::size_t above = 0;
    for (double v : s) above += v >= b ? 1 : 0;
    e.thresholds.push_back(b);
    e.conditional.push_back(static_cast<double>(above) / static_cast<double>(N));
    e.level_cov.push_back(kNaN);
    // The cross-entropy update: the weighted moments of the points above b, weights φ/q.
    std::vector<double> lw;
    for (std::size_t i = 0; i < N; ++i)
      if (s[i] >= b) lw.push_back(log_weight(u[i], mu, sd));
    const double top = *std::max_element(lw.begin(), lw.end());
    Point m1 = Point::Zero(d), m2 = Point::Zero(d);
    double wsum = 0.0;
    std::size_t k = 0;
    for (std::size_t i = 0; i < N; ++i) {
      if (!(s[i] >= b)) continue;
      const double w = std::exp(lw[k++] - top);
      m1 += w * u[i];
      m2 += w * u[i].cwiseProduct(u[i]);
      wsum += w;
    }
    const Point new_mu = m1 / wsum;
    Point var = m2 / wsum - new_mu.cwiseProduct(new_mu);
    // Keep the density proper: a spread no smaller than a tenth of the standard one.
    for (int c = 0; c < d; ++c) var[c] = std::max(var[c], 1e-2);
    mu = new_mu;
    sd = var.cwiseSqrt();
    if (b >= 0.0) break;
    if (level + 1 == opt.max_levels) e.reached = false;
  }
  // The estimate: fresh points from the final density, weighted by φ/q.
  const std::size_t M = opt.final_samples;
  std::vector<Point> v(M);
  for (std::size_t i = 0; i < M; ++i) {
    Rng rng(opt.seed, i, kCeFinal);
    Point z = standard_normal(rng, d);
    v[i] = mu + sd.cwiseProduct(z);
  }
  std::vector<double> t(M);
  g(v, t);
  e.evaluations += M;
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < M; ++i) {
    if (!(t[i] >= 0.0)) continue;
    const double w = std::exp(log_weight(v[i], mu, sd));
    sum += w;
    sum2 += w * w;
    e.failures.push_back(v[i]);
    e.failure_scores.push_back(t[i]);
  }
  const double m = static_cast<double>(M);
  e.p = sum / m;
  const double var = std::max(0.0, sum2 / m - e.p * e.p) / (m - 1.0);
  e.cov = e.p > 0.0 ? std::sqrt(var) / e.p : kInf;
  e.thresholds.push_back(0.0);
  e.conditional.push_back(e.p);
  e.level_cov.push_back(e.cov);
  set_confidence_interval(e);
  return e;
}

}  // namespace basin
