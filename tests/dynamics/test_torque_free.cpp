// The torque-free rigid body (ω0 = 0, λ = 0, kd = 0: every law's torque vanishes and the
// orbital frame is inertial): conservation laws along adaptive integration, and the order of
// convergence of fixed-step methods against the closed-form motion of an axisymmetric body.
//
// With ω0 = 0 the relative rate ω1 is the absolute rate ω, α and β are body-frame components
// of two inertial unit vectors (α' = α×ω, β' = β×ω), and Euler's equations Θω' = −ω×Θω hold.
#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "run/odeint.hpp"
#include "run/run.hpp"
#include "support/test_rng.hpp"

namespace {

namespace odeint = boost::numeric::odeint;
using basin::ClosedLoop;
using basin::Controller;
using basin::Law;
using basin::Mat3;
using basin::Plant;
using basin::State;
using basin::Vec3;

using basin::test::TestRng;

Vec3 seg(const State& x, int k) {
  return {x[3 * k], x[3 * k + 1], x[3 * k + 2]};
}

// A torque-free closed loop: no orbit, no stiffness, no damping. The law only selects which
// torque expression is evaluated; all three are identically zero here.
ClosedLoop torque_free(const Mat3& inertia, Law law, const Vec3& wheel_inertia = Vec3::Zero()) {
  Plant p;
  p.omega0 = 0.0;
  p.inertia = inertia;
  p.has_wheels = wheel_inertia.squaredNorm() > 0.0;
  p.wheel_inertia = wheel_inertia;
  Controller c;
  c.law = law;
  c.lambda = 0.0;
  c.kd = 0.0;
  c.model_inertia = inertia;
  return ClosedLoop(p, c);
}

basin::RunInput torque_free_input(const ClosedLoop& loop, const State& x0, basin::Method method,
                                  double t_final) {
  basin::RunInput in;
  in.plant = loop.plant();
  in.control = loop.controller();
  in.x0 = x0;
  in.integrator.method = method;
  in.integrator.rtol = 1e-12;
  in.integrator.atol = 1e-14;
  in.integrator.t_final = t_final;
  in.convergence.stop_on_certificate = false;
  in.convergence.stop_on_dwell = false;
  return in;
}

// Closed-form motion of an axisymmetric body (A = B, symmetry axis e3) with ω0 = 0. Euler's
// equations give ω3 = const and (ω1, ω2) rotating about e3 at Ω = (C − A)/A · ω3. For the
// attitude, write ω = L/A − Ω e3 (L = Θω, body frame): the body turns about the inertial L at
// |L|/A while spinning relative to that motion about e3 at −Ω, so with the inertial frame equal
// to the body frame at t = 0 the rotation is R(t) = exp(t|L|/A [l̂×]) exp(−tΩ [e3×]), and an
// inertial vector v has body components v(t) = R(t)ᵀ v(0) = Rot(e3, Ωt) Rot(l̂, −|L|t/A) v(0).
State axisymmetric_exact(double A, double C, const State& x0, double t) {
  const Vec3 w0 = seg(x0, 0);
  const double Omega = (C - A) / A * w0[2];
  const Vec3 L = Vec3(A * w0[0], A * w0[1], C * w0[2]);
  const Eigen::AngleAxisd spin(Omega * t, Vec3::UnitZ());
  const Eigen::AngleAxisd cone(-L.norm() / A * t, L.normalized());
  const Mat3 Rt = spin.toRotationMatrix() * cone.toRotationMatrix();
  return basin::make_state(spin * w0, Rt * seg(x0, 1), Rt * seg(x0, 2));
}

double max_abs_diff(const State& a, const State& b) {
  double d = 0.0;
  for (std::size_t i = 0; i < 9; ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

// Integrates with N equal steps of `stepper` over [0, T] and returns the max-norm error against
// the closed form.
template <class Stepper>
double fixed_step_error(Stepper stepper, const ClosedLoop& loop, double A, double C,
                        const State& x0, double T, int N) {
  State x = x0;
  const double h = T / N;
  for (int k = 0; k < N; ++k) stepper.do_step(loop, x, k * h, h);
  return max_abs_diff(x, axisymmetric_exact(A, C, x0, T));
}

// Observed orders log2(e_k / e_{k+1}) over step sizes T/N0, T/2N0, ...; each must lie within
// ±0.2 of the theoretical order. N0 is chosen per method so that the largest step is already in
// the asymptotic regime and the smallest error is still far above rounding (≳ 1e-11).
template <class Stepper>
void check_order(const char* name, int order, int N0, int levels = 5) {
  const double A = 4.0, C = 6.0, T = 10.0;
  const ClosedLoop loop = torque_free(Vec3(A, A, C).asDiagonal(), Law::full_state);
  TestRng rng(2024);
  const Mat3 R = rng.rotation();
  const State x0 = basin::make_state(Vec3(0.3, -0.2, 1.0), R.col(2), R.col(1));
  std::vector<double> err;
  for (int k = 0; k < levels; ++k)
    err.push_back(fixed_step_error(Stepper(), loop, A, C, x0, T, N0 << k));
  std::printf("%-14s order %d:", name, order);
  for (int k = 0; k + 1 < levels; ++k) {
    const double p = std::log2(err[k] / err[k + 1]);
    std::printf("  N=%d e=%.3g p=%.3f", N0 << k, err[k], p);
    INFO(name << ": N = " << (N0 << k) << " -> " << (N0 << (k + 1)) << ", errors " << err[k]
              << " -> " << err[k + 1]);
    CHECK(p == Approx(order).margin(0.2));
  }
  std::printf("\n");
  // Still well above the rounding that N steps accumulate (≲ N·ε·|x| with |x| ~ 1), so the
  // orders above are truncation orders.
  CHECK(err.back() > 20.0 * (N0 << (levels - 1)) * 2.220446049250313e-16);
}

}  // namespace

TEST_CASE("closed form of the axisymmetric body solves the equations of motion", "[dynamics]") {
  // The closed form is the reference of the order tests, so check it first against a tight
  // rkf78 integration (a different method from the ones whose order is measured).
  const double A = 4.0, C = 6.0;
  const ClosedLoop loop = torque_free(Vec3(A, A, C).asDiagonal(), Law::full_state);
  TestRng rng(5);
  for (int i = 0; i < 5; ++i) {
    const Mat3 R = rng.rotation();
    const State x0 = basin::make_state(rng.normal3(1.0), R.col(2), R.col(1));
    State x = x0;
    odeint::integrate_adaptive(
        odeint::make_controlled(1e-13, 1e-13, odeint::runge_kutta_fehlberg78<State>()), loop, x,
        0.0, 10.0, 1e-3);
    CHECK(max_abs_diff(x, axisymmetric_exact(A, C, x0, 10.0)) <= 1e-10);
    CHECK(max_abs_diff(axisymmetric_exact(A, C, x0, 0.0), x0) <= 1e-15);
  }
}

TEST_CASE("torque-free rigid body conserves energy and angular momentum (dopri5 and rkf78)",
          "[dynamics]") {
  // T = ½ωᵀΘω and |Θω| are invariants of Euler's equations; so are the inertial components of
  // the angular momentum, L·α, L·β and L·(α×β), since α, β (and α×β) are inertial vectors when
  // ω0 = 0. At rtol 1e-12 the local errors add up, over τ = 200 and a few thousand steps, to a
  // relative drift of order 1e-10; 1e-9 leaves a margin while any wrong gyroscopic term (which
  // changes T or |L| at O(1) per unit time) fails by many orders of magnitude.
  TestRng rng(42);
  for (basin::Method method :
       {basin::Method::dopri5, basin::Method::rkf78, basin::Method::dop853}) {
    for (int i = 0; i < 6; ++i) {
      // A general (non-principal) inertia, so that all of −ω×Θω is exercised.
      Vec3 d;
      do {
        d = {rng.uniform(2.0, 8.0), rng.uniform(2.0, 8.0), rng.uniform(2.0, 8.0)};
      } while (d.maxCoeff() > d.sum() - d.maxCoeff());
      const Mat3 Q = rng.rotation();
      const Mat3 J = Q * d.asDiagonal() * Q.transpose();
      const Law law = i % 3 == 0 ? Law::full_state : i % 3 == 1 ? Law::rate_free : Law::gyrostat;
      const ClosedLoop loop = torque_free(0.5 * (J + J.transpose()), law);
      const Mat3 Th = loop.body_inertia();
      const Mat3 R = rng.rotation();
      const State x0 = basin::make_state(rng.normal3(0.7), R.col(2), R.col(1));
      auto energy = [&](const State& x) { return 0.5 * seg(x, 0).dot(Th * seg(x, 0)); };
      auto L_inertial = [&](const State& x) {
        const Vec3 L = Th * seg(x, 0), a = seg(x, 1), b = seg(x, 2);
        return Vec3(L.dot(a), L.dot(b), L.dot(a.cross(b)));
      };
      const double T0 = energy(x0);
      const Vec3 L0 = L_inertial(x0);
      double worst_T = 0.0, worst_L = 0.0, worst_Lvec = 0.0;
      long steps = 0;
      const auto r = basin::integrate_run(
          torque_free_input(loop, x0, method, 200.0), [&](const basin::ObservedStep& s) {
            const State& x = s.x;
            ++steps;
            worst_T = std::max(worst_T, std::abs(energy(x) / T0 - 1.0));
            worst_L = std::max(worst_L, std::abs((Th * seg(x, 0)).norm() / L0.norm() - 1.0));
            worst_Lvec = std::max(worst_Lvec, (L_inertial(x) - L0).norm() / L0.norm());
          });
      INFO(basin::method_name(method) << " case " << i << ": " << steps << " steps, rel drift T "
                                      << worst_T << ", |L| " << worst_L << ", L " << worst_Lvec);
      CHECK(r.outcome == basin::Outcome::not_settled);  // nothing damps a free body
      CHECK(r.t_end == Approx(200.0));
      CHECK(steps > 100);
      CHECK(worst_T <= 1e-9);
      CHECK(worst_L <= 1e-9);
      CHECK(worst_Lvec <= 1e-9);
      CHECK(r.invariant_drift <= 1e-9);
    }
  }
}

TEST_CASE("torque-free gyrostat conserves total energy and total angular momentum", "[dynamics]") {
  // With M = 0 the wheels keep their absolute axial momentum and H' = −Iω' (seed §2). The total
  // angular momentum L = Θ*ω + H then obeys L' = −ω×L, so |L| and its inertial components are
  // conserved, and so is the kinetic energy of body and wheels,
  //   T = ½ωᵀΘ*ω + ω·H + ½ Σ H_i²/I_i    (H_i = I_i × wheel rate relative to the body).
  TestRng rng(43);
  const Vec3 I(0.1, 0.2, 0.15);
  const ClosedLoop loop = torque_free(Vec3(4.0, 5.0, 6.0).asDiagonal(), Law::gyrostat, I);
  const Mat3 Ts = loop.plant().inertia;
  auto energy = [&](const State& x) {
    const Vec3 w = seg(x, 0), H = seg(x, 3);
    return 0.5 * w.dot(Ts * w) + w.dot(H) + 0.5 * H.cwiseProduct(H).cwiseQuotient(I).sum();
  };
  auto L_inertial = [&](const State& x) {
    const Vec3 L = Ts * seg(x, 0) + seg(x, 3), a = seg(x, 1), b = seg(x, 2);
    return Vec3(L.dot(a), L.dot(b), L.dot(a.cross(b)));
  };
  for (basin::Method method :
       {basin::Method::dopri5, basin::Method::rkf78, basin::Method::dop853}) {
    for (int i = 0; i < 4; ++i) {
      const Mat3 R = rng.rotation();
      const State x0 = basin::make_state(rng.normal3(0.7), R.col(2), R.col(1), rng.normal3(0.5));
      const double T0 = energy(x0);
      const Vec3 L0 = L_inertial(x0);
      double worst_T = 0.0, worst_L = 0.0;
      basin::integrate_run(torque_free_input(loop, x0, method, 200.0),
                           [&](const basin::ObservedStep& s) {
                             worst_T = std::max(worst_T, std::abs(energy(s.x) / T0 - 1.0));
                             worst_L = std::max(worst_L, (L_inertial(s.x) - L0).norm() / L0.norm());
                           });
      INFO(basin::method_name(method)
           << " case " << i << ": rel drift T " << worst_T << ", L " << worst_L);
      CHECK(worst_T <= 1e-9);
      CHECK(worst_L <= 1e-9);
    }
  }
}

TEST_CASE("order of convergence of fixed-step methods against the closed form", "[dynamics]") {
  // odeint's fixed-step methods applied to ClosedLoop directly (do_step, N equal steps).
  check_order<odeint::euler<State>>("euler", 1, 4000);
  check_order<odeint::modified_midpoint<State>>("mod. midpoint", 2, 200);
  check_order<odeint::runge_kutta4<State>>("rk4", 4, 50);
  check_order<odeint::runge_kutta_cash_karp54<State>>("cash_karp54", 5, 25);
  check_order<odeint::runge_kutta_dopri5<State>>("dopri5 (fixed)", 5, 100, 3);
}

TEST_CASE("order of the run layer's fixed-step rk4 against the closed form", "[dynamics]") {
  // The same check through integrate_run (Method::rk4 with a fixed step), so that the run
  // layer's own stepping loop, including its last-step bookkeeping, is covered too.
  const double A = 4.0, C = 6.0, T = 10.0;
  const ClosedLoop loop = torque_free(Vec3(A, A, C).asDiagonal(), Law::full_state);
  TestRng rng(2025);
  const Mat3 R = rng.rotation();
  const State x0 = basin::make_state(Vec3(0.3, -0.2, 1.0), R.col(2), R.col(1));
  const State exact = axisymmetric_exact(A, C, x0, T);
  std::vector<double> err;
  for (int k = 0; k < 5; ++k) {
    basin::RunInput in = torque_free_input(loop, x0, basin::Method::rk4, T);
    in.integrator.fixed_step = T / (50 << k);
    const auto r = basin::integrate_run(in);
    REQUIRE(r.n_steps == (50 << k));
    REQUIRE(r.t_end == T);
    err.push_back(max_abs_diff(r.x_final, exact));
  }
  for (int k = 0; k + 1 < 5; ++k) {
    INFO("errors " << err[k] << " -> " << err[k + 1]);
    CHECK(std::log2(err[k] / err[k + 1]) == Approx(4.0).margin(0.2));
  }
}
