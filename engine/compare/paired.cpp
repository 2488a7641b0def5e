// `basin compare --paired`. See paired.hpp for the contracts and docs/STATISTICS.md ("Paired
// comparison") for the decisions.
#include "compare/paired.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "io/config_fields.hpp"
#include "io/json.hpp"
#include "io/results_file.hpp"
#include "stats/distribution.hpp"

namespace basin {
namespace {

constexpr auto jnum = &json::number;
constexpr auto jstr = &json::string;
constexpr double kNotANumber = std::numeric_limits<double>::quiet_NaN();

const char* jbool(bool b) {
  return b ? "true" : "false";
}

std::vector<double> without_nan(const std::vector<double>& v) {
  std::vector<double> out;
  out.reserve(v.size());
  for (double x : v)
    if (!std::isnan(x)) out.push_back(x);
  return out;
}

// ---- Hodges–Lehmann: order statistics of the Walsh sums without forming them ---------------

// A bijection from the non-NaN doubles onto an interval of integers that preserves order.
std::uint64_t order_key(double x) {
  const auto u = std::bit_cast<std::uint64_t>(x);
  return (u >> 63) ? ~u : u | (std::uint64_t{1} << 63);
}

double from_order_key(std::uint64_t k) {
  return std::bit_cast<double>((k >> 63) ? k & ~(std::uint64_t{1} << 63) : ~k);
}

// #{i ≤ j : fl(d_i + d_j) ≤ x} for sorted d, in O(n): for each i, the largest j with
// d_i + d_j ≤ x only moves down as i moves up (rounding is monotone).
std::uint64_t walsh_sums_at_most(const std::vector<double>& d, double x) {
  std::uint64_t count = 0;
  std::size_t j = d.size();
  for (std::size_t i = 0; i < d.size(); ++i) {
    while (j > i && d[i] + d[j - 1] > x) --j;
    if (j <= i) break;
    count += j - i;
  }
  return count;
}

// The k-th smallest (1-based) Walsh sum fl(d_i + d_j), i ≤ j, of sorted d: bisection over the
// ordered doubles keeps count(lo) < k ≤ count(hi) and ends on adjacent doubles, so hi is the
// smallest double with k sums at most it, which is the k-th sum itself (≤ 64 steps).
double kth_walsh_sum(const std::vector<double>& d, std::uint64_t k) {
  std::uint64_t lo = order_key(d.front() + d.front()) - 1;
  std::uint64_t hi = order_key(d.back() + d.back());
  while (hi - lo > 1) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    if (walsh_sums_at_most(d, from_order_key(mid)) >= k)
      hi = mid;
    else
      lo = mid;
  }
  return from_order_key(hi) + 0.0;  // + 0.0: -0 becomes 0
}

}  // namespace

// ---- The paired statistics ------------------------------------------------------------------

namespace paired {

stats::TestResult mcnemar_exact(std::uint64_t b, std::uint64_t c) {
  stats::TestResult r;
  r.name = "mcnemar_exact";
  r.statistic = static_cast<double>(b);
  const std::uint64_t n = b + c;
  if (n == 0) {
    r.p_value = 1.0;
    r.detail = "no discordant pairs (b = c = 0)";
    return r;
  }
  const boost::math::binomial_distribution<double> null(static_cast<double>(n), 0.5);
  // Binom(n, 1/2) is symmetric, so the outcomes at most as probable as b are the two tails
  // beyond min(b, c) and max(b, c).
  r.p_value = std::min(1.0, 2.0 * boost::math::cdf(null, static_cast<double>(std::min(b, c))));
  r.detail = fmt::format(
      "b = {} pairs only A converged, c = {} only B: exact two-sided binomial test of "
      "b ~ Binom({}, 1/2)",
      b, c, n);
  return r;
}

stats::Interval newcombe_paired_difference(std::uint64_t both, std::uint64_t a_only,
                                           std::uint64_t b_only, std::uint64_t neither,
                                           double confidence) {
  const std::uint64_t n = both + a_only + b_only + neither;
  if (n == 0) return {-1.0, 1.0};
  const std::uint64_t ka = both + a_only, kb = both + b_only;
  const double nd = static_cast<double>(n);
  const double pa = static_cast<double>(ka) / nd, pb = static_cast<double>(kb) / nd;
  const stats::Interval wa = stats::wilson(ka, n, confidence),
                        wb = stats::wilson(kb, n, confidence);
  // The correlation of the two marginal estimates, with Newcombe's correction: 0 when a margin
  // is empty, (ad − bc − n/2)/√(margins) above n/2, 0 in [0, n/2], uncorrected below 0.
  double phi = 0.0;
  if (ka > 0 && ka < n && kb > 0 && kb < n) {
    const double ad_bc = static_cast<double>(both) * static_cast<double>(neither) -
                         static_cast<double>(a_only) * static_cast<double>(b_only);
    const double margins = static_cast<double>(ka) * static_cast<double>(n - ka) *
                           static_cast<double>(kb) * static_cast<double>(n - kb);
    if (ad_bc > 0.5 * nd)
      phi = (ad_bc - 0.5 * nd) / std::sqrt(margins);
    else if (ad_bc < 0.0)
      phi = ad_bc / std::sqrt(margins);
  }
  auto root_sum = [phi](double x, double y) {
    return std::sqrt(std::max(0.0, x * x - 2.0 * phi * x * y + y * y));
  };
  const double diff = pa - pb;
  return {std::max(-1.0, diff - root_sum(pa - wa.low, wb.high - pb)),
          std::min(1.0, diff + root_sum(wa.high - pa, pb - wb.low))};
}

stats::TestResult wilcoxon_signed_rank(const std::vector<double>& d) {
  stats::TestResult r;
  r.name = "wilcoxon_signed_rank";
  std::vector<double> x;
  std::size_t zeros = 0;
  for (double v : d) {
    if (std::isnan(v)) continue;
    if (v == 0.0)
      ++zeros;
    else
      x.push_back(v);
  }
  const std::size_t n = x.size();
  const std::string dropped =
      zeros ? fmt::format(" ({} zero differences dropped)", zeros) : std::string();
  if (n == 0) {
    r.statistic = 0.0;
    r.p_value = 1.0;
    r.detail = "no nonzero difference" + dropped;
    return r;
  }
  std::sort(x.begin(), x.end(), [](double p, double q) { return std::fabs(p) < std::fabs(q); });
  // Twice the midranks are integers: a tie block of positions [start, end) has midrank
  // (start + 1 + end)/2.
  std::vector<std::uint64_t> rank2(n);
  double tie_sum = 0.0;  // Σ (t³ − t) over tie blocks
  bool ties = false;
  std::uint64_t w2 = 0;  // 2 W+
  for (std::size_t start = 0; start < n;) {
    std::size_t end = start + 1;
    while (end < n && std::fabs(x[end]) == std::fabs(x[start])) ++end;
    const double t = static_cast<double>(end - start);
    tie_sum += t * t * t - t;
    ties = ties || end - start > 1;
    for (std::size_t i = start; i < end; ++i) {
      rank2[i] = start + 1 + end;
      if (x[i] > 0.0) w2 += rank2[i];
    }
    start = end;
  }
  r.statistic = 0.5 * static_cast<double>(w2);
  const double nd = static_cast<double>(n);
  if (n <= kWilcoxonExactLimit) {
    // P(2 W+ = s) over the 2^n equally likely sign assignments, one rank at a time.
    const std::uint64_t total = n * (n + 1);  // Σ rank2
    std::vector<double> p(total + 1, 0.0);
    p[0] = 1.0;
    std::uint64_t reach = 0;
    for (std::uint64_t rk : rank2) {
      reach += rk;
      for (std::uint64_t s = reach; s >= rk; --s) p[s] = 0.5 * (p[s] + p[s - rk]);
      for (std::uint64_t s = 0; s < rk && s <= reach; ++s) p[s] *= 0.5;
    }
    double lower = 0.0, upper = 0.0;
    for (std::uint64_t s = 0; s <= total; ++s) {
      if (s <= w2) lower += p[s];
      if (s >= w2) upper += p[s];
    }
    r.p_value = std::min(1.0, 2.0 * std::min(lower, upper));
    r.detail =
        fmt::format("exact distribution of W+ over the 2^{} sign assignments{}, n = {}{}", n,
                    ties ? " of the tied midranks (conditional on the ties)" : "", n, dropped);
    return r;
  }
  const double mean = nd * (nd + 1.0) / 4.0;
  const double var = nd * (nd + 1.0) * (2.0 * nd + 1.0) / 24.0 - tie_sum / 48.0;
  const double z = std::max(0.0, std::fabs(r.statistic - mean) - 0.5) / std::sqrt(var);
  r.p_value = std::min(1.0, 2.0 * boost::math::cdf(boost::math::complement(
                                      boost::math::normal_distribution<double>(), z)));
  r.detail = fmt::format("normal approximation with {}continuity correction, n = {}, z = {:.4g}{}",
                         ties ? "tie and " : "", n, z, dropped);
  return r;
}

double hodges_lehmann(std::vector<double> d) {
  d = without_nan(d);
  if (d.empty()) return kNotANumber;
  std::sort(d.begin(), d.end());
  const std::uint64_t n = d.size();
  const std::uint64_t m = n * (n + 1) / 2;  // Walsh averages
  if (m % 2 == 1) return 0.5 * kth_walsh_sum(d, (m + 1) / 2);
  return 0.5 * (0.5 * kth_walsh_sum(d, m / 2) + 0.5 * kth_walsh_sum(d, m / 2 + 1));
}

stats::Interval hodges_lehmann_interval(std::vector<double> d, double confidence) {
  d = without_nan(d);
  if (d.empty()) return {kNotANumber, kNotANumber};
  std::sort(d.begin(), d.end());
  const std::uint64_t n = d.size();
  const std::uint64_t total = n * (n + 1) / 2;  // Walsh averages, and the largest W+
  const double tail = 0.5 * (1.0 - confidence);
  std::uint64_t k = 0;  // the largest rank with P(W+ ≤ k − 1) ≤ tail; 0: none
  if (n <= kWilcoxonExactLimit) {
    // Null distribution of W+ over the 2^n sign assignments of the ranks 1..n.
    std::vector<double> p(total + 1, 0.0);
    p[0] = 1.0;
    for (std::uint64_t rk = 1; rk <= n; ++rk) {
      for (std::uint64_t s = total; s >= rk; --s) p[s] = 0.5 * (p[s] + p[s - rk]);
      for (std::uint64_t s = 0; s < rk; ++s) p[s] *= 0.5;
    }
    double cdf = 0.0;
    while (k < total && cdf + p[k] <= tail) cdf += p[k++];  // cdf = P(W+ ≤ k − 1)
  } else {
    const double nd = static_cast<double>(n);
    const double sigma = std::sqrt(nd * (nd + 1.0) * (2.0 * nd + 1.0) / 24.0);
    const double z = boost::math::quantile(boost::math::normal_distribution<double>(), 1.0 - tail);
    k = static_cast<std::uint64_t>(
        std::max(0.0, std::floor(0.5 * static_cast<double>(total) - z * sigma)));
  }
  if (k == 0)
    return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  return {0.5 * kth_walsh_sum(d, k), 0.5 * kth_walsh_sum(d, total - k + 1)};
}

}  // namespace paired

// ---- Loading and the pairing check ----------------------------------------------------------

PairedData load_paired_data(const std::string& h5_path) {
  PairedData p;
  p.data = load_study_data(h5_path);
  const ResultsReader reader(h5_path);
  p.index = reader.read_i64("/samples/index");
  if (p.index.size() != p.data.outcome.size()) {
    throw std::runtime_error(fmt::format("{}: /samples/index has {} rows, /samples/outcome {}",
                                         h5_path, p.index.size(), p.data.outcome.size()));
  }
  return p;
}

namespace {

std::string config_text(const StudyConfig& cfg, const std::string& key) {
  for (const ConfigField& f : config_fields())
    if (f.key == key) return f.text(cfg);
  throw std::logic_error("paired: no config field " + key);
}

// A sampled input that the pairing check compares, and the config keys its distribution
// depends on (empty: an initial condition, always compared).
struct InputField {
  const char* name;
  std::vector<std::string> keys;
};

std::vector<InputField> input_fields(const StudyConfig& a, const StudyConfig& b) {
  auto sweeps_inertia = [](const StudyConfig& c) {
    return c.sweep && c.sweep->parameter == SweepParameter::inertia_scale;
  };
  std::vector<std::string> inertia = {"plant.inertia", "plant.inertia_products",
                                      "plant.inertia_misalignment_deg"};
  if (sweeps_inertia(a) || sweeps_inertia(b)) {
    inertia.push_back("sweep.parameter");
    inertia.push_back("sweep.values");
  }
  return {{"alpha0", {}},
          {"beta0", {}},
          {"omega_rel0", {}},
          {"inertia", inertia},
          {"wheel_inertia", {"plant.wheel_inertia"}},
          {"wheel_momentum0", {"plant.wheel_momentum0"}}};
}

std::size_t field_width(const char* name) {
  for (const SampleField& f : sample_fields())
    if (std::strcmp(f.name, name) == 0) return f.width;
  throw std::logic_error(std::string("paired: no sample field ") + name);
}

std::string values_text(const double* v, std::size_t width) {
  std::string s = "[";
  for (std::size_t i = 0; i < width; ++i) s += fmt::format("{}{:.17g}", i ? ", " : "", v[i]);
  return s + "]";
}

// A dataset of /samples that both studies draw alike, compared byte for byte.
struct ComparedField {
  std::string dataset;
  const char* name;
  std::size_t width;
};

// Why the rows of A and B are not the same samples: the seeds, the sweeps, the row counts or a
// row's (sweep_index, index) differ; "" when they are.
std::string sample_identity_mismatch(const PairedData& a, const PairedData& b) {
  const StudyConfig& ca = a.data.config;
  const StudyConfig& cb = b.data.config;
  if (ca.seed != cb.seed) {
    return fmt::format(
        "the seeds differ (A {}, B {}): only studies run with the same seed draw the same "
        "inputs for the same sample (common random numbers)",
        ca.seed, cb.seed);
  }
  const std::string sweep_a = config_text(ca, "sweep.parameter");
  const std::string sweep_b = config_text(cb, "sweep.parameter");
  if (sweep_a != sweep_b) {
    return fmt::format("the sweep parameters differ (A {}, B {}): sweep rows cannot be paired",
                       sweep_a, sweep_b);
  }
  if (a.data.sweep_values.size() != b.data.sweep_values.size()) {
    return fmt::format("the sweeps have {} and {} values: sweep rows cannot be paired",
                       a.data.sweep_values.size(), b.data.sweep_values.size());
  }
  const std::size_t rows = a.data.outcome.size();
  if (b.data.outcome.size() != rows) {
    return fmt::format(
        "A has {} rows and B {} (study.samples A {}, B {}): every sample needs "
        "its pair",
        rows, b.data.outcome.size(), ca.samples, cb.samples);
  }
  for (std::size_t i = 0; i < rows; ++i) {
    if (a.data.sweep_index[i] != b.data.sweep_index[i] || a.index[i] != b.index[i]) {
      return fmt::format(
          "row {} is sample {} of sweep row {} in A but sample {} of sweep row {} in B", i,
          a.index[i], a.data.sweep_index[i], b.index[i], b.data.sweep_index[i]);
    }
  }
  return "";
}

// The input fields both files store and both studies draw from the same distributions, into
// `compared` and chk.checked_fields; the others into chk.unchecked_fields with the reason.
// Returns why the pairing fails when a file lacks a field every results file has, else "".
std::string select_compared_fields(const ResultsReader& ra, const ResultsReader& rb,
                                   const PairedData& a, const PairedData& b, PairingCheck& chk,
                                   std::vector<ComparedField>& compared) {
  const StudyConfig& ca = a.data.config;
  const StudyConfig& cb = b.data.config;
  for (const InputField& f : input_fields(ca, cb)) {
    const std::string dataset = std::string("/samples/") + f.name;
    if (!ra.exists(dataset) || !rb.exists(dataset)) {
      if (f.keys.empty()) {
        return fmt::format("{} has no {}: not a complete results file",
                           ra.exists(dataset) ? b.data.path : a.data.path, dataset);
      }
      if (ra.exists(dataset) || rb.exists(dataset))
        chk.unchecked_fields.push_back({f.name, "stored by one study only (plant.model differs)"});
      continue;
    }
    std::string differing;
    for (const std::string& key : f.keys) {
      if (config_text(ca, key) != config_text(cb, key)) {
        differing += (differing.empty() ? "" : ", ") + key;
      }
    }
    if (!differing.empty()) {
      chk.unchecked_fields.push_back(
          {f.name, differing + " differs: the studies draw it from different distributions"});
      continue;
    }
    compared.push_back({dataset, f.name, field_width(f.name)});
    chk.checked_fields.push_back(f.name);
  }
  return "";
}

// The first of `rows` rows in which a compared field differs between A and B, read block by
// block (in each, the first differing row over all fields, and the first field in it), as the
// reason the pairing fails; "" when every pair is equal.
std::string first_input_difference(const ResultsReader& ra, const ResultsReader& rb,
                                   const PairedData& a, const std::vector<ComparedField>& compared,
                                   std::size_t rows) {
  for (std::uint64_t first = 0; first < rows; first += kWriteBlockRows) {
    const std::size_t n = std::min<std::uint64_t>(kWriteBlockRows, rows - first);
    std::size_t bad_row = n;
    std::string message;
    for (const ComparedField& f : compared) {
      const std::vector<double> va = ra.read_rows_f64(f.dataset, first, n);
      const std::vector<double> vb = rb.read_rows_f64(f.dataset, first, n);
      for (std::size_t i = 0; i < std::min(n, bad_row); ++i) {
        const double* pa = va.data() + i * f.width;
        const double* pb = vb.data() + i * f.width;
        if (std::memcmp(pa, pb, f.width * sizeof(double)) != 0) {
          const std::uint64_t row = first + i;
          bad_row = i;
          message = fmt::format(
              "row {} (sample {} of sweep row {}): {} differs: A {}, B {}; the studies did not "
              "draw the same initial conditions for this sample",
              row, a.index[row], a.data.sweep_index[row], f.name, values_text(pa, f.width),
              values_text(pb, f.width));
          break;
        }
      }
    }
    if (bad_row < n) return message;
  }
  return "";
}

}  // namespace

PairingCheck check_pairing(const PairedData& a, const PairedData& b) {
  PairingCheck chk;
  auto fail = [&chk](std::string why) {
    chk.paired = false;
    chk.mismatch = std::move(why);
    return chk;
  };
  if (std::string why = sample_identity_mismatch(a, b); !why.empty()) return fail(std::move(why));
  // The fields to compare byte for byte.
  const ResultsReader ra(a.data.path), rb(b.data.path);
  std::vector<ComparedField> compared;
  if (std::string why = select_compared_fields(ra, rb, a, b, chk, compared); !why.empty())
    return fail(std::move(why));
  if (std::string why = first_input_difference(ra, rb, a, compared, a.data.outcome.size());
      !why.empty())
    return fail(std::move(why));
  chk.paired = true;
  return chk;
}

// ---- The comparison ---------------------------------------------------------------------------

namespace {

// The pairs of one sweep row (or of all rows).
struct PairCounts {
  std::uint64_t both = 0, a_only = 0, b_only = 0, neither = 0;
  std::vector<double> d;  // t_A − t_B over the pairs where both converged
};

// The paired test of one metric over the differences d = A − B of one row.
CompareTest paired_metric_test(const MetricDecl& decl, const std::vector<double>& d, int row,
                               double value, double confidence) {
  CompareTest t;
  t.test = decl.name;
  t.method = "wilcoxon_signed_rank";
  t.sweep_index = row;
  t.sweep_value = value;
  t.units = si_unit(decl.dim);
  t.n_new = t.n_base = d.size();
  const bool nonzero = std::any_of(d.begin(), d.end(), [](double x) { return x != 0.0; });
  if (d.size() < stats::kMinPerGroup || !nonzero) {
    t.statistic = t.p_value = kNotANumber;
    t.detail = nonzero ? fmt::format("fewer than {} pairs with the metric defined in both ({})",
                                     stats::kMinPerGroup, d.size())
                       : fmt::format("the metric is equal in all {} pairs", d.size());
    return t;
  }
  const stats::TestResult w = paired::wilcoxon_signed_rank(d);
  t.statistic = w.statistic;
  t.p_value = w.p_value;
  t.detail = w.detail;
  const stats::Interval ci = paired::hodges_lehmann_interval(d, confidence);
  t.shifts.push_back({"hodges_lehmann", paired::hodges_lehmann(d), ci.low, ci.high});
  t.shifts.push_back({"median", stats::quantile(d, 0.5), kNotANumber, kNotANumber});
  return t;
}

// Every metric's paired test, per sweep row (and pooled), into rep.metric_tests.
void paired_metric_tests(PairedReport& rep, const StudyData& a, const StudyData& b,
                         std::size_t sweep_rows, bool pooled) {
  const std::size_t rows = std::max<std::size_t>(1, sweep_rows) + (pooled ? 1 : 0);
  for (const MetricColumn& ca : a.metrics) {
    const MetricColumn* cb = find_column(b.metrics, ca.decl->name);
    if (cb == nullptr || ca.decl->converged_only) continue;
    std::vector<std::vector<double>> d(rows);
    for (std::size_t i = 0; i < ca.values.size(); ++i) {
      const double x = ca.values[i], y = cb->values[i];
      if (std::isnan(x) || std::isnan(y)) continue;
      d[static_cast<std::size_t>(a.sweep_index[i])].push_back(x - y);
      if (pooled) d.back().push_back(x - y);
    }
    for (std::size_t r = 0; r < rows; ++r) {
      const bool is_pooled = pooled && r + 1 == rows;
      const int idx = sweep_rows == 0 || is_pooled ? -1 : static_cast<int>(r);
      rep.metric_tests.push_back(paired_metric_test(
          *ca.decl, d[r], idx, idx < 0 ? kNotANumber : a.sweep_values[r], rep.confidence));
    }
  }
}

// Holm over every row's two tests (and the pooled ones) and every metric's: the family-wise
// rate stays ≤ alpha. Returns whether any is significant.
bool holm_all(PairedReport& rep, double alpha) {
  std::vector<CompareTest> all = rep.tests;
  all.insert(all.end(), rep.metric_tests.begin(), rep.metric_tests.end());
  const bool any = holm_verdicts(all, alpha);
  const auto split = all.begin() + static_cast<std::ptrdiff_t>(rep.tests.size());
  std::copy(all.begin(), split, rep.tests.begin());
  std::copy(split, all.end(), rep.metric_tests.begin());
  return any;
}

}  // namespace

PairedReport compare_paired(const PairedData& a, const PairedData& b, double alpha,
                            PairingCheck pairing) {
  if (!(alpha > 0.0 && alpha < 1.0)) {
    throw std::invalid_argument(
        fmt::format("compare_paired: alpha must be in (0, 1), got {}", alpha));
  }
  PairedReport rep;
  rep.a_path = a.data.path;
  rep.b_path = b.data.path;
  rep.alpha = alpha;
  rep.confidence = 1.0 - alpha;
  rep.seed = a.data.config.seed;
  rep.pairing = std::move(pairing);
  rep.differences = config_differences(a.data.config, b.data.config);
  rep.criteria_a = criteria_text(a.data.config);
  rep.criteria_b = criteria_text(b.data.config);
  if (a.data.config.sweep) rep.sweep_parameter = a.data.config.sweep->parameter_name();
  if (!rep.pairing.paired) return rep;

  const std::size_t sweep_rows = a.data.sweep_values.size();
  const bool pooled = sweep_rows >= 2;  // one more table: all rows together
  std::vector<PairCounts> counts(std::max<std::size_t>(1, sweep_rows) + (pooled ? 1 : 0));
  const std::vector<std::int64_t>& oa = a.data.outcome;
  const std::vector<std::int64_t>& ob = b.data.outcome;
  for (std::size_t i = 0; i < oa.size(); ++i) {
    const auto s = static_cast<std::size_t>(a.data.sweep_index[i]);
    const bool ca = oa[i] == 0, cb = ob[i] == 0;
    for (PairCounts* c : {&counts[s], pooled ? &counts.back() : nullptr}) {
      if (c == nullptr) continue;
      if (ca && cb) {
        ++c->both;
        const double ta = a.data.t_settle[i], tb = b.data.t_settle[i];
        if (std::isfinite(ta) && std::isfinite(tb)) c->d.push_back(ta - tb);
      } else if (ca) {
        ++c->a_only;
      } else if (cb) {
        ++c->b_only;
      } else {
        ++c->neither;
      }
    }
    if (ca != cb) {
      rep.discordant.push_back({i, static_cast<int>(s), a.index[i], static_cast<int>(oa[i]),
                                static_cast<int>(ob[i]), a.data.t_settle[i], b.data.t_settle[i]});
    }
  }

  for (std::size_t r = 0; r < counts.size(); ++r) {
    const PairCounts& c = counts[r];
    PairedRow row;
    const bool is_pooled = pooled && r + 1 == counts.size();
    row.sweep_index = sweep_rows == 0 || is_pooled ? -1 : static_cast<int>(r);
    row.sweep_value_a = row.sweep_index < 0 ? kNotANumber : a.data.sweep_values[r];
    row.sweep_value_b = row.sweep_index < 0 ? kNotANumber : b.data.sweep_values[r];
    row.both = c.both;
    row.a_only = c.a_only;
    row.b_only = c.b_only;
    row.neither = c.neither;
    row.pairs = c.both + c.a_only + c.b_only + c.neither;
    row.ci_a = stats::clopper_pearson(c.both + c.a_only, row.pairs, rep.confidence);
    row.ci_b = stats::clopper_pearson(c.both + c.b_only, row.pairs, rep.confidence);
    row.ci_diff =
        paired::newcombe_paired_difference(c.both, c.a_only, c.b_only, c.neither, rep.confidence);
    row.settle_pairs = c.d.size();
    row.settle_nonzero = static_cast<std::uint64_t>(
        std::count_if(c.d.begin(), c.d.end(), [](double x) { return x != 0.0; }));
    row.median_difference = stats::quantile(c.d, 0.5);
    row.hodges_lehmann = paired::hodges_lehmann(c.d);
    rep.rows.push_back(row);

    auto add = [&](const char* test, const stats::TestResult& t, bool tested, std::string why) {
      CompareTest ct;
      ct.test = test;
      ct.method = t.name;
      ct.sweep_index = row.sweep_index;
      ct.sweep_value = row.sweep_value_a;
      ct.statistic = tested ? t.statistic : kNotANumber;
      ct.p_value = tested ? t.p_value : kNotANumber;  // not tested: not a hypothesis for Holm
      ct.detail = tested ? t.detail : std::move(why);
      rep.tests.push_back(ct);
    };
    // A table without discordant pairs (or settling times without a nonzero difference) cannot
    // give a small p-value whatever the truth; leaving it out of Holm's count is valid, since
    // the count depends only on statistics that are ancillary for the tested hypothesis.
    add("p_converged", paired::mcnemar_exact(c.a_only, c.b_only), c.a_only + c.b_only > 0,
        "no discordant pairs: A and B agree on converged / not in every pair (b = c = 0)");
    add("t_settle", paired::wilcoxon_signed_rank(c.d), row.settle_nonzero > 0,
        c.d.empty() ? "no pair where both converged"
                    : fmt::format("the settling times are equal in all {} pairs", c.d.size()));
  }

  paired_metric_tests(rep, a.data, b.data, sweep_rows, pooled);
  rep.significant_any = holm_all(rep, alpha);
  return rep;
}

// ---- Reports -----------------------------------------------------------------------------------

namespace {

// "[kd = 1]", "[kd = 1 | B: kd = 2]" when the sweep values differ, "[all rows]" for the pooled
// table, "" without a sweep.
std::string paired_label(const PairedReport& rep, int sweep_index, double va, double vb) {
  if (rep.sweep_parameter.empty()) return "";
  if (sweep_index < 0) return "[all rows]";
  std::string s = row_label(rep.sweep_parameter, sweep_index, va);
  if (!(va == vb)) s += " | B: " + row_label(rep.sweep_parameter, sweep_index, vb);
  return "[" + s + "]";
}

std::string outcome_text(int code, double t_settle) {
  return code == 0 ? fmt::format("converged (t_settle {:.4g} s)", t_settle)
                   : std::string(outcome_name(code));
}

const char* verdict_word(const PairedReport& rep) {
  return !rep.pairing.paired ? "unpaired" : (rep.significant_any ? "different" : "compatible");
}

// The pairing (how many pairs, the fields found equal in every pair, those not compared) and
// the config differences: what the pairs compare, and what should not matter.
std::string pairing_text(const PairedReport& rep) {
  std::string out;
  // The last row holds every pair: the whole study, or all sweep rows pooled.
  out += fmt::format(
      "\npairing: {} pairs, seed {}, the same (sweep_index, index) in every row\n"
      "  equal byte for byte in every pair: {}\n",
      rep.rows.empty() ? 0 : rep.rows.back().pairs, rep.seed,
      fmt::join(rep.pairing.checked_fields, ", "));
  for (const PairingCheck::Unchecked& u : rep.pairing.unchecked_fields)
    out += fmt::format("  not compared: {} ({})\n", u.field, u.reason);
  std::vector<const Difference*> treatment, warn;
  for (const Difference& d : rep.differences) (d.fatal ? treatment : warn).push_back(&d);
  out += treatment.empty() ? "\nthe configs do not differ in what they test\n"
                           : "\nwhat the pairs compare (config differences):\n";
  for (const Difference* d : treatment)
    out += fmt::format("  {}: A {}, B {}\n", d->key, d->new_text(), d->base_text());
  if (!warn.empty()) {
    out += "config differences that should not change the results (warning):\n";
    for (const Difference* d : warn)
      out += fmt::format("  {}: A {}, B {}\n", d->key, d->new_text(), d->base_text());
  }
  return out;
}

// P(converged) of A and B per row and the paired interval of the difference, with the pair
// counts and the settling-time differences.
std::string proportions_text(const PairedReport& rep) {
  std::string out;
  const int pct = static_cast<int>(std::lround(rep.confidence * 100.0));
  out += fmt::format(
      "\nP(converged), {}% Clopper-Pearson intervals; difference A - B with its {}% Newcombe "
      "paired interval:\n",
      pct, pct);
  for (const PairedRow& r : rep.rows) {
    const std::string label = paired_label(rep, r.sweep_index, r.sweep_value_a, r.sweep_value_b);
    if (!label.empty()) out += fmt::format("  {}\n", label);
    const std::uint64_t ka = r.both + r.a_only, kb = r.both + r.b_only;
    const double pa = r.pairs ? double(ka) / double(r.pairs) : kNotANumber;
    const double pb = r.pairs ? double(kb) / double(r.pairs) : kNotANumber;
    out += fmt::format("    A     {:.4f} [{:.4f}, {:.4f}]  ({}/{})\n", pa, r.ci_a.low, r.ci_a.high,
                       ka, r.pairs);
    out += fmt::format("    B     {:.4f} [{:.4f}, {:.4f}]  ({}/{})\n", pb, r.ci_b.low, r.ci_b.high,
                       kb, r.pairs);
    out += fmt::format("    diff {:+.4f} [{:+.4f}, {:+.4f}]\n", pa - pb, r.ci_diff.low,
                       r.ci_diff.high);
    out += fmt::format("    pairs: {} both converged, {} only A (b), {} only B (c), {} neither\n",
                       r.both, r.a_only, r.b_only, r.neither);
    if (r.settle_pairs > 0) {
      out += fmt::format(
          "    t_settle A - B over the {} pairs where both converged: median {:+.4g} s, "
          "Hodges-Lehmann {:+.4g} s\n",
          r.settle_pairs, r.median_difference, r.hodges_lehmann);
    }
  }
  return out;
}

// The paired tests, Holm-adjusted, with their verdicts.
std::string tests_text(const PairedReport& rep) {
  std::string out;
  std::size_t m = 0;
  for (const CompareTest& t : rep.tests) m += !std::isnan(t.p_value);
  for (const CompareTest& t : rep.metric_tests) m += !std::isnan(t.p_value);
  out += fmt::format("\ntests (Holm-adjusted over {} p-values{}, alpha = {}):\n", m,
                     rep.metric_tests.empty() ? "" : ", the metrics' below included", rep.alpha);
  for (std::size_t i = 0; i < rep.tests.size(); ++i) {
    const CompareTest& t = rep.tests[i];
    const PairedRow& r = rep.rows[i / 2];
    const std::string label = paired_label(rep, r.sweep_index, r.sweep_value_a, r.sweep_value_b);
    const std::string head = fmt::format("  {:<12}{}", t.test, label.empty() ? "" : " " + label);
    if (std::isnan(t.p_value)) {
      out += fmt::format("{}  not tested: {}\n", head, t.detail);
      continue;
    }
    const std::string stat = t.test == "p_converged"
                                 ? fmt::format("b = {}, c = {}", r.a_only, r.b_only)
                                 : fmt::format("W+ = {:g}", t.statistic);
    out += fmt::format("{}  {}  p = {:.3g}  p_holm = {:.3g}  {}\n", head, stat, t.p_value,
                       t.p_adjusted, t.significant ? "DIFFERENT" : "no significant difference");
    out += fmt::format("      {}: {}\n", t.method, t.detail);
  }
  return out;
}

// The paired tests of the metrics, Holm-adjusted with the others, with A − B.
std::string metric_tests_text(const PairedReport& rep) {
  if (rep.metric_tests.empty()) return "";
  const int pct = static_cast<int>(std::lround(rep.confidence * 100.0));
  std::string out = fmt::format(
      "\nmetrics, A - B over the pairs (Wilcoxon signed-rank; Hodges-Lehmann estimate with its "
      "{}% interval; angles in deg, rates in deg/s; Holm-adjusted with the tests above):\n",
      pct);
  for (const CompareTest& t : rep.metric_tests) {
    const std::string label = paired_label(rep, t.sweep_index, t.sweep_value, t.sweep_value);
    const std::string head = fmt::format("  {:<22}{}", t.test, label.empty() ? "" : " " + label);
    if (std::isnan(t.p_value)) {
      out += fmt::format("{}  not tested: {}\n", head, t.detail);
      continue;
    }
    const MetricDecl* d = find_metric(t.test);
    const double scale = d ? display_scale(d->dim) : 1.0;
    const std::string unit =
        d && *display_unit(d->dim) ? std::string(" ") + display_unit(d->dim) : "";
    const CompareTest::Shift& hl = t.shifts.front();
    out += fmt::format(
        "{}  {:+.4g}{} [{:+.4g}, {:+.4g}]  p = {:.3g}  p_holm = {:.3g}  {}  ({} pairs)\n", head,
        hl.estimate * scale, unit, hl.low * scale, hl.high * scale, t.p_value, t.p_adjusted,
        t.significant ? "DIFFERENT" : "no significant difference", t.n_new);
  }
  return out;
}

// The discordant pairs, the first `list` of them listed.
std::string discordant_text(const PairedReport& rep, std::size_t list) {
  std::string out;
  if (rep.discordant.empty()) {
    out += "\ndiscordant pairs: none\n";
  } else {
    out += fmt::format(
        "\ndiscordant pairs: {} (row: `basin replay A.h5 ROW` and `basin replay B.h5 ROW` re-run "
        "them)\n  {:>8}  {:>5}  {:>8}  {:<32}  {}\n",
        rep.discordant.size(), "row", "sweep", "sample", "A", "B");
    const std::size_t shown = std::min(list, rep.discordant.size());
    for (std::size_t i = 0; i < shown; ++i) {
      const DiscordantPair& p = rep.discordant[i];
      out += fmt::format("  {:>8}  {:>5}  {:>8}  {:<32}  {}\n", p.row, p.sweep_index, p.index,
                         outcome_text(p.outcome_a, p.t_settle_a),
                         outcome_text(p.outcome_b, p.t_settle_b));
    }
    if (shown < rep.discordant.size()) {
      out += fmt::format("  ... and {} more (--list N shows N)\n", rep.discordant.size() - shown);
    }
  }
  return out;
}

}  // namespace

std::string format_paired(const PairedReport& rep, std::size_t list) {
  std::string out =
      fmt::format("basin compare --paired\n  A: {}\n  B: {}\n", rep.a_path, rep.b_path);
  if (!rep.pairing.paired) {
    return out + fmt::format("\nverdict: UNPAIRED — {}.\n", rep.pairing.mismatch);
  }
  out += fmt::format("  A decided by: {}\n", rep.criteria_a);
  if (rep.criteria_b != rep.criteria_a) out += fmt::format("  B decided by: {}\n", rep.criteria_b);
  out += pairing_text(rep);
  out += proportions_text(rep);
  out += tests_text(rep);
  out += metric_tests_text(rep);
  out += discordant_text(rep, list);
  out += rep.significant_any
             ? fmt::format(
                   "\nverdict: DIFFERENT — at least one paired test is significant at alpha = {} "
                   "after Holm correction.\n",
                   rep.alpha)
             : fmt::format(
                   "\nverdict: compatible — no paired test is significant at alpha = {} after "
                   "Holm correction.\n",
                   rep.alpha);
  return out;
}

std::string paired_json(const PairedReport& rep, std::optional<std::size_t> list) {
  std::string o = "{";
  o += fmt::format(
      "\"mode\":\"paired\",\"a\":{},\"b\":{},\"alpha\":{},\"confidence\":{},\"seed\":{},"
      "\"paired\":{},\"mismatch\":{},",
      jstr(rep.a_path), jstr(rep.b_path), jnum(rep.alpha), jnum(rep.confidence), rep.seed,
      jbool(rep.pairing.paired), rep.pairing.paired ? "null" : jstr(rep.pairing.mismatch));
  o += fmt::format("\"criteria\":{{\"a\":{},\"b\":{}}},", jstr(rep.criteria_a),
                   jstr(rep.criteria_b));
  o += "\"checked_fields\":[";
  for (std::size_t i = 0; i < rep.pairing.checked_fields.size(); ++i)
    o += fmt::format("{}{}", i ? "," : "", jstr(rep.pairing.checked_fields[i]));
  o += "],\"unchecked_fields\":[";
  for (std::size_t i = 0; i < rep.pairing.unchecked_fields.size(); ++i) {
    const PairingCheck::Unchecked& u = rep.pairing.unchecked_fields[i];
    o += fmt::format("{}{{\"field\":{},\"reason\":{}}}", i ? "," : "", jstr(u.field),
                     jstr(u.reason));
  }
  o += "],\"differences\":[";
  for (std::size_t i = 0; i < rep.differences.size(); ++i) {
    const Difference& d = rep.differences[i];
    o += fmt::format("{}{{\"key\":{},\"a\":{},\"b\":{},\"hypothesis\":{}}}", i ? "," : "",
                     jstr(d.key), jstr(d.new_value), jstr(d.base_value), jbool(d.fatal));
  }
  o += fmt::format("],\"sweep_parameter\":{},\"rows\":[",
                   rep.sweep_parameter.empty() ? "null" : jstr(rep.sweep_parameter));
  auto index_or_null = [](int i) { return i < 0 ? std::string("null") : fmt::format("{}", i); };
  for (std::size_t i = 0; i < rep.rows.size(); ++i) {
    const PairedRow& r = rep.rows[i];
    auto side = [&r](std::uint64_t k, const stats::Interval& ci) {
      return fmt::format("{{\"k\":{},\"n\":{},\"p\":{},\"ci_low\":{},\"ci_high\":{}}}", k, r.pairs,
                         jnum(r.pairs ? double(k) / double(r.pairs) : kNotANumber), jnum(ci.low),
                         jnum(ci.high));
    };
    const double diff =
        r.pairs ? (double(r.a_only) - double(r.b_only)) / double(r.pairs) : kNotANumber;
    o += fmt::format(
        "{}{{\"sweep_index\":{},\"pooled\":{},\"sweep_value_a\":{},\"sweep_value_b\":{},"
        "\"pairs\":{},\"both\":{},\"a_only\":{},\"b_only\":{},\"neither\":{},\"p_a\":{},"
        "\"p_b\":{},\"difference\":{{\"estimate\":{},\"ci_low\":{},\"ci_high\":{}}},"
        "\"t_settle\":{{\"pairs\":{},\"nonzero\":{},\"median_difference\":{},"
        "\"hodges_lehmann\":{}}}}}",
        i ? "," : "", index_or_null(r.sweep_index),
        jbool(r.sweep_index < 0 && !rep.sweep_parameter.empty()), jnum(r.sweep_value_a),
        jnum(r.sweep_value_b), r.pairs, r.both, r.a_only, r.b_only, r.neither,
        side(r.both + r.a_only, r.ci_a), side(r.both + r.b_only, r.ci_b), jnum(diff),
        jnum(r.ci_diff.low), jnum(r.ci_diff.high), r.settle_pairs, r.settle_nonzero,
        jnum(r.median_difference), jnum(r.hodges_lehmann));
  }
  o += "],\"tests\":[";
  for (std::size_t i = 0; i < rep.tests.size(); ++i) {
    const CompareTest& t = rep.tests[i];
    o += fmt::format(
        "{}{{\"test\":{},\"method\":{},\"sweep_index\":{},\"pooled\":{},\"statistic\":{},"
        "\"p_value\":{},\"p_adjusted\":{},\"tested\":{},\"significant\":{},\"detail\":{}}}",
        i ? "," : "", jstr(t.test), jstr(t.method), index_or_null(t.sweep_index),
        jbool(t.sweep_index < 0 && !rep.sweep_parameter.empty()), jnum(t.statistic),
        jnum(t.p_value), jnum(t.p_adjusted), jbool(!std::isnan(t.p_value)), jbool(t.significant),
        jstr(t.detail));
  }
  o += "],\"metric_tests\":[";
  for (std::size_t i = 0; i < rep.metric_tests.size(); ++i) {
    const CompareTest& t = rep.metric_tests[i];
    o += fmt::format(
        "{}{{\"test\":{},\"method\":{},\"sweep_index\":{},\"pooled\":{},\"statistic\":{},"
        "\"p_value\":{},\"p_adjusted\":{},\"tested\":{},\"significant\":{},\"detail\":{}{}}}",
        i ? "," : "", jstr(t.test), jstr(t.method), index_or_null(t.sweep_index),
        jbool(t.sweep_index < 0 && !rep.sweep_parameter.empty()), jnum(t.statistic),
        jnum(t.p_value), jnum(t.p_adjusted), jbool(!std::isnan(t.p_value)), jbool(t.significant),
        jstr(t.detail), shifts_json(t));
  }
  const std::size_t shown = std::min(list.value_or(rep.discordant.size()), rep.discordant.size());
  o += fmt::format("],\"discordant_total\":{},\"discordant\":[", rep.discordant.size());
  for (std::size_t i = 0; i < shown; ++i) {
    const DiscordantPair& p = rep.discordant[i];
    o += fmt::format(
        "{}{{\"row\":{},\"sweep_index\":{},\"index\":{},\"outcome_a\":{},\"outcome_b\":{},"
        "\"outcome_a_name\":{},\"outcome_b_name\":{},\"t_settle_a\":{},\"t_settle_b\":{}}}",
        i ? "," : "", p.row, p.sweep_index, p.index, p.outcome_a, p.outcome_b,
        jstr(outcome_name(p.outcome_a)), jstr(outcome_name(p.outcome_b)), jnum(p.t_settle_a),
        jnum(p.t_settle_b));
  }
  o += fmt::format("],\"significant_any\":{},\"verdict\":{}}}\n", jbool(rep.significant_any),
                   jstr(verdict_word(rep)));
  return o;
}

}  // namespace basin
