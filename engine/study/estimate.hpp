// `basin estimate` (docs/MODEL.md#estimate, docs/STATISTICS.md#rare-failures): a small failure
// probability of a study by subset simulation and cross-entropy importance sampling
// (study/rare_events.hpp) in the study's standard-normal image (study/normal_image.hpp), each
// point one run of the study's run function, the points of a step run in parallel on the
// TBB pool. Every run is a pure function of (seed, level, chain, step) and the point's inputs,
// so 1 and N threads give the same estimate bit for bit.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"
#include "model/table.hpp"
#include "study/failure.hpp"
#include "study/normal_image.hpp"
#include "study/rare_events.hpp"

namespace basin {

struct EstimateOptions {
  bool subset = true, cross_entropy = true;  // --method subset | ce | both
  std::uint64_t samples_per_level = 1000;    // N (CE: its final estimate draws 2N)
  double p0 = 0.1;                           // subset simulation's level probability (CE: ρ)
  std::uint64_t seed = 1;                    // the estimators' seed
  std::uint64_t index = 0;                   // the sample whose other inputs every run takes
  int threads = 0;                           // 0: all cores
  std::uint64_t physical_draws = 1000000;    // draws of P_u(physical moments), when needed
  const std::atomic<bool>* stop = nullptr;   // a run polls it; an interrupted estimate throws
};

// One failed point: its coordinates and what its run gave.
struct FailurePoint {
  std::string method;  // the estimator whose last level it is in
  Eigen::VectorXd u;
  double score = 0.0;
  double metric = 0.0;  // the condition's metric (NaN for the outcome condition)
  Outcome outcome = Outcome::converged;
};

struct EstimateReport {
  FailureCondition failure;
  NormalImage image;
  double physical = 1.0, physical_cov = 0.0;  // P_u(physical moments) and its c.o.v.
  std::vector<RareEstimate> estimates;        // P(fail) per method, already divided by it
  std::vector<std::uint64_t> runs;            // runs per method (unphysical points do not run)
  std::vector<FailurePoint> failures;         // every method's, in order
  double confidence = 0.95;
};

EstimateReport estimate_failure(const StudyConfig& cfg, const FailureCondition& failure,
                                const EstimateOptions& opt);

// The record of the run at point u (for replay), its score in *score.
RunRecord run_at_point(const StudyConfig& cfg, const NormalImage& image, const Eigen::VectorXd& u,
                       std::uint64_t index, const FailureCondition& failure, double* score);

// The /estimate group and its tables (docs/RESULTS.md#estimate).
std::vector<Table> estimate_tables(const EstimateReport& rep, const EstimateOptions& opt);

}  // namespace basin
