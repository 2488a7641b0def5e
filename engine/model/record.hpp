// One run's record: the sample's drawn inputs and the run's outputs. Plain data with a fixed
// layout, so that the results journal can store it as raw bytes; io/results_file.cpp's field
// table maps every member to its /samples dataset.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "model/keywords.hpp"

namespace basin {

// What a run computes: filled by run/ (integrate_run), stored by the record unchanged. Adding an
// output is one member here and one row in io/results_file.cpp's field table.
struct RunOutputs {
  Outcome outcome = Outcome::not_settled;  // stored as its code (model/keywords.hpp)
  std::int32_t certified = 0;              // 1 when converged by the Lyapunov certificate
  // Last time max(err_n, err_m) ≥ angle_tol [s]; NaN unless converged.
  double t_settle = std::numeric_limits<double>::quiet_NaN();
  double t_end = 0.0;                                             // [s]
  double err_n_final = std::numeric_limits<double>::quiet_NaN();  // [rad]
  double err_m_final = std::numeric_limits<double>::quiet_NaN();  // [rad]
  double V0 = std::numeric_limits<double>::quiet_NaN();           // [J]
  double V_final = std::numeric_limits<double>::quiet_NaN();      // [J]
  double invariant_drift = 0.0;  // max over the run of ||α|−1|, ||β|−1|, |α·β| [-]
  double alpha_final[3] = {}, beta_final[3] = {}, omega_rel_final[3] = {};  // [-], [-], [rad/s]
  double wheel_momentum_final[3] = {};                                      // [N*m*s]
  double wheel_momentum_max = 0.0;  // max |H| over the accepted steps [N*m*s]
  double omega_rel_max = 0.0;       // max |ω1| over the accepted steps [rad/s]
  // Pointing over the final window [window_start, t_end] (convergence.window, default one
  // orbit; the whole run when it is shorter): time-weighted RMS and max of err_n, err_m [rad].
  double window_start = 0.0;  // [s]
  double err_n_rms_window = std::numeric_limits<double>::quiet_NaN();
  double err_m_rms_window = std::numeric_limits<double>::quiet_NaN();
  double err_n_max_window = std::numeric_limits<double>::quiet_NaN();
  double err_m_max_window = std::numeric_limits<double>::quiet_NaN();
  // The torque the actuators apply, over [0, t_end]: at the accepted steps, time integrals by
  // the trapezoid rule (exact for a held torque: steps end at every control switch).
  double torque_peak[3] = {};          // max |M_i| per body axis [N*m]
  double torque_rms = 0.0;             // sqrt(∫|M|² dt / t_end) [N*m]
  double control_effort = 0.0;         // ∫|M| dt [N*m*s]
  double saturated_fraction = 0.0;     // fraction of [0, t_end] with an actuator limit acting
  double wheel_momentum_peak[3] = {};  // max |H_i| per wheel [N*m*s]
  double momentum_limit_time = 0.0;    // time with a wheel at its momentum limit [s]
  std::int64_t n_steps = 0;            // accepted steps
  std::int64_t n_rhs = 0;              // right-hand side evaluations
};

// Room in a record for the perturbations' per-sample values.
inline constexpr std::size_t kPerturbationSlots = 24;

struct RunRecord {
  // Identity
  std::uint64_t index = 0;       // sample index within its sweep value
  std::int32_t sweep_index = 0;  // row of /sweep (0 without a sweep)
  std::int32_t pad_ = 0;

  // Inputs
  double alpha0[3] = {}, beta0[3] = {}, omega_rel0[3] = {};  // [-], [-], [rad/s]
  double inertia[9] = {};                                    // Θ or Θ*, row-major [kg*m^2]
  double model_inertia[9] = {};                              // Θ̂, row-major [kg*m^2]
  double K = 0.0;                                            // λ = K ω0² [kg*m^2]
  double kd = 0.0;                                           // [N*m*s]
  double kp = 0.0;                 // quaternion_pd's attitude gain [N*m]; 0 for the seed's laws
  double wheel_inertia[3] = {};    // [kg*m^2]
  double wheel_momentum0[3] = {};  // [N*m*s]
  // The target axes of the run: control.n, control.m, or the sample's draw of control.target
  // (stored only for a sampled target) [-].
  double n[3] = {}, m[3] = {};
  // What the active perturbations record per sample (their draws), in slots they are given in
  // registry order (perturb/registry.hpp); unused slots stay zero and are not stored.
  double perturbation[kPerturbationSlots] = {};

  // Outputs
  RunOutputs out;
  double wall_seconds = 0.0;  // not part of the reproducible record
};

static_assert(std::is_trivially_copyable_v<RunRecord>);
static_assert(std::is_trivially_copyable_v<RunOutputs>);

}  // namespace basin
