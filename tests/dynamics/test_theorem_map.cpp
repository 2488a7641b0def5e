// The map of the seed's Theorem 1 for law (1.4) with a principal target (docs/THEOREM.md).
// n, m and l = n×m are principal axes with moments Θn, Θm, Θl; ω0 = 1, exact model. Then U has
// the four principal critical points (±n, ±m), whose potentials and Hessians (rotations about
// n, m, l) are closed forms, and under (1.19), K > 2·max(A, B, C):
//   (n, −m), (−n, −m) are never minima (the yaw stiffness 2Θm − Θl − K < 0),
//   (−n, m) is a local minimum if and only if Θl > 2Θn, whatever K is.
// The test checks (a) that find_equilibria's number of stable non-target equilibria equals
// [Θl > 2Θn] on a grid of principal configurations (so that no non-principal minimum is
// found there either), (b) the closed forms of U and of the Hessian eigenvalues at the four points,
// and (c) that the spurious equilibrium of studies/counterexample_principal.toml is (−n, m).
#include <algorithm>
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "study/sample.hpp"

using namespace basin;

namespace {

// A principal configuration: moments (1, B, C) on the body axes e1, e2, e3, n = e_in, m = e_im.
struct Case {
  Vec3 inertia;
  int in = 0, im = 1;
  double K = 0;
  double theta_n() const { return inertia[in]; }
  double theta_m() const { return inertia[im]; }
  double theta_l() const { return inertia[3 - in - im]; }
};

Plant plant_of(const Case& c) {
  Plant p;
  p.omega0 = 1.0;
  p.inertia = c.inertia.asDiagonal();
  return p;
}

Controller control_of(const Case& c) {
  Controller k;
  k.law = Law::full_state;
  k.n = Vec3::Unit(c.in);
  k.m = Vec3::Unit(c.im);
  k.lambda = c.K;  // ω0 = 1
  k.kd = 1.0;
  k.model_inertia = c.inertia.asDiagonal();  // exact model
  return k;
}

bool physical(const Vec3& I) {
  return I.minCoeff() > 0 && I[0] <= I[1] + I[2] && I[1] <= I[0] + I[2] && I[2] <= I[0] + I[1];
}

// The closed forms of docs/THEOREM.md: U and the Hessian diagonal (about n, m, l) at
// (s_a n, s_b m).
struct PrincipalPoint {
  double sa, sb;
  double U;
  std::array<double, 3> hessian;
};

std::array<PrincipalPoint, 4> principal_points(double Tn, double Tm, double Tl, double K) {
  return {{
      {+1, +1, 0.0, {K - Tl, 3 * Tl, K + 3 * Tm - Tn}},
      {+1, -1, 2 * (K - Tm), {2 * Tm - Tl - K, 3 * Tl, 5 * Tm - Tn - K}},
      {-1, +1, 6 * Tn, {K - Tl, 3 * Tl - 6 * Tn, K + 3 * Tm - 7 * Tn}},
      {-1, -1, 6 * Tn + 2 * (K - Tm), {2 * Tm - Tl - K, 3 * Tl - 6 * Tn, 5 * Tm - 7 * Tn - K}},
  }};
}

// Stable in the project's sense (docs/FINDINGS.md §1): no unstable eigenvalue of the linearised
// loop. With an exact model and full damping this is Morse index 0; both are checked.
std::vector<const Equilibrium*> stable_spurious(const EquilibriaReport& r) {
  std::vector<const Equilibrium*> out;
  for (const Equilibrium& e : r.equilibria) {
    REQUIRE(e.n_unstable == e.morse_index);
    if (!e.is_target && e.n_unstable == 0) out.push_back(&e);
  }
  return out;
}

const Equilibrium* find_point(const EquilibriaReport& r, const Vec3& a, const Vec3& b) {
  for (const Equilibrium& e : r.equilibria) {
    if ((e.alpha - a).norm() < 1e-8 && (e.beta - b).norm() < 1e-8) return &e;
  }
  return nullptr;
}

// Principal configurations: A = 1 and B ≤ C from a fixed list (triangle inequality), every
// assignment of n and m to the body axes, K/max ∈ {2.05, 3}; plus configurations 1% and 0.3%
// on either side of the line Θl = 2Θn.
std::vector<Case> grid() {
  const double V[] = {0.03, 0.09, 0.18, 0.32, 0.47, 0.64, 0.83, 1.06, 1.34, 1.72};
  std::vector<Vec3> moments;
  for (double B : V) {
    for (double C : V) {
      const Vec3 I(1.0, B, C);
      if (B <= C && physical(I)) moments.push_back(I);
    }
  }
  std::vector<Case> cases;
  for (const Vec3& I : moments) {
    for (int in = 0; in < 3; ++in) {
      for (int im = 0; im < 3; ++im) {
        if (in == im) continue;
        for (double krel : {2.05, 3.0}) cases.push_back({I, in, im, krel * I.maxCoeff()});
      }
    }
  }
  // Near the bifurcation line: n = e1 with Θn = t, m = e2 with Θm = 2.5t, l = e3 with
  // Θl = 2t(1 + δ).
  for (double t : {0.2, 0.35}) {
    for (double delta : {-0.01, -0.003, 0.003, 0.01}) {
      const Vec3 I(t, 2.5 * t, 2 * t * (1 + delta));
      REQUIRE(physical(I));
      for (double krel : {2.05, 3.0}) cases.push_back({I, 0, 1, krel * I.maxCoeff()});
    }
  }
  return cases;
}

// ∂²/∂s∂t of U(exp([s u + t v]×) α, exp([s u + t v]×) β) at 0, by central differences at steps
// h and h/2 combined by Richardson extrapolation (error O(h⁴) ≈ 1e-12 relative).
double richardson_hessian(const ClosedLoop& loop, const Vec3& a, const Vec3& b, const Vec3& u,
                          const Vec3& v) {
  auto f = [&](const Vec3& d) {
    const Mat3 R = rotation_exp(d);
    return loop.potential(R * a, R * b);
  };
  auto d2 = [&](double h) {
    return (f(h * (u + v)) - f(h * (u - v)) - f(h * (v - u)) + f(-h * (u + v))) / (4 * h * h);
  };
  const double h = 1e-2;
  return (4 * d2(h / 2) - d2(h)) / 3;
}

}  // namespace

TEST_CASE("principal target under (1.19): a stable spurious equilibrium iff Θl > 2Θn",
          "[equilibria][theorem]") {
  EquilibriaOptions opt;
  opt.starts = 200;  // the 24 axis rotations reach the principal points; random starts for the rest
  int checked = 0, with_spurious = 0, skipped = 0;
  for (const Case& c : grid()) {
    const double Tn = c.theta_n(), Tl = c.theta_l();
    if (std::abs(Tl - 2 * Tn) < 1e-3 * std::max(Tl, 2 * Tn)) {
      ++skipped;
      continue;
    }
    REQUIRE(c.K > 2 * c.inertia.maxCoeff());
    const Plant plant = plant_of(c);
    const Controller control = control_of(c);
    const EquilibriaReport r = find_equilibria(plant, control, opt);
    INFO("inertia " << c.inertia.transpose() << ", n = e" << c.in + 1 << ", m = e" << c.im + 1
                    << ", K = " << c.K << "; Θn = " << Tn << ", Θm = " << c.theta_m()
                    << ", Θl = " << Tl);
    INFO(r.morse_message);
    REQUIRE(r.exact_model);
    REQUIRE(r.morse_ok);
    const auto spurious = stable_spurious(r);
    const int expected = Tl > 2 * Tn ? 1 : 0;
    REQUIRE(static_cast<int>(spurious.size()) == expected);
    if (expected == 1) {
      // It is the target turned by π about the orbit normal: α = −n, β = m, U = 6Θn.
      const Equilibrium& e = *spurious.front();
      REQUIRE((e.alpha + control.n).norm() < 1e-8);
      REQUIRE((e.beta - control.m).norm() < 1e-8);
      REQUIRE(std::abs(e.U - 6 * Tn) < 1e-9 * c.K);
      ++with_spurious;
    }
    // The target is always a minimum, and (n, −m) and (−n, −m) never are.
    for (double sa : {1.0, -1.0}) {
      const Equilibrium* flipped = find_point(r, sa * control.n, -control.m);
      REQUIRE(flipped != nullptr);
      REQUIRE(flipped->morse_index >= 1);
    }
    REQUIRE(r.equilibria.front().is_target);
    REQUIRE(r.equilibria.front().morse_index == 0);
    ++checked;
  }
  INFO("checked " << checked << ", with a stable spurious equilibrium " << with_spurious
                  << ", skipped " << skipped);
  REQUIRE(skipped == 0);
  REQUIRE(checked == 292);
  REQUIRE(with_spurious == 44);
}

TEST_CASE("principal points: U and the Hessian eigenvalues are the closed forms",
          "[equilibria][theorem]") {
  // (moments on e1, e2, e3; n axis; m axis; K): a few cases with and without a spurious
  // minimum, including the reference satellite diag(4, 5, 6) at K = 13.
  const Case cases[] = {
      {Vec3(4.0, 5.0, 6.0), 2, 1, 13.0},       {Vec3(0.05, 0.95, 1.0), 0, 1, 2.05},
      {Vec3(0.05, 0.95, 1.0), 0, 1, 3.0},      {Vec3(1.0, 2.0, 2.5), 0, 2, 3.0 * 2.5},
      {Vec3(0.3, 1.0, 1.2), 1, 0, 2.05 * 1.2}, {Vec3(2.0, 0.5, 2.3), 1, 2, 2.05 * 2.3},
      {Vec3(1.0, 1.5, 0.6), 2, 0, 5.0 * 1.5},
  };
  for (const Case& c : cases) {
    const Plant plant = plant_of(c);
    const Controller control = control_of(c);
    const ClosedLoop loop(plant, control);
    const EquilibriaReport r = find_equilibria(plant, control);
    INFO("inertia " << c.inertia.transpose() << ", n = e" << c.in + 1 << ", m = e" << c.im + 1
                    << ", K = " << c.K);
    const Vec3 axes[3] = {control.n, control.m, control.n.cross(control.m)};
    for (const PrincipalPoint& p : principal_points(c.theta_n(), c.theta_m(), c.theta_l(), c.K)) {
      INFO("point (" << p.sa << " n, " << p.sb << " m)");
      const Vec3 a = p.sa * control.n, b = p.sb * control.m;
      const Equilibrium* e = find_point(r, a, b);
      REQUIRE(e != nullptr);
      REQUIRE(e->residual < 1e-10);
      const double scale = std::max({std::abs(p.U), c.K});
      REQUIRE(std::abs(e->U - p.U) <= 1e-8 * scale);
      const double hscale =
          std::max({std::abs(p.hessian[0]), std::abs(p.hessian[1]), std::abs(p.hessian[2])});

      // The closed form itself, to 1e-8: the Hessian of U∘exp in the basis (n, m, l) by
      // Richardson-extrapolated differences of ClosedLoop::potential is that diagonal.
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          const double hij = richardson_hessian(loop, a, b, axes[i], axes[j]);
          const double want = i == j ? p.hessian[static_cast<std::size_t>(i)] : 0.0;
          INFO("H(" << i << "," << j << ") = " << hij << " vs " << want);
          REQUIRE(std::abs(hij - want) <= 1e-8 * hscale);
        }
      }

      // The engine's eigenvalues. They come from second differences with step 2e-4
      // (engine/dynamics/equilibria.cpp), whose truncation error on the cos 2φ harmonic of U
      // along a geodesic is (2h)²/12 ≈ 1.3e-8 relative; measured at most 2.7e-8 here, so
      // they are checked to 1e-7 relative.
      std::array<double, 3> h = p.hessian;
      std::sort(h.begin(), h.end());
      for (int i = 0; i < 3; ++i) {
        INFO("eigenvalue " << i << ": " << e->hessian_eigenvalues[i] << " vs "
                           << h[static_cast<std::size_t>(i)]);
        REQUIRE(std::abs(e->hessian_eigenvalues[i] - h[static_cast<std::size_t>(i)]) <=
                1e-7 * hscale);
      }
      const int negative =
          static_cast<int>(std::count_if(h.begin(), h.end(), [](double x) { return x < 0; }));
      REQUIRE(e->morse_index == negative);
      REQUIRE(e->n_unstable == negative);
    }
  }
}

TEST_CASE("studies/counterexample_principal.toml: the spurious equilibrium is (−n, m)",
          "[equilibria][theorem]") {
  const StudyConfig cfg = read_study_config(std::string(BASIN_TEST_DATA) +
                                            "/../../studies/counterexample_principal.toml");
  const RunInput in = nominal_input(cfg);
  REQUIRE(in.control.lambda > 2.0 * in.plant.inertia.diagonal().maxCoeff());  // (1.19) holds
  EquilibriaOptions opt;
  opt.starts = 100;
  const EquilibriaReport r = find_equilibria(in.plant, in.control, opt, in.perturbations);
  INFO(r.morse_message);
  REQUIRE(r.exact_model);
  REQUIRE(r.morse_ok);
  const auto spurious = stable_spurious(r);
  REQUIRE(spurious.size() == 1);
  const Equilibrium& e = *spurious.front();
  REQUIRE((e.alpha + in.control.n).norm() < 1e-8);
  REQUIRE((e.beta - in.control.m).norm() < 1e-8);
  REQUIRE(std::abs(e.U - 6.0 * 0.05) < 1e-9);  // 6Θn with Θn = 0.05
  REQUIRE(e.n_stable == 6);
}
