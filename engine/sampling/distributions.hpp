// Draws of the study config's scalar and vector parameters (docs/MODEL.md#study-config). The
// Distribution and VectorParam types live in model/config.hpp; this file gives them their
// meaning.
#pragma once

#include "model/config.hpp"
#include "sampling/rng.hpp"

namespace basin {

// One draw of `d` from `rng`:
//   literal    the value (consumes nothing from rng);
//   uniform    low + (high − low)·U, U in [0, 1) (one word);
//   normal     mean + sigma·Z truncated to [low, high] by REDRAWING, never by clipping, so the
//              result has the exact truncated-normal density. After 10^6 rejected draws it
//              throws std::runtime_error (the config reader rejects bounds that hopeless);
//   lognormal  median·exp(sigma_log·Z);
//   choice     one of `values`, each with probability 1/size (unbiased integer draw).
double draw(const Distribution& d, Rng& rng);

// Components 0, 1, 2 in that order, all from the same rng.
Vec3 draw(const VectorParam& p, Rng& rng);

}  // namespace basin
