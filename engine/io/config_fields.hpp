// The one list of a study config's fields: for each key a user can write, whether it is part
// of the study's hypothesis (what a run means and what it is drawn from) or only of how the
// runs were computed and reported, and its value as exact text. `basin compare` iterates this
// list to tell whether two studies are comparable; tests/io/test_config_fields.cpp checks that
// every key the reader accepts (config_reader_keys()) has a row here, so a new key cannot be
// forgotten silently.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "model/config.hpp"

namespace basin {

enum class FieldRole : unsigned char {
  hypothesis,   // differs → the studies test different hypotheses (compare refuses)
  computation,  // differs → same hypothesis, other numerics or reporting (compare warns)
};

struct ConfigField {
  std::string key;  // dotted, e.g. "control.kd"; a section name for [[basin_map]]
  FieldRole role;
  // The value as text: two configs have the same value exactly when the texts are equal
  // (numbers in shortest round-trip form).
  std::function<std::string(const StudyConfig&)> text;
  // Other keys whose value this field's text covers (`integrator.orbits` is another way of
  // writing `integrator.t_final`).
  std::vector<std::string> covers = {};
};

// Every field, the perturbations' keys included (from perturb/registry.hpp).
const std::vector<ConfigField>& config_fields();

// The text of a perturbation parameter (or "(unset)") of `cfg`.
std::string perturbation_param_text(const StudyConfig& cfg, const std::string& key);

}  // namespace basin
