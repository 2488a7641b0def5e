#include "study/failure.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>
#include <regex>

#include "model/math.hpp"
#include "model/metrics.hpp"

namespace basin {

namespace {

// The per-run outputs a condition may name, read from the run's outputs (a run of `basin
// estimate` has no file); their dimensions and units are model/metrics.hpp's.
struct Metric {
  const char* name;
  MetricDimension dim;
  double (*get)(const RunOutputs&);
};

double max3(const double* v) {
  return std::max({v[0], v[1], v[2]});
}

using D = MetricDimension;

// model/record.hpp, docs/RESULTS.md#samples.
constexpr Metric kMetrics[] = {
    {"t_settle", D::time, [](const RunOutputs& o) { return o.t_settle; }},
    {"t_end", D::time, [](const RunOutputs& o) { return o.t_end; }},
    {"err_n_final", D::angle, [](const RunOutputs& o) { return o.err_n_final; }},
    {"err_m_final", D::angle, [](const RunOutputs& o) { return o.err_m_final; }},
    {"err_n_rms_window", D::angle, [](const RunOutputs& o) { return o.err_n_rms_window; }},
    {"err_m_rms_window", D::angle, [](const RunOutputs& o) { return o.err_m_rms_window; }},
    {"err_n_max_window", D::angle, [](const RunOutputs& o) { return o.err_n_max_window; }},
    {"err_m_max_window", D::angle, [](const RunOutputs& o) { return o.err_m_max_window; }},
    {"V0", D::energy, [](const RunOutputs& o) { return o.V0; }},
    {"V_final", D::energy, [](const RunOutputs& o) { return o.V_final; }},
    {"invariant_drift", D::fraction, [](const RunOutputs& o) { return o.invariant_drift; }},
    {"wheel_momentum_max", D::momentum, [](const RunOutputs& o) { return o.wheel_momentum_max; }},
    {"omega_rel_max", D::rate, [](const RunOutputs& o) { return o.omega_rel_max; }},
    {"torque_peak", D::torque, [](const RunOutputs& o) { return max3(o.torque_peak); }},
    {"torque_rms", D::torque, [](const RunOutputs& o) { return o.torque_rms; }},
    {"control_effort", D::momentum, [](const RunOutputs& o) { return o.control_effort; }},
    {"saturated_fraction", D::fraction, [](const RunOutputs& o) { return o.saturated_fraction; }},
    {"wheel_momentum_peak", D::momentum,
     [](const RunOutputs& o) { return max3(o.wheel_momentum_peak); }},
    {"momentum_limit_time", D::time, [](const RunOutputs& o) { return o.momentum_limit_time; }},
    {"n_steps", D::fraction, [](const RunOutputs& o) { return static_cast<double>(o.n_steps); }},
    {"n_rhs", D::fraction, [](const RunOutputs& o) { return static_cast<double>(o.n_rhs); }},
};

const Metric& failure_metric_named(const std::string& name, const std::string& expr) {
  for (const Metric& m : kMetrics)
    if (name == m.name) return m;
  std::string known;
  for (const Metric& m : kMetrics) known += std::string(known.empty() ? "" : ", ") + m.name;
  throw ConfigError(
      fmt::format("--failure \"{}\": no per-run metric \"{}\"; one of {}", expr, name, known));
}

double bound_factor(const Metric& m, const std::string& unit, const std::string& expr,
                    const StudyConfig& cfg) {
  if (const std::optional<double> f = unit_factor(m.dim, unit, kTwoPi / cfg.omega0)) return *f;
  throw ConfigError(fmt::format("--failure \"{}\": \"{}\" is not a unit of {} ({})", expr, unit,
                                m.name, accepted_units(m.dim)));
}

double outcome_score(const RunOutputs& out, const StudyConfig& cfg) {
  if (out.outcome == Outcome::converged) {
    const double g = out.t_settle / cfg.integrator.t_final - 1.0;
    return std::isnan(g) ? -1.0 : std::min(g, -std::numeric_limits<double>::min());
  }
  const double e = std::max(out.err_n_final, out.err_m_final) / cfg.convergence.angle_tol;
  return std::isnan(e) ? 1.0 : std::max(e, 0.0);
}

}  // namespace

std::vector<std::string> metric_names() {
  std::vector<std::string> v;
  for (const Metric& m : kMetrics) v.emplace_back(m.name);
  return v;
}

FailureCondition parse_failure(const std::string& expr, const StudyConfig& cfg) {
  FailureCondition f;
  f.text = expr;
  static const std::regex outcome(R"(\s*outcome\s*!=\s*converged\s*)");
  if (std::regex_match(expr, outcome)) {
    f.outcome = true;
    return f;
  }
  static const std::regex cond(
      R"(\s*([A-Za-z_][A-Za-z0-9_]*)\s*(>=|<=|>|<)\s*([-+0-9.eE]+)\s*([A-Za-z%*/]*)\s*)");
  std::smatch m;
  if (!std::regex_match(expr, m, cond))
    throw ConfigError(fmt::format(
        "--failure \"{}\" is not a failure condition; write \"METRIC > VALUE UNIT\" (or >=, <, "
        "<=), e.g. \"t_settle > 300 s\", \"err_n_max_window > 0.1 deg\", or \"outcome != "
        "converged\"",
        expr));
  const Metric& metric = failure_metric_named(m[1].str(), expr);
  char* end = nullptr;
  const std::string number = m[3].str();
  const double value = std::strtod(number.c_str(), &end);
  if (end != number.c_str() + number.size() || !std::isfinite(value))
    throw ConfigError(fmt::format("--failure \"{}\": \"{}\" is not a number", expr, number));
  f.metric = metric.name;
  f.op = m[2].str();
  const double factor = bound_factor(metric, m[4].str(), expr, cfg);
  f.bound = value * factor;
  f.scale = f.bound != 0.0 ? std::abs(f.bound) : factor;
  return f;
}

double failure_metric(const FailureCondition& f, const RunOutputs& out) {
  if (f.outcome) return kNaN;
  return failure_metric_named(f.metric, f.text).get(out);
}

double failure_score(const FailureCondition& f, const RunOutputs& out, const StudyConfig& cfg) {
  if (f.outcome) return outcome_score(out, cfg);
  const double x = failure_metric(f, out);
  if (std::isnan(x)) return 1.0;
  const bool above = f.op[0] == '>';
  const double g = (above ? x - f.bound : f.bound - x) / f.scale;
  const bool strict = f.op.size() == 1;
  // x = b fails only for >= and <=.
  if (strict && x == f.bound) return -std::numeric_limits<double>::min();
  return g;
}

}  // namespace basin
