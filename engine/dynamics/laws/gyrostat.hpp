// Law (2.5) of the seed: a gyrostat with three reaction wheels on the body axes. M is the
// torque the wheel motors exert on the body:
//   M = −kd ω1 − 3ω0² α×Θ̂*n + ω0² β×Θ̂*m − ω0 I(β×ω1) + ω0 β×H + λ m×β
#pragma once

#include "dynamics/plant.hpp"

namespace basin {

struct GyrostatLaw {
  static constexpr Law id = Law::gyrostat;
  static constexpr const char* equation = "(2.5)";
  static constexpr bool kSeedTerms = true;   // −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β
  static constexpr bool kContinuous = true;  // a continuous feedback
  static constexpr bool needs_wheels = true;
  static constexpr bool drives_wheels = true;
  // V (with Θ* and the wheel-relative inertia) has V' = −kd|ω1|² with an exact model.
  static constexpr bool has_lyapunov = true;
  static constexpr bool certificate = true;
  // At ω1 = 0 the two β×H terms (plant and law) cancel, so H does not move the equilibria and
  // they are the critical points of U with Θ*.
  static constexpr bool potential_equilibria = true;
  // It measures ω1 (a rate gyro) and the wheel momentum H (tachometers).
  static constexpr bool measures_beta_rate = false;

  static void add_torque(const LoopConstants& c, Vec3& M, const Vec3& w1, const Vec3& /*a*/,
                         const Vec3& b, const Vec3& H) {
    M += -c.kd * w1 - c.w0 * c.I.cwiseProduct(b.cross(w1)) + c.w0 * b.cross(H);
  }
  static double lyapunov_rate(const LoopConstants& c, const Vec3& w1, const Vec3& /*b*/) {
    return -c.kd * w1.squaredNorm();
  }
};

}  // namespace basin
