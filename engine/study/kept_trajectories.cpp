#include "study/kept_trajectories.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "io/results_file.hpp"

namespace basin {

namespace {

// The `count` rows of largest (worst) or smallest (best) metric, ties to the lower row.
KeptRows ranked_rows(const TrajectoryKeep& keep, const ResultsJournal& journal) {
  const SampleField* f = ranking_field(keep.metric);
  if (f == nullptr) throw std::invalid_argument("no per-run metric " + keep.metric);
  const bool worst = keep.by == TrajectoryKeep::By::worst;
  // Ranked first: the larger (worst) or smaller (best) value, then the lower row.
  const auto before = [worst](const std::pair<double, std::uint64_t>& a,
                              const std::pair<double, std::uint64_t>& b) {
    if (a.first != b.first) return worst ? a.first > b.first : a.first < b.first;
    return a.second < b.second;
  };
  std::vector<std::pair<double, std::uint64_t>> heap;  // the best-ranked so far, a max-heap of
                                                       // `before`: its top is the last kept
  KeptRows out;
  for_each_journal_row(journal, [&](std::uint64_t row, const RunRecord& rec) {
    const double v = ranking_value(*f, rec);
    if (std::isnan(v)) return;
    ++out.matched;
    const std::pair<double, std::uint64_t> e{v, row};
    if (heap.size() < keep.count) {
      heap.push_back(e);
      std::push_heap(heap.begin(), heap.end(), before);
    } else if (before(e, heap.front())) {
      std::pop_heap(heap.begin(), heap.end(), before);
      heap.back() = e;
      std::push_heap(heap.begin(), heap.end(), before);
    }
  });
  std::sort_heap(heap.begin(), heap.end(), before);
  for (const auto& e : heap) out.rows.push_back(e.second);  // in rank order
  return out;
}

Column series_column(std::string name, std::vector<double> v, std::size_t width, std::string units,
                     std::string description) {
  Column c;
  c.name = std::move(name);
  const std::size_t n = v.size() / width;
  c.f64 = std::move(v);
  c.shape = width == 1 ? std::vector<std::size_t>{n} : std::vector<std::size_t>{n, width};
  c.units = std::move(units);
  c.description = std::move(description);
  return c;
}

// The columns of a series (docs/RESULTS.md#trajectories).
void add_series_columns(Table& t, const std::vector<TrajectoryPoint>& pts, bool wheels) {
  const auto scalar = [&](const char* name, const char* units, const char* what, auto get) {
    std::vector<double> v;
    v.reserve(pts.size());
    for (const TrajectoryPoint& p : pts) v.push_back(get(p));
    t.columns.push_back(series_column(name, std::move(v), 1, units, what));
  };
  const auto vector3 = [&](const char* name, const char* units, const char* what, auto get) {
    std::vector<double> v;
    v.reserve(3 * pts.size());
    for (const TrajectoryPoint& p : pts) {
      const Vec3 x = get(p);
      v.insert(v.end(), {x[0], x[1], x[2]});
    }
    t.columns.push_back(series_column(name, std::move(v), 3, units, what));
  };
  scalar("t", "s", "time", [](const TrajectoryPoint& p) { return p.t; });
  vector3("omega_rel", "rad/s", "rate omega_1 relative to the orbital frame, body components",
          [](const TrajectoryPoint& p) { return Vec3(omega_rel_of(p.x)); });
  vector3("alpha", "", "orbit normal in body components",
          [](const TrajectoryPoint& p) { return Vec3(alpha_of(p.x)); });
  vector3("beta", "", "along-track axis in body components",
          [](const TrajectoryPoint& p) { return Vec3(beta_of(p.x)); });
  if (wheels)
    vector3("H", "N*m*s", "wheel momentum",
            [](const TrajectoryPoint& p) { return Vec3(wheel_momentum_of(p.x)); });
  scalar("nu", "rad", "orbit angle", [](const TrajectoryPoint& p) { return p.nu; });
  scalar("V", "J", "Lyapunov function", [](const TrajectoryPoint& p) { return p.V; });
  scalar("err_n", "rad", "angle between alpha and n",
         [](const TrajectoryPoint& p) { return p.err_n; });
  scalar("err_m", "rad", "angle between beta and m",
         [](const TrajectoryPoint& p) { return p.err_m; });
  vector3("torque", "N*m", "torque the actuators apply from t on (held and limited)",
          [](const TrajectoryPoint& p) { return p.torque; });
  vector3("omega_rel_meas", "rad/s", "rate the controller measured last",
          [](const TrajectoryPoint& p) { return p.omega_rel_meas; });
  vector3("alpha_meas", "", "alpha the controller measured last",
          [](const TrajectoryPoint& p) { return p.alpha_meas; });
  vector3("beta_meas", "", "beta the controller measured last",
          [](const TrajectoryPoint& p) { return p.beta_meas; });
}

bool same_bits(const double* a, const double* b, std::size_t n) {
  return std::memcmp(a, b, n * sizeof(double)) == 0;
}

// Whether the re-simulation `again` and its last point reproduce the stored record `rec`.
bool reproduces(const RunRecord& rec, const RunRecord& again, const TrajectoryPoint& last) {
  const RunOutputs &a = rec.out, &b = again.out;
  return a.outcome == b.outcome && a.n_steps == b.n_steps && same_bits(&a.t_end, &b.t_end, 1) &&
         same_bits(&a.t_end, &last.t, 1) && same_bits(a.omega_rel_final, &last.x[0], 3) &&
         same_bits(a.alpha_final, &last.x[3], 3) && same_bits(a.beta_final, &last.x[6], 3) &&
         same_bits(a.wheel_momentum_final, &last.x[9], 3) &&
         same_bits(a.omega_rel_final, b.omega_rel_final, 3);
}

}  // namespace

KeptRows select_kept_rows(const TrajectoryKeep& keep, const ResultsJournal& journal) {
  using By = TrajectoryKeep::By;
  if (keep.by == By::worst || keep.by == By::best) return ranked_rows(keep, journal);
  KeptRows out;
  if (keep.by == By::rows) {
    for (std::uint64_t r : keep.rows)
      if (r < journal.rows()) out.rows.push_back(r);
    out.matched = out.rows.size();
    return out;
  }
  for_each_journal_row(journal, [&](std::uint64_t row, const RunRecord& rec) {
    const bool match = keep.by == By::failed ? rec.out.outcome != Outcome::converged
                                             : rec.out.outcome == keep.outcome;
    if (!match) return;
    ++out.matched;
    if (out.rows.size() < kMaxKeptRuns) out.rows.push_back(row);
  });
  return out;
}

void PointKeeper::add(const TrajectoryPoint& p) {
  const std::uint64_t i = n_++;
  pending_.reset();
  if (i % stride_ != 0) {
    pending_ = p;
    return;
  }
  if (thin_ && points_.size() + 1 >= kMaxKeptPoints) {
    std::size_t k = 0;
    for (std::size_t j = 0; j < points_.size(); j += 2) points_[k++] = points_[j];
    points_.resize(k);
    stride_ *= 2;
    if (i % stride_ != 0) {
      pending_ = p;
      return;
    }
  }
  points_.push_back(p);
}

std::vector<TrajectoryPoint> PointKeeper::finish() {
  if (pending_) points_.push_back(*pending_);
  pending_.reset();
  return std::move(points_);
}

Table kept_head_table(const TrajectoryKeep& keep, const KeptRows& kept) {
  Table head;
  head.group = "/trajectories";
  Column c;
  c.name = "rows";
  c.i64.assign(kept.rows.begin(), kept.rows.end());
  c.integer = true;
  c.description = "the kept rows of /samples, in the selection's order (rank for a ranking)";
  head.columns.push_back(std::move(c));
  head.attrs = {{"select", keep.select},
                {"matched", static_cast<std::int64_t>(kept.matched)},
                {"kept", static_cast<std::int64_t>(kept.rows.size())}};
  if (keep.dt) head.attrs.push_back({"dt", *keep.dt});
  return head;
}

Table kept_series_table(std::uint64_t row, const RunRecord& rec, const RunRecord& again,
                        const std::vector<TrajectoryPoint>& pts, std::uint64_t stride,
                        const TrajectoryKeep& keep, bool wheels) {
  if (pts.empty() || !reproduces(rec, again, pts.back()))
    throw std::runtime_error(fmt::format(
        "the re-simulation of row {} (sample {} of sweep row {}) for output.trajectories did "
        "not reproduce its record bit for bit",
        row, rec.index, rec.sweep_index));
  Table t;
  t.group = fmt::format("/trajectories/row_{}", row);
  add_series_columns(t, pts, wheels);
  t.attrs = {{"row", static_cast<std::int64_t>(row)},
             {"index", static_cast<std::int64_t>(rec.index)},
             {"sweep_index", static_cast<std::int64_t>(rec.sweep_index)},
             {"outcome", std::string(outcome_name(rec.out.outcome))},
             {"points", static_cast<std::int64_t>(pts.size())},
             {"grid", std::string(keep.dt ? "uniform" : "accepted steps")},
             {"stride", static_cast<std::int64_t>(keep.dt ? 0 : stride)}};
  if (keep.dt) t.attrs.push_back({"dt", *keep.dt});
  return t;
}

}  // namespace basin
