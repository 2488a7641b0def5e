#include "study/warnings.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <complex>

#include "dynamics/equilibria.hpp"
#include "study/sample.hpp"

namespace basin {

namespace {

// Legal but suspicious criteria for the orbit (docs/MODEL.md#units).
void implausible_criteria(const StudyConfig& cfg, std::vector<std::string>& out) {
  const double w = cfg.omega0;
  const ConvergenceOptions& c = cfg.convergence;
  const double T = cfg.integrator.t_final;
  if (w > 0.0 && c.rate_tol >= 0.1 * w)
    out.push_back(fmt::format(
        "convergence.rate_tol = {:g} rad/s is {:.3g} omega0: a run still turning at a tenth of "
        "the orbital rate or more counts as at rest; at rest usually means below 1e-3 omega0",
        c.rate_tol, c.rate_tol / w));
  if (c.dwell >= T)
    out.push_back(fmt::format(
        "convergence.dwell = {:g} s is not shorter than the horizon t_final = {:g} s: no run can "
        "be at rest for dwell, so only certified runs can converge",
        c.dwell, T));
  if (w > 0.0 && c.dwell * w < 1e-2)
    out.push_back(fmt::format(
        "convergence.dwell = {:g} s is {:.3g} of orbital time (1/omega0): a libration passing "
        "through rest may be taken for rest; a dwell of 0.1/omega0 or more is safer",
        c.dwell, c.dwell * w));
  if (w > 0.0 && T * w < 2.0 * kPi)
    out.push_back(fmt::format(
        "the horizon t_final = {:g} s is shorter than one orbit ({:g} s): most runs cannot "
        "settle in it",
        T, 2.0 * kPi / w));
  if (cfg.integrator.method == Method::rk4) {
    const double h = cfg.integrator.fixed_step > 0.0 ? cfg.integrator.fixed_step : 1e-2;
    if (T / h > static_cast<double>(cfg.integrator.max_steps))
      out.push_back(fmt::format(
          "rk4 needs t_final / fixed_step = {:.3g} steps for the horizon but the step budget "
          "integrator.max_steps is {}: a run that is not decided earlier ends as "
          "integrator_failure",
          T / h, cfg.integrator.max_steps));
  }
}

// The slowest decay rate of the linearised loop at the target's rest point of the nominal
// design, and its eigenvalue; NaN when the target has no rest point nearby.
struct SlowestMode {
  double rate = kNaN;  // -max Re over the eigenvalues [1/s]
  std::complex<double> eigenvalue{kNaN, kNaN};
  int unstable = 0, neutral = 0;  // as Equilibrium counts them (|Re| below 1e-6 max|λ|: neutral)
};

SlowestMode slowest_mode(const RunInput& nom) {
  EquilibriaOptions opt;
  opt.starts = 0;  // the 24 axis starts find the target's continuation
  Plant circular = nom.plant;
  circular.eccentricity = 0.0;
  const EquilibriaReport rep = find_equilibria(circular, nom.control, opt, nom.perturbations);
  SlowestMode out;
  for (const Equilibrium& e : rep.equilibria) {
    if (!e.is_target || e.eigenvalues.empty()) continue;
    const auto top =
        std::max_element(e.eigenvalues.begin(), e.eigenvalues.end(),
                         [](const auto& a, const auto& b) { return a.real() < b.real(); });
    out.rate = -top->real();
    out.eigenvalue = *top;
    out.unstable = e.n_unstable;
    out.neutral = e.n_neutral;
  }
  return out;
}

// The loop's own time scales against the study's criteria (docs/MODEL.md#outcomes).
void time_scale_warnings(const StudyConfig& cfg, const RunInput& nom, const std::string& prefix,
                         std::vector<std::string>& out) {
  const double T = cfg.integrator.t_final;
  const double window = nom.convergence.window > 0.0 ? nom.convergence.window
                                                     : kTwoPi / std::max(nom.plant.omega0, 1e-300);
  const SlowestMode m = slowest_mode(nom);
  if (!std::isnan(m.rate)) {
    const std::string ev =
        m.eigenvalue.imag() == 0.0
            ? fmt::format("{:.3g} 1/s", m.eigenvalue.real())
            : fmt::format("{:.3g} {:+.3g}i 1/s", m.eigenvalue.real(), m.eigenvalue.imag());
    if (m.unstable > 0) {
      out.push_back(
          prefix +
          fmt::format(
              "the nominal design's target is unstable in its linearisation (an eigenvalue {}): "
              "runs cannot converge to it",
              ev));
    } else if (m.neutral > 0) {
      out.push_back(
          prefix +
          fmt::format(
              "the nominal design's target has an undamped linear mode (eigenvalue {}, real part "
              "zero to rounding): runs near it keep librating and need not settle",
              ev));
    } else {
      const double tau = 1.0 / m.rate;
      if (tau > T)
        out.push_back(
            prefix +
            fmt::format(
                "the slowest linear mode at the target (eigenvalue {}) decays with a time constant "
                "of {:.4g} s, longer than the horizon t_final = {:g} s: runs cannot settle along "
                "it, "
                "and a run creeping along it below rate_tol is not at rest (it ends as drifting); "
                "raise the gain of that mode or the horizon",
                ev, tau, T));
      else if (tau > window && !(forcing_period(nom) > 0.0) &&
               uses_window_rule(draw_sample(cfg, 0)))
        out.push_back(
            prefix +
            fmt::format(
                "the slowest linear mode at the target (eigenvalue {}) decays with a time constant "
                "of {:.4g} s, longer than the final window of {:g} s: a run still creeping along "
                "it "
                "looks at rest over one window (it ends as drifting when its error trends)",
                ev, tau, window));
    }
  }
  const double forcing = forcing_period(nom);
  if (forcing > 0.0 && window < forcing * (1.0 - 1e-12))
    out.push_back(
        prefix +
        fmt::format(
            "convergence.window = {:g} s is shorter than the loop's forcing period {:.6g} s ({}): "
            "the window's pointing statistics see only part of the forced libration; a window of "
            "one orbit (the default) or more sees all of it",
            window, forcing,
            nom.plant.eccentricity > 0.0 ? "the eccentric orbit" : "the periodic torque"));
}

}  // namespace

std::vector<std::string> study_warnings(const StudyPlan& plan) {
  const StudyConfig& cfg = plan.config;
  std::vector<std::string> out;
  implausible_criteria(cfg, out);
  // The loop's time scales per sweep row (the swept parameter may change them), for at most
  // the first kRows rows: a warning that many rows share is said once per row it concerns.
  constexpr std::size_t kRows = 64;
  const std::size_t rows = std::min(plan.sweep_rows(), kRows);
  for (std::size_t s = 0; s < rows; ++s)
    time_scale_warnings(plan.row_config(s), plan.nominal(s),
                        cfg.sweep ? fmt::format("sweep row {} ({} = {:g}): ", s,
                                                cfg.sweep->parameter_name(), cfg.sweep->values[s])
                                  : std::string(),
                        out);
  return out;
}

}  // namespace basin
