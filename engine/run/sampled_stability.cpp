#include "run/sampled_stability.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <optional>
#include <string>

#include "dynamics/equilibria.hpp"
#include "model/so3.hpp"
#include "run/odeint.hpp"

namespace basin {

namespace odeint = boost::numeric::odeint;

namespace {

using Vec9 = Eigen::Matrix<double, 9, 1>;

// vee((R − Rᵀ)/2) = sin|θ| θ/|θ|: the rotation vector to third order, enough for differences.
Vec3 small_rotation_vector(const Mat3& R) {
  return 0.5 * Vec3(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
}

template <class L>
Vec9 one_period(const ClosedLoop& loop, const ControlTiming& timing, const Vec3& alpha_e,
                const Vec3& beta_e, const Vec3& u_e, const Vec9& z) {
  const LoopConstants& c = loop.constants();
  const Mat3 Rd = rotation_exp(z.head<3>());
  State x = make_state(z.segment<3>(3), Rd * alpha_e, Rd * beta_e);
  const Vec3 u_new = law_torque<L>(c, omega_rel_of(x), alpha_of(x), beta_of(x), Vec3::Zero());
  Vec3 held = u_e + z.tail<3>();
  const LoopSystem<L, LoopKind::sampled> sys{&c, &loop.perturbations(), &held};
  auto stepper = odeint::make_controlled(1e-14, 1e-12, odeint::runge_kutta_fehlberg78<State>());
  const double dt0 = 1e-3 * timing.period;
  if (timing.delay > 0.0) odeint::integrate_adaptive(stepper, sys, x, 0.0, timing.delay, dt0);
  held = u_new;
  if (timing.delay < timing.period)
    odeint::integrate_adaptive(stepper, sys, x, timing.delay, timing.period, dt0);
  const Mat3 R = attitude_matrix(alpha_of(x), beta_of(x), alpha_e, beta_e);
  Vec9 out;
  out.head<3>() = small_rotation_vector(R);
  out.segment<3>(3) = omega_rel_of(x);
  out.tail<3>() = u_new - u_e;
  return out;
}

}  // namespace

namespace {

// The target's rest point (its continuation under model error or a disturbance), which the
// hold does not move; empty with the reason when there is none to linearise about.
std::optional<Equilibrium> target_rest_point(const ClosedLoop& loop, std::string& why_not) {
  if (loop.plant().has_wheels || law_traits(loop.controller().law).measures_beta_rate) {
    why_not = "computed for rigid plants under the full-state law only";
    return std::nullopt;
  }
  // Only the target's continuation is needed: the 24 axis starts (the identity among them)
  // find it, without the random starts.
  EquilibriaOptions opt;
  opt.starts = 0;
  const EquilibriaReport rep =
      find_equilibria(loop.plant(), loop.controller(), opt, loop.perturbations());
  for (const Equilibrium& e : rep.equilibria)
    if (e.is_target) return e;
  why_not = "the target has no rest point nearby";
  return std::nullopt;
}

// ρ of the one-period map linearised at the rest point `target`.
double spectral_radius_at(const ClosedLoop& loop, const ControlTiming& timing,
                          const Equilibrium& target) {
  return with_law(loop.controller().law, [&]<class L>(L) {
    const Vec3 u_e =
        law_torque<L>(loop.constants(), Vec3::Zero(), target.alpha, target.beta, Vec3::Zero());
    const double w0 = loop.plant().omega0;
    const double scale_u = std::max(1e-12, loop.controller().lambda);
    Eigen::Matrix<double, 9, 9> J;
    for (int j = 0; j < 9; ++j) {
      const double h = j < 3 ? 1e-6 : j < 6 ? 1e-6 * w0 : 1e-6 * scale_u;
      Vec9 z = Vec9::Zero();
      z[j] = h;
      const Vec9 fp = one_period<L>(loop, timing, target.alpha, target.beta, u_e, z);
      z[j] = -h;
      const Vec9 fm = one_period<L>(loop, timing, target.alpha, target.beta, u_e, z);
      J.col(j) = (fp - fm) / (2.0 * h);
    }
    Eigen::EigenSolver<Eigen::Matrix<double, 9, 9>> es(J, false);
    return es.eigenvalues().cwiseAbs().maxCoeff();
  });
}

}  // namespace

SampledStability sampled_stability(const ClosedLoop& loop, const ControlTiming& timing) {
  SampledStability out;
  if (!(timing.period > 0.0)) {
    out.why_not = "continuous control (period 0)";
    return out;
  }
  if (const auto target = target_rest_point(loop, out.why_not))
    out.spectral_radius = spectral_radius_at(loop, timing, *target);
  return out;
}

double critical_period(const ClosedLoop& loop, const ControlTiming& timing) {
  if (!(timing.period > 0.0)) return kNaN;
  std::string why_not;
  const auto target = target_rest_point(loop, why_not);  // the same for every period
  if (!target) return kNaN;
  const double fraction = timing.delay / timing.period;
  auto rho = [&](double T) {
    return spectral_radius_at(loop, ControlTiming{T, fraction * T}, *target);
  };
  const double step = std::pow(2.0, 0.25);
  double lo = timing.period / 64.0;
  double r_lo = rho(lo);
  if (!(r_lo < 1.0)) return kNaN;
  double hi = lo;
  for (;;) {
    hi = lo * step;
    if (hi > 64.0 * timing.period) return kNaN;
    const double r = rho(hi);
    if (std::isnan(r)) return kNaN;
    if (r >= 1.0) break;
    lo = hi;
  }
  while (hi - lo > 1e-4 * hi) {
    const double mid = 0.5 * (lo + hi);
    (rho(mid) < 1.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace basin
