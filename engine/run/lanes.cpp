#include "run/lanes.hpp"

#include <x86intrin.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>
#include <xsimd/xsimd.hpp>

#include "run/control_clock.hpp"
#include "run/lane_arch.hpp"
#include "run/lane_kernel.hpp"  // the baseline unit's kernels, namespace lanes_base
#include "run/monitor.hpp"
#include "run/steppers.hpp"

namespace basin {

namespace {

using namespace run_detail;
using lanes::Kind;
using lanes::kMaxState;
using lanes::Pair;
using lanes::Slots;
using lanes::StepFn;
using Clock = std::chrono::steady_clock;

// run_detail::time_lane_kernels (for the benchmark).
std::atomic<bool> g_time_kernels{false};
std::atomic<std::uint64_t> g_kernel_ticks{0};

// A run as the lanes take it: its kernel kind and its perturbations' parameters.
struct LaneRun {
  Kind kind;
  LanePerturbations p;
  unsigned features = 0;  // lanes::Feature bits the run uses
};

// The lanes::Feature bits of a run with perturbations p.
unsigned features_of(const LanePerturbations& p, bool wheels) {
  unsigned f = p.timing.sampled() ? lanes::kHeldTorque : lanes::kLawTorque;
  const bool torque_limits = std::isfinite(p.torque_max) || std::isfinite(p.torque_max_norm) ||
                             std::isfinite(p.wheel_torque_max);
  if (torque_limits && !p.timing.sampled()) f |= lanes::kTorqueLimits;
  if (wheels && std::isfinite(p.wheel_momentum_max)) f |= lanes::kMomentumLimit;
  if (p.torque_body != Vec3::Zero() || p.torque_orbital != Vec3::Zero()) f |= lanes::kConstTorque;
  if (p.periodic_amplitude != Vec3::Zero()) f |= lanes::kPeriodicTorque;
  if (p.timing.sampled() && p.measure_is_bias) f |= lanes::kKernelSamples;
  return f;
}

// The lane run of `in`, or nothing when it does not run in lanes (lanes.hpp).
std::optional<LaneRun> lane_run_of(const RunInput& in, const LoopConstants& c) {
  LaneRun r;
  if (!in.perturbations.describe_for_lanes(r.p)) return std::nullopt;
  const Law law = in.control.law;
  // The gyrostat law drives the wheels of a gyrostat plant; a rigid plant has none (and no
  // momentum of them).
  if (c.has_wheels != (law == Law::gyrostat)) return std::nullopt;
  if (!c.has_wheels)
    for (std::size_t i = 0; i < 3; ++i)
      if (in.x0[9 + i] != 0.0) return std::nullopt;
  // A periodic torque follows the plant's own orbit.
  if (r.p.periodic_amplitude != Vec3::Zero() &&
      (r.p.periodic_omega0 != in.plant.omega0 || r.p.periodic_eccentric != c.eccentric))
    return std::nullopt;
  r.kind.law = law;
  const Method m = resolved_method(in);
  if (m == Method::dopri5)
    r.kind.pair = Pair::dopri5;
  else if (m == Method::dop853)
    r.kind.pair = Pair::dop853;
  else
    return std::nullopt;
  r.kind.principal = principal_axes(c);
  r.kind.eccentric = c.eccentric;
  r.features = features_of(r.p, c.has_wheels);
  return r;
}

using lanes_base::with_spec;

std::size_t state_size(const Kind& k) {
  return 9 + (k.law == Law::gyrostat ? 3 : 0) + (k.eccentric ? 1 : 0);
}

int rhs_per_step(const Kind& k) {
  return k.pair == Pair::dopri5 ? lanes_base::Dopri5Tableau::kRhsPerStep
                                : lanes_base::Dop853Tableau::kRhsPerStep;
}

// Runs one kind of runs through W lanes. Each lane goes through exactly the states of
// run.cpp's guarded odeint loop (integrate_adaptive_guarded: the step budget, the stop flag,
// the wall-clock limit, rejected and non-finite steps, steps cut to end on control events, the
// monitor and the torque statistics, the samples and switches of sampled-data control, the
// settling-time search in the crossing step), with the kernel's controlled step in place of
// odeint's.
template <std::size_t W>
class LaneDriver {
 public:
  LaneDriver(StepFn<W> step, const Kind& kind, std::span<const RunInput* const> in,
             std::span<const LaneRun* const> lane_runs, std::span<RunResult* const> out,
             const StepObserver* observer, bool quiet)
      : step_(step),
        kind_(kind),
        n_(state_size(kind)),
        nu_index_(kind.law == Law::gyrostat ? 12 : 9),
        rhs_per_step_(rhs_per_step(kind)),
        hairer_(kind.pair == Pair::dop853),
        in_(in),
        lane_runs_(lane_runs),
        out_(out),
        observer_(observer),
        quiet_(quiet && (observer == nullptr || !*observer)),
        s_(std::make_unique<Slots<W>>()) {
    // Every feature some run of the batch uses (each lane takes its own by its flags).
    for (const LaneRun* r : lane_runs_) s_->features |= r->features;
  }

  void run() {
    Slots<W>& s = *s_;
    for (std::size_t l = 0; l < W; ++l) {
      refill(l);
      push(l);
    }
    while (active_ > 0) {
      if (g_time_kernels.load(std::memory_order_relaxed)) {
        const std::uint64_t t0 = __rdtsc();
        step_(s);
        g_kernel_ticks.fetch_add(__rdtsc() - t0, std::memory_order_relaxed);
      } else {
        step_(s);
      }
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
    double t = 0.0, dt = 0.0, dt_tried = 0.0, dt_free = 0.0, t_final = 0.0, min_step = 0.0,
           max_step = 0.0;
    bool to_event = false;  // the step in flight was cut to end on the next control event
    double nu0 = 0.0, left_norm = 0.0;
    unsigned left_limits = 0;
    std::int64_t attempts = 0, rhs = 0;
    bool decided = false;
    bool rejected = false;  // the last attempt was rejected by the error test
    Clock::time_point start{};
    // Sampled-data control (run.cpp's SampledControl): the clock, the torques of the last two
    // samples, and the last measured β (for a law that measures β').
    bool sampled = false;
    ControlClock clock;
    Vec3 pending[2] = {Vec3::Zero(), Vec3::Zero()};
    Vec3 beta_prev = Vec3::Zero();
    Measurement measured;  // the last sample's (for the observer)
    // The settling-time search in the crossing step [t0, t0 + h], every trial from its start
    // state (x, k) with the torque held during that step (next_trial): the bracket's ends as
    // times after t0 (error ≥ tol at dt_above, < tol at dt_below), the trial inside it, its
    // closing width and the trials made.
    double dt_above = 0.0, dt_below = 0.0, dt_trial = 0.0, bound = 0.0, cross_t0 = 0.0;
    int trials = 0;
    double cross_x[kMaxState] = {}, cross_k[kMaxState] = {};
    double cross_held[3] = {}, cross_held_limited = 0.0;
    // The crossing search's tangent excess at both ends, and which end its last trial moved
    // (1: dt_above, 2: dt_below; Illinois halves the other end's excess on a repeat); the
    // pointing error at the lane's current state.
    double excess_above = 0.0, excess_below = 0.0;
    int last_moved = 0;
    ErrorParts last_e{};
    double tan_tol = 0.0;
    std::size_t flushed = 0;  // the first staging row not yet in the lane's window
  };

  const RunInput& input(const Lane& L) const { return *in_[L.run]; }
  const LaneRun& lane_run(const Lane& L) const { return *lane_runs_[L.run]; }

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
    s.rejected[l] = L.rejected ? 1.0 : 0.0;
    s.was_inside[l] = b.inside ? 1.0 : 0.0;
    s.at_rest[l] = b.at_rest ? 1.0 : 0.0;
    s.tan_lo[l] = b.tan_lo;
    s.tan_hi[l] = b.tan_hi;
    s.rate_tol[l] = b.rate_tol;
    s.rate_bound[l] = b.rate_bound;
    s.momentum_bound[l] = b.momentum_bound;
    s.rest_since[l] = b.rest_since;
    s.dwell[l] = b.dwell;
    s.cert_level[l] = b.cert_level;
    const Monitor::Running m = L.mon->running();
    s.drift_max[l] = m.drift;
    s.rate_max[l] = m.rate_max;
    s.momentum_max[l] = m.momentum_max;
    s.last_above[l] = m.last_above;
    const ActuatorStats::Running a = L.act.running();
    s.effort[l] = a.effort;
    s.square[l] = a.square;
    s.saturated[l] = a.saturated;
    s.at_momentum_limit[l] = a.at_momentum_limit;
    for (std::size_t i = 0; i < 3; ++i) {
      s.torque_peak[i][l] = a.torque_peak[static_cast<Eigen::Index>(i)];
      s.momentum_peak[i][l] = a.momentum_peak[static_cast<Eigen::Index>(i)];
    }
    s.left_norm[l] = L.left_norm;
    s.left_torque_limited[l] = (L.left_limits & kTorqueLimited) != 0 ? 1.0 : 0.0;
    s.left_momentum_limited[l] = (L.left_limits & kMomentumLimited) != 0 ? 1.0 : 0.0;
    s.quiet_restarts[l] = 0.0;
    if (L.sampled) {
      s.next_sample[l] = static_cast<double>(L.clock.next_sample());
      s.next_switch[l] = static_cast<double>(L.clock.next_switch());
      for (std::size_t j = 0; j < 2; ++j)
        for (std::size_t i = 0; i < 3; ++i)
          s.pending[j][i][l] = L.pending[j][static_cast<Eigen::Index>(i)];
      for (std::size_t i = 0; i < 3; ++i)
        s.beta_prev[i][l] = L.beta_prev[static_cast<Eigen::Index>(i)];
    }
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
    L.dt_free = s.dt_free[l];
    L.to_event = s.to_event[l] != 0.0;
    L.rejected = s.rejected[l] != 0.0;
    L.left_norm = s.left_norm[l];
    L.left_limits = (s.left_torque_limited[l] != 0.0 ? kTorqueLimited : 0u) |
                    (s.left_momentum_limited[l] != 0.0 ? kMomentumLimited : 0u);
    L.last_e = {{s.e_last[0][l], s.e_last[1][l]}, {s.e_last[2][l], s.e_last[3][l]}};
    L.mon->set_running({s.drift_max[l], s.rate_max[l], s.momentum_max[l], s.last_above[l]});
    L.act.set_running({s.effort[l], s.square[l], s.saturated[l], s.at_momentum_limit[l],
                       Vec3(s.torque_peak[0][l], s.torque_peak[1][l], s.torque_peak[2][l]),
                       Vec3(s.momentum_peak[0][l], s.momentum_peak[1][l], s.momentum_peak[2][l])});
    if (L.sampled) {
      // The samples the kernel took (quiet_step, take_samples).
      L.rhs += static_cast<std::int64_t>(s.quiet_restarts[l]);
      L.clock.set_next(static_cast<std::uint64_t>(s.next_sample[l]),
                       static_cast<std::uint64_t>(s.next_switch[l]));
      for (std::size_t j = 0; j < 2; ++j)
        L.pending[j] = Vec3(s.pending[j][0][l], s.pending[j][1][l], s.pending[j][2][l]);
      L.beta_prev = Vec3(s.beta_prev[0][l], s.beta_prev[1][l], s.beta_prev[2][l]);
    }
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
                                s.stage_e[r][2][l], s.stage_e[r][3][l], s.stage_rate[r][l]);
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

  // The lane's perturbations into the slots (lane_kernel.hpp applies them).
  void set_perturbations(std::size_t l, const LanePerturbations& p) {
    Slots<W>& s = *s_;
    const auto flag = [](bool on) { return on ? 1.0 : 0.0; };
    s.on_axis_limit[l] = flag(std::isfinite(p.torque_max));
    s.axis_limit[l] = p.torque_max;
    s.on_norm_limit[l] = flag(std::isfinite(p.torque_max_norm));
    s.norm_limit[l] = p.torque_max_norm;
    s.on_wheel_limit[l] = flag(std::isfinite(p.wheel_torque_max));
    s.wheel_limit[l] = p.wheel_torque_max;
    s.on_momentum_limit[l] =
        flag(kind_.law == Law::gyrostat && std::isfinite(p.wheel_momentum_max));
    s.momentum_limit[l] = p.wheel_momentum_max;
    s.momentum_ramp[l] = p.momentum_ramp * p.wheel_momentum_max;
    const bool constant = p.torque_body != Vec3::Zero() || p.torque_orbital != Vec3::Zero();
    const bool periodic = p.periodic_amplitude != Vec3::Zero();
    s.on_const_torque[l] = flag(constant);
    s.on_periodic[l] = flag(periodic);
    s.on_external[l] = flag(constant || periodic);
    for (std::size_t i = 0; i < 3; ++i) {
      const auto e = static_cast<Eigen::Index>(i);
      s.torque_body[i][l] = p.torque_body[e];
      s.torque_orbital[i][l] = p.torque_orbital[e];
      s.periodic_amplitude[i][l] = p.periodic_amplitude[e];
      s.periodic_phase[i][l] = p.periodic_phase[e];
      s.held[i][l] = 0.0;
    }
    s.held_on[l] = flag(p.timing.sampled());
    s.held_limited[l] = 0.0;
    s.kernel_samples[l] = flag(p.timing.sampled() && p.measure_is_bias);
    s.has_bias[l] = flag(p.rate_bias != Vec3::Zero());
    for (std::size_t i = 0; i < 3; ++i)
      s.rate_bias[i][l] = p.rate_bias[static_cast<Eigen::Index>(i)];
    s.period[l] = p.timing.period;
    s.delay[l] = p.timing.delay;
  }

  void start(std::size_t l, std::size_t run) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    const RunInput& in = *in_[run];
    open_lane(l, run);
    set_step_limits(l, in.integrator);
    L.nu0 = in.x0[kNuIndex] + 0.0;  // −0 becomes +0, as after a step of State
    const State& full = in.x0;
    L.r.V0 = L.loop->lyapunov(full);
    set_loop_constants(l, L.loop->constants());
    s.nu0[l] = L.nu0;
    set_tolerances(l, in);
    set_perturbations(l, lane_run(L).p);
    set_first_state(l, full);
    start_step_book(l, full);
    start_derivative(l, full);
    L.dt = std::min({L.max_step, 1e-3 * L.t_final, 0.1});
    decide_at_start(l, full);
  }

  // Lane l takes run `run`: its loop, monitor, tolerance test and statistics afresh, integrating.
  void open_lane(std::size_t l, std::size_t run) {
    Lane& L = lanes_[l];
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
    s_->integrating[l] = 1.0;
    ++active_;
  }

  // The run's horizon and its smallest and largest step, in the lane and its slots.
  void set_step_limits(std::size_t l, const IntegratorOptions& opt) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    L.t_final = opt.t_final;
    L.min_step = opt.min_step > 0.0 ? opt.min_step : 1e-12 * std::max(1.0, L.t_final);
    L.max_step = std::min(opt.max_step, L.t_final);
    s.t_final[l] = L.t_final;
    s.max_step[l] = L.max_step;
    s.min_step[l] = L.min_step;
  }

  // The loop's constants into the slots (lane_kernel.hpp's Loop loads them).
  void set_loop_constants(std::size_t l, const LoopConstants& c) {
    Slots<W>& s = *s_;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const auto ij = static_cast<std::size_t>(3 * i + j);
        s.theta[ij][l] = c.theta(i, j);
        s.j_inv[ij][l] = c.J_inv(i, j);
        s.J[ij][l] = c.J(i, j);
        s.model_theta[ij][l] = c.model_theta(i, j);
      }
    s.w0[l] = c.w0;
    s.w0sq[l] = c.w0sq;
    s.plus_3w0sq[l] = 3.0 * c.w0sq;
    s.lambda[l] = c.lambda;
    s.kd[l] = c.kd;
    s.two_kp[l] = 2.0 * c.kp;
    const Vec3 target_l = c.n.cross(c.m);
    for (std::size_t i = 0; i < 3; ++i) {
      const auto e = static_cast<Eigen::Index>(i);
      s.p[i][l] = -3.0 * c.w0sq * c.model_n[e];
      s.q[i][l] = c.w0sq * c.model_m[e] - c.lambda * c.m[e];
      s.m[i][l] = c.m[e];
      s.n[i][l] = c.n[e];
      s.l[i][l] = target_l[e];
      s.wheel_I[i][l] = c.I[e];
      s.minus_w0_I[i][l] = -c.w0 * c.I[e];
    }
    s.gyro[0][l] = c.theta(1, 1) - c.theta(2, 2);
    s.gyro[1][l] = c.theta(2, 2) - c.theta(0, 0);
    s.gyro[2][l] = c.theta(0, 0) - c.theta(1, 1);
    s.ecc_e[l] = c.e;
    s.minus_2e[l] = -2.0 * c.e;
    s.ecc_rate[l] = c.ecc_rate;
    s.ecc_gg[l] = c.ecc_gg;
  }

  // The tolerances into the slots: the monitor's (whether the run has a certificate, the
  // tangent beyond which an error is surely outside) and the error test's.
  void set_tolerances(std::size_t l, const RunInput& in) {
    const Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    const double tol = in.convergence.angle_tol;
    s.has_certificate[l] = certificate_level(*L.loop, in.convergence) > 0.0 ? 1.0 : 0.0;
    s.tan_outside[l] = tol > 0.0 && tol < 1.5 ? L.tan_tol * (1.0 + 1e-3) : kInf;
    s.atol[l] = in.integrator.atol;
    s.rtol[l] = in.integrator.rtol;
  }

  // The first state into the slots (the kernel's components of it), at t = 0.
  void set_first_state(std::size_t l, const State& full) {
    Slots<W>& s = *s_;
    for (std::size_t i = 0; i < kMaxState; ++i) s.x[i][l] = 0.0;
    for (std::size_t i = 0; i < 9; ++i) s.x[i][l] = full[i];
    if (kind_.law == Law::gyrostat)
      for (std::size_t i = 9; i < 12; ++i) s.x[i][l] = full[i];
    if (kind_.eccentric) s.x[nu_index_][l] = full[kNuIndex];
    lanes_[l].t = 0.0;
    s.t[l] = 0.0;
  }

  // As run.cpp's StepBook: the control's first samples, the monitor, the torque at x0.
  void start_step_book(std::size_t l, const State& full) {
    Lane& L = lanes_[l];
    const RunInput& in = input(L);
    const LaneRun& lr = lane_run(L);
    L.sampled = lr.p.timing.sampled();
    L.clock = ControlClock(lr.p.timing);
    L.pending[0] = L.pending[1] = L.beta_prev = Vec3::Zero();
    if (L.sampled) process_samples(l, 0.0, full);
    L.mon->start(full);
    L.last_e = error_parts(full, in.control);
    // The torque at x0 as run.cpp's loop has it (a continuous law's through the perturbations'
    // limits); a held one is the kernel's.
    TorqueSample left;
    double left_norm = 0.0;
    if (L.sampled) {
      left.M = applied_torque(l, left.limits, left_norm);
    } else {
      left.M = L.loop->torque(omega_rel_of(full), alpha_of(full), beta_of(full),
                              wheel_momentum_of(full));
      left.limits = in.perturbations.limit_torque(full, left.M);
      left_norm = left.M.norm();
    }
    L.left_norm = left_norm;
    L.left_limits = left.limits;
    L.act.start(left, full);
  }

  // The first derivative into the slots (one evaluation), and the observer at t = 0.
  void start_derivative(std::size_t l, const State& full) {
    Slots<W>& s = *s_;
    double k1[kMaxState];
    lane_derivative(l, k1);
    for (std::size_t i = 0; i < kMaxState; ++i) s.k[i][l] = i < n_ ? k1[i] : 0.0;
    lanes_[l].rhs = 1;
    notify(l, 0.0, full);
  }

  // Tells the observer, if any, lane l's state x at t and the control acting from t on (after
  // the events due at t): the torque the actuators apply, by the kernel's arithmetic, and the
  // controller's last measurement (run.cpp's StepBook::notify).
  void notify(std::size_t l, double t, const State& x) const {
    if (observer_ == nullptr || !*observer_) return;
    unsigned limits = 0;
    double norm = 0.0;
    const Vec3 M = applied_torque(l, limits, norm);
    const Lane& L = lanes_[l];
    (*observer_)(ObservedStep{t, x, M, L.sampled ? L.measured : true_measurement(x)});
  }

  // A run decided before any step: a non-finite first state fails, and one that already
  // satisfies the certificate at t = 0 (when it stops on the certificate) has converged.
  void decide_at_start(std::size_t l, const State& full) {
    Lane& L = lanes_[l];
    if (!all_finite(full)) {
      L.mon->set_outcome(Outcome::integrator_failure);
      L.decided = true;
    }
    if (!L.decided && input(L).convergence.stop_on_certificate && L.mon->certificate_holds()) {
      L.mon->set_outcome(Outcome::converged);
      L.decided = true;
    }
  }

  // The derivative of lane l at its state, time and torque (the kernel's arithmetic).
  void lane_derivative(std::size_t l, double* dx) const {
    with_spec(kind_, [&]<class S>() { lanes_base::derivative_of_lane<S>(*s_, l, dx); });
  }

  // The torque the actuators apply in lane l at its state, the limits acting there, and its
  // norm (by the kernel's arithmetic, as take_samples has it).
  Vec3 applied_torque(std::size_t l, unsigned& limits, double& norm) const {
    double M[3], tl = 0.0, ml = 0.0;
    with_spec(kind_,
              [&]<class S>() { norm = lanes_base::applied_torque_of_lane<S>(*s_, l, M, tl, ml); });
    limits = (tl != 0.0 ? kTorqueLimited : 0u) | (ml != 0.0 ? kMomentumLimited : 0u);
    return Vec3(M[0], M[1], M[2]);
  }

  // Sampled-data control at time t, state x (run.cpp's SampledControl::process): each sample's
  // torque from the measured state (the perturbations' measure(), then the law by the kernel's
  // arithmetic), each switch to the held torque through the limits that depend on it alone.
  // True when any sample or switch was due.
  bool process_samples(std::size_t l, double t, const State& x) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    const RunInput& in = input(L);
    const auto sample = [&](std::uint64_t k) {
      Measurement y = true_measurement(x);
      in.perturbations.measure(k, y);
      L.measured = y;
      double w1[3] = {y.omega_rel[0], y.omega_rel[1], y.omega_rel[2]};
      const double a[3] = {y.alpha[0], y.alpha[1], y.alpha[2]};
      const double b[3] = {y.beta[0], y.beta[1], y.beta[2]};
      const double H[3] = {y.H[0], y.H[1], y.H[2]};
      if (law_traits(in.control.law).measures_beta_rate) {
        // β' as the backward difference of the last two attitude samples (zero at t_0); the
        // law reads ω1 only through β×ω1, and β'×β gives β×ω1 = β' (its part normal to β).
        const double period = L.clock.timing().period;
        lanes_base::V3<double> rate{0.0, 0.0, 0.0};
        if (k != 0)
          rate = {(b[0] - L.beta_prev[0]) / period, (b[1] - L.beta_prev[1]) / period,
                  (b[2] - L.beta_prev[2]) / period};
        L.beta_prev = y.beta;
        const lanes_base::V3<double> w = lanes_base::cross(rate, {b[0], b[1], b[2]});
        w1[0] = w.x, w1[1] = w.y, w1[2] = w.z;
      }
      double M[3];
      with_spec(kind_, [&]<class S>() { lanes_base::law_torque_of_lane<S>(s, l, w1, a, b, H, M); });
      L.pending[k & 1u] = Vec3(M[0], M[1], M[2]);
    };
    const auto switch_to = [&](std::uint64_t k) {
      double M[3] = {L.pending[k & 1u][0], L.pending[k & 1u][1], L.pending[k & 1u][2]};
      s.held_limited[l] = lanes_base::limit_torque_of_lane(s, l, M) ? 1.0 : 0.0;
      for (std::size_t i = 0; i < 3; ++i) s.held[i][l] = M[i];
    };
    return L.clock.process(t, sample, switch_to);
  }

  // The head of the guarded loop: end the run, or set the lane's next step size (cut to end on
  // the next control event).
  void prepare(std::size_t l) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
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
    L.dt_free = L.dt;
    const double t_event = L.sampled ? L.clock.next_event() : kInf;
    L.to_event = t_event - L.t <= L.dt;
    if (L.to_event) L.dt = t_event - L.t;
    L.dt_tried = L.dt;
    s.dt[l] = L.dt;
    s.t[l] = L.t;
    s.t_event[l] = t_event;
    s.to_event[l] = L.to_event ? 1.0 : 0.0;
    s.dt_free[l] = L.dt_free;
  }

  // After the kernel's step of lane l.
  void after(std::size_t l) {
    Lane& L = lanes_[l];
    const Slots<W>& s = *s_;
    L.rhs += rhs_per_step_;
    if (L.mode == Mode::refine) return after_trial(l);
    if (s.err[l] > 1.0) return after_rejected(l);
    if (s.finite[l] == 0.0) return after_non_finite(l);
    after_accepted(l);
  }

  // After a trial step of the settling-time search: the bracket moves to the trial's end.
  void after_trial(std::size_t l) {
    Lane& L = lanes_[l];
    const Slots<W>& s = *s_;
    ++L.trials;
    const ErrorParts e{{s.sn[l], s.cn[l]}, {s.sm[l], s.cm[l]}};
    const double g = excess(L, e);
    // Illinois: when the same end moves twice in a row, the other end's value is halved, so
    // that the next secant point falls beyond the root and the bracket closes from both
    // sides.
    if (L.tol_test->at_or_above(e)) {
      L.dt_above = L.dt_trial;
      L.excess_above = g;
      if (L.last_moved == 1) L.excess_below *= 0.5;
      L.last_moved = 1;
    } else {
      L.dt_below = L.dt_trial;
      L.excess_below = g;
      if (L.last_moved == 2) L.excess_above *= 0.5;
      L.last_moved = 2;
    }
    next_trial(l);
  }

  // After a step the error test rejected: retry with the shrunk step, unless it collapsed.
  void after_rejected(std::size_t l) {
    Lane& L = lanes_[l];
    L.dt = s_->dt_reject[l];
    L.rejected = true;
    if (!(L.dt >= L.min_step) || !std::isfinite(L.dt)) {
      L.mon->set_outcome(Outcome::integrator_failure);  // step size collapse
      return end_run(l);
    }
    prepare(l);
  }

  // After a step whose error estimate is NaN: it passes the error test; reject it here and
  // shrink the step that was tried (run.cpp says why). odeint's controller took the step for an
  // accepted one, and so does DOP853's here.
  void after_non_finite(std::size_t l) {
    Lane& L = lanes_[l];
    L.rejected = false;
    L.dt = 0.25 * L.dt_tried;
    if (!(L.dt >= L.min_step)) {
      L.mon->set_outcome(Outcome::integrator_failure);  // non-finite state
      return end_run(l);
    }
    prepare(l);
  }

  // After an accepted step: the lane moves to its end, the torque statistics and the monitor
  // observe it, then the samples and switches due there; then the next step.
  void after_accepted(std::size_t l) {
    Lane& L = lanes_[l];
    Slots<W>& s = *s_;
    const double t_prev = L.t;
    L.t += L.dt_tried;
    L.dt = s.dt_accept[l];
    // DOP853's controller does not grow the step that follows a rejection.
    if (hairer_ && L.rejected) L.dt = std::min(L.dt, L.dt_tried);
    if (L.to_event) {
      // Exactly on the event, and the cut says nothing about the step size.
      L.t = s.t_event[l];
      L.dt = std::max(L.dt, L.dt_free);
    }
    L.rejected = false;
    ++L.r.n_steps;
    const bool decided = observe_step(l, t_prev);
    if (decided) {
      L.decided = true;
    } else if (L.sampled && L.t >= L.clock.next_event() && process_samples(l, L.t, full_state(l))) {
      // The held torque changed at t: the torque there and the derivative are the new one's
      // (odeint's FSAL cache is dropped in run.cpp).
      s.t[l] = L.t;
      applied_torque(l, L.left_limits, L.left_norm);
      double k1[kMaxState];
      lane_derivative(l, k1);
      for (std::size_t i = 0; i < n_; ++i) s.k[i][l] = k1[i];
      ++L.rhs;
    }
    notify(l, L.t, full_state(l));
    if (!std::isfinite(L.dt) || L.dt <= 0.0) {
      L.mon->set_outcome(Outcome::integrator_failure);
      return end_run(l);
    }
    prepare(l);
  }

  // The accepted step (t_prev, L.t] to the torque statistics and the monitor, and the crossing
  // search's start when the step crosses the tolerance. True when the outcome is decided.
  bool observe_step(std::size_t l, double t_prev) {
    Lane& L = lanes_[l];
    const Slots<W>& s = *s_;
    const double norm = s.torque_norm[l];
    const unsigned right_limits = (s.torque_limited[l] != 0.0 ? kTorqueLimited : 0u) |
                                  (s.momentum_limited[l] != 0.0 ? kMomentumLimited : 0u);
    L.act.step_parts(L.t - t_prev, L.left_norm, norm, L.left_limits, right_limits,
                     Vec3(s.torque_abs[0][l], s.torque_abs[1][l], s.torque_abs[2][l]),
                     Vec3(s.momentum_abs[0][l], s.momentum_abs[1][l], s.momentum_abs[2][l]));
    L.left_norm = norm;
    L.left_limits = right_limits;
    const ErrorParts e{{s.sn[l], s.cn[l]}, {s.sm[l], s.cm[l]}};
    const ErrorParts e_start = L.last_e;  // the pointing error at the step's start
    L.last_e = e;
    const double V = s.V[l];
    const bool decided = L.mon->observe_parts(
        t_prev, L.t, s.drift[l], s.rate[l], s.momentum[l], e, [V] { return V; },
        [&] { return full_state(l); });
    // The kernel has moved the lane to the step's end; its start is in xp, kp, and the torque
    // held during the step is still in the slots.
    if (L.mon->crossing_started()) {
      for (std::size_t i = 0; i < n_; ++i) {
        L.cross_x[i] = s.xp[i][l];
        L.cross_k[i] = s.kp[i][l];
      }
      for (std::size_t i = 0; i < 3; ++i) L.cross_held[i] = s.held[i][l];
      L.cross_held_limited = s.held_limited[l];
      L.excess_above = excess(L, e_start);
      L.excess_below = excess(L, e);
    }
    return decided;
  }

  State full_state(std::size_t l) const {
    State x{};
    for (std::size_t i = 0; i < 9; ++i) x[i] = s_->x[i][l];
    if (kind_.law == Law::gyrostat)
      for (std::size_t i = 9; i < 12; ++i) x[i] = s_->x[i][l];
    x[kNuIndex] = kind_.eccentric ? s_->x[nu_index_][l] : lanes_[l].nu0;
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
      if (!std::isnan(mon.window_t_settle())) {
        L.r.t_settle = mon.window_t_settle();
      } else if (std::isnan(mon.last_above())) {
        L.r.t_settle = 0.0;
      } else if (mon.crossing_valid()) {
        // Search the crossing step, every trial one step from its start (next_trial), with the
        // torque held during it.
        Slots<W>& s = *s_;
        L.mode = Mode::refine;
        s.integrating[l] = 0.0;  // its trials all start from the crossing step's start
        L.dt_above = 0.0;
        L.dt_below = mon.cross_dt();
        L.trials = 0;
        L.last_moved = 0;
        L.cross_t0 = mon.cross_t0();
        L.bound = 1e-13 * std::max(1.0, L.cross_t0 + mon.cross_dt());
        for (std::size_t i = 0; i < n_; ++i) {
          s.x[i][l] = L.cross_x[i];
          s.k[i][l] = L.cross_k[i];
        }
        for (std::size_t i = 0; i < 3; ++i) s.held[i][l] = L.cross_held[i];
        s.held_limited[l] = L.cross_held_limited;
        s.t[l] = L.cross_t0;
        s.to_event[l] = 0.0;
        return next_trial(l);
      } else {
        L.r.t_settle = mon.last_above();
      }
    }
    complete(l);
  }

  // The next trial of the crossing search: the bracket [dt_above, dt_below] (error ≥ tol at
  // dt_above, < tol at dt_below, every trial one step from the crossing step's start) closed to the
  // same width as run.cpp's bisection (refine_crossing), by regula falsi with the Illinois rule on
  // the tangent excess below. A secant point outside the bracket (or from values of the wrong sign,
  // near rounding) is replaced by the midpoint.
  void next_trial(std::size_t l) {
    Lane& L = lanes_[l];
    if (L.trials < 60 && L.dt_below - L.dt_above > L.bound) {
      const double w = L.dt_below - L.dt_above;
      double mid = 0.5 * (L.dt_above + L.dt_below);
      if (L.excess_above > 0.0 && L.excess_below < 0.0) {
        const double secant = L.dt_above + w * (L.excess_above / (L.excess_above - L.excess_below));
        if (secant > L.dt_above && secant < L.dt_below) mid = secant;
      }
      // Within the closing width of an end, step to just past it, so the bracket closes.
      if (mid - L.dt_above < 0.5 * L.bound) mid = L.dt_above + 0.5 * L.bound;
      if (L.dt_below - mid < 0.5 * L.bound) mid = L.dt_below - 0.5 * L.bound;
      L.dt_trial = mid;
      s_->dt[l] = L.dt_trial;
      return;
    }
    L.r.t_settle = L.cross_t0 + L.dt_above;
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
    s_->t_event[l] = kInf;
    s_->to_event[l] = 0.0;
    --active_;
  }

  StepFn<W> step_;
  Kind kind_;
  std::size_t n_;         // the components of the lanes' state
  std::size_t nu_index_;  // ν's, on an eccentric orbit
  int rhs_per_step_;
  bool hairer_;  // DOP853's step-size controller (lane_kernel.hpp)
  std::span<const RunInput* const> in_;
  std::span<const LaneRun* const> lane_runs_;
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
           std::span<const LaneRun* const> lane_runs, std::span<RunResult* const> out,
           const StepObserver* observer = nullptr, bool quiet = true) {
  LaneDriver<W>(step, kind, in, lane_runs, out, observer, quiet).run();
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
                 std::span<const LaneRun* const> lane_runs, std::span<RunResult* const> out) {
  // The baseline lane takes every step through the driver: the reference for the quiet steps.
  if (width == kBaselineLane)
    return drive<1>(lanes::step_fn_base(kind), kind, in, lane_runs, out, nullptr, false);
  const auto avail = xsimd::available_architectures();
  if (width >= 8 && avail.avx512f)
    return drive<8>(lanes::step_fn_avx512(kind), kind, in, lane_runs, out);
  if (width >= 4 && avail.fma3_avx2)
    return drive<4>(lanes::step_fn_avx2(kind), kind, in, lane_runs, out);
  drive<1>(scalar_step(kind), kind, in, lane_runs, out);
}

}  // namespace

bool runs_in_lanes(const RunInput& in) {
  return lane_run_of(in, LoopConstants(in.plant, in.control)).has_value();
}

int lane_width() {
  return default_isa().width;
}
std::string lane_isa() {
  return default_isa().name;
}

void integrate_runs(std::span<const RunInput> runs, std::span<RunResult> results, int width) {
  if (width <= 0 && width != kBaselineLane) width = default_isa().width;
  // The runs by kernel kind and features, in their order; the others one by one.
  std::vector<std::pair<unsigned, std::size_t>> by_kind;  // (kind code, run)
  std::vector<LaneRun> lane_runs(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto r = lane_run_of(runs[i], LoopConstants(runs[i].plant, runs[i].control));
    if (!r) {
      results[i] = integrate_run(runs[i]);
      continue;
    }
    lane_runs[i] = *r;
    const Kind& k = r->kind;
    const unsigned code = (static_cast<unsigned>(k.law) * 8u + static_cast<unsigned>(k.pair) * 4u +
                           (k.principal ? 2u : 0u) + (k.eccentric ? 1u : 0u)) *
                              64u +
                          r->features;
    by_kind.emplace_back(code, i);
  }
  std::stable_sort(by_kind.begin(), by_kind.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<const RunInput*> in;
  std::vector<const LaneRun*> lr;
  std::vector<RunResult*> out;
  for (std::size_t b = 0; b < by_kind.size();) {
    std::size_t e = b;
    in.clear();
    lr.clear();
    out.clear();
    while (e < by_kind.size() && by_kind[e].first == by_kind[b].first) {
      in.push_back(&runs[by_kind[e].second]);
      lr.push_back(&lane_runs[by_kind[e].second]);
      out.push_back(&results[by_kind[e].second]);
      ++e;
    }
    drive_width(width, lane_runs[by_kind[b].second].kind, in, lr, out);
    b = e;
  }
}

namespace run_detail {

std::optional<RunResult> integrate_in_lane(const RunInput& in, const StepObserver& observer) {
  const auto lr = lane_run_of(in, LoopConstants(in.plant, in.control));
  if (!lr) return std::nullopt;
  RunResult r;
  const RunInput* pin = &in;
  const LaneRun* plr = &*lr;
  RunResult* pout = &r;
  drive<1>(scalar_step(lr->kind), lr->kind, std::span(&pin, 1), std::span(&plr, 1),
           std::span(&pout, 1), &observer);
  return r;
}

bool integrate_runs_with(std::span<const RunInput> runs, std::span<RunResult> results,
                         LaneKernelPick pick) {
  std::vector<LaneRun> lane_runs;
  for (const RunInput& in : runs) {
    const auto lr = lane_run_of(in, LoopConstants(in.plant, in.control));
    if (!lr || pick(lr->kind) == nullptr) return false;
    lane_runs.push_back(*lr);
  }
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const RunInput* pin = &runs[i];
    const LaneRun* plr = &lane_runs[i];
    RunResult* pout = &results[i];
    drive<1>(pick(plr->kind), plr->kind, std::span(&pin, 1), std::span(&plr, 1),
             std::span(&pout, 1));
  }
  return true;
}

void time_lane_kernels(bool on) {
  if (on) g_kernel_ticks.store(0);
  g_time_kernels.store(on);
}
std::uint64_t lane_kernel_ticks() {
  return g_kernel_ticks.load();
}

}  // namespace run_detail

}  // namespace basin
