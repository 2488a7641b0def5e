#include "perturb/sensor.hpp"

#include <fmt/format.h>

#include "dynamics/laws.hpp"
#include "model/so3.hpp"

namespace basin {

void SensorNoise::measure(std::uint64_t step, Measurement& y) const {
  if (e_.rate_bias != Vec3::Zero()) y.omega_rel += e_.rate_bias;
  if (!stochastic()) return;
  Rng rng(seed_, index_, static_cast<std::uint64_t>(Stream::sensor_noise), step);
  Vec3 d_theta, d_rate;
  for (int i = 0; i < 3; ++i) d_theta[i] = rng.normal();
  for (int i = 0; i < 3; ++i) d_rate[i] = rng.normal();
  if (e_.attitude_sigma > 0.0) {
    const Mat3 R = rotation_exp(e_.attitude_sigma * d_theta);
    y.alpha = R * y.alpha;
    y.beta = R * y.beta;
  }
  if (e_.rate_sigma > 0.0) y.omega_rel += e_.rate_sigma * d_rate;
}

std::vector<ParamDecl> SensorKind::params() const {
  return {{"attitude_noise_deg", false, "deg", "attitude sensor noise, 1-sigma per axis", 0.0},
          {"rate_noise", false, "rad/s", "rate gyro noise, 1-sigma per axis", 0.0},
          {"rate_bias", true, "rad/s", "rate gyro bias, constant for a run"}};
}

std::vector<RecordedField> SensorKind::recorded() const {
  return {{"sensor_attitude_noise_deg", 1, "deg", "attitude noise 1-sigma per axis"},
          {"sensor_rate_noise", 1, "rad/s", "rate noise 1-sigma per axis"},
          {"sensor_rate_bias", 3, "rad/s", "rate gyro bias, body frame"}};
}

std::vector<ConfigIssue> SensorKind::validate(const StudyConfig& cfg) const {
  std::vector<ConfigIssue> out;
  const PerturbationParam* period = cfg.find_param("control.period");
  const bool sampled = period != nullptr && period->value.comp[0].support().first > 0.0;
  if (!sampled) {
    for (const ParamDecl& p : params()) {
      if (cfg.find_param(key(p.key)) == nullptr) continue;
      out.push_back(
          {key(p.key), fmt::format("{} needs sampled-data control: the sensors are read at the "
                                   "control samples; set control.period > 0 (e.g. 0.1 s)",
                                   key(p.key))});
      break;
    }
  }
  if (law_traits(cfg.law).measures_beta_rate) {
    for (const char* p : {"rate_noise", "rate_bias"}) {
      if (cfg.find_param(key(p)) == nullptr) continue;
      out.push_back({key(p), fmt::format("the {} law has no rate gyro (it measures beta' from its "
                                         "attitude samples), so {} cannot apply; remove it, or "
                                         "use attitude_noise_deg",
                                         law_name(cfg.law), key(p))});
    }
  }
  return out;
}

std::shared_ptr<const Perturbation> SensorKind::make(const KindInputs& in, std::uint64_t index,
                                                     Rng* rng, RecordSlots* slots) const {
  SensorErrors e;
  const double attitude_deg = scalar(in, "attitude_noise_deg", rng, 0.0);
  e.rate_sigma = scalar(in, "rate_noise", rng, 0.0);
  e.rate_bias = vector(in, "rate_bias", rng, Vec3::Zero());
  e.attitude_sigma = attitude_deg * kPi / 180.0;
  if (slots != nullptr) {
    slots->set("sensor_attitude_noise_deg", attitude_deg);
    slots->set("sensor_rate_noise", e.rate_sigma);
    slots->set("sensor_rate_bias", e.rate_bias);
  }
  // Without a sample stream (the nominal loop of `basin equilibria`) there is no random noise;
  // a bias is not random and stays.
  if (rng == nullptr) e.attitude_sigma = e.rate_sigma = 0.0;
  return std::make_shared<SensorNoise>(e, in.seed, index);
}

}  // namespace basin
