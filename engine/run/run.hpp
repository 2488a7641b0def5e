// One closed-loop run: integrate, watch, decide the outcome (docs/MODEL.md#one-run). A pure
// function of its input; it never throws for anything the dynamics do.
#pragma once

#include <atomic>
#include <functional>

#include "dynamics/closed_loop.hpp"
#include "model/config.hpp"
#include "model/record.hpp"

namespace basin {

struct RunInput {
  Plant plant;
  Controller control;
  PerturbationSet perturbations;  // empty: the seed's ideal loop
  State x0{};
  IntegratorOptions integrator;
  ConvergenceOptions convergence;
  // Polled during the run (every 64 attempted steps): when it becomes true the run stops at
  // once and its result is marked `interrupted` (a study discards it and runs it again on
  // resume). nullptr: never interrupted.
  const std::atomic<bool>* stop = nullptr;
};

// The outputs of a run (the part of the record it computes) and its final state.
struct RunResult : RunOutputs {
  State x_final{};
  bool interrupted = false;  // stopped by RunInput::stop: not a result, do not record it
  // Set by integrate_runs (run/lanes.hpp): the run's share of the wall time of its batch
  // (the time it spent in its lane over the number of lanes). NaN otherwise.
  double wall_seconds = kNaN;
};

// What a step observer sees at t = 0 and after every accepted step (after the control samples
// and switches due there): the state and the control acting from t on.
struct ObservedStep {
  double t = 0.0;  // [s]
  const State& x;
  // The torque the actuators apply from t on [N*m], the value the run's torque statistics take
  // (RunOutputs::torque_peak): the law's through the actuator limits, or under sampled-data
  // control the held one through them, zero before the first switch.
  Vec3 torque = Vec3::Zero();
  // What the controller measured last: under sampled-data control the measurement of the last
  // sample (sensor noise and bias included); under continuous control the true state.
  Measurement measured;
};

// Optional per-step observer for trajectories. Not used on the hot path of a study; it never
// changes the run.
using StepObserver = std::function<void(const ObservedStep&)>;

// The measurement of a controller that reads the true state.
inline Measurement true_measurement(const State& x) {
  Measurement y;
  y.omega_rel = omega_rel_of(x);
  y.alpha = alpha_of(x);
  y.beta = beta_of(x);
  y.H = wheel_momentum_of(x);
  return y;
}

// The V-level below which a run provably stays within the angle tolerance forever; 0 when no
// certificate applies to the loop (ClosedLoop::certificate_applies;
// docs/MODEL.md#certified-convergence).
double certificate_level(const ClosedLoop& loop, const ConvergenceOptions& conv);

// The stepper the run integrates with: its method, or for `auto` the choice of
// run/steppers.hpp's auto_method for its tolerances, law and plant kind.
Method resolved_method(const RunInput& in);

// True when the run's convergence is judged by the window rule (docs/MODEL.md#outcomes): the
// study asks for it, or `auto` and the loop never rests exactly (sensor noise) or is
// periodically forced.
bool uses_window_rule(const RunInput& in);

// The period [s] of the run's forcing: one orbit, 2π/ω0, on an eccentric orbit or with a torque
// at orbital rate; 0 for an unforced loop.
double forcing_period(const RunInput& in);

RunResult integrate_run(const RunInput& in, const StepObserver& observer = nullptr);

}  // namespace basin
