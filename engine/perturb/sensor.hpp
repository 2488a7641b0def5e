// [sensor]: what the controller's sensors get wrong. Needs sampled-data control
// (control.period > 0): noise is drawn fresh at every control sample.
//
//   attitude_noise_deg  [deg]    1-sigma per axis: at sample k the measured attitude is the
//                                true one turned by a small rotation exp([δθ]×), δθ ~ N(0, σ²I);
//                                the measured α and β are exp([δθ]×)α and exp([δθ]×)β
//   rate_noise          [rad/s]  1-sigma per axis: measured ω1 = ω1 + rate_bias + N(0, σ²I)
//   rate_bias           [rad/s]  3-vector, constant for a run
//
// The sigmas and the bias are parameters (a literal or a per-run distribution, from the
// perturbation's own stream 103, in the order above). The noise of control step k comes from
// Philox stream 104 with substream k: six normals, δθ first, then the rate noise, so it is a
// pure function of (seed, sample, k), independent of threads and of the step sizes, and
// `basin replay` reproduces it bit for bit. A sigma of 0 adds nothing (not even a rounding):
// zero noise is the noise-free run exactly.
//
// The rate-free law (1.21) has no gyro: it reads β' as the difference of its last two attitude
// samples (run/run.cpp, SampledControl), so attitude noise enters it amplified by about
// √2/period, and rate_noise and rate_bias cannot apply (the config reader refuses them).
// The wheel momentum H (tachometers) is measured exactly.
#pragma once

#include "perturb/perturbation_kind.hpp"

namespace basin {

struct SensorErrors {
  double attitude_sigma = 0.0;  // [rad]
  double rate_sigma = 0.0;      // [rad/s]
  Vec3 rate_bias = Vec3::Zero();
};

class SensorNoise final : public Perturbation {
 public:
  SensorNoise(const SensorErrors& e, std::uint64_t seed, std::uint64_t index)
      : e_(e), seed_(seed), index_(index) {}
  const char* name() const override { return "sensor"; }
  void measure(std::uint64_t step, Measurement& y) const override;
  void steady_measurement(Measurement& y) const override { y.omega_rel += e_.rate_bias; }
  bool stochastic() const override { return e_.attitude_sigma > 0.0 || e_.rate_sigma > 0.0; }
  // measure() adds the bias and, with noise, draws: the lane driver then calls it per sample.
  bool describe_for_lanes(LanePerturbations& out) const override {
    out.rate_bias = e_.rate_bias;
    out.measure_is_bias = !stochastic();
    return true;
  }
  // A constant rate bias still lets a run come to rest, but moves the rest point.
  bool keeps_certificate(Law /*law*/) const override { return false; }
  bool keeps_potential(Law /*law*/) const override { return false; }

 private:
  SensorErrors e_;
  std::uint64_t seed_, index_;
};

class SensorKind final : public PerturbationKind {
 public:
  const char* section() const override { return "sensor"; }
  std::vector<ParamDecl> params() const override;
  Stream stream() const override { return Stream::sensor; }
  std::vector<Stream> streams() const override { return {Stream::sensor, Stream::sensor_noise}; }
  std::vector<RecordedField> recorded() const override;
  std::vector<ConfigIssue> validate(const StudyConfig& cfg) const override;
  std::shared_ptr<const Perturbation> make(const KindInputs& in, std::uint64_t index, Rng* rng,
                                           RecordSlots* slots) const override;
};

}  // namespace basin
