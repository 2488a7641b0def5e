#include "study/failure.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <regex>

#include "model/math.hpp"

namespace basin {

namespace {

enum class Dim { time, angle, rate, torque, momentum, energy, ratio };

struct Metric {
  const char* name;
  Dim dim;
  double (*get)(const RunOutputs&);
};

double max3(const double* v) {
  return std::max({v[0], v[1], v[2]});
}

// The per-run outputs a condition may name (model/record.hpp, docs/RESULTS.md#samples).
constexpr Metric kMetrics[] = {
    {"t_settle", Dim::time, [](const RunOutputs& o) { return o.t_settle; }},
    {"t_end", Dim::time, [](const RunOutputs& o) { return o.t_end; }},
    {"err_n_final", Dim::angle, [](const RunOutputs& o) { return o.err_n_final; }},
    {"err_m_final", Dim::angle, [](const RunOutputs& o) { return o.err_m_final; }},
    {"err_n_rms_window", Dim::angle, [](const RunOutputs& o) { return o.err_n_rms_window; }},
    {"err_m_rms_window", Dim::angle, [](const RunOutputs& o) { return o.err_m_rms_window; }},
    {"err_n_max_window", Dim::angle, [](const RunOutputs& o) { return o.err_n_max_window; }},
    {"err_m_max_window", Dim::angle, [](const RunOutputs& o) { return o.err_m_max_window; }},
    {"V0", Dim::energy, [](const RunOutputs& o) { return o.V0; }},
    {"V_final", Dim::energy, [](const RunOutputs& o) { return o.V_final; }},
    {"invariant_drift", Dim::ratio, [](const RunOutputs& o) { return o.invariant_drift; }},
    {"wheel_momentum_max", Dim::momentum, [](const RunOutputs& o) { return o.wheel_momentum_max; }},
    {"omega_rel_max", Dim::rate, [](const RunOutputs& o) { return o.omega_rel_max; }},
    {"torque_peak", Dim::torque, [](const RunOutputs& o) { return max3(o.torque_peak); }},
    {"torque_rms", Dim::torque, [](const RunOutputs& o) { return o.torque_rms; }},
    {"control_effort", Dim::momentum, [](const RunOutputs& o) { return o.control_effort; }},
    {"saturated_fraction", Dim::ratio, [](const RunOutputs& o) { return o.saturated_fraction; }},
    {"wheel_momentum_peak", Dim::momentum,
     [](const RunOutputs& o) { return max3(o.wheel_momentum_peak); }},
    {"momentum_limit_time", Dim::time, [](const RunOutputs& o) { return o.momentum_limit_time; }},
    {"n_steps", Dim::ratio, [](const RunOutputs& o) { return static_cast<double>(o.n_steps); }},
    {"n_rhs", Dim::ratio, [](const RunOutputs& o) { return static_cast<double>(o.n_rhs); }},
};

struct Unit {
  const char* name;
  Dim dim;
  double factor;  // value in the study's units = number × factor (0: the orbit period)
};

constexpr Unit kUnits[] = {
    {"s", Dim::time, 1.0},          {"min", Dim::time, 60.0},
    {"h", Dim::time, 3600.0},       {"orbit", Dim::time, 0.0},
    {"orbits", Dim::time, 0.0},     {"rad", Dim::angle, 1.0},
    {"deg", Dim::angle, kPi / 180}, {"arcsec", Dim::angle, kPi / 648000},
    {"rad/s", Dim::rate, 1.0},      {"deg/s", Dim::rate, kPi / 180},
    {"N*m", Dim::torque, 1.0},      {"mN*m", Dim::torque, 1e-3},
    {"N*m*s", Dim::momentum, 1.0},  {"mN*m*s", Dim::momentum, 1e-3},
    {"J", Dim::energy, 1.0},        {"", Dim::ratio, 1.0},
    {"%", Dim::ratio, 0.01},
};

const char* dim_units(Dim d) {
  switch (d) {
    case Dim::time:
      return "s, min, h or orbit";
    case Dim::angle:
      return "rad, deg or arcsec";
    case Dim::rate:
      return "rad/s or deg/s";
    case Dim::torque:
      return "N*m or mN*m";
    case Dim::momentum:
      return "N*m*s or mN*m*s";
    case Dim::energy:
      return "J";
    case Dim::ratio:
      return "no unit or %";
  }
  return "";
}

const Metric& find_metric(const std::string& name, const std::string& expr) {
  for (const Metric& m : kMetrics)
    if (name == m.name) return m;
  std::string known;
  for (const Metric& m : kMetrics) known += std::string(known.empty() ? "" : ", ") + m.name;
  throw ConfigError(
      fmt::format("--failure \"{}\": no per-run metric \"{}\"; one of {}", expr, name, known));
}

double unit_factor(const Metric& m, const std::string& unit, const std::string& expr,
                   const StudyConfig& cfg) {
  for (const Unit& u : kUnits)
    if (unit == u.name && u.dim == m.dim) return u.factor > 0.0 ? u.factor : 2.0 * kPi / cfg.omega0;
  throw ConfigError(fmt::format("--failure \"{}\": \"{}\" is not a unit of {} ({})", expr, unit,
                                m.name, dim_units(m.dim)));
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
  const Metric& metric = find_metric(m[1].str(), expr);
  char* end = nullptr;
  const std::string number = m[3].str();
  const double value = std::strtod(number.c_str(), &end);
  if (end != number.c_str() + number.size() || !std::isfinite(value))
    throw ConfigError(fmt::format("--failure \"{}\": \"{}\" is not a number", expr, number));
  f.metric = metric.name;
  f.op = m[2].str();
  const double factor = unit_factor(metric, m[4].str(), expr, cfg);
  f.bound = value * factor;
  f.scale = f.bound != 0.0 ? std::abs(f.bound) : factor;
  return f;
}

double failure_metric(const FailureCondition& f, const RunOutputs& out) {
  if (f.outcome) return kNaN;
  return find_metric(f.metric, f.text).get(out);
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
