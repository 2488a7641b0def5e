// Law (1.4) of the seed: the full-state law, which measures the attitude and the rate.
//   M = −kd ω1 − 3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β
#pragma once

#include "dynamics/plant.hpp"

namespace basin {

struct FullStateLaw {
  static constexpr Law id = Law::full_state;
  static constexpr const char* equation = "(1.4)";
  static constexpr bool kSeedTerms = true;   // −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β
  static constexpr bool kContinuous = true;  // a continuous feedback
  static constexpr bool needs_wheels = false;
  static constexpr bool drives_wheels = false;  // it knows no wheel momentum
  // With an exact model the seed's V has V' = −kd|ω1|² ≤ 0 everywhere, so a sublevel set of V
  // inside the tolerance is never left: the V-certificate (run/run.cpp, certificate_level)
  // applies (docs/MODEL.md#certified-convergence).
  static constexpr bool has_lyapunov = true;
  static constexpr bool certificate = true;
  // With an exact model the relative equilibria are the critical points of U, so their Morse
  // indices come from U's Hessian.
  static constexpr bool potential_equilibria = true;
  // It measures ω1 (a rate gyro).
  static constexpr bool measures_beta_rate = false;

  // Adds the law's own terms to the common torque −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β.
  static void add_torque(const LoopConstants& c, Vec3& M, const Vec3& w1, const Vec3& /*a*/,
                         const Vec3& /*b*/, const Vec3& /*H*/) {
    M -= c.kd * w1;
  }
  // The seed's claimed V' with an exact model.
  static double lyapunov_rate(const LoopConstants& c, const Vec3& w1, const Vec3& /*b*/) {
    return -c.kd * w1.squaredNorm();
  }
};

}  // namespace basin
