#include "study/normal_image.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cassert>
#include <cmath>
#include <stdexcept>

#include "model/math.hpp"
#include "sampling/distributions.hpp"
#include "sampling/so3.hpp"
#include "study/correlation.hpp"

namespace basin {

namespace {

double Phi(double x) {  // the standard normal CDF, 0 and 1 at ∓∞
  return 0.5 * std::erfc(-x / std::sqrt(2.0));
}
double Q(double x) {  // its complement 1 − Φ(x), accurate in the upper tail
  return 0.5 * std::erfc(x / std::sqrt(2.0));
}
double Phi_inverse(double p) {
  if (p <= 0.0) return -kInf;
  if (p >= 1.0) return kInf;
  return boost::math::quantile(boost::math::normal(), p);
}

// z ~ N(0, 1) truncated to [a, b] as the image of u: Φ⁻¹(Φ(a) + Φ(u)(Φ(b) − Φ(a))), written
// with the complements for u > 0 so that an upper tail keeps its relative precision.
double truncated_standard(double a, double b, double u) {
  if (std::isinf(a) && std::isinf(b)) return u;
  double z = 0.0;
  if (u <= 0.0) {
    z = Phi_inverse(Phi(a) + Phi(u) * (Phi(b) - Phi(a)));
  } else {
    const double q = Q(b) + Q(u) * (Q(a) - Q(b));
    z = -Phi_inverse(q);  // Q⁻¹(q) = −Φ⁻¹(q)
  }
  return std::clamp(z, a, b);
}

const char* key_name(DrawnKey k) {
  return name_of(k);
}

// Gives a coordinate to each dispersed component of a key, refusing a discrete one.
void add_key(NormalImage& im, DrawnKey key, const Distribution* comps, int n) {
  for (int c = 0; c < n; ++c) {
    const Distribution& d = comps[c];
    if (d.is_literal()) continue;
    const std::string name = n == 1 ? key_name(key) : fmt::format("{}.{}", key_name(key), "xyz"[c]);
    if (d.kind == Distribution::Kind::choice)
      throw ConfigError(fmt::format(
          "{}: a choice distribution is discrete, and the standard-normal image of a study "
          "(docs/STATISTICS.md#the-standard-normal-image) maps continuous distributions only; "
          "fix it to one value or give it a continuous distribution",
          name));
    im.slot[static_cast<int>(key)][c] = im.dimension();
    im.names.push_back(name);
  }
}

void add_vector(NormalImage& im, DrawnKey key, const VectorParam& p) {
  add_key(im, key, p.comp.data(), 3);
}

void add_scalar(NormalImage& im, DrawnKey key, const std::optional<Distribution>& d) {
  if (d) add_key(im, key, &*d, 1);
}

void refuse_unmappable(const StudyConfig& cfg) {
  if (cfg.sweep)
    throw ConfigError(
        "[sweep]: basin estimate estimates one study, not a sweep; set the swept parameter to "
        "the value to estimate and remove [sweep]");
  for (const PerturbationParam& p : cfg.perturbation_params)
    if (!p.value.is_literal())
      throw ConfigError(fmt::format(
          "{}: a dispersed perturbation parameter is drawn in its perturbation's own stream, "
          "which the standard-normal image (docs/STATISTICS.md#the-standard-normal-image) does "
          "not map; fix it to one value",
          p.key));
}

void add_attitude(NormalImage& im, const AttitudeSpec& a) {
  if (a.kind == AttitudeSpec::Kind::ball && !(a.max_angle > 0.0)) return;  // the identity
  im.attitude = im.dimension();
  const bool ball = a.kind == AttitudeSpec::Kind::ball;
  for (const char* c : {"0", "1", "2", "3"})
    im.names.push_back(ball && c[0] == '3' ? std::string("initial.attitude.angle")
                       : ball              ? fmt::format("initial.attitude.axis{}", c)
                                           : fmt::format("initial.attitude.q{}", c));
}

// The slots of a [correlation] group's components and its L (study/correlation.hpp).
void add_correlation(NormalImage& im, const StudyConfig& cfg) {
  if (!cfg.correlation) return;
  const CorrelationGroup g = correlation_group(cfg);
  for (const DrawnComponent& m : g.members) {
    const int slot = im.slot[static_cast<int>(m.key)][m.component];
    assert(slot >= 0);  // validate() admits dispersed continuous components only
    im.correlated.push_back(slot);
  }
  im.L = g.L;
}

// The inputs from a point u: the drawn keys through their marginals, the attitude as above.
class PointSource : public InputSource {
 public:
  PointSource(const NormalImage& im, const Eigen::VectorXd& u) : im_(im), u_(correlated(im, u)) {}
  double value(const Distribution& d, Rng&, DrawnKey key, int c) const override {
    if (d.is_literal()) return d.value;
    return from_standard_normal(d, u_[im_.slot[static_cast<int>(key)][c]]);
  }
  Mat3 attitude(const AttitudeSpec& a, Rng&) const override {
    if (im_.attitude < 0) return Mat3::Identity();
    const Eigen::Vector4d v = u_.segment<4>(im_.attitude);
    if (a.kind == AttitudeSpec::Kind::uniform) {
      const double r = v.norm();
      // A normal vector's direction is uniform on S³, and q, −q are one rotation: Haar.
      return rotation_from_quaternion(r > 0.0 ? Eigen::Vector4d(v / r)
                                              : Eigen::Vector4d(1.0, 0.0, 0.0, 0.0));
    }
    const Vec3 w = v.head<3>();
    const double r = w.norm();
    const Vec3 axis = r > 0.0 ? Vec3(w / r) : Vec3::UnitZ();
    const double theta_max = std::min(a.max_angle, kPi);
    const double t = Phi(v[3]) * theta_minus_sin(theta_max);  // the angle's CDF is t / t_max
    return axis_angle(axis, inverse_theta_minus_sin(t, theta_max));
  }

 private:
  const NormalImage& im_;
  const Eigen::VectorXd u_;  // the correlated point z (u itself without [correlation])
};

// The three components of `p` at u (moments or products; literal components are their values).
Vec3 moments_at(const NormalImage& im, const VectorParam& p, DrawnKey key,
                const Eigen::VectorXd& u) {
  Vec3 v;
  for (int c = 0; c < 3; ++c) {
    const Distribution& d = p.comp[static_cast<std::size_t>(c)];
    v[c] = d.is_literal() ? d.value : from_standard_normal(d, u[im.slot[static_cast<int>(key)][c]]);
  }
  return v;
}

// Whether every vector in the box of the marginals' supports is physical: the worst corner
// of each triangle inequality is its own component high and the other two low.
bool always_physical(const VectorParam& p) {
  Vec3 lo, hi;
  for (int c = 0; c < 3; ++c)
    std::tie(lo[c], hi[c]) = p.comp[static_cast<std::size_t>(c)].support();
  if (!(lo.minCoeff() > 0.0)) return false;
  for (int c = 0; c < 3; ++c) {
    Vec3 v = lo;
    v[c] = hi[c];
    if (!std::isfinite(hi[c]) || !physical_principal_moments(v)) return false;
  }
  return true;
}

bool given_model(const StudyConfig& cfg) {
  return cfg.model_inertia.kind == ModelInertiaSpec::Kind::given;
}

}  // namespace

Eigen::VectorXd correlated(const NormalImage& image, const Eigen::VectorXd& u) {
  Eigen::VectorXd z = u;
  const auto n = static_cast<Eigen::Index>(image.correlated.size());
  for (Eigen::Index i = 0; i < n; ++i) {
    double zi = 0.0;
    for (Eigen::Index j = 0; j <= i; ++j)  // L is lower triangular
      zi += image.L(i, j) * u[image.correlated[static_cast<std::size_t>(j)]];
    z[image.correlated[static_cast<std::size_t>(i)]] = zi;
  }
  return z;
}

double from_standard_normal(const Distribution& d, double u) {
  switch (d.kind) {
    case Distribution::Kind::literal:
      return d.value;
    case Distribution::Kind::uniform:
      return std::min(d.high, d.low + (d.high - d.low) * Phi(u));
    case Distribution::Kind::normal:
      return d.mean + d.sigma * truncated_standard((d.low - d.mean) / d.sigma,
                                                   (d.high - d.mean) / d.sigma, u);
    case Distribution::Kind::lognormal:
      return d.median * std::exp(d.sigma_log * u);
    case Distribution::Kind::choice:
      break;
  }
  throw std::invalid_argument("a choice distribution has no standard-normal image");
}

NormalImage normal_image(const StudyConfig& cfg) {
  refuse_unmappable(cfg);
  NormalImage im;
  for (auto& row : im.slot)
    for (int& s : row) s = -1;
  add_vector(im, DrawnKey::inertia, cfg.inertia);
  if (cfg.inertia_products) add_vector(im, DrawnKey::inertia_products, *cfg.inertia_products);
  add_scalar(im, DrawnKey::inertia_misalignment_deg, cfg.inertia_misalignment_deg);
  if (cfg.gyrostat) {
    add_vector(im, DrawnKey::wheel_inertia, cfg.wheel_inertia);
    add_vector(im, DrawnKey::wheel_momentum0, cfg.wheel_momentum0);
  }
  if (given_model(cfg)) add_vector(im, DrawnKey::model_inertia, cfg.model_inertia.principal);
  add_scalar(im, cfg.K_rel ? DrawnKey::K_rel : DrawnKey::K, cfg.K_rel ? cfg.K_rel : cfg.K);
  add_key(im, DrawnKey::kd, &cfg.kd, 1);
  if (cfg.kp) add_scalar(im, DrawnKey::kp, cfg.kp);
  add_attitude(im, cfg.attitude);
  add_vector(im, DrawnKey::omega_rel, cfg.omega_rel);
  add_correlation(im, cfg);
  static_assert(kDrawnKeys == sizeof(NormalImage::slot) / sizeof(NormalImage::slot[0]));
  return im;
}

RunInput input_at_point(const StudyConfig& cfg, const NormalImage& image, const Eigen::VectorXd& u,
                        std::uint64_t index, RunRecord* record) {
  if (u.size() != image.dimension())
    throw std::invalid_argument(fmt::format("a point of dimension {} for an image of dimension {}",
                                            u.size(), image.dimension()));
  return draw_sample(cfg, index, PointSource(image, u), record);
}

bool physical_at_point(const StudyConfig& cfg, const NormalImage& image,
                       const Eigen::VectorXd& point) {
  const Eigen::VectorXd u = correlated(image, point);
  std::optional<Vec3> products;
  if (cfg.inertia_products)
    products = moments_at(image, *cfg.inertia_products, DrawnKey::inertia_products, u);
  if (!physical_plant_inertia(moments_at(image, cfg.inertia, DrawnKey::inertia, u), products))
    return false;
  return !given_model(cfg) || physical_principal_moments(moments_at(
                                  image, cfg.model_inertia.principal, DrawnKey::model_inertia, u));
}

double physical_fraction(const StudyConfig& cfg, std::uint64_t seed, std::uint64_t draws,
                         double* cov) {
  const bool model = given_model(cfg);
  *cov = 0.0;
  if (!cfg.inertia_products && always_physical(cfg.inertia) &&
      (!model || always_physical(cfg.model_inertia.principal)))
    return 1.0;
  std::uint64_t in = 0;
  // With products the tensor's test needs them all: draw the whole point, as when tied.
  const bool tied = correlates_inertia(cfg) || cfg.inertia_products.has_value();
  const NormalImage image = tied ? normal_image(cfg) : NormalImage{};
  for (std::uint64_t i = 0; i < draws; ++i) {
    Rng rng = make_rng(seed, i, Stream::physical_fraction);
    if (tied) {  // the moments are tied to each other or to other keys: draw all of u
      Eigen::VectorXd u(image.dimension());
      for (Eigen::Index k = 0; k < u.size(); ++k) u[k] = rng.normal();
      in += physical_at_point(cfg, image, u) ? 1 : 0;
      continue;
    }
    const bool plant = physical_principal_moments(draw(cfg.inertia, rng));
    const bool given = !model || physical_principal_moments(draw(cfg.model_inertia.principal, rng));
    in += plant && given ? 1 : 0;
  }
  const double q = static_cast<double>(in) / static_cast<double>(draws);
  *cov = q > 0.0 ? std::sqrt((1.0 - q) / (q * static_cast<double>(draws))) : kInf;
  return q;
}

}  // namespace basin
