// Physics of the closed loops of the three laws (docs/MODEL.md#physics): the Lyapunov function V
// decreases along integrated trajectories, its numerical rate equals the seed's claimed V',
// the kinematic invariants |α| = |β| = 1, α·β = 0 are kept, and the target is an equilibrium.
//
// Everything the test compares against is computed here from the formulas of docs/MODEL.md, not
// taken from the code under test: V and its gradient are written out again below, and the random
// initial conditions come from the test's own fixed-seed generator.
#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "run/run.hpp"
#include "support/test_rng.hpp"

namespace {

using basin::ClosedLoop;
using basin::Controller;
using basin::Law;
using basin::Mat3;
using basin::Plant;
using basin::State;
using basin::Vec3;

constexpr double kEps = 2.220446049250313e-16;  // double machine epsilon

using basin::test::TestRng;

// One closed loop and its initial state.
struct Case {
  Plant plant;
  Controller control;
  State x0{};
};

// Case i of a law: even i use the nominal case Θ = diag(4,5,6), K = 13, kd = 1,
// n = e3, m = e2; odd i a random physical inertia, random gains and a random orthonormal target
// pair (n, m), so that no special structure of the nominal case hides an error. The attitude is
// uniform (α = R n, β = R m with R Haar-uniform), ω1 is normal with σ = 0.3 rad/s, and for the
// gyrostat H is normal with σ = 0.5 N·m·s (Θ* is the total inertia, wheels included).
// ω0 = 1 throughout (orbital time units).
Case make_case(Law law, int i, TestRng& rng) {
  Case c;
  c.plant.omega0 = 1.0;
  c.control.law = law;
  if (i % 2 == 0) {
    c.plant.inertia = Vec3(4.0, 5.0, 6.0).asDiagonal();
    c.control.n = Vec3::UnitZ();
    c.control.m = Vec3::UnitY();
    c.control.lambda = 13.0;
    c.control.kd = 1.0;
  } else {
    c.plant.inertia = rng.inertia();
    const Mat3 Q = rng.rotation();
    c.control.n = Q.col(2);
    c.control.m = Q.col(1);
    Eigen::SelfAdjointEigenSolver<Mat3> es(c.plant.inertia);
    c.control.lambda = rng.uniform(1.5, 3.0) * es.eigenvalues().maxCoeff();
    c.control.kd = rng.uniform(0.5, 2.0);
  }
  c.control.model_inertia = c.plant.inertia;  // exact model Θ̂ = Θ
  if (law == Law::gyrostat) {
    // Equal wheels (0.1 each) in the nominal cases; unequal ones otherwise, because with
    // I = 0.1·E some wheel terms, like ω1·I(β×ω1), vanish identically and would go untested.
    c.plant.has_wheels = true;
    c.plant.wheel_inertia = Vec3::Constant(0.1);
    if (i % 2 == 1) {
      for (int k = 0; k < 3; ++k) c.plant.wheel_inertia[k] = rng.uniform(0.05, 0.3);
    }
  }
  const Mat3 R = rng.rotation();
  const Vec3 w1 = rng.normal3(0.3);
  const Vec3 H = law == Law::gyrostat ? rng.normal3(0.5) : Vec3::Zero();
  c.x0 = basin::make_state(w1, R * c.control.n, R * c.control.m, H);
  return c;
}

Vec3 seg(const State& x, int k) {
  return {x[3 * k], x[3 * k + 1], x[3 * k + 2]};
}

// The inertia ω1 sees: Θ for a rigid plant, Θ* − I for the gyrostat (docs/MODEL.md#physics).
Mat3 rate_inertia(const Plant& p) {
  Mat3 J = p.inertia;
  if (p.has_wheels) J.diagonal() -= p.wheel_inertia;
  return J;
}

// V of docs/MODEL.md#physics, written out independently of ClosedLoop::lyapunov:
//   rigid:     2V = ω1ᵀΘω1 + 3ω0²(α−n)ᵀΘ(α−n) − ω0²(β−m)ᵀΘ(β−m) + λ|β−m|²
//   gyrostat:  2V = ω1ᵀ(Θ*−I)ω1 + 3ω0²(α−n)ᵀΘ*(α−n) + (β−m)ᵀ(λE − ω0²Θ*)(β−m)
// (the same expression with Θ* in place of Θ and Θ* − I for the kinetic term).
double V_spec(const Case& c, const State& x) {
  const double w0sq = c.plant.omega0 * c.plant.omega0;
  const Mat3& T = c.plant.inertia;
  const Vec3 w1 = seg(x, 0), da = seg(x, 1) - c.control.n, db = seg(x, 2) - c.control.m;
  const Mat3 P = c.control.lambda * Mat3::Identity() - w0sq * T;
  return 0.5 * (w1.dot(rate_inertia(c.plant) * w1) + 3.0 * w0sq * da.dot(T * da) + db.dot(P * db));
}

// ∇V with respect to the state (ω1, α, β, H); V does not depend on H.
State grad_V(const Case& c, const State& x) {
  const double w0sq = c.plant.omega0 * c.plant.omega0;
  const Mat3& T = c.plant.inertia;
  const Vec3 gw = rate_inertia(c.plant) * seg(x, 0);
  const Vec3 ga = 3.0 * w0sq * T * (seg(x, 1) - c.control.n);
  const Vec3 gb = (c.control.lambda * Mat3::Identity() - w0sq * T) * (seg(x, 2) - c.control.m);
  return basin::make_state(gw, ga, gb, Vec3::Zero());
}

double dot(const State& a, const State& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

// The size of the individual torques that the right-hand side adds up (products of norms, not
// norms of the results, because rounding in a cross product u×v is ε|u||v| however small u×v
// is). Near the target these terms cancel almost exactly while their rounding error does not,
// which is what limits how well ∇V·f can reproduce a tiny V'.
double torque_scale(const Case& c, const State& x) {
  const double w0 = c.plant.omega0, w0sq = w0 * w0;
  const double th = c.plant.inertia.norm();
  const Vec3 w1 = seg(x, 0), H = seg(x, 3);
  const double w = (w1 + w0 * seg(x, 2)).norm();
  return c.control.kd * w1.norm() + 8.0 * w0sq * th + 2.0 * c.control.lambda + th * w * w +
         w * H.norm() + w0 * (c.plant.wheel_inertia.norm() * w1.norm() + H.norm());
}

basin::RunInput run_input(const Case& c, basin::Method method) {
  basin::RunInput in;
  in.plant = c.plant;
  in.control = c.control;
  in.x0 = c.x0;
  in.integrator.method = method;
  in.integrator.rtol = 1e-10;
  in.integrator.atol = 1e-12;
  in.integrator.t_final = 200.0;  // τ = ω0 t = 200
  // No early stopping: every run goes to the full horizon, so the whole trajectory is checked.
  in.convergence.stop_on_certificate = false;
  in.convergence.stop_on_dwell = false;
  return in;
}

struct Sample {
  double t;
  State x;
};

void check_lyapunov_along_runs(Law law, std::uint64_t seed) {
  constexpr int kCases = 20;
  constexpr double kRtol = 1e-10;
  TestRng rng(seed);
  double worst_rise = 0.0, worst_rate = 0.0, worst_drift = 0.0;
  long n_points = 0, n_floor = 0;
  for (int i = 0; i < kCases; ++i) {
    const Case c = make_case(law, i, rng);
    const ClosedLoop loop(c.plant, c.control);
    std::vector<Sample> traj;
    const auto r = basin::integrate_run(run_input(c, basin::Method::dopri5),
                                        [&](const basin::ObservedStep& s) {
                                          traj.push_back({s.t, s.x});
                                        });
    INFO("law " << basin::law_name(law) << ", case " << i << ", outcome "
                << basin::outcome_name(r.outcome));
    REQUIRE(r.outcome != basin::Outcome::integrator_failure);
    REQUIRE(r.outcome != basin::Outcome::diverged);
    REQUIRE(r.t_end == Approx(200.0));
    REQUIRE(traj.size() > 100);

    // The code's V is docs/MODEL.md's V (checked at every point, to rounding).
    const double V0 = V_spec(c, c.x0);
    REQUIRE(V0 > 0.0);
    REQUIRE(r.V0 == Approx(V0).epsilon(1e-13));

    // V non-increasing along the accepted steps. The exact flow from x_k has V(φ_h(x_k)) ≤ V(x_k)
    // because V' ≤ 0; the numerical x_{k+1} differs from φ_h(x_k) by the step's local error,
    // which the controller keeps at about atol + rtol·(|x_i| + h|x_i'|) per component. Its
    // effect on V is ∇V·e, and for these states |∇V|·|x| is a small multiple of V0 (V is a
    // quadratic form in (ω1, α − n, β − m) with |α − n|, |β − m| ≤ 2), so one step can raise V
    // by at most a few rtol·V0 by integration error alone. A sign error in any torque term
    // would instead raise V by O(h·|ω1|·torque) ≫ 1e-9·V0 on some step.
    const double rise_tol = 5.0 * kRtol * V0;
    for (std::size_t k = 1; k < traj.size(); ++k) {
      const double Vk = loop.lyapunov(traj[k].x), Vprev = loop.lyapunov(traj[k - 1].x);
      REQUIRE(std::abs(Vk - V_spec(c, traj[k].x)) <= 1e-13 * std::max(1.0, V0));
      const double rise = Vk - Vprev;
      worst_rise = std::max(worst_rise, rise / (kRtol * V0));
      if (rise > rise_tol) {
        INFO("step " << k << " at t = " << traj[k].t << ": V rose by " << rise << " > "
                     << rise_tol);
        REQUIRE(rise <= rise_tol);
      }
    }
    // Damping must actually dissipate: the runs start far from the target (uniform attitude).
    if (law != Law::rate_free) REQUIRE(loop.lyapunov(traj.back().x) < 0.5 * V0);

    // dV/dt = ∇V·f, with the gradient of docs/MODEL.md's V above and f the code's right-hand side,
    // equals the claimed V' to 1e-6 relative. The floor of the relative scale: ∇V·f is a sum
    // of power terms |ω1|·(torque) that cancel to leave kd|ω1|²; the torques are computed with
    // rounding error ~ ε·torque_scale, so ∇V·f is only defined to ~ ε·|ω1|·torque_scale.
    // floor = 1e-8·|ω1|·torque_scale makes the allowed error 1e-14·|ω1|·torque_scale ≈ 45 ulp
    // of that budget: the identity is checked to 1e-6 relative wherever V' is above the
    // rounding noise of the sum, and to ~45 ulp of the cancelling terms where it is not.
    for (const Sample& s : traj) {
      State f{};
      loop(s.x, f, s.t);
      const double num = dot(grad_V(c, s.x), f);
      const double claimed = loop.lyapunov_rate_claimed(s.x);
      const double floor = 1e-8 * seg(s.x, 0).norm() * torque_scale(c, s.x);
      const double scale = std::max(std::abs(claimed), floor);
      if (floor > std::abs(claimed)) ++n_floor;
      ++n_points;
      const double rel = scale > 0.0 ? std::abs(num - claimed) / scale : std::abs(num - claimed);
      worst_rate = std::max(worst_rate, rel);
      if (!(rel <= 1e-6)) {
        INFO("t = " << s.t << ": grad V . f = " << num << ", claimed V' = " << claimed
                    << ", floor = " << floor);
        REQUIRE(rel <= 1e-6);
      }
    }

    // The kinematic invariants, independently of the run's own drift bookkeeping.
    double drift = 0.0;
    for (const Sample& s : traj) {
      const Vec3 a = seg(s.x, 1), b = seg(s.x, 2);
      drift =
          std::max({drift, std::abs(a.norm() - 1.0), std::abs(b.norm() - 1.0), std::abs(a.dot(b))});
    }
    worst_drift = std::max(worst_drift, drift);
    REQUIRE(drift <= 1e-8);
    REQUIRE(r.invariant_drift <= 1e-8);
    REQUIRE(r.invariant_drift == Approx(drift).epsilon(0.0).margin(1e-15));
  }
  std::printf(
      "%-10s %d runs: max V rise %.3g rtol*V0, max |gradV.f - V'|/scale %.3g (%ld of %ld points "
      "at the floor), max invariant drift %.3g\n",
      basin::law_name(law), kCases, worst_rise, worst_rate, n_floor, n_points, worst_drift);
}

}  // namespace

TEST_CASE("test's analytic gradient of V matches the code's V (V is quadratic)", "[dynamics]") {
  // V is a quadratic function of the state, so the central difference along any direction d is
  // exact up to rounding: (V(x + hd) − V(x − hd)) / 2h = ∇V·d. This validates the gradient the
  // other tests rely on against ClosedLoop::lyapunov.
  TestRng rng(11);
  for (Law law : {Law::full_state, Law::rate_free, Law::gyrostat}) {
    for (int i = 0; i < 10; ++i) {
      const Case c = make_case(law, i, rng);
      const ClosedLoop loop(c.plant, c.control);
      State d{};
      for (double& v : d) v = rng.normal(1.0);
      const double h = 1e-3;
      State xp = c.x0, xm = c.x0;
      for (std::size_t k = 0; k < d.size(); ++k) {
        xp[k] += h * d[k];
        xm[k] -= h * d[k];
      }
      const double fd = (loop.lyapunov(xp) - loop.lyapunov(xm)) / (2.0 * h);
      const double V = loop.lyapunov(c.x0);
      CHECK(std::abs(fd - dot(grad_V(c, c.x0), d)) <= 1e-10 * std::max(1.0, V));
    }
  }
}

TEST_CASE("full_state: V non-increasing and V' = -kd|w1|^2 and invariants kept", "[dynamics]") {
  check_lyapunov_along_runs(Law::full_state, 1979);
}

TEST_CASE("rate_free: V non-increasing and V' = -kd|w1 x beta|^2 and invariants kept",
          "[dynamics]") {
  check_lyapunov_along_runs(Law::rate_free, 1980);
}

TEST_CASE("gyrostat: V non-increasing and V' = -kd|w1|^2 and invariants kept", "[dynamics]") {
  check_lyapunov_along_runs(Law::gyrostat, 1981);
}

TEST_CASE("torque and right-hand side obey the control laws and Euler's laws", "[dynamics]") {
  // At random states (not on trajectories), with a controller model Θ̂ ≠ Θ so that the torque
  // must use the model and the dynamics the plant:
  //  * the torque is docs/MODEL.md's expression of eq. (1.4), (1.21) or (2.5), written out here;
  //  * Euler's law for the whole satellite holds with ω = ω1 + ω0β, ω' = ω1' + ω0β': rigid,
  //    Θω' + ω×Θω = M + 3ω0²α×Θα; gyrostat, where the motor torque is internal,
  //    d/dt(Θ*ω + H) + ω×(Θ*ω + H) = 3ω0²α×Θ*α (gravity gradient only);
  //  * gyrostat wheels: each wheel's absolute axial momentum I_i ω_i + H_i changes only by the
  //    motor torque, Iω' + H' = −M;
  //  * the kinematics α' = α×ω1, β' = β×ω1 (α, β fixed in the orbital frame).
  // The residuals are rounding of sums of terms of size `scale`.
  TestRng rng(12);
  for (Law law : {Law::full_state, Law::rate_free, Law::gyrostat}) {
    for (int i = 0; i < 40; ++i) {
      Case c = make_case(law, i, rng);
      c.plant.omega0 = rng.uniform(0.1, 2.0);
      Mat3 D;
      for (int k = 0; k < 9; ++k) D(k / 3, k % 3) = rng.uniform(-0.1, 0.1);
      c.control.model_inertia = c.plant.inertia + 0.5 * (D + D.transpose());  // Θ̂ ≠ Θ
      const ClosedLoop loop(c.plant, c.control);
      const Mat3 R = rng.rotation();
      const Vec3 w1 = rng.normal3(1.0), a = R.col(0), b = R.col(1);
      const Vec3 H = law == Law::gyrostat ? rng.normal3(1.0) : Vec3::Zero();
      const State x = basin::make_state(w1, a, b, H);
      State f{};
      loop(x, f, 0.0);

      const double w0 = c.plant.omega0, w0sq = w0 * w0, kd = c.control.kd;
      const double lam = c.control.lambda;
      const Mat3& Th = c.control.model_inertia;
      const Mat3& T = c.plant.inertia;
      const Vec3& I = c.plant.wheel_inertia;
      const Vec3 n = c.control.n, m = c.control.m;
      Vec3 M_spec = -3.0 * w0sq * a.cross(Th * n) + w0sq * b.cross(Th * m) + lam * m.cross(b);
      if (law == Law::full_state) M_spec += -kd * w1;
      if (law == Law::rate_free) M_spec += kd * b.cross(b.cross(w1));
      if (law == Law::gyrostat)
        M_spec += -kd * w1 - w0 * I.cwiseProduct(b.cross(w1)) + w0 * b.cross(H);
      const Vec3 M = loop.torque(w1, a, b, H);

      const Vec3 w = w1 + w0 * b;
      const Vec3 w_dot = seg(f, 0) + w0 * seg(f, 2);
      const Vec3 gravity = 3.0 * w0sq * a.cross(T * a);
      const double scale = 1.0 + T.norm() * (w.squaredNorm() + 4.0 * w0sq) + 2.0 * lam +
                           kd * w1.norm() + H.norm() * (w.norm() + w0) + M.norm();
      INFO("law " << basin::law_name(law) << ", case " << i);
      CHECK((M - M_spec).norm() <= 1e-14 * scale);
      if (law == Law::gyrostat) {
        const Vec3 L = T * w + H;
        CHECK((T * w_dot + seg(f, 3) + w.cross(L) - gravity).norm() <= 1e-13 * scale);
        CHECK((I.cwiseProduct(w_dot) + seg(f, 3) + M).norm() <= 1e-13 * scale);
      } else {
        CHECK((T * w_dot + w.cross(T * w) - M - gravity).norm() <= 1e-13 * scale);
        CHECK(seg(f, 3).norm() == 0.0);
      }
      CHECK((seg(f, 1) - a.cross(w1)).norm() <= 1e-15 * (1.0 + w1.norm()));
      CHECK((seg(f, 2) - b.cross(w1)).norm() <= 1e-15 * (1.0 + w1.norm()));
    }
  }
}

TEST_CASE("the target alpha = n and beta = m at rest is an equilibrium of every law",
          "[dynamics]") {
  // At α = n, β = m, ω1 = 0 the control torque cancels gravity gradient and the gyroscopic
  // torque of the orbital rotation exactly (Θ̂ = Θ), for any inertia, any orthonormal (n, m),
  // any gains and, for the gyrostat, any wheel momentum H. The cancelling terms are O(ω0²Θ),
  // so rounding leaves at most a few ε·ω0²|Θ| ≈ 1e-15 here.
  TestRng rng(7);
  for (Law law : {Law::full_state, Law::rate_free, Law::gyrostat}) {
    for (int i = 0; i < 20; ++i) {
      Case c = make_case(law, i, rng);
      const Vec3 H = law == Law::gyrostat ? rng.normal3(2.0) : Vec3::Zero();
      c.x0 = basin::make_state(Vec3::Zero(), c.control.n, c.control.m, H);
      const ClosedLoop loop(c.plant, c.control);
      State f{};
      loop(c.x0, f, 0.0);
      INFO("law " << basin::law_name(law) << ", case " << i);
      for (std::size_t k = 0; k < 9; ++k) CHECK(std::abs(f[k]) <= 1e-14);
      CHECK(loop.lyapunov(c.x0) == 0.0);
      CHECK(loop.lyapunov_rate_claimed(c.x0) == 0.0);
    }
  }
}

TEST_CASE("gyrostat at rest on target: the wheel momentum follows the seed's H equation",
          "[dynamics]") {
  // With ω1 = 0 on the target the body does not move, and the wheels absorb the whole torque
  // −M of eq. (2.5): H' = −M = 3ω0² n×Θ*n − ω0² m×Θ*m − ω0 m×H. For a general inertia the
  // right-hand side is nonzero, so this checks the wheel equation term by term.
  TestRng rng(8);
  for (int i = 0; i < 10; ++i) {
    Case c = make_case(Law::gyrostat, i, rng);
    if (i % 3 == 0) c.plant.omega0 = rng.uniform(0.2, 2.0);  // the ω0 scaling of each term
    const ClosedLoop loop(c.plant, c.control);
    const double w0 = c.plant.omega0;
    const Mat3& Ts = c.plant.inertia;
    const Vec3 n = c.control.n, m = c.control.m;
    for (int j = 0; j < 5; ++j) {
      const Vec3 H = j == 0 ? Vec3::Zero() : rng.normal3(std::pow(10.0, j - 2));
      const State x = basin::make_state(Vec3::Zero(), n, m, H);
      State f{};
      loop(x, f, 0.0);
      const Vec3 Hdot = seg(f, 3);
      const Vec3 expected = 3.0 * w0 * w0 * n.cross(Ts * n) - w0 * w0 * m.cross(Ts * m);
      const Vec3 lhs = Hdot + w0 * m.cross(H);
      const double scale = w0 * w0 * Ts.norm() + w0 * H.norm();
      INFO("case " << i << ", |H| = " << H.norm());
      CHECK((lhs - expected).norm() <= 1e-14 * std::max(1.0, scale));
      for (std::size_t k = 0; k < 9; ++k) CHECK(std::abs(f[k]) <= 1e-14 * std::max(1.0, scale));
    }
    // For Θ* diagonal in the target axes the forcing vanishes and |H| is constant (H rotates
    // about m at ω0); for a general Θ* it does not.
    if (i % 2 == 1) {
      const Vec3 expected = 3.0 * w0 * w0 * n.cross(Ts * n) - w0 * w0 * m.cross(Ts * m);
      CHECK(expected.norm() > 1e-3);
    }
  }
}
