// The failure condition of `basin estimate --failure EXPR` and its continuous score
// (docs/STATISTICS.md#failure-scores): a run fails when its score g >= 0, and g is continuous
// on the safe side (g < 0), where the intermediate levels of subset simulation and the
// cross-entropy method live.
//
//   "METRIC OP VALUE [UNIT]"  OP one of > >= < <=, METRIC a per-run output (metric_names()),
//                             UNIT one of the metric's dimension (s, min, h, orbit; rad, deg,
//                             arcsec; rad/s, deg/s; N*m, mN*m; N*m*s, mN*m*s; J; none or %
//                             for a ratio). g = (x − b)/s for > and >=, (b − x)/s for < and
//                             <=, with s = |b| (one unit of the metric when b = 0); a strict
//                             OP at x = b gives the largest negative g, so it is not failed.
//                             A NaN metric (e.g. t_settle of a run that did not converge) is
//                             the worst value: failed, g = 1.
//   "outcome != converged"    failed when the outcome is not `converged`. Converged runs have
//                             g = t_settle/t_final − 1 < 0 (a run that settles only at the
//                             horizon is at the boundary); the others g = max(err_n_final,
//                             err_m_final)/angle_tol >= 0 (1 when NaN).
#pragma once

#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"

namespace basin {

struct FailureCondition {
  std::string text;      // as given
  bool outcome = false;  // "outcome != converged"
  std::string metric;    // the metric's name
  std::string op;        // ">", ">=", "<", "<="
  double bound = 0.0;    // in the study's units (SI unless omega0 = 1)
  double scale = 1.0;    // s of the score
};

// Throws ConfigError naming the expression, the metric or the unit when it is not one of the
// above. `cfg` gives the orbit period (unit "orbit").
FailureCondition parse_failure(const std::string& expr, const StudyConfig& cfg);

// The metric's value of a run (the max over the axes for torque_peak, wheel_momentum_peak),
// in the study's units; NaN for the outcome condition.
double failure_metric(const FailureCondition& f, const RunOutputs& out);

// The score g: failed exactly when g >= 0.
double failure_score(const FailureCondition& f, const RunOutputs& out, const StudyConfig& cfg);

// The metrics a condition may name.
std::vector<std::string> metric_names();

}  // namespace basin
