// A baseline to compare the seed's laws with: quaternion-feedback PD control with
// gyroscopic and gravity-gradient compensation, the standard law of the textbooks (B. Wie,
// "Space Vehicle Dynamics and Control", AIAA, 2nd ed. 2008, §7.3: u = −K q_e − C ω plus the
// decoupling terms; and Wie, Weiss & Arapostathis, "Quaternion feedback regulator for
// spacecraft eigenaxis rotations", J. Guidance 12(3), 1989). In basin's coordinates:
//
//   M = 2 kp sgn(q0) q_v − kd ω1 + ω×Θ̂ω − 3ω0² α×Θ̂α,      ω = ω1 + ω0 β
//
// where (q0, q_v) is the unit quaternion of the attitude error R = [α β α×β][n m n×m]ᵀ
// (α = R n, β = R m: R = I at the target, and its rotation vector δθ obeys δθ' = −ω1 near
// it, dynamics/equilibria.hpp). For small errors 2 sgn(q0) q_v = δθ, so kp is the attitude
// stiffness [N*m/rad] and the linearised loop is J δθ'' + kd δθ' + kp δθ = 0 (up to the ω0
// coupling). The compensation cancels the gyroscopic and gravity-gradient torques of the
// model Θ̂ (exact with Θ̂ = Θ on a circular orbit), so the target is the only rest attitude.
//
// The sign rule sgn(q0) (the reference's "shortest rotation": q and −q are the same attitude)
// makes the law discontinuous on the surface q0 = 0 (errors of 180°): that is how it escapes
// the topological obstruction that gives the seed's continuous laws their other equilibria,
// and it is also why noise near q0 = 0 makes it chatter (and a run may unwind). sgn(0) is +1.
// Gains: control.kp (default λ = K ω0², the seed's stiffness scale) and control.kd.
//
// On a gyrostat plant (plant.model = "gyrostat") the three wheels on the body axes realise M:
// their motors exert M on the body and −M on the wheels (H' = −M − I ω'), through the wheel
// torque and momentum limits of [actuator], and the law adds ω×H, the compensation of the
// wheels' gyroscopic torque −ω×H, so that with an exact model Θ̂ = Θ* the loop is the rigid
// one's. The wheels exchange momentum with the body only: the total angular momentum
// Θ*ω + H changes by the external torques alone.
#pragma once

#include <Eigen/Geometry>
#include <limits>

#include "dynamics/plant.hpp"

namespace basin {

struct QuaternionPdLaw {
  static constexpr Law id = Law::quaternion_pd;
  static constexpr const char* equation = "(PD, Wie 2008 §7.3)";
  static constexpr bool kSeedTerms = false;   // its torque is all its own
  static constexpr bool kContinuous = false;  // a continuous feedback
  static constexpr bool needs_wheels = false;
  // On a gyrostat plant the wheels realise its torque (their motors exert M on the body and
  // −M on the wheels) and it compensates their gyroscopic coupling ω×H too (H from the
  // wheels' tachometers).
  static constexpr bool drives_wheels = true;
  // Not the seed's V: its V' is not −kd|ω1|², so no seed certificate; and with the sign rule
  // the closed loop is discontinuous, so its rest points are not the critical points of U.
  static constexpr bool has_lyapunov = false;
  static constexpr bool certificate = false;
  static constexpr bool potential_equilibria = false;
  // It measures ω1 (a rate gyro) and the attitude.
  static constexpr bool measures_beta_rate = false;

  static void add_torque(const LoopConstants& c, Vec3& M, const Vec3& w1, const Vec3& a,
                         const Vec3& b, const Vec3& H) {
    Mat3 body_axes, target_axes;
    body_axes << a, b, a.cross(b);
    target_axes << c.n, c.m, c.n.cross(c.m);
    const Eigen::Quaterniond q(Mat3(body_axes * target_axes.transpose()));
    const double sign = q.w() >= 0.0 ? 1.0 : -1.0;
    const Vec3 w = w1 + c.w0 * b;
    M += 2.0 * c.kp * sign * q.vec() - c.kd * w1 + w.cross(c.model_theta * w) -
         3.0 * c.w0sq * a.cross(c.model_theta * a);
    if (c.has_wheels) M += w.cross(H);  // the plant's −ω×H, with Θ̂ = Θ̂* the total inertia
  }
  // No Lyapunov rate of the seed's kind: NaN.
  static double lyapunov_rate(const LoopConstants& /*c*/, const Vec3& /*w1*/, const Vec3& /*b*/) {
    return std::numeric_limits<double>::quiet_NaN();
  }
};

}  // namespace basin
