// Statistical regression tests over results files (docs/MODEL.md#statistical-regression-tests):
// `basin compare` tests whether two studies' results differ, `basin check` verifies a study's
// [requirements]. The statistics are in stats/stats.hpp; docs/STATISTICS.md explains the
// decisions for users.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "compare/metric_data.hpp"
#include "model/config.hpp"
#include "stats/stats.hpp"

namespace basin {

// What `compare` and `check` need from a results file: the stored config and the per-sample
// outcome and settling time, with the sweep row of every sample.
struct StudyData {
  std::string path;
  StudyConfig config;
  std::vector<std::int64_t> outcome;      // outcome codes (docs/MODEL.md#outcomes), per sample
  std::vector<double> t_settle;           // [s], NaN unless converged
  std::vector<std::int64_t> sweep_index;  // row of /sweep per sample; all 0 without a sweep
  std::vector<double> sweep_values;       // /sweep/values; empty without a sweep
  std::vector<MetricColumn> metrics;      // every per-run metric the file stores
  // The root attribute stopping_rules of a study run under `basin run --until` (it was looked
  // at after every block): "" for a fixed-sample study. Non-empty makes check and compare
  // use anytime-valid confidence sequences (docs/STATISTICS.md#studies-that-stop-when-decided).
  std::string stopping_rules;
  bool sequential() const { return !stopping_rules.empty(); }
};

// Reads a complete results file. Throws std::runtime_error naming the file if it cannot be
// read, is incomplete (complete = 0) or is inconsistent; ConfigError if its stored config no
// longer parses.
StudyData load_study_data(const std::string& h5_path);

// "K_rel = 1.5" for sweep row `sweep_index` of a sweep over "control.K_rel"; "" for
// sweep_index < 0 (no sweep).
std::string row_label(const std::string& parameter, int sweep_index, double value);

// One difference between two configs. `fatal` differences change the distribution the runs
// are drawn from or what an outcome means (law, plant, target, initial conditions, inertia,
// gains, horizon, tolerances, sweep), so a statistical difference would be expected and the
// comparison is refused. Non-fatal ones (name, samples, seed, the integrator's method,
// tolerances and budgets, early stopping, reporting options) leave the distribution of the
// outcome unchanged if the engine is right, which is exactly what a regression test tests;
// they are reported as warnings.
struct Difference {
  std::string key;  // TOML key, e.g. "control.K"
  std::string new_value, base_value;
  bool fatal = false;
  // Differences that make the studies structurally incomparable even when forced: the
  // sweep's parameter or number of values (there is no pairing of rows).
  bool structural = false;
  // The key plays no part in that study (ConfigField::applies): a gain its law does not use,
  // the dwell under the window rule. The reports say "(unused)" beside the value.
  bool unused_new = false, unused_base = false;
  // "1 (unused)" for people.
  std::string new_text() const { return new_value + (unused_new ? " (unused)" : ""); }
  std::string base_text() const { return base_value + (unused_base ? " (unused)" : ""); }
};
std::vector<Difference> config_differences(const StudyConfig& new_config,
                                           const StudyConfig& base_config);

// One hypothesis test of a comparison.
struct CompareTest {
  std::string test;          // "p_converged", "outcomes", "t_settle"
  std::string method;        // "fisher_exact", "outcome_homogeneity", "ks_two_sample"
  int sweep_index = -1;      // -1 without a sweep
  double sweep_value = 0.0;  // meaningful only with a sweep
  double statistic = 0.0;
  double p_value = 1.0;      // NaN when the test could not be run (no data); then not counted
  double p_adjusted = 1.0;   // Holm over every test of the comparison
  bool significant = false;  // p_adjusted ≤ alpha
  std::string detail;
  // The test of a continuous metric (model/metrics.hpp): its SI unit, the defined values on
  // each side and the differences new − baseline (A − B paired) with their intervals at the
  // report's confidence: "p50" and "p95" (bootstrap, two-sample) or "hodges_lehmann" (paired).
  struct Shift {
    std::string what;
    double estimate = 0.0, low = 0.0, high = 0.0;
  };
  std::string units;
  std::uint64_t n_new = 0, n_base = 0;
  std::vector<Shift> shifts;
  bool metric() const { return !shifts.empty() || !units.empty(); }
};

// P(converged) of both studies in one sweep row, with exact CIs and the CI of the difference.
struct ProportionRow {
  int sweep_index = -1;
  double sweep_value = 0.0;
  std::uint64_t k_new = 0, n_new = 0, k_base = 0, n_base = 0;
  stats::Interval ci_new, ci_base;  // Clopper–Pearson at `confidence`
  stats::Interval ci_diff;          // Newcombe hybrid score of p_new − p_base at `confidence`
};

// What decides a run's outcome in a study, for people: "window rule over the final 5400 s
// (angle_tol 0.5 deg, pointing quantile 0.95)" or "instantaneous rule: inside and at rest for
// the dwell of 10 s (angle_tol 0.1 deg, rate_tol 0.0001 rad/s)" (io judged_by_window).
std::string criteria_text(const StudyConfig& cfg);

// The differences of a metric's test for people: "      new - baseline (N and M runs, 99%
// intervals, in deg): p50 +0.01 [...]" (`what` names the difference), in the display unit of
// the metric; and its JSON fields (`,"units":...,"differences":[...]`, "" for another test).
std::string shifts_text(const CompareTest& t, double confidence, const char* what);
std::string shifts_json(const CompareTest& t);

// Holm-adjusts the p-values of `tests` together (untested ones, p_value NaN, do not count) and
// marks each significant when its adjusted p-value is ≤ alpha. Returns whether any is.
bool holm_verdicts(std::vector<CompareTest>& tests, double alpha);

struct CompareReport {
  std::string new_path, base_path;
  double alpha = 0.01;
  double confidence = 0.99;  // of the intervals: 1 − alpha
  bool forced = false;       // fatal differences were overridden
  // Anytime-valid (compare --sequential, or a file stopped by --until): P(converged)'s
  // intervals are confidence sequences, its test their difference's, and the fixed-sample
  // tests are skipped.
  bool sequential = false;
  std::vector<Difference> differences;
  bool compatible = true;                   // no fatal difference (or forced and no structural one)
  std::string criteria_new, criteria_base;  // criteria_text of each study
  std::string sweep_parameter;
  std::vector<ProportionRow> proportions;
  std::vector<CompareTest> tests;
  bool significant_any = false;
};

// Runs every test of the comparison on compatible data. With incompatible configs (a fatal
// difference and not `force`, or a structural one) it returns the report with
// compatible = false and no tests. alpha in (0, 1). With `sequential` (or when either study
// was stopped by --until) the comparison is anytime-valid (CompareReport::sequential).
CompareReport compare_studies(const StudyData& new_study, const StudyData& base, double alpha,
                              bool force = false, bool sequential = false);
std::string format_report(const CompareReport& report);  // the readable verdict
std::string report_json(const CompareReport& report);    // stable JSON, one object

// One verified requirement of one sweep row.
struct RequirementVerdict {
  std::string requirement;  // "p_converged_min" or "t_settle_max"
  int sweep_index = -1;
  double sweep_value = 0.0;
  std::uint64_t n = 0;      // runs
  std::uint64_t k = 0;      // converged runs
  double required = 0.0;    // p_converged_min or t_settle_max
  double quantile_q = 0.0;  // t_settle_quantile (t_settle_max only)
  double estimate = 0.0;    // the point estimate: k/n, or the sample q-quantile
  double bound = 0.0;       // one-sided bound at `confidence` that the verdict compares
  bool pass = false;
  // requirement "metric": a bound on a metric ([requirements] metrics). required, estimate and
  // bound are in the bound's `units`; the verdict is the exceedance test
  // (stats::quantile_bound_test), whose outcome equals bound <= required.
  std::string metric, text, units;
  std::uint64_t exceedances = 0;  // runs above the bound (or with the metric undefined)
  std::uint64_t allowed = 0;      // the most exceedances that pass
  bool any_allowed = false;       // false: n is too small for even 0 exceedances to pass
  double p_value = 1.0;           // P(Binom(n, 1 - q) <= exceedances)
};

struct CheckReport {
  std::string path;
  std::string stopping_rules;  // of a sequential study: its bounds are anytime-valid
  bool has_requirements = false;
  double confidence = 0.95;
  std::string sweep_parameter;
  std::vector<RequirementVerdict> verdicts;
  bool pass_all = false;
};

// Verifies `req` on the data, per sweep row: p_converged_min against the one-sided
// Clopper–Pearson lower bound, the t_settle quantile against the order-statistic upper bound
// with non-converged runs counted as t_settle = +inf. For a study stopped by --until
// (data.sequential()) the bounds are those of the anytime-valid confidence sequence
// (stats/sequential.hpp), and the verdicts equal the ones the runner stopped on.
CheckReport check_requirements(const StudyData& data, const RequirementsSpec& req);
std::string format_check(const CheckReport& report);
std::string check_json(const CheckReport& report);

}  // namespace basin
