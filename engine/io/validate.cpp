#include "io/validate.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "dynamics/laws.hpp"
#include "io/value_checks.hpp"
#include "perturb/registry.hpp"
#include "sampling/distributions.hpp"

namespace basin {

namespace {

using namespace checks;

constexpr std::uint64_t kPilotStream = 0xfea51b1e;  // of pilot_physical_draws (validate.hpp)

// The least eigenvalue of an accepted correlation matrix: below it the Cholesky factor is too
// ill-conditioned for the copula's draws to mean the declared matrix.
constexpr double kMinCorrelationEigenvalue = 1e-9;

// Literal moments are checked exactly. Distributions are redrawn by the sampler until
// physical, so they need a support that can ever be physical: with box [lo_i, hi_i], a
// physical point exists iff every hi_i > 0 and max(lo_i, 0) <= hi_j + hi_k for each i (lower
// the largest coordinate of the corner hi until its inequality holds); and then enough mass
// there that the redraw ends (the pilot above).
std::optional<std::string> physical_inertia_problem(const VectorParam& p) {
  static constexpr int kOthers[3][2] = {{1, 2}, {0, 2}, {0, 1}};
  if (p.is_literal()) {
    const Vec3 v(p.comp[0].value, p.comp[1].value, p.comp[2].value);
    for (int i = 0; i < 3; ++i) {
      if (!(v[i] > 0.0)) {
        return fmt::format(
            "principal moment [{}] = {:g}, but every principal moment must be > 0 "
            "[kg*m^2]; give positive moments",
            i, v[i]);
      }
    }
    for (int i = 0; i < 3; ++i) {
      const double a = v[kOthers[i][0]], b = v[kOthers[i][1]];
      if (a + b < v[i]) {
        return fmt::format(
            "the principal moments {} violate the triangle inequality ({:g} + {:g} "
            "< {:g}), so no rigid body has them; make each moment at most the sum "
            "of the other two",
            fmt_vec(v), a, b, v[i]);
      }
    }
    return std::nullopt;
  }
  Support s[3];
  for (std::size_t i = 0; i < 3; ++i) s[i] = support_of(p.comp[i]);
  for (int i = 0; i < 3; ++i) {
    if (!(s[i].hi > 0.0)) {
      return fmt::format(
          "component [{}] can never be positive (its values end at {:g}); the "
          "sampler redraws inertias until they are physical, so every component "
          "must be able to draw positive values",
          i, s[i].hi);
    }
  }
  for (int i = 0; i < 3; ++i) {
    const double lo = std::max(s[i].lo, 0.0);
    const double a = s[kOthers[i][0]].hi, b = s[kOthers[i][1]].hi;
    if (a + b < lo) {
      return fmt::format(
          "these distributions can never obey the triangle inequality: even the "
          "largest other moments ({:g} + {:g}) are below the smallest moment [{}] "
          "({:g}); move or widen them",
          a, b, i, lo);
    }
  }
  const int accepted =
      pilot_physical_draws([&](Rng& rng) { return physical_principal_moments(draw(p, rng)); });
  if (accepted < kPilotAccepted) {
    return fmt::format(
        "these distributions are almost never physical: only {} of {} trial "
        "draws are positive and obey the triangle inequality (at least {} are "
        "needed, so that redrawing always ends); narrow or move them",
        accepted, kPilotDraws, kPilotAccepted);
  }
  return std::nullopt;
}

// With products of inertia the whole tensor must be physical (model/config.hpp,
// physical_inertia_tensor): literal ones exactly, drawn ones in enough pilot draws that the
// sampler's joint redraw ends. The moments alone are checked by physical_inertia_problem (the
// diagonal of a physical tensor obeys the triangle inequality too).
std::optional<std::string> physical_tensor_problem(const StudyConfig& cfg) {
  const VectorParam& q = *cfg.inertia_products;
  if (cfg.inertia.is_literal() && q.is_literal()) {
    const Mat3 t = inertia_tensor(cfg.inertia.nominal(), q.nominal());
    if (physical_inertia_tensor(t)) return std::nullopt;
    const Eigen::SelfAdjointEigenSolver<Mat3> es(t, Eigen::EigenvaluesOnly);
    return fmt::format(
        "the tensor with moments {} and products {} has principal moments {}, which no rigid "
        "body has (each must be positive and at most the sum of the other two); make the "
        "products smaller",
        fmt_vec(cfg.inertia.nominal()), fmt_vec(q.nominal()), fmt_vec(es.eigenvalues()));
  }
  const int accepted = pilot_physical_draws([&](Rng& rng) {
    const Vec3 moments = draw(cfg.inertia, rng);
    return physical_inertia_tensor(inertia_tensor(moments, draw(q, rng)));
  });
  if (accepted >= kPilotAccepted) return std::nullopt;
  return fmt::format(
      "these moments and products almost never make a physical tensor: only {} of {} trial "
      "draws are positive definite with principal moments that obey the triangle inequality "
      "(at least {} are needed, so that redrawing always ends); narrow the products",
      accepted, kPilotDraws, kPilotAccepted);
}

void check_law_and_plant(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  // A law that needs the wheels needs a gyrostat plant, and a gyrostat plant is only
  // controlled by a law that drives its wheels (dynamics/laws/).
  const LawTraits law = law_traits(cfg.law);
  if (cfg.gyrostat ? law.drives_wheels : !law.needs_wheels) return;
  out.push_back({"control.law",
                 cfg.gyrostat
                     ? fmt::format("law \"{}\" is for a rigid satellite but [plant] model = "
                                   "\"gyrostat\"; use law = \"gyrostat\" or \"quaternion_pd\", "
                                   "or model = \"rigid\"",
                                   law_name(cfg.law))
                     : std::string("law \"gyrostat\" needs a plant with wheels but [plant] model "
                                   "= \"rigid\"; set model = \"gyrostat\" or choose law = "
                                   "\"full_state\" or \"rate_free\"")});
}

void check_wheels(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  if (!cfg.gyrostat) return;
  // Θ* − I must stay positive definite (it multiplies ω1' in the equations of motion), so
  // each wheel's axial inertia must be below the principal moment of its axis.
  for (std::size_t i = 0; i < 3; ++i) {
    const Support w = support_of(cfg.wheel_inertia.comp[i]);
    const Support b = support_of(cfg.inertia.comp[i]);
    if (cfg.wheel_inertia.comp[i].is_literal() && cfg.inertia.comp[i].is_literal()) {
      if (!(w.lo < b.lo)) {
        out.push_back({"plant.wheel_inertia",
                       fmt::format("wheel inertia [{}] = {:g} is not smaller than the principal "
                                   "moment [{}] = {:g}, so Theta* - I is not positive definite; "
                                   "the total inertia includes the wheel, make it larger than "
                                   "the wheel's",
                                   i, w.lo, i, b.lo)});
        return;
      }
    } else if (!(w.lo < b.hi)) {
      out.push_back({"plant.wheel_inertia",
                     fmt::format("wheel inertia [{}] (at least {:g}) can never be smaller than "
                                 "the principal moment [{}] (at most {:g}); make the wheel smaller",
                                 i, w.lo, i, b.hi)});
      return;
    }
  }
}

void check_target(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  for (const auto& [name, v] : {std::pair{"n", cfg.n}, std::pair{"m", cfg.m}}) {
    const double norm = v.norm();
    if (norm == 0.0) {
      out.push_back({fmt::format("control.{}", name), "is the zero vector; give a unit vector"});
      return;
    }
    if (std::abs(norm - 1.0) > kUnitTol) {
      const Vec3 u = v / norm;
      out.push_back({fmt::format("control.{}", name),
                     fmt::format("|{}| = {:.12g}, but the target axes must be unit vectors (to "
                                 "{:g}); normalise it: {} = [{:.17g}, {:.17g}, {:.17g}]",
                                 name, norm, kUnitTol, name, u[0], u[1], u[2])});
      return;
    }
  }
  if (const double dot = cfg.n.dot(cfg.m); std::abs(dot) > kUnitTol) {
    out.push_back(
        {"control.m", fmt::format("n·m = {:.3g}, but n and m must be orthogonal (to {:g}); make m "
                                  "perpendicular to n, e.g. normalise m - (n·m) n",
                                  dot, kUnitTol)});
  }
}

void check_size(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  const std::uint64_t rows = cfg.sweep ? cfg.sweep->values.size() : 1;
  constexpr auto kMax = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  if (rows > 0 && cfg.samples > kMax / rows) {
    out.push_back({"study.samples",
                   fmt::format("{} samples x {} sweep rows is more runs than fit in 63 bits; "
                               "lower samples",
                               cfg.samples, rows)});
  }
}

// Every value a perturbation parameter can take (each component's support, and each swept
// value) lies in the range its kind declares.
void check_perturbation_ranges(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  for (const PerturbationKind* k : perturbation_kinds()) {
    for (const ParamDecl& d : k->params()) {
      const Range allowed{d.min, d.max, d.min_open, false};
      const PerturbationParam* p = cfg.find_param(k->key(d.key));
      if (p == nullptr) continue;
      const int n = d.is_vector ? 3 : 1;
      for (int i = 0; i < n; ++i) {
        const auto [lo, hi] = p->value.comp[static_cast<std::size_t>(i)].support();
        if (allowed.contains(lo) && allowed.contains(hi)) continue;
        out.push_back({p->key, fmt::format("{} must be {} [{}] ({}), but it can be {}", p->key,
                                           allowed.describe(), d.units, d.meaning,
                                           allowed.contains(lo) ? hi : lo)});
        break;
      }
    }
  }
}

// Numbers far outside any satellite's make the equations overflow or underflow silently (an
// inertia of 1e300 squares to inf in U and in the Hessians): refused with their range.
constexpr double kMaxInertia = 1e12;   // kg*m^2 (the ISS is ~1e8)
constexpr double kMinInertia = 1e-12;  // kg*m^2 (a 1 g, 1 mm body is ~1e-10)
constexpr double kMaxOmega0 = 1e3;     // rad/s (a low orbit is ~1e-3; omega0 = 1 is orbital time)
constexpr double kMaxGainRatio = 1e6;  // K / max principal moment (K_rel)

void check_magnitudes(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  double scale_hi = 1.0, scale_lo = 1.0;
  double omega_hi = cfg.omega0;
  if (cfg.sweep && !cfg.sweep->values.empty()) {
    const auto [lo, hi] = std::minmax_element(cfg.sweep->values.begin(), cfg.sweep->values.end());
    if (cfg.sweep->parameter == SweepParameter::inertia_scale) {
      scale_lo = *lo;
      scale_hi = *hi;
    }
    if (cfg.sweep->parameter == SweepParameter::omega0) omega_hi = *hi;
  }
  const auto check_inertia = [&](const VectorParam& p, const char* key) {
    for (std::size_t i = 0; i < 3; ++i) {
      const Support s = support_of(p.comp[i]);
      const double nominal = p.comp[i].nominal();
      if (std::isfinite(s.hi) && s.hi * scale_hi > kMaxInertia) {
        out.push_back({key, fmt::format("component [{}] reaches {:g} kg*m^2, above the {:g} "
                                        "basin accepts (the equations would overflow); check "
                                        "the units",
                                        i, s.hi * scale_hi, kMaxInertia)});
        return;
      }
      if (nominal > 0.0 && nominal * scale_lo < kMinInertia) {
        out.push_back({key, fmt::format("component [{}] is {:g} kg*m^2, below the {:g} basin "
                                        "accepts; check the units",
                                        i, nominal * scale_lo, kMinInertia)});
        return;
      }
    }
  };
  check_inertia(cfg.inertia, "plant.inertia");
  if (cfg.model_inertia.kind == ModelInertiaSpec::Kind::given)
    check_inertia(cfg.model_inertia.principal, "control.model_inertia");
  // The gain relative to the inertia: beyond 1e6 the potential's stiffness dwarfs the gravity
  // gradient by more than the numerics resolve (the equilibrium search finds hundreds of
  // spurious "equilibria" at K_rel = 1e19).
  // The largest value a distribution can draw (a lognormal's from the sampler's largest
  // normal draw; an unbounded one is not checked here).
  const auto draw_hi = [](const Distribution& d) {
    if (d.kind == Distribution::Kind::lognormal)
      return d.median * std::exp(kMaxNormalDraw * d.sigma_log);
    const double hi = support_of(d).hi;
    return std::isfinite(hi) ? hi : 0.0;
  };
  double K_hi = 0.0, K_rel_hi = 0.0;
  if (cfg.K) K_hi = draw_hi(*cfg.K);
  if (cfg.K_rel) K_rel_hi = draw_hi(*cfg.K_rel);
  if (cfg.sweep && !cfg.sweep->values.empty()) {
    const double hi = *std::max_element(cfg.sweep->values.begin(), cfg.sweep->values.end());
    if (cfg.sweep->parameter == SweepParameter::K) K_hi = std::max(K_hi, hi);
    if (cfg.sweep->parameter == SweepParameter::K_rel) K_rel_hi = std::max(K_rel_hi, hi);
  }
  const double theta_max = std::max({cfg.inertia.comp[0].nominal(), cfg.inertia.comp[1].nominal(),
                                     cfg.inertia.comp[2].nominal()}) *
                           scale_lo;
  if (theta_max > 0.0 && K_hi / theta_max > kMaxGainRatio) {
    out.push_back({cfg.sweep && cfg.sweep->parameter == SweepParameter::K ? "sweep" : "control.K",
                   fmt::format("K reaches {:g} kg*m^2, more than {:g} times the largest principal "
                               "moment ({:g}); the equations cannot resolve such a stiffness; "
                               "check the units (K_rel = K / max moment is often clearer)",
                               K_hi, kMaxGainRatio, theta_max)});
  }
  if (K_rel_hi > kMaxGainRatio) {
    out.push_back(
        {cfg.sweep && cfg.sweep->parameter == SweepParameter::K_rel ? "sweep" : "control.K_rel",
         fmt::format("K_rel reaches {:g}, above the {:g} basin accepts; the equations cannot "
                     "resolve such a stiffness",
                     K_rel_hi, kMaxGainRatio)});
  }
  if (omega_hi > kMaxOmega0) {
    out.push_back({cfg.omega0 > kMaxOmega0 ? "orbit.omega0" : "sweep.values",
                   fmt::format("omega0 = {:g} rad/s is above the {:g} basin accepts (a low "
                               "orbit is about 1.1e-3 rad/s; 1 means orbital time units)",
                               omega_hi, kMaxOmega0)});
  }
}

// The rk4 loop counts its steps, t_final / fixed_step, in 64-bit integers (run/run.cpp, with
// the step 1e-2 s when none is given): beyond 2^53 the count is neither exact nor reachable.
void check_fixed_step_count(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  if (cfg.integrator.method != Method::rk4) return;
  const double h = cfg.integrator.fixed_step > 0.0 ? cfg.integrator.fixed_step : 1e-2;
  const double steps = cfg.integrator.t_final / h;
  if (!(steps <= 0x1p53)) {
    out.push_back({cfg.integrator.fixed_step > 0.0 ? "integrator.fixed_step" : "integrator",
                   fmt::format("t_final / fixed_step = {:g} / {:g} = {:.3g} rk4 steps per run, "
                               "more than 2^53; raise fixed_step (the step budget max_steps is "
                               "{})",
                               cfg.integrator.t_final, h, steps, cfg.integrator.max_steps)});
  }
}

// The checks of one sweep row that its values can fail: the perturbations' own rules (a swept
// control.delay beyond the period, a period swept below the delay or to 0), the wheels against
// a scaled inertia, the rk4 step count. (A positive scale keeps inertias physical, and the
// swept values' ranges and magnitudes are the reader's and check_magnitudes' to check.)
void check_row(const StudyConfig& row, std::vector<ConfigIssue>& out) {
  check_wheels(row, out);
  check_fixed_step_count(row, out);
  for (const PerturbationKind* k : perturbation_kinds()) {
    if (!k->active(row)) continue;
    for (ConfigIssue& i : k->validate(row)) out.push_back(std::move(i));
  }
}

// Every row of a sweep is a study that must pass validate() as a literal study would: the
// first row that does not is reported on the sweep's values, with its value and its problem.
// One scratch configuration for all rows, so that a sweep of 10^6 values stays cheap.
void check_sweep_rows(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  if (!cfg.sweep) return;
  StudyConfig base = cfg;
  base.sweep.reset();
  StudyConfig row = base;
  std::vector<ConfigIssue> issues;
  for (std::size_t s = 0; s < cfg.sweep->values.size(); ++s) {
    apply_sweep_value(row, base, *cfg.sweep, s);
    check_row(row, issues);
    if (issues.empty()) continue;
    out.push_back({"sweep.values",
                   fmt::format("sweep value {} ({} = {:g}) makes a study basin refuses: `{}`: {}; "
                               "change or remove that value",
                               s, cfg.sweep->parameter_name(), cfg.sweep->values[s],
                               issues.front().key, issues.front().message)});
    return;
  }
}

// A bound on a wheel metric needs wheels: a rigid plant's results do not store it.
void check_metric_bounds(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  for (std::size_t i = 0; i < cfg.requirements.metrics.size(); ++i) {
    const MetricBound& b = cfg.requirements.metrics[i];
    const MetricDecl* d = find_metric(b.metric);
    if (d != nullptr && d->gyrostat && !cfg.gyrostat)
      out.push_back({"requirements.metrics",
                     fmt::format("\"{}\": {} is a metric of the wheels, and [plant] model = "
                                 "\"rigid\" has none; remove the bound or use model = "
                                 "\"gyrostat\"",
                                 b.text, b.metric)});
  }
}

// [correlation] names: each a dispersed, continuous component the sample draws, once, and not
// one a sweep sets. Returns false after the first problem.
bool check_correlation_keys(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  const CorrelationSpec& c = *cfg.correlation;
  const auto issue = [&](std::size_t i, const std::string& what) {
    out.push_back(
        {fmt::format("correlation.keys[{}]", i), fmt::format("\"{}\" {}", c.keys[i], what)});
    return false;
  };
  if (!cfg.cases_file.empty()) {
    out.push_back({"correlation", fmt::format("a study with a case table ([cases] file = \"{}\") "
                                              "cannot correlate its draws as well; put the "
                                              "dependence into the table's rows, or remove one",
                                              cfg.cases_file)});
    return false;
  }
  for (std::size_t i = 0; i < c.keys.size(); ++i) {
    const std::optional<DrawnComponent> k = parse_drawn_component(c.keys[i]);
    if (!k) {
      std::vector<std::string> names;
      for (const auto& w : keywords<DrawnKey>())
        names.push_back(drawn_key_is_vector(w.value) ? std::string(w.name) + ".x|y|z" : w.name);
      return issue(i, fmt::format("is no key a sample draws (a perturbation's parameters are "
                                  "drawn in its own stream and cannot be correlated); name one "
                                  "component of {}",
                                  fmt::join(names, ", ")));
    }
    for (std::size_t j = 0; j < i; ++j)
      if (parse_drawn_component(c.keys[j]) == k)
        return issue(i, fmt::format("is named twice (also keys[{}]); name each key once", j));
    const Distribution* d = drawn_distribution(cfg, *k);
    if (d == nullptr)
      return issue(i,
                   "is not drawn by this study (unset, or it does not apply to its plant, "
                   "law or controller model); remove it from [correlation]");
    if (d->is_literal())
      return issue(i, fmt::format("is the literal {:g}, not a distribution: a correlation ties "
                                  "dispersed keys; disperse it or remove it from [correlation]",
                                  d->value));
    if (d->kind == Distribution::Kind::choice)
      return issue(i,
                   "is a choice distribution: a Gaussian copula maps continuous marginals "
                   "only; give it a continuous distribution or remove it from [correlation]");
    if (cfg.sweep && cfg.sweep->parameter != SweepParameter::perturbation &&
        cfg.sweep->parameter != SweepParameter::inertia_scale &&
        std::string(name_of(cfg.sweep->parameter)) == name_of(k->key))
      return issue(i, "is set by [sweep] to one value per row; remove it from [correlation]");
  }
  return true;
}

// The matrix: square, of the keys' size, symmetric, unit diagonal, entries in [-1, 1] and
// positive definite (the Cholesky factor the sampler uses exists), checked in that order.
void check_correlation_matrix(const CorrelationSpec& c, std::vector<ConfigIssue>& out) {
  const std::size_t n = c.matrix.size();
  const auto issue = [&](const std::string& key, const std::string& what) {
    out.push_back({key, what});
  };
  for (std::size_t i = 0; i < n; ++i)
    if (c.matrix[i].size() != n)
      return issue(fmt::format("correlation.matrix[{}]", i),
                   fmt::format("the matrix is not square: row {} has {} entries and there are "
                               "{} rows; give {} rows of {} entries",
                               i, c.matrix[i].size(), n, c.keys.size(), c.keys.size()));
  if (n != c.keys.size() || n < 2)
    return issue("correlation.matrix",
                 fmt::format("the matrix is {}x{} but there are {} keys; a correlation needs at "
                             "least 2 keys and a matrix of their size",
                             n, n, c.keys.size()));
  for (std::size_t i = 0; i < n; ++i) {
    if (c.matrix[i][i] != 1.0)
      return issue(fmt::format("correlation.matrix[{}][{}]", i, i),
                   fmt::format("the diagonal must be 1 (a key's correlation with itself), got "
                               "{:g}",
                               c.matrix[i][i]));
    for (std::size_t j = 0; j < n; ++j) {
      const double v = c.matrix[i][j];
      if (!(v >= -1.0 && v <= 1.0))
        return issue(fmt::format("correlation.matrix[{}][{}]", i, j),
                     fmt::format("a correlation lies in [-1, 1], got {:g}", v));
      if (v != c.matrix[j][i])
        return issue(fmt::format("correlation.matrix[{}][{}]", i, j),
                     fmt::format("the matrix is not symmetric: entry [{}][{}] = {:g} but [{}][{}] "
                                 "= {:g}; the correlation of {} and {} is one number",
                                 i, j, v, j, i, c.matrix[j][i], c.keys[i], c.keys[j]));
    }
  }
  Eigen::MatrixXd C(n, n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      C(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = c.matrix[i][j];
  const double smallest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(C).eigenvalues()[0];
  if (!(smallest > kMinCorrelationEigenvalue) || C.llt().info() != Eigen::Success)
    issue("correlation.matrix",
          fmt::format("the matrix is not positive definite: its smallest eigenvalue is {:.3g} "
                      "(it must exceed {:g}); no joint distribution has these correlations, or "
                      "a correlation of ±1 makes one key a function of others: weaken them",
                      smallest, kMinCorrelationEigenvalue));
}

void check_correlation(const StudyConfig& cfg, std::vector<ConfigIssue>& out) {
  if (!cfg.correlation) return;
  if (check_correlation_keys(cfg, out)) check_correlation_matrix(*cfg.correlation, out);
}

}  // namespace

int pilot_physical_draws(const std::function<bool(Rng&)>& physical, std::uint64_t index) {
  Rng rng(0, index, kPilotStream);
  int accepted = 0;
  for (int k = 0; k < kPilotDraws && accepted < kPilotAccepted; ++k)
    if (physical(rng)) ++accepted;
  return accepted;
}

std::vector<ConfigIssue> validate(const StudyConfig& cfg) {
  std::vector<ConfigIssue> out;
  check_law_and_plant(cfg, out);
  check_metric_bounds(cfg, out);
  if (auto p = physical_inertia_problem(cfg.inertia)) {
    out.push_back({"plant.inertia", *p});
  } else if (cfg.inertia_products) {
    if (auto t = physical_tensor_problem(cfg)) out.push_back({"plant.inertia_products", *t});
  }
  check_wheels(cfg, out);
  check_target(cfg, out);
  if (cfg.model_inertia.kind == ModelInertiaSpec::Kind::given) {
    if (auto p = physical_inertia_problem(cfg.model_inertia.principal)) {
      out.push_back({"control.model_inertia", *p});
    }
  }
  check_size(cfg, out);
  check_perturbation_ranges(cfg, out);
  check_magnitudes(cfg, out);
  check_fixed_step_count(cfg, out);
  check_correlation(cfg, out);
  for (const PerturbationKind* k : perturbation_kinds()) {
    if (!k->active(cfg)) continue;
    for (ConfigIssue& i : k->validate(cfg)) out.push_back(std::move(i));
  }
  if (out.empty()) check_sweep_rows(cfg, out);
  return out;
}

}  // namespace basin
