#include "perturb/disturbance.hpp"

namespace basin {

void DisturbanceTorque::add_external_torque(double /*t*/, const State& x, Vec3& torque) const {
  const Vec3 a = alpha_of(x);  // orbital z (radius vector)
  const Vec3 b = beta_of(x);   // orbital y (orbit normal)
  torque += body_ + orbital_[0] * b.cross(a) + orbital_[1] * b + orbital_[2] * a;
}

std::vector<ParamDecl> DisturbanceKind::params() const {
  return {{"torque_body", true, "N*m", "constant disturbance torque in the body frame"},
          {"torque_orbital", true, "N*m", "constant disturbance torque in the orbital frame"}};
}

std::vector<RecordedField> DisturbanceKind::recorded() const {
  return {{"disturbance_torque_body", 3, "N*m", "constant disturbance torque, body frame"},
          {"disturbance_torque_orbital", 3, "N*m",
           "constant disturbance torque, orbital frame (x velocity, y normal, z radial)"}};
}

std::shared_ptr<const Perturbation> DisturbanceKind::make(const StudyConfig& cfg,
                                                          std::uint64_t /*index*/, Rng* rng,
                                                          double* slots) const {
  const Vec3 body = vector(cfg, "torque_body", rng, Vec3::Zero());
  const Vec3 orbital = vector(cfg, "torque_orbital", rng, Vec3::Zero());
  if (slots != nullptr) {
    for (int i = 0; i < 3; ++i) {
      slots[i] = body[i];
      slots[3 + i] = orbital[i];
    }
  }
  return std::make_shared<DisturbanceTorque>(body, orbital);
}

}  // namespace basin
