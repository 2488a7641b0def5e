#include "model/config.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cassert>

namespace basin {

namespace {

// `exact` prints the shortest decimal that reads back to the same double, so that two values
// differ exactly when their texts differ; otherwise 6 significant digits for people.
std::string num(double v, bool exact) {
  return exact ? fmt::format("{}", v) : fmt::format("{:g}", v);
}

}  // namespace

std::pair<double, double> Distribution::support() const {
  switch (kind) {
    case Kind::literal:
      return {value, value};
    case Kind::uniform:
    case Kind::normal:
      return {low, high};
    case Kind::lognormal:
      return sigma_log > 0.0 ? std::pair{0.0, kInf} : std::pair{median, median};
    case Kind::choice: {
      const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
      return {*lo, *hi};
    }
  }
  return {-kInf, kInf};
}

double Distribution::nominal() const {
  switch (kind) {
    case Kind::literal:
      return value;
    case Kind::uniform:
      return 0.5 * (low + high);
    case Kind::normal:
      // The mean may lie outside an asymmetric truncation window; the nominal value must be
      // a value the distribution can produce.
      return std::clamp(mean, low, high);
    case Kind::lognormal:
      return median;
    case Kind::choice:
      assert(!values.empty());
      return values.front();
  }
  assert(false && "unknown distribution kind");
  return value;
}

Distribution Distribution::scaled(double f) const {
  Distribution d = *this;
  d.value *= f;
  d.low *= f;
  d.high *= f;
  d.mean *= f;
  d.sigma *= f;
  d.median *= f;
  for (double& v : d.values) v *= f;
  return d;
}

std::string Distribution::describe(bool exact) const {
  switch (kind) {
    case Kind::literal:
      return num(value, exact);
    case Kind::uniform:
      return fmt::format("uniform({}, {})", num(low, exact), num(high, exact));
    case Kind::normal: {
      std::string s = fmt::format("normal(mean {}, sigma {}", num(mean, exact), num(sigma, exact));
      if (std::isfinite(low) || std::isfinite(high)) {
        s += fmt::format(", truncated to [{}, {}]", num(low, exact), num(high, exact));
      }
      return s + ")";
    }
    case Kind::lognormal:
      return fmt::format("lognormal(median {}, sigma_log {})", num(median, exact),
                         num(sigma_log, exact));
    case Kind::choice: {
      std::string s = "choice{";
      for (std::size_t i = 0; i < values.size(); ++i) {
        s += (i > 0 ? ", " : "") + num(values[i], exact);
      }
      return s + "}";
    }
  }
  return "?";
}

std::string VectorParam::describe(bool exact) const {
  const std::string c0 = comp[0].describe(exact), c1 = comp[1].describe(exact),
                    c2 = comp[2].describe(exact);
  if (!is_literal() && c0 == c1 && c1 == c2) return c0 + " per component";
  return fmt::format("[{}, {}, {}]", c0, c1, c2);
}

void apply_sweep_value(StudyConfig& c, const StudyConfig& base, const SweepSpec& sweep,
                       std::size_t sweep_index) {
  const double v = sweep.values.at(sweep_index);
  switch (sweep.parameter) {  // no default: a new SweepParameter must be handled here
    case SweepParameter::K:
      c.K = Distribution::literal_of(v);
      c.K_rel.reset();
      break;
    case SweepParameter::K_rel:
      c.K_rel = Distribution::literal_of(v);
      c.K.reset();
      break;
    case SweepParameter::kd:
      c.kd = Distribution::literal_of(v);
      break;
    case SweepParameter::inertia_scale:
      // Scales the plant only: an exact or nominal controller model follows it, a given one
      // stays where it was (that mismatch is what such a sweep is for).
      // The whole tensor: the products scale with the moments.
      for (std::size_t i = 0; i < 3; ++i) {
        c.inertia.comp[i] = base.inertia.comp[i].scaled(v);
        if (base.inertia_products)
          c.inertia_products->comp[i] = base.inertia_products->comp[i].scaled(v);
      }
      break;
    case SweepParameter::omega0:
      c.omega0 = v;
      break;
    case SweepParameter::eccentricity:
      c.eccentricity = v;
      break;
    case SweepParameter::kp:
      c.kp = Distribution::literal_of(v);
      break;
    case SweepParameter::perturbation:
      // The reader has put the parameter into the study (at the first value).
      for (PerturbationParam& p : c.perturbation_params) {
        const auto [key, component] = sweep.perturbation_target();
        if (p.key == key) p.value.comp[component] = Distribution::literal_of(v);
      }
      break;
  }
}

bool physical_inertia_tensor(const Mat3& theta) {
  const Eigen::SelfAdjointEigenSolver<Mat3> es(theta, Eigen::EigenvaluesOnly);
  return es.info() == Eigen::Success && physical_principal_moments(es.eigenvalues());
}

bool drawn_key_is_vector(DrawnKey key) {
  switch (key) {
    case DrawnKey::inertia:
    case DrawnKey::wheel_inertia:
    case DrawnKey::wheel_momentum0:
    case DrawnKey::model_inertia:
    case DrawnKey::omega_rel:
    case DrawnKey::inertia_products:
      return true;
    case DrawnKey::inertia_misalignment_deg:
    case DrawnKey::K:
    case DrawnKey::K_rel:
    case DrawnKey::kd:
    case DrawnKey::kp:
      return false;
  }
  return false;
}

std::optional<DrawnComponent> parse_drawn_component(std::string_view name) {
  if (const auto k = parse_keyword<DrawnKey>(name); k && !drawn_key_is_vector(*k))
    return DrawnComponent{*k, 0};
  const std::size_t n = name.size();
  if (n < 3 || name[n - 2] != '.' || name[n - 1] < 'x' || name[n - 1] > 'z') return std::nullopt;
  const auto k = parse_keyword<DrawnKey>(name.substr(0, n - 2));
  if (!k || !drawn_key_is_vector(*k)) return std::nullopt;
  return DrawnComponent{*k, name[n - 1] - 'x'};
}

std::string drawn_component_name(DrawnComponent c) {
  if (!drawn_key_is_vector(c.key)) return name_of(c.key);
  return fmt::format("{}.{}", name_of(c.key), "xyz"[c.component]);
}

const Distribution* drawn_distribution(const StudyConfig& cfg, DrawnComponent c) {
  const auto in = [&](const VectorParam& p) {
    return &p.comp[static_cast<std::size_t>(c.component)];
  };
  const auto opt = [](const std::optional<Distribution>& d) { return d ? &*d : nullptr; };
  switch (c.key) {
    case DrawnKey::inertia:
      return in(cfg.inertia);
    case DrawnKey::inertia_misalignment_deg:
      return opt(cfg.inertia_misalignment_deg);
    case DrawnKey::wheel_inertia:
      return cfg.gyrostat ? in(cfg.wheel_inertia) : nullptr;
    case DrawnKey::wheel_momentum0:
      return cfg.gyrostat ? in(cfg.wheel_momentum0) : nullptr;
    case DrawnKey::model_inertia:
      return cfg.model_inertia.kind == ModelInertiaSpec::Kind::given
                 ? in(cfg.model_inertia.principal)
                 : nullptr;
    case DrawnKey::K:
      return cfg.K_rel ? nullptr : opt(cfg.K);
    case DrawnKey::K_rel:
      return opt(cfg.K_rel);
    case DrawnKey::kd:
      return &cfg.kd;
    case DrawnKey::kp:
      return opt(cfg.kp);
    case DrawnKey::omega_rel:
      return in(cfg.omega_rel);
    case DrawnKey::inertia_products:
      return cfg.inertia_products ? in(*cfg.inertia_products) : nullptr;
  }
  return nullptr;
}

}  // namespace basin
