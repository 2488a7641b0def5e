// The dispersion audit (study/audit.hpp, docs/MODEL.md#the-dispersion-audit): the keys it
// lists, that a key no model reads is caught (a planted one, and a gain the chosen law ignores),
// that a limit the drawn values never reach is still found to reach the model by a second move,
// and that its perturbation hook moves one drawn value and nothing else.
#include <catch2/catch.hpp>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "perturb/registry.hpp"
#include "study/audit.hpp"
#include "study/sample.hpp"
#include "support/scratch.hpp"

using namespace basin;

namespace {

const char* kDispersed = R"(
[study]
name = "audit"
samples = 4
seed = 5

[plant]
model = "rigid"
inertia = [{ dist = "uniform", low = 4.0, high = 4.5 }, 5.0, 6.0]
inertia_misalignment_deg = { dist = "normal", mean = 0.0, sigma = 2.0 }

[control]
law = "full_state"
K_rel = { dist = "choice", values = [2.5, 3.0] }
kd = { dist = "lognormal", median = 1.0, sigma_log = 0.3 }

[initial]
attitude = "uniform"
omega_rel = [{ dist = "normal", mean = 0.0, sigma = 0.1 }, 0.0, 0.0]

[disturbance]
torque_body = [0.0, { dist = "normal", mean = 0.0, sigma = 0.01 }, 0.0]

[integrator]
t_final = 20.0
)";

StudyConfig audited(const std::string& text) {
  return audit_config(parse_study_config(text, "audit.toml"), 10.0);
}

std::vector<std::string> names(const std::vector<AuditKey>& keys) {
  std::vector<std::string> out;
  for (const AuditKey& k : keys) out.push_back(k.key);
  return out;
}

}  // namespace

TEST_CASE("the audit lists every dispersed key, component by component, and finds each live") {
  const StudyConfig cfg = audited(kDispersed);
  CHECK(cfg.integrator.t_final == 10.0);
  const std::vector<AuditKey> keys = audit_keys(cfg);
  CHECK(names(keys) == std::vector<std::string>{"plant.inertia.x", "plant.inertia_misalignment_deg",
                                                "control.K_rel", "control.kd",
                                                "initial.omega_rel.x", "initial.attitude",
                                                "disturbance.torque_body.y"});
  for (const AuditKey& k : keys) CHECK(k.moves.size() >= 2);
  const AuditReport report = run_audit(cfg, keys);
  CHECK(report.passed());
  for (const AuditKeyResult& r : report.keys) {
    INFO(r.key);
    CHECK(r.moves_tried >= 1);
    CHECK_FALSE(r.changed_by.empty());
  }
}

TEST_CASE("the audit catches a planted key that no model reads, and a live one beside it") {
  const StudyConfig cfg = audited(kDispersed);
  std::vector<AuditKey> keys;
  // Planted: its moves change something the runs never read (the study's name).
  AuditKey planted{"test.planted", "a", {}};
  for (const char* name : {"b", "c"}) {
    planted.moves.push_back({name, [cfg, name]() {
                               StudyConfig c = cfg;
                               c.name = name;
                               return std::optional<RunInput>(draw_sample(c, 0));
                             }});
  }
  keys.push_back(planted);
  // Live: the same structure, moving the initial rate.
  keys.push_back({"test.live", "-", {{"omega_rel + 0.01", [cfg]() {
                                        RunInput in = draw_sample(cfg, 0);
                                        in.x0[0] += 0.01;
                                        return std::optional<RunInput>(in);
                                      }}}});
  // A move that is not possible is skipped, not counted.
  keys.push_back({"test.unmovable", "-", {{"none", [] { return std::optional<RunInput>(); }}}});
  const AuditReport report = run_audit(cfg, keys);
  REQUIRE(report.keys.size() == 3);
  CHECK(report.keys[0].dead());
  CHECK(report.keys[0].moves_tried == 2);  // both moves tried before it is called dead
  CHECK_FALSE(report.keys[1].dead());
  CHECK(report.keys[2].moves_tried == 0);
  CHECK_FALSE(report.keys[2].dead());  // not known to be dead: not known to be live either
  CHECK(report.dead() == std::vector<std::string>{"test.planted"});
  CHECK(report.unmoved() == std::vector<std::string>{"test.unmovable"});
  CHECK_FALSE(report.passed());
  const std::string text = describe_audit(report);
  CHECK(text.find("never reach the model: test.planted\n") != std::string::npos);
  CHECK(text.find("could not be moved: test.unmovable\n") != std::string::npos);
}

TEST_CASE("a gain the chosen law does not read is dead: control.K under quaternion_pd with kp") {
  // quaternion_pd takes its stiffness from control.kp when the study gives it; K (λ = K ω0²)
  // then reaches no term of its torque, and no output of the run but the seed's V, which the
  // audit leaves out for a law without it (same_outputs).
  const StudyConfig cfg = audited(R"(
[study]
seed = 3
[plant]
model = "rigid"
[control]
law = "quaternion_pd"
kp = 2.0
kd = { dist = "uniform", low = 2.0, high = 3.0 }
K = { dist = "uniform", low = 10.0, high = 20.0 }
[integrator]
t_final = 10.0
)");
  const AuditReport report = run_audit(cfg, audit_keys(cfg));
  CHECK(report.dead() == std::vector<std::string>{"control.K"});
  for (const AuditKeyResult& r : report.keys)
    if (r.key == "control.K") CHECK(r.moves_tried >= 2);
  // V0 does differ: it is the seed's V, with λ.
  RunInput moved = draw_sample(cfg, 0);
  moved.control.lambda *= 2.0;
  const RunResult a = integrate_run(draw_sample(cfg, 0)), b = integrate_run(moved);
  CHECK(a.V0 != b.V0);
  CHECK(same_outputs(a, b, /*with_lyapunov=*/false));
  CHECK_FALSE(same_outputs(a, b));
}

TEST_CASE("a perturbation parameter that reaches no term is dead: a phase without amplitude") {
  // disturbance.torque_periodic.phase_deg sets the phase of amplitude_i cos(u + phase_i): with a
  // zero amplitude it multiplies nothing, while the constant torque beside it acts.
  const StudyConfig cfg = audited(R"(
[plant]
model = "rigid"
[disturbance]
torque_body = [{ dist = "uniform", low = 0.0, high = 0.01 }, 0.0, 0.0]
torque_periodic = { amplitude = [0.0, 0.0, 0.0], phase_deg = [0.0, { dist = "uniform", low = 0.0, high = 90.0 }, 0.0] }
[integrator]
t_final = 10.0
)");
  const AuditReport report = run_audit(cfg, audit_keys(cfg));
  CHECK(report.dead() == std::vector<std::string>{"disturbance.torque_periodic.phase_deg.y"});
  for (const AuditKeyResult& r : report.keys) {
    INFO(r.key);
    if (r.dead()) CHECK(r.moves_tried == 5);  // Φ(1), Φ(3.5), ±1 %, v/1000
  }
}

TEST_CASE("a limit the drawn values never reach is found live by a move beyond them") {
  // torque_max of 50 to 100 N·m never binds on this loop (its torques are below 10 N·m): the
  // quantile moves leave the run unchanged, the probe v/1000 binds.
  const StudyConfig cfg = audited(R"(
[plant]
model = "rigid"
[control]
law = "full_state"
[actuator]
torque_max = { dist = "uniform", low = 50.0, high = 100.0 }
[integrator]
t_final = 10.0
)");
  const std::vector<AuditKey> keys = audit_keys(cfg);
  const AuditReport report = run_audit(cfg, keys);
  REQUIRE(report.keys.back().key == "actuator.torque_max");
  CHECK_FALSE(report.keys.back().dead());
  CHECK(report.keys.back().moves_tried == 5);
  CHECK(report.keys.back().changed_by.find("v/1000") != std::string::npos);
}

TEST_CASE("a perturbation override replaces one drawn value and leaves every other draw") {
  const StudyConfig cfg = parse_study_config(R"(
[plant]
model = "rigid"
[control]
period = { dist = "uniform", low = 0.1, high = 0.2 }
[sensor]
attitude_noise_deg = { dist = "uniform", low = 0.1, high = 0.2 }
rate_bias = { dist = "normal", mean = 0.0, sigma = 1e-3 }
[disturbance]
torque_body = { dist = "normal", mean = 0.0, sigma = 0.01 }
)",
                                             "override.toml");
  RunRecord plain, moved;
  (void)make_perturbations(cfg, 7, plain.perturbation);
  double drawn = 0.0;
  const ParamOverride o{"sensor.rate_bias", 1, 42.0, &drawn};
  (void)make_perturbations(cfg, 7, moved.perturbation, &o);
  int changed = 0;
  for (std::size_t i = 0; i < kPerturbationSlots; ++i) {
    if (std::memcmp(&plain.perturbation[i], &moved.perturbation[i], sizeof(double)) == 0) continue;
    ++changed;
    CHECK(moved.perturbation[i] == 42.0);
    CHECK(plain.perturbation[i] == drawn);
  }
  CHECK(changed == 1);
}

TEST_CASE("the keys a case table fixes are audited by the cells of other rows") {
  // quaternion_pd with kp: control.K reaches no term (above), also when the table fixes it; the
  // phase of a zero amplitude neither. Every other column reaches the model, the attitude's four
  // as one key, the products of inertia included.
  const test::Scratch dir("basin_audit_cases");
  std::ofstream(dir.file("cases.csv"))
      << "control.K,control.kd,plant.inertia.x,plant.inertia_products.z,initial.attitude.q0,"
         "initial.attitude.q1,initial.attitude.q2,initial.attitude.q3,"
         "disturbance.torque_periodic.phase_deg.y,disturbance.torque_body.x\n"
         "13,2.0,4.0,0.1,1,0,0,0,10,0.001\n"
         "20,2.5,4.4,-0.2,0.8,0.6,0,0,50,0.002\n"
         "20,2.5,4.4,-0.2,0.8,0.6,0,0,50,0.002\n";
  std::ofstream(dir.file("study.toml")) << R"(
[study]
seed = 3
[plant]
model = "rigid"
inertia_products = [0.0, 0.0, { dist = "uniform", low = -0.3, high = 0.3 }]
[control]
law = "quaternion_pd"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
kp = 2.0
kd = { dist = "uniform", low = 2.0, high = 3.0 }
K = 13.0
[initial]
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.05 }
[disturbance]
torque_body = [0.0, 0.0, 0.0]
torque_periodic = { amplitude = [0.0, 0.0, 0.0], phase_deg = [0.0, 0.0, 0.0] }
[integrator]
t_final = 10.0
[cases]
file = "cases.csv"
)";
  const StudyConfig cfg = audit_config(read_study_config(dir.file("study.toml")), 10.0);
  REQUIRE(cfg.cases);
  const std::vector<AuditKey> keys = audit_keys(cfg);
  // The drawn rates first (no column fixes them), then the table's columns in its order.
  CHECK(names(keys) == std::vector<std::string>{
                           "initial.omega_rel.x", "initial.omega_rel.y", "initial.omega_rel.z",
                           "control.K", "control.kd", "plant.inertia.x", "plant.inertia_products.z",
                           "initial.attitude", "disturbance.torque_periodic.phase_deg.y",
                           "disturbance.torque_body.x"});
  for (const AuditKey& k : keys) {
    INFO(k.key);
    // Rows 1 and 2 are equal: a key of the table has one other value to move to.
    if (k.key.rfind("initial.omega_rel", 0) != 0) CHECK(k.moves.size() == 1);
  }
  const AuditReport report = run_audit(cfg, keys);
  CHECK(report.dead() ==
        std::vector<std::string>{"control.K", "disturbance.torque_periodic.phase_deg.y"});
  CHECK(report.unmoved().empty());
}
