// The run-time side of a perturbation: an effect on the closed loop that the seed's model does
// not have (a disturbance torque, actuator limits, sampled-data control, sensor errors). A
// perturbation is one type in perturb/ that declares its config keys, its per-sample draws, what it
// records and how it acts; this interface is how it acts, and all the dynamics and the run know of
// it.
//
// Perturbed and sampled loops are separate instantiations of the right-hand side (LoopSystem
// with LoopKind::perturbed or ::sampled, dynamics/closed_loop.hpp), so the seed's ideal loop
// pays nothing for the extension points.
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <vector>

#include "dynamics/state.hpp"
#include "model/keywords.hpp"

namespace basin {

// What the controller reads at a control sample: the state as its sensors see it. The wheel
// momentum comes from the wheels' tachometers and is taken as exact.
struct Measurement {
  Vec3 omega_rel = Vec3::Zero();  // rate gyro [rad/s]
  Vec3 alpha = Vec3::UnitZ();     // attitude sensor (e.g. a star tracker): the orbital axes
  Vec3 beta = Vec3::UnitY();      //   in body components
  Vec3 H = Vec3::Zero();          // [N*m*s]
};

// Sampled-data control with a zero-order hold: the controller samples at t_k = k·period and
// its torque acts on [t_k + delay, t_{k+1} + delay); before t_0 + delay the torque is zero.
// period = 0 is continuous control.
struct ControlTiming {
  double period = 0.0;  // [s]
  double delay = 0.0;   // [s], 0 <= delay <= period
  bool sampled() const { return period > 0.0; }
};

// What limit_torque reports: a torque limit clipped the command (per axis, its norm, or a wheel
// motor's), or a wheel at its momentum limit refused torque that would speed it up further.
inline constexpr unsigned kTorqueLimited = 1u;
inline constexpr unsigned kMomentumLimited = 2u;

// The perturbations of a run as the lane kernels apply them (run/lane_kernel.hpp, run/lanes.cpp):
// plain per-run parameters, which the kernels' own arithmetic, written once as a template over
// the lane value, turns into the limited torque, the external torques and the control samples.
// A perturbation says here what it does (Perturbation::describe_for_lanes); the runs of one that
// does not say stay on the scalar loop of run/run.cpp.
struct LanePerturbations {
  // The actuator limits, in the order perturb/actuator.hpp applies them (+∞: none): per axis,
  // of the norm, per wheel motor, and the wheel momentum, with the fraction of its range over
  // which the speeding-up torque ramps down.
  double torque_max = kInf, torque_max_norm = kInf, wheel_torque_max = kInf;
  double wheel_momentum_max = kInf, momentum_ramp = 0.0;
  // External torques on the body: constant in the body frame and in the orbital frame
  // (T_x (β×α) + T_y β + T_z α), and amplitude_i cos(u + phase_i) at orbital rate, u the orbit's
  // angle from periapsis (ν on an eccentric orbit, ν(0) + omega0 t on a circular one).
  Vec3 torque_body = Vec3::Zero(), torque_orbital = Vec3::Zero();
  Vec3 periodic_amplitude = Vec3::Zero(), periodic_phase = Vec3::Zero();
  double periodic_omega0 = 0.0;  // the ω0 of that angle (the plant's)
  bool periodic_eccentric = false;
  // Sampled-data control (period > 0).
  ControlTiming timing;
  // The measurement at a control sample: the true state plus `rate_bias` (`measure_is_bias`),
  // which the kernels may add themselves; otherwise (random noise) the lane driver calls
  // measure() for every sample, the same code as run/run.cpp's loop.
  Vec3 rate_bias = Vec3::Zero();
  bool measure_is_bias = true;
};

class Perturbation {
 public:
  virtual ~Perturbation() = default;
  virtual const char* name() const = 0;

  // Adds the torque on the body that is not the actuators' [N*m], in body components, at
  // (t, x). It enters the body's torque balance only: it does not act on the wheels.
  virtual void add_external_torque(double /*t*/, const State& /*x*/, Vec3& /*torque*/) const {}

  // Turns the torque the controller commands into the torque the actuators apply (body
  // components), at state x: saturation, wheel motor and momentum limits. Returns the limits
  // that acted (kTorqueLimited, kMomentumLimited; 0 when the torque passed unchanged). Called
  // on every right-hand side evaluation.
  virtual unsigned limit_torque(const State& /*x*/, Vec3& /*torque*/) const { return 0; }

  // The time mean of add_external_torque at x: the torque that sets the rest points of the
  // loop (docs/MODEL.md#outcomes: a periodic torque moves no static equilibrium; its forced
  // motion is the loop's forced periodic orbit). The default is for a torque that does not
  // depend on time.
  virtual void add_mean_external_torque(const State& x, Vec3& torque) const {
    add_external_torque(0.0, x, torque);
  }

  // The period [s] of a time-periodic forcing of the loop (a torque at orbital rate), 0 for none.
  virtual double forcing_period() const { return 0.0; }

  // Sampled-data control (period > 0), or continuous (the default).
  virtual ControlTiming timing() const { return {}; }

  // Corrupts what the controller reads at control step k (sensor noise and bias). Only called
  // for sampled-data control; draws, if any, are a pure function of (sample, k).
  virtual void measure(std::uint64_t /*step*/, Measurement& /*y*/) const {}

  // What persists of the measurement error when the loop is at rest, the noise left out (a
  // constant sensor bias): the rest points of the loop are those of the law at this
  // measurement.
  virtual void steady_measurement(Measurement& /*y*/) const {}

  // True when the loop never comes exactly to rest (random sensor noise): convergence is then
  // judged over a final window (docs/MODEL.md#outcomes) instead of a dwell at exact rest.
  virtual bool stochastic() const { return false; }

  // True when the law's Lyapunov rate (V' = −kd|ω1|² for law 1.4) still holds with this
  // perturbation active, so that the V-certificate may stop runs. False is always safe.
  virtual bool keeps_certificate(Law /*law*/) const { return false; }

  // True when the relative equilibria are still the critical points of the seed's potential U
  // (so Morse indices may come from U's Hessian). False is always safe: the equilibria are
  // then found from the full rest condition and classified by the stiffness.
  virtual bool keeps_potential(Law /*law*/) const { return false; }

  // Adds what the perturbation does to `out`, for the lane kernels, and returns true; false (the
  // default, always safe) keeps the run on the scalar loop. Whatever it describes, the lane
  // arithmetic must apply (run/lane_kernel.hpp), and test_lanes must cover it.
  virtual bool describe_for_lanes(LanePerturbations& /*out*/) const { return false; }
};

// The perturbations active in one run, shared by the loop and its copies.
struct PerturbationSet {
  std::vector<std::shared_ptr<const Perturbation>> items;

  bool empty() const { return items.empty(); }
  void add_external_torque(double t, const State& x, Vec3& torque) const {
    for (const auto& p : items) p->add_external_torque(t, x, torque);
  }
  unsigned limit_torque(const State& x, Vec3& torque) const {
    unsigned limits = 0;
    for (const auto& p : items) limits |= p->limit_torque(x, torque);
    return limits;
  }
  // The one timing of a sampled loop (the reader allows one source of it).
  ControlTiming timing() const {
    for (const auto& p : items)
      if (p->timing().sampled()) return p->timing();
    return {};
  }
  void measure(std::uint64_t step, Measurement& y) const {
    for (const auto& p : items) p->measure(step, y);
  }
  void add_mean_external_torque(const State& x, Vec3& torque) const {
    for (const auto& p : items) p->add_mean_external_torque(x, torque);
  }
  // The longest forcing period of the active perturbations, 0 for none.
  double forcing_period() const {
    double T = 0.0;
    for (const auto& p : items) T = std::max(T, p->forcing_period());
    return T;
  }
  void steady_measurement(Measurement& y) const {
    for (const auto& p : items) p->steady_measurement(y);
  }
  bool stochastic() const {
    for (const auto& p : items)
      if (p->stochastic()) return true;
    return false;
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
  // Every perturbation's lane description in `out`; false when one has none.
  bool describe_for_lanes(LanePerturbations& out) const {
    for (const auto& p : items)
      if (!p->describe_for_lanes(out)) return false;
    return true;
  }
};

}  // namespace basin
