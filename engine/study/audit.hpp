// The dispersion audit of `basin validate --audit` (docs/MODEL.md#the-dispersion-audit): for
// every key a study disperses, a pair of runs of sample 0 that differ in that key's value alone.
// A key whose move leaves every output of the run bit-identical never reached the model.
//
// The audit is a list of AuditKey, each a key name and the ways to move it; audit_keys() builds
// the list of a study's dispersed keys (the drawn keys of study/sample.hpp component by
// component, the initial attitude, each dispersed perturbation parameter, each key a case table
// fixes), and another input of
// the runs is audited by adding its AuditKey to that list.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"
#include "run/run.hpp"

namespace basin {

// The horizon of the audit's runs unless the command line gives one [s] (the study's own
// t_final when that is shorter).
inline constexpr double kDefaultAuditHorizon = 50.0;

// One way to move a key: what it does ("quantile 0.841", "sample 1's draw") and the inputs of
// sample 0 with only the key moved so, or none when the move is not possible here (it would not
// change the value, or would give an unphysical inertia).
struct AuditMove {
  std::string how;
  std::function<std::optional<RunInput>()> input;
};

// A key and its moves, tried in order until one changes the outputs; dead when none does.
struct AuditKey {
  std::string key;    // e.g. "plant.inertia.x", "initial.attitude", "actuator.torque_max"
  std::string value;  // its value at sample 0, for the report
  std::vector<AuditMove> moves;
};

// The study row the audit runs: `row` (a study, or one row of its sweep) with the horizon
// shortened to at most `horizon` and no wall-clock limit (so that a run's outputs depend on
// its inputs alone). The model is the row's own.
StudyConfig audit_config(const StudyConfig& row, double horizon);

// The dispersed keys of `cfg` (an audit_config) with their moves: every component of a drawn
// key whose distribution is not a literal, the initial attitude unless it is a ball of radius
// 0, and every non-literal component of a perturbation parameter; and every key a case table
// fixes (each column, the attitude's four as one key), moved to the cells of other rows (the
// table's own column replaces a dispersed key's draws, so it is audited as the column).
std::vector<AuditKey> audit_keys(const StudyConfig& cfg);

struct AuditKeyResult {
  std::string key, value;
  int moves_tried = 0;     // the moves that were possible, up to the first that changed the run
  std::string changed_by;  // that move; empty when none did
  // Dead: moved, and no move changed the run. Unmoved: no move was possible (it is not known).
  bool dead() const { return moves_tried > 0 && changed_by.empty(); }
  bool unmoved() const { return moves_tried == 0; }
  bool passed() const { return !changed_by.empty(); }
};

struct AuditReport {
  double horizon = 0.0;  // [s] the runs' t_final
  std::vector<AuditKeyResult> keys;
  std::vector<std::string> dead() const;
  std::vector<std::string> unmoved() const;
  bool passed() const { return dead().empty() && unmoved().empty(); }
};

// Runs sample 0 of `cfg` (an audit_config) and each key's moves. Throws std::logic_error when
// sample 0 drawn again through the audit's replay of its inputs does not give the same outputs
// (the pairs would not differ in one key alone).
AuditReport run_audit(const StudyConfig& cfg, const std::vector<AuditKey>& keys);

// Every output of the two runs (RunOutputs: the /samples outputs and /diagnostics) has the same
// bits. Without `with_lyapunov` V0 and V_final are left out: for a law without the seed's
// Lyapunov function (quaternion_pd) they evaluate the seed's V, whose λ = K ω0² the loop itself
// need not read.
bool same_outputs(const RunOutputs& a, const RunOutputs& b, bool with_lyapunov = true);

// The report as a table, one key a line, and its last line the verdict.
std::string describe_audit(const AuditReport& report);

}  // namespace basin
