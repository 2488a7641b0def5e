// The monitor of one run (docs/MODEL.md#outcomes): what it watches at every accepted step,
// how it decides the outcome, and the torque statistics. Shared by the integration loops of
// run.cpp (one run, any stepper) and of lanes.cpp (runs in SIMD lanes); internal to run/.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "run/monitor_arith.hpp"
#include "run/run.hpp"

namespace basin::run_detail {

// The tag of the scalar monitor's instantiations of monitor_arith.hpp.
struct Scalar {};

// True when the relative equilibrium of the run's nominal loop nearest to the attitude of x is
// the target (run.cpp).
bool nearest_nominal_equilibrium_is_target(const RunInput& in, const State& x);

// What a run at rest outside the tolerance rests at (run.cpp): the rest point of its own loop
// (ClosedLoop::rest_rates: no noise, mean torques) found near its attitude, within
// convergence.equilibrium_margin, and what that rest point is.
enum class RestPoint {
  none,         // no rest point of its loop within the margin: the run is drifting
  approaching,  // the rest point lies inside the tolerance: the run is still converging
  off_target,   // the rest point continues the target, outside the tolerance
  spurious,     // the rest point is another equilibrium
};
RestPoint rest_point_of(const RunInput& in, const ClosedLoop& loop, const State& x);

inline Outcome at_rest_outcome(RestPoint p) {
  switch (p) {
    case RestPoint::off_target:
      return Outcome::settled_off_target;
    case RestPoint::spurious:
      return Outcome::spurious_equilibrium;
    case RestPoint::none:
      return Outcome::drifting;
    case RestPoint::approaching:
      break;
  }
  return Outcome::not_settled;
}

// A periodically forced run's final state x at t against the forced periodic orbit of its own
// loop through it (run/forced_orbit.hpp): none within the margin, the orbit that continues the
// target, or one about another equilibrium;
// `unavailable` when the loop has no forced-orbit analysis (a gyrostat): the run is then judged
// by the window's trend as an unforced one.
enum class OrbitMatch { none, target, other, unavailable };
struct OrbitVerdict {
  OrbitMatch match = OrbitMatch::none;
  double err_max = kNaN;  // the orbit's largest max(err_n, err_m) over one period [rad]
};
OrbitVerdict forced_orbit_of(const RunInput& in, const ClosedLoop& loop, double t, const State& x);

// A rigid plant on a circular orbit whose initial wheel momentum is zero: its H stays zero and
// its ν constant, so it integrates the 9-component rigid state (run.cpp's RigidLoopSystem, and
// the lane kernels).
bool is_rigid_circular(const RunInput& in, const LoopConstants& c);

inline void store(const Vec3& v, double* out) {
  for (int i = 0; i < 3; ++i) out[i] = v[i];
}

template <class X>
bool all_finite(const X& x) {
  for (double v : x)
    if (!std::isfinite(v)) return false;
  return true;
}

struct Errors {
  double n, m;
  double max() const { return std::max(n, m); }
};

// An angle before its atan2: angle_between(a, t) = atan2(s, c), s = |a×t|, c = a·t.
struct AngleParts {
  double s, c;
  double angle() const { return std::atan2(s, c); }
};

inline AngleParts angle_parts(const Vec3& a, const Vec3& t) {
  return {a.cross(t).norm(), a.dot(t)};
}

// The two pointing errors before their atan2 (the monitor needs the angles themselves only in
// the final window and near a tolerance crossing).
struct ErrorParts {
  AngleParts n, m;
  Errors angles() const { return {n.angle(), m.angle()}; }
};

template <class X>
ErrorParts error_parts(const X& x, const Controller& c) {
  return {angle_parts(alpha_of(x), c.n), angle_parts(beta_of(x), c.m)};
}

template <class X>
Errors angle_errors(const X& x, const Controller& c) {
  return error_parts(x, c).angles();
}

// Decides `angle_errors(x).max() < tol` without an atan2 when the answer is clear: atan2(s, c)
// < tol ⟺ s < c tan(tol) for c > 0, and the bounds tan(tol)(1 ∓ 1e-6) leave a margin far
// above the rounding of either side. Near the boundary, and for any non-finite or degenerate
// part, it computes the angles as before, so the answer is always the same as theirs.
class ToleranceTest {
 public:
  explicit ToleranceTest(double tol)
      : tol_(tol),
        tan_lo_(tol > 0.0 && tol < 1.5 ? std::tan(tol) * (1.0 - 1e-6) : kNaN),
        tan_hi_(tol > 0.0 && tol < 1.5 ? std::tan(tol) * (1.0 + 1e-6) : kNaN) {}

  // e.angles().max() < tol.
  bool inside(const ErrorParts& e) const {
    const int d = decided(e);
    return d != 0 ? d < 0 : e.angles().max() < tol_;
  }
  // The bounds of the quick test: s < c·lo is surely inside, s > c·hi surely not (NaN: no
  // quick test).
  double lo() const { return tan_lo_; }
  double hi() const { return tan_hi_; }
  // e.angles().max() >= tol (not quite !inside: for a NaN angle both are false).
  bool at_or_above(const ErrorParts& e) const {
    const int d = decided(e);
    return d != 0 ? d > 0 : e.angles().max() >= tol_;
  }

 private:
  // −1: both errors surely below tol; +1: one surely not; 0: undecided.
  int decided(const ErrorParts& e) const {
    const int n = side(e.n), m = side(e.m);
    if (n > 0 || m > 0) return n == 0 || m == 0 ? 0 : 1;
    return n < 0 && m < 0 ? -1 : 0;
  }
  int side(const AngleParts& p) const {
    if (std::isnan(tan_lo_)) return 0;
    const auto [inside, outside] = tolerance_sides<Scalar>(p.s, p.c, tan_lo_, tan_hi_);
    return inside ? -1 : outside ? 1 : 0;
  }
  double tol_, tan_lo_, tan_hi_;
};

inline double invariant_drift_of(const State& x) {
  const Vec3 a = alpha_of(x), b = beta_of(x);
  return std::max({std::abs(a.norm() - 1.0), std::abs(b.norm() - 1.0), std::abs(a.dot(b))});
}

inline bool stop_requested(const RunInput& in) {
  return in.stop != nullptr && in.stop->load(std::memory_order_relaxed);
}

// The final window of a run (ConvergenceOptions::window; 0 means one orbit).
inline double window_length(const RunInput& in) {
  return in.convergence.window > 0.0 ? in.convergence.window : kTwoPi / in.plant.omega0;
}

// Statistics of the trailing window [t_end − W, t_end] (the window rule,
// docs/MODEL.md#outcomes), with the errors and |ω1| taken as linear in time between accepted
// steps, time-weighted.
struct WindowStats {
  double span = 0.0;                  // the time covered [s]
  double rms_n = kNaN, rms_m = kNaN;  // RMS of err_n, err_m [rad]
  double inside_fraction = 0.0;       // fraction of the time with max(err_n, err_m) < tol
  // The least-squares trend of err_n, err_m: slope × W [rad].
  double trend_n = kNaN, trend_m = kNaN;
  double rate_rms = kNaN;  // RMS of |ω1| [rad/s]
  // The settling time of a run the window finds converged: the last time at or before the
  // window's start with max(err_n, err_m) >= tol, or, when the window begins inside such an
  // excursion, the end of that excursion (between two steps, where the linear errors cross
  // tol); 0 when there is none [s]. Later excursions inside the window are the jitter that the
  // pointing quantile allows.
  double t_settle = 0.0;
};

// The pointing errors at the accepted steps of the trailing window, for its RMS and max (and,
// with `rule_tol` > 0, the window rule's statistics, which also keep |ω1| and the angles
// themselves). Between steps the errors are taken as linear in time. The points live in a ring
// buffer; when it is full, the points before the window (all but the last one before it) make
// room, and only a window with more points than the buffer holds makes it grow. So a step costs
// one store, and the memory is bounded by the steps in one window.
class PointingWindow {
 public:
  explicit PointingWindow(double length, double rule_tol = 0.0)
      : length_(length), rule_tol_(rule_tol), pts_(kInitialCapacity) {}

  [[gnu::always_inline]] void add(double t, const ErrorParts& e, double rate = kNaN) {
    add(t, e.n.s, e.n.c, e.m.s, e.m.c, rate);
  }
  // The same from the parts, stored one by one (a point built on the stack and copied whole
  // made the store of each point wait for the loads of its parts: store forwarding fails on
  // the copy's wider loads).
  [[gnu::always_inline]] void add(double t, double sn, double cn, double sm, double cm,
                                  double rate = kNaN) {
    if (size_ == pts_.size()) make_room(t);
    Stored& p = pts_[(head_ + size_) & (pts_.size() - 1)];
    p.t = t;
    p.e.n.s = sn;
    p.e.n.c = cn;
    p.e.m.s = sm;
    p.e.m.c = cm;
    p.rate = rate;
    if (rule_tol_ > 0.0) {
      const Errors a = p.e.angles();
      p.an = a.n;
      p.am = a.m;
    }
    ++size_;
  }

  // RMS and max over [max(0, t_end − length), t_end]; t_end is the last point's time.
  void write_outputs(RunOutputs& r) const {
    if (size_ == 0) return;
    const double t_end = at(size_ - 1).t;
    const double start = std::max(0.0, t_end - length_);
    r.window_start = start;
    double in = 0.0, im = 0.0, span = 0.0;
    double mn = 0.0, mm = 0.0;
    bool any = false;
    // The angles of the window's points, computed here once: the points before it never need
    // theirs.
    const std::size_t first = first_needed(t_end);
    Errors ea = at(first).angles(), eb{};
    for (std::size_t i = first; i + 1 < size_; ++i, ea = eb) {
      const Point a{at(i).t, ea.n, ea.m};
      eb = at(i + 1).angles();
      const Point b{at(i + 1).t, eb.n, eb.m};
      if (b.t <= start) continue;
      const double lo = std::max(a.t, start);
      const double f = b.t > a.t ? (lo - a.t) / (b.t - a.t) : 0.0;
      const double n0 = a.n + f * (b.n - a.n), m0 = a.m + f * (b.m - a.m);
      const double h = b.t - lo;
      // ∫ of the square of a linear function over the segment.
      in += h * (n0 * n0 + n0 * b.n + b.n * b.n) / 3.0;
      im += h * (m0 * m0 + m0 * b.m + b.m * b.m) / 3.0;
      span += h;
      mn = std::max({mn, n0, b.n});
      mm = std::max({mm, m0, b.m});
      any = true;
    }
    if (!any || !(span > 0.0)) {  // a run decided at its first point
      const Errors last = at(size_ - 1).angles();
      r.err_n_rms_window = r.err_n_max_window = last.n;
      r.err_m_rms_window = r.err_m_max_window = last.m;
      return;
    }
    r.err_n_rms_window = std::sqrt(in / span);
    r.err_m_rms_window = std::sqrt(im / span);
    r.err_n_max_window = mn;
    r.err_m_max_window = mm;
  }

  // The window rule's statistics over [t_end − length, t_end], t_end the last point's time
  // (only with rule_tol > 0).
  WindowStats stats() const;

 private:
  static constexpr std::size_t kInitialCapacity = 256;  // a power of two, as every capacity
  struct Point {
    double t, n, m;
  };
  struct Stored {
    double t;
    ErrorParts e;
    double rate;    // |ω1| (NaN when not given)
    double an, am;  // the angles, kept for the window rule only
    Errors angles() const { return e.angles(); }
  };

  const Stored& at(std::size_t i) const { return pts_[(head_ + i) & (pts_.size() - 1)]; }

  // The index of the last point at or before t − length (the window's left neighbour), or 0.
  std::size_t first_needed(double t) const {
    const double start = t - length_;
    std::size_t i = 0;
    while (i + 1 < size_ && at(i + 1).t <= start) ++i;
    return i;
  }

  // Before adding the point at t to a full buffer: drop the points the window of t does not
  // need; if that frees nothing, double the buffer. The window rule remembers the last time at
  // or above its tolerance among the dropped segments (for WindowStats::t_settle).
  [[gnu::noinline]] void make_room(double t) {
    const std::size_t drop = first_needed(t);
    if (drop > 0) {
      if (rule_tol_ > 0.0) {
        for (std::size_t i = 0; i < drop; ++i) {
          const double above = last_above_in(at(i), at(i + 1));
          if (!std::isnan(above)) dropped_last_above_ = above;
        }
      }
      head_ = (head_ + drop) & (pts_.size() - 1);
      size_ -= drop;
      return;
    }
    std::vector<Stored> grown(2 * pts_.size());
    for (std::size_t i = 0; i < size_; ++i) grown[i] = at(i);
    pts_ = std::move(grown);
    head_ = 0;
  }

  // The last time in [a.t, b.t] at which max(err_n, err_m), linear between the two points, is
  // at or above rule_tol_; NaN when it is below it throughout.
  double last_above_in(const Stored& a, const Stored& b) const {
    return last_above_in(Lin{a.t, a.an, a.am, a.rate}, Lin{b.t, b.an, b.am, b.rate});
  }
  // A point of the window rule with its angles: t, err_n, err_m, |ω1|.
  struct Lin {
    double t, n, m, r;
  };
  double last_above_in(const Lin& a, const Lin& b) const;

  double length_;
  double rule_tol_;  // > 0: keep what the window rule needs
  std::vector<Stored> pts_;
  std::size_t head_ = 0, size_ = 0;
  double dropped_last_above_ = kNaN;  // see make_room
};

// The applied torque at one point of the run and the limits acting there.
struct TorqueSample {
  Vec3 M = Vec3::Zero();
  unsigned limits = 0;
};

template <class System>
TorqueSample torque_at(const System& system, const State& x) {
  TorqueSample s;
  s.M = system.applied_torque(x, &s.limits);
  return s;
}

// Peak, RMS and integral of the applied torque and the time the actuators spend at a limit,
// by the trapezoid rule over the accepted steps (RunOutputs).
class ActuatorStats {
 public:
  void start(const TorqueSample& s, const State& x) { peaks(s, x); }
  void step(double dt, const TorqueSample& left, const TorqueSample& right, const State& x) {
    step_parts(dt, left.M.norm(), right.M.norm(), left.limits, right.limits, right.M.cwiseAbs(),
               Vec3(wheel_momentum_of(x)).cwiseAbs());
  }
  // step() from the norms |M| at both ends, the limits acting there, and the componentwise
  // |M| and |H| at the right end.
  void step_parts(double dt, double nl, double nr, unsigned left_limits, unsigned right_limits,
                  const Vec3& M_abs, const Vec3& H_abs) {
    const auto flag = [](bool on) { return on ? 1.0 : 0.0; };
    add_torque_step<Scalar>(effort_, square_, saturated_, at_momentum_limit_, dt, nl, nr,
                            flag(left_limits != 0), flag(right_limits != 0),
                            flag((left_limits & kMomentumLimited) != 0),
                            flag((right_limits & kMomentumLimited) != 0));
    torque_peak_ = torque_peak_.cwiseMax(M_abs);
    momentum_peak_ = momentum_peak_.cwiseMax(H_abs);
  }
  // What step_parts changes: for a loop that takes such steps itself (the lanes' quiet steps,
  // lanes.cpp).
  struct Running {
    double effort, square, saturated, at_momentum_limit;
    Vec3 torque_peak, momentum_peak;
  };
  Running running() const {
    return {effort_, square_, saturated_, at_momentum_limit_, torque_peak_, momentum_peak_};
  }
  void set_running(const Running& r) {
    effort_ = r.effort;
    square_ = r.square;
    saturated_ = r.saturated;
    at_momentum_limit_ = r.at_momentum_limit;
    torque_peak_ = r.torque_peak;
    momentum_peak_ = r.momentum_peak;
  }

  void write_outputs(double t_end, RunOutputs& r) const {
    store(torque_peak_, r.torque_peak);
    store(momentum_peak_, r.wheel_momentum_peak);
    r.control_effort = effort_;
    r.torque_rms = t_end > 0.0 ? std::sqrt(square_ / t_end) : torque_peak_.norm();
    r.saturated_fraction = t_end > 0.0 ? saturated_ / t_end : 0.0;
    r.momentum_limit_time = at_momentum_limit_;
  }

 private:
  void peaks(const TorqueSample& s, const State& x) {
    torque_peak_ = torque_peak_.cwiseMax(s.M.cwiseAbs());
    momentum_peak_ = momentum_peak_.cwiseMax(Vec3(wheel_momentum_of(x)).cwiseAbs());
  }
  Vec3 torque_peak_ = Vec3::Zero(), momentum_peak_ = Vec3::Zero();
  double effort_ = 0.0, square_ = 0.0, saturated_ = 0.0, at_momentum_limit_ = 0.0;
};

class Monitor {
 public:
  Monitor(const RunInput& in, const ClosedLoop& loop)
      : in_(in),
        loop_(loop),
        conv_(in.convergence),
        cert_level_(certificate_level(loop, in.convergence)),
        dwell_(in.convergence.dwell),
        window_len_(window_length(in)),
        window_rule_(uses_window_rule(in)),
        forced_(forcing_period(in) > 0.0),
        window_(window_length(in), window_rule_ ? in.convergence.angle_tol : 0.0),
        tol_test_(in.convergence.angle_tol) {}

  // Returns true when the run's outcome is decided and integration should stop.
  bool observe(double t_prev, const State& x_prev, double t, const State& x) {
    const bool decided = observe_parts(
        t_prev, t, invariant_drift_of(x), omega_rel_of(x).norm(), wheel_momentum_of(x).norm(),
        error_parts(x, in_.control), [&] { return loop_.lyapunov(x); }, [&] { return x; });
    if (crossing_started()) cross_x0_ = x_prev;
    return decided;
  }

  // observe() from the quantities of the step's end state x: the invariant drift, |ω1|, |H|,
  // the pointing error parts, V(x) (`lyapunov()`, called only when the certificate needs it)
  // and x itself (`state()`, called only when a rest point or a forced orbit is looked for).
  // After it, crossing_started() tells whether the step (t_prev, t] began a last tolerance
  // crossing; its start state is then the caller's to keep (observe() keeps it in cross_x0()).
  template <class Lyapunov, class StateFn>
  bool observe_parts(double t_prev, double t, double drift, double rate, double momentum,
                     const ErrorParts& e, Lyapunov&& lyapunov, StateFn&& state) {
    drift_ = std::max(drift_, drift);
    rate_max_ = std::max(rate_max_, rate);
    momentum_max_ = std::max(momentum_max_, momentum);
    crossing_started_ = false;
    if (!(rate <= conv_.rate_bound) || !(momentum <= conv_.momentum_bound)) {
      outcome_ = Outcome::diverged;
      return true;
    }
    window_.add(t, e, rate);
    const bool inside = tol_test_.inside(e);
    if (!inside) {
      last_above_ = t;
      crossing_valid_ = false;
    } else if (!was_inside_) {
      // The last crossing lies in (t_prev, t]; remember the step to refine it later.
      crossing_valid_ = true;
      crossing_started_ = true;
      cross_t0_ = t_prev;
      cross_dt_ = t - t_prev;
    }
    was_inside_ = inside;

    if (cert_level_ > 0.0 && inside && lyapunov() < cert_level_) certified_ = true;
    if (certified_ && conv_.stop_on_certificate) {
      outcome_ = Outcome::converged;
      return true;
    }
    if (window_rule_) {
      // The window's statistics decide, at checks an eighth of a window apart once a whole
      // window has passed (docs/MODEL.md#outcomes).
      if (!conv_.stop_on_dwell || !(t >= next_check_)) return false;
      next_check_ = t + 0.125 * window_len_;
      return t >= window_len_ && decide_by_window(t, state(), false);
    }

    const bool at_rest = rate < conv_.rate_tol;
    if (!at_rest) {
      rest_since_ = kNaN;
      rest_renewed_ = false;
    } else if (std::isnan(rest_since_)) {
      rest_since_ = t;
      rest_err_ = e.angles();
    }
    if (!(inside && at_rest))
      target_since_ = kNaN;
    else if (std::isnan(target_since_))
      target_since_ = t;

    if (!std::isnan(rest_since_) && t - rest_since_ >= dwell_) {
      const bool target_dwell = !std::isnan(target_since_) && t - target_since_ >= dwell_;
      if (target_dwell && conv_.stop_on_dwell) {
        outcome_ = Outcome::converged;
        return true;
      }
      if (inside && !conv_.stop_on_dwell) {
        // Without early stop the horizon decides; the rest clock starts again so that the next
        // dwell's end is the next event.
        rest_since_ = t;
        rest_err_ = e.angles();
        rest_renewed_ = true;
      } else if (!inside) {
        // At rest for a dwell outside the tolerance. No trend over it and a rest point of the
        // run's own loop within the margin decide it; otherwise the next dwell is judged
        // afresh (a creeping run is not at an equilibrium).
        const Errors now = e.angles();
        rest_trending_ = trend_of(now) > conv_.drift_fraction * conv_.angle_tol;
        if (!rest_trending_ && conv_.stop_on_dwell) {
          const RestPoint p = rest_point_of(in_, loop_, state());
          if (p == RestPoint::off_target || p == RestPoint::spurious) {
            outcome_ = at_rest_outcome(p);
            return true;
          }
        }
        rest_since_ = t;
        rest_err_ = now;
        rest_renewed_ = true;
      }
    }
    return false;
  }

  // Quiet steps (the lanes' vector path, lanes.cpp): while the quantities at a step's end stay
  // within these bounds, observe_parts would change nothing but the running maxima, last_above
  // and the window, so a loop may take the step without it, updating those itself (running,
  // set_running, add_window_point), and call observe_parts for any other step. The bounds: the
  // tolerance test decided quickly (ToleranceTest::lo, hi) on the same side as the last step
  // (`inside`); rate <= rate_bound and momentum <= momentum_bound; (rate < rate_tol) == at_rest;
  // not (inside and V < cert_level); not (t − rest_since >= dwell). Under the window rule there
  // is no rest (rate_tol is −∞), and the next check of the window is that last bound (rest_since
  // = the check's time, dwell = 0; NaN without early stop). `possible` is false when no step can
  // be quiet (a decided run, a tolerance without the quick test).
  struct QuietBounds {
    bool possible, inside, at_rest;
    double tan_lo, tan_hi, rate_tol, rate_bound, momentum_bound, rest_since, dwell, cert_level;
  };
  QuietBounds quiet_bounds() const {
    QuietBounds b{};
    b.possible = outcome_ == Outcome::not_settled && !std::isnan(tol_test_.lo());
    b.inside = was_inside_;
    b.tan_lo = tol_test_.lo();
    b.tan_hi = tol_test_.hi();
    b.rate_bound = conv_.rate_bound;
    b.momentum_bound = conv_.momentum_bound;
    if (window_rule_) {
      b.at_rest = false;
      b.rate_tol = -kInf;
      b.rest_since = conv_.stop_on_dwell ? next_check_ : kNaN;
      b.dwell = 0.0;
    } else {
      b.at_rest = !std::isnan(rest_since_);
      b.rate_tol = conv_.rate_tol;
      b.rest_since = rest_since_;  // NaN when not at rest: t − NaN >= dwell never holds
      // The dwell's end is an event whether or not it may stop the run (observe_parts judges
      // the rest there either way).
      b.dwell = dwell_;
    }
    // Once certified (and not stopped by it), V no longer matters.
    b.cert_level = cert_level_ > 0.0 && !certified_ ? cert_level_ : -kInf;
    return b;
  }
  struct Running {
    double drift, rate_max, momentum_max, last_above;
  };
  Running running() const { return {drift_, rate_max_, momentum_max_, last_above_}; }
  void set_running(const Running& r) {
    drift_ = r.drift;
    rate_max_ = r.rate_max;
    momentum_max_ = r.momentum_max;
    last_above_ = r.last_above;
  }
  void add_window_point(double t, double sn, double cn, double sm, double cm, double rate) {
    window_.add(t, sn, cn, sm, cm, rate);
  }

  // Classification at the horizon t, x the final state, for a run that was not stopped early.
  void classify_at_horizon(double t, const State& x) {
    if (certified_) {
      outcome_ = Outcome::converged;
      return;
    }
    if (window_rule_) {
      outcome_ = Outcome::not_settled;
      if (t >= window_len_) decide_by_window(t, x, true);
      return;
    }
    outcome_ = Outcome::not_settled;
    if (!std::isnan(target_since_) && t - target_since_ >= dwell_) {
      outcome_ = Outcome::converged;
      return;
    }
    if (std::isnan(rest_since_) || was_inside_) return;
    bool trending;
    if (t - rest_since_ >= dwell_)
      trending = trend_of(angle_errors(x, in_.control)) > conv_.drift_fraction * conv_.angle_tol;
    else if (rest_renewed_)
      trending = rest_trending_;  // at rest since before the last dwell's end: its verdict
    else
      return;  // at rest for less than a dwell
    if (trending) {
      outcome_ = Outcome::drifting;
      return;
    }
    const RestPoint p = rest_point_of(in_, loop_, x);
    if (p != RestPoint::approaching) outcome_ = at_rest_outcome(p);
  }

  void start(const State& x0) {
    drift_ = invariant_drift_of(x0);
    rate_max_ = omega_rel_of(x0).norm();
    momentum_max_ = wheel_momentum_of(x0).norm();
    const ErrorParts e = error_parts(x0, in_.control);
    const double rate = omega_rel_of(x0).norm();
    window_.add(0.0, e, rate);
    was_inside_ = tol_test_.inside(e);
    last_above_ = was_inside_ ? kNaN : 0.0;
    if (rate < conv_.rate_tol) {
      rest_since_ = 0.0;
      rest_err_ = e.angles();
    }
    if (was_inside_ && rate < conv_.rate_tol) target_since_ = 0.0;
    if (cert_level_ > 0.0 && was_inside_ && loop_.lyapunov(x0) < cert_level_) certified_ = true;
    next_check_ = 0.0;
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
  bool crossing_started() const { return crossing_started_; }
  double cross_t0() const { return cross_t0_; }
  double cross_dt() const { return cross_dt_; }
  const State& cross_x0() const { return cross_x0_; }
  const PointingWindow& window() const { return window_; }
  // The settling time of a run the window rule found converged (WindowStats::t_settle): the
  // loops use it instead of locating the last crossing; NaN otherwise.
  double window_t_settle() const { return window_t_settle_; }

 private:
  // The larger change of err_n, err_m since the rest began (or since the last dwell's end).
  double trend_of(const Errors& now) const {
    return std::max(std::abs(now.n - rest_err_.n), std::abs(now.m - rest_err_.m));
  }

  // The window rule's decision at t (x the state there); `final` at the horizon, where it
  // always decides. Returns true when decided. docs/MODEL.md#outcomes states the rule.
  bool decide_by_window(double t, const State& x, bool final);

  const RunInput& in_;
  const ClosedLoop& loop_;
  const ConvergenceOptions& conv_;
  double cert_level_;
  double dwell_;
  double window_len_;
  bool window_rule_;  // the window rule judges the run (uses_window_rule)
  bool forced_;       // a periodically forced loop (forcing_period > 0)
  PointingWindow window_;
  ToleranceTest tol_test_;
  Outcome outcome_ = Outcome::not_settled;
  bool certified_ = false;
  bool was_inside_ = false;
  double drift_ = 0.0, rate_max_ = 0.0, momentum_max_ = 0.0;
  double last_above_ = kNaN;  // last step end with err ≥ tol
  double rest_since_ = kNaN, target_since_ = kNaN;
  Errors rest_err_{kNaN, kNaN};    // the errors where the rest (or its last dwell) began
  bool rest_renewed_ = false;      // rest_since_ is the end of a dwell judged at rest
  bool rest_trending_ = false;     // that dwell's error changed by more than the drift bound
  double next_check_ = 0.0;        // window rule: the next time the window is judged
  double next_orbit_check_ = 0.0;  // forced loop: the earliest next orbit shooting
  double window_t_settle_ = kNaN;
  bool crossing_valid_ = false;
  bool crossing_started_ = false;  // by the last observed step
  double cross_t0_ = 0.0, cross_dt_ = 0.0;
  State cross_x0_{};
};

// Fills every output of a finished run from its monitor, torque statistics and final state x
// at t, except t_settle and n_rhs (the loops locate the settling time each their own way).
void finish_outputs(RunResult& r, const Monitor& mon, const ActuatorStats& act,
                    const ClosedLoop& loop, const RunInput& in, double t, const State& x);

}  // namespace basin::run_detail
