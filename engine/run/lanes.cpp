#include "run/lanes.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"
#include "run/lane_kernel.hpp"  // the baseline unit's kernels, namespace lanes_base
#include "run/monitor.hpp"
#include "run/steppers.hpp"

namespace basin {

namespace {

using namespace run_detail;
using lanes::Kind;
using lanes::Pair;
using lanes::Slots;
using lanes::StepFn;
using Clock = std::chrono::steady_clock;

// The kernel kind of a run, or nothing when it does not run in lanes (lanes.hpp).
std::optional<Kind> kind_of(const RunInput& in, const LoopConstants& c) {
  // The window rule judges a run by statistics the lanes do not keep (monitor.hpp).
  if (!in.perturbations.empty() || !is_rigid_circular(in, c) || uses_window_rule(in))
    return std::nullopt;
  Kind k;
  if (in.control.law == Law::full_state || in.control.law == Law::rate_free)
    k.law = in.control.law;
  else
    return std::nullopt;
  const Method m = resolved_method(in);
  if (m == Method::dopri5)
    k.pair = Pair::dopri5;
  else if (m == Method::dop853)
    k.pair = Pair::dop853;
  else
    return std::nullopt;
  k.principal = principal_axes(c);
  return k;
}

int rhs_per_step(const Kind& k) {
  return k.pair == Pair::dopri5 ? lanes_base::Dopri5Tableau::kRhsPerStep
                                : lanes_base::Dop853Tableau::kRhsPerStep;
}

// The first derivative of a lane's run (scalar arithmetic, the same as the kernel's).
template <std::size_t W>
void lane_derivative(const Kind& k, const Slots<W>& s, std::size_t lane, double* dx) {
  const auto pick = [&]<Law kLaw>() {
    if (k.principal)
      lanes_base::derivative_of_lane<kLaw, true>(s, lane, dx);
    else
      lanes_base::derivative_of_lane<kLaw, false>(s, lane, dx);
  };
  if (k.law == Law::full_state)
    pick.template operator()<Law::full_state>();
  else
    pick.template operator()<Law::rate_free>();
}

// Runs one kind of runs through W lanes. Each lane goes through exactly the states of
// run.cpp's guarded odeint loop (integrate_adaptive_guarded: the step budget, the stop flag,
// the wall-clock limit, rejected and non-finite steps, the monitor, the settling-time
// search in the crossing step), with the kernel's controlled step in place of odeint's.
template <std::size_t W>
class LaneDriver {
 public:
  LaneDriver(StepFn<W> step, const Kind& kind, std::span<const RunInput* const> in,
             std::span<RunResult* const> out, const StepObserver* observer, bool quiet)
      : step_(step),
        kind_(kind),
        rhs_per_step_(rhs_per_step(kind)),
        hairer_(kind.pair == Pair::dop853),
        in_(in),
        out_(out),
        observer_(observer),
        quiet_(quiet && (observer == nullptr || !*observer)),
        s_(std::make_unique<Slots<W>>()) {}

  void run() {
    Slots<W>& s = *s_;
    for (std::size_t l = 0; l < W; ++l) {
      refill(l);
      push(l);
    }
    while (active_ > 0) {
      step_(s);
      for (std::size_t l = 0; l < W; ++l) {
        if (lanes_[l].mode == Mode::idle || s.event[l] == 0.0) continue;  // idle, or quiet
        pull(l);
        after(l);
        refill(l);
        push(l);
      }
      if (++s.row == Slots<W>::kStageRows) {
        for (std::size_t l = 0; l < W; ++l) flush(l);
        s.row = 0;
        for (Lane& L : lanes_) L.flushed = 0;
      }
    }
  }

 private:
  enum class Mode { idle, integrate, refine };
  struct Lane {
    Mode mode = Mode::idle;
    std::size_t run = 0;
    std::optional<ClosedLoop> loop;
    std::optional<Monitor> mon;
    std::optional<ToleranceTest> tol_test;
    ActuatorStats act;
    RunResult r;
    double t = 0.0, dt = 0.0, dt_tried = 0.0, t_final = 0.0, min_step = 0.0, max_step = 0.0;
    double nu0 = 0.0, left_norm = 0.0;
    std::int64_t attempts = 0, rhs = 0;
    bool decided = false;
    bool rejected = false;  // the last attempt was rejected by the error test
    Clock::time_point start{};
    // The settling-time search in the crossing step [t0, t0 + h], every trial from its start
    // state (x, k) (next_trial).
    double lo = 0.0, hi = 0.0, mid = 0.0, bound = 0.0, cross_t0 = 0.0;
    int it = 0;
    double cross_x[9] = {}, cross_k[9] = {};
    // The crossing search's tangent excess at both ends, and which end its last trial moved
    // (1: lo, 2: hi); the pointing error at the lane's current state.
    double g_lo = 0.0, g_hi = 0.0;
    int moved = 0;
    ErrorParts last_e{};
    double tan_tol = 0.0;
    std::size_t flushed = 0;  // the first staging row not yet in the lane's window
  };

  const RunInput& input(const Lane& L) const { return *in_[L.run]; }

  // Quiet steps (Slots, lane_kernel.hpp's quiet_step): push() hands a lane's state to the
  // kernel after every event, pull() takes back what its quiet steps since then changed before
  // the next event, and flush() moves their staged window points to the monitor.
  void push(std::size_t l) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    L.flushed = s.row + 1;
    s.quiet_attempts[l] = s.quiet_steps[l] = 0.0;
    const bool ok = quiet_ && L.mode == Mode::integrate && !L.decided;
    const Monitor::QuietBounds b = ok ? L.mon->quiet_bounds() : Monitor::QuietBounds{};
    s.quiet_ok[l] = ok && b.possible ? 1.0 : 0.0;
    if (s.quiet_ok[l] == 0.0) return;
    const RunInput& in = input(L);
    // The attempts prepare() may count before one of its checks is due (the step budget, the
    // stop flag every 64 attempts, the wall clock every 256).
    std::int64_t n = std::max<std::int64_t>(0, in.integrator.max_steps - L.attempts);
    if (in.stop != nullptr) n = std::min<std::int64_t>(n, 63 - (L.attempts & 63));
    if (std::isfinite(in.integrator.max_wall_seconds))
      n = std::min<std::int64_t>(n, 255 - (L.attempts & 255));
    s.quiet_left[l] = static_cast<double>(n);
    s.t[l] = L.t;
    s.rejected[l] = L.rejected ? 1.0 : 0.0;
    s.was_inside[l] = b.inside ? 1.0 : 0.0;
    s.at_rest[l] = b.at_rest ? 1.0 : 0.0;
    s.tan_lo[l] = b.tan_lo;
    s.tan_hi[l] = b.tan_hi;
    s.rate_tol[l] = b.rate_tol;
    s.rate_bound[l] = b.rate_bound;
    s.rest_since[l] = b.rest_since;
    s.dwell[l] = b.dwell;
    s.cert_level[l] = b.cert_level;
    const Monitor::Running m = L.mon->running();
    s.drift_max[l] = m.drift;
    s.rate_max[l] = m.rate_max;
    s.last_above[l] = m.last_above;
    const ActuatorStats::Running a = L.act.running();
    s.effort[l] = a.effort;
    s.square[l] = a.square;
    for (std::size_t i = 0; i < 3; ++i)
      s.torque_peak[i][l] = a.torque_peak[static_cast<Eigen::Index>(i)];
    s.left_norm[l] = L.left_norm;
  }

  void pull(std::size_t l) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    if (s.quiet_attempts[l] == 0.0) return;
    const auto n = static_cast<std::int64_t>(s.quiet_attempts[l]);
    L.attempts += n;
    L.rhs += n * rhs_per_step_;
    L.r.n_steps += static_cast<std::int64_t>(s.quiet_steps[l]);
    L.t = s.t[l];
    L.dt = L.dt_tried = s.dt[l];
    L.rejected = s.rejected[l] != 0.0;
    L.left_norm = s.left_norm[l];
    L.last_e = {{s.e_last[0][l], s.e_last[1][l]}, {s.e_last[2][l], s.e_last[3][l]}};
    L.mon->set_running({s.drift_max[l], s.rate_max[l], s.last_above[l]});
    L.act.set_running({s.effort[l], s.square[l],
                       Vec3(s.torque_peak[0][l], s.torque_peak[1][l], s.torque_peak[2][l])});
    flush(l);  // push(), which follows every pull, starts the counts again
  }

  // The staged window points of lane l's quiet steps, rows [flushed, row), to its monitor.
  void flush(std::size_t l) {
    Lane& L = lanes_[l];
    const Slots<W>& s = *s_;
    if (L.mode != Mode::integrate) return;
    for (std::size_t r = L.flushed; r < s.row && r < Slots<W>::kStageRows; ++r)
      if (!std::isnan(s.stage_t[r][l]))
        L.mon->add_window_point(s.stage_t[r][l], s.stage_e[r][0][l], s.stage_e[r][1][l],
                                s.stage_e[r][2][l], s.stage_e[r][3][l]);
    L.flushed = s.row;
  }

  // Starts the next runs in lane l until one needs steps (or none is left).
  void refill(std::size_t l) {
    Lane& L = lanes_[l];
    while (L.mode == Mode::idle && next_ < in_.size()) {
      const std::size_t run = next_++;
      const RunInput& in = *in_[run];
      if (stop_requested(in)) {
        *out_[run] = RunResult{};
        out_[run]->interrupted = true;
        continue;
      }
      start(l, run);
      if (L.mode != Mode::idle) prepare(l);
    }
  }

  void start(std::size_t l, std::size_t run) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    const RunInput& in = *in_[run];
    L.run = run;
    L.start = Clock::now();
    L.loop.emplace(in.plant, in.control, in.perturbations);
    L.mon.emplace(in, *L.loop);
    L.tol_test.emplace(in.convergence.angle_tol);
    L.tan_tol = std::tan(in.convergence.angle_tol);
    L.act = ActuatorStats{};
    L.r = RunResult{};
    L.rhs = 0;
    L.attempts = 0;
    L.decided = false;
    L.rejected = false;
    L.mode = Mode::integrate;
    s.integrating[l] = 1.0;
    ++active_;

    const IntegratorOptions& opt = in.integrator;
    L.t_final = opt.t_final;
    L.min_step = opt.min_step > 0.0 ? opt.min_step : 1e-12 * std::max(1.0, L.t_final);
    L.max_step = std::min(opt.max_step, L.t_final);
    s.t_final[l] = L.t_final;
    s.max_step[l] = L.max_step;
    s.min_step[l] = L.min_step;
    L.nu0 = in.x0[kNuIndex] + 0.0;  // −0 becomes +0, as after a step of State
    const State& full = in.x0;
    const ClosedLoop& loop = *L.loop;
    L.r.V0 = loop.lyapunov(full);
    L.mon->start(full);
    L.last_e = error_parts(full, in.control);
    TorqueSample left;
    left.M = loop.torque(omega_rel_of(full), alpha_of(full), beta_of(full), Vec3::Zero());
    L.left_norm = left.M.norm();
    L.act.start(left, full);

    // The lane's constants and first state.
    const LoopConstants& c = loop.constants();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const auto ij = static_cast<std::size_t>(3 * i + j);
        s.theta[ij][l] = c.theta(i, j);
        s.j_inv[ij][l] = c.J_inv(i, j);
        s.J[ij][l] = c.J(i, j);
      }
    s.w0[l] = c.w0;
    s.w0sq[l] = c.w0sq;
    s.plus_3w0sq[l] = 3.0 * c.w0sq;
    s.lambda[l] = c.lambda;
    s.kd[l] = c.kd;
    for (std::size_t i = 0; i < 3; ++i) {
      const auto e = static_cast<Eigen::Index>(i);
      s.p[i][l] = -3.0 * c.w0sq * c.model_n[e];
      s.q[i][l] = c.w0sq * c.model_m[e] - c.lambda * c.m[e];
      s.m[i][l] = c.m[e];
      s.n[i][l] = c.n[e];
    }
    s.gyro[0][l] = c.theta(1, 1) - c.theta(2, 2);
    s.gyro[1][l] = c.theta(2, 2) - c.theta(0, 0);
    s.gyro[2][l] = c.theta(0, 0) - c.theta(1, 1);
    const double tol = in.convergence.angle_tol;
    s.has_certificate[l] = certificate_level(loop, in.convergence) > 0.0 ? 1.0 : 0.0;
    s.tan_outside[l] = tol > 0.0 && tol < 1.5 ? L.tan_tol * (1.0 + 1e-3) : kInf;
    s.atol[l] = opt.atol;
    s.rtol[l] = opt.rtol;
    for (std::size_t i = 0; i < 9; ++i) s.x[i][l] = full[i];
    double k1[9];
    lane_derivative(kind_, s, l, k1);
    for (std::size_t i = 0; i < 9; ++i) s.k[i][l] = k1[i];
    L.rhs = 1;
    if (observer_ != nullptr && *observer_) (*observer_)(0.0, full);

    L.t = 0.0;
    L.dt = std::min({L.max_step, 1e-3 * L.t_final, 0.1});
    if (!all_finite(full)) {
      L.mon->set_outcome(Outcome::integrator_failure);
      L.decided = true;
    }
    // A run that already satisfies the certificate at t = 0 is decided before any step.
    if (!L.decided && in.convergence.stop_on_certificate && L.mon->certificate_holds()) {
      L.mon->set_outcome(Outcome::converged);
      L.decided = true;
    }
  }

  // The head of the guarded loop: end the run, or set the lane's next step size.
  void prepare(std::size_t l) {
    Lane& L = lanes_[l];
    const IntegratorOptions& opt = input(L).integrator;
    if (L.decided || !(L.t < L.t_final)) return end_run(l);
    if (L.attempts >= opt.max_steps) {
      L.mon->set_outcome(Outcome::integrator_failure);  // step budget exhausted
      return end_run(l);
    }
    if ((L.attempts & 63) == 63 && stop_requested(input(L))) {
      L.r.interrupted = true;
      return end_run(l);
    }
    if ((L.attempts & 255) == 255 && std::isfinite(opt.max_wall_seconds) &&
        lane_seconds(L) > opt.max_wall_seconds) {
      L.mon->set_outcome(Outcome::timeout);
      return end_run(l);
    }
    ++L.attempts;
    L.dt = std::min({L.dt, L.max_step, L.t_final - L.t});
    L.dt_tried = L.dt;
    s_->dt[l] = L.dt;
  }

  // After the kernel's step of lane l.
  void after(std::size_t l) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    L.rhs += rhs_per_step_;
    if (L.mode == Mode::refine) {
      ++L.it;
      const ErrorParts e{{s.sn[l], s.cn[l]}, {s.sm[l], s.cm[l]}};
      const double g = excess(L, e);
      // Illinois: when the same end moves twice in a row, the other end's value is halved, so
      // that the next secant point falls beyond the root and the bracket closes from both
      // sides.
      if (L.tol_test->at_or_above(e)) {
        L.lo = L.mid;
        L.g_lo = g;
        if (L.moved == 1) L.g_hi *= 0.5;
        L.moved = 1;
      } else {
        L.hi = L.mid;
        L.g_hi = g;
        if (L.moved == 2) L.g_lo *= 0.5;
        L.moved = 2;
      }
      return next_trial(l);
    }
    if (s.err[l] > 1.0) {  // rejected
      L.dt = s.dt_reject[l];
      L.rejected = true;
      if (!(L.dt >= L.min_step) || !std::isfinite(L.dt)) {
        L.mon->set_outcome(Outcome::integrator_failure);  // step size collapse
        return end_run(l);
      }
      return prepare(l);
    }
    if (s.finite[l] == 0.0) {
      // A step whose error estimate is NaN passes the error test; reject it here and shrink the
      // step that was tried (run.cpp says why). odeint's controller took the step for an accepted
      // one, and so does DOP853's here.
      L.rejected = false;
      L.dt = 0.25 * L.dt_tried;
      if (!(L.dt >= L.min_step)) {
        L.mon->set_outcome(Outcome::integrator_failure);  // non-finite state
        return end_run(l);
      }
      return prepare(l);
    }
    const double t_prev = L.t;
    L.t += L.dt_tried;
    L.dt = s.dt_accept[l];
    // DOP853's controller does not grow the step that follows a rejection.
    if (hairer_ && L.rejected) L.dt = std::min(L.dt, L.dt_tried);
    L.rejected = false;
    ++L.r.n_steps;
    const double norm = s.torque_norm[l];
    L.act.step_parts(L.t - t_prev, L.left_norm, norm, 0, 0,
                     Vec3(s.torque_abs[0][l], s.torque_abs[1][l], s.torque_abs[2][l]),
                     Vec3::Zero());
    L.left_norm = norm;
    const ErrorParts e{{s.sn[l], s.cn[l]}, {s.sm[l], s.cm[l]}};
    const ErrorParts e_start = L.last_e;  // the pointing error at the step's start
    L.last_e = e;
    const double V = s.V[l];
    const bool decided = L.mon->observe_parts(
        t_prev, L.t, s.drift[l], s.rate[l], 0.0, e, [V] { return V; },
        [&] { return full_state(l); });
    // The kernel has moved the lane to the step's end; its start is in xp, kp.
    if (L.mon->crossing_started()) {
      for (std::size_t i = 0; i < 9; ++i) {
        L.cross_x[i] = s.xp[i][l];
        L.cross_k[i] = s.kp[i][l];
      }
      L.g_lo = excess(L, e_start);
      L.g_hi = excess(L, e);
    }
    if (observer_ != nullptr && *observer_) (*observer_)(L.t, full_state(l));
    if (decided) L.decided = true;
    if (!std::isfinite(L.dt) || L.dt <= 0.0) {
      L.mon->set_outcome(Outcome::integrator_failure);
      return end_run(l);
    }
    prepare(l);
  }

  State full_state(std::size_t l) const {
    State x{};
    for (std::size_t i = 0; i < 9; ++i) x[i] = s_->x[i][l];
    x[kNuIndex] = lanes_[l].nu0;
    return x;
  }

  // After the guarded loop: classify, fill the outputs, then locate the settling time.
  void end_run(std::size_t l) {
    Lane& L = lanes_[l];
    Monitor& mon = *L.mon;
    if (!L.decided && mon.outcome() == Outcome::not_settled && L.t >= L.t_final)
      mon.classify_at_horizon(L.t, full_state(l));
    finish_outputs(L.r, mon, L.act, *L.loop, input(L), L.t, full_state(l));
    if (L.r.outcome == Outcome::converged) {
      if (std::isnan(mon.last_above())) {
        L.r.t_settle = 0.0;
      } else if (mon.crossing_valid()) {
        // Search the crossing step, every trial one step from its start (next_trial).
        L.mode = Mode::refine;
        s_->integrating[l] = 0.0;  // its trials all start from the crossing step's start
        L.lo = 0.0;
        L.hi = mon.cross_dt();
        L.it = 0;
        L.moved = 0;
        L.cross_t0 = mon.cross_t0();
        L.bound = 1e-13 * std::max(1.0, L.cross_t0 + mon.cross_dt());
        for (std::size_t i = 0; i < 9; ++i) {
          s_->x[i][l] = L.cross_x[i];
          s_->k[i][l] = L.cross_k[i];
        }
        return next_trial(l);
      } else {
        L.r.t_settle = mon.last_above();
      }
    }
    complete(l);
  }

  // The next trial of the crossing search: the bracket [lo, hi] (error ≥ tol at lo, < tol at
  // hi, every trial one step from the crossing step's start) closed to the same width as
  // run.cpp's bisection (refine_crossing), by regula falsi with the Illinois rule on the
  // tangent excess below. A secant point outside the bracket (or from values of the wrong
  // sign, near rounding) is replaced by the midpoint.
  void next_trial(std::size_t l) {
    Lane& L = lanes_[l];
    if (L.it < 60 && L.hi - L.lo > L.bound) {
      const double w = L.hi - L.lo;
      double mid = 0.5 * (L.lo + L.hi);
      if (L.g_lo > 0.0 && L.g_hi < 0.0) {
        const double secant = L.lo + w * (L.g_lo / (L.g_lo - L.g_hi));
        if (secant > L.lo && secant < L.hi) mid = secant;
      }
      // Within the closing width of an end, step to just past it, so the bracket closes.
      if (mid - L.lo < 0.5 * L.bound) mid = L.lo + 0.5 * L.bound;
      if (L.hi - mid < 0.5 * L.bound) mid = L.hi - 0.5 * L.bound;
      L.mid = mid;
      s_->dt[l] = L.mid;
      return;
    }
    L.r.t_settle = L.cross_t0 + L.lo;
    complete(l);
  }

  // How far the larger pointing error is beyond the tolerance, in tangents:
  // max(s_n / c_n, s_m / c_m) − tan(tol); +1 when an error is 90° or more or not finite. Only
  // for choosing trial points (the side of a trial is always ToleranceTest's).
  static double excess(const Lane& L, const ErrorParts& e) {
    const auto tan_of = [](const AngleParts& p) {
      return p.c > 0.0 && std::isfinite(p.s) && std::isfinite(p.c) ? p.s / p.c : kInf;
    };
    const double t = std::max(tan_of(e.n), tan_of(e.m));
    return std::isfinite(t) ? t - L.tan_tol : 1.0;
  }

  double lane_seconds(const Lane& L) const {
    return std::chrono::duration<double>(Clock::now() - L.start).count() / static_cast<double>(W);
  }

  void complete(std::size_t l) {
    Lane& L = lanes_[l];
    L.r.n_rhs = L.rhs;
    L.r.wall_seconds = lane_seconds(L);
    *out_[L.run] = std::move(L.r);
    L.mode = Mode::idle;
    s_->dt[l] = 0.0;  // an idle lane steps by nothing
    s_->integrating[l] = 0.0;
    --active_;
  }

  StepFn<W> step_;
  Kind kind_;
  int rhs_per_step_;
  bool hairer_;  // DOP853's step-size controller (lane_kernel.hpp)
  std::span<const RunInput* const> in_;
  std::span<RunResult* const> out_;
  const StepObserver* observer_;
  bool quiet_;  // lanes may take quiet steps (not for the step-by-step reference, nor observed)
  std::unique_ptr<Slots<W>> s_;
  std::array<Lane, W> lanes_{};
  std::size_t next_ = 0;
  std::size_t active_ = 0;
};

template <std::size_t W>
void drive(StepFn<W> step, const Kind& kind, std::span<const RunInput* const> in,
           std::span<RunResult* const> out, const StepObserver* observer = nullptr,
           bool quiet = true) {
  LaneDriver<W>(step, kind, in, out, observer, quiet).run();
}

struct Isa {
  int width;
  const char* name;
};

// The widest unit of this CPU with fused multiply-add (AVX-512: 8 lanes, AVX2 with FMA3: 4),
// else one lane; or the narrower one BASIN_SIMD asks for (scalar, avx2, avx512).
Isa default_isa() {
  static const Isa isa = [] {
    const auto avail = xsimd::available_architectures();
    Isa best = avail.avx512f     ? Isa{8, "avx512"}
               : avail.fma3_avx2 ? Isa{4, "avx2"}
                                 : Isa{1, avail.fma3_sse ? "scalar (fma)" : "scalar"};
    if (const char* env = std::getenv("BASIN_SIMD")) {
      const std::string_view v(env);
      const Isa want = v == "scalar"   ? Isa{1, "scalar"}
                       : v == "avx2"   ? Isa{4, "avx2"}
                       : v == "avx512" ? Isa{8, "avx512"}
                                       : best;
      if (want.width < best.width) best = want;
    }
    return best;
  }();
  return isa;
}

// The one-lane kernel: with the hardware's FMA where the CPU has it (the same bits as libm's).
StepFn<1> scalar_step(const Kind& kind) {
  return xsimd::available_architectures().fma3_sse ? lanes::step_fn_fma(kind)
                                                   : lanes::step_fn_base(kind);
}

void drive_width(int width, const Kind& kind, std::span<const RunInput* const> in,
                 std::span<RunResult* const> out) {
  // The baseline lane takes every step through the driver: the reference for the quiet steps.
  if (width == kBaselineLane)
    return drive<1>(lanes::step_fn_base(kind), kind, in, out, nullptr, false);
  const auto avail = xsimd::available_architectures();
  if (width >= 8 && avail.avx512f) return drive<8>(lanes::step_fn_avx512(kind), kind, in, out);
  if (width >= 4 && avail.fma3_avx2) return drive<4>(lanes::step_fn_avx2(kind), kind, in, out);
  drive<1>(scalar_step(kind), kind, in, out);
}

}  // namespace

bool runs_in_lanes(const RunInput& in) {
  return kind_of(in, LoopConstants(in.plant, in.control)).has_value();
}

int lane_width() {
  return default_isa().width;
}
std::string lane_isa() {
  return default_isa().name;
}

void integrate_runs(std::span<const RunInput> runs, std::span<RunResult> results, int width) {
  if (width <= 0 && width != kBaselineLane) width = default_isa().width;
  // The runs by kernel kind, in their order; the others one by one.
  std::vector<std::pair<int, std::size_t>> by_kind;  // (kind code, run)
  std::vector<Kind> kinds(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto k = kind_of(runs[i], LoopConstants(runs[i].plant, runs[i].control));
    if (!k) {
      results[i] = integrate_run(runs[i]);
      continue;
    }
    kinds[i] = *k;
    by_kind.emplace_back(
        static_cast<int>(k->law) * 4 + static_cast<int>(k->pair) * 2 + (k->principal ? 1 : 0), i);
  }
  std::stable_sort(by_kind.begin(), by_kind.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<const RunInput*> in;
  std::vector<RunResult*> out;
  for (std::size_t b = 0; b < by_kind.size();) {
    std::size_t e = b;
    in.clear();
    out.clear();
    while (e < by_kind.size() && by_kind[e].first == by_kind[b].first) {
      in.push_back(&runs[by_kind[e].second]);
      out.push_back(&results[by_kind[e].second]);
      ++e;
    }
    drive_width(width, kinds[by_kind[b].second], in, out);
    b = e;
  }
}

namespace run_detail {

std::optional<RunResult> integrate_in_lane(const RunInput& in, const StepObserver& observer) {
  const auto kind = kind_of(in, LoopConstants(in.plant, in.control));
  if (!kind) return std::nullopt;
  RunResult r;
  const RunInput* pin = &in;
  RunResult* pout = &r;
  drive<1>(scalar_step(*kind), *kind, std::span(&pin, 1), std::span(&pout, 1), &observer);
  return r;
}

}  // namespace run_detail

}  // namespace basin
