// Estimators of a small failure probability P(g(U) >= 0), U standard normal in R^d, where
// crude Monte Carlo would need far too many runs (docs/STATISTICS.md#rare-failures):
//
//   * subset simulation (Au & Beck, Prob. Eng. Mech. 16 (2001) 263): P as a product of
//     conditional probabilities p0 of nested levels {g >= b_1} ⊃ {g >= b_2} ⊃ …, each level
//     populated by modified-Metropolis chains started from the previous level's samples above
//     its threshold; the coefficient of variation comes from the points' genealogy (grouped by
//     their level-0 ancestor), so it includes the chains' correlation and the levels'; Au &
//     Beck's δ² = Σ δ_i², δ_i² = (1 − p_i)(1 + γ_i)/(p_i N) (eqs. 24–29), which leaves out the
//     levels' correlation, is kept beside it (cov_levels);
//   * cross-entropy importance sampling (Rubinstein & Kroese 2004; Kurtz & Song, Struct. Saf.
//     43 (2013) 35): a Gaussian sampling density N(μ, diag σ²) adapted over levels to the
//     failure region by minimising the cross-entropy to the optimal density, then one fresh
//     importance-sampling estimate from the final density.
//
// g is given as a batch function (all points of a step at once), so a caller may evaluate the
// batch in parallel: every point is a pure function of (seed, level, chain or sample, step),
// drawn from Philox streams of its own (sampling/rng.hpp), so 1 and N threads give the same
// estimate bit for bit. A point is failed when g >= 0; intermediate thresholds are quantiles
// of g. For a discontinuous failure criterion g must be a continuous score (a margin), or the
// levels cannot be told apart.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace basin {

using Point = Eigen::VectorXd;
// Fills g[i] = g(u[i]) for every point of the batch (g.size() == u.size() on entry).
using BatchScore = std::function<void(const std::vector<Point>& u, std::vector<double>& g)>;

struct RareEstimate {
  std::string method;  // "subset_simulation" or "cross_entropy_is"
  double p = 0.0;      // the estimate of P(g >= 0)
  double cov = 0.0;    // its coefficient of variation (estimated)
  // Subset simulation: Au & Beck's δ = sqrt(Σ δ_i²) of the levels alone, which leaves out the
  // levels' correlation (`cov` is the genealogy's, which counts it); 0 for cross-entropy IS.
  double cov_levels = 0.0;
  // Subset simulation: the effective number of level-0 ancestors of the last level's failed
  // points (Kish), the independent lineages `cov` is estimated from; 0 for cross-entropy IS.
  double lineages = 0.0;
  double ci_low = 0.0, ci_high = 1.0;  // at `confidence`, from a lognormal approximation
  double confidence = 0.95;
  std::uint64_t evaluations = 0;  // points at which g was evaluated (runs)
  // Per level: the threshold b_i (the last is 0), the conditional probability (or, for
  // CE-IS, the fraction above the threshold) and its c.o.v.
  std::vector<double> thresholds, conditional, level_cov;
  // The failed points of the last level (g >= 0) and their scores.
  std::vector<Point> failures;
  std::vector<double> failure_scores;
  bool reached = true;  // false when the level limit stopped it before b = 0
};

struct SubsetOptions {
  std::uint64_t samples_per_level = 1000;  // N
  double p0 = 0.1;                         // conditional probability of a level
  int max_levels = 20;
  // The modified-Metropolis proposal's standard deviation per coordinate: 1, Au & Beck's
  // choice, gave the best-calibrated c.o.v. of 0.5, 1, 1.5, 2 and 3 on the half-spaces of
  // tests/study/test_rare_events_statistical.cpp (an adaptive scale did worse there).
  double proposal_sd = 1.0;
  // Shrink the proposal, level by level, while fewer than 44 % of the candidates land inside
  // the level (never below 0.05, never above proposal_sd): a narrow failure set of a study,
  // where chains at scale 1 stop moving. Off by default (the half-spaces need no adaptation).
  bool adapt_proposal = false;
  std::uint64_t seed = 1;
  double confidence = 0.95;
};

struct CrossEntropyOptions {
  std::uint64_t samples_per_level = 1000;  // points per adaptation level
  std::uint64_t final_samples = 2000;      // the fresh importance-sampling estimate
  double rho = 0.1;                        // the quantile of the elite points
  int max_levels = 30;
  std::uint64_t seed = 1;
  double confidence = 0.95;
};

RareEstimate subset_simulation(int dimension, const BatchScore& g, const SubsetOptions& opt);
RareEstimate cross_entropy_is(int dimension, const BatchScore& g, const CrossEntropyOptions& opt);

// The degrees of freedom of an estimate's interval: subset simulation's variance rests on about
// `lineages` independent ancestors, so a Student-t on that many less one (at least 1;
// docs/STATISTICS.md#rare-failures); infinite (the normal quantile) for cross-entropy IS.
double interval_dof(const RareEstimate& e);

// [ci_low, ci_high] of `e` at its confidence, from its p, c.o.v. and interval_dof.
void set_confidence_interval(RareEstimate& e);

// The lognormal confidence interval of an estimate p with coefficient of variation `cov`:
// p · exp(∓z √ln(1 + cov²)) with the log-scale centre corrected so that the mean is p; z the
// normal quantile, or Student's t with `dof` degrees of freedom (at least 1) when the c.o.v.
// was estimated from about dof + 1 independent groups.
void lognormal_interval(double p, double cov, double confidence, double& low, double& high,
                        double dof = std::numeric_limits<double>::infinity());

}  // namespace basin
