#include "run/run.hpp"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>

#include "run/steppers.hpp"

namespace basin {

namespace odeint = boost::numeric::odeint;

double certificate_level(const ClosedLoop& loop, const ConvergenceOptions& conv) {
  // For full_state and gyrostat with an exact model, V' = −kd|ω1|² ≤ 0, so every sublevel
  // set {V ≤ c} is forward invariant. Since 2V ≥ 2U ≥ c_a|α−n|² + c_b|β−m|² and
  // |α−n| = 2 sin(err_n/2), the level c = ½ min(c_a, c_b) (2 sin(tol/2))² lies inside
  // {err_n < tol, err_m < tol}: once V < c the run can never leave the tolerance again, which
  // is the definition of `converged`, and the last tolerance crossing (t_settle) is already
  // behind it. We stop at half that level to leave room for the integrator's error in V.
  //
  //
  // Whether the argument holds is the loop's to say: the law must have the certificate (its
  // file in dynamics/laws/ says why or why not), the model must be exact, and every active
  // perturbation must keep the law's V' (dynamics/perturbation.hpp).
  if (!loop.certificate_applies()) return 0.0;
  if (!(loop.controller().kd >= 0.0)) return 0.0;
  const auto [ca, cb] = loop.potential_bound_coefficients();
  const double c = std::min(ca, cb);
  if (!(c > 0.0)) return 0.0;  // condition (1.6) fails: U is not positive definite
  const double s = 2.0 * std::sin(0.5 * conv.angle_tol);
  return 0.25 * c * s * s;  // ½ · ½ c s²
}

namespace {

// Counts right-hand side evaluations; the closed loop itself stays a pure const function.
template <class System>
struct CountingSystem {
  System system;
  std::int64_t* count;
  void operator()(const State& x, State& dxdt, double t) const {
    ++*count;
    system(x, dxdt, t);
  }
};

void store(const Vec3& v, double* out) {
  for (int i = 0; i < 3; ++i) out[i] = v[i];
}

bool all_finite(const State& x) {
  for (double v : x)
    if (!std::isfinite(v)) return false;
  return true;
}

struct Errors {
  double n, m;
  double max() const { return std::max(n, m); }
};

Errors angle_errors(const State& x, const Controller& c) {
  return {angle_between(alpha_of(x), c.n), angle_between(beta_of(x), c.m)};
}

double invariant_drift_of(const State& x) {
  const Vec3 a = alpha_of(x), b = beta_of(x);
  return std::max({std::abs(a.norm() - 1.0), std::abs(b.norm() - 1.0), std::abs(a.dot(b))});
}

bool stop_requested(const RunInput& in) {
  return in.stop != nullptr && in.stop->load(std::memory_order_relaxed);
}

// Watches the accepted steps of a run and decides its outcome (docs/MODEL.md#outcomes).
class Monitor {
 public:
  Monitor(const RunInput& in, const ClosedLoop& loop)
      : in_(in),
        loop_(loop),
        conv_(in.convergence),
        cert_level_(certificate_level(loop, in.convergence)) {}

  // Returns true when the run's outcome is decided and integration should stop.
  bool observe(double t_prev, const State& x_prev, double t, const State& x) {
    drift_ = std::max(drift_, invariant_drift_of(x));
    const double rate = omega_rel_of(x).norm();
    const double momentum = wheel_momentum_of(x).norm();
    rate_max_ = std::max(rate_max_, rate);
    momentum_max_ = std::max(momentum_max_, momentum);
    if (!(rate <= conv_.rate_bound) || !(momentum <= conv_.momentum_bound)) {
      outcome_ = Outcome::diverged;
      return true;
    }
    const Errors e = angle_errors(x, in_.control);
    const bool inside = e.max() < conv_.angle_tol;
    if (!inside) {
      last_above_ = t;
      crossing_valid_ = false;
    } else if (!was_inside_) {
      // The last crossing lies in (t_prev, t]; remember the step to refine it later.
      crossing_valid_ = true;
      cross_t0_ = t_prev;
      cross_x0_ = x_prev;
      cross_dt_ = t - t_prev;
    }
    was_inside_ = inside;

    const bool at_rest = rate < conv_.rate_tol;
    if (!at_rest)
      rest_since_ = kNaN;
    else if (std::isnan(rest_since_))
      rest_since_ = t;
    if (!(inside && at_rest))
      target_since_ = kNaN;
    else if (std::isnan(target_since_))
      target_since_ = t;

    if (cert_level_ > 0.0 && inside && loop_.lyapunov(x) < cert_level_) certified_ = true;
    if (certified_ && conv_.stop_on_certificate) {
      outcome_ = Outcome::converged;
      return true;
    }
    if (conv_.stop_on_dwell && !std::isnan(rest_since_) && t - rest_since_ >= conv_.dwell) {
      if (!std::isnan(target_since_) && t - target_since_ >= conv_.dwell) {
        outcome_ = Outcome::converged;
        return true;
      }
      if (!inside) {
        outcome_ = Outcome::spurious_equilibrium;
        return true;
      }
    }
    return false;
  }

  // Classification at the horizon, for a run that was not stopped early.
  void classify_at_horizon(double t) {
    if (certified_) {
      outcome_ = Outcome::converged;
    } else if (!std::isnan(target_since_) && t - target_since_ >= conv_.dwell) {
      outcome_ = Outcome::converged;
    } else if (!std::isnan(rest_since_) && t - rest_since_ >= conv_.dwell && !was_inside_) {
      outcome_ = Outcome::spurious_equilibrium;
    } else {
      outcome_ = Outcome::not_settled;
    }
  }

  void start(const State& x0) {
    drift_ = invariant_drift_of(x0);
    rate_max_ = omega_rel_of(x0).norm();
    momentum_max_ = wheel_momentum_of(x0).norm();
    const Errors e = angle_errors(x0, in_.control);
    was_inside_ = e.max() < conv_.angle_tol;
    last_above_ = was_inside_ ? kNaN : 0.0;
    const double rate = omega_rel_of(x0).norm();
    if (rate < conv_.rate_tol) rest_since_ = 0.0;
    if (was_inside_ && rate < conv_.rate_tol) target_since_ = 0.0;
    if (cert_level_ > 0.0 && was_inside_ && loop_.lyapunov(x0) < cert_level_) certified_ = true;
  }

  Outcome outcome() const { return outcome_; }
  void set_outcome(Outcome o) { outcome_ = o; }
  bool certified() const { return certified_ && outcome_ == Outcome::converged; }
  bool certificate_holds() const { return certified_; }
  double drift() const { return drift_; }
  double rate_max() const { return rate_max_; }
  double momentum_max() const { return momentum_max_; }
  double last_above() const { return last_above_; }
  bool crossing_valid() const { return crossing_valid_; }
  double cross_t0() const { return cross_t0_; }
  double cross_dt() const { return cross_dt_; }
  const State& cross_x0() const { return cross_x0_; }

 private:
  const RunInput& in_;
  const ClosedLoop& loop_;
  const ConvergenceOptions& conv_;
  double cert_level_;
  Outcome outcome_ = Outcome::not_settled;
  bool certified_ = false;
  bool was_inside_ = false;
  double drift_ = 0.0, rate_max_ = 0.0, momentum_max_ = 0.0;
  double last_above_ = kNaN;  // last step end with err ≥ tol
  double rest_since_ = kNaN, target_since_ = kNaN;
  bool crossing_valid_ = false;
  double cross_t0_ = 0.0, cross_dt_ = 0.0;
  State cross_x0_{};
};

// Fills the result of a finished run from its monitor and final state; `stepper` (the run's
// base method) locates the settling time inside its step.
template <class Stepper, class Sys>
void finish(RunResult& r, const Monitor& mon, const ClosedLoop& loop, const RunInput& in, double t,
            const State& x, Stepper& stepper, const Sys& sys, const std::int64_t& rhs_count) {
  r.outcome = mon.outcome();
  r.certified = mon.certified() ? 1 : 0;
  r.t_end = t;
  r.x_final = x;
  store(Vec3(omega_rel_of(x)), r.omega_rel_final);
  store(Vec3(alpha_of(x)), r.alpha_final);
  store(Vec3(beta_of(x)), r.beta_final);
  store(Vec3(wheel_momentum_of(x)), r.wheel_momentum_final);
  r.invariant_drift = mon.drift();
  r.omega_rel_max = mon.rate_max();
  r.wheel_momentum_max = mon.momentum_max();
  const Errors e = angle_errors(x, in.control);
  r.err_n_final = e.n;
  r.err_m_final = e.m;
  r.V_final = loop.lyapunov(x);
  if (r.outcome == Outcome::converged) {
    if (std::isnan(mon.last_above()))
      r.t_settle = 0.0;
    else if (mon.crossing_valid())
      r.t_settle = refine_crossing(stepper, sys, in.control, in.convergence.angle_tol,
                                   mon.cross_t0(), mon.cross_x0(), mon.cross_dt());
    else
      r.t_settle = mon.last_above();
  }
  r.n_rhs = rhs_count;  // after the refinement, which evaluates the RHS too
}

// Drops the cached first-same-as-last derivative of an FSAL stepper after a rejected state.
template <class C>
void reset_fsal(C& controlled) {
  if constexpr (requires { controlled.reset(); }) controlled.reset();
}

// Locates the last tolerance crossing inside the step [t0, t0+dt] by bisection, with every
// trial point computed by one step of the base method from the step's start, so that the
// located time is as accurate as the integration itself (a "dense output" for any stepper).
template <class Stepper, class Sys>
double refine_crossing(Stepper& stepper, const Sys& sys, const Controller& c, double tol, double t0,
                       const State& x0, double dt) {
  double lo = 0.0, hi = dt;  // err(lo) ≥ tol, err(hi) < tol
  State x{};
  for (int it = 0; it < 60 && hi - lo > 1e-13 * std::max(1.0, t0 + dt); ++it) {
    const double mid = 0.5 * (lo + hi);
    // An FSAL stepper (dopri5) caches the derivative at the end of its last step and would use
    // it as the derivative at x0 of the next trial step; every trial must start afresh from x0.
    reset_fsal(stepper);
    stepper.do_step(sys, x0, t0, x, mid);
    if (angle_errors(x, c).max() >= tol)
      lo = mid;
    else
      hi = mid;
  }
  return t0 + lo;
}

template <class ErrorStepper, class System>
RunResult integrate_adaptive_guarded(const RunInput& in, const ClosedLoop& loop,
                                     const System& system, const StepObserver& observer) {
  RunResult r;
  std::int64_t rhs_count = 0;
  const CountingSystem<System> sys{system, &rhs_count};
  const IntegratorOptions& opt = in.integrator;
  const double t_final = opt.t_final;
  const double min_step = opt.min_step > 0.0 ? opt.min_step : 1e-12 * std::max(1.0, t_final);
  const double max_step = std::min(opt.max_step, t_final);

  State x = in.x0;
  r.V0 = loop.lyapunov(x);
  Monitor mon(in, loop);
  mon.start(x);
  if (observer) observer(0.0, x);

  auto controlled = odeint::make_controlled(opt.atol, opt.rtol, ErrorStepper());
  double t = 0.0;
  double dt = std::min({max_step, 1e-3 * t_final, 0.1});
  std::int64_t attempts = 0;
  const auto wall_start = std::chrono::steady_clock::now();
  State x_prev{};
  bool decided = false;

  if (!all_finite(x)) {
    mon.set_outcome(Outcome::integrator_failure);
    decided = true;
  }
  // A run that already satisfies the certificate at t = 0 is decided before any step.
  if (!decided && in.convergence.stop_on_certificate && mon.certificate_holds()) {
    mon.set_outcome(Outcome::converged);
    decided = true;
  }

  while (!decided && t < t_final) {
    if (attempts >= opt.max_steps) {
      mon.set_outcome(Outcome::integrator_failure);  // step budget exhausted
      break;
    }
    if ((attempts & 63) == 63 && stop_requested(in)) {
      r.interrupted = true;
      break;
    }
    if ((attempts & 255) == 255 && std::isfinite(opt.max_wall_seconds)) {
      const std::chrono::duration<double> el = std::chrono::steady_clock::now() - wall_start;
      if (el.count() > opt.max_wall_seconds) {
        mon.set_outcome(Outcome::timeout);
        break;
      }
    }
    ++attempts;
    dt = std::min({dt, max_step, t_final - t});
    x_prev = x;
    const double t_prev = t;
    const double dt_tried = dt;
    const auto res = controlled.try_step(sys, x, t, dt);
    if (res == odeint::fail) {
      if (!(dt >= min_step) || !std::isfinite(dt)) {
        mon.set_outcome(Outcome::integrator_failure);  // step size collapse
        break;
      }
      continue;
    }
    if (!all_finite(x)) {
      // odeint accepts a step whose error estimate is NaN; reject it ourselves. Shrink the step
      // that was tried, not odeint's new suggestion: odeint's error norm drops the NaN, so it
      // takes the step for an exact one and suggests a 4.5 times larger step, and a quarter of
      // that would grow the step on every rejection instead of letting it collapse.
      x = x_prev;
      t = t_prev;
      dt = 0.25 * dt_tried;
      reset_fsal(controlled);
      if (!(dt >= min_step)) {
        mon.set_outcome(Outcome::integrator_failure);  // non-finite state
        break;
      }
      continue;
    }
    ++r.n_steps;
    if (observer) observer(t, x);
    if (mon.observe(t_prev, x_prev, t, x)) decided = true;
    if (!std::isfinite(dt) || dt <= 0.0) {
      mon.set_outcome(Outcome::integrator_failure);
      break;
    }
  }
  if (!decided && mon.outcome() == Outcome::not_settled && t >= t_final) mon.classify_at_horizon(t);

  ErrorStepper base;
  finish(r, mon, loop, in, t, x, base, sys, rhs_count);
  return r;
}

template <class System>
RunResult integrate_fixed_rk4(const RunInput& in, const ClosedLoop& loop, const System& system,
                              const StepObserver& observer) {
  RunResult r;
  std::int64_t rhs_count = 0;
  const CountingSystem<System> sys{system, &rhs_count};
  const double h = in.integrator.fixed_step > 0.0 ? in.integrator.fixed_step : 1e-2;
  odeint::runge_kutta4<State> stepper;
  State x = in.x0, x_prev{};
  r.V0 = loop.lyapunov(x);
  Monitor mon(in, loop);
  mon.start(x);
  if (observer) observer(0.0, x);
  double t = 0.0;
  bool decided = false;
  // As in the adaptive path: a non-finite initial state fails before any step, and a run that
  // already satisfies the certificate at t = 0 is decided there (t_end = 0).
  if (!all_finite(x)) {
    mon.set_outcome(Outcome::integrator_failure);
    decided = true;
  } else if (in.convergence.stop_on_certificate && mon.certificate_holds()) {
    mon.set_outcome(Outcome::converged);
    decided = true;
  }
  const auto n = static_cast<std::int64_t>(std::ceil(in.integrator.t_final / h - 1e-9));
  const auto wall_start = std::chrono::steady_clock::now();
  for (std::int64_t k = 0; k < n && !decided; ++k) {
    if (k >= in.integrator.max_steps) {
      mon.set_outcome(Outcome::integrator_failure);
      decided = true;
      break;
    }
    if ((k & 63) == 63 && stop_requested(in)) {
      r.interrupted = true;
      break;
    }
    // The per-run wall-clock limit, checked as often as in the adaptive loop.
    if ((k & 255) == 255 && std::isfinite(in.integrator.max_wall_seconds)) {
      const std::chrono::duration<double> el = std::chrono::steady_clock::now() - wall_start;
      if (el.count() > in.integrator.max_wall_seconds) {
        mon.set_outcome(Outcome::timeout);
        decided = true;
        break;
      }
    }
    const double step = std::min(h, in.integrator.t_final - t);
    x_prev = x;
    stepper.do_step(sys, x, t, step);
    const double t_prev = t;
    t = (k + 1 == n) ? in.integrator.t_final : t + step;
    if (!all_finite(x)) {
      mon.set_outcome(Outcome::integrator_failure);
      x = x_prev;
      decided = true;
      break;
    }
    ++r.n_steps;
    if (observer) observer(t, x);
    decided = mon.observe(t_prev, x_prev, t, x);
  }
  if (!decided) mon.classify_at_horizon(t);
  finish(r, mon, loop, in, t, x, stepper, sys, rhs_count);
  return r;
}

// Integrates with the law's right-hand side `system` by the configured method.
template <class System>
RunResult integrate_with(const RunInput& in, const ClosedLoop& loop, const System& system,
                         const StepObserver& observer) {
  if (is_fixed_step(in.integrator.method)) return integrate_fixed_rk4(in, loop, system, observer);
  RunResult r;
  const bool known = with_adaptive_method(in.integrator.method, [&]<class M>(M) {
    r = integrate_adaptive_guarded<typename M::stepper>(in, loop, system, observer);
  });
  assert(known && "the config reader accepts only registered methods");
  if (!known) r.outcome = Outcome::integrator_failure;
  return r;
}

}  // namespace

RunResult integrate_run(const RunInput& in, const StepObserver& observer) {
  const ClosedLoop loop(in.plant, in.control, in.perturbations);
  // The law (and whether any perturbation acts) is fixed here, once per run: the right-hand
  // side below is a separate instantiation for each, with no switch inside.
  return with_law(in.control.law, [&]<class L>(L) {
    if (in.perturbations.empty()) {
      return integrate_with(in, loop, LoopSystem<L, false>{&loop.constants(), nullptr}, observer);
    }
    return integrate_with(in, loop, LoopSystem<L, true>{&loop.constants(), &loop.perturbations()},
                          observer);
  });
}

}  // namespace basin
