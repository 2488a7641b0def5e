// [actuator]: what the actuators can deliver. The controller commands the law's torque M; the
// actuators apply it through these limits, in this order (each optional):
//
//   torque_max          [N*m]    per body axis: each component of M is clipped to ±torque_max
//   torque_max_norm     [N*m]    M is scaled down to this norm, its direction kept
//   wheel_torque_max    [N*m]    gyrostat: per wheel motor; the motor of the wheel on body
//                                axis i exerts M_i on the body and −M_i on its wheel, so M_i
//                                is clipped to ±wheel_torque_max
//   wheel_momentum_max  [N*m*s]  gyrostat: per wheel. A wheel at its momentum limit cannot
//                                absorb more along its axis: the motor torque that would speed
//                                it up further (−M_i of the sign of H_i) falls linearly to zero
//                                over the last 1% of the range, |H_i| from 0.99 to 1 times the
//                                limit (a torque–speed limit, as a motor's back-EMF gives), and
//                                is zero beyond it. A hard cut-off would make the right-hand
//                                side discontinuous at the limit and the integrator chatter on
//                                it; the 1% ramp keeps it Lipschitz. Torque that slows the
//                                wheel down is never limited by it.
//
// Every limit is a scalar parameter: a literal, or a distribution drawn once per run from the
// perturbation's own stream (in the order above); unset limits record +inf. Saturation breaks
// the seed's V' = −kd|ω1|² and may remove or move rest points whose holding torque exceeds a
// limit, so it keeps neither the V-certificate nor the potential analysis.
#pragma once

#include "perturb/perturbation_kind.hpp"

namespace basin {

struct ActuatorLimits {
  double torque_max = kInf;
  double torque_max_norm = kInf;
  double wheel_torque_max = kInf;
  double wheel_momentum_max = kInf;
};

// The share of the last part of the momentum range over which the speeding-up torque ramps
// down to zero.
inline constexpr double kMomentumRamp = 0.01;

class ActuatorLimit final : public Perturbation {
 public:
  explicit ActuatorLimit(const ActuatorLimits& limits) : limits_(limits) {}
  const char* name() const override { return "actuator"; }
  unsigned limit_torque(const State& x, Vec3& torque) const override;
  bool describe_for_lanes(LanePerturbations& out) const override {
    out.torque_max = limits_.torque_max;
    out.torque_max_norm = limits_.torque_max_norm;
    out.wheel_torque_max = limits_.wheel_torque_max;
    out.wheel_momentum_max = limits_.wheel_momentum_max;
    out.momentum_ramp = kMomentumRamp;
    return true;
  }
  const ActuatorLimits& limits() const { return limits_; }

 private:
  ActuatorLimits limits_;
};

class ActuatorKind final : public PerturbationKind {
 public:
  const char* section() const override { return "actuator"; }
  std::vector<ParamDecl> params() const override;
  Stream stream() const override { return Stream::actuator; }
  std::vector<RecordedField> recorded() const override;
  std::vector<ConfigIssue> validate(const StudyConfig& cfg) const override;
  std::shared_ptr<const Perturbation> make(const KindInputs& in, std::uint64_t index, Rng* rng,
                                           RecordSlots* slots) const override;
};

}  // namespace basin
