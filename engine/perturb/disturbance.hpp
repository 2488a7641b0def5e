// [disturbance]: constant torques on the body that the controller does not know of.
//
//   torque_body     [N*m]  constant in the body frame (e.g. a thruster leak, a magnetic
//                          residual dipole in a fixed field direction)
//   torque_orbital  [N*m]  constant in the orbital frame (x along the orbital velocity, y the
//                          orbit normal, z the radius vector); in body components
//                          T = T_x (β×α) + T_y β + T_z α
//
// Each is a 3-vector parameter: a literal, or per-component distributions drawn once per run
// from the perturbation's own stream (body first, then orbital). It records both as drawn.
// A disturbance breaks the seed's V' = −kd|ω1|² and moves the rest points away from the
// critical points of U, so it keeps neither the V-certificate nor the potential analysis:
// `basin equilibria` then solves the full rest condition.
#pragma once

#include "perturb/perturbation_kind.hpp"

namespace basin {

// The run-time perturbation.
class DisturbanceTorque final : public Perturbation {
 public:
  DisturbanceTorque(const Vec3& body, const Vec3& orbital) : body_(body), orbital_(orbital) {}
  const char* name() const override { return "disturbance"; }
  void add_external_torque(double t, const State& x, Vec3& torque) const override;
  const Vec3& body() const { return body_; }
  const Vec3& orbital() const { return orbital_; }

 private:
  Vec3 body_, orbital_;
};

class DisturbanceKind final : public PerturbationKind {
 public:
  const char* section() const override { return "disturbance"; }
  std::vector<ParamDecl> params() const override;
  std::uint64_t stream() const override { return 100; }
  std::vector<RecordedField> recorded() const override;
  std::shared_ptr<const Perturbation> make(const StudyConfig& cfg, std::uint64_t index, Rng* rng,
                                           double* slots) const override;
};

}  // namespace basin
