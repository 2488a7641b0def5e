// validate(StudyConfig): the checks that make a config runnable, for every source of configs
// (the TOML reader, and any code that builds a StudyConfig itself). The reader checks syntax,
// types and each value's own range as it reads; validate checks what needs more than one value
// or the sampler: the law and the plant fit each other, the target axes are orthonormal, the
// inertias are physical and can be drawn, the wheels fit inside the body, the study's size
// fits in 64 bits, and each active perturbation's own rules. It is deterministic: a config
// either runs or is rejected here, before any work.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "model/config.hpp"

namespace basin {

class Rng;  // sampling/rng.hpp

// Draw feasibility. The sampler redraws inertias until they are physical, giving up after
// 100000 attempts (study/sample.cpp). A draw that is physical with probability p fails a sample
// with probability (1 − p)^1e5; at p = 1e-3 that is e^-100. kPilotDraws pilot draws from a fixed
// stream estimate p, and fewer than kPilotAccepted physical ones (p below about 1e-3) reject the
// draw. The pilot stream is fixed, so the verdict is the same on every run.
inline constexpr int kPilotDraws = 20000;
inline constexpr int kPilotAccepted = 20;

// The physical draws among the pilot's, counted up to kPilotAccepted: `physical(rng)` makes one
// draw from `rng` and says whether it is physical. `index` tells pilots of one config apart
// (a case table's row).
int pilot_physical_draws(const std::function<bool(Rng&)>& physical, std::uint64_t index = 0);

// Every problem found, each with the dotted key it concerns (the reader turns the key into
// file:line:column); empty when the config is valid.
std::vector<ConfigIssue> validate(const StudyConfig& cfg);

}  // namespace basin
