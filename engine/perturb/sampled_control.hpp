// [control] period, delay: sampled-data control with a zero-order hold.
//
//   period  [s]  the controller samples the (measured) state at t_k = k·period and computes
//                its torque once per sample; absent or 0: continuous control
//   delay   [s]  from sampling to actuation, 0 <= delay <= period: the torque of sample k acts
//                on [t_k + delay, t_{k+1} + delay); before t_0 + delay the torque is zero
//
// The run integrates piecewise between the samples and switches, restarting the stepper at
// each (run/run.cpp, SampledControl), so a sampled run is exact and not an artefact of the
// step sizes. Both are scalar parameters (a literal or a per-run distribution; recorded as
// drawn). A sampled loop has the continuous loop's rest points (a held constant torque is the
// same torque), but its stability is that of a discrete-time map and its Lyapunov function
// need not decrease between samples: it keeps neither the V-certificate nor the potential
// analysis. With period = 0 it is the continuous loop exactly, and keeps both.
#pragma once

#include "perturb/perturbation_kind.hpp"

namespace basin {

class SampledControlTiming final : public Perturbation {
 public:
  explicit SampledControlTiming(const ControlTiming& timing) : timing_(timing) {}
  const char* name() const override { return "sampled_control"; }
  ControlTiming timing() const override { return timing_; }
  bool describe_for_lanes(LanePerturbations& out) const override {
    out.timing = timing_;
    return true;
  }
  bool keeps_certificate(Law /*law*/) const override { return !timing_.sampled(); }
  bool keeps_potential(Law /*law*/) const override { return !timing_.sampled(); }

 private:
  ControlTiming timing_;
};

class SampledControlKind final : public PerturbationKind {
 public:
  const char* section() const override { return "control"; }
  std::vector<ParamDecl> params() const override;
  Stream stream() const override { return Stream::control_timing; }
  std::vector<RecordedField> recorded() const override;
  std::vector<ConfigIssue> validate(const StudyConfig& cfg) const override;
  std::shared_ptr<const Perturbation> make(const KindInputs& in, std::uint64_t index, Rng* rng,
                                           RecordSlots* slots) const override;
};

}  // namespace basin
