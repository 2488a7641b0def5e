// The failure conditions of `basin estimate --failure` and their scores (study/failure.hpp,
// docs/STATISTICS.md#failure-scores): units, refusals, the sign convention (failed exactly
// when g >= 0), strict and non-strict bounds, NaN metrics and the outcome proxy.
#include <catch2/catch.hpp>
#include <cmath>

#include "io/config_reader.hpp"
#include "model/math.hpp"
#include "study/failure.hpp"

using namespace basin;

namespace {

StudyConfig cfg() {
  return parse_study_config(
      "[orbit]\nomega0 = 0.001\n[integrator]\nt_final = 1000.0\n[convergence]\nangle_tol_deg = "
      "0.5\n",
      "f.toml");
}

}  // namespace

TEST_CASE("failure conditions read their metric, bound and unit", "[failure]") {
  const StudyConfig c = cfg();
  FailureCondition f = parse_failure("t_settle > 300 s", c);
  CHECK(f.metric == "t_settle");
  CHECK(f.op == ">");
  CHECK(f.bound == 300.0);
  CHECK(parse_failure("t_settle>=2 orbit", c).bound == Approx(2 * 2 * kPi / 0.001));
  CHECK(parse_failure("  t_settle <= 5 min ", c).bound == 300.0);
  CHECK(parse_failure("err_n_max_window > 0.1 deg", c).bound == Approx(0.1 * kPi / 180));
  CHECK(parse_failure("torque_peak > 20 mN*m", c).bound == Approx(0.02));
  CHECK(parse_failure("omega_rel_max > 1 deg/s", c).bound == Approx(kPi / 180));
  CHECK(parse_failure("saturated_fraction > 10 %", c).bound == Approx(0.1));
  CHECK(parse_failure("saturated_fraction > 0.1", c).bound == 0.1);
  CHECK(parse_failure("wheel_momentum_peak > 0.02 N*m*s", c).bound == 0.02);
  CHECK(parse_failure("outcome != converged", c).outcome);
  for (const char* bad : {"t_settle > 300", "t_settle > 300 deg", "t_settl > 3 s", "t_settle = 3 s",
                          "outcome != diverged", "t_settle > nan s", ""}) {
    INFO(bad);
    CHECK_THROWS_AS(parse_failure(bad, c), ConfigError);
  }
  try {
    (void)parse_failure("torque_peak > 1 s", c);
  } catch (const ConfigError& e) {
    CHECK_THAT(e.what(), Catch::Contains("N*m"));
  }
}

TEST_CASE("the score is a signed margin: failed exactly when g >= 0", "[failure]") {
  const StudyConfig c = cfg();
  RunOutputs o;
  o.outcome = Outcome::converged;
  const FailureCondition gt = parse_failure("t_settle > 300 s", c);
  const FailureCondition ge = parse_failure("t_settle >= 300 s", c);
  const FailureCondition lt = parse_failure("control_effort < 2 N*m*s", c);
  o.t_settle = 450.0;
  CHECK(failure_score(gt, o, c) == Approx(0.5));
  o.t_settle = 150.0;
  CHECK(failure_score(gt, o, c) == Approx(-0.5));
  o.t_settle = 300.0;  // the bound itself: failed for >=, not for >
  CHECK(failure_score(gt, o, c) < 0.0);
  CHECK(failure_score(ge, o, c) >= 0.0);
  o.t_settle = kNaN;  // did not converge: the worst value
  CHECK(failure_score(gt, o, c) == 1.0);
  o.control_effort = 1.0;
  CHECK(failure_score(lt, o, c) == Approx(0.5));
  o.control_effort = 3.0;
  CHECK(failure_score(lt, o, c) == Approx(-0.5));
  o.torque_peak[0] = 1.0;
  o.torque_peak[1] = 4.0;
  o.torque_peak[2] = 2.0;
  CHECK(failure_metric(parse_failure("torque_peak > 3 N*m", c), o) == 4.0);
}

TEST_CASE("the outcome condition's proxy is continuous on the safe side", "[failure]") {
  const StudyConfig c = cfg();
  const FailureCondition f = parse_failure("outcome != converged", c);
  RunOutputs o;
  o.outcome = Outcome::converged;
  o.t_settle = 250.0;
  CHECK(failure_score(f, o, c) == Approx(-0.75));
  o.t_settle = 1000.0;  // settles only at the horizon: at the boundary, still safe
  CHECK(failure_score(f, o, c) < 0.0);
  CHECK(failure_score(f, o, c) > -1e-300);
  o.outcome = Outcome::not_settled;
  o.err_n_final = 0.25 * c.convergence.angle_tol;
  o.err_m_final = 2.0 * c.convergence.angle_tol;
  CHECK(failure_score(f, o, c) == Approx(2.0));
  o.err_n_final = o.err_m_final = 0.0;
  CHECK(failure_score(f, o, c) == 0.0);  // failed all the same
  o.err_n_final = o.err_m_final = kNaN;
  CHECK(failure_score(f, o, c) == 1.0);
}
