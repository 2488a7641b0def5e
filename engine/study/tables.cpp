#include "study/tables.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <unordered_map>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "run/forced_orbit.hpp"
#include "run/sampled_stability.hpp"
#include "sampling/so3.hpp"
#include "stats/stats.hpp"
#include "study/sample.hpp"

namespace basin {

namespace {

constexpr double kDeg = 180.0 / kPi;
// Two rest points closer than this (max of the α and β angles) are one attractor. Distinct
// relative equilibria of the seed's loop are far apart (90° or more for principal targets);
// runs stopped by the dwell rule sit within rate_tol·dwell of their equilibrium.
constexpr double kClusterAngle = 2.0 * kPi / 180.0;
// A cluster matches an equilibrium of /equilibria within this angle.
constexpr double kMatchAngle = 5.0 * kPi / 180.0;

Vec3 vec(const double* p) {
  return {p[0], p[1], p[2]};
}

Mat3 mat(const double* p) {
  Mat3 M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M(r, c) = p[3 * r + c];
  return M;
}

double attitude_distance(const Vec3& a1, const Vec3& b1, const Vec3& a2, const Vec3& b2) {
  return std::max(angle_between(a1, a2), angle_between(b1, b2));
}

struct Counts {
  std::array<std::uint64_t, kOutcomeCount> by_outcome{};
  std::uint64_t n = 0, certified = 0;
  double sum_rhs = 0.0, sum_steps = 0.0;
  std::vector<double> t_settle;  // converged runs, when keep_t_settle
  bool keep_t_settle = true;
  void add(const RunRecord& r) {
    ++n;
    const int code = static_cast<int>(r.out.outcome);
    if (code >= 0 && code < kOutcomeCount) ++by_outcome[static_cast<std::size_t>(code)];
    if (r.out.certified) ++certified;
    if (r.out.outcome == Outcome::converged && keep_t_settle) t_settle.push_back(r.out.t_settle);
    sum_rhs += static_cast<double>(r.out.n_rhs);
    sum_steps += static_cast<double>(r.out.n_steps);
  }
  std::uint64_t converged() const { return by_outcome[0]; }
};

constexpr std::array<double, 5> kQuantiles{0.5, 0.9, 0.95, 0.99, 1.0};
constexpr std::array<const char*, 5> kQuantileNames{"t_settle_p50", "t_settle_p90", "t_settle_p95",
                                                    "t_settle_p99", "t_settle_max"};

Table summary_table(const Counts& c, double confidence) {
  Table t;
  t.group = "/summary";
  t.attrs.push_back({"n", static_cast<std::int64_t>(c.n)});
  for (int k = 0; k < kOutcomeCount; ++k)
    t.attrs.push_back({std::string("count_") + outcome_name(k),
                       static_cast<std::int64_t>(c.by_outcome[static_cast<std::size_t>(k)])});
  const double p = c.n ? static_cast<double>(c.converged()) / static_cast<double>(c.n) : kNaN;
  const stats::Interval w = stats::wilson(c.converged(), c.n, confidence);
  const stats::Interval cp = stats::clopper_pearson(c.converged(), c.n, confidence);
  t.attrs.push_back({"p_converged", p});
  t.attrs.push_back({"ci_low", w.low});
  t.attrs.push_back({"ci_high", w.high});
  t.attrs.push_back({"ci_method", std::string("wilson")});
  t.attrs.push_back({"cp_low", cp.low});
  t.attrs.push_back({"cp_high", cp.high});
  t.attrs.push_back({"confidence", confidence});
  t.attrs.push_back({"count_certified", static_cast<std::int64_t>(c.certified)});
  for (std::size_t q = 0; q < kQuantiles.size(); ++q)
    t.attrs.push_back({kQuantileNames[q], stats::quantile(c.t_settle, kQuantiles[q])});
  t.attrs.push_back({"t_settle_units", std::string("s")});
  t.attrs.push_back({"mean_n_rhs", c.n ? c.sum_rhs / static_cast<double>(c.n) : kNaN});
  t.attrs.push_back({"mean_n_steps", c.n ? c.sum_steps / static_cast<double>(c.n) : kNaN});
  return t;
}

Column f64_column(std::string name, std::vector<double> v, std::vector<std::size_t> shape,
                  std::string units, std::string description) {
  Column c;
  c.name = std::move(name);
  c.f64 = std::move(v);
  c.shape = std::move(shape);
  c.units = std::move(units);
  c.description = std::move(description);
  return c;
}

Column i64_column(std::string name, std::vector<std::int64_t> v, std::vector<std::size_t> shape,
                  std::string description) {
  Column c;
  c.name = std::move(name);
  c.i64 = std::move(v);
  c.shape = std::move(shape);
  c.integer = true;
  c.description = std::move(description);
  return c;
}

void push3(std::vector<double>& v, const Vec3& x) {
  v.insert(v.end(), {x[0], x[1], x[2]});
}

Table sweep_table(const StudyPlan& plan, const std::vector<Counts>& rows) {
  const StudyConfig& cfg = plan.config;
  Table t;
  t.group = "/sweep";
  t.attrs.push_back({"parameter", std::string(cfg.sweep->parameter_name())});
  const std::size_t s = rows.size();
  std::vector<double> p(s), lo(s), hi(s), cplo(s), cphi(s), p50(s), p95(s);
  std::vector<std::int64_t> n(s), counts(s * kOutcomeCount);
  for (std::size_t i = 0; i < s; ++i) {
    const Counts& c = rows[i];
    n[i] = static_cast<std::int64_t>(c.n);
    for (int k = 0; k < kOutcomeCount; ++k)
      counts[i * kOutcomeCount + static_cast<std::size_t>(k)] =
          static_cast<std::int64_t>(c.by_outcome[static_cast<std::size_t>(k)]);
    p[i] = c.n ? static_cast<double>(c.converged()) / static_cast<double>(c.n) : kNaN;
    const auto w = stats::wilson(c.converged(), c.n, cfg.confidence);
    const auto cp = stats::clopper_pearson(c.converged(), c.n, cfg.confidence);
    lo[i] = w.low;
    hi[i] = w.high;
    cplo[i] = cp.low;
    cphi[i] = cp.high;
    p50[i] = stats::quantile(c.t_settle, 0.5);
    p95[i] = stats::quantile(c.t_settle, 0.95);
  }
  t.columns.push_back(f64_column("values", cfg.sweep->values, {s}, "", "swept parameter value"));
  t.columns.push_back(i64_column("n", n, {s}, "runs at this value"));
  t.columns.push_back(i64_column("counts", counts, {s, kOutcomeCount},
                                 "runs per outcome code 0..6 (docs/MODEL.md#outcomes)"));
  t.columns.push_back(f64_column("p_converged", p, {s}, "", "fraction converged"));
  t.columns.push_back(f64_column("ci_low", lo, {s}, "", "Wilson interval, lower"));
  t.columns.push_back(f64_column("ci_high", hi, {s}, "", "Wilson interval, upper"));
  t.columns.push_back(f64_column("cp_low", cplo, {s}, "", "Clopper-Pearson interval, lower"));
  t.columns.push_back(f64_column("cp_high", cphi, {s}, "", "Clopper-Pearson interval, upper"));
  t.columns.push_back(f64_column("t_settle_p50", p50, {s}, "s", "median settling time"));
  t.columns.push_back(f64_column("t_settle_p95", p95, {s}, "s", "95th percentile settling time"));
  t.attrs.push_back({"ci_method", std::string("wilson")});
  t.attrs.push_back({"confidence", cfg.confidence});
  // Sampled-data control: the linearised stability of each row's nominal loop at the target
  // (run/sampled_stability.hpp), so that a period sweep can be read against its critical period.
  std::vector<double> rho(s, kNaN), period_c(s, kNaN);
  bool any_sampled = false;
  // The critical period costs about 30 spectral radii (a bisection); beyond this many rows it
  // is left out (NaN), the spectral radius is not.
  constexpr std::size_t kMaxCriticalPeriodRows = 100;
  for (std::size_t i = 0; i < s; ++i) {
    const RunInput nom = plan.nominal(i);
    const ControlTiming timing = nom.perturbations.timing();
    if (!timing.sampled()) continue;
    any_sampled = true;
    const ClosedLoop loop(nom.plant, nom.control, nom.perturbations);
    rho[i] = sampled_stability(loop, timing).spectral_radius;
    if (!std::isnan(rho[i]) && s <= kMaxCriticalPeriodRows)
      period_c[i] = critical_period(loop, timing);
  }
  if (any_sampled) {
    t.columns.push_back(f64_column("spectral_radius", rho, {s}, "",
                                   "sampled-data control: spectral radius of the linearised "
                                   "one-period map at the target (< 1 stable)"));
    t.columns.push_back(f64_column("critical_period", period_c, {s}, "s",
                                   "sampled-data control: the period at which the spectral "
                                   "radius reaches 1, same delay/period ratio"));
  }
  return t;
}

struct EquilibriumRow {
  std::size_t sweep;
  Equilibrium e;
};

struct EquilibriaTables {
  Table table;
  std::vector<EquilibriumRow> rows;
};

EquilibriaTables equilibria_table(const StudyPlan& plan, bool quiet,
                                  const std::atomic<bool>* stop) {
  EquilibriaTables out;
  Table& t = out.table;
  t.group = "/equilibria";
  std::vector<double> alpha, beta, U, eig_re, eig_im;
  std::vector<std::int64_t> sweep, morse, nu, ns, nn, target;
  bool all_ok = true;
  std::string messages;
  double c_star0 = kInf;
  for (std::size_t s = 0; s < plan.sweep_rows(); ++s) {
    if (stop != nullptr && stop->load()) throw TablesInterrupted{};
    const RunInput nom = plan.nominal(s);
    const EquilibriaReport r = find_equilibria(nom.plant, nom.control, {}, nom.perturbations);
    if (s == 0) c_star0 = r.c_star;
    if (!r.morse_ok) {
      all_ok = false;
      messages += fmt::format("sweep row {}: {}\n", s, r.morse_message);
      if (!quiet)
        fmt::print(stderr, "warning: equilibria of sweep row {}: {}\n", s, r.morse_message);
    }
    for (const Equilibrium& e : r.equilibria) {
      out.rows.push_back({s, e});
      sweep.push_back(static_cast<std::int64_t>(s));
      push3(alpha, e.alpha);
      push3(beta, e.beta);
      U.push_back(e.U);
      morse.push_back(e.morse_index);
      nu.push_back(e.n_unstable);
      ns.push_back(e.n_stable);
      nn.push_back(e.n_neutral);
      target.push_back(e.is_target ? 1 : 0);
      for (std::size_t k = 0; k < 6; ++k) {
        const bool has = k < e.eigenvalues.size();
        eig_re.push_back(has ? e.eigenvalues[k].real() : kNaN);
        eig_im.push_back(has ? e.eigenvalues[k].imag() : kNaN);
      }
    }
  }
  const std::size_t k = U.size();
  t.columns.push_back(f64_column("alpha", alpha, {k, 3}, "", "orbital z axis in body frame"));
  t.columns.push_back(f64_column("beta", beta, {k, 3}, "", "orbit normal in body frame"));
  t.columns.push_back(f64_column("U", U, {k}, "J", "potential part of the Lyapunov function"));
  t.columns.push_back(i64_column("morse_index", morse, {k}, "Morse index of U on SO(3)"));
  t.columns.push_back(
      i64_column("n_unstable", nu, {k}, "eigenvalues with Re > 0 of the linearised loop"));
  t.columns.push_back(i64_column("n_stable", ns, {k}, "eigenvalues with Re < 0"));
  t.columns.push_back(i64_column("n_neutral", nn, {k}, "eigenvalues with Re = 0 (to tolerance)"));
  t.columns.push_back(i64_column("is_target", target, {k}, "1 for alpha = n, beta = m"));
  t.columns.push_back(
      i64_column("sweep_index", sweep, {k}, "sweep row of the nominal configuration"));
  t.columns.push_back(
      f64_column("eigenvalues_re", eig_re, {k, 6}, "1/s", "linearised loop, real parts"));
  t.columns.push_back(
      f64_column("eigenvalues_im", eig_im, {k, 6}, "1/s", "linearised loop, imaginary parts"));
  t.attrs.push_back({"morse_ok", static_cast<std::int64_t>(all_ok ? 1 : 0)});
  t.attrs.push_back({"morse_message", messages});
  t.attrs.push_back({"c_star", c_star0});
  return out;
}

struct Cluster {
  std::size_t sweep = 0;
  int outcome = 0;     // 0 target (converged), 1 spurious rest point, 6 off target, 8 forced orbit
  Vec3 alpha0, beta0;  // first member: the clustering reference
  Vec3 alpha_sum = Vec3::Zero(), beta_sum = Vec3::Zero();
  std::uint64_t count = 0;
};

class AttractorCensus {
 public:
  // A sampled control.target gives each run its own target, so a rest point in body axes means
  // nothing across runs: the census then clusters the final α, β in the coordinates of the
  // run's target triad (n, m, n×m), where the target is α = (1, 0, 0), β = (0, 1, 0) in every
  // run, and matches no row of /equilibria (which are those of the nominal target only).
  explicit AttractorCensus(const StudyConfig& cfg)
      : cfg_(cfg), target_frame_(sampled_target(cfg)) {}

  void add(const RunRecord& r) {
    const int outcome = static_cast<int>(r.out.outcome);
    // Only runs that came to rest: at the target, at another equilibrium, or off target; or
    // onto the target's forced orbit (one cluster, like the target: its attitude moves with
    // the orbit's phase). A drifting run rests nowhere.
    if (r.out.outcome != Outcome::converged && r.out.outcome != Outcome::spurious_equilibrium &&
        r.out.outcome != Outcome::settled_off_target &&
        r.out.outcome != Outcome::settled_on_forced_orbit)
      return;
    Vec3 a = vec(r.out.alpha_final), b = vec(r.out.beta_final);
    if (target_frame_) {
      const auto [n, m] = run_target(r, cfg_);
      Mat3 T;  // rows: the run's target triad
      T.row(0) = n.transpose();
      T.row(1) = m.transpose();
      T.row(2) = n.cross(m).transpose();
      a = T * a;
      b = T * b;
    }
    const auto s = static_cast<std::size_t>(r.sweep_index);
    // Only the clusters of the run's own sweep row can match; they are visited in the order
    // they were made (as a scan of all clusters would), so the census does not grow with the
    // square of the number of sweep rows.
    std::vector<std::size_t>& mine = by_sweep_[s];
    for (const std::size_t k : mine) {
      Cluster& c = clusters_[k];
      const bool one_cluster =
          r.out.outcome == Outcome::converged || r.out.outcome == Outcome::settled_on_forced_orbit;
      if (c.outcome == outcome &&
          (one_cluster || attitude_distance(a, b, c.alpha0, c.beta0) < kClusterAngle)) {
        c.alpha_sum += a;
        c.beta_sum += b;
        ++c.count;
        return;
      }
    }
    mine.push_back(clusters_.size());
    clusters_.push_back({s, outcome, a, b, a, b, 1});
  }

  Table table(const std::vector<EquilibriumRow>& eq, const std::vector<std::uint64_t>& n_per_sweep,
              double confidence) const {
    Table t;
    t.group = "/attractors";
    std::vector<double> alpha, beta, frac, lo, hi;
    std::vector<std::int64_t> count, match, target, sweep, outcome;
    std::vector<Cluster> cs = clusters_;
    std::sort(cs.begin(), cs.end(), [](const Cluster& x, const Cluster& y) {
      return x.sweep != y.sweep ? x.sweep < y.sweep : x.count > y.count;
    });
    // The equilibria of each sweep row, in table order (the same candidates, in the same order,
    // as a scan of the whole table).
    std::unordered_map<std::size_t, std::vector<std::size_t>> eq_of_sweep;
    for (std::size_t i = 0; i < eq.size(); ++i) eq_of_sweep[eq[i].sweep].push_back(i);
    const std::vector<std::size_t> none;
    for (const Cluster& c : cs) {
      // Representative: the normalised mean of the members, re-orthogonalised.
      const Vec3 a = c.alpha_sum.normalized();
      const Vec3 b = (c.beta_sum - c.beta_sum.dot(a) * a).normalized();
      push3(alpha, a);
      push3(beta, b);
      count.push_back(static_cast<std::int64_t>(c.count));
      const std::uint64_t n = n_per_sweep[c.sweep];
      frac.push_back(static_cast<double>(c.count) / static_cast<double>(n));
      const auto w = stats::wilson(c.count, n, confidence);
      lo.push_back(w.low);
      hi.push_back(w.high);
      std::int64_t best = -1;
      double best_d = kMatchAngle;
      const auto it = eq_of_sweep.find(c.sweep);
      for (const std::size_t i : it != eq_of_sweep.end() && !target_frame_ ? it->second : none) {
        const double d = attitude_distance(a, b, eq[i].e.alpha, eq[i].e.beta);
        if (d < best_d) {
          best_d = d;
          best = static_cast<std::int64_t>(i);
        }
      }
      match.push_back(best);
      target.push_back(c.outcome == 0 ? 1 : 0);
      sweep.push_back(static_cast<std::int64_t>(c.sweep));
      outcome.push_back(c.outcome);
    }
    const std::size_t k = count.size();
    t.columns.push_back(f64_column("alpha", alpha, {k, 3}, "", "representative final alpha"));
    t.columns.push_back(f64_column("beta", beta, {k, 3}, "", "representative final beta"));
    t.columns.push_back(i64_column("count", count, {k}, "runs that came to rest here"));
    t.columns.push_back(f64_column("fraction", frac, {k}, "", "count / runs of the sweep row"));
    t.columns.push_back(f64_column("ci_low", lo, {k}, "", "Wilson interval of fraction, lower"));
    t.columns.push_back(f64_column("ci_high", hi, {k}, "", "Wilson interval of fraction, upper"));
    t.columns.push_back(i64_column("equilibrium", match, {k}, "row of /equilibria, -1 if none"));
    t.columns.push_back(i64_column("is_target", target, {k}, "1 for the target attitude"));
    t.columns.push_back(i64_column("sweep_index", sweep, {k}, "sweep row"));
    t.columns.push_back(i64_column("outcome", outcome, {k}, "outcome code of the members"));
    t.attrs.push_back({"cluster_angle_deg", kClusterAngle * kDeg});
    t.attrs.push_back({"match_angle_deg", kMatchAngle * kDeg});
    if (target_frame_) t.attrs.push_back({"frame", std::string("target")});
    return t;
  }

 private:
  const StudyConfig& cfg_;
  bool target_frame_ = false;
  std::vector<Cluster> clusters_;
  std::unordered_map<std::size_t, std::vector<std::size_t>> by_sweep_;  // indices into clusters_
};

class BasinMap {
 public:
  // With a sweep the map is also kept per sweep row: the rows of a sweep share
  // their initial conditions, so pooled bins mix the rows' different basins (every bin of a
  // K sweep would read the same mixture).
  BasinMap(BasinMapSpec spec, std::size_t n_sweep_rows) : s_(std::move(spec)), rows_(n_sweep_rows) {
    cells_ = static_cast<std::size_t>(s_.x_bins) * static_cast<std::size_t>(ybins());
    n_.assign(cells_, 0);
    conv_.assign(cells_, 0);
    n_rows_.assign(cells_ * rows_, 0);
    conv_rows_.assign(cells_ * rows_, 0);
  }
  void add(const RunRecord& r, const StudyConfig& cfg) {
    const int ix = bin(map_quantity(s_.x, r, cfg), s_.x_low, s_.x_high, s_.x_bins);
    const int iy = !s_.y ? 0 : bin(map_quantity(*s_.y, r, cfg), s_.y_low, s_.y_high, s_.y_bins);
    if (ix < 0 || iy < 0) return;
    const auto cell = static_cast<std::size_t>(ix) * static_cast<std::size_t>(ybins()) +
                      static_cast<std::size_t>(iy);
    ++n_[cell];
    if (r.out.outcome == Outcome::converged) ++conv_[cell];
    if (rows_ > 0) {
      const std::size_t row_cell = static_cast<std::size_t>(r.sweep_index) * cells_ + cell;
      ++n_rows_[row_cell];
      if (r.out.outcome == Outcome::converged) ++conv_rows_[row_cell];
    }
  }
  Table table(double confidence) const {
    Table t;
    t.group = "/basin_maps/" + s_.name;
    const auto xb = static_cast<std::size_t>(s_.x_bins), yb = static_cast<std::size_t>(ybins());
    std::vector<std::size_t> shape =
        !s_.y ? std::vector<std::size_t>{xb} : std::vector<std::size_t>{xb, yb};
    std::vector<double> p(n_.size()), lo(n_.size()), hi(n_.size());
    std::vector<std::int64_t> n(n_.size()), c(n_.size());
    for (std::size_t i = 0; i < n_.size(); ++i) {
      n[i] = static_cast<std::int64_t>(n_[i]);
      c[i] = static_cast<std::int64_t>(conv_[i]);
      p[i] = n_[i] ? static_cast<double>(conv_[i]) / static_cast<double>(n_[i]) : kNaN;
      const auto w = stats::wilson(conv_[i], n_[i], confidence);
      lo[i] = n_[i] ? w.low : kNaN;
      hi[i] = n_[i] ? w.high : kNaN;
    }
    t.columns.push_back(f64_column("x_edges", edges(s_.x_low, s_.x_high, s_.x_bins), {xb + 1},
                                   map_quantity_units(s_.x),
                                   std::string("bin edges of ") + name_of(s_.x)));
    if (s_.y)
      t.columns.push_back(f64_column("y_edges", edges(s_.y_low, s_.y_high, s_.y_bins), {yb + 1},
                                     map_quantity_units(*s_.y),
                                     std::string("bin edges of ") + name_of(*s_.y)));
    t.columns.push_back(i64_column("n", n, shape, "runs in the bin"));
    t.columns.push_back(i64_column("converged", c, shape, "converged runs in the bin"));
    if (rows_ > 0) {
      // The pooled counts say so; the per-row ones carry the sweep row as first dimension.
      for (Column* col : {&t.columns[t.columns.size() - 2], &t.columns.back()})
        col->attrs.push_back(
            {"pooled", fmt::format("over all sweep rows (see {}_rows for each row)", col->name)});
      std::vector<std::size_t> row_shape = shape;
      row_shape.insert(row_shape.begin(), rows_);
      std::vector<std::int64_t> nr(n_rows_.begin(), n_rows_.end()),
          cr(conv_rows_.begin(), conv_rows_.end());
      t.columns.push_back(
          i64_column("n_rows", nr, row_shape, "runs in the bin, per sweep row (first dimension)"));
      t.columns.push_back(i64_column("converged_rows", cr, row_shape,
                                     "converged runs in the bin, per sweep row (first dimension)"));
    }
    t.columns.push_back(
        f64_column("p_converged", p, shape, "", "converged fraction (NaN if empty)"));
    t.columns.push_back(f64_column("ci_low", lo, shape, "", "Wilson interval, lower"));
    t.columns.push_back(f64_column("ci_high", hi, shape, "", "Wilson interval, upper"));
    t.attrs.push_back({"x", std::string(name_of(s_.x))});
    t.attrs.push_back({"y", std::string(s_.y ? name_of(*s_.y) : "")});
    t.attrs.push_back({"confidence", confidence});
    return t;
  }

 private:
  int ybins() const { return !s_.y ? 1 : s_.y_bins; }
  static int bin(double v, double lo, double hi, int bins) {
    if (!(v >= lo) || !(v <= hi)) return -1;
    const int i = static_cast<int>((v - lo) / (hi - lo) * bins);
    return std::min(i, bins - 1);
  }
  static std::vector<double> edges(double lo, double hi, int bins) {
    std::vector<double> e(static_cast<std::size_t>(bins) + 1);
    for (int i = 0; i <= bins; ++i) e[static_cast<std::size_t>(i)] = lo + (hi - lo) * i / bins;
    return e;
  }
  BasinMapSpec s_;
  std::size_t rows_ = 0;   // sweep rows; 0 without a sweep (no per-row counts)
  std::size_t cells_ = 0;  // bins of one map
  std::vector<std::uint64_t> n_, conv_;
  std::vector<std::uint64_t> n_rows_, conv_rows_;  // [sweep row][cell]
};

}  // namespace

const char* map_quantity_units(MapVariable v) {
  switch (v) {
    case MapVariable::omega_rel0_norm:
      return "rad/s";
    case MapVariable::K_rel:
      return "";
    case MapVariable::err_n0:
    case MapVariable::err_m0:
    case MapVariable::angle0:
      return "deg";
  }
  return "";
}

double map_quantity(MapVariable v, const RunRecord& r, const StudyConfig& cfg) {
  const Vec3 a = vec(r.alpha0), b = vec(r.beta0);
  const auto [n, m] = run_target(r, cfg);
  switch (v) {
    case MapVariable::err_n0:
      return angle_between(a, n) * kDeg;
    case MapVariable::err_m0:
      return angle_between(b, m) * kDeg;
    case MapVariable::angle0:
      // The initial attitude R0 maps the target triad (n, m, n×m) onto (α0, β0, α0×β0).
      return rotation_angle(attitude_matrix(a, b, n, m)) * kDeg;
    case MapVariable::omega_rel0_norm:
      return vec(r.omega_rel0).norm();
    case MapVariable::K_rel: {
      Eigen::SelfAdjointEigenSolver<Mat3> es(mat(r.model_inertia), Eigen::EigenvaluesOnly);
      return r.K / es.eigenvalues().maxCoeff();
    }
  }
  return kNaN;
}

std::vector<BasinMapSpec> default_basin_maps(const StudyConfig& cfg, double omega_max,
                                             double K_rel_min, double K_rel_max) {
  std::vector<BasinMapSpec> maps;
  auto one = [&](MapVariable x, double lo, double hi, int bins) {
    BasinMapSpec s;
    s.name = name_of(x);
    s.x = x;
    s.x_low = lo;
    s.x_high = hi;
    s.x_bins = bins;
    maps.push_back(s);
  };
  const double amax =
      cfg.attitude.kind == AttitudeSpec::Kind::ball ? cfg.attitude.max_angle * kDeg : 180.0;
  one(MapVariable::err_n0, 0.0, std::min(180.0, amax), 18);
  one(MapVariable::err_m0, 0.0, std::min(180.0, amax), 18);
  one(MapVariable::angle0, 0.0, amax, 18);
  if (omega_max > 0.0) one(MapVariable::omega_rel0_norm, 0.0, omega_max, 16);
  if (K_rel_max > K_rel_min) one(MapVariable::K_rel, K_rel_min, K_rel_max, 16);
  BasinMapSpec two;
  two.name = "err_n0_err_m0";
  two.x = MapVariable::err_n0;
  two.x_low = 0.0;
  two.x_high = std::min(180.0, amax);
  two.x_bins = 18;
  two.y = MapVariable::err_m0;
  two.y_low = 0.0;
  two.y_high = std::min(180.0, amax);
  two.y_bins = 18;
  maps.push_back(two);
  return maps;
}

// /forced_orbit: the forced periodic orbit of each sweep row's nominal design
// (run/forced_orbit.hpp), for a periodically forced loop; nothing for an unforced one.
std::optional<Table> forced_orbit_table(const StudyPlan& plan, const std::atomic<bool>* stop) {
  const std::size_t s = plan.sweep_rows();
  std::vector<double> period, alpha, beta, omega, en, em, mu_max, mu_re, mu_im, residual;
  std::vector<std::int64_t> sweep, converged, stable;
  std::string messages;
  bool any = false;
  for (std::size_t i = 0; i < s; ++i) {
    if (stop != nullptr && stop->load()) throw TablesInterrupted{};
    const RunInput nom = plan.nominal(i);
    any = any || forcing_period(nom) > 0.0;
    const ForcedOrbit o = design_forced_orbit(nom);
    sweep.push_back(static_cast<std::int64_t>(i));
    converged.push_back(o.converged ? 1 : 0);
    stable.push_back(o.converged && o.stable ? 1 : 0);
    period.push_back(o.period);
    push3(alpha, alpha_of(o.x0));
    push3(beta, beta_of(o.x0));
    push3(omega, omega_rel_of(o.x0));
    en.push_back(o.converged ? o.err_n_max : kNaN);
    em.push_back(o.converged ? o.err_m_max : kNaN);
    mu_max.push_back(o.converged ? o.multiplier_max : kNaN);
    for (const auto& z : o.multipliers) {
      mu_re.push_back(o.converged ? z.real() : kNaN);
      mu_im.push_back(o.converged ? z.imag() : kNaN);
    }
    residual.push_back(o.residual);
    if (!o.converged) messages += fmt::format("sweep row {}: {}\n", i, o.message);
  }
  if (!any) return std::nullopt;
  Table t;
  t.group = "/forced_orbit";
  t.columns.push_back(i64_column("sweep_index", sweep, {s}, "sweep row of the nominal design"));
  t.columns.push_back(i64_column("converged", converged, {s}, "1 when Newton shooting converged"));
  t.columns.push_back(f64_column("period", period, {s}, "s", "the forcing period, 2 pi / omega0"));
  t.columns.push_back(f64_column("alpha0", alpha, {s, 3}, "", "the orbit's alpha at t = 0"));
  t.columns.push_back(f64_column("beta0", beta, {s, 3}, "", "the orbit's beta at t = 0"));
  t.columns.push_back(
      f64_column("omega_rel0", omega, {s, 3}, "rad/s", "the orbit's omega_rel at t = 0"));
  t.columns.push_back(f64_column("err_n_max", en, {s}, "rad", "largest err_n over the orbit"));
  t.columns.push_back(f64_column("err_m_max", em, {s}, "rad", "largest err_m over the orbit"));
  t.columns.push_back(f64_column("multipliers_re", mu_re, {s, 6}, "",
                                 "Floquet multipliers, real parts (largest modulus first)"));
  t.columns.push_back(
      f64_column("multipliers_im", mu_im, {s, 6}, "", "Floquet multipliers, imaginary parts"));
  t.columns.push_back(
      f64_column("multiplier_max", mu_max, {s}, "", "largest |multiplier| (< 1 stable)"));
  t.columns.push_back(i64_column("stable", stable, {s}, "1 when every |multiplier| < 1"));
  t.columns.push_back(f64_column("residual", residual, {s}, "",
                                 "shooting residual (attitude [rad], rate / omega0)"));
  t.attrs.push_back({"message", messages});
  return t;
}

std::vector<Table> build_tables(const StudyPlan& plan, const ResultsJournal& journal, bool quiet,
                                const std::atomic<bool>* stop) {
  const StudyConfig& cfg = plan.config;
  const std::size_t n_sweep = plan.sweep_rows();
  // Settle times are the one per-run quantity kept in memory (for the quantiles): keep each
  // once, in the per-row counts of a sweep or in the overall counts without one.
  Counts all;
  std::vector<Counts> per_sweep(n_sweep);
  all.keep_t_settle = !cfg.sweep;
  for (Counts& c : per_sweep) c.keep_t_settle = cfg.sweep.has_value();
  AttractorCensus census(cfg);
  double omega_max = 0.0, K_rel_min = kInf, K_rel_max = -kInf;
  for_each_journal_row(journal, [&](std::uint64_t, const RunRecord& r) {
    all.add(r);
    per_sweep[static_cast<std::size_t>(r.sweep_index)].add(r);
    census.add(r);
    omega_max = std::max(omega_max, map_quantity(MapVariable::omega_rel0_norm, r, cfg));
    const double kr = map_quantity(MapVariable::K_rel, r, cfg);
    K_rel_min = std::min(K_rel_min, kr);
    K_rel_max = std::max(K_rel_max, kr);
  });
  std::vector<Table> tables;
  if (cfg.sweep) {
    for (const Counts& c : per_sweep)
      all.t_settle.insert(all.t_settle.end(), c.t_settle.begin(), c.t_settle.end());
  }
  tables.push_back(summary_table(all, cfg.confidence));
  all.t_settle = std::vector<double>();
  if (cfg.sweep) tables.push_back(sweep_table(plan, per_sweep));
  EquilibriaTables eq = equilibria_table(plan, quiet, stop);
  tables.push_back(eq.table);
  std::vector<std::uint64_t> n_per_sweep(n_sweep);
  for (std::size_t s = 0; s < n_sweep; ++s) n_per_sweep[s] = per_sweep[s].n;
  tables.push_back(census.table(eq.rows, n_per_sweep, cfg.confidence));
  if (auto forced = forced_orbit_table(plan, stop)) tables.push_back(*std::move(forced));

  std::vector<BasinMap> maps;
  const std::vector<BasinMapSpec> specs =
      cfg.basin_maps.empty()
          ? default_basin_maps(cfg, omega_max * (1.0 + 1e-12), K_rel_min, K_rel_max)
          : cfg.basin_maps;
  for (const BasinMapSpec& s : specs) maps.emplace_back(s, cfg.sweep ? n_sweep : 0);
  for_each_journal_row(journal, [&](std::uint64_t, const RunRecord& r) {
    for (BasinMap& m : maps) m.add(r, cfg);
  });
  for (const BasinMap& m : maps) tables.push_back(m.table(cfg.confidence));
  return tables;
}

}  // namespace basin
