// The plant and the controller's parameters of one run, and the constants of the closed loop
// precomputed from them once per run.
#pragma once

#include <cmath>

#include "model/keywords.hpp"
#include "model/math.hpp"

namespace basin {

// The plant. For a rigid satellite `inertia` is Θ and `wheel_inertia` is zero. For the
// gyrostat of seed §2 `inertia` is Θ*, the total inertia including the wheels, and
// `wheel_inertia` holds the axial inertias I of the three wheels on the body axes.
struct Plant {
  double omega0 = 1.0;                // orbital rate [rad/s]; the mean motion of an eccentric orbit
  double eccentricity = 0.0;          // e, 0 <= e < 1
  Mat3 inertia = Mat3::Identity();    // Θ or Θ* [kg*m^2], symmetric positive definite
  Vec3 wheel_inertia = Vec3::Zero();  // I [kg*m^2]
  bool has_wheels = false;
};

// The controller: its law, target axes, gains and its model Θ̂ (or Θ̂*) of the inertia.
struct Controller {
  Law law = Law::full_state;
  Vec3 n = Vec3::UnitZ();                 // body axis to align with alpha
  Vec3 m = Vec3::UnitY();                 // body axis to align with beta
  double lambda = 13.0;                   // λ = K ω0² [N*m] (kDefaultGainK at ω0 = 1)
  double kd = 1.0;                        // damping gain [N*m*s]
  double kp = 13.0;                       // attitude gain of the quaternion PD law [N*m]
  Mat3 model_inertia = Mat3::Identity();  // Θ̂ [kg*m^2]
};

// Everything of the closed loop that does not depend on the state, computed once, so that a
// right-hand side evaluation is a few dozen flops and allocates nothing. The laws read it.
struct LoopConstants {
  double w0 = 1.0, w0sq = 1.0, lambda = 0.0, kd = 0.0, kp = 0.0;
  bool has_wheels = false;
  // An eccentric orbit (e > 0): the plant's orbital rate ν' and gravity-gradient coefficient
  // vary with the true anomaly ν (closed_loop.hpp, plant_rhs); the laws keep using ω0.
  bool eccentric = false;
  double e = 0.0;
  double ecc_rate = 0.0;          // ω0 / (1 − e²)^{3/2}: ν' = ecc_rate (1 + e cos ν)²
  double ecc_gg = 0.0;            // 3ω0² / (1 − e²)³: 3μ/r³ = ecc_gg (1 + e cos ν)³
  Mat3 theta = Mat3::Identity();  // Θ or Θ* (plant)
  Mat3 J = Mat3::Identity();  // Θ* − I, the inertia the body rate sees (Θ for a rigid plant)
  Mat3 J_inv = Mat3::Identity();
  Vec3 I = Vec3::Zero();  // wheel axial inertias (zero for a rigid plant)
  Vec3 model_n = Vec3::Zero(), model_m = Vec3::Zero();  // Θ̂n, Θ̂m
  Mat3 model_theta = Mat3::Identity();                  // Θ̂
  Vec3 n = Vec3::UnitZ(), m = Vec3::UnitY();

  LoopConstants() = default;
  LoopConstants(const Plant& plant, const Controller& control) {
    w0 = plant.omega0;
    w0sq = w0 * w0;
    has_wheels = plant.has_wheels;
    theta = plant.inertia;
    I = plant.has_wheels ? plant.wheel_inertia : Vec3::Zero();
    J = theta;
    J.diagonal() -= I;
    J_inv = J.inverse();
    model_n = control.model_inertia * control.n;
    model_m = control.model_inertia * control.m;
    n = control.n;
    m = control.m;
    lambda = control.lambda;
    kd = control.kd;
    kp = control.kp;
    model_theta = control.model_inertia;
    e = plant.eccentricity;
    eccentric = e > 0.0;
    const double one_minus_e2 = 1.0 - e * e;
    ecc_rate = w0 / (one_minus_e2 * std::sqrt(one_minus_e2));
    ecc_gg = 3.0 * w0sq / (one_minus_e2 * one_minus_e2 * one_minus_e2);
  }
};

}  // namespace basin
