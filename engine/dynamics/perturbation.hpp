// The run-time side of a perturbation: an effect on the closed loop that the seed's model does
// not have (a disturbance torque, ...). A perturbation is one type in perturb/ that declares
// its config keys, its per-sample draws, what it records and how it acts; this interface is
// how it acts, and all the dynamics and the run know of it.
//
// Perturbed loops are a separate instantiation of the right-hand side (LoopSystem with
// kPerturbed = true, dynamics/closed_loop.hpp), so the seed's ideal loop pays nothing for the
// extension point.
#pragma once

#include <memory>
#include <vector>

#include "dynamics/state.hpp"
#include "model/keywords.hpp"

namespace basin {

class Perturbation {
 public:
  virtual ~Perturbation() = default;
  virtual const char* name() const = 0;

  // Adds the torque on the body that is not the actuators' [N*m], in body components, at
  // (t, x). It enters the body's torque balance only: it does not act on the wheels.
  virtual void add_external_torque(double /*t*/, const State& /*x*/, Vec3& /*torque*/) const {}

  // True when the law's Lyapunov rate (V' = −kd|ω1|² for law 1.4) still holds with this
  // perturbation active, so that the V-certificate may stop runs. False is always safe.
  virtual bool keeps_certificate(Law /*law*/) const { return false; }

  // True when the relative equilibria are still the critical points of the seed's potential U
  // (so Morse indices may come from U's Hessian). False is always safe: the equilibria are
  // then found from the full rest condition and classified by the stiffness.
  virtual bool keeps_potential(Law /*law*/) const { return false; }
};

// The perturbations active in one run, shared by the loop and its copies.
struct PerturbationSet {
  std::vector<std::shared_ptr<const Perturbation>> items;

  bool empty() const { return items.empty(); }
  void add_external_torque(double t, const State& x, Vec3& torque) const {
    for (const auto& p : items) p->add_external_torque(t, x, torque);
  }
  bool keeps_certificate(Law law) const {
    for (const auto& p : items)
      if (!p->keeps_certificate(law)) return false;
    return true;
  }
  bool keeps_potential(Law law) const {
    for (const auto& p : items)
      if (!p->keeps_potential(law)) return false;
    return true;
  }
};

}  // namespace basin
