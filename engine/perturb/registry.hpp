// The registry of perturbations: the one list that names them all. Add a perturbation by
// writing perturb/NAME.{hpp,cpp} (a PerturbationKind, after the model of disturbance.cpp) and
// adding it to the list in registry.cpp.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "perturb/perturbation_kind.hpp"

namespace basin {

const std::vector<const PerturbationKind*>& perturbation_kinds();

// The kind whose [section] is `section`, or nullptr.
const PerturbationKind* find_perturbation_kind(const std::string& section);

// A recorded field of an active perturbation with its place in RunRecord::perturbation.
struct RecordedSlot {
  RecordedField field;
  std::size_t offset;   // first slot
  const char* section;  // the perturbation's
};
// The fields the active perturbations of `cfg` record, in registry order, with their slots.
// Throws std::logic_error if they need more than kPerturbationSlots (a registry test checks
// that all of them together fit).
std::vector<RecordedSlot> recorded_slots(const StudyConfig& cfg);

// The run-time perturbations of sample `index`, each drawn from its kind's own stream; what
// they record goes to `record_slots` (RunRecord::perturbation, kPerturbationSlots doubles).
// With `override`, that one drawn value is replaced (every draw is still made).
PerturbationSet make_perturbations(const StudyConfig& cfg, std::uint64_t index,
                                   double* record_slots, const ParamOverride* override = nullptr);
// The perturbations of the nominal configuration (every parameter at its nominal value), for
// `basin equilibria` and `basin validate`.
PerturbationSet nominal_perturbations(const StudyConfig& cfg);

}  // namespace basin
