#include "run/run.hpp"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <type_traits>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "model/so3.hpp"
#include "run/control_clock.hpp"
#include "run/forced_orbit.hpp"
#include "run/lanes.hpp"
#include "run/monitor.hpp"
#include "run/steppers.hpp"

namespace basin {

namespace odeint = boost::numeric::odeint;

Method resolved_method(const RunInput& in) {
  return resolved_method(in.integrator.method, in.integrator.rtol, in.integrator.atol,
                         in.control.law, !in.plant.has_wheels && !(in.plant.eccentricity > 0.0));
}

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

bool uses_window_rule(const RunInput& in) {
  switch (in.convergence.rule) {
    case ConvergenceRule::window:
      return true;
    case ConvergenceRule::instantaneous:
      return false;
    case ConvergenceRule::auto_:
      break;
  }
  return in.perturbations.stochastic() || forcing_period(in) > 0.0;
}

double forcing_period(const RunInput& in) {
  if (!(in.plant.omega0 > 0.0)) return 0.0;
  // An eccentric orbit repeats after one anomalistic period, 2π/n; a torque at orbital rate
  // declares its own (one orbit too).
  if (in.plant.eccentricity > 0.0) return kTwoPi / in.plant.omega0;
  return in.perturbations.forcing_period();
}

namespace {

using namespace run_detail;

// The state a system integrates: State, or RigidState for the rigid circular loop.
template <class System>
struct StateOf {
  using type = State;
};
template <class L, bool kPrincipal>
struct StateOf<RigidLoopSystem<L, kPrincipal>> {
  using type = RigidState;
};

// Counts right-hand side evaluations; the closed loop itself stays a pure const function.
template <class System>
struct CountingSystem {
  System system;
  std::int64_t* count;
  template <class X>
  void operator()(const X& x, X& dxdt, double t) const {
    ++*count;
    system(x, dxdt, t);
  }
};

// The state a stepper integrates, from the full state: itself, or its rigid part
// (dynamics/state.hpp, RigidState).
template <class X>
X narrow_to(const State& x) {
  if constexpr (std::is_same_v<X, State>)
    return x;
  else
    return rigid_part(x);
}

// The full state of x; nu is the true anomaly of a rigid circular loop, which never changes.
inline const State& widen_from(const State& x, double /*nu*/) {
  return x;
}
inline State widen_from(const RigidState& x, double nu) {
  return widen(x, nu);
}

// Continuous control: the law's torque at every instant; no control events.
struct ContinuousControl {
  void start(const State& /*x0*/) {}
  double next_event() const { return kInf; }
  bool process(double /*t*/, const State& /*x*/) { return false; }
  void remember() {}
  void recall() {}
  Measurement measured(const State& x) const { return true_measurement(x); }
};

// Sampled-data control with a zero-order hold (docs/MODEL.md#sampled-data-control). At
// t_k = k·period the controller reads the measured state (the perturbations' measure(): sensor
// noise and bias) and computes the law's torque once; the torque acts on
// [t_k + delay, t_{k+1} + delay) and is zero before t_0 + delay. The run stops its stepper at
// every sample and switch (the events) and restarts it there, so a sampled run is exact and not
// an artefact of step sizes. A law that measures β' instead of ω1 (the rate-free law has no
// gyro) gets β' as the backward difference of its last two attitude samples, zero at t_0.
template <class LawT>
class SampledControl {
 public:
  SampledControl(const LoopConstants& c, const PerturbationSet& p, const ControlTiming& timing)
      : c_(c), p_(p), clock_(timing) {}

  const Vec3* held() const { return &held_; }
  void start(const State& x0) { process(0.0, x0); }
  double next_event() const { return clock_.next_event(); }
  // Takes every sample and makes every switch due at time t; true when any was.
  bool process(double t, const State& x) {
    return clock_.process(
        t, [&](std::uint64_t k) { pending_[k & 1u] = command(k, x); },
        [&](std::uint64_t k) { held_ = pending_[k & 1u]; });
  }
  // The held torque of a step that the run may integrate again later (refine_crossing).
  void remember() { remembered_ = held_; }
  void recall() { held_ = remembered_; }
  // The measurement of the last sample (for the observer).
  Measurement measured(const State& /*x*/) const { return measured_; }

 private:
  Vec3 command(std::uint64_t k, const State& x) {
    Measurement y = true_measurement(x);
    p_.measure(k, y);
    measured_ = y;
    Vec3 w1 = y.omega_rel;
    if constexpr (LawT::measures_beta_rate) {
      const Vec3 beta_rate =
          k == 0 ? Vec3::Zero() : Vec3((y.beta - beta_prev_) / clock_.timing().period);
      beta_prev_ = y.beta;
      // The law reads ω1 only through β×ω1; this ω1 gives β×ω1 = β' (its part normal to β).
      w1 = beta_rate.cross(y.beta);
    }
    return law_torque<LawT>(c_, w1, y.alpha, y.beta, y.H);
  }

  const LoopConstants& c_;
  const PerturbationSet& p_;
  ControlClock clock_;
  Vec3 held_ = Vec3::Zero(), remembered_ = Vec3::Zero();
  Vec3 pending_[2] = {Vec3::Zero(), Vec3::Zero()};
  Vec3 beta_prev_ = Vec3::Zero();
  Measurement measured_;
};

}  // namespace

namespace run_detail {

// True when the relative equilibrium of the run's nominal loop nearest to the attitude of x is
// the target, by more than 1 degree of geodesic distance: the loop the controller was designed for
// (plant = its model Θ̂, no perturbation), whose equilibria are the critical points of U. The
// equilibria of the last design are kept per thread, since the runs of a study usually share it;
// the answer is a pure function of the design and x either way.
bool nearest_nominal_equilibrium_is_target(const RunInput& in, const State& x) {
  struct Cache {
    bool valid = false;
    Plant plant;
    Controller control;
    std::vector<Mat3> attitudes;
    std::vector<bool> is_target;
  };
  thread_local Cache cache;
  Plant nominal = in.plant;
  nominal.inertia = in.control.model_inertia;
  nominal.eccentricity = 0.0;  // the laws are designed for the circular orbit
  const Controller& c = in.control;
  const bool same = cache.valid && cache.plant.omega0 == nominal.omega0 &&
                    cache.plant.inertia == nominal.inertia &&
                    cache.plant.wheel_inertia == nominal.wheel_inertia &&
                    cache.plant.has_wheels == nominal.has_wheels && cache.control.law == c.law &&
                    cache.control.n == c.n && cache.control.m == c.m &&
                    cache.control.lambda == c.lambda && cache.control.kd == c.kd &&
                    cache.control.model_inertia == c.model_inertia;
  if (!same) {
    const EquilibriaReport rep = find_equilibria(nominal, c);
    cache = Cache{true, nominal, c, {}, {}};
    for (const Equilibrium& e : rep.equilibria) {
      cache.attitudes.push_back(attitude_matrix(e.alpha, e.beta, c.n, c.m));
      cache.is_target.push_back(e.is_target);
    }
  }
  // Nearer to the target than to every other equilibrium, by a margin: a rest point about as
  // far from both (a tie, e.g. the 90-degree rest points that saturated wheels create between
  // the target and its flip) is not the target's moved rest point.
  constexpr double kTieMargin = kPi / 180.0;
  const Mat3 R = attitude_matrix(alpha_of(x), beta_of(x), c.n, c.m);
  double to_target = kInf, to_other = kInf;
  for (std::size_t i = 0; i < cache.attitudes.size(); ++i) {
    const double d = geodesic_distance(R, cache.attitudes[i]);
    double& nearest = cache.is_target[i] ? to_target : to_other;
    nearest = std::min(nearest, d);
  }
  return to_target + kTieMargin < to_other;
}

RestPoint rest_point_of(const RunInput& in, const ClosedLoop& loop, const State& x) {
  const Controller& c = in.control;
  const Mat3 R = attitude_matrix(alpha_of(x), beta_of(x), c.n, c.m);
  // On an eccentric orbit nothing rests in the orbital frame; its rest points are those of the
  // circular orbit of the same mean motion (as in find_equilibria).
  std::optional<Mat3> E;
  if (in.plant.eccentricity > 0.0) {
    Plant circular = in.plant;
    circular.eccentricity = 0.0;
    E = rest_attitude_near(ClosedLoop(circular, c, in.perturbations), R, wheel_momentum_of(x),
                           in.convergence.equilibrium_margin);
  } else {
    E = rest_attitude_near(loop, R, wheel_momentum_of(x), in.convergence.equilibrium_margin);
  }
  if (!E) return RestPoint::none;
  const Vec3 a = *E * c.n, b = *E * c.m;
  if (std::max(angle_between(a, c.n), angle_between(b, c.m)) < in.convergence.angle_tol)
    return RestPoint::approaching;
  // In the ideal loop with an exact model the rest points are the nominal loop's equilibria,
  // and this one is not the target.
  if (loop.exact_model() && in.perturbations.empty() && in.plant.eccentricity == 0.0)
    return RestPoint::spurious;
  // Otherwise: the target's rest point moved by model error or a perturbation, or another one.
  return nearest_nominal_equilibrium_is_target(in, make_state(Vec3::Zero(), a, b))
             ? RestPoint::off_target
             : RestPoint::spurious;
}

OrbitVerdict forced_orbit_of(const RunInput& in, const ClosedLoop& loop, double t, const State& x) {
  OrbitVerdict v;
  ForcedOrbitOptions opt;
  opt.multipliers = false;
  const ForcedOrbit o = find_forced_orbit(loop, x, t, forcing_period(in), opt);
  if (!o.converged) {
    v.match = in.plant.has_wheels ? OrbitMatch::unavailable : OrbitMatch::none;
    return v;
  }
  const Controller& c = in.control;
  const double d = geodesic_distance(attitude_matrix(alpha_of(x), beta_of(x), c.n, c.m),
                                     attitude_matrix(alpha_of(o.x0), beta_of(o.x0), c.n, c.m));
  if (!(d <= in.convergence.equilibrium_margin)) return v;
  v.match =
      nearest_nominal_equilibrium_is_target(in, o.x0) ? OrbitMatch::target : OrbitMatch::other;
  // The orbit's own errors over a whole period: the window may be shorter than the forcing.
  v.err_max = std::max(o.err_n_max, o.err_m_max);
  return v;
}

double PointingWindow::last_above_in(const Lin& a, const Lin& b) const {
  const double tol = rule_tol_;
  if (!(std::max(b.n, b.m) < tol)) return b.t;
  if (std::max(a.n, a.m) < tol) return kNaN;  // both ends inside, and so is all between
  // a above, b inside: where the later of the two errors falls below tol.
  auto crossing = [&](double ea, double eb) {
    return ea >= tol && ea > eb ? (ea - tol) / (ea - eb) : 0.0;
  };
  return a.t + std::max(crossing(a.n, b.n), crossing(a.m, b.m)) * (b.t - a.t);
}

WindowStats PointingWindow::stats() const {
  WindowStats w;
  if (size_ == 0) return w;
  const double tol = rule_tol_;
  const double t_end = at(size_ - 1).t;
  const double start = std::max(0.0, t_end - length_);
  auto lin = [&](std::size_t i) {
    const Stored& p = at(i);
    return Lin{p.t, p.an, p.am, p.rate};
  };
  // The point on the segment [a, b] at time t.
  auto between = [](const Lin& a, const Lin& b, double t) {
    const double f = b.t > a.t ? (t - a.t) / (b.t - a.t) : 0.0;
    return Lin{t, a.n + f * (b.n - a.n), a.m + f * (b.m - a.m), a.r + f * (b.r - a.r)};
  };
  // The time of {e < tol} on [0, h] for e linear from e0 to e1: the interval [lo, hi].
  auto inside = [&](double e0, double e1, double h, double& lo, double& hi) {
    lo = 0.0;
    hi = h;
    if (e0 < tol && e1 < tol) return;
    if (!(e0 < tol) && !(e1 < tol)) {
      hi = 0.0;
      return;
    }
    const double s = (tol - e0) / (e1 - e0) * h;
    (e0 < tol ? hi : lo) = s;
  };
  double t_settle = dropped_last_above_;
  bool first_in_window = true;
  bool excursion_open = false;  // the window began inside an excursion above tol, not yet ended
  double span = 0.0, in2 = 0.0, im2 = 0.0, r2 = 0.0, time_inside = 0.0;
  double sn = 0.0, sm = 0.0, tn = 0.0, tm = 0.0;  // ∫e dτ and ∫τ e dτ, τ = t − start
  for (std::size_t i = 0; i + 1 < size_; ++i) {
    Lin a = lin(i), b = lin(i + 1);
    if (a.t < start) {
      // The part before the window: only the settling time looks at it.
      const Lin cut = b.t > start ? between(a, b, start) : b;
      if (const double above = last_above_in(a, cut); !std::isnan(above)) t_settle = above;
      if (b.t <= start) continue;
      a = cut;
    }
    if (first_in_window) {
      excursion_open = !(std::max(a.n, a.m) < tol);
      first_in_window = false;
    }
    if (excursion_open) {
      // A window that begins inside an excursion above tol: the run settles where it ends.
      if (std::max(b.n, b.m) < tol) {
        t_settle = last_above_in(a, b);
        excursion_open = false;
      } else {
        t_settle = b.t;
      }
    }
    const double h = b.t - a.t;
    if (!(h > 0.0)) continue;
    span += h;
    in2 += h * (a.n * a.n + a.n * b.n + b.n * b.n) / 3.0;
    im2 += h * (a.m * a.m + a.m * b.m + b.m * b.m) / 3.0;
    r2 += h * (a.r * a.r + a.r * b.r + b.r * b.r) / 3.0;
    const double ta = a.t - start, tb = b.t - start;
    sn += 0.5 * h * (a.n + b.n);
    sm += 0.5 * h * (a.m + b.m);
    tn += h / 6.0 * (ta * (2.0 * a.n + b.n) + tb * (a.n + 2.0 * b.n));
    tm += h / 6.0 * (ta * (2.0 * a.m + b.m) + tb * (a.m + 2.0 * b.m));
    double lo_n, hi_n, lo_m, hi_m;
    inside(a.n, b.n, h, lo_n, hi_n);
    inside(a.m, b.m, h, lo_m, hi_m);
    time_inside += std::max(0.0, std::min(hi_n, hi_m) - std::max(lo_n, lo_m));
  }
  w.t_settle = std::isnan(t_settle) ? 0.0 : t_settle;
  w.span = span;
  if (!(span > 0.0)) return w;
  w.rms_n = std::sqrt(in2 / span);
  w.rms_m = std::sqrt(im2 / span);
  w.rate_rms = std::sqrt(r2 / span);
  w.inside_fraction = time_inside / span;
  // The least-squares line over [0, span]: slope = ∫(τ − τ̄)e dτ / ∫(τ − τ̄)² dτ, τ̄ = span/2,
  // and the trend is the slope times the window.
  const double var = span * span * span / 12.0;
  w.trend_n = (tn - 0.5 * span * sn) / var * span;
  w.trend_m = (tm - 0.5 * span * sm) / var * span;
  return w;
}

bool Monitor::decide_by_window(double t, const State& x, bool final) {
  const WindowStats w = window_.stats();
  const double tol = conv_.angle_tol, bound = conv_.drift_fraction * tol;
  const bool pointing =
      w.rms_n < tol && w.rms_m < tol && w.inside_fraction >= conv_.pointing_quantile;
  const bool at_rest = w.rate_rms < conv_.rate_tol;
  const bool trending = std::max(std::abs(w.trend_n), std::abs(w.trend_m)) > bound;
  auto converge = [&] {
    outcome_ = Outcome::converged;
    window_t_settle_ = w.t_settle;
    return true;
  };
  // Shooting costs tens of periods of integration: after one that did not decide the run, the
  // next waits a forcing period (the run must move on the orbit's scale to change the answer).
  OrbitVerdict orbit{OrbitMatch::unavailable};
  if (forced_ && (final || (pointing && t >= next_orbit_check_))) {
    orbit = forced_orbit_of(in_, loop_, t, x);
    next_orbit_check_ = t + forcing_period(in_);
  } else if (forced_ && !final) {
    return false;
  }
  if (orbit.match != OrbitMatch::unavailable) {
    // A forced loop's reference motion is its forced orbit, not a rest point; a trend fitted
    // over the window says nothing about a periodic motion, the orbit itself does: the run is
    // on the target's orbit, and the orbit is inside the tolerance over a whole period.
    if (pointing && orbit.match == OrbitMatch::target && orbit.err_max < tol) return converge();
    if (!final) return false;
    outcome_ = orbit.match == OrbitMatch::target  ? Outcome::settled_on_forced_orbit
               : orbit.match == OrbitMatch::other ? Outcome::spurious_equilibrium
               : at_rest && trending              ? Outcome::drifting
                                                  : Outcome::not_settled;
    return true;
  }
  if (pointing && std::max(w.trend_n, w.trend_m) <= bound) return converge();
  if (at_rest && !trending) {
    const RestPoint p = rest_point_of(in_, loop_, x);
    if (p == RestPoint::off_target || p == RestPoint::spurious || final) {
      outcome_ = at_rest_outcome(p);
      return true;
    }
    return false;
  }
  if (final) outcome_ = at_rest ? Outcome::drifting : Outcome::not_settled;
  return final;
}

void finish_outputs(RunResult& r, const Monitor& mon, const ActuatorStats& act,
                    const ClosedLoop& loop, const RunInput& in, double t, const State& x) {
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
  mon.window().write_outputs(r);
  act.write_outputs(t, r);
  const Errors e = angle_errors(x, in.control);
  r.err_n_final = e.n;
  r.err_m_final = e.m;
  r.V_final = loop.lyapunov(x);
}

bool is_rigid_circular(const RunInput& in, const LoopConstants& c) {
  if (c.has_wheels || c.eccentric) return false;
  for (std::size_t i = 0; i < 3; ++i)
    if (in.x0[9 + i] != 0.0) return false;
  return true;
}

}  // namespace run_detail

namespace {

// Fills the result of a finished run from its monitor and final state; `stepper` (the run's
// base method) locates the settling time inside its step.
template <class Stepper, class Sys>
void finish(RunResult& r, const Monitor& mon, const ActuatorStats& act, const ClosedLoop& loop,
            const RunInput& in, double t, const State& x, Stepper& stepper, const Sys& sys,
            const std::int64_t& rhs_count) {
  finish_outputs(r, mon, act, loop, in, t, x);
  if (r.outcome == Outcome::converged) {
    if (!std::isnan(mon.window_t_settle()))
      r.t_settle = mon.window_t_settle();
    else if (std::isnan(mon.last_above()))
      r.t_settle = 0.0;
    else if (mon.crossing_valid())
      r.t_settle =
          refine_crossing(stepper, sys, in.control, in.convergence.angle_tol, mon.cross_t0(),
                          narrow_to<typename Stepper::state_type>(mon.cross_x0()), mon.cross_dt());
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
template <class Stepper, class Sys, class X>
double refine_crossing(Stepper& stepper, const Sys& sys, const Controller& c, double tol, double t0,
                       const X& x0, double dt) {
  const ToleranceTest test(tol);
  double lo = 0.0, hi = dt;  // err(lo) ≥ tol, err(hi) < tol
  X x{};
  for (int it = 0; it < 60 && hi - lo > 1e-13 * std::max(1.0, t0 + dt); ++it) {
    const double mid = 0.5 * (lo + hi);
    // An FSAL stepper (dopri5) caches the derivative at the end of its last step and would use
    // it as the derivative at x0 of the next trial step; every trial must start afresh from x0.
    reset_fsal(stepper);
    stepper.do_step(sys, x0, t0, x, mid);
    if (test.at_or_above(error_parts(x, c)))
      lo = mid;
    else
      hi = mid;
  }
  return t0 + lo;
}

// What both integration loops share: the monitor, the torque statistics and the control
// events, advanced once per accepted step.
template <class System, class Control>
class StepBook {
 public:
  StepBook(const RunInput& in, const ClosedLoop& loop, const System& system, Control& control,
           const State& x0)
      : mon(in, loop), system_(system), control_(control) {
    control_.start(x0);
    mon.start(x0);
    left_ = torque_at(system_, x0);
    act.start(left_, x0);
    next_event_ = control_.next_event();
  }

  // The time of the next control event (a sample or a switch); kInf for continuous control.
  double next_event() const { return next_event_; }

  // After the accepted step (t_prev, t] ending in x. Returns true when the outcome is decided;
  // `restart` tells the caller that a control event changed the right-hand side at t.
  bool accepted(double t_prev, const State& x_prev, double t, const State& x, bool& restart) {
    TorqueSample right = torque_at(system_, x);
    act.step(t - t_prev, left_, right, x);
    const bool decided = mon.observe(t_prev, x_prev, t, x);
    if (mon.crossing_valid() && mon.cross_t0() == t_prev) control_.remember();
    restart = false;
    if (!decided && t >= next_event_) {
      restart = control_.process(t, x);
      next_event_ = control_.next_event();
      if (restart) right = torque_at(system_, x);
    }
    left_ = right;
    return decided;
  }

  // Before the settling time is refined: the torque held during the crossing step.
  void before_finish() {
    if (mon.crossing_valid()) control_.recall();
  }

  // Tells `observer` the state x at t and the control acting from t on (after the events due
  // at t): the torque the statistics take next, and the controller's last measurement.
  void notify(const StepObserver& observer, double t, const State& x) const {
    if (!observer) return;
    observer(ObservedStep{t, x, left_.M, control_.measured(x)});
  }

  Monitor mon;
  ActuatorStats act;

 private:
  const System& system_;
  Control& control_;
  TorqueSample left_;
  double next_event_ = kInf;
};

// A run decided before any step: a non-finite initial state fails, and one that already
// satisfies the certificate at t = 0 (when it stops on the certificate) has converged.
bool decided_at_start(const RunInput& in, const State& x0, Monitor& mon) {
  if (!all_finite(x0)) {
    mon.set_outcome(Outcome::integrator_failure);
    return true;
  }
  if (in.convergence.stop_on_certificate && mon.certificate_holds()) {
    mon.set_outcome(Outcome::converged);
    return true;
  }
  return false;
}

// The guarded loop's checks before its next attempt: the step budget, the stop flag (every 64
// attempts) and the wall-clock limit (every 256). True when the loop must end (the outcome set,
// or the run marked interrupted).
bool attempt_refused(const RunInput& in, std::int64_t attempts,
                     std::chrono::steady_clock::time_point wall_start, Monitor& mon, RunResult& r) {
  const IntegratorOptions& opt = in.integrator;
  if (attempts >= opt.max_steps) {
    mon.set_outcome(Outcome::integrator_failure);  // step budget exhausted
    return true;
  }
  if ((attempts & 63) == 63 && stop_requested(in)) {
    r.interrupted = true;
    return true;
  }
  if ((attempts & 255) == 255 && std::isfinite(opt.max_wall_seconds)) {
    const std::chrono::duration<double> el = std::chrono::steady_clock::now() - wall_start;
    if (el.count() > opt.max_wall_seconds) {
      mon.set_outcome(Outcome::timeout);
      return true;
    }
  }
  return false;
}

template <class ErrorStepper, class System, class Control>
RunResult integrate_adaptive_guarded(const RunInput& in, const ClosedLoop& loop,
                                     const System& system, Control& control,
                                     const StepObserver& observer) {
  RunResult r;
  std::int64_t rhs_count = 0;
  const CountingSystem<System> sys{system, &rhs_count};
  const IntegratorOptions& opt = in.integrator;
  const double t_final = opt.t_final;
  const double min_step = opt.min_step > 0.0 ? opt.min_step : 1e-12 * std::max(1.0, t_final);
  const double max_step = std::min(opt.max_step, t_final);

  // The stepper integrates x (State, or the RigidState of a rigid circular loop); the monitor
  // and the observer see it as the full state.
  using X = typename ErrorStepper::state_type;
  const double nu0 = in.x0[kNuIndex] + 0.0;  // −0 becomes +0, as after a step of State
  State full = in.x0, full_prev{};
  X x = narrow_to<X>(full);
  r.V0 = loop.lyapunov(full);
  StepBook<System, Control> book(in, loop, system, control, full);
  Monitor& mon = book.mon;
  book.notify(observer, 0.0, full);

  auto controlled = odeint::make_controlled(opt.atol, opt.rtol, ErrorStepper());
  double t = 0.0;
  double dt = std::min({max_step, 1e-3 * t_final, 0.1});
  std::int64_t attempts = 0;
  const auto wall_start = std::chrono::steady_clock::now();
  X x_prev{};
  bool decided = decided_at_start(in, full, mon);

  while (!decided && t < t_final) {
    if (attempt_refused(in, attempts, wall_start, mon, r)) break;
    ++attempts;
    dt = std::min({dt, max_step, t_final - t});
    // A step never crosses a control event: it ends on it, exactly.
    const double dt_free = dt;
    const double t_event = book.next_event();
    const bool to_event = t_event - t <= dt;
    if (to_event) dt = t_event - t;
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
    if (to_event) {
      t = t_event;                 // not t_prev + (t_event − t_prev), which may round off it
      dt = std::max(dt, dt_free);  // the shortened step says nothing about the step size
    }
    ++r.n_steps;
    full_prev = full;
    full = widen_from(x, nu0);
    bool restart = false;
    if (book.accepted(t_prev, full_prev, t, full, restart)) decided = true;
    book.notify(observer, t, full);
    if (restart) reset_fsal(controlled);  // the right-hand side changed at t
    if (!std::isfinite(dt) || dt <= 0.0) {
      mon.set_outcome(Outcome::integrator_failure);
      break;
    }
  }
  if (!decided && mon.outcome() == Outcome::not_settled && t >= t_final)
    mon.classify_at_horizon(t, full);

  book.before_finish();
  ErrorStepper base;
  finish(r, mon, book.act, loop, in, t, full, base, sys, rhs_count);
  return r;
}

template <class System, class Control>
RunResult integrate_fixed_rk4(const RunInput& in, const ClosedLoop& loop, const System& system,
                              Control& control, const StepObserver& observer) {
  RunResult r;
  std::int64_t rhs_count = 0;
  const CountingSystem<System> sys{system, &rhs_count};
  const double h = in.integrator.fixed_step > 0.0 ? in.integrator.fixed_step : 1e-2;
  const double t_final = in.integrator.t_final;
  odeint::runge_kutta4<State> stepper;
  State x = in.x0, x_prev{};
  r.V0 = loop.lyapunov(x);
  StepBook<System, Control> book(in, loop, system, control, x);
  Monitor& mon = book.mon;
  book.notify(observer, 0.0, x);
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
  // Steps of h on the grid k·h; a control event between two grid points splits that step.
  const auto n = static_cast<std::int64_t>(std::ceil(t_final / h - 1e-9));
  const auto wall_start = std::chrono::steady_clock::now();
  std::int64_t k = 0;        // grid steps done
  double t_grid_prev = 0.0;  // the last grid point reached
  for (std::int64_t attempt = 0; k < n && !decided; ++attempt) {
    if (attempt >= in.integrator.max_steps) {
      mon.set_outcome(Outcome::integrator_failure);
      decided = true;
      break;
    }
    if ((attempt & 63) == 63 && stop_requested(in)) {
      r.interrupted = true;
      break;
    }
    // The per-run wall-clock limit, checked as often as in the adaptive loop.
    if ((attempt & 255) == 255 && std::isfinite(in.integrator.max_wall_seconds)) {
      const std::chrono::duration<double> el = std::chrono::steady_clock::now() - wall_start;
      if (el.count() > in.integrator.max_wall_seconds) {
        mon.set_outcome(Outcome::timeout);
        decided = true;
        break;
      }
    }
    const double step_grid = std::min(h, t_final - t_grid_prev);
    const double t_grid = (k + 1 == n) ? t_final : t_grid_prev + step_grid;
    const double t_event = book.next_event();
    const bool to_event = t_event < t_grid;
    const double t_next = to_event ? t_event : t_grid;
    const double step = to_event ? t_event - t : (t == t_grid_prev ? step_grid : t_grid - t);
    x_prev = x;
    stepper.do_step(sys, x, t, step);
    const double t_prev = t;
    t = t_next;
    if (!to_event) {
      ++k;
      t_grid_prev = t_grid;
    }
    if (!all_finite(x)) {
      mon.set_outcome(Outcome::integrator_failure);
      x = x_prev;
      decided = true;
      break;
    }
    ++r.n_steps;
    bool restart = false;
    decided = book.accepted(t_prev, x_prev, t, x, restart);
    book.notify(observer, t, x);
  }
  if (!decided && !r.interrupted) mon.classify_at_horizon(t, x);
  book.before_finish();
  finish(r, mon, book.act, loop, in, t, x, stepper, sys, rhs_count);
  return r;
}

// Integrates with the configured adaptive method, over the state type of `system`.
template <class System, class Control>
RunResult integrate_adaptive(const RunInput& in, const ClosedLoop& loop, const System& system,
                             Control& control, const StepObserver& observer) {
  RunResult r;
  using X = typename StateOf<System>::type;
  const bool known = with_adaptive_method(in.integrator.method, [&]<class M>(M) {
    r = integrate_adaptive_guarded<typename M::template stepper_for<X>>(in, loop, system, control,
                                                                        observer);
  });
  assert(known && "the config reader accepts only registered methods");
  if (!known) r.outcome = Outcome::integrator_failure;
  return r;
}

// Integrates with the law's right-hand side `system` by the configured method.
template <class System, class Control>
RunResult integrate_with(const RunInput& in, const ClosedLoop& loop, const System& system,
                         Control& control, const StepObserver& observer) {
  if (is_fixed_step(in.integrator.method))
    return integrate_fixed_rk4(in, loop, system, control, observer);
  return integrate_adaptive(in, loop, system, control, observer);
}

}  // namespace

RunResult integrate_run(const RunInput& in, const StepObserver& observer) {
  // The hot path of most studies runs through the lane kernels, here with one lane: the same
  // arithmetic as a run of integrate_runs in any lane (run/lanes.hpp).
  if (auto r = run_detail::integrate_in_lane(in, observer)) return *std::move(r);
  if (in.integrator.method == Method::auto_) {
    RunInput chosen = in;
    chosen.integrator.method = resolved_method(in);
    return integrate_run(chosen, observer);
  }
  const ClosedLoop loop(in.plant, in.control, in.perturbations);
  const LoopConstants* c = &loop.constants();
  const PerturbationSet* p = &loop.perturbations();
  // The law and the loop kind are fixed here, once per run: the right-hand side below is a
  // separate instantiation for each, with no switch inside.
  return with_law(in.control.law, [&]<class L>(L) {
    if (in.perturbations.empty()) {
      ContinuousControl control;
      if constexpr (!L::needs_wheels) {
        // The rigid circular loop integrates its 9-component state (the same numbers).
        if (!is_fixed_step(in.integrator.method) && is_rigid_circular(in, *c)) {
          if (RigidLoopSystem<L, true>::applies(*c))
            return integrate_adaptive(in, loop, RigidLoopSystem<L, true>{c}, control, observer);
          return integrate_adaptive(in, loop, RigidLoopSystem<L, false>{c}, control, observer);
        }
      }
      return integrate_with(in, loop, LoopSystem<L, LoopKind::ideal>{c}, control, observer);
    }
    const ControlTiming timing = in.perturbations.timing();
    if (!timing.sampled()) {
      ContinuousControl control;
      return integrate_with(in, loop, LoopSystem<L, LoopKind::perturbed>{c, p}, control, observer);
    }
    SampledControl<L> control(*c, *p, timing);
    return integrate_with(in, loop, LoopSystem<L, LoopKind::sampled>{c, p, control.held()}, control,
                          observer);
  });
}

}  // namespace basin
