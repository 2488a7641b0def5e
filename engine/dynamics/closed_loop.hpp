// Closed-loop right-hand sides of the seed's three control laws (Saakyan 1979), in the
// vector form of SPEC §1. Everything here is pure math over a fixed-size state: no heap,
// no I/O, no configuration types. This is the hot loop of every study.
//
// Frames: all vectors are body-frame components. alpha = unit vector of the orbital z axis
// (radius vector), beta = unit vector of the orbital y axis (orbit normal), omega_rel =
// body rate relative to the orbital frame, absolute rate omega = omega_rel + omega0 beta.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <cstdint>

namespace basin {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline constexpr double kPi = 3.14159265358979323846;

// State layout: [0..2] omega_rel [rad/s], [3..5] alpha, [6..8] beta, [9..11] wheel momentum H
// relative to the body [N*m*s] (always zero for a rigid plant).
inline constexpr std::size_t kStateSize = 12;
using State = std::array<double, kStateSize>;

inline Eigen::Map<const Vec3> omega_rel_of(const State& x) { return Eigen::Map<const Vec3>(&x[0]); }
inline Eigen::Map<const Vec3> alpha_of(const State& x) { return Eigen::Map<const Vec3>(&x[3]); }
inline Eigen::Map<const Vec3> beta_of(const State& x) { return Eigen::Map<const Vec3>(&x[6]); }
inline Eigen::Map<const Vec3> wheel_momentum_of(const State& x) { return Eigen::Map<const Vec3>(&x[9]); }

inline State make_state(const Vec3& omega_rel, const Vec3& alpha, const Vec3& beta,
                        const Vec3& H = Vec3::Zero()) {
  State x{};
  for (int i = 0; i < 3; ++i) {
    x[static_cast<std::size_t>(i)] = omega_rel[i];
    x[static_cast<std::size_t>(3 + i)] = alpha[i];
    x[static_cast<std::size_t>(6 + i)] = beta[i];
    x[static_cast<std::size_t>(9 + i)] = H[i];
  }
  return x;
}

enum class Law : std::uint8_t { full_state = 0, rate_free = 1, gyrostat = 2 };

inline const char* law_name(Law law) {
  switch (law) {
    case Law::full_state: return "full_state";
    case Law::rate_free: return "rate_free";
    case Law::gyrostat: return "gyrostat";
  }
  return "?";
}

// The plant. For a rigid satellite `inertia` is Θ and `wheel_inertia` is zero. For the
// gyrostat of seed §2 `inertia` is Θ*, the total inertia including the wheels, and
// `wheel_inertia` holds the axial inertias I of the three wheels on the body axes.
struct Plant {
  double omega0 = 1.0;         // orbital rate [rad/s]
  Mat3 inertia = Mat3::Identity();  // Θ or Θ* [kg*m^2], symmetric positive definite
  Vec3 wheel_inertia = Vec3::Zero();  // I [kg*m^2]
  bool has_wheels = false;
};

// The controller: its law, target axes, gains and its model Θ̂ (or Θ̂*) of the inertia.
struct Controller {
  Law law = Law::full_state;
  Vec3 n = Vec3::UnitZ();  // body axis to align with alpha
  Vec3 m = Vec3::UnitY();  // body axis to align with beta
  double lambda = 13.0;    // λ = K ω0² [N*m]
  double kd = 1.0;         // damping gain [N*m*s]
  Mat3 model_inertia = Mat3::Identity();  // Θ̂ [kg*m^2]
};

// The closed loop, with everything that does not depend on the state precomputed once so
// that one right-hand side evaluation is a few dozen flops and allocates nothing.
class ClosedLoop {
 public:
  ClosedLoop() : ClosedLoop(Plant{}, Controller{}) {}
  ClosedLoop(const Plant& plant, const Controller& control) : plant_(plant), control_(control) {
    const double w0 = plant.omega0;
    w0_ = w0;
    w0sq_ = w0 * w0;
    theta_ = plant.inertia;
    I_ = plant.has_wheels ? plant.wheel_inertia : Vec3::Zero();
    J_ = theta_;
    J_.diagonal() -= I_;  // Θ* − I, the inertia the body rate sees (Θ for a rigid plant)
    J_inv_ = J_.inverse();
    model_n_ = control.model_inertia * control.n;
    model_m_ = control.model_inertia * control.m;
    n_ = control.n;
    m_ = control.m;
    lambda_ = control.lambda;
    kd_ = control.kd;
    law_ = control.law;
  }

  const Plant& plant() const { return plant_; }
  const Controller& controller() const { return control_; }
  const Mat3& body_inertia() const { return J_; }  // Θ* − I

  // The torque M the actuators exert on the body.
  Vec3 torque(const Vec3& w1, const Vec3& a, const Vec3& b, const Vec3& H) const {
    // Terms common to the three laws: −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β.
    Vec3 M = -3.0 * w0sq_ * a.cross(model_n_) + w0sq_ * b.cross(model_m_) + lambda_ * m_.cross(b);
    switch (law_) {
      case Law::full_state:  // eq. (1.4)
        M -= kd_ * w1;
        break;
      case Law::rate_free: {  // eq. (1.21): uses the measured β' = β×ω1 instead of ω1
        const Vec3 beta_dot = b.cross(w1);
        M += kd_ * b.cross(beta_dot);
        break;
      }
      case Law::gyrostat:  // eq. (2.5)
        M += -kd_ * w1 - w0_ * I_.cwiseProduct(b.cross(w1)) + w0_ * b.cross(H);
        break;
    }
    return M;
  }

  // dx/dt. The rigid body is the gyrostat with I = 0 and H ≡ 0: −ω×Θω expands to the four
  // gyroscopic terms of eq. (1.3).
  void operator()(const State& x, State& dxdt, double /*t*/) const {
    const Vec3 w1 = omega_rel_of(x);
    const Vec3 a = alpha_of(x);
    const Vec3 b = beta_of(x);
    const Vec3 H = wheel_momentum_of(x);
    const Vec3 M = torque(w1, a, b, H);
    const Vec3 b_cross_w1 = b.cross(w1);
    const Vec3 w = w1 + w0_ * b;  // absolute rate
    // (Θ*−I) ω1' = M − ω0(Θ*−I)(β×ω1) − ω×Θ*ω − ω×H + 3ω0² α×Θ*α   (eqs. 1.3, §2)
    const Vec3 rhs = M - w.cross(theta_ * w + H) + 3.0 * w0sq_ * a.cross(theta_ * a);
    const Vec3 w1_dot = J_inv_ * rhs - w0_ * b_cross_w1;
    const Vec3 a_dot = a.cross(w1);
    for (int i = 0; i < 3; ++i) {
      const auto k = static_cast<std::size_t>(i);
      dxdt[k] = w1_dot[i];
      dxdt[3 + k] = a_dot[i];
      dxdt[6 + k] = b_cross_w1[i];
    }
    if (plant_.has_wheels) {
      // H' = −M − I(ω1' + ω0 β×ω1): the motors' reaction on the wheels.
      const Vec3 H_dot = -M - I_.cwiseProduct(w1_dot + w0_ * b_cross_w1);
      for (int i = 0; i < 3; ++i) dxdt[9 + static_cast<std::size_t>(i)] = H_dot[i];
    } else {
      dxdt[9] = dxdt[10] = dxdt[11] = 0.0;
    }
  }

  // Potential part U of the Lyapunov function (plant inertia, exact model):
  //   2U = 3ω0²(α−n)ᵀΘ(α−n) + (β−m)ᵀ(λE − ω0²Θ)(β−m)
  // With Θ* in place of Θ this is also the gyrostat's (seed §2).
  double potential(const Vec3& a, const Vec3& b) const {
    const Vec3 da = a - n_;
    const Vec3 db = b - m_;
    return 0.5 * (3.0 * w0sq_ * da.dot(theta_ * da) - w0sq_ * db.dot(theta_ * db) +
                  lambda_ * db.squaredNorm());
  }

  // V = ½ ω1ᵀ(Θ*−I)ω1 + U.
  double lyapunov(const State& x) const {
    const Vec3 w1 = omega_rel_of(x);
    return 0.5 * w1.dot(J_ * w1) + potential(alpha_of(x), beta_of(x));
  }

  // The seed's claimed V' (exact model): −kd|ω1|², or −kd|ω1×β|² for rate_free.
  double lyapunov_rate_claimed(const State& x) const {
    const Vec3 w1 = omega_rel_of(x);
    if (law_ == Law::rate_free) return -kd_ * w1.cross(Vec3(beta_of(x))).squaredNorm();
    return -kd_ * w1.squaredNorm();
  }

  // The coefficients c_a, c_b of the lower bound 2U ≥ c_a|α−n|² + c_b|β−m|², from the
  // extreme eigenvalues of Θ: c_a = 3ω0² θ_min, c_b = λ − ω0² θ_max. c_b > 0 is the seed's
  // condition (1.6) K > max(A, B, C).
  std::pair<double, double> potential_bound_coefficients() const {
    Eigen::SelfAdjointEigenSolver<Mat3> es(theta_, Eigen::EigenvaluesOnly);
    const Vec3 ev = es.eigenvalues();
    return {3.0 * w0sq_ * ev.minCoeff(), lambda_ - w0sq_ * ev.maxCoeff()};
  }

 private:
  Plant plant_;
  Controller control_;
  double w0_ = 1.0, w0sq_ = 1.0, lambda_ = 0.0, kd_ = 0.0;
  Law law_ = Law::full_state;
  Mat3 theta_, J_, J_inv_;
  Vec3 I_, model_n_, model_m_, n_, m_;
};

// Robust angle between two vectors: atan2(|a×b|, a·b). Never acos of a dot product.
inline double angle_between(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace basin
