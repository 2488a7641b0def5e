// Linearisation of the closed loop at relative equilibria (engine/dynamics/equilibria.hpp):
// the reference eigenvalues at the target, the kinematic block δθ' = −δω1, the stiffness block
// against the Hessian of U, instability at a saddle, and the undamped pitch mode of rate_free.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <complex>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "support/reference_case.hpp"

using namespace basin;

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;

using basin::test::reference_control;
using basin::test::reference_plant;

std::vector<std::complex<double>> eigenvalues_of(const Mat6& A) {
  const Eigen::EigenSolver<Mat6> es(A, false);
  std::vector<std::complex<double>> ev(6);
  for (int i = 0; i < 6; ++i) ev[static_cast<std::size_t>(i)] = es.eigenvalues()[i];
  std::sort(ev.begin(), ev.end(), [](const auto& a, const auto& b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return ev;
}

}  // namespace

TEST_CASE("full_state at the target: the six reference eigenvalues", "[linearisation]") {
  const ClosedLoop loop(reference_plant(), reference_control(Law::full_state));
  const Mat6 A = linearise(loop, Vec3::UnitZ(), Vec3::UnitY());
  const std::vector<std::complex<double>> ev = eigenvalues_of(A);
  const std::complex<double> expected[6] = {{-0.1383, -2.6113}, {-0.1383, 2.6113},
                                            {-0.1000, -1.5460}, {-0.1000, 1.5460},
                                            {-0.0700, -1.0962}, {-0.0700, 1.0962}};
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    INFO("eigenvalue " << i << ": " << ev[k]);
    REQUIRE(std::abs(ev[k].real() - expected[i].real()) < 1e-3);
    REQUIRE(std::abs(ev[k].imag() - expected[i].imag()) < 1e-3);
  }
  // The pitch mode decouples for a principal-axis target: B θ'' + kd θ' + 3A θ = 0, so
  // s = −kd/(2B) ± i sqrt(3A/B − (kd/2B)²) = −0.1 ± 1.545962 i, to the finite-difference accuracy.
  REQUIRE(std::abs(ev[2].real() + 0.1) < 1e-8);
  REQUIRE(std::abs(ev[3].imag() - std::sqrt(12.0 / 5.0 - 0.01)) < 1e-8);

  // find_equilibria reports the same eigenvalues for the target.
  const EquilibriaReport r = find_equilibria(loop.plant(), loop.controller());
  REQUIRE(r.equilibria[0].is_target);
  for (std::size_t k = 0; k < 6; ++k)
    REQUIRE(std::abs(r.equilibria[0].eigenvalues[k] - ev[k]) < 1e-9);
}

TEST_CASE("kinematic block is δθ' = −δω1 and the stiffness block is the Hessian of U",
          "[linearisation]") {
  const Plant plant = reference_plant();
  Controller control = reference_control(Law::full_state);
  const Mat3 Q = rotation_exp(Vec3(0.3, -0.7, 1.1));  // non-principal target
  control.n = Q * Vec3::UnitZ();
  control.m = Q * Vec3::UnitY();
  const ClosedLoop loop(plant, control);
  const EquilibriaReport r = find_equilibria(plant, control);
  REQUIRE(r.equilibria.size() >= 4);
  for (const Equilibrium& e : r.equilibria) {
    const Mat6 A = linearise(loop, e.alpha, e.beta);
    REQUIRE(A.topLeftCorner<3, 3>().cwiseAbs().maxCoeff() < 1e-9);
    REQUIRE((A.topRightCorner<3, 3>() + Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-9);
    // With δθ' = −δω1 and, at rest, J ω1' = ∇U (the gradient with respect to δθ), we get
    // J δθ'' = −∇U: S = J ∂ω1'/∂δθ is the Hessian of U at a critical point, symmetric, with the
    // eigenvalues that find_equilibria computed independently by second differences of U.
    const Mat3 S = plant.inertia * A.bottomLeftCorner<3, 3>();
    REQUIRE((S - S.transpose()).cwiseAbs().maxCoeff() < 1e-7);
    const Eigen::SelfAdjointEigenSolver<Mat3> es(0.5 * (S + S.transpose()), Eigen::EigenvaluesOnly);
    REQUIRE((es.eigenvalues() - e.hessian_eigenvalues).cwiseAbs().maxCoeff() < 1e-5);
  }
}

TEST_CASE("full_state at (n, -m): a saddle of U is unstable", "[linearisation]") {
  const ClosedLoop loop(reference_plant(), reference_control(Law::full_state));
  const std::vector<std::complex<double>> ev =
      eigenvalues_of(linearise(loop, Vec3::UnitZ(), -Vec3::UnitY()));
  REQUIRE(ev.back().real() > 0.1);
  // Exactly one: the Morse index of (n, −m) is 1.
  REQUIRE(ev[4].real() < 0.0);
}

TEST_CASE("rate_free at the target: the pitch libration is undamped at linear order",
          "[linearisation]") {
  // The law's damping kd β×(β×ω1) vanishes for ω1 ∥ β (V' = −kd|ω1×β|²), and with a
  // principal-axis target the linearised pitch motion (rotation about β = m) decouples from
  // roll and yaw: B θ'' + 3A θ = 0. So the linearisation has an undamped pair ±i sqrt(3A/B)
  // and four damped eigenvalues. Any decay of pitch is nonlinear (through the coupling that
  // LaSalle's principle needs), hence slow; the test asserts the neutral pair honestly.
  const ClosedLoop loop(reference_plant(), reference_control(Law::rate_free));
  const Mat6 A = linearise(loop, Vec3::UnitZ(), Vec3::UnitY());
  const Eigen::EigenSolver<Mat6> es(A, true);
  int neutral = 0, stable = 0;
  for (int i = 0; i < 6; ++i) {
    const std::complex<double> z = es.eigenvalues()[i];
    if (std::abs(z.real()) < 1e-8) {
      ++neutral;
      REQUIRE(std::abs(std::abs(z.imag()) - std::sqrt(12.0 / 5.0)) < 1e-8);
      // Its eigenvector is a rotation about β with ω1 ∥ β, which the law cannot see.
      const Eigen::Matrix<std::complex<double>, 6, 1> v = es.eigenvectors().col(i);
      const double along_beta = std::abs(v[4]);
      REQUIRE(std::abs(v[3]) < 1e-8 * along_beta);
      REQUIRE(std::abs(v[5]) < 1e-8 * along_beta);
    } else {
      REQUIRE(z.real() < -0.05);
      ++stable;
    }
  }
  REQUIRE(neutral == 2);
  REQUIRE(stable == 4);

  // find_equilibria classifies it the same way.
  const EquilibriaReport r = find_equilibria(loop.plant(), loop.controller());
  REQUIRE(r.equilibria[0].is_target);
  REQUIRE(r.equilibria[0].n_neutral == 2);
  REQUIRE(r.equilibria[0].n_stable == 4);
  REQUIRE(r.equilibria[0].n_unstable == 0);

  // With a non-principal target the pitch couples to roll and yaw, and every mode is damped
  // (measured: the slowest has Re ≈ −0.003).
  Controller tilted = reference_control(Law::rate_free);
  const Mat3 Q = rotation_exp(Vec3(0.3, -0.7, 1.1));
  tilted.n = Q * Vec3::UnitZ();
  tilted.m = Q * Vec3::UnitY();
  const ClosedLoop tloop(reference_plant(), tilted);
  const std::vector<std::complex<double>> ev = eigenvalues_of(linearise(tloop, tilted.n, tilted.m));
  REQUIRE(ev.back().real() < -1e-3);
}
