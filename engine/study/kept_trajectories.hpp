// The time series a study keeps ([output] trajectories; docs/RESULTS.md#trajectories): the rows
// its selection picks from the finished journal and the /trajectories groups of their
// re-simulations, bit-identical to their records. The runner re-runs them when it writes the
// results file (study/runner.cpp, kept_trajectory_tables), so they cost nothing during the study,
// and a resumed study makes the same ones.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "io/journal.hpp"
#include "model/config.hpp"
#include "model/table.hpp"
#include "study/trajectory.hpp"

namespace basin {

// The study rows `keep` selects from the journal's records, ascending, and how many matched
// (an outcome selection keeps the first kMaxKeptRuns of them, in row order). A ranking keeps the
// `count` runs of largest (worst) or smallest (best) metric, ties to the lower row; runs whose
// metric is not a number (t_settle of a run that did not converge) are not ranked.
struct KeptRows {
  std::vector<std::uint64_t> rows;
  std::uint64_t matched = 0;
};
KeptRows select_kept_rows(const TrajectoryKeep& keep, const ResultsJournal& journal);

// The points of one kept series as a run yields them: all of them, or with `thin` at most
// kMaxKeptPoints: beyond, every stride-th, the stride doubling each time the buffer fills; the
// last point always.
class PointKeeper {
 public:
  explicit PointKeeper(bool thin) : thin_(thin) {}
  void add(const TrajectoryPoint& p);
  std::vector<TrajectoryPoint> finish();
  std::uint64_t stride() const { return stride_; }

 private:
  bool thin_;
  std::vector<TrajectoryPoint> points_;
  std::optional<TrajectoryPoint> pending_;
  std::uint64_t n_ = 0, stride_ = 1;
};

// The group /trajectories: the kept rows and the selection.
Table kept_head_table(const TrajectoryKeep& keep, const KeptRows& kept);

// The group /trajectories/row_<row> of the points `pts` of the re-simulation `again` of study row
// `row`, whose journaled record is `rec`; `stride` as PointKeeper's (0 on a uniform grid).
// Throws std::runtime_error unless the re-simulation reproduced the record, its last point
// the record's final state bit for bit (a broken invariant).
Table kept_series_table(std::uint64_t row, const RunRecord& rec, const RunRecord& again,
                        const std::vector<TrajectoryPoint>& pts, std::uint64_t stride,
                        const TrajectoryKeep& keep, bool wheels);

}  // namespace basin
