// Linearised stability of sampled-data control at the target (docs/MODEL.md#sampled-data-control).
//
// With a zero-order hold the loop is a discrete-time map over one period: the state at t_k and
// the torque acting just after t_k (the previous command while the delay runs) go to the same
// at t_{k+1}. Its Jacobian at the target's rest point, by central differences of the exact
// nonlinear map (each period integrated piecewise with a tight rkf78), has spectral radius ρ;
// ρ < 1 is asymptotic stability of the sampled loop at the target, ρ > 1 instability. As the
// period goes to 0, ρ → 1 from below at the rate of the continuous loop's slowest mode.
//
// Coordinates: δθ (the attitude, α = exp([δθ]×)α_e, β = exp([δθ]×)β_e), δω1, and the held
// torque δu: 9 of them. With zero delay the torque columns are zero (three zero eigenvalues).
// Limits: rigid plants with a law that measures ω1 (full_state); the gyrostat's free wheel
// momentum and the rate-free law's memory of its last attitude sample are not modelled here,
// and the result is then NaN. Sensor noise is left out (the map is the noise-free one).
#pragma once

#include <string>

#include "dynamics/closed_loop.hpp"

namespace basin {

struct SampledStability {
  double spectral_radius = kNaN;
  std::string why_not;  // when spectral_radius is NaN
};

// ρ of the sampled loop at the target, for `timing` (period > 0).
SampledStability sampled_stability(const ClosedLoop& loop, const ControlTiming& timing);

// The smallest period at which ρ reaches 1, with the delay the same fraction of the period as
// in `timing`: a scan up from `timing.period`/64 in steps of 2^(1/4), then bisection to 1e-4
// relative. NaN when ρ stays below 1 up to 64·timing.period, or cannot be computed.
double critical_period(const ClosedLoop& loop, const ControlTiming& timing);

}  // namespace basin
