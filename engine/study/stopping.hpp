// Studies that stop when decided (`basin run --until`; docs/STATISTICS.md#studies-that-stop-
// when-decided). The runner appends rows in blocks of kStoppingBlock and, after each block,
// asks the monitor whether the rule holds; the monitor's intervals are the anytime-valid
// confidence sequences of stats/sequential.hpp, so looking after every block costs nothing in
// error rate. The stop row is a function of the journal's rows alone: 1 and N threads, and an
// interrupted and resumed study, stop at the same row.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"
#include "stats/sequential.hpp"
#include "stats/stats.hpp"

namespace basin {

// The rule is looked at after every kStoppingBlock rows (row 0 counts from the study's start,
// whatever a resume or a thread count does).
inline constexpr std::uint64_t kStoppingBlock = 100;

// `--until "p_converged.halfwidth <= X"` or `--until decided`.
struct StoppingRule {
  enum class Kind : std::uint8_t { halfwidth, decided };
  Kind kind = Kind::halfwidth;
  double halfwidth = 0.0;  // Kind::halfwidth: the largest half-width of P(converged)'s sequence
  std::string text;        // as written
};

// Parses a rule; on a malformed one returns nothing and sets `error` to what is wrong and how
// to write it.
std::optional<StoppingRule> parse_stopping_rule(std::string_view text, std::string& error);

// One requirement the monitor follows: the runs that meet it (the indicator of
// "converged", of "t_settle ≤ t_max", of "metric ≤ bound") against the least fraction q.
struct MonitoredRequirement {
  std::string text;  // "p_converged_min = 0.95", "err_n_rms_window.p95 <= 0.2 deg"
  double q = 0.0;
  std::uint64_t successes = 0;
  stats::SequentialVerdict verdict = stats::SequentialVerdict::undecided;
};

// What the monitor needs of a study.
struct MonitoredStudy {
  std::string path;  // the study file, for messages
  RequirementsSpec requirements;
  double orbit_period = 0.0;  // [s] 2π/ω0: the unit "orbit" of a metric bound
  bool gyrostat = false;      // the wheels' metrics exist
  bool sweep = false;
};

// Follows a study's rows and says when its rule holds.
class StoppingMonitor {
 public:
  // Throws ConfigError (exit 2, before any work) for a rule the study cannot follow: `decided`
  // on a study without [requirements], or with a max bound (a sample maximum can fail a
  // finite study but never pass it), or a sweep (one rule for several rows is not defined).
  StoppingMonitor(StoppingRule rule, const MonitoredStudy& study);
  void add(const RunRecord& rec);
  std::uint64_t rows() const { return n_; }
  // Whether the rule holds at the rows added so far (the runner asks at block boundaries).
  bool met();
  const StoppingRule& rule() const { return rule_; }
  double alpha() const { return alpha_; }
  // P(converged)'s sequence at the rows added so far.
  stats::Interval p_converged() const;
  const std::vector<MonitoredRequirement>& requirements() const { return reqs_; }
  // One line for people: "P(converged) 0.9713 [0.9662, 0.9759] (anytime-valid 95 %); half-width
  // 0.0049 (rule: <= 0.005)", or each requirement's verdict.
  std::string state_text() const;

 private:
  struct Indicator {  // what makes a run a success of requirement i (besides "converged")
    int field = -1;   // metric: an index of sample_fields(); -1: t_settle ≤ limit
    int component = -1;
    double limit = 0.0;  // in SI
  };
  StoppingRule rule_;
  double alpha_ = 0.05;
  std::uint64_t n_ = 0, converged_ = 0;
  std::vector<MonitoredRequirement> reqs_;
  std::vector<std::optional<Indicator>> indicators_;  // none: the requirement is "converged"
};

}  // namespace basin
