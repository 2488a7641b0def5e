// The config schema (io/config_schema.hpp) round-trips every key: for each declared key a study
// sets it to a value other than its default; the reader must take it (the key's text differs
// from the default study's), and the resolved config written from the result must read back to
// a study with every field's text equal. A key without an example below fails the test, so a
// new key gets its round trip checked with it.
#include <catch2/catch.hpp>
#include <map>
#include <set>
#include <string>

#include "io/config_fields.hpp"
#include "io/config_reader.hpp"
#include "io/config_schema.hpp"
#include "io/config_writer.hpp"

using namespace basin;

namespace {

const std::string kBase = "[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n";

// Per key: the TOML lines that set it (with what it needs), replacing the base where given.
struct Example {
  std::string toml;
  bool replaces_base = false;
};

const std::map<std::string, Example>& examples() {
  static const std::map<std::string, Example> e = {
      {"study.name", {"[study]\nname = \"other\"\n"}},
      {"study.samples", {"[study]\nsamples = 17\n"}},
      {"study.seed", {"[study]\nseed = 99\n"}},
      {"study.confidence", {"[study]\nconfidence = 0.9\n"}},
      {"orbit.omega0", {"[orbit]\nomega0 = 0.5\n"}},
      {"orbit.eccentricity", {"[orbit]\neccentricity = 0.1\n"}},
      {"orbit.true_anomaly0_deg", {"[orbit]\ntrue_anomaly0_deg = 33.3\n"}},
      {"plant.model", {"[plant]\nmodel = \"gyrostat\"\nwheel_inertia = [0.1, 0.1, 0.1]\n"}},
      {"plant.inertia",
       {"[plant]\ninertia = [4.5, { dist = \"uniform\", low = 4.9, high = 5.1 }, 6.0]\n"}},
      {"plant.inertia_misalignment_deg", {"[plant]\ninertia_misalignment_deg = 2.5\n"}},
      {"plant.inertia_products",
       {"[plant]\ninertia_products = [0.1, { dist = \"normal\", mean = 0.0, sigma = 0.05 }, "
        "-0.2]\n"}},
      {"plant.wheel_inertia", {"[plant]\nmodel = \"gyrostat\"\nwheel_inertia = [0.1, 0.2, 0.1]\n"}},
      {"plant.wheel_momentum0",
       {"[plant]\nmodel = \"gyrostat\"\nwheel_inertia = [0.1, 0.1, 0.1]\nwheel_momentum0 = "
        "[0.5, 0.0, 0.0]\n"}},
      {"control.law",
       {"[control]\nlaw = \"rate_free\"\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n", true}},
      {"control.n", {"[control]\nn = [1.0, 0.0, 0.0]\nm = [0.0, 1.0, 0.0]\n", true}},
      {"control.m", {"[control]\nn = [0.0, 0.0, 1.0]\nm = [1.0, 0.0, 0.0]\n", true}},
      {"control.target", {"[control]\ntarget = \"random\"\n", true}},
      {"control.K", {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nK = 20.0\n", true}},
      {"control.K_rel",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nK_rel = 2.5\n", true}},
      {"control.kd", {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nkd = 3.0\n", true}},
      {"control.kp",
       {"[control]\nlaw = \"quaternion_pd\"\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nkp = 7.0\n",
        true}},
      {"control.model_inertia",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nmodel_inertia = [4.1, 5.0, 6.0]\n",
        true}},
      {"initial.attitude", {"[initial]\nattitude = { dist = \"ball\", max_angle_deg = 45 }\n"}},
      {"initial.omega_rel", {"[initial]\nomega_rel = [0.01, 0.0, -0.02]\n"}},
      {"integrator.method", {"[integrator]\nmethod = \"rkf78\"\n"}},
      {"integrator.rtol", {"[integrator]\nrtol = 1e-7\n"}},
      {"integrator.atol", {"[integrator]\natol = 1e-10\n"}},
      {"integrator.t_final", {"[integrator]\nt_final = 123.0\n"}},
      {"integrator.orbits", {"[integrator]\norbits = 3\n"}},
      {"integrator.max_steps", {"[integrator]\nmax_steps = 12345\n"}},
      {"integrator.min_step", {"[integrator]\nmin_step = 1e-9\n"}},
      {"integrator.max_step", {"[integrator]\nmax_step = 0.5\n"}},
      {"integrator.fixed_step", {"[integrator]\nmethod = \"rk4\"\nfixed_step = 0.02\n"}},
      {"integrator.max_wall_seconds", {"[integrator]\nmax_wall_seconds = 5.0\n"}},
      {"convergence.angle_tol_deg", {"[convergence]\nangle_tol_deg = 0.37\n"}},
      {"convergence.rate_tol", {"[convergence]\nrate_tol = 3e-4\n"}},
      {"convergence.dwell", {"[convergence]\ndwell = 12.5\n"}},
      {"convergence.window", {"[convergence]\nwindow = 50.0\n"}},
      {"convergence.rule", {"[convergence]\nrule = \"window\"\n"}},
      {"convergence.pointing_quantile", {"[convergence]\npointing_quantile = 0.9\n"}},
      {"convergence.drift_fraction", {"[convergence]\ndrift_fraction = 0.25\n"}},
      {"convergence.equilibrium_margin_deg", {"[convergence]\nequilibrium_margin_deg = 2.2\n"}},
      {"convergence.rate_bound", {"[convergence]\nrate_bound = 50.0\n"}},
      {"convergence.momentum_bound", {"[convergence]\nmomentum_bound = 20.0\n"}},
      {"convergence.early_stop", {"[convergence]\nearly_stop = false\n"}},
      {"sweep.parameter", {"[sweep]\nparameter = \"control.kd\"\nvalues = [0.5, 1.0]\n"}},
      {"sweep.values", {"[sweep]\nparameter = \"control.K\"\nvalues = [10.0, 20.0]\n"}},
      {"sweep.range",
       {"[sweep]\nparameter = \"control.K\"\nrange = { from = 10.0, to = 20.0, count = 3 }\n"}},
      {"correlation.keys",
       {"[correlation]\nkeys = [\"initial.omega_rel.x\", \"control.kd\"]\nmatrix = [[1.0, -0.25], "
        "[-0.25, 1.0]]\n[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nkd = { dist = "
        "\"uniform\", low = 0.5, high = 1.5 }\n",
        true}},
      {"correlation.matrix",
       {"[correlation]\nkeys = [\"initial.omega_rel.x\", \"initial.omega_rel.z\"]\nmatrix = "
        "[[1.0, 0.3], [0.3, 1.0]]\n"}},
      {"requirements.p_converged_min", {"[requirements]\np_converged_min = 0.99\n"}},
      {"requirements.confidence", {"[requirements]\nconfidence = 0.99\n"}},
      {"requirements.t_settle_quantile",
       {"[requirements]\nt_settle_quantile = 0.9\nt_settle_max = 100.0\n"}},
      {"requirements.t_settle_max",
       {"[requirements]\nt_settle_quantile = 0.95\nt_settle_max = 80.0\n"}},
      {"requirements.metrics",
       {"[requirements]\nmetrics = [\"err_n_rms_window.p99.73 <= 0.05 deg\", "
        "\"torque_peak.max<=5 mN*m\", \"t_settle.p95 <= 2 orbit\"]\n"}},
      {"output.trajectories",
       {"[output]\ntrajectories = { select = \"worst 20 by err_n_rms_window\", dt = 0.5 }\n"}},
      {"cases.file", {"[cases]\nfile = \"cases.csv\"\n"}},
      {"falsify.claim", {"[falsify]\nclaim = \"p_converged\"\n"}},
      {"falsify.p", {"[falsify]\nclaim = \"p_converged\"\np = 0.95\n"}},
      {"falsify.configs", {"[falsify]\nconfigs = 7\n"}},
      {"falsify.runs_per_config", {"[falsify]\nruns_per_config = 8\n"}},
      {"falsify.refine", {"[falsify]\nrefine = 2\n"}},
      {"falsify.refine_method", {"[falsify]\nrefine_method = \"sbplx\"\n"}},
      {"falsify.refine_designs", {"[falsify]\nrefine_designs = 1\n"}},
      {"falsify.fresh_runs", {"[falsify]\nfresh_runs = 9\n"}},
      {"falsify.seed", {"[falsify]\nseed = 4\n"}},
      {"disturbance.torque_body", {"[disturbance]\ntorque_body = [1e-3, 0.0, 0.0]\n"}},
      {"disturbance.torque_orbital", {"[disturbance]\ntorque_orbital = [0.0, 2e-3, 0.0]\n"}},
      {"disturbance.torque_periodic.amplitude",
       {"[disturbance]\ntorque_periodic = { amplitude = [0.01, 0.0, 0.0] }\n"}},
      {"disturbance.torque_periodic.phase_deg",
       {"[disturbance]\ntorque_periodic = { amplitude = [0.01, 0.0, 0.0], phase_deg = [10.0, 0.0, "
        "0.0] }\n"}},
      {"actuator.torque_max", {"[actuator]\ntorque_max = 2.0\n"}},
      {"actuator.torque_max_norm", {"[actuator]\ntorque_max_norm = 3.0\n"}},
      {"actuator.wheel_torque_max",
       {"[plant]\nmodel = \"gyrostat\"\nwheel_inertia = [0.1, 0.1, 0.1]\n[actuator]\n"
        "wheel_torque_max = 1.0\n"}},
      {"actuator.wheel_momentum_max",
       {"[plant]\nmodel = \"gyrostat\"\nwheel_inertia = [0.1, 0.1, 0.1]\n[actuator]\n"
        "wheel_momentum_max = 5.0\n"}},
      {"control.period",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nperiod = 0.1\n", true}},
      {"control.delay",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nperiod = 0.1\ndelay = 0.02\n", true}},
      {"sensor.attitude_noise_deg",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nperiod = 0.1\n[sensor]\n"
        "attitude_noise_deg = 0.01\n",
        true}},
      {"sensor.rate_noise",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nperiod = 0.1\n[sensor]\n"
        "rate_noise = 1e-5\n",
        true}},
      {"sensor.rate_bias",
       {"[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nperiod = 0.1\n[sensor]\n"
        "rate_bias = [1e-6, 0.0, 0.0]\n",
        true}},
      {"basin_map",
       {"[[basin_map]]\nname = \"m\"\nx = \"angle0\"\nx_range = [0.0, 180.0]\nx_bins = 6\n"}},
  };
  return e;
}

// The text of the field that carries `key` (its own, or the key whose text covers it).
std::string field_text(const StudyConfig& c, const std::string& key) {
  for (const ConfigField& f : config_fields()) {
    if (f.key == key) return f.text(c);
    for (const std::string& k : f.covers)
      if (k == key) return f.text(c);
  }
  FAIL("no field carries key " << key);
  return {};
}

}  // namespace

TEST_CASE("config schema: every key reads, writes and reads back", "[config]") {
  const StudyConfig defaults = parse_study_config(kBase, "base.toml");
  std::set<std::string> seen;
  for (const KeyDecl& d : config_schema()) {
    const std::string key = d.dotted();
    INFO("key " << key);
    REQUIRE(seen.insert(key).second);  // declared once
    const auto it = examples().find(key);
    REQUIRE(it != examples().end());  // an example for every declared key
    const std::string text = it->second.replaces_base ? it->second.toml : kBase + it->second.toml;
    const StudyConfig a = parse_study_config(text, "a.toml");
    CHECK(field_text(a, key) != field_text(defaults, key));  // the reader took the value
    const std::string resolved = resolved_config_toml(a);
    INFO("resolved:\n" << resolved);
    const StudyConfig b = parse_study_config(resolved, "b.toml");
    for (const ConfigField& f : config_fields()) {
      INFO("field " << f.key);
      CHECK(f.text(a) == f.text(b));
    }
  }
  CHECK(seen.size() == examples().size());  // no example for a key that is gone
}

TEST_CASE("config schema: every key the reader accepts is declared, and only those", "[config]") {
  const std::vector<std::string> accepted = config_reader_keys();
  std::set<std::string> declared;
  for (const KeyDecl& d : config_schema()) declared.insert(d.dotted());
  CHECK(std::set<std::string>(accepted.begin(), accepted.end()) == declared);
  for (const KeyDecl& d : config_schema()) {
    INFO("key " << d.dotted());
    CHECK(!d.meaning.empty());
  }
}
