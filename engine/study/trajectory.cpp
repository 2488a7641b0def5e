#include "study/trajectory.hpp"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "study/sample.hpp"

namespace basin {

namespace {

// The derived quantities of a point whose t and x are set.
void complete_point(const ClosedLoop& loop, TrajectoryPoint& p) {
  const Plant& plant = loop.plant();
  p.nu = plant.eccentricity > 0.0 ? p.x[kNuIndex] : p.x[kNuIndex] + plant.omega0 * p.t;
  p.V = loop.lyapunov(p.x);
  p.err_n = angle_between(alpha_of(p.x), loop.controller().n);
  p.err_m = angle_between(beta_of(p.x), loop.controller().m);
}

void set_control(TrajectoryPoint& p, const Vec3& torque, const Measurement& y) {
  p.torque = torque;
  p.omega_rel_meas = y.omega_rel;
  p.alpha_meas = y.alpha;
  p.beta_meas = y.beta;
}

// The control of continuous control at an interpolated state: the law's torque through the
// actuator limits (as the run's torque_at), measured at the true state.
void continuous_control(const ClosedLoop& loop, TrajectoryPoint& p) {
  Vec3 M = loop.torque(omega_rel_of(p.x), alpha_of(p.x), beta_of(p.x), wheel_momentum_of(p.x));
  loop.perturbations().limit_torque(p.x, M);
  set_control(p, M, true_measurement(p.x));
}

void renormalise(State& x) {
  for (std::size_t b : {std::size_t{3}, std::size_t{6}}) {
    const double n = std::sqrt(x[b] * x[b] + x[b + 1] * x[b + 1] + x[b + 2] * x[b + 2]);
    if (n > 0.0)
      for (std::size_t i = 0; i < 3; ++i) x[b + i] /= n;
  }
}

}  // namespace

StepObserver trajectory_observer(const RunInput& in, const TrajectorySink& sink) {
  if (!sink) return nullptr;
  const auto loop = std::make_shared<const ClosedLoop>(in.plant, in.control, in.perturbations);
  return [loop, sink](const ObservedStep& step) {
    TrajectoryPoint p;
    p.t = step.t;
    p.x = step.x;
    complete_point(*loop, p);
    set_control(p, step.torque, step.measured);
    sink(p);
  };
}

RunRecord run_sample_trajectory(const StudyConfig& row_cfg, std::size_t sweep_index,
                                std::uint64_t index, const TrajectorySink& sink,
                                const std::atomic<bool>* stop, bool* interrupted) {
  const StepObserver obs = trajectory_observer(draw_sample(row_cfg, index), sink);
  return run_sample(row_cfg, sweep_index, index, obs, stop, interrupted);
}

std::vector<TrajectoryPoint> resample_uniform(const StudyConfig& row_cfg, std::uint64_t index,
                                              const std::vector<TrajectoryPoint>& steps, double dt,
                                              std::size_t max_points) {
  return resample_uniform(draw_sample(row_cfg, index), steps, dt, max_points);
}

std::vector<TrajectoryPoint> resample_uniform(const RunInput& in,
                                              const std::vector<TrajectoryPoint>& steps, double dt,
                                              std::size_t max_points) {
  if (!(dt > 0.0) || !std::isfinite(dt))
    throw std::invalid_argument("dt must be a positive finite time step");
  std::vector<TrajectoryPoint> out;
  if (steps.empty()) return out;
  const double t_end = steps.back().t;
  const double n_grid = std::floor(t_end / dt) + 1.0;
  if (n_grid > static_cast<double>(max_points))
    throw std::invalid_argument("dt gives " + std::to_string(static_cast<long long>(n_grid)) +
                                " points over the run; choose a larger dt");
  const ClosedLoop loop(in.plant, in.control, in.perturbations);
  const bool linear = in.perturbations.timing().sampled();
  const auto n = static_cast<std::size_t>(n_grid);
  out.reserve(n + 1);
  std::size_t k = 0;  // steps[k].t <= t < steps[k + 1].t
  auto point_at = [&](double t) {
    while (k + 1 < steps.size() && steps[k + 1].t <= t) ++k;
    // On a step (the last one included: the grid ends at its time), that step's point.
    if (k + 1 >= steps.size() || t == steps[k].t) {
      out.push_back(steps[k]);
      return;
    }
    TrajectoryPoint p;
    p.t = t;
    const TrajectoryPoint& a = steps[k];
    const TrajectoryPoint& b = steps[k + 1];
    const double h = b.t - a.t;
    const double s = (t - a.t) / h;
    if (linear) {
      for (std::size_t i = 0; i < kStateSize; ++i) p.x[i] = (1.0 - s) * a.x[i] + s * b.x[i];
    } else {
      State fa{}, fb{};
      loop(a.x, fa, a.t);
      loop(b.x, fb, b.t);
      const double s2 = s * s, s3 = s2 * s;
      const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2,
                   h11 = s3 - s2;
      for (std::size_t i = 0; i < kStateSize; ++i)
        p.x[i] = h00 * a.x[i] + h10 * h * fa[i] + h01 * b.x[i] + h11 * h * fb[i];
    }
    renormalise(p.x);
    // Sampled control holds its torque and measurement from a's time to b's (a switch or a
    // sample is always a step); continuous control's follow the state.
    if (linear)
      set_control(p, a.torque,
                  Measurement{a.omega_rel_meas, a.alpha_meas, a.beta_meas, Vec3::Zero()});
    else
      continuous_control(loop, p);
    complete_point(loop, p);
    out.push_back(p);
  };
  for (std::size_t i = 0; i < n; ++i) point_at(static_cast<double>(i) * dt);
  if (out.back().t < t_end) point_at(t_end);
  return out;
}

}  // namespace basin
