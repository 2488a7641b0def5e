// Correlated dispersions (docs/MODEL.md#correlated-dispersions): the Gaussian copula of
// [correlation] gives its keys the declared correlation and keeps each declared marginal; the
// redraw until physical conditions the copula on the physical set; the standard-normal image
// maps u through the same L; every draw is a pure function of (seed, sample, key).
//
// Statistics, all with fixed seeds (so the test is deterministic) and a stated false-alarm
// rate over the choice of seeds:
//   * the Pearson correlation r of the normal scores Φ⁻¹(F_k(x_k)) of 20 000 draws, which are
//     exactly the copula's normals z_k, so atanh(r) ~ N(atanh(ρ), 1/(n − 3)) (Fisher): every
//     pair within its 99.9 % interval, 11 pairs;
//   * each marginal against its declaration by the one-sample Kolmogorov–Smirnov test at
//     α = 0.001 (asymptotic Kolmogorov distribution with Stephens' correction), 6 marginals;
//   * the conditioned draws and the image's inputs against independent references by the
//     two-sample KS test at α = 0.001, 4 statistics; the image's correlations, 3 pairs at 99.9 %;
//     the image's P(physical) against the reference's acceptance rate at 99.9 %.
// 25 statistics at 0.001 each: a false alarm with probability below 0.025 (Bonferroni).
#include <Eigen/Dense>
#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <vector>

#include "io/config_reader.hpp"
#include "sampling/distributions.hpp"
#include "sampling/rng.hpp"
#include "stats/stats.hpp"
#include "study/correlation.hpp"
#include "study/normal_image.hpp"
#include "study/sample.hpp"

using namespace basin;

namespace {

constexpr std::uint64_t kDraws = 20000;
constexpr double kZ999 = 3.2905267314919255;  // Φ⁻¹(0.9995): the two-sided 99.9 % quantile

// Five marginals of four kinds, the moments always physical (x + y >= 8.2 > z = 5), so that no
// sample is redrawn and the copula's correlation is the declared one exactly.
const char* kStudy = R"(
[study]
samples = 10
seed = 4242

[plant]
inertia = [{ dist = "uniform", low = 4.0, high = 6.0 },
           { dist = "normal", mean = 5.0, sigma = 0.3, low = 4.2, high = 5.8 }, 5.0]

[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = { dist = "lognormal", median = 15.0, sigma_log = 0.2 }
kd = { dist = "uniform", low = 0.5, high = 2.0 }

[initial]
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }

[correlation]
keys = ["plant.inertia.x", "plant.inertia.y", "control.K", "control.kd", "initial.omega_rel.z"]
matrix = [[1.0, 0.5, -0.3, 0.0, 0.2],
          [0.5, 1.0, 0.0, 0.3, 0.0],
          [-0.3, 0.0, 1.0, -0.4, 0.0],
          [0.0, 0.3, -0.4, 1.0, 0.5],
          [0.2, 0.0, 0.0, 0.5, 1.0]]
)";

double Phi(double x) {
  return boost::math::cdf(boost::math::normal(), x);
}
double Phi_inverse(double p) {
  return boost::math::quantile(boost::math::normal(), p);
}

// The declared CDF, written here apart from the engine's quantile functions.
double cdf(const Distribution& d, double x) {
  switch (d.kind) {
    case Distribution::Kind::uniform:
      return std::clamp((x - d.low) / (d.high - d.low), 0.0, 1.0);
    case Distribution::Kind::normal: {
      const double a = std::isinf(d.low) ? 0.0 : Phi((d.low - d.mean) / d.sigma);
      const double b = std::isinf(d.high) ? 1.0 : Phi((d.high - d.mean) / d.sigma);
      return std::clamp((Phi((x - d.mean) / d.sigma) - a) / (b - a), 0.0, 1.0);
    }
    case Distribution::Kind::lognormal:
      return Phi(std::log(x / d.median) / d.sigma_log);
    default:
      FAIL("no CDF for this kind");
      return 0.0;
  }
}

// One-sample KS p-value (asymptotic, Stephens' small-sample correction).
double ks_one_sample_p(std::vector<double> x, const Distribution& d) {
  std::sort(x.begin(), x.end());
  const double n = static_cast<double>(x.size());
  double D = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double F = cdf(d, x[i]);
    D = std::max({D, F - static_cast<double>(i) / n, static_cast<double>(i + 1) / n - F});
  }
  const double sn = std::sqrt(n);
  return stats::kolmogorov_q((sn + 0.12 + 0.11 / sn) * D);
}

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const auto n = static_cast<double>(a.size());
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) ma += a[i] / n, mb += b[i] / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

// Whether r of n pairs is inside the 99.9 % Fisher interval of ρ.
void check_correlation(double r, double rho, std::size_t n) {
  const double half = kZ999 / std::sqrt(static_cast<double>(n) - 3.0);
  INFO("r = " << r << ", declared " << rho << ", |atanh r - atanh rho| = "
              << std::abs(std::atanh(r) - std::atanh(rho)) << " vs " << half);
  CHECK(std::abs(std::atanh(r) - std::atanh(rho)) <= half);
}

struct Column {
  const char* name;
  const Distribution* d;
  std::vector<double> x;
};

// The drawn values of the five group keys and of omega_rel.x (outside the group).
std::vector<Column> columns(const StudyConfig& cfg) {
  return {{"plant.inertia.x", &cfg.inertia.comp[0], {}},
          {"plant.inertia.y", &cfg.inertia.comp[1], {}},
          {"control.K", &*cfg.K, {}},
          {"control.kd", &cfg.kd, {}},
          {"initial.omega_rel.z", &cfg.omega_rel.comp[2], {}},
          {"initial.omega_rel.x", &cfg.omega_rel.comp[0], {}}};
}

void add(std::vector<Column>& c, const RunRecord& rec) {
  c[0].x.push_back(rec.inertia[0]);
  c[1].x.push_back(rec.inertia[4]);
  c[2].x.push_back(rec.K);
  c[3].x.push_back(rec.kd);
  c[4].x.push_back(rec.omega_rel0[2]);
  c[5].x.push_back(rec.omega_rel0[0]);
}

std::vector<double> scores(const Column& c) {
  std::vector<double> z;
  for (double x : c.x) z.push_back(Phi_inverse(std::clamp(cdf(*c.d, x), 1e-300, 1.0 - 1e-16)));
  return z;
}

double two_sample_p(const std::vector<double>& a, const std::vector<double>& b) {
  return stats::ks_two_sample(a, b).p_value;
}

}  // namespace

TEST_CASE("correlated draws have the declared correlation and keep their marginals",
          "[correlation][statistical]") {
  const StudyConfig cfg = parse_study_config(kStudy, "copula.toml");
  std::vector<Column> c = columns(cfg);
  for (std::uint64_t i = 0; i < kDraws; ++i) {
    RunRecord rec;
    draw_sample(cfg, i, &rec);
    add(c, rec);
  }
  for (const Column& col : c) {
    INFO(col.name);
    CHECK(ks_one_sample_p(col.x, *col.d) > 0.001);
  }
  const std::vector<std::vector<double>>& C = cfg.correlation->matrix;
  std::vector<std::vector<double>> z;
  for (const Column& col : c) z.push_back(scores(col));
  for (std::size_t a = 0; a < 5; ++a)
    for (std::size_t b = a + 1; b < 5; ++b) {
      INFO(c[a].name << " with " << c[b].name);
      check_correlation(pearson(z[a], z[b]), C[a][b], kDraws);
    }
  // A key outside the group stays independent of it.
  check_correlation(pearson(z[5], z[2]), 0.0, kDraws);
}

TEST_CASE("correlated draws are a pure function of (seed, sample, key)", "[correlation]") {
  const StudyConfig cfg = parse_study_config(kStudy, "copula.toml");
  RunRecord a, b, c;
  draw_sample(cfg, 7, &a);
  draw_sample(cfg, 3, &c);
  draw_sample(cfg, 7, &b);
  CHECK(std::memcmp(a.inertia, b.inertia, sizeof a.inertia) == 0);
  CHECK(a.K == b.K);
  CHECK(a.kd == b.kd);
  CHECK(std::memcmp(a.omega_rel0, b.omega_rel0, sizeof a.omega_rel0) == 0);
  CHECK(a.K != c.K);
  // The group's normals are the sample's stream Stream::correlation: z = L g.
  const CorrelationGroup g = correlation_group(cfg);
  Rng rng = make_rng(cfg.seed, 7, Stream::correlation);
  Eigen::VectorXd u(5);
  for (int k = 0; k < 5; ++k) u[k] = rng.normal();
  const Eigen::VectorXd zz = g.L * u;
  CHECK(a.K == from_standard_normal(*cfg.K, zz[2]));
  CHECK(a.kd == from_standard_normal(cfg.kd, zz[3]));
  Eigen::MatrixXd C(5, 5);
  for (int r = 0; r < 5; ++r)
    for (int k = 0; k < 5; ++k) C(r, k) = cfg.correlation->matrix[r][k];
  CHECK((g.L * g.L.transpose() - C).norm() < 1e-12);  // L Lᵀ = C
}

TEST_CASE("redrawing until physical conditions the copula on physical moments",
          "[correlation][statistical]") {
  // The moments' box admits unphysical vectors (x + y < z); x is tied to z and to K.
  const std::string text = R"(
[study]
seed = 99
[plant]
inertia = [{ dist = "uniform", low = 1.0, high = 5.0 }, 4.0,
           { dist = "normal", mean = 6.0, sigma = 0.8 }]
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = { dist = "uniform", low = 10.0, high = 20.0 }
[correlation]
keys = ["plant.inertia.x", "plant.inertia.z", "control.K"]
matrix = [[1.0, 0.5, -0.7], [0.5, 1.0, 0.0], [-0.7, 0.0, 1.0]]
)";
  const StudyConfig cfg = parse_study_config(text, "redraw.toml");
  std::vector<double> x, K;
  for (std::uint64_t i = 0; i < kDraws; ++i) {
    RunRecord rec;
    draw_sample(cfg, i, &rec);
    const Vec3 p(rec.inertia[0], rec.inertia[4], rec.inertia[8]);
    REQUIRE(physical_principal_moments(p));
    x.push_back(p[0]);
    K.push_back(rec.K);
  }
  // The reference: the copula drawn from another stream by rejection of unphysical moments.
  const Eigen::MatrixXd L =
      Eigen::MatrixXd(Eigen::Map<const Eigen::Matrix3d>(
                          std::vector<double>{1, 0.5, -0.7, 0.5, 1, 0, -0.7, 0, 1}.data())
                          .llt()
                          .matrixL());
  std::vector<double> rx, rK;
  std::size_t rejected = 0;
  Rng rng(12345, 0, 999);
  while (rx.size() < kDraws) {
    const Eigen::Vector3d g(rng.normal(), rng.normal(), rng.normal());
    const Eigen::Vector3d z = L * g;
    const Vec3 p(from_standard_normal(cfg.inertia.comp[0], z[0]), 4.0,
                 from_standard_normal(cfg.inertia.comp[2], z[1]));
    if (!physical_principal_moments(p)) {
      ++rejected;
      continue;
    }
    rx.push_back(p[0]);
    rK.push_back(from_standard_normal(*cfg.K, z[2]));
  }
  CHECK(rejected > kDraws / 20);  // the conditioning is not vacuous
  CHECK(two_sample_p(x, rx) > 0.001);
  CHECK(two_sample_p(K, rK) > 0.001);
  // P_u(physical) of the image (study/normal_image.hpp) draws the correlated point: it agrees
  // with the reference's acceptance rate (two binomial estimates, 99.9 % of their difference).
  double cov = 0.0;
  constexpr std::uint64_t m = 100000;
  const double q = physical_fraction(cfg, 5, m, &cov);
  const double n_ref = static_cast<double>(kDraws + rejected);
  const double q_ref = static_cast<double>(kDraws) / n_ref;
  INFO("P(physical) " << q << " vs reference " << q_ref);
  CHECK(std::abs(q - q_ref) <=
        kZ999 * std::sqrt(q_ref * (1.0 - q_ref) * (1.0 / static_cast<double>(m) + 1.0 / n_ref)));
}

TEST_CASE("the standard-normal image maps u through the same copula",
          "[correlation][normal_image][statistical]") {
  const StudyConfig cfg = parse_study_config(kStudy, "copula.toml");
  const NormalImage im = normal_image(cfg);
  REQUIRE(im.correlated.size() == 5);
  std::vector<Column> img = columns(cfg), drawn = columns(cfg);
  Rng rng(777, 0, 998);
  constexpr std::uint64_t n = 5000;
  for (std::uint64_t i = 0; i < n; ++i) {
    Eigen::VectorXd u(im.dimension());
    for (Eigen::Index k = 0; k < u.size(); ++k) u[k] = rng.normal();
    RunRecord a, b;
    input_at_point(cfg, im, u, 0, &a);
    draw_sample(cfg, i, &b);
    add(img, a);
    add(drawn, b);
  }
  CHECK(two_sample_p(img[2].x, drawn[2].x) > 0.001);  // control.K
  CHECK(two_sample_p(img[3].x, drawn[3].x) > 0.001);  // control.kd
  const auto& C = cfg.correlation->matrix;
  check_correlation(pearson(scores(img[0]), scores(img[1])), C[0][1], n);
  check_correlation(pearson(scores(img[2]), scores(img[3])), C[2][3], n);
  check_correlation(pearson(scores(img[3]), scores(img[4])), C[3][4], n);
  // The image's point and its correlated coordinates: z_c = L u_c exactly.
  Eigen::VectorXd u = Eigen::VectorXd::Zero(im.dimension());
  u[im.correlated[0]] = 1.0;
  const Eigen::VectorXd z = correlated(im, u);
  for (std::size_t k = 0; k < 5; ++k)
    CHECK(z[im.correlated[k]] == Approx(im.L(static_cast<Eigen::Index>(k), 0)));
}
