// One sample of a study: draw its parameters and initial state from (config, seed, index)
// alone, and run it. `run_sample` is the pure function a study maps over.
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"
#include "run/run.hpp"
#include "sampling/rng.hpp"

namespace basin {

// The configuration of sweep row `sweep_index` (the study itself without a sweep).
StudyConfig config_for_sweep(const StudyConfig& cfg, std::size_t sweep_index);
std::size_t sweep_count(const StudyConfig& cfg);  // 1 without a sweep
// The study without its sweep values (and without its source text): what a study keeps once
// and specialises per sweep row with config_for_sweep(base, sweep, s), so that memory and time
// do not grow with the product of sweep values and rows. Draws do not read either member.
StudyConfig sweep_base(const StudyConfig& cfg);
// Sweep row `sweep_index` of `sweep` applied to `base` (base itself without a sweep).
StudyConfig config_for_sweep(const StudyConfig& base, const std::optional<SweepSpec>& sweep,
                             std::size_t sweep_index);

// The nominal configuration: every distribution at its nominal value, the target attitude,
// no misalignment. It is what `basin equilibria` analyses.
RunInput nominal_input(const StudyConfig& cfg);

// Draws sample `index` of `cfg` (already specialised to one sweep row). Fills the input
// fields of `record` too when it is given. A study with [correlation] draws its group through
// CorrelatedSource (study/correlation.hpp).
RunInput draw_sample(const StudyConfig& cfg, std::uint64_t index, RunRecord* record = nullptr);

// DrawnKey, the study keys whose values a sample draws, is model/keywords.hpp's.
inline constexpr int kDrawnKeys = static_cast<int>(keywords<DrawnKey>().size());

// One distribution draw_sample draws for `cfg`: its key, component (0 for a scalar) and
// distribution (literals included), in draw_sample's order.
struct DrawnValue {
  DrawnKey key;
  int component;
  const Distribution* dist;
};
std::vector<DrawnValue> drawn_values(const StudyConfig& cfg);

// Where draw_sample takes the drawn keys and the initial attitude from: by default the
// sample's own streams (`rng`, the stream of that key for the sample); the standard-normal
// image of study/normal_image.hpp takes them from a point u instead and ignores `rng`.
// Everything else (a sampled target, the misalignment axis, the perturbations) is always
// drawn from the sample's streams.
class InputSource {
 public:
  virtual ~InputSource() = default;
  virtual double value(const Distribution& d, Rng& rng, DrawnKey key, int component) const;
  virtual Mat3 attitude(const AttitudeSpec& a, Rng& rng) const;
  // Whether the source ties principal moments to other draws (a [correlation] group that names
  // one, study/correlation.hpp): draw_sample then redraws the plant's and the model's moments
  // together, calling next_attempt() before each further attempt, which draws the group anew.
  virtual bool ties_moments() const { return false; }
  virtual void next_attempt() const {}
};

// draw_sample with the drawn keys and the attitude from `source`.
RunInput draw_sample(const StudyConfig& cfg, std::uint64_t index, const InputSource& source,
                     RunRecord* record = nullptr);

// `cfg` with the perturbation parameters its case table fixes set to row `row`'s cells as
// literals, as draw_sample sets them for sample `row`; `cfg` itself without a table.
StudyConfig case_row_config(const StudyConfig& cfg, std::uint64_t row);

// The target axes (n, m) of a run: the ones its record stores for a sampled control.target,
// else the study's fixed control.n, control.m.
std::pair<Vec3, Vec3> run_target(const RunRecord& rec, const StudyConfig& cfg);

// Draws and runs sample `index` of sweep row `sweep_index`. With `stop`, the run polls it
// (RunInput::stop); `*interrupted` is then set when the run was stopped, and its record is no
// result (a study must not store it).
RunRecord run_sample(const StudyConfig& cfg, std::size_t sweep_index, std::uint64_t index,
                     const StepObserver& observer = nullptr,
                     const std::atomic<bool>* stop = nullptr, bool* interrupted = nullptr);

}  // namespace basin
