// The tables of a results file derived from its per-run records: /summary, /sweep,
// /equilibria, /attractors and /basin_maps (docs/RESULTS.md). Built by streaming the journal in
// blocks, so memory stays flat in the number of samples (apart from the settle times of
// converged runs, which the quantiles need: 8 bytes a run).
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "model/config.hpp"
#include "study/plan.hpp"

namespace basin {

// Per-sample quantities a basin map can be binned over: err_n0, err_m0, angle0 [deg];
// omega0_norm = |ω1(0)| [rad/s]; K_rel [-].
double map_quantity(MapVariable v, const RunRecord& rec, const StudyConfig& cfg);
const char* map_quantity_units(MapVariable v);

// The maps a study gets when it configures none.
std::vector<BasinMapSpec> default_basin_maps(const StudyConfig& cfg, double omega_max,
                                             double K_rel_min, double K_rel_max);

// Thrown by build_tables when `stop` is set while it works (the equilibrium search of every
// sweep row can take long): the study is interrupted with every row journaled.
struct TablesInterrupted {};

// The tables of a complete journal of the plan's study; the equilibria, the sampled-data
// stability and the forced orbits are those of the plan's nominal design of each sweep row.
std::vector<Table> build_tables(const StudyPlan& plan, const ResultsJournal& journal, bool quiet,
                                const std::atomic<bool>* stop = nullptr);

}  // namespace basin
