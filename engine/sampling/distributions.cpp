#include "sampling/distributions.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace basin {

namespace {

// Beyond this many rejected draws a truncated normal is treated as a configuration error.
// With an acceptance probability p the cap is reached with probability (1 − p)^1e6, i.e.
// never for any p above ~3e-5 (e^-30); the config reader rejects bounds far worse than that.
constexpr long kMaxRedraws = 1000000;

double draw_truncated_normal(const Distribution& d, Rng& rng) {
  for (long i = 0; i < kMaxRedraws; ++i) {
    // Redrawing (rejection) gives exactly the normal density restricted to [low, high] and
    // renormalised; clipping would instead pile probability mass onto the bounds.
    const double x = d.mean + d.sigma * rng.normal();
    if (x >= d.low && x <= d.high) return x;
  }
  throw std::runtime_error("truncated normal (mean " + std::to_string(d.mean) + ", sigma " +
                           std::to_string(d.sigma) + ") drew nothing inside [" +
                           std::to_string(d.low) + ", " + std::to_string(d.high) + "] in " +
                           std::to_string(kMaxRedraws) + " tries; widen the bounds");
}

}  // namespace

double draw(const Distribution& d, Rng& rng) {
  switch (d.kind) {
    case Distribution::Kind::literal:
      return d.value;
    case Distribution::Kind::uniform: {
      assert(std::isfinite(d.low) && std::isfinite(d.high) && d.low <= d.high);
      const double x = d.low + (d.high - d.low) * rng.uniform01();
      // Only a guard against the last rounding of the product (x may round up to high);
      // it moves no probability mass.
      return std::min(x, d.high);
    }
    case Distribution::Kind::normal:
      return draw_truncated_normal(d, rng);
    case Distribution::Kind::lognormal:
      // The median of median·exp(sigma_log·Z) is `median` because Z's median is 0.
      return d.median * std::exp(d.sigma_log * rng.normal());
    case Distribution::Kind::choice:
      assert(!d.values.empty());
      return d.values[static_cast<std::size_t>(rng.uniform_index(d.values.size()))];
  }
  assert(false && "unknown distribution kind");
  return d.value;
}

Vec3 draw(const VectorParam& p, Rng& rng) {
  // Three separate statements fix the order of evaluation (0, 1, 2); a braced initialiser
  // would too, but this keeps the intent plain.
  const double x = draw(p.comp[0], rng);
  const double y = draw(p.comp[1], rng);
  const double z = draw(p.comp[2], rng);
  return {x, y, z};
}

}  // namespace basin
