// Outcome classification of one run (docs/MODEL.md#outcomes) on constructed cases whose right
// answer is known from the physics, in the nominal case: Θ = diag(4,5,6), ω0 = 1, kd = 1, K
// = 13, n = e3, m = e2, law full_state.
#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "dynamics/equilibria.hpp"
#include "run/odeint.hpp"
#include "run/run.hpp"
#include "support/test_rng.hpp"

namespace {

namespace odeint = boost::numeric::odeint;
using basin::ClosedLoop;
using basin::Law;
using basin::Mat3;
using basin::Method;
using basin::Outcome;
using basin::RunInput;
using basin::State;
using basin::Vec3;

using basin::test::TestRng;

const Vec3 kN = Vec3::UnitZ(), kM = Vec3::UnitY();

RunInput nominal(const State& x0, Method method = Method::dopri5, bool early_stop = true) {
  RunInput in;
  in.plant.omega0 = 1.0;
  in.plant.inertia = Vec3(4.0, 5.0, 6.0).asDiagonal();
  in.control.law = Law::full_state;
  in.control.n = kN;
  in.control.m = kM;
  in.control.lambda = 13.0;  // λ = K ω0²
  in.control.kd = 1.0;
  in.control.model_inertia = in.plant.inertia;
  in.x0 = x0;
  in.integrator.method = method;
  in.integrator.rtol = 1e-10;
  in.integrator.atol = 1e-12;
  in.integrator.t_final = 200.0;
  in.integrator.fixed_step = 1e-2;  // rk4 only
  in.convergence.stop_on_certificate = early_stop;
  in.convergence.stop_on_dwell = early_stop;
  return in;
}

State random_state(TestRng& rng, double omega_sigma) {
  const Mat3 R = rng.rotation();
  return basin::make_state(rng.normal3(omega_sigma), R * kN, R * kM);
}

double max_error(const State& x) {
  return std::max(basin::angle_between(basin::alpha_of(x), kN),
                  basin::angle_between(basin::beta_of(x), kM));
}

// An independent settling time: odeint's dense-output dopri5 at 1e-12; at every step whose end
// is inside the tolerance after a start outside, bisection on that step's dense interpolant
// (calc_state is only valid inside the current step, so the bisection is done on the spot).
double reference_t_settle(const ClosedLoop& loop, const State& x0, double tol, double t_final) {
  auto dense = odeint::make_dense_output(1e-12, 1e-12, odeint::runge_kutta_dopri5<State>());
  dense.initialize(x0, 0.0, 1e-3);
  bool inside_prev = max_error(x0) < tol;
  double last = inside_prev ? 0.0 : basin::kNaN;
  State x{};
  while (dense.current_time() < t_final) {
    auto [lo, hi] = dense.do_step(loop);
    const bool inside = max_error(dense.current_state()) < tol;
    if (inside && !inside_prev) {
      for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
        const double mid = 0.5 * (lo + hi);
        dense.calc_state(mid, x);
        (max_error(x) >= tol ? lo : hi) = mid;
      }
      last = lo;
    }
    inside_prev = inside;
  }
  return last;
}

}  // namespace

TEST_CASE("a run that starts on target is converged with t_settle = 0", "[run]") {
  // On the target at rest every torque term is exactly zero in floating point (Θ is diagonal
  // in the target axes), so the state never moves.
  const State x0 = basin::make_state(Vec3::Zero(), kN, kM);
  for (Method method : {Method::dopri5, Method::rkf78, Method::rk4}) {
    for (bool early : {true, false}) {
      const auto r = basin::integrate_run(nominal(x0, method, early));
      INFO(basin::method_name(method) << ", early stop " << early);
      CHECK(r.outcome == Outcome::converged);
      CHECK(r.t_settle == 0.0);
      CHECK(r.certified);  // V = 0 is below every positive certificate level
      CHECK(r.V0 == 0.0);
      CHECK(r.err_n_final == 0.0);
      CHECK(r.err_m_final == 0.0);
      CHECK(r.x_final == x0);
      CHECK(r.t_end == (early ? 0.0 : 200.0));
    }
  }
}

TEST_CASE("a run resting at alpha = n and beta = -m or another axis equilibrium is spurious",
          "[run]") {
  // (α, β) = (±n, ±m) at rest are all equilibria when Θ is diagonal in the target axes: every
  // torque in eq. (1.3)–(1.4) is a cross product of two parallel axis vectors and is exactly 0.
  // (n, −m) is the case; (−n, m) and (−n, −m) are the other two axis configurations.
  for (const auto& [a, b] :
       {std::pair{kN, Vec3(-kM)}, std::pair{Vec3(-kN), kM}, std::pair{Vec3(-kN), Vec3(-kM)}}) {
    const State x0 = basin::make_state(Vec3::Zero(), a, b);
    for (Method method : {Method::dopri5, Method::rkf78, Method::rk4}) {
      for (bool early : {true, false}) {
        RunInput in = nominal(x0, method, early);
        const auto r = basin::integrate_run(in);
        INFO(basin::method_name(method) << ", early stop " << early << ", alpha = " << a.transpose()
                                        << ", beta = " << b.transpose());
        CHECK(r.outcome == Outcome::spurious_equilibrium);
        CHECK(r.x_final == x0);  // stayed there, exactly
        CHECK(std::isnan(r.t_settle));
        CHECK_FALSE(r.certified);
        CHECK(std::max(r.err_n_final, r.err_m_final) == Approx(basin::kPi));
        // With early stopping the run ends as soon as it has rested for the dwell time.
        if (early) {
          CHECK(r.t_end >= in.convergence.dwell);
          CHECK(r.t_end < in.integrator.t_final);
        } else {
          CHECK(r.t_end == in.integrator.t_final);
        }
      }
    }
  }
}

TEST_CASE("an undamped libration (kd = 0) is not_settled", "[run]") {
  // With kd = 0 the exact-model V of eq. (1.5) is a first integral: V' = −kd|ω1|² = 0. A run
  // that starts at rest 20° away from the target has V ≡ V0, and V0 is far above the largest V
  // the state can have while it is inside the tolerance and at rest,
  //   V_in = ½θmax·rate_tol² + ½(3ω0²θmax + λ − ω0²θmin)·(2 sin(tol/2))²,
  // (2U ≤ 3ω0²θmax|α−n|² + (λ − ω0²θmin)|β−m|², |α−n| = 2 sin(err_n/2)), and above the
  // certificate level. So the run can neither be certified nor dwell on the target: it can
  // never be `converged`. It cannot be `spurious_equilibrium` either: V0 is below U at every
  // other relative equilibrium (c* = min U over them, from find_equilibria, whose Morse check
  // must pass; e.g. U(n, −m) = ½(λ − ω0²·5)·4 = 16), so the target is the only place in
  // {V ≤ V0} where the satellite could rest, and it cannot rest there: the motion is a
  // libration that never decays. The right outcome is therefore `not_settled`.
  TestRng rng(3);
  const Vec3 axis = rng.normal3(1.0).normalized();
  const Mat3 R = Eigen::AngleAxisd(20.0 * basin::kPi / 180.0, axis).toRotationMatrix();
  const State x0 = basin::make_state(Vec3::Zero(), R * kN, R * kM);
  const RunInput nom = nominal(x0);
  const basin::EquilibriaReport eq = basin::find_equilibria(nom.plant, nom.control);
  REQUIRE(eq.morse_ok);
  const double c_star = eq.c_star;
  REQUIRE(c_star <= 16.0);  // (n, −m) is one of the other equilibria
  for (Method method : {Method::dopri5, Method::rkf78, Method::rk4}) {
    for (bool early : {true, false}) {
      RunInput in = nominal(x0, method, early);
      in.control.kd = 0.0;
      const ClosedLoop loop(in.plant, in.control);
      const double V0 = loop.lyapunov(x0);
      const double s = 2.0 * std::sin(0.5 * in.convergence.angle_tol);
      const double V_in =
          0.5 * 6.0 * std::pow(in.convergence.rate_tol, 2) + 0.5 * (3.0 * 6.0 + 13.0 - 4.0) * s * s;
      REQUIRE(V0 > 1e3 * V_in);
      REQUIRE(V0 > 1e3 * basin::certificate_level(loop, in.convergence));
      REQUIRE(V0 < c_star);
      const auto r = basin::integrate_run(in);
      INFO(basin::method_name(method) << ", early stop " << early);
      CHECK(r.outcome == Outcome::not_settled);
      CHECK_FALSE(r.certified);
      CHECK(std::isnan(r.t_settle));
      CHECK(r.t_end == Approx(200.0));
      // V is conserved along the integration (rk4 at h = 0.01: O(h⁴) global error).
      CHECK(r.V_final == Approx(V0).epsilon(method == Method::rk4 ? 1e-6 : 1e-7));
    }
  }
}

TEST_CASE("absurd inputs give integrator_failure or diverged without throwing and fast", "[run]") {
  TestRng rng(4);
  const State xr = random_state(rng, 0.1);
  struct Absurd {
    const char* what;
    RunInput in;
  };
  std::vector<Absurd> cases;
  {
    RunInput in = nominal(xr);
    in.control.lambda = 1e30;  // K = 1e30: stiffness far beyond any step the budget allows
    cases.push_back({"K = 1e30", in});
  }
  {
    RunInput in = nominal(xr);
    in.control.kd = 1e30;  // damping time constant 1e-30 s
    cases.push_back({"kd = 1e30", in});
  }
  {
    RunInput in = nominal(xr);
    in.control.lambda = 1e30;
    in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
    cases.push_back({"K = 1e30, no early stop", in});
  }
  for (int k : {0, 4, 7}) {
    RunInput in = nominal(xr);
    in.x0[static_cast<std::size_t>(k)] = basin::kNaN;
    cases.push_back({"NaN in the initial state", in});
  }
  {
    RunInput in = nominal(xr);
    in.x0[8] = basin::kInf;
    cases.push_back({"Inf in the initial state", in});
  }
  {
    RunInput in = nominal(xr);
    in.integrator.max_steps = 3;
    cases.push_back({"max_steps = 3", in});
  }
  {
    RunInput in = nominal(xr, Method::rk4);
    in.integrator.max_steps = 3;
    cases.push_back({"max_steps = 3 (rk4)", in});
  }
  {
    RunInput in = nominal(basin::make_state(Vec3(1e8, -1e8, 1e8), kN, kM));
    cases.push_back({"|omega_rel| = 1.7e8 > rate_bound", in});
  }
  {
    RunInput in = nominal(xr);
    in.control.law = Law::gyrostat;
    in.plant.has_wheels = true;
    in.plant.wheel_inertia = Vec3::Constant(0.1);
    in.x0[9] = 1e300;  // wheel momentum 1e300: the first step overflows
    cases.push_back({"gyrostat, H = 1e300", in});
  }
  {
    RunInput in = nominal(xr, Method::rk4);
    in.control.lambda = 1e30;  // fixed step 0.01: explodes to Inf within a few steps
    cases.push_back({"K = 1e30 (rk4)", in});
  }
  for (Method method : {Method::dopri5, Method::rkf78}) {
    for (Absurd& c : cases) {
      if (c.in.integrator.method != Method::rk4) c.in.integrator.method = method;
      basin::RunResult r;
      const auto t0 = std::chrono::steady_clock::now();
      REQUIRE_NOTHROW(r = basin::integrate_run(c.in));
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      INFO(c.what << " (" << basin::method_name(c.in.integrator.method)
                  << "): " << basin::outcome_name(r.outcome) << " at t = " << r.t_end << " after "
                  << r.n_steps << " steps, " << r.n_rhs << " RHS, " << seconds << " s");
      CHECK((r.outcome == Outcome::integrator_failure || r.outcome == Outcome::diverged));
      CHECK(std::isnan(r.t_settle));
      CHECK_FALSE(r.certified);
      CHECK(seconds < 20.0);
      // And fast, not by burning the step budget: every rejected attempt shrinks the step by at
      // least 4 (0.2 on an odeint failure, 0.25 on a non-finite state), so from dt0 = 0.1 the
      // step falls below min_step = 2e-10 within ~15 attempts. 100 attempts of at most 13 RHS
      // evaluations each (rkf78) bound every case here.
      CHECK(r.n_rhs <= 13 * (std::min<std::int64_t>(c.in.integrator.max_steps, 100) + 1));
    }
  }
}

TEST_CASE("typical random runs converge and are certified with t_settle > 0", "[run]") {
  // Uniform attitudes and ω1 ~ N(0, 0.1²) per component in the nominal case, where K = 13 is
  // above the seed's 2·max(A, B, C) = 12; all of these runs reach the target.
  TestRng rng(1979);
  for (int i = 0; i < 10; ++i) {
    const State x0 = random_state(rng, 0.1);
    for (Method method : {Method::dopri5, Method::rkf78}) {
      const auto r = basin::integrate_run(nominal(x0, method));
      INFO("sample " << i << ", " << basin::method_name(method) << ": "
                     << basin::outcome_name(r.outcome) << ", err0 = " << max_error(x0));
      REQUIRE(max_error(x0) > 0.1);
      CHECK(r.outcome == Outcome::converged);
      CHECK(r.certified);
      CHECK(r.t_settle > 0.0);
      CHECK(r.t_settle <= r.t_end);
      CHECK(r.t_end < 200.0);  // stopped early by the certificate
      CHECK(r.V_final < r.V0);
      CHECK(std::max(r.err_n_final, r.err_m_final) < 0.1 * basin::kPi / 180.0);
      CHECK(r.n_steps > 0);
      CHECK(r.n_rhs > r.n_steps);
    }
  }
}

TEST_CASE("t_settle is the last tolerance crossing located as accurately as the integration",
          "[run]") {
  // The run locates the crossing inside its last step by re-stepping from the step's start.
  // Compared with an independent dense-output solution at 1e-12, the located time may only be
  // off by the angle error of the integration at rtol 1e-10 (~1e-10 rad) divided by the rate at
  // which the error angle shrinks there (~1e-4 rad/s), i.e. ~1e-6 s, which we allow (observed:
  // ~1e-8 s). A fault in the refinement shifts it by far more: re-using the cached
  // first-same-as-last derivative of dopri5 for every bisection trial (fixed in run.cpp) put
  // t_settle off by up to 3e-4 s.
  TestRng rng(77);
  double worst = 0.0;
  for (int i = 0; i < 8; ++i) {
    const State x0 = random_state(rng, 0.1);
    const RunInput in0 = nominal(x0);
    const ClosedLoop loop(in0.plant, in0.control);
    const double ref = reference_t_settle(loop, x0, in0.convergence.angle_tol, 200.0);
    REQUIRE(ref > 0.0);
    for (Method method : {Method::dopri5, Method::rkf78}) {
      for (bool early : {true, false}) {
        const auto r = basin::integrate_run(nominal(x0, method, early));
        REQUIRE(r.outcome == Outcome::converged);
        INFO("sample " << i << ", " << basin::method_name(method) << ", early " << early
                       << ": t_settle " << r.t_settle << ", reference " << ref);
        worst = std::max(worst, std::abs(r.t_settle - ref));
        CHECK(r.t_settle == Approx(ref).epsilon(0.0).margin(1e-6));
      }
    }
  }
  std::printf("max |t_settle - reference| = %.3g s\n", worst);
}

TEST_CASE("the per-run wall-clock limit applies to every method (rk4 too)", "[run]") {
  // An undamped run (kd = 0 never settles) with a tiny step would take minutes; a limit of
  // 1 ms must end it as `timeout` long before its horizon.
  TestRng rng(7);
  for (Method method : {Method::dopri5, Method::rkf78, Method::rk4}) {
    INFO("method " << basin::method_name(method));
    RunInput in = nominal(random_state(rng, 0.1), method, false);
    in.control.kd = 0.0;
    in.integrator.t_final = 1e6;
    in.integrator.fixed_step = 1e-3;
    in.integrator.rtol = 1e-13;
    in.integrator.atol = 1e-15;
    in.integrator.max_steps = std::int64_t{1} << 40;
    in.integrator.max_wall_seconds = 1e-3;
    const basin::RunResult r = basin::integrate_run(in);
    CHECK(r.outcome == Outcome::timeout);
    CHECK(r.t_end < in.integrator.t_final);
  }
}
