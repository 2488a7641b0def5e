// One closed-loop run: integrate, watch, decide the outcome (SPEC §2). A pure function of
// its input; it never throws for anything the dynamics do.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>

#include "dynamics/closed_loop.hpp"

namespace basin {

enum class Outcome : std::int8_t {
  converged = 0,
  spurious_equilibrium = 1,
  not_settled = 2,
  diverged = 3,
  integrator_failure = 4,
  timeout = 5,
};
inline constexpr int kOutcomeCount = 6;
const char* outcome_name(Outcome o);
const char* outcome_name(int code);

enum class Method : std::uint8_t { dopri5 = 0, rkf78 = 1, cash_karp54 = 2, rk4 = 3 };
const char* method_name(Method m);
bool parse_method(const std::string& name, Method& out);

inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct IntegratorOptions {
  Method method = Method::dopri5;
  double rtol = 1e-9;
  double atol = 1e-12;
  double t_final = 200.0;           // horizon [s]
  std::int64_t max_steps = 2000000;  // budget of attempted steps (accepted + rejected)
  double min_step = 0.0;            // [s]; 0 → 1e-12·t_final. Below it: integrator_failure
  double max_step = kInf;           // [s]
  double fixed_step = 0.0;          // [s]; rk4 only
  double max_wall_seconds = kInf;   // per-run wall-clock limit → timeout
};

struct ConvergenceOptions {
  double angle_tol = 0.1 * 3.14159265358979323846 / 180.0;  // [rad]
  double rate_tol = 1e-4;                                    // [rad/s]
  double dwell = 10.0;                                       // [s]
  double rate_bound = 1e3;                                   // [rad/s]
  double momentum_bound = kInf;                              // [N*m*s]
  // Early stopping. With both off a run always goes to the horizon and is classified there.
  bool stop_on_certificate = true;  // stop once V certifies the outcome (see run.cpp)
  bool stop_on_dwell = true;        // stop once at rest for `dwell`
};

struct RunInput {
  Plant plant;
  Controller control;
  State x0{};
  IntegratorOptions integrator;
  ConvergenceOptions convergence;
  // True when the controller's model is exact (Θ̂ = Θ) and nothing else perturbs the loop,
  // so that V' = −kd|ω1|² ≤ 0 holds and a V-level certificate is valid.
  bool exact_model = true;
};

struct RunResult {
  Outcome outcome = Outcome::not_settled;
  bool certified = false;  // converged by the Lyapunov certificate
  double t_settle = kNaN;  // last time max(err_n, err_m) ≥ angle_tol [s]; NaN if not converged
  double t_end = 0.0;      // [s]
  double err_n_final = kNaN, err_m_final = kNaN;  // [rad]
  double V0 = kNaN, V_final = kNaN;                // [J]
  double invariant_drift = 0.0;  // max over the run of ||α|−1|, ||β|−1|, |α·β|
  double wheel_momentum_max = 0.0;  // max |H| over the accepted steps [N*m*s]
  double omega_rel_max = 0.0;       // max |ω1| over the accepted steps [rad/s]
  State x_final{};
  std::int64_t n_steps = 0;  // accepted steps
  std::int64_t n_rhs = 0;    // right-hand side evaluations
};

// Optional per-step observer (t, x) for trajectories; called at t = 0 and after every
// accepted step. Not used on the hot path of a study.
using StepObserver = std::function<void(double, const State&)>;

// The V-level below which a run of an exact-model full_state or gyrostat loop provably stays
// within the angle tolerance forever; 0 when no certificate applies.
double certificate_level(const ClosedLoop& loop, const ConvergenceOptions& conv,
                         bool exact_model);

RunResult integrate_run(const RunInput& in, const StepObserver& observer = nullptr);

}  // namespace basin
