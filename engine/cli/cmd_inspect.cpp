// `basin inspect` and `basin replay`.
#include <fmt/core.h>
#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>
#include <utility>

#include "cli/commands.hpp"
#include "cli/estimate.hpp"
#include "cli/inspect.hpp"
#include "cli/options.hpp"
#include "cli/signals.hpp"
#include "compare/compare.hpp"
#include "compare/metric_data.hpp"
#include "io/config_reader.hpp"
#include "io/json.hpp"
#include "io/output_file.hpp"
#include "io/results_file.hpp"
#include "stats/distribution.hpp"
#include "stats/stats.hpp"
#include "study/runner.hpp"
#include "study/sample.hpp"
#include "study/trajectory.hpp"

namespace basin::cli {

namespace {

namespace fs = std::filesystem;

constexpr auto jnum = &json::number;
constexpr auto jstr = &json::string;

ResultsReader open_results(const std::string& path) {
  return open_results_file(path);  // a missing file is exit 2, an unreadable one exit 3
}

// Elements [first, first + n) of v as a JSON array; NaN and infinities become null
// (json::number).
std::string jvec(const std::vector<double>& v, std::size_t first, std::size_t n) {
  std::string s = "[";
  for (std::size_t i = 0; i < n; ++i) {
    if (i) s += ",";
    s += jnum(v[first + i]);
  }
  return s + "]";
}

std::string fmt_or_dash(double v, const char* spec = "{:.4g}") {
  return std::isfinite(v) ? fmt::format(fmt::runtime(spec), v) : std::string("-");
}

// The columns of one table, each checked to be present with `width` values per row (rows of
// the table = rows of its first column, `key`), so that a damaged file is an error naming the
// dataset instead of a read past the end of a short column.
struct TableView {
  const ResultsReader& r;
  std::string group;
  std::size_t rows = 0;
  TableView(const ResultsReader& reader, std::string g, const std::string& key)
      : r(reader), group(std::move(g)) {
    const auto shape = r.shape(need(key));
    rows = shape.empty() ? 0 : shape[0];
  }
  std::string need(const std::string& c) const {
    const std::string ds = group + "/" + c;
    if (!r.exists(ds))
      throw RuntimeFailure(fmt::format("{}: {} is missing; the file is damaged", r.path(), ds));
    return ds;
  }
  template <class V>
  V checked(V v, const std::string& c, std::size_t width) const {
    if (v.size() != rows * width)
      throw RuntimeFailure(
          fmt::format("{}: {}/{} has {} values, expected {} ({} rows x {}); the "
                      "file is damaged",
                      r.path(), group, c, v.size(), rows * width, rows, width));
    return v;
  }
  std::vector<double> f(const std::string& c, std::size_t width = 1) const {
    return checked(r.read_f64(need(c)), c, width);
  }
  std::vector<std::int64_t> i(const std::string& c, std::size_t width = 1) const {
    return checked(r.read_i64(need(c)), c, width);
  }
};

// /summary count_<name> of outcome code k. A file of an older format has no count of the codes
// that format cannot hold (outcome_count_of_format): they count 0 there; in any other file a
// missing count is damage.
std::int64_t outcome_count(const ResultsReader& r, int k) {
  const std::string key = std::string("count_") + outcome_name(k);
  if (k >= outcome_count_of_format(r.attr_int("/", "format_version")) &&
      !r.has_attr("/summary", key))
    return 0;
  return r.attr_int("/summary", key);
}

// The warnings `basin validate` gave for the study (root attribute `warnings`, results format
// 4); none in older files.
std::vector<std::string> stored_warnings(const ResultsReader& r) {
  std::vector<std::string> out;
  if (!r.has_attr("/", "warnings")) return out;
  const std::string text = r.attr_string("/", "warnings");
  std::size_t b = 0;
  while (b < text.size()) {
    const std::size_t e = std::min(text.find('\n', b), text.size());
    if (e > b) out.push_back(text.substr(b, e - b));
    b = e + 1;
  }
  return out;
}

// The file, its runs by outcome and the summary over all of them, with the stored warnings.
void print_summary_text(const ResultsReader& r) {
  fmt::print("file: {} ({}, format_version {}, engine {}, created {})\n", r.path(),
             r.complete() ? "complete" : "INCOMPLETE", r.attr_int("/", "format_version"),
             r.attr_string("/", "engine_version"), r.attr_string("/", "created_utc"));
  const std::string s = "/summary";
  const auto n = r.attr_int(s, "n");
  fmt::print("runs: {}  seed: {}\n\noutcomes:\n", n, r.attr_int("/", "seed"));
  for (int k = 0; k < kOutcomeCount; ++k) {
    const auto c = outcome_count(r, k);
    fmt::print("  {} {:<22}{:>10}  {:6.2f}%\n", k, outcome_name(k), c,
               n ? 100.0 * static_cast<double>(c) / static_cast<double>(n) : 0.0);
  }
  const double conf = r.attr_double(s, "confidence");
  // A sweep's rows differ in the swept parameter: the summary pools them (the rows are below).
  if (r.exists("/sweep"))
    fmt::print(
        "\npooled over all sweep rows (the outcomes above too; each row is in the sweep table):");
  fmt::print(
      "\nP(converged) = {:.5f}   {:.0f}% Wilson [{:.5f}, {:.5f}]   Clopper-Pearson [{:.5f}, "
      "{:.5f}]\n",
      r.attr_double(s, "p_converged"), 100 * conf, r.attr_double(s, "ci_low"),
      r.attr_double(s, "ci_high"), r.attr_double(s, "cp_low"), r.attr_double(s, "cp_high"));
  fmt::print("certified by the Lyapunov bound: {} of {} converged\n",
             r.attr_int(s, "count_certified"), r.attr_int(s, "count_converged"));
  fmt::print(
      "settle time [s]: p50 {}  p90 {}  p95 {}  p99 {}  max {}\n",
      fmt_or_dash(r.attr_double(s, "t_settle_p50")), fmt_or_dash(r.attr_double(s, "t_settle_p90")),
      fmt_or_dash(r.attr_double(s, "t_settle_p95")), fmt_or_dash(r.attr_double(s, "t_settle_p99")),
      fmt_or_dash(r.attr_double(s, "t_settle_max")));
  fmt::print("cost: {:.0f} RHS evaluations, {:.0f} steps per run (mean)\n",
             r.attr_double(s, "mean_n_rhs"), r.attr_double(s, "mean_n_steps"));
  for (const std::string& w : stored_warnings(r)) fmt::print("warning: {}\n", w);
}

// The /sweep table: one line per swept value.
void print_sweep_text(const ResultsReader& r) {
  TableView t{r, "/sweep", "values"};
  const auto v = t.f("values");
  const auto nn = t.i("n");
  const auto p = t.f("p_converged"), lo = t.f("ci_low"), hi = t.f("ci_high"),
             p50 = t.f("t_settle_p50");
  // Files of older formats have fewer outcome columns (outcome_count_of_format).
  const auto n_codes =
      static_cast<std::size_t>(outcome_count_of_format(r.attr_int("/", "format_version")));
  const auto counts = t.i("counts", n_codes);
  fmt::print("\nsweep over {}:\n  {:>10} {:>7} {:>9} {:>21} {:>9}  counts by outcome 0..{}\n",
             r.attr_string("/sweep", "parameter"), "value", "n", "P(conv)", "CI", "t50 [s]",
             n_codes - 1);
  for (std::size_t k = 0; k < v.size(); ++k) {
    std::string cs;
    for (std::size_t o = 0; o < n_codes; ++o) cs += fmt::format("{:>7}", counts[k * n_codes + o]);
    fmt::print("  {:>10.4g} {:>7} {:>9.4f}   [{:.4f}, {:.4f}] {:>9}  {}\n", v[k], nn[k], p[k],
               lo[k], hi[k], fmt_or_dash(p50[k]), cs);
  }
}

// The /equilibria table: the relative equilibria of the nominal design of each sweep row.
void print_equilibria_text(const ResultsReader& r) {
  TableView t{r, "/equilibria", "U"};
  const auto a = t.f("alpha", 3), b = t.f("beta", 3), U = t.f("U");
  const auto mi = t.i("morse_index"), nu = t.i("n_unstable"), tg = t.i("is_target"),
             sw = t.i("sweep_index");
  fmt::print("\nrelative equilibria of the nominal configuration{}:\n",
             r.exists("/sweep") ? "s (per sweep row)" : "");
  fmt::print("  {:>3} {:>5} {:>26} {:>26} {:>10} {:>6} {:>9}\n", "#", "sweep", "alpha", "beta",
             "U [J]", "index", "unstable");
  for (std::size_t k = 0; k < U.size(); ++k)
    fmt::print(
        "  {:>3} {:>5} [{:7.4f},{:7.4f},{:7.4f}] [{:7.4f},{:7.4f},{:7.4f}] {:>10.4f} {:>6} "
        "{:>9}{}\n",
        k, sw[k], a[3 * k], a[3 * k + 1], a[3 * k + 2], b[3 * k], b[3 * k + 1], b[3 * k + 2], U[k],
        mi[k], nu[k], tg[k] ? "  target" : "");
  if (r.has_attr("/equilibria", "morse_ok") && r.attr_int("/equilibria", "morse_ok") == 0)
    fmt::print("  WARNING: Morse inequalities fail: {}\n",
               r.attr_string("/equilibria", "morse_message"));
}

// The /forced_orbit table: the forced periodic orbit of each sweep row's nominal design.
void print_forced_orbit_text(const ResultsReader& r) {
  TableView t{r, "/forced_orbit", "period"};
  const auto sw = t.i("sweep_index"), ok = t.i("converged"), st = t.i("stable");
  const auto T = t.f("period"), en = t.f("err_n_max"), em = t.f("err_m_max"),
             mu = t.f("multiplier_max");
  fmt::print("\nforced periodic orbit of the nominal design{} (the target's reference motion):\n",
             r.exists("/sweep") ? "s (per sweep row)" : "");
  fmt::print("  {:>5} {:>12} {:>14} {:>14} {:>14}\n", "sweep", "period [s]", "err_n max [deg]",
             "err_m max [deg]", "|multiplier|");
  for (std::size_t k = 0; k < T.size(); ++k) {
    if (!ok[k]) {
      fmt::print("  {:>5} {:>12.6g}  not found\n", sw[k], T[k]);
      continue;
    }
    fmt::print("  {:>5} {:>12.6g} {:>14.6g} {:>14.6g} {:>14.6f}  {}\n", sw[k], T[k],
               en[k] * kDegPerRad, em[k] * kDegPerRad, mu[k], st[k] ? "stable" : "UNSTABLE");
  }
}

// The /attractors table: where the runs came to rest.
void print_attractors_text(const ResultsReader& r) {
  TableView t{r, "/attractors", "count"};
  const auto a = t.f("alpha", 3), b = t.f("beta", 3), fr = t.f("fraction"), lo = t.f("ci_low"),
             hi = t.f("ci_high");
  const auto c = t.i("count"), eq = t.i("equilibrium"), tg = t.i("is_target"),
             sw = t.i("sweep_index"), oc = t.i("outcome");
  const auto label = [&](std::size_t k) {
    if (tg[k]) return "  target";
    if (k < oc.size() && oc[k] == static_cast<std::int64_t>(Outcome::settled_off_target))
      return "  off target";
    if (k < oc.size() && oc[k] == static_cast<std::int64_t>(Outcome::settled_on_forced_orbit))
      return "  forced orbit";
    return "  SPURIOUS";
  };
  const bool target_frame =
      r.has_attr("/attractors", "frame") && r.attr_string("/attractors", "frame") == "target";
  fmt::print(
      "\nattractors (where runs came to rest{}):\n  {:>5} {:>26} {:>26} {:>8} {:>9} {:>19} "
      "{:>5}\n",
      target_frame ? "; alpha, beta in each run's target axes (n, m, n x m)" : "", "sweep", "alpha",
      "beta", "count", "fraction", "CI", "eq#");
  for (std::size_t k = 0; k < c.size(); ++k)
    fmt::print(
        "  {:>5} [{:7.4f},{:7.4f},{:7.4f}] [{:7.4f},{:7.4f},{:7.4f}] {:>8} {:>9.5f} "
        "[{:.5f},{:.5f}] {:>5}{}\n",
        sw[k], a[3 * k], a[3 * k + 1], a[3 * k + 2], b[3 * k], b[3 * k + 1], b[3 * k + 2], c[k],
        fr[k], lo[k], hi[k], eq[k], label(k));
}

// The /trajectories group: the time series the study kept ([output] trajectories).
void print_trajectories_text(const ResultsReader& r) {
  const std::vector<std::int64_t> rows = r.read_i64("/trajectories/rows");
  fmt::print("\nkept trajectories (/trajectories, select \"{}\": {} of {} matching runs{}):\n",
             r.attr_string("/trajectories", "select"), r.attr_int("/trajectories", "kept"),
             r.attr_int("/trajectories", "matched"),
             r.has_attr("/trajectories", "dt")
                 ? fmt::format(", every {:g} s", r.attr_double("/trajectories", "dt"))
                 : std::string(", at the accepted steps"));
  fmt::print("  {:>8} {:>8} {:>5} {:>24} {:>8} {:>12}\n", "row", "sample", "sweep", "outcome",
             "points", "t_end [s]");
  for (const std::int64_t row : rows) {
    const std::string g = fmt::format("/trajectories/row_{}", row);
    const std::vector<std::size_t> n = r.shape(g + "/t");
    const double t_end = n.empty() || n[0] == 0 ? kNaN : r.read_rows_f64(g + "/t", n[0] - 1, 1)[0];
    fmt::print("  {:>8} {:>8} {:>5} {:>24} {:>8} {:>12.6g}\n", row, r.attr_int(g, "index"),
               r.attr_int(g, "sweep_index"), r.attr_string(g, "outcome"), r.attr_int(g, "points"),
               t_end);
  }
}

// The metric distributions of every sweep row (one row without a sweep): the metrics the
// file stores, each summarised over the row's runs at the summary's confidence.
struct MetricRows {
  double confidence = 0.95;
  std::vector<MetricColumn> columns;
  std::vector<double> values;  // the swept value per row; empty without a sweep
  std::string parameter;       // the swept key; "" without a sweep
  std::vector<std::vector<stats::MetricSummary>> rows;  // [row][column]
};

MetricRows metric_rows(const ResultsReader& r) {
  MetricRows m;
  m.confidence = r.attr_double("/summary", "confidence");
  const std::size_t n = r.n_rows();
  try {
    m.columns = read_metric_columns(r, n);
  } catch (const std::runtime_error& e) {
    throw RuntimeFailure(e.what());
  }
  std::vector<std::int64_t> sweep(n, 0);
  if (r.exists("/sweep")) {
    m.values = r.read_f64("/sweep/values");
    m.parameter = r.attr_string("/sweep", "parameter");
    sweep = r.read_i64("/samples/sweep_index");
    for (std::size_t i = 0; i < n; ++i)
      if (sweep[i] < 0 || static_cast<std::size_t>(sweep[i]) >= m.values.size())
        throw RuntimeFailure(fmt::format(
            "{}: /samples/sweep_index[{}] = {} is not a row of /sweep; the file is damaged",
            r.path(), i, sweep[i]));
  }
  const std::size_t rows = std::max<std::size_t>(1, m.values.size());
  m.rows.resize(rows);
  for (std::size_t k = 0; k < rows; ++k)
    for (const MetricColumn& c : m.columns)
      m.rows[k].push_back(stats::summarize(row_values(c, sweep, k), m.confidence));
  return m;
}

// "0.0123 [0.0119, 0.0127]" in the display unit; an end the sample cannot bound is "-".
std::string quantile_text(const stats::QuantileCI& q, double scale) {
  const auto v = [&](double x, bool ok) { return ok ? fmt::format("{:.4g}", x * scale) : "-"; };
  return fmt::format("{} [{}, {}]", v(q.estimate, std::isfinite(q.estimate)),
                     v(q.low, q.low_bounded), v(q.high, q.high_bounded));
}

void print_metric_row_text(const MetricRows& m, std::size_t k) {
  for (std::size_t c = 0; c < m.columns.size(); ++c) {
    const MetricDecl& d = *m.columns[c].decl;
    const stats::MetricSummary& s = m.rows[k][c];
    const double scale = display_scale(d.dim);
    const std::string n =
        s.n_undefined ? fmt::format("{}/{}", s.n, s.n + s.n_undefined) : fmt::format("{}", s.n);
    std::string line = fmt::format("  {:<22} {:<6} {:>11} {:>10}", d.name, display_unit(d.dim), n,
                                   fmt_or_dash(s.mean * scale));
    for (const stats::QuantileCI& q : s.quantiles)
      line += fmt::format("  {:<28}", quantile_text(q, scale));
    fmt::print("{}{:>10}\n", line, fmt_or_dash(s.max * scale));
  }
}

// The table of every metric's distribution, per sweep row.
void print_metrics_text(const ResultsReader& r) {
  const MetricRows m = metric_rows(r);
  if (m.columns.empty()) return;
  const int pct = static_cast<int>(std::lround(100 * m.confidence));
  fmt::print(
      "\nmetrics per run (quantiles with their {}% order-statistic intervals, - where the runs "
      "are too few to bound that end; angles in deg, rates in deg/s; n: the runs it is defined "
      "for, t_settle the converged ones):\n",
      pct);
  std::string head = fmt::format("  {:<22} {:<6} {:>11} {:>10}", "metric", "unit", "n", "mean");
  for (double p : stats::kReportedQuantiles) head += fmt::format("  {:<28}", quantile_label(p));
  fmt::print("{}{:>10}\n", head, "max");
  for (std::size_t k = 0; k < m.rows.size(); ++k) {
    if (!m.values.empty())
      fmt::print("  [{}]\n", row_label(m.parameter, static_cast<int>(k), m.values[k]));
    print_metric_row_text(m, k);
  }
  fmt::print("  (a two-sided {}% interval of p99.73 needs n >= {} runs, of p99 n >= {})\n", pct,
             stats::min_n_two_sided(0.9973, m.confidence),
             stats::min_n_two_sided(0.99, m.confidence));
}

void inspect_text(const ResultsReader& r, bool metrics) {
  print_summary_text(r);
  if (metrics)
    print_metrics_text(r);
  else
    fmt::print(
        "\nper-run metric distributions (pointing, torque, saturation, settle time): "
        "basin inspect {}\n",
        r.path());
  if (r.exists("/sweep")) print_sweep_text(r);
  if (r.exists("/equilibria")) print_equilibria_text(r);
  if (r.exists("/forced_orbit")) print_forced_orbit_text(r);
  if (r.exists("/attractors")) print_attractors_text(r);
  if (r.exists("/trajectories")) print_trajectories_text(r);
}

// The version of the JSON of `inspect --json` (docs/JSON.md): 2 added schema_version, study,
// overrides, the per-row settle-time quantiles, and moved a sweep's pooled summary under
// "pooled". (The JSON before it, without the field, is version 1.)
constexpr int kInspectSchemaVersion = 2;

// The quantiles of the summary (/summary t_settle_p50 ... t_settle_max).
constexpr std::array<std::pair<const char*, double>, 5> kSettleQuantiles{{{"t_settle_p50", 0.5},
                                                                          {"t_settle_p90", 0.9},
                                                                          {"t_settle_p95", 0.95},
                                                                          {"t_settle_p99", 0.99},
                                                                          {"t_settle_max", 1.0}}};

// The study's name from the stored config; null when it no longer parses (a file of an older
// engine whose config this one refuses).
std::string study_name_json(const ResultsReader& r) {
  try {
    return jstr(parse_study_config(r.attr_string("/", "config"), r.path() + ":config").name);
  } catch (const std::exception&) {
    return "null";
  }
}

// Settle-time quantiles of the converged runs of each sweep row, from /samples (t_settle is
// NaN unless converged, and stats::quantile ignores NaN, as the summary's do).
std::vector<std::vector<double>> settle_quantiles_per_row(const ResultsReader& r,
                                                          std::size_t rows) {
  const std::vector<double> t = r.read_f64("/samples/t_settle");
  const std::vector<std::int64_t> s = r.read_i64("/samples/sweep_index");
  if (t.size() != s.size())
    throw RuntimeFailure(
        fmt::format("{}: /samples/t_settle and /samples/sweep_index differ in "
                    "length; the file is damaged",
                    r.path()));
  std::vector<std::vector<double>> by_row(rows);
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (s[i] < 0 || static_cast<std::size_t>(s[i]) >= rows)
      throw RuntimeFailure(
          fmt::format("{}: /samples/sweep_index[{}] = {} is not a row of "
                      "/sweep; the file is damaged",
                      r.path(), i, s[i]));
    by_row[static_cast<std::size_t>(s[i])].push_back(t[i]);
  }
  std::vector<std::vector<double>> out(rows);
  for (std::size_t k = 0; k < rows; ++k)
    for (const auto& [name, q] : kSettleQuantiles) out[k].push_back(stats::quantile(by_row[k], q));
  return out;
}

// The file's and the study's fields of `inspect --json`, schema_version to warnings.
std::string file_json(const ResultsReader& r) {
  std::string o = fmt::format("\"schema_version\":{}", kInspectSchemaVersion);
  o += ",\"file\":" + jstr(r.path());
  o += ",\"study\":" + study_name_json(r);
  o += ",\"complete\":" + std::string(r.complete() ? "true" : "false");
  o += fmt::format(",\"format_version\":{}", r.attr_int("/", "format_version"));
  o += ",\"engine_version\":" + jstr(r.attr_string("/", "engine_version"));
  o += ",\"overrides\":";
  o += r.has_attr("/", "overrides") ? jstr(r.attr_string("/", "overrides")) : std::string("null");
  o += fmt::format(",\"seed\":{},\"n_samples\":{}", r.attr_int("/", "seed"),
                   r.attr_int("/", "n_samples"));
  std::string ws;
  for (const std::string& w : stored_warnings(r)) ws += (ws.empty() ? "" : ",") + jstr(w);
  o += ",\"warnings\":[" + ws + "]";
  return o;
}

// The /summary fields: the counts by outcome, P(converged) with its intervals, the settle-time
// quantiles and the cost per run.
std::string summary_json(const ResultsReader& r) {
  const std::string s = "/summary";
  std::string sum = "\"counts\":{";
  for (int k = 0; k < kOutcomeCount; ++k)
    sum += fmt::format("{}\"{}\":{}", k ? "," : "", outcome_name(k), outcome_count(r, k));
  sum += "}";
  for (const char* key : {"p_converged", "ci_low", "ci_high", "cp_low", "cp_high", "confidence",
                          "t_settle_p50", "t_settle_p90", "t_settle_p95", "t_settle_p99",
                          "t_settle_max", "mean_n_rhs", "mean_n_steps"})
    sum += fmt::format(",\"{}\":{}", key, jnum(r.attr_double(s, key)));
  sum += ",\"ci_method\":" + jstr(r.attr_string(s, "ci_method"));
  sum += fmt::format(",\"count_certified\":{}", r.attr_int(s, "count_certified"));
  return sum;
}

// `,"sweep":{...}`: the /sweep table, a row per swept value with its settle-time quantiles.
std::string sweep_json(const ResultsReader& r) {
  std::string o;
  TableView t{r, "/sweep", "values"};
  const auto v = t.f("values"), p = t.f("p_converged"), lo = t.f("ci_low"), hi = t.f("ci_high");
  // Files of older formats have fewer outcome columns: the JSON always has all of them.
  const auto n_codes =
      static_cast<std::size_t>(outcome_count_of_format(r.attr_int("/", "format_version")));
  const auto n = t.i("n"), counts = t.i("counts", n_codes);
  const auto quantiles = settle_quantiles_per_row(r, v.size());
  o += ",\"sweep\":{\"parameter\":" + jstr(r.attr_string("/sweep", "parameter")) + ",\"rows\":[";
  for (std::size_t k = 0; k < v.size(); ++k) {
    std::string cs;
    for (std::size_t q = 0; q < static_cast<std::size_t>(kOutcomeCount); ++q)
      cs += fmt::format("{}{}", q ? "," : "", q < n_codes ? counts[k * n_codes + q] : 0);
    std::string qs;
    for (std::size_t q = 0; q < kSettleQuantiles.size(); ++q)
      qs += fmt::format(",\"{}\":{}", kSettleQuantiles[q].first, jnum(quantiles[k][q]));
    o += fmt::format(
        "{}{{\"sweep_index\":{},\"value\":{},\"n\":{},\"counts\":[{}],\"p_converged\":{},"
        "\"ci_low\":{},\"ci_high\":{}{}}}",
        k ? "," : "", k, jnum(v[k]), n[k], cs, jnum(p[k]), jnum(lo[k]), jnum(hi[k]), qs);
  }
  o += "]}";
  return o;
}

// `,"equilibria":[...]`: the /equilibria table.
std::string equilibria_json(const ResultsReader& r) {
  std::string o;
  TableView t{r, "/equilibria", "U"};
  const auto a = t.f("alpha", 3), b = t.f("beta", 3), U = t.f("U");
  const auto mi = t.i("morse_index"), nu = t.i("n_unstable"), tg = t.i("is_target"),
             sw = t.i("sweep_index");
  o += ",\"equilibria\":[";
  for (std::size_t k = 0; k < U.size(); ++k)
    o += fmt::format(
        "{}{{\"sweep_index\":{},\"alpha\":{},\"beta\":{},\"U\":{},\"morse_index\":{},\"n_"
        "unstable\":{},\"is_target\":{}}}",
        k ? "," : "", sw[k], jvec(a, 3 * k, 3), jvec(b, 3 * k, 3), jnum(U[k]), mi[k], nu[k],
        tg[k] ? "true" : "false");
  o += "]";
  return o;
}

// `,"forced_orbit":[...]`: the /forced_orbit table.
std::string forced_orbit_json(const ResultsReader& r) {
  std::string o;
  TableView t{r, "/forced_orbit", "period"};
  const auto sw = t.i("sweep_index"), ok = t.i("converged"), st = t.i("stable");
  const auto T = t.f("period"), en = t.f("err_n_max"), em = t.f("err_m_max"),
             mu = t.f("multiplier_max");
  o += ",\"forced_orbit\":[";
  for (std::size_t k = 0; k < T.size(); ++k)
    o += fmt::format(
        "{}{{\"sweep_index\":{},\"period\":{},\"converged\":{},\"err_n_max_deg\":{},"
        "\"err_m_max_deg\":{},\"multiplier_max\":{},\"stable\":{}}}",
        k ? "," : "", sw[k], jnum(T[k]), ok[k] ? "true" : "false", jnum(en[k] * kDegPerRad),
        jnum(em[k] * kDegPerRad), jnum(mu[k]), st[k] ? "true" : "false");
  o += "]";
  return o;
}

// `,"attractors":[...]`: the /attractors table, with its frame when it has one.
std::string attractors_json(const ResultsReader& r) {
  std::string o;
  TableView t{r, "/attractors", "count"};
  const auto a = t.f("alpha", 3), b = t.f("beta", 3), fr = t.f("fraction"), lo = t.f("ci_low"),
             hi = t.f("ci_high");
  const auto c = t.i("count"), eq = t.i("equilibrium"), tg = t.i("is_target"),
             sw = t.i("sweep_index");
  o += ",\"attractors\":[";
  for (std::size_t k = 0; k < c.size(); ++k)
    o += fmt::format(
        "{}{{\"sweep_index\":{},\"alpha\":{},\"beta\":{},\"count\":{},\"fraction\":{},\"ci_low\":"
        "{},\"ci_high\":{},\"equilibrium\":{},\"is_target\":{}}}",
        k ? "," : "", sw[k], jvec(a, 3 * k, 3), jvec(b, 3 * k, 3), c[k], jnum(fr[k]), jnum(lo[k]),
        jnum(hi[k]), eq[k], tg[k] ? "true" : "false");
  o += "]";
  // A sampled control.target: alpha, beta are in each run's target axes (n, m, n x m).
  if (r.has_attr("/attractors", "frame"))
    o += ",\"attractors_frame\":" + json::string(r.attr_string("/attractors", "frame"));
  return o;
}

// `,"metrics":{...}`: every metric's distribution per sweep row (docs/JSON.md).
std::string metrics_json(const ResultsReader& r) {
  const MetricRows m = metric_rows(r);
  std::string o = fmt::format(",\"metrics\":{{\"confidence\":{},\"interval\":{},\"rows\":[",
                              jnum(m.confidence), jstr("order_statistic"));
  for (std::size_t k = 0; k < m.rows.size(); ++k) {
    const bool sweep = !m.values.empty();
    o += fmt::format("{}{{\"sweep_index\":{},\"sweep_value\":{},\"metrics\":[", k ? "," : "",
                     sweep ? fmt::format("{}", k) : "null", sweep ? jnum(m.values[k]) : "null");
    for (std::size_t c = 0; c < m.columns.size(); ++c) {
      const MetricDecl& d = *m.columns[c].decl;
      const stats::MetricSummary& s = m.rows[k][c];
      o += fmt::format(
          "{}{{\"name\":{},\"units\":{},\"over\":{},\"n\":{},\"n_undefined\":{},\"mean\":{},"
          "\"max\":{}",
          c ? "," : "", jstr(d.name), jstr(si_unit(d.dim)),
          jstr(d.converged_only ? "converged runs" : "all runs"), s.n, s.n_undefined, jnum(s.mean),
          jnum(s.max));
      for (const stats::QuantileCI& q : s.quantiles)
        o +=
            fmt::format(",\"{}\":{{\"estimate\":{},\"ci_low\":{},\"ci_high\":{}}}",
                        quantile_label(q.p), jnum(q.estimate), q.low_bounded ? jnum(q.low) : "null",
                        q.high_bounded ? jnum(q.high) : "null");
      o += "}";
    }
    o += "]}";
  }
  return o + "]}";
}

void inspect_json(const ResultsReader& r) {
  const bool sweep = r.exists("/sweep");
  std::string o = "{" + file_json(r);
  // The summary over all runs. With a sweep it pools rows that differ in the swept parameter,
  // so it is given under "pooled" only, never as the study's P(converged).
  const std::string sum = summary_json(r);
  if (sweep)
    o += ",\"pooled\":{\"over\":\"all sweep rows\"," + sum + "}";
  else
    o += "," + sum;
  if (sweep) o += sweep_json(r);
  o += metrics_json(r);
  if (r.exists("/equilibria")) o += equilibria_json(r);
  if (r.exists("/forced_orbit")) o += forced_orbit_json(r);
  if (r.exists("/attractors")) o += attractors_json(r);
  o += "}\n";
  fmt::print("{}", o);
}

// A row index as the user typed it: decimal digits only (no sign), within 64 bits.
std::uint64_t parse_row_index(const std::string& text) {
  std::uint64_t v = 0;
  const char* b = text.data();
  const char* e = b + text.size();
  const auto [p, ec] = std::from_chars(b, e, v);
  if (text.empty() || text[0] == '-' || text[0] == '+' || ec != std::errc() || p != e)
    throw UsageError(fmt::format("index '{}' is not a row number (0, 1, 2, ...)", text));
  return v;
}

bool same_double(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0;
}

// Compares every stored field of two records bit for bit; returns the names that differ.
std::vector<std::string> record_differences(const RunRecord& a, const RunRecord& b, bool gyrostat,
                                            const std::vector<SampleField>& perturbation,
                                            bool target) {
  std::vector<std::string> diff;
  std::vector<SampleField> fields = sample_fields();
  fields.insert(fields.end(), perturbation.begin(), perturbation.end());
  for (const SampleField& f : fields) {
    if (std::string(f.group) != "samples") continue;
    // sweep_index is compared in any study (0 in both without a sweep).
    if (!field_stored(f, gyrostat, /*sweep=*/true, target)) continue;
    const auto* pa = reinterpret_cast<const unsigned char*>(&a) + f.offset;
    const auto* pb = reinterpret_cast<const unsigned char*>(&b) + f.offset;
    bool same = true;
    for (std::size_t k = 0; k < f.width && same; ++k) {
      if (f.mem == SampleField::MemType::f64) {
        double x, y;
        std::memcpy(&x, pa + k * sizeof(double), sizeof x);
        std::memcpy(&y, pb + k * sizeof(double), sizeof y);
        same = same_double(x, y);
      } else {
        const std::size_t w = f.mem == SampleField::MemType::i32 ? 4 : 8;
        same = std::memcmp(pa + k * w, pb + k * w, w) == 0;
      }
    }
    if (!same) diff.emplace_back(f.name);
  }
  return diff;
}

}  // namespace

void print_inspect(const std::string& path, bool json, bool metrics) {
  const ResultsReader r = open_results(path);
  if (r.exists("/part") && !r.exists("/summary"))  // a part file of `basin run --shard`
    throw UsageError(fmt::format(
        "{}: is part {} of a sharded study and has no tables; join the parts with `basin merge "
        "OUT.h5 PART.h5...` and inspect OUT.h5 (docs/CLUSTER.md)",
        path, r.has_attr("/part", "shard") ? r.attr_string("/part", "shard") : "?"));
  try {
    if (json)
      inspect_json(r);
    else
      inspect_text(r, metrics);
  } catch (const RuntimeFailure&) {
    throw;
  } catch (const std::exception& e) {
    throw RuntimeFailure(fmt::format("{}: cannot read the summary: {}", path, e.what()));
  }
}

void add_inspect_command(CLI::App& app, int& exit_code) {
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "inspect",
      "Summarise a results file: outcome counts, P(converged) with CI, settle-time "
      "quantiles, equilibria, attractors, sweep.");
  cmd->add_option("file", *path, "results file (HDF5)")->required();
  cmd->add_flag("--json", *json, "stable JSON on stdout (docs/JSON.md, schema_version 2)");
  cmd->callback([path, json, &exit_code] {
    print_inspect(*path, *json);
    exit_code = 0;
  });
}

// The trajectory CSV of `replay`, written through its OutputFile (io/output_file.hpp) in
// blocks of 1 MiB: every write and the final sync are checked, so a full disk is an error and
// never a short file under the output's name.
class CsvOut {
 public:
  explicit CsvOut(OutputFile& out) : out_(out) { out_.open(); }
  void write(const std::string& s) {
    buf_ += s;
    if (buf_.size() >= (1u << 20)) flush();
  }
  void commit() {
    flush();
    out_.commit();
  }

 private:
  void flush() {
    out_.write(buf_);
    buf_.clear();
  }
  OutputFile& out_;
  std::string buf_;
};

void add_replay_command(CLI::App& app, int& exit_code) {
  struct Args {
    std::string file, trajectory, row;
    bool overwrite = false, estimate = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "replay",
      "Re-run one stored sample, check that it reproduces its record bit for bit "
      "(exit 1 if not), and optionally write its trajectory as CSV.");
  cmd->add_option("file", args->file, "results file (HDF5)")->required();
  // Read as text and parsed here: a negative or malformed index is a clear usage error, not
  // a number wrapped around to 2^64 - 1.
  cmd->add_option("index", args->row, "row of /samples")->required();
  cmd->add_option("--trajectory", args->trajectory,
                  "write t, omega_rel, alpha, beta, H, V, errors, the applied torque and the "
                  "measured rate and attitude as CSV (a new file)")
      ->check(not_empty());
  cmd->add_flag("--overwrite", args->overwrite, "let --trajectory replace an existing file");
  cmd->add_flag("--estimate", args->estimate,
                "FILE is a basin estimate -o file and INDEX a row of /estimate/failures")
      ->excludes("--trajectory");
  cmd->callback([args, &exit_code] {
    const std::uint64_t row = parse_row_index(args->row);
    if (args->estimate) {
      exit_code = replay_estimate_row(args->file, row);
      return;
    }
    // The trajectory's file is claimed before the run (io/output_file.hpp).
    OutputFile trajectory;
    if (!args->trajectory.empty())
      trajectory = claim_output_file(args->trajectory, "trajectory", "--trajectory",
                                     args->overwrite, {args->file});
    const ResultsReader r = open_results(args->file);
    if (row >= r.n_rows())
      throw UsageError(fmt::format("{}: index {} out of range: the file has {} rows", args->file,
                                   row, r.n_rows()));
    StudyConfig cfg = parse_study_config(r.attr_string("/", "config"), args->file + ":config");
    if (!cfg.cases_file.empty()) attach_stored_cases(r, cfg);
    const std::vector<SampleField> pfields = perturbation_fields(cfg);
    try {
      r.check_sample_fields(cfg.gyrostat, cfg.sweep.has_value(), pfields, sampled_target(cfg));
    } catch (const std::exception& e) {
      throw RuntimeFailure(e.what());
    }
    const RunRecord stored = r.read_record(row, pfields);
    if (stored.sweep_index < 0 || static_cast<std::size_t>(stored.sweep_index) >= sweep_count(cfg))
      throw RuntimeFailure(fmt::format(
          "{}: row {} has sweep_index {}, but the study has {} sweep rows; the file is damaged",
          args->file, row, stored.sweep_index, sweep_count(cfg)));
    const std::size_t s = static_cast<std::size_t>(stored.sweep_index);
    const StudyConfig row_cfg = config_for_sweep(cfg, s);
    std::unique_ptr<CsvOut> csv;
    TrajectorySink sink;
    if (trajectory.claimed()) {
      csv = std::make_unique<CsvOut>(trajectory);
      csv->write(
          "t,omega_rel_x,omega_rel_y,omega_rel_z,alpha_x,alpha_y,alpha_z,beta_x,beta_y,beta_z,"
          "H_x,H_y,H_z,nu,V,err_n,err_m,torque_x,torque_y,torque_z,omega_rel_meas_x,"
          "omega_rel_meas_y,omega_rel_meas_z,alpha_meas_x,alpha_meas_y,alpha_meas_z,beta_meas_x,"
          "beta_meas_y,beta_meas_z\n");
      sink = [&](const TrajectoryPoint& p) {
        std::string line = fmt::format("{:.17g}", p.t);
        for (std::size_t i = 0; i < kNuIndex; ++i) line += fmt::format(",{:.17g}", p.x[i]);
        line += fmt::format(",{:.17g},{:.17g},{:.17g},{:.17g}", p.nu, p.V, p.err_n, p.err_m);
        for (const Vec3* v : {&p.torque, &p.omega_rel_meas, &p.alpha_meas, &p.beta_meas})
          line += fmt::format(",{:.17g},{:.17g},{:.17g}", (*v)[0], (*v)[1], (*v)[2]);
        csv->write(line + "\n");
      };
    }
    bool interrupted = false;
    const RunRecord again =
        run_sample_trajectory(row_cfg, s, stored.index, sink, &stop_flag(), &interrupted);
    if (interrupted) throw Interrupted("the replay stopped");
    if (csv) csv->commit();
    const auto diff = record_differences(stored, again, cfg.gyrostat, pfields, sampled_target(cfg));
    fmt::print("row {}: sample {} of sweep row {}: {} (t_settle {} s, {} steps)\n", row,
               stored.index, s, outcome_name(again.out.outcome),
               fmt_or_dash(again.out.t_settle, "{:.6g}"), again.out.n_steps);
    if (diff.empty()) {
      fmt::print("reproduced: every stored field is bit-identical\n");
      exit_code = 0;
    } else {
      std::string names;
      for (const auto& d : diff) names += " " + d;
      fmt::print(
          stderr,
          "basin: replay of row {} did NOT reproduce the stored record; differing fields:{}\n", row,
          names);
      exit_code = 1;
    }
  });
}

}  // namespace basin::cli
