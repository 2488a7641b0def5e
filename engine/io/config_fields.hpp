// The list of a study config's fields that `basin compare` walks: for each key of the schema
// (io/config_schema.hpp) whether it is part of the study's hypothesis (what a run means and what
// it is drawn from) or only of how the runs were computed and reported, and its value as exact
// text; compare iterates it to tell whether two studies are comparable.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "io/config_schema.hpp"
#include "model/config.hpp"

namespace basin {

struct ConfigField {
  std::string key;  // dotted, e.g. "control.kd"; a section name for [[basin_map]]
  FieldRole role;
  // The value as text: two configs have the same value exactly when the texts are equal
  // (numbers in shortest round-trip form).
  std::function<std::string(const StudyConfig&)> text;
  // Other keys whose value this field's text covers (`integrator.orbits` is another way of
  // writing `integrator.t_final`).
  std::vector<std::string> covers = {};
  // Whether the key plays a part in `cfg` (the schema's `shown` gives a value): false for a
  // gain the law does not use (kp of the seed's laws, K of quaternion_pd with kp), the dwell
  // under the window rule, the wheels of a rigid plant.
  std::function<bool(const StudyConfig&)> applies = {};
};

// Every field, the perturbations' keys included: the schema's keys with a text.
const std::vector<ConfigField>& config_fields();

// The text of a perturbation parameter (or "(unset)") of `cfg`.
std::string perturbation_param_text(const StudyConfig& cfg, const std::string& key);

}  // namespace basin
