// Law (1.21) of the seed: the rate-free law, which needs no gyros. It uses the measured
// β' = β×ω1 (the rate of the orbit normal seen in the body) instead of ω1:
//   M = kd β×β' − 3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β
#pragma once

#include "dynamics/plant.hpp"

namespace basin {

struct RateFreeLaw {
  static constexpr Law id = Law::rate_free;
  static constexpr const char* equation = "(1.21)";
  static constexpr bool kSeedTerms = true;   // −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β
  static constexpr bool kContinuous = true;  // a continuous feedback
  static constexpr bool needs_wheels = false;
  static constexpr bool drives_wheels = false;  // it knows no wheel momentum
  static constexpr bool has_lyapunov = true;
  // V' = −kd|ω1×β|² ≤ 0, so the sublevel-set argument would hold; but V' vanishes whenever
  // ω1 ∥ β, not only at equilibria, so the law controls rotation about axes normal to β only
  // (a pitch motion about β = m is undamped, docs/FINDINGS.md §4). basin follows the seed's
  // caution and does not stop rate-free runs on the certificate.
  static constexpr bool certificate = false;
  // At rest the damping term vanishes, so the equilibria are those of law (1.4).
  static constexpr bool potential_equilibria = true;
  // It needs no gyro: a sampled-data controller gets β' from its attitude samples
  // (run/run.cpp, SampledControl), and rate noise does not enter it.
  static constexpr bool measures_beta_rate = true;

  static void add_torque(const LoopConstants& c, Vec3& M, const Vec3& w1, const Vec3& /*a*/,
                         const Vec3& b, const Vec3& /*H*/) {
    const Vec3 beta_dot = b.cross(w1);
    M += c.kd * b.cross(beta_dot);
  }
  static double lyapunov_rate(const LoopConstants& c, const Vec3& w1, const Vec3& b) {
    return -c.kd * w1.cross(b).squaredNorm();
  }
};

}  // namespace basin
