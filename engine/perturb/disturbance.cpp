#include "perturb/disturbance.hpp"

#include <cmath>

namespace basin {

void DisturbanceTorque::add_mean_external_torque(const State& x, Vec3& torque) const {
  const Vec3 a = alpha_of(x);  // orbital z (radius vector)
  const Vec3 b = beta_of(x);   // orbital y (orbit normal)
  torque += body_ + orbital_[0] * b.cross(a) + orbital_[1] * b + orbital_[2] * a;
}

void DisturbanceTorque::add_external_torque(double t, const State& x, Vec3& torque) const {
  add_mean_external_torque(x, torque);
  if (periodic_) {
    const double u = orbit_.at(t, x);
    for (int i = 0; i < 3; ++i) torque[i] += amplitude_[i] * std::cos(u + phase_[i]);
  }
}

std::vector<ParamDecl> DisturbanceKind::params() const {
  return {{"torque_body", true, "N*m", "constant disturbance torque in the body frame"},
          {"torque_orbital", true, "N*m", "constant disturbance torque in the orbital frame"},
          {"torque_periodic.amplitude", true, "N*m",
           "amplitude of a body-frame torque at orbital rate"},
          {"torque_periodic.phase_deg", true, "deg", "phase of that torque, from periapsis"}};
}

std::vector<RecordedField> DisturbanceKind::recorded() const {
  return {{"disturbance_torque_body", 3, "N*m", "constant disturbance torque, body frame"},
          {"disturbance_torque_orbital", 3, "N*m",
           "constant disturbance torque, orbital frame (x velocity, y normal, z radial)"},
          {"disturbance_torque_periodic_amplitude", 3, "N*m",
           "amplitude of the body-frame torque amplitude_i cos(u + phase_i) at orbital rate"},
          {"disturbance_torque_periodic_phase_deg", 3, "deg", "its phase from periapsis"}};
}

std::shared_ptr<const Perturbation> DisturbanceKind::make(const KindInputs& in,
                                                          std::uint64_t /*index*/, Rng* rng,
                                                          RecordSlots* slots) const {
  const Vec3 body = vector(in, "torque_body", rng, Vec3::Zero());
  const Vec3 orbital = vector(in, "torque_orbital", rng, Vec3::Zero());
  const Vec3 amplitude = vector(in, "torque_periodic.amplitude", rng, Vec3::Zero());
  const Vec3 phase_deg = vector(in, "torque_periodic.phase_deg", rng, Vec3::Zero());
  if (slots != nullptr) {
    slots->set("disturbance_torque_body", body);
    slots->set("disturbance_torque_orbital", orbital);
    slots->set("disturbance_torque_periodic_amplitude", amplitude);
    slots->set("disturbance_torque_periodic_phase_deg", phase_deg);
  }
  const OrbitAngle orbit{in.omega0, in.eccentric};
  return std::make_shared<DisturbanceTorque>(body, orbital, amplitude, phase_deg * (kPi / 180.0),
                                             orbit);
}

}  // namespace basin
