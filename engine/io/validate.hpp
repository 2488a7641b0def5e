// validate(StudyConfig): the checks that make a config runnable, for every source of configs
// (the TOML reader, and any code that builds a StudyConfig itself). The reader checks syntax,
// types and each value's own range as it reads; validate checks what needs more than one value
// or the sampler: the law and the plant fit each other, the target axes are orthonormal, the
// inertias are physical and can be drawn, the wheels fit inside the body, the study's size
// fits in 64 bits, and each active perturbation's own rules. It is deterministic: a config
// either runs or is rejected here, before any work.
#pragma once

#include <vector>

#include "model/config.hpp"

namespace basin {

// Every problem found, each with the dotted key it concerns (the reader turns the key into
// file:line:column); empty when the config is valid.
std::vector<ConfigIssue> validate(const StudyConfig& cfg);

}  // namespace basin
