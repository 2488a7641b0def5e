// The state vector of every closed loop. All vectors are body-frame components: alpha = unit
// vector of the orbital z axis (radius vector), beta = unit vector of the orbital y axis (orbit
// normal), omega_rel = body rate relative to the orbital frame (absolute rate
// omega = omega_rel + nu' beta, nu' = omega0 on a circular orbit), H = wheel momentum relative to
// the body, nu = the true anomaly (integrated on an eccentric orbit only).
#pragma once

#include <array>
#include <cstddef>

#include "model/math.hpp"

namespace basin {

// Layout: [0..2] omega_rel [rad/s], [3..5] alpha, [6..8] beta, [9..11] wheel momentum H
// relative to the body [N*m*s] (always zero for a rigid plant), [12] the true anomaly nu [rad]
// (integrated on an eccentric orbit; on a circular orbit it stays at its initial value, and the
// orbit's angle is nu(0) + omega0 t).
inline constexpr std::size_t kStateSize = 13;
inline constexpr std::size_t kNuIndex = 12;
using State = std::array<double, kStateSize>;

inline Eigen::Map<const Vec3> omega_rel_of(const State& x) {
  return Eigen::Map<const Vec3>(&x[0]);
}
inline Eigen::Map<const Vec3> alpha_of(const State& x) {
  return Eigen::Map<const Vec3>(&x[3]);
}
inline Eigen::Map<const Vec3> beta_of(const State& x) {
  return Eigen::Map<const Vec3>(&x[6]);
}
inline Eigen::Map<const Vec3> wheel_momentum_of(const State& x) {
  return Eigen::Map<const Vec3>(&x[9]);
}

// The state a rigid plant on a circular orbit actually integrates: ω1, α, β (its H stays zero
// and its ν constant, so the other four components of State carry no information). run/ steps
// this 9-component state for the ideal rigid circular loop (dynamics/closed_loop.hpp,
// RigidLoopSystem) and widens it to State for the monitor; both give the same numbers, since
// every operation of an odeint stepper is per component and the extra components' errors are 0.
inline constexpr std::size_t kRigidStateSize = 9;
using RigidState = std::array<double, kRigidStateSize>;

inline Eigen::Map<const Vec3> omega_rel_of(const RigidState& x) {
  return Eigen::Map<const Vec3>(&x[0]);
}
inline Eigen::Map<const Vec3> alpha_of(const RigidState& x) {
  return Eigen::Map<const Vec3>(&x[3]);
}
inline Eigen::Map<const Vec3> beta_of(const RigidState& x) {
  return Eigen::Map<const Vec3>(&x[6]);
}

// The first nine components of x (ω1, α, β).
inline RigidState rigid_part(const State& x) {
  RigidState r;
  for (std::size_t i = 0; i < kRigidStateSize; ++i) r[i] = x[i];
  return r;
}

// The full state of a rigid plant: H = 0 and the true anomaly ν.
inline State widen(const RigidState& r, double nu) {
  State x{};
  for (std::size_t i = 0; i < kRigidStateSize; ++i) x[i] = r[i];
  x[kNuIndex] = nu;
  return x;
}

inline State make_state(const Vec3& omega_rel, const Vec3& alpha, const Vec3& beta,
                        const Vec3& H = Vec3::Zero(), double nu = 0.0) {
  State x{};
  x[kNuIndex] = nu;
  for (int i = 0; i < 3; ++i) {
    x[static_cast<std::size_t>(i)] = omega_rel[i];
    x[static_cast<std::size_t>(3 + i)] = alpha[i];
    x[static_cast<std::size_t>(6 + i)] = beta[i];
    x[static_cast<std::size_t>(9 + i)] = H[i];
  }
  return x;
}

}  // namespace basin
