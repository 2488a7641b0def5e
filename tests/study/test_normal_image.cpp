// The standard-normal image of a study (study/normal_image.hpp,
// docs/STATISTICS.md#the-standard-normal-image): the marginal transforms against their
// quantile functions, the coordinates of a study, the refusals, and the image's inputs against
// draw_sample's in distribution (two-sample Kolmogorov-Smirnov at α = 0.001 per statistic,
// 8 statistics, 2 of them for a ball attitude: a false alarm with probability below 0.008 over
// the choice of seeds; the seeds are fixed, so the test is deterministic).
#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "io/config_reader.hpp"
#include "model/math.hpp"
#include "sampling/rng.hpp"
#include "study/normal_image.hpp"
#include "study/sample.hpp"

using namespace basin;

namespace {

const char* kStudy = R"(
[study]
name = "image"
samples = 10
seed = 77

[plant]
model = "rigid"
inertia = [{ dist = "normal", mean = 4.0, sigma = 1.0, low = 1.0, high = 8.0 },
           { dist = "uniform", low = 4.0, high = 6.0 },
           { dist = "normal", mean = 8.0, sigma = 1.5, low = 5.0, high = 12.0 }]
inertia_misalignment_deg = { dist = "normal", mean = 0.0, sigma = 2.0 }

[control]
law = "full_state"
K_rel = { dist = "uniform", low = 1.5, high = 3.0 }
kd = { dist = "lognormal", median = 1.0, sigma_log = 0.3 }

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }

[integrator]
t_final = 10.0
)";

StudyConfig study(const std::string& extra = "") {
  return parse_study_config(std::string(kStudy) + extra, "image.toml");
}

double Phi(double x) {
  return boost::math::cdf(boost::math::normal(), x);
}

// The two-sample Kolmogorov-Smirnov statistic.
double ks(std::vector<double> a, std::vector<double> b) {
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  double d = 0.0;
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const double x = std::min(a[i], b[j]);
    while (i < a.size() && a[i] <= x) ++i;
    while (j < b.size() && b[j] <= x) ++j;
    d = std::max(d, std::abs(static_cast<double>(i) / static_cast<double>(a.size()) -
                             static_cast<double>(j) / static_cast<double>(b.size())));
  }
  return d;
}

}  // namespace

TEST_CASE("from_standard_normal is the marginal's quantile of Phi(u)", "[normal_image]") {
  Distribution u;
  u.kind = Distribution::Kind::uniform;
  u.low = 2.0;
  u.high = 5.0;
  CHECK(from_standard_normal(u, 0.0) == Approx(3.5));
  CHECK(from_standard_normal(u, 1.0) == Approx(2.0 + 3.0 * Phi(1.0)));
  Distribution n;
  n.kind = Distribution::Kind::normal;
  n.mean = 1.0;
  n.sigma = 2.0;
  CHECK(from_standard_normal(n, 1.7) == 1.0 + 2.0 * 1.7);  // untruncated: exact
  n.low = 0.0;
  n.high = 3.0;
  for (double x : {-8.0, -2.0, -0.3, 0.0, 0.4, 2.5, 8.0}) {
    const double v = from_standard_normal(n, x);
    CHECK(v >= 0.0);
    CHECK(v <= 3.0);
    // The truncated CDF at v is Φ(x).
    const double F = (Phi((v - 1.0) / 2.0) - Phi(-0.5)) / (Phi(1.0) - Phi(-0.5));
    CHECK(F == Approx(Phi(x)).margin(1e-12));
  }
  // An upper tail keeps its precision: truncation far below, u deep in the upper tail.
  n.low = -1.0;
  n.high = kInf;
  n.mean = 0.0;
  n.sigma = 1.0;
  // Φ(v) − Φ(−1) = Φ(u)(1 − Φ(−1)), i.e. Q(v) = Q(u)·Φ(1): exact in the upper tail.
  const double q = boost::math::cdf(boost::math::complement(boost::math::normal(), 7.0));
  CHECK(from_standard_normal(n, 7.0) ==
        Approx(boost::math::quantile(boost::math::complement(boost::math::normal(), q * Phi(1.0))))
            .epsilon(1e-6));
  CHECK(from_standard_normal(n, -9.0) == Approx(-1.0).margin(1e-9));
  Distribution l;
  l.kind = Distribution::Kind::lognormal;
  l.median = 2.0;
  l.sigma_log = 0.5;
  CHECK(from_standard_normal(l, 1.2) == Approx(2.0 * std::exp(0.6)));
  Distribution c;
  c.kind = Distribution::Kind::choice;
  c.values = {1.0, 2.0};
  CHECK_THROWS_AS(from_standard_normal(c, 0.0), std::invalid_argument);
}

TEST_CASE("a study's coordinates are its dispersed keys in draw order", "[normal_image]") {
  const NormalImage im = normal_image(study());
  const std::vector<std::string> expected = {
      "plant.inertia.x",     "plant.inertia.y",
      "plant.inertia.z",     "plant.inertia_misalignment_deg",
      "control.K_rel",       "control.kd",
      "initial.attitude.q0", "initial.attitude.q1",
      "initial.attitude.q2", "initial.attitude.q3",
      "initial.omega_rel.x", "initial.omega_rel.y",
      "initial.omega_rel.z"};
  CHECK(im.names == expected);
  CHECK(im.dimension() == 13);
  std::string text = kStudy;
  text.replace(text.find("\"uniform\"\n"), 10, "{ dist = \"ball\", max_angle_deg = 30 }\n");
  const NormalImage ball = normal_image(parse_study_config(text, "ball.toml"));
  CHECK(ball.names[6] == "initial.attitude.axis0");
  CHECK(ball.names[9] == "initial.attitude.angle");
}

TEST_CASE("what the image cannot map is refused, naming the key", "[normal_image]") {
  auto refused = [](const std::string& text, const std::string& key) {
    const StudyConfig cfg = parse_study_config(text, "refused.toml");
    try {
      (void)normal_image(cfg);
      FAIL("not refused");
    } catch (const ConfigError& e) {
      CHECK_THAT(e.what(), Catch::Contains(key));
    }
  };
  std::string choice = kStudy;
  choice.replace(choice.find("kd = {"),
                 choice.find('\n', choice.find("kd = {")) - choice.find("kd = {"),
                 "kd = { dist = \"choice\", values = [1.0, 2.0] }");
  refused(choice, "control.kd");
  refused(std::string(kStudy) +
              "\n[actuator]\ntorque_max = { dist = \"uniform\", low = 1.0, high = 2.0 }\n",
          "actuator.torque_max");
  refused(std::string(kStudy) + "\n[sweep]\nparameter = \"orbit.omega0\"\nvalues = [1.0, 2.0]\n",
          "[sweep]");
}

TEST_CASE("the image's inputs have draw_sample's distribution", "[normal_image]") {
  const StudyConfig cfg = study();
  const NormalImage im = normal_image(cfg);
  const int d = im.dimension();
  std::vector<double> a[6], b[6];
  auto add = [](std::vector<double>* to, const RunRecord& r) {
    to[0].push_back(r.inertia[0] + r.inertia[4] + r.inertia[8]);  // the trace: the moments' sum
    to[1].push_back(r.inertia[8]);
    to[2].push_back(r.K);
    to[3].push_back(r.kd);
    to[4].push_back(r.alpha0[2]);  // n · R n: uniform on [-1, 1] under Haar
    to[5].push_back(r.omega_rel0[1]);
  };
  for (std::uint64_t i = 0; i < 4000; ++i) {
    RunRecord r;
    (void)draw_sample(cfg, i, &r);
    add(a, r);
  }
  std::uint64_t kept = 0;
  for (std::uint64_t i = 0; kept < 4000; ++i) {
    Rng rng(12345, i, 999);
    Eigen::VectorXd u(d);
    for (int k = 0; k < d; ++k) u[k] = rng.normal();
    if (!physical_at_point(cfg, im, u)) continue;  // the study's moments are conditioned
    RunRecord r;
    (void)input_at_point(cfg, im, u, 0, &r);
    add(b, r);
    ++kept;
  }
  const double critical = 1.95 * std::sqrt(2.0 / 4000.0);  // α = 0.001
  for (int s = 0; s < 6; ++s) {
    INFO("statistic " << s);
    CHECK(ks(a[s], b[s]) < critical);
  }
}

TEST_CASE("a ball attitude's image has the ball sampler's distribution", "[normal_image]") {
  // Two statistics of the initial attitude R (α0 = R n, β0 = R m, target n = e3, m = e2): the
  // cosines α0·n and β0·m, by two-sample Kolmogorov-Smirnov at α = 0.001 each.
  std::string text = kStudy;
  text.replace(text.find("\"uniform\"\n"), 10, "{ dist = \"ball\", max_angle_deg = 40 }\n");
  const StudyConfig cfg = parse_study_config(text, "ball.toml");
  const NormalImage im = normal_image(cfg);
  std::vector<double> a[2], b[2];
  for (std::uint64_t i = 0; i < 4000; ++i) {
    RunRecord r;
    (void)draw_sample(cfg, i, &r);
    a[0].push_back(r.alpha0[2]);
    a[1].push_back(r.beta0[1]);
  }
  for (std::uint64_t i = 0; b[0].size() < 4000; ++i) {
    Rng rng(4321, i, 997);
    Eigen::VectorXd u(im.dimension());
    for (int k = 0; k < im.dimension(); ++k) u[k] = rng.normal();
    if (!physical_at_point(cfg, im, u)) continue;
    RunRecord r;
    (void)input_at_point(cfg, im, u, 0, &r);
    b[0].push_back(r.alpha0[2]);
    b[1].push_back(r.beta0[1]);
    CHECK(r.alpha0[2] >= std::cos(40.0 * kPi / 180.0) - 1e-12);  // inside the ball
  }
  const double critical = 1.95 * std::sqrt(2.0 / 4000.0);
  CHECK(ks(a[0], b[0]) < critical);
  CHECK(ks(a[1], b[1]) < critical);
}

TEST_CASE("physical_fraction is P_u(physical moments)", "[normal_image]") {
  const StudyConfig cfg = study();
  const NormalImage im = normal_image(cfg);
  double cov = 0.0;
  const double q = physical_fraction(cfg, 5, 200000, &cov);
  CHECK(q < 0.99);  // this study's box admits unphysical moments
  CHECK(cov > 0.0);
  std::uint64_t in = 0;
  const std::uint64_t n = 20000;
  for (std::uint64_t i = 0; i < n; ++i) {
    Rng rng(99, i, 998);
    Eigen::VectorXd u(im.dimension());
    for (int k = 0; k < im.dimension(); ++k) u[k] = rng.normal();
    in += physical_at_point(cfg, im, u) ? 1 : 0;
  }
  const double p = static_cast<double>(in) / static_cast<double>(n);
  CHECK(std::abs(p - q) <
        4.0 * std::sqrt(q * (1 - q) / static_cast<double>(n)));  // 4σ: false alarm < 1e-4
  // A box whose every vector is physical needs no draws.
  const StudyConfig fixed = parse_study_config("[plant]\ninertia = [4.0, 5.0, 6.0]\n", "f.toml");
  CHECK(physical_fraction(fixed, 5, 10, &cov) == 1.0);
  CHECK(cov == 0.0);
}
