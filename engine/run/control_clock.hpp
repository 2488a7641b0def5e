// The sample and switch times of sampled-data control with a zero-order hold
// (docs/MODEL.md#sampled-data-control): the controller samples at t_k = k·period, and the torque
// of sample k is switched in at t_k + delay. Shared by run.cpp's SampledControl and the lane
// driver (lanes.cpp), which each compute the samples' torques their own way; internal to run/.
#pragma once

#include <algorithm>
#include <cstdint>

#include "dynamics/perturbation.hpp"

namespace basin::run_detail {

class ControlClock {
 public:
  ControlClock() = default;
  explicit ControlClock(const ControlTiming& timing) : timing_(timing) {}

  const ControlTiming& timing() const { return timing_; }

  // The time of the next sample or switch.
  double next_event() const {
    const double ts = sample_time(next_sample_);
    return next_switch_ < next_sample_ ? std::min(ts, switch_time(next_switch_)) : ts;
  }

  // Takes every sample and makes every switch due at time t, in their order: sample(k) for each
  // sample k, switch_to(k) for each switch to sample k's torque. True when any was due.
  template <class Sample, class Switch>
  bool process(double t, Sample&& sample, Switch&& switch_to) {
    bool any = false;
    for (;;) {
      if (next_switch_ < next_sample_ && switch_time(next_switch_) <= t) {
        switch_to(next_switch_);
        ++next_switch_;
      } else if (sample_time(next_sample_) <= t) {
        sample(next_sample_);
        ++next_sample_;
      } else {
        return any;
      }
      any = true;
    }
  }

  // The next sample's and switch's indices, for a loop that keeps the clock elsewhere for a
  // while (the lane kernels' quiet steps) and hands it back.
  std::uint64_t next_sample() const { return next_sample_; }
  std::uint64_t next_switch() const { return next_switch_; }
  void set_next(std::uint64_t sample, std::uint64_t switch_) {
    next_sample_ = sample;
    next_switch_ = switch_;
  }

  double sample_time(std::uint64_t k) const { return static_cast<double>(k) * timing_.period; }
  double switch_time(std::uint64_t k) const { return sample_time(k) + timing_.delay; }

 private:
  ControlTiming timing_;
  std::uint64_t next_sample_ = 0, next_switch_ = 0;
};

}  // namespace basin::run_detail
