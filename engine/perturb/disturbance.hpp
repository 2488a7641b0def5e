// [disturbance]: constant torques on the body that the controller does not know of.
//
//   torque_body     [N*m]  constant in the body frame (e.g. a thruster leak, a magnetic
//                          residual dipole in a fixed field direction)
//   torque_orbital  [N*m]  constant in the orbital frame (x along the orbital velocity, y the
//                          orbit normal, z the radius vector); in body components
//                          T = T_x (β×α) + T_y β + T_z α
//
//   torque_periodic = { amplitude = [..], phase_deg = [..] }
//                   [N*m], [deg]  a torque at orbital rate in the body frame (solar pressure,
//                          magnetic residuals): T_i = amplitude_i cos(u + phase_i), u the
//                          orbit's angle from periapsis (the true anomaly ν; ν(0) + ω0 t on a
//                          circular orbit)
//
// Each is a 3-vector parameter: a literal, or per-component distributions drawn once per run
// from the perturbation's own stream (body, orbital, amplitude, phase, in that order; a key not
// set draws nothing). It records all four as drawn.
// A disturbance breaks the seed's V' = −kd|ω1|² and moves the rest points away from the
// critical points of U, so it keeps neither the V-certificate nor the potential analysis:
// `basin equilibria` then solves the full rest condition.
#pragma once

#include "perturb/perturbation_kind.hpp"

namespace basin {

// The run-time perturbation.
// The orbit's angle u(t, x) that a periodic torque follows: the integrated true anomaly on an
// eccentric orbit, ν(0) + ω0 t on a circular one.
struct OrbitAngle {
  double omega0 = 1.0;
  bool eccentric = false;
  double at(double t, const State& x) const {
    return eccentric ? x[kNuIndex] : x[kNuIndex] + omega0 * t;
  }
};

class DisturbanceTorque final : public Perturbation {
 public:
  DisturbanceTorque(const Vec3& body, const Vec3& orbital,
                    const Vec3& periodic_amplitude = {0, 0, 0},
                    const Vec3& periodic_phase = {0, 0, 0}, const OrbitAngle& orbit = {})
      : body_(body),
        orbital_(orbital),
        amplitude_(periodic_amplitude),
        phase_(periodic_phase),
        orbit_(orbit),
        periodic_(periodic_amplitude != Vec3::Zero()) {}
  const char* name() const override { return "disturbance"; }
  void add_external_torque(double t, const State& x, Vec3& torque) const override;
  // The periodic torque averages to zero over the orbit's angle u: only the constant ones set
  // the rest points.
  void add_mean_external_torque(const State& x, Vec3& torque) const override;
  double forcing_period() const override { return periodic_ ? kTwoPi / orbit_.omega0 : 0.0; }
  bool describe_for_lanes(LanePerturbations& out) const override {
    out.torque_body = body_;
    out.torque_orbital = orbital_;
    out.periodic_amplitude = periodic_ ? amplitude_ : Vec3::Zero();
    out.periodic_phase = phase_;
    out.periodic_omega0 = orbit_.omega0;
    out.periodic_eccentric = orbit_.eccentric;
    return true;
  }
  const Vec3& body() const { return body_; }
  const Vec3& orbital() const { return orbital_; }

 private:
  Vec3 body_, orbital_, amplitude_, phase_;  // phase [rad]
  OrbitAngle orbit_;
  bool periodic_;
};

class DisturbanceKind final : public PerturbationKind {
 public:
  const char* section() const override { return "disturbance"; }
  std::vector<ParamDecl> params() const override;
  Stream stream() const override { return Stream::disturbance; }
  std::vector<RecordedField> recorded() const override;
  std::shared_ptr<const Perturbation> make(const KindInputs& in, std::uint64_t index, Rng* rng,
                                           RecordSlots* slots) const override;
};

}  // namespace basin
