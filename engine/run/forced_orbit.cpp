#include "run/forced_orbit.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <vector>

#include "model/so3.hpp"
#include "run/odeint.hpp"

namespace basin {

namespace odeint = boost::numeric::odeint;

namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// The continuous loop as an odeint system (ClosedLoop dispatches on the law at every call,
// which does not matter for an analysis).
struct LoopRhs {
  const ClosedLoop* loop;
  void operator()(const State& x, State& dxdt, double t) const { (*loop)(x, dxdt, t); }
};

// The state at the coordinates z = (δθ, δω1 / ω0) about `base` (its ν and H kept).
State at_coordinates(const State& base, const Vec6& z, double w0) {
  const Mat3 Rd = rotation_exp(z.head<3>());
  State x = base;
  const Vec3 a = Rd * alpha_of(base), b = Rd * beta_of(base);
  for (int i = 0; i < 3; ++i) {
    const auto k = static_cast<std::size_t>(i);
    x[k] = base[k] + w0 * z[3 + i];
    x[3 + k] = a[i];
    x[6 + k] = b[i];
  }
  return x;
}

// The coordinates of x about `base`: the rotation vector taking base's attitude to x's, and
// the difference of ω1 over ω0.
Vec6 coordinates_of(const State& x, const State& base, double w0) {
  Vec6 z;
  z.head<3>() =
      rotation_log(attitude_matrix(alpha_of(x), beta_of(x), alpha_of(base), beta_of(base)));
  z.tail<3>() = (Vec3(omega_rel_of(x)) - Vec3(omega_rel_of(base))) / w0;
  return z;
}

class Shooter {
 public:
  Shooter(const ClosedLoop& loop, double t0, double period)
      : loop_(loop), t0_(t0), period_(period), w0_(loop.plant().omega0) {}

  // The state one period after x (at t0 + T).
  State flow(State x) const {
    auto stepper = odeint::make_controlled(1e-14, 1e-12, odeint::runge_kutta_fehlberg78<State>());
    odeint::integrate_adaptive(stepper, LoopRhs{&loop_}, x, t0_, t0_ + period_, 1e-4 * period_);
    return x;
  }
  // F at the coordinates z about `base`: the change of the attitude and of ω1/ω0 over a period.
  Vec6 residual(const State& base, const Vec6& z) const {
    const State x = at_coordinates(base, z, w0_);
    const State y = flow(x);
    Vec6 F;
    F.head<3>() = rotation_log(attitude_matrix(alpha_of(y), beta_of(y), alpha_of(x), beta_of(x)));
    F.tail<3>() = (Vec3(omega_rel_of(y)) - Vec3(omega_rel_of(x))) / w0_;
    return F;
  }
  // The one-period map in the coordinates about `base` (the orbit's point), for the monodromy.
  Vec6 map(const State& base, const Vec6& z) const {
    return coordinates_of(flow(at_coordinates(base, z, w0_)), base, w0_);
  }
  double w0() const { return w0_; }
  double t0() const { return t0_; }
  double period() const { return period_; }
  const ClosedLoop& loop() const { return loop_; }

 private:
  const ClosedLoop& loop_;
  double t0_, period_, w0_;
};

// The largest pointing errors over one period from x at t0, observed at 4096 equal intervals.
void largest_errors(const Shooter& sh, State x, ForcedOrbit& out) {
  constexpr int kPoints = 4096;
  std::vector<double> times(kPoints + 1);
  for (int i = 0; i <= kPoints; ++i)
    times[static_cast<std::size_t>(i)] = sh.t0() + sh.period() * i / kPoints;
  const Controller& c = sh.loop().controller();
  auto stepper = odeint::make_controlled(1e-14, 1e-12, odeint::runge_kutta_fehlberg78<State>());
  odeint::integrate_times(stepper, LoopRhs{&sh.loop()}, x, times.begin(), times.end(),
                          1e-4 * sh.period(), [&](const State& s, double) {
                            out.err_n_max =
                                std::max(out.err_n_max, angle_between(alpha_of(s), c.n));
                            out.err_m_max = std::max(out.err_m_max, angle_between(beta_of(s), c.m));
                          });
}

void floquet(const Shooter& sh, ForcedOrbit& out) {
  Mat6 M;
  constexpr double h = 1e-6;
  for (int j = 0; j < 6; ++j) {
    Vec6 z = Vec6::Zero();
    z[j] = h;
    const Vec6 fp = sh.map(out.x0, z);
    z[j] = -h;
    const Vec6 fm = sh.map(out.x0, z);
    M.col(j) = (fp - fm) / (2.0 * h);
  }
  const Eigen::EigenSolver<Mat6> es(M, false);
  std::array<std::complex<double>, 6> mu{};
  for (int i = 0; i < 6; ++i) mu[static_cast<std::size_t>(i)] = es.eigenvalues()[i];
  std::sort(mu.begin(), mu.end(), [](const auto& a, const auto& b) {
    if (std::abs(a) != std::abs(b)) return std::abs(a) > std::abs(b);
    return a.imag() > b.imag();
  });
  out.multipliers = mu;
  out.multiplier_max = std::abs(mu[0]);
  out.stable = out.multiplier_max < 1.0;
}

}  // namespace

ForcedOrbit find_forced_orbit(const ClosedLoop& loop, const State& guess, double t0, double period,
                              const ForcedOrbitOptions& opt) {
  ForcedOrbit out;
  out.t0 = t0;
  out.period = period;
  if (loop.plant().has_wheels) {
    out.message = "not computed for a gyrostat: its wheel momentum has neutral directions";
    return out;
  }
  if (!(period > 0.0) || !(loop.plant().omega0 > 0.0)) {
    out.message = "the loop is not periodically forced";
    return out;
  }
  const Shooter sh(loop, t0, period);
  State base = guess;
  Vec6 F = sh.residual(base, Vec6::Zero());
  for (out.iterations = 0; out.iterations < opt.max_iterations; ++out.iterations) {
    if (!F.allFinite()) break;
    if (F.cwiseAbs().maxCoeff() <= opt.tol) {
      out.converged = true;
      break;
    }
    Mat6 J;
    constexpr double h = 1e-7;
    for (int j = 0; j < 6; ++j) {
      Vec6 z = Vec6::Zero();
      z[j] = h;
      J.col(j) = (sh.residual(base, z) - F) / h;
    }
    Vec6 step = J.fullPivLu().solve(-F);
    if (!step.allFinite()) break;
    // Steps of at most half a radian in attitude and half ω0 in rate.
    const double big = step.cwiseAbs().maxCoeff();
    if (big > 0.5) step *= 0.5 / big;
    bool accepted = false;
    for (double lambda = 1.0; lambda > 1e-4; lambda *= 0.5) {
      const State trial = at_coordinates(base, lambda * step, sh.w0());
      const Vec6 Ft = sh.residual(trial, Vec6::Zero());
      if (Ft.allFinite() && Ft.norm() < F.norm()) {
        base = trial;
        F = Ft;
        accepted = true;
        break;
      }
    }
    if (!accepted) break;
  }
  out.x0 = base;
  out.residual = F.cwiseAbs().maxCoeff();
  if (!out.converged) {
    out.message =
        "Newton shooting did not converge (residual " + std::to_string(out.residual) + ")";
    return out;
  }
  if (opt.multipliers) floquet(sh, out);
  if (opt.errors) largest_errors(sh, out.x0, out);
  return out;
}

ForcedOrbit design_forced_orbit(const RunInput& nominal) {
  const double T = forcing_period(nominal);
  if (!(T > 0.0)) {
    ForcedOrbit out;
    out.message = "the loop is not periodically forced";
    return out;
  }
  const ClosedLoop loop(nominal.plant, nominal.control, nominal.perturbations);
  State guess = make_state(Vec3::Zero(), nominal.control.n, nominal.control.m);
  guess[kNuIndex] = nominal.x0[kNuIndex];
  return find_forced_orbit(loop, guess, 0.0, T);
}

}  // namespace basin
