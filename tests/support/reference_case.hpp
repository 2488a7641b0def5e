// The reference case of docs/MODEL.md#reference-case, for the physics tests: Θ = diag(4, 5, 6)
// kg·m², ω0 = 1, K = 13 (λ = K ω0²), kd = 1, target n = e3, m = e2, exact model.
#pragma once

#include "dynamics/plant.hpp"

namespace basin::test {

inline Plant reference_plant() {
  Plant p;
  p.omega0 = 1.0;
  p.inertia = Vec3(4.0, 5.0, 6.0).asDiagonal();
  return p;
}

inline Controller reference_control(Law law = Law::full_state, double K = 13.0) {
  Controller c;
  c.law = law;
  c.n = Vec3::UnitZ();
  c.m = Vec3::UnitY();
  c.lambda = K;  // ω0 = 1
  c.kd = 1.0;
  c.model_inertia = reference_plant().inertia;
  return c;
}

}  // namespace basin::test
