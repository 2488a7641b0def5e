// basin falsify (study/falsify.hpp): on a space of principal targets it finds exactly the
// designs of the analytic condition Θl > 2Θn (docs/THEOREM.md §3) and measures a large spurious
// basin; on a safe space (near-spherical bodies) it finds nothing; 1 and 2 threads give the
// same report; the refinement stays inside the space.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <string>

#include "io/config_reader.hpp"
#include "study/falsify.hpp"

using namespace basin;

namespace {

// A study over `plant` and `control` lines, law (1.4), uniform attitudes, exact model.
StudyConfig study(const std::string& plant, const std::string& control) {
  const std::string text = R"([study]
name = "falsify_test"
seed = 31
[orbit]
omega0 = 1.0
[plant]
)" + plant + R"(
[control]
law = "full_state"
model_inertia = "exact"
kd = 1.0
)" + control + R"(
[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }
[integrator]
t_final = 400
)";
  return parse_study_config(text, "falsify_test.toml");
}

FalsifyOptions options(std::uint64_t configs, std::uint64_t runs, std::uint64_t refine,
                       int threads) {
  FalsifyOptions o;
  o.spec.configs = configs;
  o.spec.runs_per_config = runs;
  o.spec.refine = refine;
  o.spec.refine_designs = 2;
  o.spec.fresh_runs = 100;
  o.threads = threads;
  o.quiet = true;
  return o;
}

double moment_along(const Design& d, const Vec3& axis) {
  return axis.dot(d.moments.asDiagonal() * axis);
}

bool same_bits(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0;
}

}  // namespace

TEST_CASE("falsify: principal targets, the counterexamples are exactly Θl > 2Θn", "[falsify]") {
  const StudyConfig cfg = study(R"(inertia = { dist = "uniform", low = 0.05, high = 1.0 })",
                                "target = \"principal\"\nK_rel = { dist = \"uniform\", low = "
                                "2.05, high = 3.0 }");
  const FalsifyReport rep = falsify(cfg, options(120, 40, 0, 2));
  REQUIRE(rep.designs.size() == 120);
  std::uint64_t predicted = 0;
  for (const DesignResult& r : rep.designs) {
    const Design& d = r.design;
    const double tn = moment_along(d, d.n), tl = moment_along(d, d.n.cross(d.m));
    INFO("sample " << r.sample << " Θn " << tn << " Θl " << tl);
    CHECK(d.K > 2.0 * d.moments.maxCoeff());            // (1.19) holds in the whole space
    if (std::abs(tl - 2.0 * tn) < 1e-3 * tl) continue;  // too near the bifurcation
    const bool condition = tl > 2.0 * tn;
    predicted += condition ? 1 : 0;
    CHECK(r.violates_census == condition);
    CHECK(r.target_stable);
    if (condition) {
      // The one stable spurious equilibrium is (−n, m), at U = 6 ω0² Θn.
      REQUIRE(r.stable_spurious.size() == 1);
      CHECK((r.stable_spurious[0].alpha + d.n).norm() < 1e-6);
      CHECK((r.stable_spurious[0].beta - d.m).norm() < 1e-6);
      CHECK(r.stable_spurious[0].U == Approx(6.0 * tn).epsilon(1e-8));
      CHECK(r.runs == 40);
    } else {
      CHECK(r.stable_spurious.empty());
      CHECK(r.runs == 0);  // the census screens it out
    }
  }
  CHECK(predicted >= 10);
  CHECK(rep.violating >= predicted);
  CHECK(rep.counterexamples >= 5);
  // Ranked by severity; the worst loses a large share of the runs, also on fresh runs.
  for (std::size_t i = 1; i < rep.designs.size(); ++i)
    CHECK(rep.designs[i - 1].severity >= rep.designs[i].severity);
  REQUIRE(rep.has_worst);
  CHECK(rep.worst.spurious_fraction > 0.2);
  CHECK(rep.worst_fresh.runs == 100);
  CHECK(rep.worst_fresh.spurious_fraction > 0.2);
  CHECK(rep.worst_fresh.ci_low > 0.0);
}

TEST_CASE("falsify: a safe space (near-spherical bodies, random targets) has no counterexample",
          "[falsify]") {
  const StudyConfig cfg = study(R"(inertia = { dist = "uniform", low = 0.9, high = 1.1 })",
                                "target = \"random\"\nK_rel = { dist = \"uniform\", low = 2.05, "
                                "high = 4.0 }");
  const FalsifyReport rep = falsify(cfg, options(150, 20, 5, 2));
  CHECK(rep.violating == 0);
  CHECK(rep.counterexamples == 0);
  CHECK_FALSE(rep.has_worst);
  for (const DesignResult& r : rep.designs) {
    CHECK(r.target_stable);
    CHECK(r.stable_spurious.empty());
    CHECK(r.n_minima == 1);
  }
  // The claim p_converged >= 0.9 measures every design: all runs converge.
  FalsifyOptions o = options(10, 20, 0, 2);
  o.spec.claim = FalsifyClaim::p_converged;
  o.spec.p = 0.9;
  const FalsifyReport pc = falsify(cfg, o);
  CHECK(pc.measured == 10);
  CHECK(pc.counterexamples == 0);
  for (const DesignResult& r : pc.designs) CHECK(r.converged == r.runs);
}

TEST_CASE("falsify: 1 and 2 threads give the same report, refinement included", "[falsify]") {
  const StudyConfig cfg = study(R"(inertia = { dist = "uniform", low = 0.02, high = 1.0 })",
                                "target = \"random\"\nK_rel = { dist = \"uniform\", low = 2.05, "
                                "high = 3.0 }");
  const FalsifyReport a = falsify(cfg, options(150, 30, 6, 1));
  const FalsifyReport b = falsify(cfg, options(150, 30, 6, 2));
  REQUIRE(a.designs.size() == b.designs.size());
  REQUIRE(a.violating > 0);
  for (std::size_t i = 0; i < a.designs.size(); ++i) {
    const DesignResult &x = a.designs[i], &y = b.designs[i];
    CHECK(x.sample == y.sample);
    CHECK(x.refined == y.refined);
    for (int k = 0; k < 3; ++k) {
      CHECK(same_bits(x.design.moments[k], y.design.moments[k]));
      CHECK(same_bits(x.design.n[k], y.design.n[k]));
      CHECK(same_bits(x.design.m[k], y.design.m[k]));
    }
    CHECK(same_bits(x.design.K, y.design.K));
    CHECK(x.n_equilibria == y.n_equilibria);
    CHECK(x.converged == y.converged);
    CHECK(x.spurious == y.spurious);
  }
  CHECK(a.worst_fresh.converged == b.worst_fresh.converged);
  // The refined designs stay in the space: physical moments in [0.02, 1], K_rel in [2.05, 3].
  for (const DesignResult& r : a.designs) {
    if (!r.refined) continue;
    CHECK(physical_principal_moments(r.design.moments));
    CHECK(r.design.moments.minCoeff() >= 0.02);
    CHECK(r.design.moments.maxCoeff() <= 1.0);
    const double k_rel = r.design.K / r.design.moments.maxCoeff();
    CHECK(k_rel >= 2.05 - 1e-12);
    CHECK(k_rel <= 3.0 + 1e-12);
    CHECK(std::abs(r.design.n.norm() - 1.0) < 1e-12);
    CHECK(std::abs(r.design.n.dot(r.design.m)) < 1e-12);
  }
}

TEST_CASE("falsify: spaces it cannot search are refused", "[falsify]") {
  StudyConfig cfg = study("inertia = [1.0, 2.0, 2.5]", "n = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]");
  cfg.model_inertia.kind = ModelInertiaSpec::Kind::nominal;
  CHECK_THROWS_AS(falsify(cfg, options(2, 2, 0, 1)), ConfigError);
}
