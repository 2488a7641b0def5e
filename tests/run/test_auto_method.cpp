// method = "auto" (run/steppers.hpp, auto_method): its choice is a pure function of the
// tolerances, and a run with it decides the same outcome as a tight-tolerance reference run to
// the full horizon (rkf78, rtol 1e-13, early stop off) for every law, on random samples of the
// reference case; converged runs also agree on t_settle to 1e-4 s, except at most one in 20: a
// run whose error swings back up to just about the tolerance late (it grazes 0.1°) may count
// that swing as a crossing at one tolerance and not at the other (seen: one in 60 per law, 2 s
// apart). Pinned methods are left alone.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <string>

#include "dynamics/closed_loop.hpp"
#include "run/run.hpp"
#include "run/steppers.hpp"
#include "support/test_rng.hpp"

namespace {

using basin::Law;
using basin::Method;
using basin::RunInput;
using basin::Vec3;

// The reference case (Θ = diag(4,5,6), ω0 = 1, kd = 1, K = 13, n = e3, m = e2), uniform
// attitudes, ω1 ~ N(0, 0.1²); the gyrostat with 0.1 axial inertia per wheel and H ~ N(0, 0.1²).
RunInput sample(Law law, basin::test::TestRng& rng) {
  RunInput in;
  in.plant.omega0 = 1.0;
  in.plant.inertia = Vec3(4.0, 5.0, 6.0).asDiagonal();
  in.control.law = law;
  in.control.n = Vec3::UnitZ();
  in.control.m = Vec3::UnitY();
  in.control.lambda = 13.0;
  in.control.kp = 13.0;
  in.control.kd = 1.0;
  in.control.model_inertia = in.plant.inertia;
  const basin::Mat3 R = rng.rotation();
  const Vec3 w1 = rng.normal3(0.1);
  Vec3 H = Vec3::Zero();
  if (law == Law::gyrostat) {
    in.plant.has_wheels = true;
    in.plant.wheel_inertia = Vec3::Constant(0.1);
    H = rng.normal3(0.1);
  }
  in.x0 = basin::make_state(w1, R * in.control.n, R * in.control.m, H);
  in.integrator.method = Method::auto_;
  in.integrator.rtol = 1e-10;
  in.integrator.atol = 1e-12;
  in.integrator.t_final = 200.0;
  return in;
}

}  // namespace

TEST_CASE("auto: the choice is a pure function of the tolerances, law and plant kind",
          "[run][auto]") {
  for (const Law law : {Law::full_state, Law::rate_free, Law::gyrostat, Law::quaternion_pd}) {
    CHECK(basin::auto_method(1e-10, 1e-12, law, true) == Method::dop853);
    CHECK(basin::auto_method(1e-10, 1e-12, law, false) == Method::dop853);
    CHECK(basin::auto_method(1e-3, 1e-6, law, true) == Method::dop853);
    CHECK(basin::auto_method(1e-2, 1e-6, law, true) == Method::dopri5);
  }
  RunInput in;
  in.integrator.method = Method::auto_;
  in.integrator.rtol = 1e-10;
  CHECK(basin::resolved_method(in) == Method::dop853);
  for (const Method pinned : {Method::dopri5, Method::rkf78, Method::cash_karp54, Method::rk4}) {
    in.integrator.method = pinned;
    CHECK(basin::resolved_method(in) == pinned);
  }
}

TEST_CASE("auto: the same outcomes as a tight-tolerance full-horizon reference", "[run][auto]") {
  constexpr int kSamples = 60;
  for (const Law law : {Law::full_state, Law::rate_free, Law::gyrostat, Law::quaternion_pd}) {
    basin::test::TestRng rng(20261217 + static_cast<int>(law));
    int agree = 0, converged = 0;
    int settle_apart = 0;
    for (int i = 0; i < kSamples; ++i) {
      const RunInput in = sample(law, rng);
      const basin::RunResult a = basin::integrate_run(in);
      RunInput ref = in;
      ref.integrator.method = Method::rkf78;
      ref.integrator.rtol = 1e-13;
      ref.integrator.atol = 1e-15;
      ref.convergence.stop_on_certificate = ref.convergence.stop_on_dwell = false;
      const basin::RunResult b = basin::integrate_run(ref);
      INFO(basin::law_name(law) << " sample " << i << ": auto " << basin::outcome_name(a.outcome)
                                << ", reference " << basin::outcome_name(b.outcome));
      CHECK(a.outcome == b.outcome);
      if (a.outcome == b.outcome) ++agree;
      if (a.outcome == basin::Outcome::converged && b.outcome == basin::Outcome::converged) {
        ++converged;
        const double d = std::abs(a.t_settle - b.t_settle);
        if (d > 1e-4) {
          ++settle_apart;
          UNSCOPED_INFO(basin::law_name(law)
                        << " sample " << i << ": t_settle " << a.t_settle << " vs " << b.t_settle);
        }
      }
    }
    INFO(basin::law_name(law) << ": " << agree << "/" << kSamples << " agree, " << converged
                              << " converged, " << settle_apart << " t_settle apart");
    CHECK(settle_apart <= kSamples / 20);
  }
}
