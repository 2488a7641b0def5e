// The memory of the SIMD lanes (run/lanes.hpp): a step's inputs, the lanes' constants and the
// step's outputs, W doubles each, shared by the driver (lanes.cpp) and every kernel
// (lane_kernel.hpp). Plain data only.
#pragma once

#include <cstddef>

namespace basin::lanes {

template <std::size_t W>
struct Slots {
  // Inputs of the step: the state, its derivative, the step size, and 1 for a lane that
  // integrates (0: it refines its settling time, or is idle).
  double x[9][W], k[9][W], dt[W], integrating[W];
  // Per-lane constants (LoopConstants of the lane's run, integrator tolerances).
  double theta[9][W], j_inv[9][W], J[9][W];  // row-major; principal kernels read the diagonals
  double w0[W], w0sq[W], plus_3w0sq[W], lambda[W], kd[W];
  // The seed's common torque −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β is α×p + β×q with
  // p = −3ω0² Θ̂n and q = ω0² Θ̂m − λm (two cross products instead of three).
  double p[3][W], q[3][W], m[3][W], n[3][W];
  // For principal inertia Θ = diag(A, B, C): G = (B − C, C − A, A − B), so that
  // −ω×Θω + 3ω0² α×Θα = G ⊙ ((ω_y ω_z, ω_z ω_x, ω_x ω_y) − 3ω0² (α_y α_z, α_z α_x, α_x α_y)).
  double gyro[3][W];
  double atol[W], rtol[W];
  // For the monitor's V (only read where the certificate applies and the run is inside the
  // tolerance): 1 where the run has a certificate, and tan(tol)(1 + 1e-3) (+∞ for a tolerance the
  // quick test does not cover), beyond which a pointing error is surely outside.
  double has_certificate[W], tan_outside[W];
  // Outputs: x and k of an integrating lane whose step is accepted (err ≤ 1, end state finite)
  // become the step's end state and its derivative, and xp, kp keep the step's start; then the
  // scaled error norm (> 1: reject), 1 when the end state is finite, the next step size if
  // accepted or rejected, and the monitor's quantities at the end state (docs/MODEL.md#outcomes):
  // invariant drift, |ω1|, the pointing error parts |α×n|, α·n, |β×m|, β·m, V, |M| and |M_i|.
  double xp[9][W], kp[9][W], err[W], finite[W], dt_accept[W], dt_reject[W];
  double drift[W], rate[W], sn[W], cn[W], sm[W], cm[W], V[W], torque_norm[W], torque_abs[3][W];

  // Quiet steps (lane_kernel.hpp's quiet_step; lanes.cpp, LaneDriver::push): a lane with
  // quiet_ok = 1 whose attempt is rejected, or accepted without changing anything in its monitor
  // but the running quantities (Monitor::quiet_bounds), and needs none of the guarded loop's
  // checks, takes the step in the kernel: its time, step size, running maxima and sums, last
  // error above tolerance and counters move on here, and the pointing error of an accepted step
  // goes to row `row` of the staging rows (t NaN in a row without one). Every other attempt of an
  // active lane is an event (event = 1), which the driver handles as it would every attempt.
  static constexpr std::size_t kStageRows = 32;
  double quiet_ok[W], event[W];
  double t[W], t_final[W], max_step[W], min_step[W], rejected[W];
  double quiet_left[W], quiet_attempts[W], quiet_steps[W];  // checks away; attempts, accepted
  double was_inside[W], at_rest[W], tan_lo[W], tan_hi[W], rate_tol[W], rate_bound[W], rest_since[W],
      dwell[W], cert_level[W];
  // Running: the monitor's (Monitor::Running), the torque statistics' (ActuatorStats::Running),
  // |M| and the pointing error parts at the last step's end.
  double drift_max[W], rate_max[W], last_above[W];
  double effort[W], square[W], torque_peak[3][W];
  double left_norm[W], e_last[4][W];
  double stage_t[kStageRows][W], stage_e[kStageRows][4][W];
  std::size_t row = 0;
};

}  // namespace basin::lanes
