// Early stopping (the V-level certificate and the dwell rule of run.cpp) must not change any
// run's result: over random samples, a run with both stop rules on and the same run integrated
// to the full horizon with both off give the same outcome and the bitwise same t_settle. The
// integration is deterministic and the stop rules only end it, so the two runs take exactly the
// same steps up to the early stop; this is checked too. (The 2000-sample version of this check
// is a study-level proof kept by the lead; this one is kept small to stay fast.)
#include <Eigen/Geometry>
#include <bit>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "run/run.hpp"
#include "support/test_rng.hpp"

namespace {

using basin::Law;
using basin::Mat3;
using basin::Outcome;
using basin::RunInput;
using basin::State;
using basin::Vec3;

using basin::test::TestRng;

// The reference case of docs/MODEL.md#reference-case (Θ = diag(4,5,6), ω0 = 1, kd = 1, K = 13, n =
// e3, m = e2), as a rigid full_state loop or as a gyrostat with Θ* = diag(4,5,6) and 0.1 axial
// inertia per wheel. Uniform attitudes, ω1 ~ N(0, 0.1²) per component, gyrostat H ~ N(0, 0.1²) per
// component.
RunInput sample(Law law, TestRng& rng) {
  RunInput in;
  in.plant.omega0 = 1.0;
  in.plant.inertia = Vec3(4.0, 5.0, 6.0).asDiagonal();
  in.control.law = law;
  in.control.n = Vec3::UnitZ();
  in.control.m = Vec3::UnitY();
  in.control.lambda = 13.0;
  in.control.kd = 1.0;
  in.control.model_inertia = in.plant.inertia;
  const Mat3 R = rng.rotation();
  const Vec3 w1 = rng.normal3(0.1);
  Vec3 H = Vec3::Zero();
  if (law == Law::gyrostat) {
    in.plant.has_wheels = true;
    in.plant.wheel_inertia = Vec3::Constant(0.1);
    H = rng.normal3(0.1);
  }
  in.x0 = basin::make_state(w1, R * in.control.n, R * in.control.m, H);
  in.integrator.method = basin::Method::dopri5;
  in.integrator.rtol = 1e-10;
  in.integrator.atol = 1e-12;
  in.integrator.t_final = 200.0;
  return in;
}

std::uint64_t bits(double v) {
  return std::bit_cast<std::uint64_t>(v);
}

void check_early_stop(Law law, std::uint64_t seed, int n_samples) {
  TestRng rng(seed);
  std::int64_t rhs_early = 0, rhs_full = 0;
  int counts[basin::kOutcomeCount] = {};
  for (int i = 0; i < n_samples; ++i) {
    RunInput in = sample(law, rng);
    in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = true;
    const auto early = basin::integrate_run(in);
    in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
    std::vector<std::pair<double, State>> traj;
    const auto full = basin::integrate_run(
        in, [&](const basin::ObservedStep& s) { traj.emplace_back(s.t, s.x); });
    INFO(basin::law_name(law) << " sample " << i << ": early " << basin::outcome_name(early.outcome)
                              << " t_settle " << early.t_settle << " t_end " << early.t_end
                              << "; full " << basin::outcome_name(full.outcome) << " t_settle "
                              << full.t_settle);
    REQUIRE(early.outcome == full.outcome);
    REQUIRE(bits(early.t_settle) == bits(full.t_settle));
    REQUIRE(early.certified == full.certified);
    REQUIRE(full.t_end == 200.0);
    REQUIRE(early.t_end <= full.t_end);
    // Same steps up to the stop: the full run passed through the early run's final state.
    bool found = false;
    for (const auto& [t, x] : traj) {
      if (t == early.t_end) {
        found = true;
        CHECK(x == early.x_final);
        break;
      }
    }
    CHECK(found);
    rhs_early += early.n_rhs;
    rhs_full += full.n_rhs;
    ++counts[static_cast<int>(full.outcome)];
  }
  std::printf("%s, %d samples:", basin::law_name(law), n_samples);
  for (int k = 0; k < basin::kOutcomeCount; ++k)
    if (counts[k] > 0) std::printf(" %s %d", basin::outcome_name(k), counts[k]);
  std::printf("; RHS evaluations per run: early stop %.0f, full horizon %.0f, ratio %.3f\n",
              static_cast<double>(rhs_early) / n_samples, static_cast<double>(rhs_full) / n_samples,
              static_cast<double>(rhs_early) / static_cast<double>(rhs_full));
}

}  // namespace

TEST_CASE("early stopping does not change outcomes or t_settle: full_state", "[run]") {
  check_early_stop(Law::full_state, 20240601, 200);
}

TEST_CASE("early stopping does not change outcomes or t_settle: gyrostat", "[run]") {
  check_early_stop(Law::gyrostat, 20240602, 200);
}
