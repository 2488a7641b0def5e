// `basin compare` and `basin check` over results files. See compare.hpp for the contracts and
// docs/STATISTICS.md for the decisions.
#include "compare/compare.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "io/config_fields.hpp"
#include "io/config_reader.hpp"
#include "io/json.hpp"
#include "io/results_file.hpp"
#include "stats/distribution.hpp"
#include "stats/sequential.hpp"

namespace basin {
namespace {

constexpr auto jnum = &json::number;
constexpr auto jstr = &json::string;

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kNotANumber = std::numeric_limits<double>::quiet_NaN();

// ---- JSON ---------------------------------------------------------------------------------

const char* jbool(bool b) {
  return b ? "true" : "false";
}

// ---- Per sweep row data -------------------------------------------------------------------

struct Row {
  stats::OutcomeCounts counts{};
  std::vector<double> t_converged;  // t_settle of the converged runs
  std::vector<double> t_all;        // t_settle, +inf for runs that did not converge
  std::uint64_t n() const {
    std::uint64_t s = 0;
    for (auto c : counts) s += c;
    return s;
  }
};

std::vector<Row> split_rows(const StudyData& d) {
  const std::size_t rows = std::max<std::size_t>(1, d.sweep_values.size());
  std::vector<Row> out(rows);
  for (std::size_t i = 0; i < d.outcome.size(); ++i) {
    Row& r = out[static_cast<std::size_t>(d.sweep_index[i])];
    const auto code = static_cast<std::size_t>(d.outcome[i]);
    ++r.counts[code];
    const bool converged = code == 0 && std::isfinite(d.t_settle[i]);
    if (converged) r.t_converged.push_back(d.t_settle[i]);
    r.t_all.push_back(converged ? d.t_settle[i] : kInfinity);
  }
  return out;
}

}  // namespace

std::string row_label(const std::string& parameter, int sweep_index, double value) {
  if (sweep_index < 0) return "";
  const auto dot = parameter.rfind('.');
  const std::string name = dot == std::string::npos ? parameter : parameter.substr(dot + 1);
  return fmt::format("{} = {}", name, value);
}

// ---- Loading ------------------------------------------------------------------------------

StudyData load_study_data(const std::string& h5_path) {
  const ResultsReader reader(h5_path);
  if (!reader.complete()) {
    throw std::runtime_error(fmt::format(
        "{}: the results file is incomplete (root attribute complete = 0: its run was "
        "interrupted while writing); finish it with `basin run --resume` or run it again",
        h5_path));
  }
  StudyData d;
  d.path = h5_path;
  d.config = parse_study_config(reader.attr_string("/", "config"), h5_path + " (stored config)");
  if (reader.has_attr("/", "cases_sha256"))  // two tables of one name are told apart by it
    d.config.cases_recorded_sha256 = reader.attr_string("/", "cases_sha256");
  if (reader.has_attr("/", "stopping_rules"))
    d.stopping_rules = reader.attr_string("/", "stopping_rules");
  d.outcome = reader.read_i64("/samples/outcome");
  d.t_settle = reader.read_f64("/samples/t_settle");
  const std::size_t n = d.outcome.size();
  if (d.t_settle.size() != n) {
    throw std::runtime_error(fmt::format(
        "{}: /samples/outcome has {} rows but /samples/t_settle has {}; the file is damaged",
        h5_path, n, d.t_settle.size()));
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (d.outcome[i] < 0 || d.outcome[i] >= kOutcomeCount) {
      throw std::runtime_error(
          fmt::format("{}: sample {} has outcome code {} (unknown to this basin, which knows "
                      "0..{}; a newer basin may have written it)",
                      h5_path, i, d.outcome[i], kOutcomeCount - 1));
    }
  }
  if (d.config.sweep) {
    d.sweep_values =
        reader.exists("/sweep/values") ? reader.read_f64("/sweep/values") : d.config.sweep->values;
    if (!reader.exists("/samples/sweep_index")) {
      throw std::runtime_error(fmt::format(
          "{}: the study has a [sweep] but the file has no /samples/sweep_index", h5_path));
    }
    d.sweep_index = reader.read_i64("/samples/sweep_index");
    if (d.sweep_index.size() != n) {
      throw std::runtime_error(fmt::format("{}: /samples/sweep_index has {} rows, expected {}",
                                           h5_path, d.sweep_index.size(), n));
    }
    const auto rows = static_cast<std::int64_t>(d.sweep_values.size());
    for (std::size_t i = 0; i < n; ++i) {
      if (d.sweep_index[i] < 0 || d.sweep_index[i] >= rows) {
        throw std::runtime_error(
            fmt::format("{}: sample {} has sweep_index {}, but /sweep has {} rows", h5_path, i,
                        d.sweep_index[i], rows));
      }
    }
  } else {
    d.sweep_index.assign(n, 0);
  }
  d.metrics = read_metric_columns(reader, n);
  return d;
}

// ---- Config differences -------------------------------------------------------------------

std::vector<Difference> config_differences(const StudyConfig& a, const StudyConfig& b) {
  std::vector<Difference> out;
  // The sweep: rows are paired by position, so a different parameter or number of values
  // leaves nothing to pair (structural); different values of the same length are fatal.
  const bool sweep_structural =
      a.sweep.has_value() != b.sweep.has_value() ||
      (a.sweep && b.sweep &&
       (std::string_view(a.sweep->parameter_name()) != b.sweep->parameter_name() ||
        a.sweep->values.size() != b.sweep->values.size()));
  // Every field of the one list (io/config_fields.hpp): a difference in the hypothesis
  // changes what is tested, so the comparison is refused (fatal); one in how the runs were
  // computed and reported should leave the outcome distribution unchanged, which is what a
  // regression test is for.
  for (const ConfigField& f : config_fields()) {
    const std::string va = f.text(a), vb = f.text(b);
    if (va == vb) continue;
    const bool fatal = f.role == FieldRole::hypothesis;
    if (f.key == "sweep.parameter") {
      out.push_back({f.key, va, vb, true, true});
    } else if (f.key == "sweep.values") {
      // With one sweep missing, the parameter line already says so.
      if (!(a.sweep && b.sweep)) continue;
      if (a.sweep->values.size() != b.sweep->values.size()) {
        out.push_back({f.key, fmt::format("{} values", a.sweep->values.size()),
                       fmt::format("{} values", b.sweep->values.size()), true, true});
      } else {
        out.push_back({f.key, va, vb, fatal, sweep_structural});
      }
    } else {
      out.push_back({f.key, va, vb, fatal, false});
    }
    // An unset optional key ("(unset)") says so itself.
    if (f.applies) {
      out.back().unused_new = va != "(unset)" && !f.applies(a);
      out.back().unused_base = vb != "(unset)" && !f.applies(b);
    }
  }
  return out;
}

// ---- compare ------------------------------------------------------------------------------

namespace {

// P(converged) of one sweep row in both studies (a of the new study, b of the baseline), with
// their intervals and the interval of the difference.
ProportionRow proportion_row(int idx, double value, const Row& a, const Row& b, double confidence,
                             bool sequential) {
  const std::uint64_t na = a.n(), nb = b.n();
  ProportionRow pr;
  pr.sweep_index = idx;
  pr.sweep_value = value;
  pr.k_new = a.counts[0];
  pr.n_new = na;
  pr.k_base = b.counts[0];
  pr.n_base = nb;
  if (sequential) {
    const double alpha = 1.0 - confidence;
    pr.ci_new = stats::bernoulli_confidence_sequence(pr.k_new, na, alpha);
    pr.ci_base = stats::bernoulli_confidence_sequence(pr.k_base, nb, alpha);
    pr.ci_diff = stats::difference_confidence_sequence(pr.k_new, na, pr.k_base, nb, alpha);
    return pr;
  }
  pr.ci_new = stats::clopper_pearson(pr.k_new, na, confidence);
  pr.ci_base = stats::clopper_pearson(pr.k_base, nb, confidence);
  pr.ci_diff = stats::newcombe_difference(pr.k_new, na, pr.k_base, nb, confidence);
  return pr;
}

// The anytime-valid test of P(converged) new = baseline: its p-value is the least alpha whose
// sequence of the difference (stats::difference_confidence_sequence) excludes 0, found by
// bisection in log alpha; valid however often the studies were looked at.
stats::TestResult sequential_difference_test(const ProportionRow& pr) {
  const auto excludes = [&](double alpha) {
    const stats::Interval c =
        stats::difference_confidence_sequence(pr.k_new, pr.n_new, pr.k_base, pr.n_base, alpha);
    return c.low > 0.0 || c.high < 0.0;
  };
  stats::TestResult r;
  r.name = "confidence_sequence";
  r.statistic = double(pr.k_new) / double(pr.n_new) - double(pr.k_base) / double(pr.n_base);
  constexpr double floor = 1e-16, top = 1.0 - 1e-9;
  if (!excludes(top)) {
    r.p_value = 1.0;
  } else if (excludes(floor)) {
    r.p_value = floor;
  } else {
    double lo = std::log(floor), hi = std::log(top);  // excludes(e^hi), not excludes(e^lo)
    for (int i = 0; i < 60; ++i) {
      const double mid = 0.5 * (lo + hi);
      (excludes(std::exp(mid)) ? hi : lo) = mid;
    }
    r.p_value = std::exp(hi);
  }
  r.detail = fmt::format(
      "anytime-valid: the least alpha whose confidence sequence of the difference excludes 0 "
      "({}/{} against {}/{})",
      pr.k_new, pr.n_new, pr.k_base, pr.n_base);
  return r;
}

// The entries of one sweep row's tests, appended to `tests`: a test that was run, or one that
// was skipped, saying why.
class RowTests {
 public:
  RowTests(std::vector<CompareTest>& tests, int idx, double value)
      : tests_(tests), idx_(idx), value_(value) {}

  void add(const char* test, const stats::TestResult& r) {
    CompareTest t;
    t.test = test;
    t.method = r.name;
    t.sweep_index = idx_;
    t.sweep_value = value_;
    t.statistic = r.statistic;
    t.p_value = r.p_value;
    t.detail = r.detail;
    tests_.push_back(t);
  }

  void skip(const char* test, const char* method, std::string why) {
    CompareTest t;
    t.test = test;
    t.method = method;
    t.sweep_index = idx_;
    t.sweep_value = value_;
    t.statistic = kNotANumber;
    t.p_value = kNotANumber;  // not a hypothesis: Holm does not count it
    t.detail = std::move(why);
    tests_.push_back(t);
  }

 private:
  std::vector<CompareTest>& tests_;
  int idx_;
  double value_;
};

// A sequential comparison's row: the anytime-valid test of P(converged); the fixed-sample
// tests are not valid for studies looked at after every block, so they are skipped.
void sequential_test_row(std::vector<CompareTest>& tests, const ProportionRow& pr) {
  RowTests row(tests, pr.sweep_index, pr.sweep_value);
  if (pr.n_new == 0 || pr.n_base == 0) {
    row.skip("p_converged", "confidence_sequence", "no runs in one of the studies");
    return;
  }
  row.add("p_converged", sequential_difference_test(pr));
  const std::string why =
      "a fixed-sample test is not valid for studies looked at after every block (--sequential, "
      "or a file stopped by --until)";
  row.skip("outcomes", "outcome_homogeneity", why);
  row.skip("t_settle", "ks_two_sample", why);
}

// The tests of one sweep row (a of the new study, b of the baseline, pr their proportions):
// P(converged), the outcome distribution and the settling time of the converged runs.
void test_row(std::vector<CompareTest>& tests, const ProportionRow& pr, const Row& a,
              const Row& b) {
  RowTests row(tests, pr.sweep_index, pr.sweep_value);
  const std::uint64_t na = pr.n_new, nb = pr.n_base;
  if (na == 0 || nb == 0) {
    const std::string why = "no runs in one of the studies";
    row.skip("p_converged", "fisher_exact", why);
    row.skip("outcomes", "outcome_homogeneity", why);
    row.skip("t_settle", "ks_two_sample", why);
    return;
  }
  // Conditional exact test of P(converged); conservative, so its false-alarm rate is at
  // most alpha (measured in tests/stats/test_stats_statistical.cpp).
  row.add("p_converged", stats::fisher_exact(pr.k_new, na, pr.k_base, nb));
  // The distribution over all six outcomes. With a single outcome seen in both studies
  // there is nothing beyond what the P(converged) test already said.
  int categories = 0;
  for (std::size_t c = 0; c < a.counts.size(); ++c) categories += (a.counts[c] + b.counts[c]) > 0;
  if (categories >= 2) {
    row.add("outcomes", stats::outcome_homogeneity(a.counts, b.counts));
  } else {
    row.skip("outcomes", "outcome_homogeneity",
             "a single outcome in both studies; the P(converged) test covers it");
  }
  // The settling time of the converged runs.
  if (!a.t_converged.empty() && !b.t_converged.empty()) {
    row.add("t_settle", stats::ks_two_sample(a.t_converged, b.t_converged));
  } else {
    row.skip("t_settle", "ks_two_sample", "no converged runs in one of the studies");
  }
}

// The two-sample test of every continuous metric both files store in sweep row s (t_settle
// has its Kolmogorov–Smirnov test above): Mann–Whitney over the runs where it is defined, and
// the bootstrap intervals of the differences of the median and of p95.
void test_metrics(std::vector<CompareTest>& tests, const StudyData& a, const StudyData& b,
                  std::size_t s, int idx, double value, double confidence) {
  for (const MetricColumn& ca : a.metrics) {
    const MetricColumn* cb = find_column(b.metrics, ca.decl->name);
    if (cb == nullptr || ca.decl->converged_only) continue;
    std::vector<double> xa = row_values(ca, a.sweep_index, s),
                        xb = row_values(*cb, b.sweep_index, s);
    const auto drop_nan = [](std::vector<double>& v) {
      v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
    };
    drop_nan(xa);
    drop_nan(xb);
    CompareTest t;
    t.test = ca.decl->name;
    t.method = "mann_whitney";
    t.sweep_index = idx;
    t.sweep_value = value;
    t.units = si_unit(ca.decl->dim);
    t.n_new = xa.size();
    t.n_base = xb.size();
    if (xa.size() < stats::kMinPerGroup || xb.size() < stats::kMinPerGroup) {
      t.statistic = t.p_value = kNotANumber;
      t.detail = fmt::format(
          "fewer than {} runs with the metric defined in one of the studies "
          "({} new, {} baseline)",
          stats::kMinPerGroup, xa.size(), xb.size());
      tests.push_back(t);
      continue;
    }
    const stats::TestResult r = stats::mann_whitney(xa, xb);
    t.statistic = r.statistic;
    t.p_value = r.p_value;
    t.detail = r.detail;
    for (const double p : {0.5, 0.95}) {
      const stats::Interval ci = stats::bootstrap_quantile_difference(xa, xb, p, confidence);
      t.shifts.push_back(
          {quantile_label(p), stats::quantile(xa, p) - stats::quantile(xb, p), ci.low, ci.high});
    }
    tests.push_back(t);
  }
}

}  // namespace

CompareReport compare_studies(const StudyData& new_study, const StudyData& base, double alpha,
                              bool force, bool sequential) {
  if (!(alpha > 0.0 && alpha < 1.0)) {
    throw std::invalid_argument(
        fmt::format("compare_studies: alpha must be in (0, 1), got {}", alpha));
  }
  CompareReport rep;
  rep.new_path = new_study.path;
  rep.base_path = base.path;
  rep.alpha = alpha;
  rep.confidence = 1.0 - alpha;
  rep.forced = force;
  rep.sequential = sequential || new_study.sequential() || base.sequential();
  rep.differences = config_differences(new_study.config, base.config);
  rep.criteria_new = criteria_text(new_study.config);
  rep.criteria_base = criteria_text(base.config);
  bool fatal = false, structural = false;
  for (const Difference& d : rep.differences) {
    fatal = fatal || d.fatal;
    structural = structural || d.structural;
  }
  // Data that disagrees with its own config (e.g. sweep rows) is as incomparable as a
  // structural config difference.
  if (new_study.sweep_values.size() != base.sweep_values.size()) structural = true;
  rep.compatible = !structural && (!fatal || force);
  if (new_study.config.sweep) rep.sweep_parameter = new_study.config.sweep->parameter_name();
  if (!rep.compatible) return rep;

  const std::vector<Row> rows_new = split_rows(new_study), rows_base = split_rows(base);
  const bool sweep = !new_study.sweep_values.empty();
  for (std::size_t s = 0; s < rows_new.size(); ++s) {
    const int idx = sweep ? static_cast<int>(s) : -1;
    const double value = sweep ? new_study.sweep_values[s] : kNotANumber;
    rep.proportions.push_back(
        proportion_row(idx, value, rows_new[s], rows_base[s], rep.confidence, rep.sequential));
    if (rep.sequential) {
      sequential_test_row(rep.tests, rep.proportions.back());
      continue;
    }
    test_row(rep.tests, rep.proportions.back(), rows_new[s], rows_base[s]);
    if (rep.proportions.back().n_new > 0 && rep.proportions.back().n_base > 0)
      test_metrics(rep.tests, new_study, base, s, idx, value, rep.confidence);
  }

  // Holm over every p-value of the comparison (all tests × all sweep rows) keeps the
  // probability of any false "different" verdict at most alpha.
  rep.significant_any = holm_verdicts(rep.tests, alpha);
  return rep;
}

bool holm_verdicts(std::vector<CompareTest>& tests, double alpha) {
  std::vector<double> p;
  for (const CompareTest& t : tests) p.push_back(t.p_value);
  const std::vector<double> adj = stats::holm(p);
  bool any = false;
  for (std::size_t i = 0; i < tests.size(); ++i) {
    tests[i].p_adjusted = adj[i];
    tests[i].significant = !std::isnan(adj[i]) && adj[i] <= alpha;
    any = any || tests[i].significant;
  }
  return any;
}

std::string criteria_text(const StudyConfig& cfg) {
  const ConvergenceOptions& c = cfg.convergence;
  if (judged_by_window(cfg))
    return fmt::format(
        "window rule over the final {:g} s (angle_tol {:g} deg, pointing quantile {:g})",
        c.window > 0.0 ? c.window : kTwoPi / cfg.omega0, c.angle_tol * kDegPerRad,
        c.pointing_quantile);
  return fmt::format(
      "instantaneous rule: inside and at rest for the dwell of {:g} s (angle_tol {:g} deg, "
      "rate_tol {:g} rad/s)",
      c.dwell, c.angle_tol * kDegPerRad, c.rate_tol);
}

std::string shifts_text(const CompareTest& t, double confidence, const char* what) {
  const MetricDecl* d = find_metric(t.test);
  const double scale = d ? display_scale(d->dim) : 1.0;
  const char* unit = d ? display_unit(d->dim) : "";
  std::string out = fmt::format("      {} ({} and {} runs", what, t.n_new, t.n_base);
  out += fmt::format(", {:g}% intervals, {}{}):", 100.0 * confidence, *unit ? "in " : "unitless",
                     unit);
  for (const CompareTest::Shift& s : t.shifts)
    out += fmt::format(" {} {:+.4g} [{:+.4g}, {:+.4g}]", s.what, s.estimate * scale, s.low * scale,
                       s.high * scale);
  return out + "\n";
}

std::string shifts_json(const CompareTest& t) {
  if (!t.metric()) return "";
  std::string o = fmt::format(",\"units\":{},\"n_new\":{},\"n_baseline\":{},\"differences\":[",
                              jstr(t.units), t.n_new, t.n_base);
  for (std::size_t i = 0; i < t.shifts.size(); ++i)
    o += fmt::format("{}{{\"of\":{},\"estimate\":{},\"ci_low\":{},\"ci_high\":{}}}", i ? "," : "",
                     jstr(t.shifts[i].what), jnum(t.shifts[i].estimate), jnum(t.shifts[i].low),
                     jnum(t.shifts[i].high));
  return o + "]";
}

std::string format_report(const CompareReport& rep) {
  std::string out =
      fmt::format("basin compare\n  new:      {}\n  baseline: {}\n", rep.new_path, rep.base_path);
  out += fmt::format("  decided by: {}\n", rep.criteria_new);
  if (rep.criteria_base != rep.criteria_new)
    out += fmt::format("  baseline decided by: {}\n", rep.criteria_base);
  std::vector<const Difference*> fatal, warn;
  for (const Difference& d : rep.differences) (d.fatal ? fatal : warn).push_back(&d);
  if (!fatal.empty()) {
    out += rep.compatible
               ? "\nconfig differences that change the study (--force: compared anyway):\n"
               : "\nconfig differences that change the study:\n";
    for (const Difference* d : fatal) {
      out += fmt::format("  {}: new {}, baseline {}{}\n", d->key, d->new_text(), d->base_text(),
                         d->structural ? "  (rows cannot be paired)" : "");
    }
  }
  if (!warn.empty()) {
    out += "\nconfig differences that should not change the results (warning):\n";
    for (const Difference* d : warn) {
      out += fmt::format("  {}: new {}, baseline {}\n", d->key, d->new_text(), d->base_text());
    }
  }
  if (!rep.compatible) {
    out +=
        "\nverdict: INCOMPATIBLE — the studies differ in what they test, so a statistical "
        "difference would prove nothing.\n  Rerun the baseline with the new config";
    bool structural = false;
    for (const Difference* d : fatal) structural = structural || d->structural;
    out += structural ? ".\n" : ", or pass --force to compare the two configurations anyway.\n";
    return out;
  }

  const int pct = static_cast<int>(std::lround(rep.confidence * 100.0));
  if (rep.sequential)
    out += fmt::format(
        "\nP(converged), {}% anytime-valid confidence sequences (valid however often the "
        "studies were looked at); difference new - baseline with its {}% sequence:\n",
        pct, pct);
  else
    out += fmt::format(
        "\nP(converged), {}% Clopper-Pearson intervals; difference new - baseline "
        "with its {}% Newcombe interval:\n",
        pct, pct);
  for (const ProportionRow& r : rep.proportions) {
    const std::string label = row_label(rep.sweep_parameter, r.sweep_index, r.sweep_value);
    const double pn = r.n_new ? double(r.k_new) / double(r.n_new) : kNotANumber;
    const double pb = r.n_base ? double(r.k_base) / double(r.n_base) : kNotANumber;
    if (!label.empty()) out += fmt::format("  [{}]\n", label);
    out += fmt::format("    new      {:.4f} [{:.4f}, {:.4f}]  ({}/{})\n", pn, r.ci_new.low,
                       r.ci_new.high, r.k_new, r.n_new);
    out += fmt::format("    baseline {:.4f} [{:.4f}, {:.4f}]  ({}/{})\n", pb, r.ci_base.low,
                       r.ci_base.high, r.k_base, r.n_base);
    out += fmt::format("    diff    {:+.4f} [{:+.4f}, {:+.4f}]\n", pn - pb, r.ci_diff.low,
                       r.ci_diff.high);
  }

  std::size_t m = 0;
  for (const CompareTest& t : rep.tests) m += !std::isnan(t.p_value);
  out += fmt::format("\ntests (Holm-adjusted over {} p-values, alpha = {}):\n", m, rep.alpha);
  for (const CompareTest& t : rep.tests) {
    const std::string label = row_label(rep.sweep_parameter, t.sweep_index, t.sweep_value);
    const std::string head =
        fmt::format("  {:<12}{}", t.test, label.empty() ? "" : fmt::format(" [{}]", label));
    if (std::isnan(t.p_value)) {
      out += fmt::format("{}  not tested: {}\n", head, t.detail);
      continue;
    }
    const char* stat_name = t.method == "fisher_exact"          ? "diff"
                            : t.method == "outcome_homogeneity" ? "X2"
                            : t.method == "mann_whitney"        ? "P(new>base)"
                                                                : "D";
    out += fmt::format("{}  {} = {:.4g}  p = {:.3g}  p_holm = {:.3g}  {}\n", head, stat_name,
                       t.statistic, t.p_value, t.p_adjusted,
                       t.significant ? "DIFFERENT" : "no significant difference");
    out += fmt::format("      {}: {}\n", t.method, t.detail);
    if (t.metric()) out += shifts_text(t, rep.confidence, "new - baseline");
  }
  out += rep.significant_any
             ? fmt::format(
                   "\nverdict: DIFFERENT — at least one test is significant at alpha = {} "
                   "after Holm correction.\n",
                   rep.alpha)
         : rep.forced
             // Forced over differences in what the studies test: not "compatible" studies.
             ? fmt::format(
                   "\nverdict: no significant difference at alpha = {} after Holm correction "
                   "(forced: the configs differ, see above, so the studies are not compatible).\n",
                   rep.alpha)
             : fmt::format(
                   "\nverdict: compatible — no test is significant at alpha = {} after "
                   "Holm correction.\n",
                   rep.alpha);
  return out;
}

std::string report_json(const CompareReport& rep) {
  std::string o = "{";
  o += fmt::format("\"new\":{},\"baseline\":{},\"alpha\":{},\"confidence\":{},", jstr(rep.new_path),
                   jstr(rep.base_path), jnum(rep.alpha), jnum(rep.confidence));
  // A forced comparison ran over fatal differences: the configs are not compatible, and the
  // keys it overrode are listed (docs/JSON.md).
  o += fmt::format("\"compatible\":{},\"forced\":{},\"sequential\":{},",
                   jbool(rep.compatible && !rep.forced), jbool(rep.forced), jbool(rep.sequential));
  o += fmt::format("\"criteria\":{{\"new\":{},\"baseline\":{}}},", jstr(rep.criteria_new),
                   jstr(rep.criteria_base));
  o += "\"overridden\":[";
  bool first_override = true;
  for (const Difference& d : rep.differences) {
    if (!rep.forced || !d.fatal) continue;
    if (!first_override) o += ",";
    o += jstr(d.key);
    first_override = false;
  }
  o += "],";
  o += "\"differences\":[";
  for (std::size_t i = 0; i < rep.differences.size(); ++i) {
    const Difference& d = rep.differences[i];
    o += fmt::format("{}{{\"key\":{},\"new\":{},\"baseline\":{},\"fatal\":{},\"structural\":{}}}",
                     i ? "," : "", jstr(d.key), jstr(d.new_value), jstr(d.base_value),
                     jbool(d.fatal), jbool(d.structural));
  }
  o += "],";
  o += fmt::format("\"sweep_parameter\":{},",
                   rep.sweep_parameter.empty() ? "null" : jstr(rep.sweep_parameter));
  auto side = [](std::uint64_t k, std::uint64_t n, const stats::Interval& ci) {
    return fmt::format("{{\"k\":{},\"n\":{},\"p\":{},\"ci_low\":{},\"ci_high\":{}}}", k, n,
                       jnum(n ? double(k) / double(n) : kNotANumber), jnum(ci.low), jnum(ci.high));
  };
  o += "\"p_converged\":[";
  for (std::size_t i = 0; i < rep.proportions.size(); ++i) {
    const ProportionRow& r = rep.proportions[i];
    const double d = (r.n_new && r.n_base)
                         ? double(r.k_new) / double(r.n_new) - double(r.k_base) / double(r.n_base)
                         : kNotANumber;
    o += fmt::format(
        "{}{{\"sweep_index\":{},\"sweep_value\":{},\"new\":{},\"baseline\":{},"
        "\"difference\":{{\"estimate\":{},\"ci_low\":{},\"ci_high\":{}}}}}",
        i ? "," : "", r.sweep_index < 0 ? "null" : fmt::format("{}", r.sweep_index),
        r.sweep_index < 0 ? "null" : jnum(r.sweep_value), side(r.k_new, r.n_new, r.ci_new),
        side(r.k_base, r.n_base, r.ci_base), jnum(d), jnum(r.ci_diff.low), jnum(r.ci_diff.high));
  }
  o += "],\"tests\":[";
  for (std::size_t i = 0; i < rep.tests.size(); ++i) {
    const CompareTest& t = rep.tests[i];
    o += fmt::format(
        "{}{{\"test\":{},\"method\":{},\"sweep_index\":{},\"sweep_value\":{},\"statistic\":{},"
        "\"p_value\":{},\"p_adjusted\":{},\"tested\":{},\"significant\":{},\"detail\":{}{}}}",
        i ? "," : "", jstr(t.test), jstr(t.method),
        t.sweep_index < 0 ? "null" : fmt::format("{}", t.sweep_index),
        t.sweep_index < 0 ? "null" : jnum(t.sweep_value), jnum(t.statistic), jnum(t.p_value),
        jnum(t.p_adjusted), jbool(!std::isnan(t.p_value)), jbool(t.significant), jstr(t.detail),
        shifts_json(t));
  }
  const char* verdict = !rep.compatible       ? "incompatible"
                        : rep.significant_any ? "different"
                        : rep.forced          ? "no_difference_forced"
                                              : "compatible";
  o += fmt::format("],\"significant_any\":{},\"verdict\":{}}}", jbool(rep.significant_any),
                   jstr(verdict));
  return o + "\n";
}

// ---- check --------------------------------------------------------------------------------

namespace {

// The verdict of one bound on a metric in sweep row `s` (base: the row's n and k).
RequirementVerdict metric_verdict(const StudyData& data, const MetricBound& b, std::size_t s,
                                  const RequirementVerdict& base, double confidence) {
  const MetricColumn* column = find_column(data.metrics, b.metric);
  if (column == nullptr)
    throw std::invalid_argument(fmt::format(
        "requirement \"{}\": {} does not store the metric {} (a file of an older format, or a "
        "metric of the wheels of a plant without them)",
        b.text, data.path, b.metric));
  const double factor = *unit_factor(column->decl->dim, b.unit, orbit_period(data.config, s));
  RequirementVerdict v = base;
  v.requirement = "metric";
  v.metric = b.metric;
  v.text = b.text;
  v.units = b.unit;
  v.quantile_q = b.q;
  v.required = b.value;
  // In the bound's unit; an undefined value (NaN: t_settle of a run that never settled) is
  // the worst case, +inf, as in the exceedance count.
  std::vector<double> x = row_values(*column, data.sweep_index, s);
  for (double& e : x) e = std::isnan(e) ? kInfinity : e / factor;
  v.estimate = stats::quantile(x, b.q);
  if (data.sequential() && b.q < 1.0) {
    // Anytime-valid: the bound of the sequence; no p-value.
    const stats::SequentialQuantileBound sb =
        stats::sequential_quantile_bound(x, b.q, 1.0 - confidence);
    v.exceedances = static_cast<std::uint64_t>(
        std::count_if(x.begin(), x.end(), [&](double e) { return !(e <= b.value); }));
    v.any_allowed = sb.least <= x.size();
    v.allowed = v.any_allowed ? x.size() - sb.least : 0;
    v.p_value = kNotANumber;
    v.bound = sb.bound;
    v.pass = sb.bound <= b.value;
    return v;
  }
  const stats::ExceedanceTest t = stats::quantile_bound_test(x, b.q, b.value, confidence);
  v.exceedances = t.exceedances;
  v.allowed = t.allowed;
  v.any_allowed = t.any_allowed;
  v.p_value = t.p_value;
  v.pass = t.pass;
  v.bound = b.q >= 1.0 ? v.estimate
                       : (x.empty() ? kInfinity : stats::quantile_upper_bound(x, b.q, confidence));
  return v;
}

}  // namespace

CheckReport check_requirements(const StudyData& data, const RequirementsSpec& req) {
  CheckReport rep;
  rep.path = data.path;
  rep.stopping_rules = data.stopping_rules;
  rep.confidence = req.confidence;
  rep.has_requirements = req.any();
  if (data.config.sweep) rep.sweep_parameter = data.config.sweep->parameter_name();
  if (!rep.has_requirements) return rep;
  const std::vector<Row> rows = split_rows(data);
  const bool sweep = !data.sweep_values.empty();
  rep.pass_all = true;
  for (std::size_t s = 0; s < rows.size(); ++s) {
    const Row& r = rows[s];
    RequirementVerdict base;
    base.sweep_index = sweep ? static_cast<int>(s) : -1;
    base.sweep_value = sweep ? data.sweep_values[s] : kNotANumber;
    base.n = r.n();
    base.k = r.counts[0];
    if (req.p_converged_min) {
      // Pass when the one-sided exact lower bound is ≥ the requirement: if the true
      // P(converged) were below it, this would happen with probability ≤ 1 − confidence.
      RequirementVerdict v = base;
      v.requirement = "p_converged_min";
      v.required = *req.p_converged_min;
      v.estimate = v.n ? double(v.k) / double(v.n) : kNotANumber;
      v.bound = data.sequential()
                    ? stats::bernoulli_confidence_sequence(v.k, v.n, 1.0 - req.confidence).low
                    : stats::clopper_pearson_lower(v.k, v.n, req.confidence);
      v.pass = v.n > 0 && v.bound >= v.required;
      rep.verdicts.push_back(v);
      rep.pass_all = rep.pass_all && v.pass;
    }
    if (req.t_settle_max) {
      // A run that did not converge never settled: its t_settle counts as +inf, so the
      // requirement is on the settling time of all runs, not only of the converged ones.
      RequirementVerdict v = base;
      v.requirement = "t_settle_max";
      v.required = *req.t_settle_max;
      v.quantile_q = req.t_settle_quantile.value_or(0.95);
      v.estimate = stats::quantile(r.t_all, v.quantile_q);
      v.bound =
          data.sequential()
              ? stats::sequential_quantile_bound(r.t_all, v.quantile_q, 1.0 - req.confidence).bound
              : stats::quantile_upper_bound(r.t_all, v.quantile_q, req.confidence);
      v.pass = v.bound <= v.required;
      rep.verdicts.push_back(v);
      rep.pass_all = rep.pass_all && v.pass;
    }
    for (const MetricBound& b : req.metrics) {
      rep.verdicts.push_back(metric_verdict(data, b, s, base, req.confidence));
      rep.pass_all = rep.pass_all && rep.verdicts.back().pass;
    }
  }
  return rep;
}

namespace {

// The lines of one bound on a metric in `format_check`.
std::string format_metric_verdict(const RequirementVerdict& v, double confidence) {
  const auto value = [&](double x) {
    if (std::isnan(x)) return std::string("-");
    if (std::isinf(x)) return std::string("inf");
    return v.units.empty() ? fmt::format("{:.4g}", x) : fmt::format("{:.4g} {}", x, v.units);
  };
  const char* verdict = v.pass ? "PASS" : "FAIL";
  std::string out;
  if (v.quantile_q >= 1.0) {
    out = fmt::format(
        "    {}: sample max {} ({} of {} runs above; the maximum is decided without a "
        "confidence)  {}\n",
        v.text, value(v.estimate), v.exceedances, v.n, verdict);
  } else {
    out = fmt::format(
        "    {}: estimate {}, {:g}% upper bound {}; {} of {} runs above, at most {} may be  {}\n",
        v.text, value(v.estimate), 100.0 * confidence, value(v.bound), v.exceedances, v.n,
        v.any_allowed ? fmt::format("{}", v.allowed) : std::string("none"), verdict);
    if (!v.any_allowed && v.n > 0)
      out += fmt::format(
          "      (n = {} is too small: even no run above would not show quantile {} at {:g}%; "
          "that needs n >= {})\n",
          v.n, v.quantile_q, 100.0 * confidence, stats::plan_runs(v.quantile_q, confidence, 0));
  }
  if (v.metric == "t_settle") out += "      (runs that did not converge count as never settling)\n";
  return out;
}

}  // namespace

std::string format_check(const CheckReport& rep) {
  std::string out = fmt::format("basin check {}\n", rep.path);
  if (!rep.has_requirements) {
    return out + "  the study states no [requirements]; nothing to check.\n";
  }
  const std::string conf = fmt::format("{:g}%", rep.confidence * 100.0);
  if (rep.stopping_rules.empty())
    out += fmt::format("requirements verified with one-sided exact bounds at confidence {}:\n",
                       rep.confidence);
  else
    out += fmt::format(
        "requirements verified with anytime-valid confidence sequences at confidence {} (the "
        "study ran under --until {}, looked at after every block):\n",
        rep.confidence, rep.stopping_rules);
  int last_row = -2;
  for (const RequirementVerdict& v : rep.verdicts) {
    if (v.sweep_index != last_row && v.sweep_index >= 0) {
      out += fmt::format("  [{}]\n", row_label(rep.sweep_parameter, v.sweep_index, v.sweep_value));
    }
    last_row = v.sweep_index;
    const char* verdict = v.pass ? "PASS" : "FAIL";
    if (v.requirement == "metric") {
      out += format_metric_verdict(v, rep.confidence);
    } else if (v.requirement == "p_converged_min") {
      out += fmt::format(
          "    P(converged) >= {}: estimate {:.4f} ({}/{}), {} lower bound {:.4f}  {}\n",
          v.required, v.estimate, v.k, v.n, conf, v.bound, verdict);
      if (!v.pass && v.n > 0 && v.estimate >= v.required && v.required > 0.0 && v.required < 1.0) {
        // The estimate meets the requirement but n is too small to show it: say how many runs
        // would, if the failures stayed at their present number (`basin plan --failures`).
        const std::uint64_t failures = v.n - v.k;
        out += fmt::format(
            "      (the estimate meets it, the bound does not: {} runs with at most {} failures "
            "would show it; see `basin plan`)\n",
            stats::plan_runs(v.required, rep.confidence, failures), failures);
      }
    } else {
      auto seconds = [](double t) {
        return std::isfinite(t) ? fmt::format("{:.4g} s", t) : std::string("inf");
      };
      out += fmt::format("    t_settle quantile {} <= {} s: estimate {}, {} upper bound {}  {}\n",
                         v.quantile_q, v.required, seconds(v.estimate), conf, seconds(v.bound),
                         verdict);
      if (std::isinf(v.bound)) {
        out += fmt::format(
            "      (infinite: too few runs settled, or n = {} is too small to "
            "bound this quantile at this confidence)\n",
            v.n);
      }
    }
  }
  out += rep.pass_all ? "verdict: all requirements met.\n"
                      : "verdict: FAILED — at least one requirement is not demonstrated.\n";
  return out;
}

std::string check_json(const CheckReport& rep) {
  std::string o = fmt::format(
      "{{\"file\":{},\"has_requirements\":{},\"confidence\":{},\"sequential\":{},"
      "\"sweep_parameter\":{},\"verdicts\":[",
      jstr(rep.path), jbool(rep.has_requirements), jnum(rep.confidence),
      jbool(!rep.stopping_rules.empty()),
      rep.sweep_parameter.empty() ? "null" : jstr(rep.sweep_parameter));
  for (std::size_t i = 0; i < rep.verdicts.size(); ++i) {
    const RequirementVerdict& v = rep.verdicts[i];
    o += fmt::format(
        "{}{{\"requirement\":{},\"sweep_index\":{},\"sweep_value\":{},\"n\":{},\"converged\":{},"
        "\"required\":{},\"quantile\":{},\"estimate\":{},\"bound\":{},\"pass\":{}}}",
        i ? "," : "", jstr(v.requirement),
        v.sweep_index < 0 ? "null" : fmt::format("{}", v.sweep_index),
        v.sweep_index < 0 ? "null" : jnum(v.sweep_value), v.n, v.k, jnum(v.required),
        v.requirement != "p_converged_min" ? jnum(v.quantile_q) : "null", jnum(v.estimate),
        // null: no finite value (an estimate or bound of +inf, i.e. the quantile is not bounded).
        jnum(v.bound), jbool(v.pass));
    if (v.requirement == "metric") {
      o.pop_back();  // the object's closing brace: the bound's own fields follow
      o += fmt::format(
          ",\"metric\":{},\"text\":{},\"units\":{},\"statistic\":{},\"exceedances\":{},"
          "\"allowed\":{},\"p_value\":{}}}",
          jstr(v.metric), jstr(v.text), jstr(v.units), jstr(quantile_label(v.quantile_q)),
          v.exceedances, v.any_allowed ? fmt::format("{}", v.allowed) : std::string("null"),
          jnum(v.p_value));
    }
  }
  o += fmt::format("],\"pass\":{}}}\n", jbool(rep.pass_all));
  return o;
}

}  // namespace basin
