#include "perturb/actuator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace basin {

unsigned ActuatorLimit::limit_torque(const State& x, Vec3& M) const {
  unsigned acted = 0;
  const auto clip = [&](double limit) {
    for (int i = 0; i < 3; ++i) {
      if (std::abs(M[i]) > limit) {
        M[i] = std::copysign(limit, M[i]);
        acted |= kTorqueLimited;
      }
    }
  };
  if (std::isfinite(limits_.torque_max)) clip(limits_.torque_max);
  if (std::isfinite(limits_.torque_max_norm)) {
    const double norm = M.norm();
    if (norm > limits_.torque_max_norm) {
      M *= limits_.torque_max_norm / norm;
      acted |= kTorqueLimited;
    }
  }
  if (std::isfinite(limits_.wheel_torque_max)) clip(limits_.wheel_torque_max);
  if (std::isfinite(limits_.wheel_momentum_max)) {
    const Vec3 H = wheel_momentum_of(x);
    const double h_max = limits_.wheel_momentum_max;
    for (int i = 0; i < 3; ++i) {
      // The motor's torque on wheel i is −M_i; it speeds the wheel up when it has H_i's sign.
      if (-M[i] * H[i] <= 0.0) continue;
      const double room = (h_max - std::abs(H[i])) / (kMomentumRamp * h_max);
      if (room >= 1.0) continue;
      M[i] *= std::max(0.0, room);
      acted |= kMomentumLimited;
    }
  }
  return acted;
}

std::vector<ParamDecl> ActuatorKind::params() const {
  return {{"torque_max", false, "N*m", "per-axis limit of the applied torque", 0.0, true},
          {"torque_max_norm", false, "N*m", "limit of the applied torque's norm", 0.0, true},
          {"wheel_torque_max", false, "N*m", "gyrostat: per-wheel motor torque limit", 0.0, true},
          {"wheel_momentum_max", false, "N*m*s", "gyrostat: per-wheel momentum limit", 0.0, true}};
}

std::vector<RecordedField> ActuatorKind::recorded() const {
  return {{"actuator_torque_max", 1, "N*m", "per-axis torque limit (inf: none)"},
          {"actuator_torque_max_norm", 1, "N*m", "torque norm limit (inf: none)"},
          {"actuator_wheel_torque_max", 1, "N*m", "per-wheel motor torque limit (inf: none)"},
          {"actuator_wheel_momentum_max", 1, "N*m*s", "per-wheel momentum limit (inf: none)"}};
}

std::vector<ConfigIssue> ActuatorKind::validate(const StudyConfig& cfg) const {
  std::vector<ConfigIssue> out;
  for (const char* wheel : {"wheel_torque_max", "wheel_momentum_max"}) {
    if (!cfg.gyrostat && cfg.find_param(key(wheel)) != nullptr)
      out.push_back({key(wheel), fmt::format("{} limits the wheels of a gyrostat; this plant has "
                                             "none (set plant.model = \"gyrostat\", with "
                                             "control.law = \"gyrostat\" or \"quaternion_pd\", "
                                             "or remove the key)",
                                             key(wheel))});
  }
  return out;
}

std::shared_ptr<const Perturbation> ActuatorKind::make(const KindInputs& in,
                                                       std::uint64_t /*index*/, Rng* rng,
                                                       RecordSlots* slots) const {
  ActuatorLimits l;
  l.torque_max = scalar(in, "torque_max", rng, kInf);
  l.torque_max_norm = scalar(in, "torque_max_norm", rng, kInf);
  l.wheel_torque_max = scalar(in, "wheel_torque_max", rng, kInf);
  l.wheel_momentum_max = scalar(in, "wheel_momentum_max", rng, kInf);
  if (slots != nullptr) {
    slots->set("actuator_torque_max", l.torque_max);
    slots->set("actuator_torque_max_norm", l.torque_max_norm);
    slots->set("actuator_wheel_torque_max", l.wheel_torque_max);
    slots->set("actuator_wheel_momentum_max", l.wheel_momentum_max);
  }
  return std::make_shared<ActuatorLimit>(l);
}

}  // namespace basin
