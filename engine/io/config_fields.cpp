#include "io/config_fields.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "perturb/registry.hpp"

namespace basin {

namespace {

std::string num(double v) {
  return fmt::format("{}", v);
}
std::string integer(std::uint64_t v) {
  return fmt::format("{}", v);
}
std::string dist(const std::optional<Distribution>& d) {
  return d ? d->describe(true) : std::string("(unset)");
}
std::string opt(const std::optional<double>& v) {
  return v ? num(*v) : std::string("(unset)");
}
std::string vec3(const Vec3& v) {
  return fmt::format("[{}, {}, {}]", v[0], v[1], v[2]);
}

std::string model_inertia_text(const ModelInertiaSpec& m) {
  if (m.kind == ModelInertiaSpec::Kind::given) return m.principal.describe(true);
  return name_of(m.kind);
}

std::string attitude_text(const AttitudeSpec& a) {
  if (a.kind == AttitudeSpec::Kind::uniform) return "uniform";
  return fmt::format("ball(max_angle_deg = {})", a.max_angle * kDegPerRad);
}

std::string sweep_values(const StudyConfig& c) {
  return c.sweep ? fmt::format("[{}]", fmt::join(c.sweep->values, ", ")) : std::string("(none)");
}

using H = FieldRole;

// The fixed fields, in the order of the sections of a study file.
std::vector<ConfigField> fixed_fields() {
  return {
      {"study.name", H::computation, [](const StudyConfig& c) { return c.name; }},
      {"study.samples", H::computation, [](const StudyConfig& c) { return integer(c.samples); }},
      {"study.seed", H::computation, [](const StudyConfig& c) { return integer(c.seed); }},
      {"study.confidence", H::computation, [](const StudyConfig& c) { return num(c.confidence); }},
      {"orbit.omega0", H::hypothesis, [](const StudyConfig& c) { return num(c.omega0); }},
      {"orbit.eccentricity", H::hypothesis,
       [](const StudyConfig& c) { return num(c.eccentricity); }},
      {"orbit.true_anomaly0_deg", H::hypothesis,
       [](const StudyConfig& c) { return num(c.true_anomaly0); }},
      {"plant.model", H::hypothesis,
       [](const StudyConfig& c) { return std::string(c.gyrostat ? "gyrostat" : "rigid"); }},
      {"plant.inertia", H::hypothesis,
       [](const StudyConfig& c) { return c.inertia.describe(true); }},
      {"plant.inertia_misalignment_deg", H::hypothesis,
       [](const StudyConfig& c) { return dist(c.inertia_misalignment_deg); }},
      {"plant.wheel_inertia", H::hypothesis,
       [](const StudyConfig& c) { return c.wheel_inertia.describe(true); }},
      {"plant.wheel_momentum0", H::hypothesis,
       [](const StudyConfig& c) { return c.wheel_momentum0.describe(true); }},
      {"control.law", H::hypothesis,
       [](const StudyConfig& c) { return std::string(law_name(c.law)); }},
      {"control.n", H::hypothesis, [](const StudyConfig& c) { return vec3(c.n); }},
      {"control.m", H::hypothesis, [](const StudyConfig& c) { return vec3(c.m); }},
      {"control.target", H::hypothesis,
       [](const StudyConfig& c) {
         return std::string(sampled_target(c) ? name_of(c.target) : "fixed");
       }},
      {"control.K", H::hypothesis, [](const StudyConfig& c) { return dist(c.K); }},
      {"control.K_rel", H::hypothesis, [](const StudyConfig& c) { return dist(c.K_rel); }},
      {"control.kd", H::hypothesis, [](const StudyConfig& c) { return c.kd.describe(true); }},
      {"control.kp", H::hypothesis,
       [](const StudyConfig& c) { return c.kp ? c.kp->describe(true) : std::string("lambda"); }},
      {"control.model_inertia", H::hypothesis,
       [](const StudyConfig& c) { return model_inertia_text(c.model_inertia); }},
      {"initial.attitude", H::hypothesis,
       [](const StudyConfig& c) { return attitude_text(c.attitude); }},
      {"initial.omega_rel", H::hypothesis,
       [](const StudyConfig& c) { return c.omega_rel.describe(true); }},
      {"integrator.method", H::computation,
       [](const StudyConfig& c) { return std::string(method_name(c.integrator.method)); }},
      {"integrator.rtol", H::computation,
       [](const StudyConfig& c) { return num(c.integrator.rtol); }},
      {"integrator.atol", H::computation,
       [](const StudyConfig& c) { return num(c.integrator.atol); }},
      // The horizon decides which runs count as settled, so it is part of the hypothesis.
      {"integrator.t_final",
       H::hypothesis,
       [](const StudyConfig& c) { return num(c.integrator.t_final); },
       {"integrator.orbits"}},
      {"integrator.max_steps", H::computation,
       [](const StudyConfig& c) {
         return integer(static_cast<std::uint64_t>(c.integrator.max_steps));
       }},
      {"integrator.min_step", H::computation,
       [](const StudyConfig& c) { return num(c.integrator.min_step); }},
      {"integrator.max_step", H::computation,
       [](const StudyConfig& c) { return num(c.integrator.max_step); }},
      {"integrator.fixed_step", H::computation,
       [](const StudyConfig& c) { return num(c.integrator.fixed_step); }},
      {"integrator.max_wall_seconds", H::computation,
       [](const StudyConfig& c) { return num(c.integrator.max_wall_seconds); }},
      {"convergence.angle_tol_deg", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.angle_tol * kDegPerRad); }},
      {"convergence.rate_tol", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.rate_tol); }},
      {"convergence.dwell", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.dwell); }},
      {"convergence.window", H::hypothesis,
       [](const StudyConfig& c) {
         return c.convergence.window > 0.0 ? num(c.convergence.window) : std::string("one orbit");
       }},
      {"convergence.rule", H::hypothesis,
       [](const StudyConfig& c) { return std::string(name_of(c.convergence.rule)); }},
      {"convergence.pointing_quantile", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.pointing_quantile); }},
      {"convergence.drift_fraction", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.drift_fraction); }},
      {"convergence.equilibrium_margin_deg", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.equilibrium_margin * kDegPerRad); }},
      {"convergence.rate_bound", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.rate_bound); }},
      {"convergence.momentum_bound", H::hypothesis,
       [](const StudyConfig& c) { return num(c.convergence.momentum_bound); }},
      {"convergence.early_stop", H::computation,
       [](const StudyConfig& c) {
         return fmt::format("certificate {}, dwell {}", c.convergence.stop_on_certificate,
                            c.convergence.stop_on_dwell);
       }},
      {"sweep.parameter", H::hypothesis,
       [](const StudyConfig& c) {
         return c.sweep ? std::string(c.sweep->parameter_name()) : std::string("(none)");
       }},
      {"sweep.values", H::hypothesis, sweep_values, {"sweep.range"}},
      {"requirements.p_converged_min", H::computation,
       [](const StudyConfig& c) { return opt(c.requirements.p_converged_min); }},
      {"requirements.confidence", H::computation,
       [](const StudyConfig& c) { return num(c.requirements.confidence); }},
      {"requirements.t_settle_quantile", H::computation,
       [](const StudyConfig& c) { return opt(c.requirements.t_settle_quantile); }},
      {"requirements.t_settle_max", H::computation,
       [](const StudyConfig& c) { return opt(c.requirements.t_settle_max); }},
      // [falsify] is read by `basin falsify` only: it changes no run.
      {"falsify.claim",
       H::computation,
       [](const StudyConfig& c) {
         const FalsifySpec& f = c.falsify;
         return fmt::format("{} p {} configs {} runs {} refine {} x {} fresh {} seed {}",
                            name_of(f.claim), num(f.p), f.configs, f.runs_per_config, f.refine,
                            f.refine_designs, f.fresh_runs,
                            f.seed ? num(double(*f.seed)) : "study");
       },
       {"falsify.p", "falsify.configs", "falsify.runs_per_config", "falsify.refine",
        "falsify.refine_designs", "falsify.fresh_runs", "falsify.seed"}},
      {"basin_map", H::computation,
       [](const StudyConfig& c) { return fmt::format("{} maps", c.basin_maps.size()); }},
  };
}

}  // namespace

std::string perturbation_param_text(const StudyConfig& cfg, const std::string& key) {
  const PerturbationParam* p = cfg.find_param(key);
  if (p == nullptr) return "(unset)";
  return p->is_vector ? p->value.describe(true) : p->value.comp[0].describe(true);
}

const std::vector<ConfigField>& config_fields() {
  static const std::vector<ConfigField> fields = [] {
    std::vector<ConfigField> f = fixed_fields();
    // A perturbation changes the dynamics: its every parameter is part of the hypothesis.
    for (const PerturbationKind* k : perturbation_kinds()) {
      for (const ParamDecl& d : k->params()) {
        const std::string key = k->key(d.key);
        f.push_back({key, H::hypothesis,
                     [key](const StudyConfig& c) { return perturbation_param_text(c, key); }});
      }
    }
    return f;
  }();
  return fields;
}

}  // namespace basin
