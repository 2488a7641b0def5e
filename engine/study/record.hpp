// One run's record: the sample's drawn inputs and the run's outputs. Plain data with a fixed
// layout, so that the results journal can store it as raw bytes.
#pragma once

#include <cstdint>
#include <type_traits>

namespace basin {

struct RunRecord {
  // Identity
  std::uint64_t index = 0;        // sample index within its sweep value
  std::int32_t sweep_index = 0;   // row of /sweep (0 without a sweep)
  std::int32_t pad_ = 0;

  // Inputs
  double alpha0[3] = {}, beta0[3] = {}, omega_rel0[3] = {};  // [-], [-], [rad/s]
  double inertia[9] = {};        // Θ or Θ*, row-major [kg*m^2]
  double model_inertia[9] = {};  // Θ̂, row-major [kg*m^2]
  double K = 0.0;                // λ = K ω0² [kg*m^2]
  double kd = 0.0;               // [N*m*s]
  double wheel_inertia[3] = {};  // [kg*m^2]
  double wheel_momentum0[3] = {};  // [N*m*s]

  // Outputs
  std::int32_t outcome = 0;      // SPEC §2 codes
  std::int32_t certified = 0;    // 1 when converged by the Lyapunov certificate
  double t_settle = 0.0;         // [s] (NaN unless converged)
  double t_end = 0.0;            // [s]
  double err_n_final = 0.0, err_m_final = 0.0;  // [rad]
  double V0 = 0.0, V_final = 0.0;               // [J]
  double invariant_drift = 0.0;                 // [-]
  double alpha_final[3] = {}, beta_final[3] = {}, omega_rel_final[3] = {};
  double wheel_momentum_final[3] = {};  // [N*m*s]
  double wheel_momentum_max = 0.0;      // max |H| over the run [N*m*s]
  double omega_rel_max = 0.0;           // max |omega_rel| over the run [rad/s]
  std::int64_t n_steps = 0, n_rhs = 0;
  double wall_seconds = 0.0;  // not part of the reproducible record
};

static_assert(std::is_trivially_copyable_v<RunRecord>);

}  // namespace basin
