// Relative equilibria of the closed loop (engine/dynamics/equilibria.hpp): the four classical
// equilibria of the reference case with their potentials and Morse indices, the Morse check on
// SO(3), a non-principal target, the bifurcation at low gain, the gyrostat and an inexact model.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "dynamics/equilibria.hpp"
#include "support/reference_case.hpp"

using namespace basin;

namespace {

using basin::test::reference_control;
using basin::test::reference_plant;

// |ω1'| at rest, evaluated directly with the closed loop (independent of the solver's residual).
double rest_residual(const ClosedLoop& loop, const Vec3& a, const Vec3& b,
                     const Vec3& H = Vec3::Zero()) {
  State dx{};
  loop(make_state(Vec3::Zero(), a, b, H), dx, 0.0);
  return Vec3(dx[0], dx[1], dx[2]).norm();
}

Vec3 rest_acceleration(const ClosedLoop& loop, const Vec3& a, const Vec3& b, const Vec3& H) {
  State dx{};
  loop(make_state(Vec3::Zero(), a, b, H), dx, 0.0);
  return Vec3(dx[0], dx[1], dx[2]);
}

void require_morse_inequalities(const EquilibriaReport& r) {
  INFO(r.morse_message);
  for (int k = 0; k < 4; ++k) REQUIRE(r.index_counts[static_cast<std::size_t>(k)] >= 1);
  REQUIRE(r.index_counts[0] - r.index_counts[1] + r.index_counts[2] - r.index_counts[3] == 0);
  int total = 0;
  for (int c : r.index_counts) total += c;
  REQUIRE(total == static_cast<int>(r.equilibria.size()));
  REQUIRE(r.morse_ok);
}

}  // namespace

TEST_CASE("reference case: exactly the four classical equilibria with U and Morse index",
          "[equilibria]") {
  const Plant plant = reference_plant();
  const Controller control = reference_control();
  const ClosedLoop loop(plant, control);
  const EquilibriaReport r = find_equilibria(plant, control);
  REQUIRE(r.exact_model);
  REQUIRE(r.equilibria.size() == 4);

  // 2U = 3(α−n)ᵀΘ(α−n) − (β−m)ᵀΘ(β−m) + λ|β−m|²: at (n,−m) 2U = −4B + 4λ = 32, at (−n,m)
  // 2U = 12C = 72, at (−n,−m) 2U = 72 + 32 = 104.
  struct Expected {
    Vec3 alpha, beta;
    double U;
    int index;
  };
  const Vec3 n = control.n, m = control.m;
  const Expected expected[4] = {
      {n, m, 0.0, 0}, {n, -m, 16.0, 1}, {-n, m, 36.0, 2}, {-n, -m, 52.0, 3}};
  for (int i = 0; i < 4; ++i) {
    const Equilibrium& e = r.equilibria[static_cast<std::size_t>(i)];
    const Expected& x = expected[i];
    INFO("equilibrium " << i);
    REQUIRE((e.alpha - x.alpha).norm() < 1e-8);
    REQUIRE((e.beta - x.beta).norm() < 1e-8);
    REQUIRE(std::abs(e.U - x.U) < 1e-9);
    REQUIRE(e.morse_index == x.index);
    REQUIRE(e.residual < 1e-10);
    REQUIRE(rest_residual(loop, e.alpha, e.beta) < 1e-10);
    REQUIRE(e.is_target == (i == 0));
    REQUIRE_FALSE(e.degenerate);
    // With full damping the number of unstable eigenvalues of the linearisation equals the
    // Morse index of the potential (Kelvin–Tait–Chetaev), so the two independent computations
    // must agree.
    REQUIRE(e.n_unstable == e.morse_index);
    REQUIRE(e.n_neutral == 0);
    REQUIRE(e.n_stable == 6 - e.n_unstable);
  }
  // At the target the Hessian of U is diagonal in the body axes: roll (about e1) 3B + λ − C = 22,
  // pitch (about m = e2) 3A = 12, yaw (about n = e3) λ − A = 9.
  const Vec3 h = r.equilibria[0].hessian_eigenvalues;
  REQUIRE(std::abs(h[0] - 9.0) < 1e-5);
  REQUIRE(std::abs(h[1] - 12.0) < 1e-5);
  REQUIRE(std::abs(h[2] - 22.0) < 1e-5);

  REQUIRE(r.index_counts == std::array<int, 4>{1, 1, 1, 1});
  require_morse_inequalities(r);
  REQUIRE(std::abs(r.c_star - 16.0) < 1e-9);
  REQUIRE(r.newton_converged > 0);
}

TEST_CASE("the search is deterministic and does not depend on the seed here", "[equilibria]") {
  const Plant plant = reference_plant();
  const Controller control = reference_control();
  EquilibriaOptions opt;
  opt.starts = 100;
  const EquilibriaReport a = find_equilibria(plant, control, opt);
  const EquilibriaReport b = find_equilibria(plant, control, opt);
  opt.seed = 77;
  const EquilibriaReport c = find_equilibria(plant, control, opt);
  REQUIRE(a.equilibria.size() == b.equilibria.size());
  REQUIRE(a.equilibria.size() == c.equilibria.size());
  for (std::size_t i = 0; i < a.equilibria.size(); ++i) {
    REQUIRE(a.equilibria[i].alpha == b.equilibria[i].alpha);
    REQUIRE(a.equilibria[i].beta == b.equilibria[i].beta);
    REQUIRE((a.equilibria[i].alpha - c.equilibria[i].alpha).norm() < 1e-8);
  }
}

TEST_CASE("non-principal target: every point is an equilibrium, the target is the minimum",
          "[equilibria]") {
  const Plant plant = reference_plant();
  Controller control = reference_control();
  // A generic rotation of the target pair, so that n and m are no longer principal axes.
  const Mat3 Q = rotation_exp(Vec3(0.3, -0.7, 1.1));
  control.n = Q * Vec3::UnitZ();
  control.m = Q * Vec3::UnitY();
  const ClosedLoop loop(plant, control);
  const EquilibriaReport r = find_equilibria(plant, control);
  REQUIRE(r.equilibria.size() >= 4);
  int targets = 0;
  for (const Equilibrium& e : r.equilibria) {
    REQUIRE(e.residual < 1e-10);
    REQUIRE(rest_residual(loop, e.alpha, e.beta) < 1e-10);
    REQUIRE(std::abs(e.alpha.norm() - 1.0) < 1e-12);
    REQUIRE(std::abs(e.beta.norm() - 1.0) < 1e-12);
    REQUIRE(std::abs(e.alpha.dot(e.beta)) < 1e-12);
    REQUIRE(e.n_unstable == e.morse_index);
    if (e.is_target) {
      ++targets;
      REQUIRE((e.alpha - control.n).norm() < 1e-10);
      REQUIRE((e.beta - control.m).norm() < 1e-10);
      REQUIRE(e.morse_index == 0);
      REQUIRE(std::abs(e.U) < 1e-12);
    }
  }
  REQUIRE(targets == 1);
  REQUIRE(r.equilibria.front().is_target);  // U ≥ 0 for K > max(A,B,C), with U = 0 only there
  require_morse_inequalities(r);
  REQUIRE(r.c_star > 0.0);
}

TEST_CASE("low gain K < max(A,B,C): extra equilibria appear, the Euler sum stays 0",
          "[equilibria]") {
  // For 4 < K < 6 (A < K < C) the target is still a local minimum, but U is not positive
  // definite and four more equilibria appear. With α = ±n and β = (−sin ψ, cos ψ, 0) (yaw
  // about n), u = 1 − cos ψ gives 2U = 2λu − 4u(2 − u) − 5u² (+ 72 for α = −n), i.e.
  // 2U = (2λ − 8)u − u²: a critical point at u = λ − A, cos ψ = 1 + A − λ, where
  // U = (λ − A)²/2. Measured: c = (2, 2, 2, 2). The new points at α = n are saddles (index 1),
  // and (n, −m) becomes a second local minimum. At K = 4 and K = 6 the pairs are born in
  // pitchfork bifurcations from the target and from (n, −m).
  const double K = 5.5;
  const Plant plant = reference_plant();
  const Controller control = reference_control(Law::full_state, K);
  const ClosedLoop loop(plant, control);
  const EquilibriaReport r = find_equilibria(plant, control);
  REQUIRE(r.equilibria.size() == 8);
  REQUIRE(r.index_counts == std::array<int, 4>{2, 2, 2, 2});
  require_morse_inequalities(r);

  const double c = 1.0 + 4.0 - K;  // cos ψ
  const double s = std::sqrt(1.0 - c * c);
  const double U_yaw = 0.5 * (K - 4.0) * (K - 4.0);
  for (double sign_alpha : {1.0, -1.0}) {
    for (double sign_x : {1.0, -1.0}) {
      const Vec3 a = sign_alpha * control.n;
      const Vec3 b(sign_x * s, c, 0.0);
      bool found = false;
      for (const Equilibrium& e : r.equilibria) {
        if ((e.alpha - a).norm() < 1e-8 && (e.beta - b).norm() < 1e-8) {
          found = true;
          REQUIRE(std::abs(e.U - (U_yaw + (sign_alpha < 0 ? 36.0 : 0.0))) < 1e-9);
          REQUIRE(e.morse_index == (sign_alpha > 0 ? 1 : 3));
        }
      }
      INFO("alpha sign " << sign_alpha << ", beta_x sign " << sign_x);
      REQUIRE(found);
    }
  }
  // The target is still the minimum of U and the equilibrium (n, −m) has index 0 too.
  REQUIRE(r.equilibria[0].is_target);
  REQUIRE(r.equilibria[0].morse_index == 0);
  REQUIRE(std::abs(r.c_star - 1.0) < 1e-9);  // U(n, −m) = 2λ − 2B = 1
  REQUIRE(rest_residual(loop, control.n, -control.m) < 1e-12);

  // Below K = A the target itself is a saddle: the yaw stiffness λ − A is negative, and the
  // linearisation has one unstable eigenvalue. (n, −m), at U = 2λ − 2B < 0, is the minimum.
  const Controller low = reference_control(Law::full_state, 3.0);
  const EquilibriaReport r3 = find_equilibria(plant, low);
  REQUIRE(r3.equilibria.size() == 4);
  require_morse_inequalities(r3);
  const Equilibrium* target = nullptr;
  for (const Equilibrium& e : r3.equilibria) {
    if (e.is_target) target = &e;
  }
  REQUIRE(target != nullptr);
  REQUIRE(target->morse_index == 1);
  REQUIRE(target->n_unstable == 1);
  REQUIRE(std::abs(target->hessian_eigenvalues[0] - (3.0 - 4.0)) < 1e-5);
  REQUIRE(std::abs(r3.equilibria[0].U - (2.0 * 3.0 - 10.0)) < 1e-9);
  REQUIRE((r3.equilibria[0].beta + control.m).norm() < 1e-8);
}

TEST_CASE("gyrostat: H does not move the equilibria, which equal the rigid ones with Θ*",
          "[equilibria]") {
  Plant gyro = reference_plant();  // inertia is Θ* here
  gyro.has_wheels = true;
  gyro.wheel_inertia = Vec3(0.1, 0.2, 0.3);
  const Controller gcontrol = reference_control(Law::gyrostat);
  const ClosedLoop gloop(gyro, gcontrol);

  // At ω1 = 0 the plant's −ω0 β×H and the law's +ω0 β×H cancel: ω1' does not depend on H.
  std::mt19937_64 gen(5);
  std::normal_distribution<double> normal;
  for (int i = 0; i < 20; ++i) {
    const Mat3 R = rotation_exp(Vec3(normal(gen), normal(gen), normal(gen)));
    const Vec3 H(normal(gen), normal(gen), normal(gen));
    const Vec3 a = R * gcontrol.n, b = R * gcontrol.m;
    const Vec3 d = rest_acceleration(gloop, a, b, H) - rest_acceleration(gloop, a, b, Vec3::Zero());
    REQUIRE(d.norm() < 1e-13);
  }

  const Plant rigid = reference_plant();  // Θ = Θ*
  const EquilibriaReport rg = find_equilibria(gyro, gcontrol);
  const EquilibriaReport rr = find_equilibria(rigid, reference_control(Law::full_state));
  REQUIRE(rg.exact_model);
  REQUIRE(rg.equilibria.size() == rr.equilibria.size());
  for (std::size_t i = 0; i < rr.equilibria.size(); ++i) {
    REQUIRE((rg.equilibria[i].alpha - rr.equilibria[i].alpha).norm() < 1e-9);
    REQUIRE((rg.equilibria[i].beta - rr.equilibria[i].beta).norm() < 1e-9);
    REQUIRE(std::abs(rg.equilibria[i].U - rr.equilibria[i].U) < 1e-9);
    REQUIRE(rg.equilibria[i].morse_index == rr.equilibria[i].morse_index);
    REQUIRE(rg.equilibria[i].is_target == rr.equilibria[i].is_target);
  }
  require_morse_inequalities(rg);

  // The rate_free law has the same torque balance at rest as full_state, so the same points.
  const EquilibriaReport rf = find_equilibria(rigid, reference_control(Law::rate_free));
  REQUIRE(rf.equilibria.size() == rr.equilibria.size());
  for (std::size_t i = 0; i < rr.equilibria.size(); ++i) {
    REQUIRE((rf.equilibria[i].alpha - rr.equilibria[i].alpha).norm() < 1e-9);
    REQUIRE((rf.equilibria[i].beta - rr.equilibria[i].beta).norm() < 1e-9);
    REQUIRE(rf.equilibria[i].morse_index == rr.equilibria[i].morse_index);
  }
}

TEST_CASE("inexact model (about 5% misaligned): the target moves to a nearby equilibrium",
          "[equilibria]") {
  const Plant plant = reference_plant();
  Controller control = reference_control();
  // The controller's model has its principal axes rotated by 0.2 rad about a generic axis:
  // ‖Θ̂ − Θ‖_F / ‖Θ‖_F ≈ 0.05.
  const Mat3 Q = rotation_exp(0.2 * Vec3(0.4, 0.6, -0.5).normalized());
  control.model_inertia = Q * plant.inertia * Q.transpose();
  const double rel = (control.model_inertia - plant.inertia).norm() / plant.inertia.norm();
  REQUIRE(rel > 0.045);
  REQUIRE(rel < 0.055);

  const ClosedLoop loop(plant, control);
  // The target is no longer an equilibrium: −3ω0² n×Θ̂n + ω0² m×Θ̂m ≠ 0 for a misaligned Θ̂.
  REQUIRE(rest_residual(loop, control.n, control.m) > 1e-2);

  const EquilibriaReport r = find_equilibria(plant, control);
  REQUIRE_FALSE(r.exact_model);
  REQUIRE(r.equilibria.size() == 4);
  int targets = 0;
  for (const Equilibrium& e : r.equilibria) {
    REQUIRE(rest_residual(loop, e.alpha, e.beta) < 1e-10);
    if (!e.is_target) continue;
    ++targets;
    // Nearby (a few degrees), not at the target, and still a stable minimum-like point.
    REQUIRE(e.target_distance > 1e-3);
    REQUIRE(e.target_distance < 0.15);
    REQUIRE(angle_between(e.alpha, control.n) < 0.15);
    REQUIRE(angle_between(e.beta, control.m) < 0.15);
    REQUIRE(e.morse_index == 0);
    REQUIRE(e.n_stable == 6);
  }
  REQUIRE(targets == 1);
  // Small model errors keep the structure of the exact case (structural stability), so the
  // counts are still one of each index.
  REQUIRE(r.index_counts == std::array<int, 4>{1, 1, 1, 1});
  require_morse_inequalities(r);
}
