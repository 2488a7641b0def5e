// The memory of the SIMD lanes (run/lanes.hpp): a step's inputs, the lanes' constants and the
// step's outputs, W doubles each, shared by the driver (lanes.cpp) and every kernel
// (lane_kernel.hpp). Plain data only.
#pragma once

#include <cstddef>

namespace basin::lanes {

// The largest state a lane integrates: ω1, α, β, the wheel momentum H (a gyrostat) and the true
// anomaly ν (an eccentric orbit), in that order; a loop without wheels has ν at index 9.
inline constexpr std::size_t kMaxState = 13;

// Which of the per-lane features some lane of the batch uses (Slots::features): the kernels
// compute a feature only when some lane needs it, and every lane takes its result or not by its
// own flag, so that a lane's arithmetic never depends on its neighbours.
enum Feature : unsigned {
  kLawTorque = 1u,        // some lane's torque is its law's at the state (continuous control)
  kHeldTorque = 2u,       // some lane's torque is held (sampled-data control)
  kTorqueLimits = 4u,     // some continuous lane has a limit that depends on the torque alone
  kMomentumLimit = 8u,    // some lane has a wheel momentum limit (depends on the state)
  kConstTorque = 16u,     // some lane has a constant external torque (body or orbital frame)
  kPeriodicTorque = 32u,  // some lane has an external torque at orbital rate
  kKernelSamples = 64u    // some lane's control samples may be taken by the kernel (quiet_step)
};

template <std::size_t W>
struct Slots {
  // Inputs of the step: the state, its derivative, the step size, 1 for a lane that integrates
  // (0: it refines its settling time, or is idle), and the time at the step's start.
  double x[kMaxState][W], k[kMaxState][W], dt[W], integrating[W], t[W];
  // Per-lane constants (LoopConstants of the lane's run, integrator tolerances).
  double theta[9][W], j_inv[9][W], J[9][W];  // row-major; principal kernels read the diagonals
  double w0[W], w0sq[W], plus_3w0sq[W], lambda[W], kd[W];
  // The seed's common torque −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β is α×p + β×q with
  // p = −3ω0² Θ̂n and q = ω0² Θ̂m − λm (two cross products instead of three).
  double p[3][W], q[3][W], m[3][W], n[3][W];
  // For principal inertia Θ = diag(A, B, C): G = (B − C, C − A, A − B), so that
  // −ω×Θω + 3ω0² α×Θα = G ⊙ ((ω_y ω_z, ω_z ω_x, ω_x ω_y) − 3ω0² (α_y α_z, α_z α_x, α_x α_y)).
  double gyro[3][W];
  // A gyrostat: the wheels' axial inertias I, and −ω0 I (law (2.5)'s −ω0 I(β×ω1)).
  double wheel_I[3][W], minus_w0_I[3][W];
  // An eccentric orbit (LoopConstants): ν' = ecc_rate (1 + e cos ν)², 3μ/r³ = ecc_gg (1 + e cos
  // ν)³.
  double ecc_e[W], minus_2e[W], ecc_rate[W], ecc_gg[W];
  // The quaternion PD law: 2 kp, Θ̂, and l = n×m, the target frame's third axis.
  double two_kp[W], model_theta[9][W], l[3][W];
  double atol[W], rtol[W];
  // For the monitor's V (only read where the certificate applies and the run is inside the
  // tolerance): 1 where the run has a certificate, and tan(tol)(1 + 1e-3) (+∞ for a tolerance the
  // quick test does not cover), beyond which a pointing error is surely outside.
  double has_certificate[W], tan_outside[W];

  // The perturbations as the kernels apply them (dynamics/perturbation.hpp, LanePerturbations),
  // each with a flag, 1 where it acts. The actuator limits, in ActuatorLimit's order: per axis,
  // of the norm, per wheel motor (these three depend on the torque alone; a held torque has
  // them applied once, when it is switched in), and the wheel momentum limit with its ramp
  // kMomentumRamp · limit.
  double on_axis_limit[W], axis_limit[W], on_norm_limit[W], norm_limit[W];
  double on_wheel_limit[W], wheel_limit[W], on_momentum_limit[W], momentum_limit[W],
      momentum_ramp[W];
  // External torques: constant (body frame, orbital frame) and at orbital rate
  // (amplitude_i cos(u + phase_i), u = ν on an eccentric orbit, ν0 + ω0 t on a circular one).
  double on_external[W], on_const_torque[W], torque_body[3][W], torque_orbital[3][W];
  double on_periodic[W], periodic_amplitude[3][W], periodic_phase[3][W], nu0[W];
  // Sampled-data control: 1 where the torque is held; the held torque after the limits that
  // depend on the torque alone, and whether they acted (1) or not (0).
  double held_on[W], held[3][W], held_limited[W];
  // The control clock (run/control_clock.hpp) of a lane whose samples the kernel may take
  // itself (kernel_samples = 1: its measurement is the state plus a rate bias, has_bias): the
  // next sample and switch indices, the torques of the samples not yet switched in (by the
  // index's parity), the last measured β (a law that measures β'), the period and delay.
  double kernel_samples[W], has_bias[W], rate_bias[3][W];
  double next_sample[W], next_switch[W], pending[2][3][W], beta_prev[3][W], period[W], delay[W];
  unsigned features = 0;  // Feature bits: what some lane of the batch uses

  // Outputs: x and k of an integrating lane whose step is accepted (err ≤ 1, end state finite)
  // become the step's end state and its derivative, and xp, kp keep the step's start; then the
  // scaled error norm (> 1: reject), 1 when the end state is finite, the next step size if
  // accepted or rejected, and the monitor's quantities at the end state (docs/MODEL.md#outcomes):
  // invariant drift, |ω1|, |H|, the pointing error parts |α×n|, α·n, |β×m|, β·m, V, the applied
  // torque's |M| and |M_i|, the limits acting there (a torque limit: 1, the momentum limit: 1)
  // and |H_i|.
  double xp[kMaxState][W], kp[kMaxState][W], err[W], finite[W], dt_accept[W], dt_reject[W];
  double drift[W], rate[W], momentum[W], sn[W], cn[W], sm[W], cm[W], V[W];
  double torque_norm[W], torque_abs[3][W], torque_limited[W], momentum_limited[W],
      momentum_abs[3][W];

  // Quiet steps (lane_kernel.hpp's quiet_step; lanes.cpp, LaneDriver::push): a lane with
  // quiet_ok = 1 whose attempt is rejected, or accepted without changing anything in its monitor
  // but the running quantities (Monitor::quiet_bounds), and needs none of the guarded loop's
  // checks, takes the step in the kernel: its time, step size, running maxima and sums, last
  // error above tolerance and counters move on here, and the pointing error of an accepted step
  // goes to row `row` of the staging rows (t NaN in a row without one). Every other attempt of an
  // active lane is an event (event = 1), which the driver handles as it would every attempt.
  static constexpr std::size_t kStageRows = 32;
  double quiet_ok[W], event[W];
  double t_final[W], max_step[W], min_step[W], rejected[W];
  // The next control event (a sample or a switch; +∞ for continuous control), and of the step in
  // flight: 1 when it was cut to end on that event, and the step it would have been otherwise.
  double t_event[W], to_event[W], dt_free[W];
  double quiet_left[W], quiet_attempts[W], quiet_steps[W];  // checks away; attempts, accepted
  double quiet_restarts[W];  // right-hand sides at the kernel's control samples
  double was_inside[W], at_rest[W], tan_lo[W], tan_hi[W], rate_tol[W], rate_bound[W],
      momentum_bound[W], rest_since[W], dwell[W], cert_level[W];
  // Running: the monitor's (Monitor::Running), the torque statistics' (ActuatorStats::Running),
  // |M| and the limits acting at the last step's end, and its pointing error parts.
  double drift_max[W], rate_max[W], momentum_max[W], last_above[W];
  double effort[W], square[W], saturated[W], at_momentum_limit[W], torque_peak[3][W],
      momentum_peak[3][W];
  double left_norm[W], left_torque_limited[W], left_momentum_limited[W], e_last[4][W];
  double stage_t[kStageRows][W], stage_e[kStageRows][4][W], stage_rate[kStageRows][W];
  std::size_t row = 0;
};

}  // namespace basin::lanes
