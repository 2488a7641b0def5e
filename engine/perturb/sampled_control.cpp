#include "perturb/sampled_control.hpp"

#include <fmt/format.h>

namespace basin {

namespace {
constexpr double kMinPeriod = 1e-9;  // [s]
}  // namespace

std::vector<ParamDecl> SampledControlKind::params() const {
  return {
      {"period", false, "s", "sampled-data control period (0: continuous)", 0.0, false},
      {"delay", false, "s", "delay from sampling to actuation, 0 <= delay <= period", 0.0, false}};
}

std::vector<RecordedField> SampledControlKind::recorded() const {
  return {{"control_period", 1, "s", "sampled-data control period (0: continuous)"},
          {"control_delay", 1, "s", "delay from sampling to actuation"}};
}

std::vector<ConfigIssue> SampledControlKind::validate(const StudyConfig& cfg) const {
  std::vector<ConfigIssue> out;
  const PerturbationParam* period = cfg.find_param(key("period"));
  const PerturbationParam* delay = cfg.find_param(key("delay"));
  if (period != nullptr) {
    // 0 is continuous control; a positive period below a nanosecond is no controller's (the
    // fastest sample at MHz rates), and a run would take t_final / period control steps.
    const auto [lo, hi] = period->value.comp[0].support();
    if (lo < kMinPeriod && !(lo == 0.0 && hi == 0.0)) {
      out.push_back({key("period"), fmt::format("control.period can be {:g} s; a sampled-data "
                                                "period is 0 (continuous control) or at least "
                                                "{:g} s (1 ns: no controller samples faster)",
                                                lo, kMinPeriod)});
      return out;
    }
  }
  if (delay == nullptr) return out;
  const auto [d_lo, d_hi] = delay->value.comp[0].support();
  if (period == nullptr) {
    if (d_hi > 0.0)
      out.push_back({key("delay"),
                     "a delay needs sampled-data control: set control.period > 0 (the torque "
                     "of each sample acts `delay` seconds after it)"});
    return out;
  }
  const auto [p_lo, p_hi] = period->value.comp[0].support();
  if (d_hi > p_lo)
    out.push_back(
        {key("delay"), fmt::format("control.delay can reach {:g} s but control.period can be as "
                                   "small as {:g} s; the delay must not exceed the period",
                                   d_hi, p_lo)});
  else if (d_hi > 0.0 && !(p_lo > 0.0))
    out.push_back({key("delay"), "a delay needs control.period > 0"});
  (void)p_hi;
  return out;
}

std::shared_ptr<const Perturbation> SampledControlKind::make(const KindInputs& in,
                                                             std::uint64_t /*index*/, Rng* rng,
                                                             RecordSlots* slots) const {
  ControlTiming t;
  t.period = scalar(in, "period", rng, 0.0);
  t.delay = scalar(in, "delay", rng, 0.0);
  if (slots != nullptr) {
    slots->set("control_period", t.period);
    slots->set("control_delay", t.delay);
  }
  return std::make_shared<SampledControlTiming>(t);
}

}  // namespace basin
