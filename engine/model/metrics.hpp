// The continuous per-run metrics, declared once: their names, the /samples field each is read
// from, their dimension and over which runs each is defined. `basin inspect` (the distribution
// of every metric), `basin check` ([requirements] metrics, `--require`) and `basin compare`
// walk this list; docs/STATISTICS.md ("Distributions of a metric") lists it for users. Also the
// grammar of a bound on a metric, "err_n_rms_window.p99.73 <= 0.05 deg", and its units.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace basin {

// What a metric measures, which fixes its SI unit and the units a bound may be written in.
// (energy: only `basin estimate --failure` names one, "V0 > 52 J"; no metric_decls() entry.)
enum class MetricDimension : unsigned char {
  angle,
  rate,
  time,
  torque,
  momentum,
  energy,
  fraction
};

// The SI unit a metric is stored and computed in: "rad", "rad/s", "s", "N*m", "N*m*s", "J", "".
const char* si_unit(MetricDimension d);
// The unit the text of `basin inspect` shows it in ("deg" for an angle, "deg/s" for a rate,
// otherwise the SI unit), and the factor from SI to it.
const char* display_unit(MetricDimension d);
double display_scale(MetricDimension d);

// Reads all three columns of the field and takes their largest (torque_peak: the largest
// per-axis peak).
inline constexpr int kMaxOverAxes = 3;

struct MetricDecl {
  const char* name;   // "err_n_rms_window", "torque_peak", "torque_peak_x"
  const char* field;  // the /samples dataset
  int component;      // -1: a scalar field; 0, 1, 2: one column; kMaxOverAxes
  MetricDimension dim;
  bool gyrostat;        // stored only for a plant with wheels
  bool converged_only;  // defined (not NaN) only for converged runs: t_settle
  const char* description;
};

// Every metric, in the order the tools list them.
const std::vector<MetricDecl>& metric_decls();
// The metric of that name, or nullptr.
const MetricDecl* find_metric(std::string_view name);

// A requirement on a metric: "METRIC.STAT <= VALUE [UNIT]", STAT one of pQ (the quantile Q %,
// e.g. p95, p99.73) or max (the sample maximum). Spaces are optional around the operator.
struct MetricBound {
  std::string text;    // as written
  std::string metric;  // a name of metric_decls()
  double q = 1.0;      // the quantile in (0, 1); 1 for max
  double value = 0.0;  // the bound as written, in `unit`
  std::string unit;    // as written ("" for a dimensionless metric)
};

// Parses one bound; on a malformed one returns nothing and sets `error` to what is wrong and
// how to write it.
std::optional<MetricBound> parse_metric_bound(std::string_view text, std::string& error);

// The factor that turns a value in `unit` into the SI unit of `dim`, or nothing when the unit
// does not measure that dimension. Angles: rad, deg, arcmin, arcsec; rates: rad/s, deg/s;
// times: s, min, h, orbit (2π/ω0, `orbit_period` seconds); torques: N*m, mN*m, uN*m; momenta:
// N*m*s, mN*m*s; energies: J; fractions: "" or "%".
std::optional<double> unit_factor(MetricDimension dim, std::string_view unit, double orbit_period);
// The units unit_factor accepts for `dim`, for messages: "rad, deg, arcmin, arcsec".
std::string accepted_units(MetricDimension dim);

// "p99.73" for 0.9973, "max" for 1: the STAT of a bound and the key of `inspect --json`.
std::string quantile_label(double q);

}  // namespace basin
