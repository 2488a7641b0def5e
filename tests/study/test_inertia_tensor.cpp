// The whole inertia tensor (`plant.inertia_products`, docs/MODEL.md#inertia-tensor): the tensor
// a sample builds, the redraw until physical against an independent test of physical tensors,
// the streams (adding the key changes no other draw), the refusals, and the physics: a body
// whose tensor has products is the same body as the diagonal one seen in a rotated frame, so
// its closed-loop run is the rotated run of the principal-axes plant.
//
// Statistics: one two-sample Kolmogorov-Smirnov test at α = 0.001 (the sampler's accepted
// products against an independent rejection sampler's); its seeds are fixed, so the test is
// deterministic and its false-alarm probability over the choice of seeds is 0.001.
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "dynamics/state.hpp"
#include "io/config_reader.hpp"
#include "io/validate.hpp"
#include "model/config.hpp"
#include "model/so3.hpp"
#include "run/run.hpp"
#include "sampling/distributions.hpp"
#include "sampling/rng.hpp"
#include "study/sample.hpp"
#include "support/scratch.hpp"

using namespace basin;

namespace {

std::string study(const std::string& plant, const std::string& extra = "") {
  return R"(
[study]
name = "tensor"
samples = 10
seed = 4242

[plant]
model = "rigid"
)" + plant +
         R"(

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = 13.0
kd = 3.0

[initial]
attitude = { dist = "ball", max_angle_deg = 60 }
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.05 }

[integrator]
method = "rkf78"
rtol = 1e-10
atol = 1e-12
t_final = 200.0
)" + extra;
}

StudyConfig parse(const std::string& text) {
  return parse_study_config(text, "tensor.toml");
}

Mat3 record_inertia(const RunRecord& r) {
  Mat3 t;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t(i, j) = r.inertia[static_cast<std::size_t>(3 * i + j)];
  return t;
}

// Physical, tested without eigenvalues: Θ positive definite and J = ½ tr(Θ) I − Θ, the second
// moment of mass, positive semidefinite (all its principal minors >= 0).
bool physical_by_minors(const Mat3& t) {
  if (t.llt().info() != Eigen::Success) return false;
  const Mat3 J = 0.5 * t.trace() * Mat3::Identity() - t;
  const double tol = 1e-12 * t.trace();
  for (int i = 0; i < 3; ++i)
    if (J(i, i) < -tol) return false;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if (J(i, i) * J(j, j) - J(i, j) * J(i, j) < -tol * tol) return false;
  return J.determinant() >= -tol * tol * tol;
}

double ks(std::vector<double> a, std::vector<double> b) {
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  std::size_t i = 0, j = 0;
  double d = 0.0;
  while (i < a.size() && j < b.size()) {
    if (a[i] <= b[j])
      ++i;
    else
      ++j;
    d = std::max(d, std::abs(static_cast<double>(i) / static_cast<double>(a.size()) -
                             static_cast<double>(j) / static_cast<double>(b.size())));
  }
  return d;
}

}  // namespace

TEST_CASE("literal products give the tensor, stored whole, and the nominal design has them") {
  const StudyConfig cfg =
      parse(study("inertia = [4.0, 5.0, 6.0]\ninertia_products = [0.25, -0.5, 0.125]"));
  Mat3 expected;
  expected << 4.0, 0.125, -0.5, 0.125, 5.0, 0.25, -0.5, 0.25, 6.0;
  for (std::uint64_t i = 0; i < 5; ++i) {
    RunRecord rec;
    const RunInput in = draw_sample(cfg, i, &rec);
    CHECK(in.plant.inertia == expected);
    CHECK(in.control.model_inertia == expected);  // the exact model
    CHECK(record_inertia(rec) == expected);
  }
  CHECK(nominal_input(cfg).plant.inertia == expected);
  StudyConfig nominal_model = cfg;
  nominal_model.model_inertia.kind = ModelInertiaSpec::Kind::nominal;
  CHECK(draw_sample(nominal_model, 3, nullptr).control.model_inertia == expected);
}

TEST_CASE("products change no other draw, and zero products change nothing") {
  const std::string moments =
      "inertia = [{ dist = \"uniform\", low = 2.0, high = 6.0 }, 5.0, "
      "{ dist = \"normal\", mean = 6.0, sigma = 1.5 }]\n";
  const StudyConfig plain = parse(study(moments));
  const StudyConfig zero = parse(study(moments + "inertia_products = [0.0, 0.0, 0.0]"));
  const StudyConfig drawn =
      parse(study(moments + "inertia_products = { dist = \"normal\", mean = 0.0, sigma = 0.05 }"));
  for (std::uint64_t i = 0; i < 200; ++i) {
    RunRecord a, b, c;
    const RunInput x = draw_sample(plain, i, &a);
    const RunInput y = draw_sample(zero, i, &b);
    const RunInput z = draw_sample(drawn, i, &c);
    REQUIRE(x.plant.inertia == y.plant.inertia);
    REQUIRE(x.x0 == y.x0);
    // Another key's draws are the same with dispersed products: the attitude, the rates.
    REQUIRE(x.x0 == z.x0);
    REQUIRE(x.control.lambda == z.control.lambda);
    REQUIRE(z.plant.inertia != x.plant.inertia);
    REQUIRE(z.plant.inertia == z.plant.inertia.transpose());
  }
}

TEST_CASE("the redraw keeps physical tensors only, with the conditioned law") {
  // Products wide enough that a good share of the box is no rigid body.
  const std::string plant =
      "inertia = [{ dist = \"uniform\", low = 3.0, high = 5.0 }, 5.0, 6.0]\n"
      "inertia_products = [{ dist = \"normal\", mean = 0.0, sigma = 1.2 }, "
      "{ dist = \"normal\", mean = 0.5, sigma = 1.0 }, 0.3]";
  const StudyConfig cfg = parse(study(plant));
  REQUIRE(validate(cfg).empty());
  std::vector<double> engine_xz, reference_xz;
  for (std::uint64_t i = 0; i < 4000; ++i) {
    const Mat3 t = draw_sample(cfg, i, nullptr).plant.inertia;
    REQUIRE(physical_by_minors(t));
    REQUIRE(physical_inertia_tensor(t));
    engine_xz.push_back(t(0, 2));
  }
  // An independent rejection sampler of the same marginals, conditioned by the minors' test.
  Rng rng(99, 0, 1);
  std::size_t rejected = 0;
  while (reference_xz.size() < 4000) {
    Mat3 t;
    const double xx = 3.0 + 2.0 * rng.uniform01();
    const double yz = 1.2 * rng.normal(), xz = 0.5 + 1.0 * rng.normal();
    t << xx, 0.3, xz, 0.3, 5.0, yz, xz, yz, 6.0;
    if (physical_by_minors(t))
      reference_xz.push_back(xz);
    else
      ++rejected;
  }
  CHECK(rejected > 400);  // the conditioning is not vacuous
  // KS at α = 0.001, n = m = 4000: critical value 1.95 sqrt(2/4000) = 0.0436.
  CHECK(ks(engine_xz, reference_xz) < 0.0436);
}

TEST_CASE("tensors that are no rigid body are refused before any work") {
  using Catch::Matchers::Contains;
  const auto config = [](const std::string& products) {
    return study("inertia = [4.0, 5.0, 6.0]\ninertia_products = " + products);
  };
  // Not positive definite: Θxy² = 21.16 > Θxx Θyy = 20.
  CHECK_THROWS_WITH(parse(config("[0.0, 0.0, 4.6]")),
                    Contains("plant.inertia_products") && Contains("principal moments"));
  // Positive definite, but its principal moments 0.964, 8.036, 6 break the triangle inequality
  // (J = ½ tr Θ I − Θ has J_xx J_yy = 8.75 < Θxy² = 12.25).
  CHECK_THROWS_WITH(parse(config("[0.0, 0.0, 3.5]")), Contains("no rigid body has"));
  CHECK_NOTHROW(parse(config("[0.0, 0.0, 2.9]")));  // 8.75 > 8.41: physical
  CHECK_THROWS_WITH(parse(config("{ dist = \"normal\", mean = 30.0, sigma = 0.1 }")),
                    Contains("almost never make a physical tensor"));
  // Products of a few per cent of the moments: physical everywhere.
  CHECK_NOTHROW(parse(config("{ dist = \"normal\", mean = 0.0, sigma = 0.1 }")));
}

TEST_CASE("a plant with products is the principal-axes plant in a rotated frame") {
  // Θ = R D Rᵀ: in the frame turned by Rᵀ the same body has the diagonal D, the target is
  // Rᵀ n, Rᵀ m and the state Rᵀ x. The law and the gravity gradient are written with vectors
  // and Θ only, so the two runs are one motion: the same outcome and settling time, and final
  // states that differ by R to the integrator's tolerance.
  const Vec3 D(4.0, 5.0, 6.0);
  const Mat3 R = axis_angle(Vec3(1.0, 2.0, -0.5).normalized(), 0.6);
  Mat3 T = R * D.asDiagonal() * R.transpose();
  T = (0.5 * (T + T.transpose())).eval();
  const std::string plant = fmt::format(
      "inertia = [{:.17g}, {:.17g}, {:.17g}]\ninertia_products = [{:.17g}, {:.17g}, {:.17g}]",
      T(0, 0), T(1, 1), T(2, 2), T(1, 2), T(0, 2), T(0, 1));
  const StudyConfig cfg = parse(study(plant));
  for (std::uint64_t i = 0; i < 6; ++i) {
    RunInput a = draw_sample(cfg, i, nullptr);
    a.convergence.stop_on_certificate = a.convergence.stop_on_dwell = false;  // to the horizon
    REQUIRE((a.plant.inertia - T).norm() < 1e-15 * T.norm());
    RunInput b = a;
    b.plant.inertia = D.asDiagonal();
    b.control.model_inertia = D.asDiagonal();
    b.control.n = R.transpose() * a.control.n;
    b.control.m = R.transpose() * a.control.m;
    b.x0 =
        make_state(R.transpose() * Vec3(omega_rel_of(a.x0)), R.transpose() * Vec3(alpha_of(a.x0)),
                   R.transpose() * Vec3(beta_of(a.x0)), Vec3::Zero(), 0.0);
    const RunResult ra = integrate_run(a), rb = integrate_run(b);
    CHECK(ra.outcome == rb.outcome);
    REQUIRE(ra.outcome == Outcome::converged);
    CHECK(ra.t_settle == Approx(rb.t_settle).margin(1e-6));
    CHECK((R.transpose() * Vec3(alpha_of(ra.x_final)) - Vec3(alpha_of(rb.x_final))).norm() < 1e-7);
    CHECK((R.transpose() * Vec3(omega_rel_of(ra.x_final)) - Vec3(omega_rel_of(rb.x_final))).norm() <
          1e-9);
    CHECK(ra.V0 == Approx(rb.V0).epsilon(1e-12));
  }
}

TEST_CASE("a case table fixes products, and a row whose tensor is no rigid body is refused") {
  using Catch::Matchers::Contains;
  const test::Scratch dir("basin_tensor_cases");
  // Ten rows (the study's samples): Θxx = 4 + 0.1 i, Θxy = 0.05 i − 0.2, and row `bad` with
  // Θxy = 4.6, which with Θyy = 5 is not positive definite.
  const auto with_table = [&](int bad) {
    std::ofstream table(dir.file("cases.csv"));
    table << "plant.inertia.x,plant.inertia_products.z\n";
    for (int i = 0; i < 10; ++i)
      table << fmt::format("{},{}\n", 4.0 + 0.1 * i, i == bad ? 4.6 : 0.05 * i - 0.2);
    table.close();
    std::ofstream(dir.file("study.toml"))
        << study("inertia_products = [0.0, 0.0, { dist = \"uniform\", low = -0.1, high = 0.1 }]",
                 "[cases]\nfile = \"cases.csv\"\n");
    return read_study_config(dir.file("study.toml"));
  };
  const StudyConfig cfg = with_table(-1);
  for (std::uint64_t i = 0; i < 10; ++i) {
    RunRecord rec;
    (void)draw_sample(cfg, i, &rec);
    const Mat3 t = record_inertia(rec);
    CHECK(t(0, 0) == 4.0 + 0.1 * static_cast<double>(i));
    CHECK(t(0, 1) == 0.05 * static_cast<double>(i) - 0.2);
    CHECK(t(1, 0) == t(0, 1));
    CHECK(t(1, 2) == 0.0);
  }
  // The other elements are the study's literals, so the row fixes the whole tensor.
  CHECK_THROWS_WITH(with_table(7),
                    Contains("row 7: the inertia tensor") && Contains("no rigid body"));
}

TEST_CASE("unknown products move law (1.4)'s rest point by the linear offset") {
  // With the model D = diag(A, B, C) in law (1.4) (docs/MODEL.md), n = e3, m = e2 and
  // ω0 = 1, the torque left at the target by the products is τ = (−4Θyz, 3Θxz, Θxy) (gravity
  // gradient 3 n×Θn, gyroscopic −m×Θm; the law's Θ̂ terms vanish there). Linearised about the
  // target, the loop's stiffness for a body rotation φ is diag(3B − C + λ, 3A, λ − A), so the
  // run rests at φ = τ / k, with err_n = |(φx, φy)| and err_m = |(φx, φz)|. The products are
  // small, so the offset is first order: its relative error is of the order of the products
  // over the moments (the products also perturb k), 0.65 % at these and 0.065 % at a tenth of
  // them: the runs must match it to 0.1 % at a tenth.
  const Vec3 products(0.002, -0.003, 0.004);  // Θyz, Θxz, Θxy
  const std::string plant =
      fmt::format("inertia = [4.0, 5.0, 6.0]\ninertia_products = [{}, {}, {}]", products[0],
                  products[1], products[2]);
  StudyConfig cfg = parse(study(plant));
  cfg.model_inertia.kind = ModelInertiaSpec::Kind::given;  // the law's model is diag(A, B, C)
  cfg.model_inertia.principal = VectorParam::literal_of({4.0, 5.0, 6.0});
  const double A = 4.0, B = 5.0, C = 6.0, lambda = 13.0;
  const Vec3 k(3.0 * B - C + lambda, 3.0 * A, lambda - A);
  const Vec3 phi(-4.0 * products[0] / k[0], 3.0 * products[1] / k[1], products[2] / k[2]);
  const double err_n = std::hypot(phi[0], phi[1]), err_m = std::hypot(phi[0], phi[2]);
  for (std::uint64_t i = 0; i < 4; ++i) {
    RunInput in = draw_sample(cfg, i, nullptr);
    REQUIRE(in.control.model_inertia == Mat3(Vec3(A, B, C).asDiagonal()));
    in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
    const RunResult r = integrate_run(in);
    CHECK(r.err_n_final == Approx(err_n).epsilon(1e-3));
    CHECK(r.err_m_final == Approx(err_m).epsilon(1e-3));
  }
}

TEST_CASE("an inertia-scale sweep scales the whole tensor, the products with the moments") {
  const StudyConfig cfg =
      parse(study("inertia = [4.0, 5.0, 6.0]\ninertia_products = [0.25, -0.5, 0.125]",
                  "[sweep]\nparameter = \"plant.inertia_scale\"\nvalues = [1.0, 2.0]\n"));
  const Mat3 one = draw_sample(config_for_sweep(cfg, cfg.sweep, 0), 0, nullptr).plant.inertia;
  const Mat3 two = draw_sample(config_for_sweep(cfg, cfg.sweep, 1), 0, nullptr).plant.inertia;
  CHECK(two == 2.0 * one);
}
