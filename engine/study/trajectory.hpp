// The trajectory of one sample of a study: the states of its run at the accepted steps, with
// the derived quantities a user plots (orbit angle, V, pointing errors) and the control as
// applied (the actuators' torque, the controller's measurement), and the same on a uniform time
// grid. `basin replay --trajectory` writes the accepted steps as CSV;
// the Python bindings (python/basin_core.cpp) return the uniform grid as a DataFrame.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"
#include "run/run.hpp"

namespace basin {

// One point of a trajectory. Units are those of the study (SI unless omega0 = 1).
struct TrajectoryPoint {
  double t = 0.0;      // [s]
  State x{};           // omega_rel [rad/s], alpha, beta, H [N*m*s], nu [rad] (dynamics/state.hpp)
  double nu = 0.0;     // orbit angle [rad]: integrated when eccentric, nu(0) + omega0 t if circular
  double V = 0.0;      // Lyapunov function [J] (ClosedLoop::lyapunov)
  double err_n = 0.0;  // angle between alpha and n [rad]
  double err_m = 0.0;  // angle between beta and m [rad]
  // The torque the actuators apply from t on [N*m] (ObservedStep::torque): the law's through
  // the actuator limits, or under sampled-data control the held torque through them, zero
  // before the first switch at t = delay. Between two points it is constant under sampled
  // control (every switch is a point).
  Vec3 torque = Vec3::Zero();
  // What the controller measured last (ObservedStep::measured): under sampled-data control the
  // last sample's rate ω1 [rad/s] and attitude α, β, sensor noise and bias included; under
  // continuous control the true ones.
  Vec3 omega_rel_meas = Vec3::Zero();
  Vec3 alpha_meas = Vec3::Zero();
  Vec3 beta_meas = Vec3::Zero();
};

using TrajectorySink = std::function<void(const TrajectoryPoint&)>;

// Runs sample `index` of sweep row `sweep_index` of `row_cfg` (already specialised to that row
// with config_for_sweep), calling `sink` at t = 0 and after every accepted step (after the
// control samples and switches due there). Returns the
// run's record, identical to run_sample's (the observer does not change the run). With `stop`,
// the run polls it as run_sample does; `*interrupted` then says whether it was stopped (its
// record is no result).
// The step observer that turns the steps of the run of `in` into points for `sink` (what
// run_sample_trajectory observes with); nullptr without a sink.
StepObserver trajectory_observer(const RunInput& in, const TrajectorySink& sink);

RunRecord run_sample_trajectory(const StudyConfig& row_cfg, std::size_t sweep_index,
                                std::uint64_t index, const TrajectorySink& sink,
                                const std::atomic<bool>* stop = nullptr,
                                bool* interrupted = nullptr);

// The trajectory at t = 0, dt, 2 dt, ... up to the last point's time (and that time itself when
// it is not on the grid). Between accepted steps the state is a cubic Hermite interpolant with
// the slopes of the continuous closed loop (ClosedLoop::operator()), fourth-order accurate like
// the integrator; for sampled-data control, whose right-hand side jumps at the samples, it is
// linear. alpha and beta are renormalised; nu, V, err_n and err_m are recomputed at the
// interpolated state, and so are the torque and the measurement (the true state) of continuous
// control; under sampled control those are the last step's (held between the steps). A grid
// time that is a step's time gets that step's point. Throws std::invalid_argument for dt <= 0 or
// not finite, or when the grid would have more than `max_points` points.
std::vector<TrajectoryPoint> resample_uniform(const StudyConfig& row_cfg, std::uint64_t index,
                                              const std::vector<TrajectoryPoint>& steps, double dt,
                                              std::size_t max_points = 10'000'000);
// The same for the run of `in` (draw_sample's input of that sample).
std::vector<TrajectoryPoint> resample_uniform(const RunInput& in,
                                              const std::vector<TrajectoryPoint>& steps, double dt,
                                              std::size_t max_points = 10'000'000);

}  // namespace basin
