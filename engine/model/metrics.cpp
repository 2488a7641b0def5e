#include "model/metrics.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <regex>
#include <utility>

#include "model/math.hpp"

namespace basin {

const char* si_unit(MetricDimension d) {
  switch (d) {
    case MetricDimension::angle:
      return "rad";
    case MetricDimension::rate:
      return "rad/s";
    case MetricDimension::time:
      return "s";
    case MetricDimension::torque:
      return "N*m";
    case MetricDimension::momentum:
      return "N*m*s";
    case MetricDimension::energy:
      return "J";
    case MetricDimension::fraction:
      return "";
  }
  return "";
}

const char* display_unit(MetricDimension d) {
  if (d == MetricDimension::angle) return "deg";
  if (d == MetricDimension::rate) return "deg/s";
  return si_unit(d);
}

double display_scale(MetricDimension d) {
  return d == MetricDimension::angle || d == MetricDimension::rate ? kDegPerRad : 1.0;
}

const std::vector<MetricDecl>& metric_decls() {
  using D = MetricDimension;
  static const std::vector<MetricDecl> decls = {
      {"err_n_final", "err_n_final", -1, D::angle, false, false, "final error of n"},
      {"err_m_final", "err_m_final", -1, D::angle, false, false, "final error of m"},
      {"err_n_rms_window", "err_n_rms_window", -1, D::angle, false, false,
       "RMS of err_n over the final window"},
      {"err_m_rms_window", "err_m_rms_window", -1, D::angle, false, false,
       "RMS of err_m over the final window"},
      {"err_n_max_window", "err_n_max_window", -1, D::angle, false, false,
       "max of err_n over the final window"},
      {"err_m_max_window", "err_m_max_window", -1, D::angle, false, false,
       "max of err_m over the final window"},
      {"t_settle", "t_settle", -1, D::time, false, true, "settling time (converged runs)"},
      {"torque_peak", "torque_peak", kMaxOverAxes, D::torque, false, false,
       "largest per-axis peak of the applied torque"},
      {"torque_peak_x", "torque_peak", 0, D::torque, false, false, "peak |M_x|"},
      {"torque_peak_y", "torque_peak", 1, D::torque, false, false, "peak |M_y|"},
      {"torque_peak_z", "torque_peak", 2, D::torque, false, false, "peak |M_z|"},
      {"torque_rms", "torque_rms", -1, D::torque, false, false, "RMS of |M| over the run"},
      {"control_effort", "control_effort", -1, D::momentum, false, false, "integral of |M| dt"},
      {"saturated_fraction", "saturated_fraction", -1, D::fraction, false, false,
       "fraction of the run with an actuator limit acting"},
      {"omega_rel_max", "omega_rel_max", -1, D::rate, false, false, "max |omega_rel|"},
      {"wheel_momentum_max", "wheel_momentum_max", -1, D::momentum, true, false, "max |H|"},
      {"wheel_momentum_peak", "wheel_momentum_peak", kMaxOverAxes, D::momentum, true, false,
       "largest per-wheel peak |H_i|"},
      {"wheel_momentum_peak_x", "wheel_momentum_peak", 0, D::momentum, true, false, "peak |H_x|"},
      {"wheel_momentum_peak_y", "wheel_momentum_peak", 1, D::momentum, true, false, "peak |H_y|"},
      {"wheel_momentum_peak_z", "wheel_momentum_peak", 2, D::momentum, true, false, "peak |H_z|"},
      {"momentum_limit_time", "momentum_limit_time", -1, D::time, true, false,
       "time with a wheel at its momentum limit"},
  };
  return decls;
}

const MetricDecl* find_metric(std::string_view name) {
  for (const MetricDecl& d : metric_decls())
    if (name == d.name) return &d;
  return nullptr;
}

namespace {

struct UnitEntry {
  MetricDimension dim;
  const char* unit;
  double factor;  // to SI; 0: one orbit (the caller's period)
};

const std::vector<UnitEntry>& unit_table() {
  using D = MetricDimension;
  static const std::vector<UnitEntry> t = {
      {D::angle, "rad", 1.0},
      {D::angle, "deg", 1.0 / kDegPerRad},
      {D::angle, "arcmin", 1.0 / (60.0 * kDegPerRad)},
      {D::angle, "arcsec", 1.0 / (3600.0 * kDegPerRad)},
      {D::rate, "rad/s", 1.0},
      {D::rate, "deg/s", 1.0 / kDegPerRad},
      {D::time, "s", 1.0},
      {D::time, "min", 60.0},
      {D::time, "h", 3600.0},
      {D::time, "orbit", 0.0},
      {D::torque, "N*m", 1.0},
      {D::torque, "mN*m", 1e-3},
      {D::torque, "uN*m", 1e-6},
      {D::momentum, "N*m*s", 1.0},
      {D::momentum, "mN*m*s", 1e-3},
      {D::energy, "J", 1.0},
      {D::fraction, "", 1.0},
      {D::fraction, "%", 0.01},
  };
  return t;
}

}  // namespace

std::optional<double> unit_factor(MetricDimension dim, std::string_view unit, double orbit_period) {
  if (unit == "orbits") unit = "orbit";
  for (const UnitEntry& e : unit_table())
    if (e.dim == dim && unit == e.unit) return e.factor == 0.0 ? orbit_period : e.factor;
  return std::nullopt;
}

std::string accepted_units(MetricDimension dim) {
  std::string out;
  for (const UnitEntry& e : unit_table()) {
    if (e.dim != dim) continue;
    if (!out.empty()) out += ", ";
    out += *e.unit ? e.unit : "none";
  }
  return out;
}

std::string quantile_label(double q) {
  if (q >= 1.0) return "max";
  return fmt::format("p{:g}", std::round(q * 1e6) / 1e4);
}

std::optional<MetricBound> parse_metric_bound(std::string_view text, std::string& error) {
  static const std::regex re(
      R"(^\s*([A-Za-z_][A-Za-z0-9_]*)\.(max|p[0-9]+(?:\.[0-9]+)?)\s*<=\s*([-+0-9.eE]+)\s*(\S*)\s*$)");
  const std::string s(text);
  std::smatch m;
  const std::string hint =
      "write METRIC.STAT <= VALUE UNIT, STAT pQ (quantile Q %) or max, e.g. "
      "\"err_n_rms_window.p99.73 <= 0.05 deg\" or \"torque_peak.max <= 0.05 N*m\"";
  if (!std::regex_match(s, m, re)) {
    error = fmt::format("\"{}\" is not a bound on a metric; {}", s, hint);
    return std::nullopt;
  }
  MetricBound b;
  b.text = s;
  b.metric = m[1].str();
  const MetricDecl* decl = find_metric(b.metric);
  if (decl == nullptr) {
    std::string names;
    for (const MetricDecl& d : metric_decls())
      names += fmt::format("{}{}", names.empty() ? "" : ", ", d.name);
    error = fmt::format("\"{}\": unknown metric `{}`; the metrics are {}", s, b.metric, names);
    return std::nullopt;
  }
  const std::string stat = m[2].str();
  if (stat != "max") {
    const double pct = std::stod(stat.substr(1));
    if (!(pct > 0.0 && pct < 100.0)) {
      error =
          fmt::format("\"{}\": the quantile {} is not in (0, 100) %; e.g. p95 or p99.73", s, stat);
      return std::nullopt;
    }
    b.q = pct / 100.0;
  }
  const std::string v = m[3].str();
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), b.value);
  if (ec != std::errc() || end != v.data() + v.size() || !std::isfinite(b.value)) {
    error = fmt::format("\"{}\": the bound `{}` is not a number; {}", s, v, hint);
    return std::nullopt;
  }
  b.unit = m[4].str();
  if (!unit_factor(decl->dim, b.unit, 1.0)) {
    error = fmt::format("\"{}\": {} `{}` is not a unit of {} (give one of: {})", s,
                        b.unit.empty() ? "no unit; the metric needs one:" : "the unit", b.unit,
                        b.metric, accepted_units(decl->dim));
    return std::nullopt;
  }
  return b;
}

}  // namespace basin
