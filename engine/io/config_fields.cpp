#include "io/config_fields.hpp"

#include <fmt/format.h>

#include "io/config_schema.hpp"

namespace basin {

std::string perturbation_param_text(const StudyConfig& cfg, const std::string& key) {
  const PerturbationParam* p = cfg.find_param(key);
  if (p == nullptr) return "(unset)";
  return p->is_vector ? p->value.describe(true) : p->value.comp[0].describe(true);
}

const std::vector<ConfigField>& config_fields() {
  // One row per key of the schema that has a text of its own (a key whose value another key's
  // text covers, such as integrator.orbits, has none).
  static const std::vector<ConfigField> fields = [] {
    std::vector<ConfigField> f;
    for (const KeyDecl& d : config_schema())
      if (d.text) {
        auto shown = d.shown;
        f.push_back({d.dotted(), d.role, d.text, d.covers,
                     [shown](const StudyConfig& c) { return !shown || shown(c).has_value(); }});
      }
    return f;
  }();
  return fields;
}

}  // namespace basin
