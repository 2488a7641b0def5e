// The study-config reader (docs/MODEL.md#study-config): one parser per section of a study file,
// over the typed TOML reads of io/toml_reader.hpp, then validate() (io/validate.hpp) for what
// needs more than one value. Each error names the file, the line and column of the offending
// key or value, the full dotted key, what is wrong and what to do.
#include "io/config_reader.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <tuple>
#include <utility>
#include <vector>

#include "dynamics/laws.hpp"
#include "io/toml_reader.hpp"
#include "io/validate.hpp"
#include "io/value_checks.hpp"
#include "perturb/registry.hpp"

namespace basin {
namespace {

using namespace checks;
using namespace toml_read;

// The keys of each [section]; also used to tell a user who put a key under the wrong header
// where it belongs.
const Keys kStudyKeys = {"name", "samples", "seed", "confidence"};
const Keys kOrbitKeys = {"omega0", "eccentricity", "true_anomaly0_deg"};
const Keys kPlantKeys = {"model", "inertia", "inertia_misalignment_deg", "wheel_inertia",
                         "wheel_momentum0"};
// A perturbation may live in a fixed section ([control] period and delay): its keys are then
// keys of that section too.
// A dotted parameter key ("torque_periodic.amplitude") is a key of an inline table: its head
// is the section's key.
std::string_view key_head(std::string_view key) {
  return key.substr(0, key.find('.'));
}
Keys with_perturbation_keys(std::string_view section, Keys keys) {
  for (const PerturbationKind* p : perturbation_kinds())
    if (section == p->section())
      for (const ParamDecl& d : p->params())
        if (std::find(keys.begin(), keys.end(), key_head(d.key)) == keys.end())
          keys.emplace_back(key_head(d.key));
  return keys;
}
const Keys kControlKeys = with_perturbation_keys(
    "control", {"law", "n", "m", "target", "K", "K_rel", "kd", "kp", "model_inertia"});
const Keys kInitialKeys = {"attitude", "omega_rel"};
const Keys kIntegratorKeys = {
    "method",    "rtol",     "atol",     "t_final",    "orbits",
    "max_steps", "min_step", "max_step", "fixed_step", "max_wall_seconds"};
const Keys kConvergenceKeys = {
    "angle_tol_deg", "rate_tol",          "dwell",          "window",
    "rule",          "pointing_quantile", "drift_fraction", "equilibrium_margin_deg",
    "rate_bound",    "momentum_bound",    "early_stop"};
const Keys kSweepKeys = {"parameter", "values", "range"};
const Keys kRequirementsKeys = {"p_converged_min", "confidence", "t_settle_quantile",
                                "t_settle_max"};
const Keys kFalsifyKeys = {"claim",          "p",          "configs", "runs_per_config", "refine",
                           "refine_designs", "fresh_runs", "seed"};

const std::vector<std::pair<std::string_view, const Keys*>> kSections = {
    {"study", &kStudyKeys},
    {"orbit", &kOrbitKeys},
    {"plant", &kPlantKeys},
    {"control", &kControlKeys},
    {"initial", &kInitialKeys},
    {"integrator", &kIntegratorKeys},
    {"convergence", &kConvergenceKeys},
    {"sweep", &kSweepKeys},
    {"requirements", &kRequirementsKeys},
    {"falsify", &kFalsifyKeys}};

// " it belongs in [x];" when `word` is a key of another section than `prefix`, else "".
std::string home_of(std::string_view word, const std::string& prefix) {
  std::string homes;
  for (const auto& [name, keys] : kSections) {
    if (name == prefix) continue;
    if (std::find(keys->begin(), keys->end(), word) == keys->end()) continue;
    homes += fmt::format("{}[{}]", homes.empty() ? "" : " or ", name);
  }
  return homes.empty() ? homes : fmt::format(" it belongs in {};", homes);
}

// The top-level tables: the fixed sections, then one per perturbation (perturb/registry.cpp).
const Keys kTopLevel = [] {
  Keys k = {"study",       "orbit", "plant",        "control",   "initial", "integrator",
            "convergence", "sweep", "requirements", "basin_map", "falsify"};
  for (const PerturbationKind* p : perturbation_kinds())
    if (std::find(k.begin(), k.end(), p->section()) == k.end()) k.emplace_back(p->section());
  return k;
}();
const Keys kMapVariables = words_of<MapVariable>();

// The parse itself: one parser per section, called in the order of a study file. Sections that
// depend on others (control on plant, sweep on control and integrator) come after them.
class StudyParser {
 public:
  StudyParser(const toml::table& document, const Reader& reader) : root(document), r(reader) {}

  StudyConfig parse() {
    r.check_keys(root, "", kTopLevel, "the top level");
    parse_study();
    parse_orbit();
    parse_plant();
    parse_control();
    parse_initial();
    parse_integrator();
    parse_convergence();
    parse_perturbations();
    parse_sweep();
    parse_requirements();
    parse_basin_maps();
    parse_falsify();
    // The checks that need more than one value, or the sampler: io/validate.cpp.
    if (const std::vector<ConfigIssue> issues = validate(cfg); !issues.empty())
      r.fail(issues.front());
    return std::move(cfg);
  }

 private:
  // The [study] table: name, samples, seed, confidence.
  void parse_study() {
    const Section s = r.section(root, "study", kStudyKeys);
    if (const toml::node* n = s.get("name")) {
      cfg.name = r.string(*n, s.key("name"));
      if (!is_plain_name(cfg.name)) {
        r.fail(*n, s.key("name"),
               fmt::format("\"{}\" is not a plain name (it names the output file); use only "
                           "letters, digits, '_', '.' and '-'",
                           cfg.name));
      }
      if (cfg.name.size() > kMaxNameLength || cfg.name == "." || cfg.name == "..") {
        r.fail(*n, s.key("name"),
               fmt::format("is {} characters long{}, but it names the output file "
                           "(results/<name>.h5); use a name of 1 to {} characters other than "
                           "'.' and '..'",
                           cfg.name.size(), cfg.name.size() > 40 ? "" : " (\"" + cfg.name + "\")",
                           kMaxNameLength));
      }
    }
    if (const toml::node* n = s.get("samples")) {
      cfg.samples = static_cast<std::uint64_t>(
          r.integer_in(*n, s.key("samples"), 1, std::numeric_limits<std::int64_t>::max(),
                       "a study needs at least one sample"));
    }
    if (const toml::node* n = s.get("seed")) {
      cfg.seed = static_cast<std::uint64_t>(r.integer_in(*n, s.key("seed"), 0,
                                                         std::numeric_limits<std::int64_t>::max(),
                                                         "the seed is a non-negative integer"));
    }
    if (const toml::node* n = s.get("confidence")) {
      cfg.confidence =
          r.number_in(*n, s.key("confidence"), kOpenUnit, "a confidence level such as 0.95");
    }
  }

  // The [orbit] table.
  void parse_orbit() {
    const Section s = r.section(root, "orbit", kOrbitKeys);
    if (const toml::node* n = s.get("omega0")) {
      cfg.omega0 = r.number_in(*n, s.key("omega0"), kNonNegative,
                               "the orbital rate [rad/s] is >= 0 (0 gives a torque-free case)");
    }
    if (const toml::node* n = s.get("eccentricity")) {
      cfg.eccentricity =
          r.number_in(*n, s.key("eccentricity"), kEccentricity, "an elliptic orbit has 0 <= e < 1");
    }
    if (const toml::node* n = s.get("true_anomaly0_deg")) {
      cfg.true_anomaly0 =
          r.number_in(*n, s.key("true_anomaly0_deg"), Range{}, "the true anomaly at t = 0 [deg]") *
          kPi / 180.0;
    }
  }

  // The [plant] table, and the law of [control] with it: the gyrostat law needs the wheels
  // and a gyrostat plant is only controlled by that law.
  void parse_plant() {
    const Section plant = r.section(root, "plant", kPlantKeys);
    const toml::node* model_node = plant.get("model");
    if (model_node != nullptr) {
      cfg.gyrostat = r.keyword<PlantModel>(*model_node, plant.key("model"), "plant model") ==
                     PlantModel::gyrostat;
    }
    const Section control = r.section(root, "control", kControlKeys);
    const toml::node* law_node = control.get("law");
    if (law_node != nullptr) {
      cfg.law = r.keyword<Law>(*law_node, control.key("law"), "control law");
    }
    // The gyrostat law of seed §2 needs the wheels, and a gyrostat plant is only controlled by
    // that law. When only one of the two is given the other follows from it.
    if (model_node == nullptr && law_node != nullptr)
      cfg.gyrostat = law_traits(cfg.law).needs_wheels;
    if (law_node == nullptr && model_node != nullptr && cfg.gyrostat) cfg.law = Law::gyrostat;
    // Whether law and plant fit each other is validate()'s to say (io/validate.cpp).

    if (const toml::node* n = plant.get("inertia")) {
      cfg.inertia = r.vector_param(*n, plant.key("inertia"));
    }
    if (const toml::node* n = plant.get("inertia_misalignment_deg")) {
      cfg.inertia_misalignment_deg = r.scalar_param(*n, plant.key("inertia_misalignment_deg"));
    }
    for (const char* wheel_key : {"wheel_inertia", "wheel_momentum0"}) {
      const toml::node* n = plant.get(wheel_key);
      if (n != nullptr && !cfg.gyrostat) {
        r.fail(*n, plant.key(wheel_key),
               fmt::format("{} applies only to a gyrostat; set model = \"gyrostat\" (and law = "
                           "\"gyrostat\") or remove it",
                           wheel_key));
      }
    }
    if (const toml::node* n = plant.get("wheel_inertia")) {
      const std::string key = plant.key("wheel_inertia");
      cfg.wheel_inertia =
          r.vector_param(*n, key, &kNonNegative, "a wheel's axial inertia is >= 0 [kg*m^2]");
      // That each wheel fits inside the body is validate()'s to check.
    }
    if (const toml::node* n = plant.get("wheel_momentum0")) {
      cfg.wheel_momentum0 = r.vector_param(*n, plant.key("wheel_momentum0"));
    }
  }

  // The rest of [control]: target axes, gains, the controller's model.
  void parse_control() {
    const Section control = r.section(root, "control", kControlKeys);
    const toml::node* n_node = control.get("n");
    const toml::node* m_node = control.get("m");
    if (n_node != nullptr) cfg.n = r.literal_vec3(*n_node, control.key("n"));
    if (m_node != nullptr) cfg.m = r.literal_vec3(*m_node, control.key("m"));
    if (const toml::node* t = control.get("target")) {
      cfg.target = r.keyword<TargetKind>(*t, control.key("target"), "target sampler");
      if (n_node != nullptr || m_node != nullptr) {
        const toml::node& fixed = n_node != nullptr ? *n_node : *m_node;
        const toml::node& second = later_of(*t, fixed);
        r.fail(second, control.key(&second == t ? "target" : (n_node ? "n" : "m")),
               "control.target draws n and m per sample; give either target or the fixed "
               "n and m, not both; remove one");
      }
    }
    // That n and m are orthonormal is validate()'s to check.
    const toml::node* K_node = control.get("K");
    const toml::node* Krel_node = control.get("K_rel");
    if (K_node != nullptr && Krel_node != nullptr) {
      const toml::node& second = later_of(*K_node, *Krel_node);
      r.fail(second, control.key(&second == K_node ? "K" : "K_rel"),
             "give either K or K_rel, not both (K_rel = K / max principal moment of the model "
             "inertia); remove one");
    }
    if (K_node != nullptr) {
      cfg.K = r.scalar_param(*K_node, control.key("K"), &kPositive,
                             "the gain K (lambda = K omega0^2) is positive");
    } else if (Krel_node != nullptr) {
      cfg.K_rel = r.scalar_param(*Krel_node, control.key("K_rel"), &kPositive,
                                 "the gain K_rel = K / max principal moment is positive");
    } else {
      cfg.K = Distribution::literal_of(kDefaultGainK);
    }
    if (const toml::node* n = control.get("kd")) {
      cfg.kd = r.scalar_param(*n, control.key("kd"), &kNonNegative,
                              "the damping gain kd is >= 0 (0 is undamped)");
    }
    if (const toml::node* n = control.get("kp")) {
      if (cfg.law != Law::quaternion_pd)
        r.fail(*n, control.key("kp"),
               fmt::format("kp is the attitude gain of the quaternion_pd law; law {} has none "
                           "(its stiffness is K)",
                           law_name(cfg.law)));
      cfg.kp = r.scalar_param(*n, control.key("kp"), &kPositive,
                              "the attitude gain kp [N*m] is positive");
    }
    if (const toml::node* n = control.get("model_inertia")) {
      const std::string key = control.key("model_inertia");
      if (n->is_string()) {
        cfg.model_inertia.kind = r.keyword<ModelInertiaKind>(*n, key, "model_inertia");
      } else if (n->is_array() || n->is_table()) {
        cfg.model_inertia.kind = ModelInertiaSpec::Kind::given;
        cfg.model_inertia.principal = r.vector_param(*n, key);
      } else {
        r.fail(*n, key,
               fmt::format("expected \"exact\", \"nominal\", principal moments [A, B, C] or a "
                           "distribution table, got {}; write e.g. model_inertia = \"exact\"",
                           type_phrase(n->type())));
      }
    }
  }

  // The [initial] table.
  void parse_initial() {
    const Section s = r.section(root, "initial", kInitialKeys);
    if (const toml::node* n = s.get("attitude")) {
      const std::string key = s.key("attitude");
      if (n->is_string()) {
        r.one_of(*n, key, {name_of(AttitudeKind::uniform)}, "attitude distribution");
        cfg.attitude.kind = AttitudeSpec::Kind::uniform;
      } else if (const toml::table* t = n->as_table()) {
        const toml::node* dn = t->get("dist");
        if (dn == nullptr) {
          r.fail(*n, key,
                 "an attitude table needs dist = \"ball\"; write { dist = \"ball\", "
                 "max_angle_deg = 30 }");
        }
        r.one_of(*dn, key + ".dist", {name_of(AttitudeKind::ball)}, "attitude distribution");
        r.check_keys(*t, key, {"dist", "max_angle_deg"}, "a ball attitude distribution");
        const toml::node* an = t->get("max_angle_deg");
        if (an == nullptr) {
          r.fail(*n, key,
                 "a ball attitude distribution needs `max_angle_deg`; add e.g. "
                 "max_angle_deg = 30");
        }
        cfg.attitude.kind = AttitudeSpec::Kind::ball;
        cfg.attitude.max_angle =
            r.number_in(*an, key + ".max_angle_deg", Range{0.0, 180.0, true, false},
                        "it is the largest rotation angle from the target [deg]; 180 covers all "
                        "attitudes") /
            kDegPerRad;
      } else {
        r.fail(*n, key,
               fmt::format("expected \"uniform\" or {{ dist = \"ball\", max_angle_deg = ... }}, "
                           "got {}",
                           type_phrase(n->type())));
      }
    }
    if (const toml::node* n = s.get("omega_rel")) {
      cfg.omega_rel = r.vector_param(*n, s.key("omega_rel"));
    }
  }

  // A tolerance of 1 or more makes every step acceptable, so no run would mean anything.
  void below_one(const toml::node& n, const std::string& key, double v, const char* why) const {
    if (v < 1.0) return;
    r.fail(n, key, fmt::format("must be below 1, got {:g}: {}; use e.g. 1e-9", v, why));
  }

  // The [integrator] table.
  void parse_integrator() {
    const Section s = r.section(root, "integrator", kIntegratorKeys);
    IntegratorOptions& o = cfg.integrator;
    if (const toml::node* n = s.get("method")) {
      o.method = r.keyword<Method>(*n, s.key("method"), "integration method");
    }
    if (const toml::node* n = s.get("rtol")) {
      o.rtol = r.number_in(*n, s.key("rtol"), kPositive, "a relative tolerance such as 1e-9");
      below_one(*n, s.key("rtol"), o.rtol, "a relative tolerance of 1 or more accepts any step");
    }
    if (const toml::node* n = s.get("atol")) {
      o.atol = r.number_in(*n, s.key("atol"), kPositive, "an absolute tolerance such as 1e-12");
      below_one(*n, s.key("atol"), o.atol,
                "alpha and beta are unit vectors: a tolerance of 1 or more accepts any error in "
                "them");
    }
    const toml::node* tf = s.get("t_final");
    const toml::node* orbits = s.get("orbits");
    if (tf != nullptr && orbits != nullptr) {
      const toml::node& second = later_of(*tf, *orbits);
      r.fail(second, s.key(&second == tf ? "t_final" : "orbits"),
             "give either t_final [s] or orbits, not both; remove one");
    }
    if (tf != nullptr) {
      o.t_final = r.number_in(*tf, s.key("t_final"), kPositive, "the horizon in seconds");
    }
    if (orbits != nullptr) {
      const double k = r.number_in(*orbits, s.key("orbits"), kPositive, "the horizon in orbits");
      if (!(cfg.omega0 > 0.0)) {
        r.fail(*orbits, s.key("orbits"),
               "an orbit has no duration when [orbit] omega0 = 0; give t_final in seconds");
      }
      o.t_final = k * 2.0 * kPi / cfg.omega0;  // one orbit lasts 2π/ω0
      horizon_in_orbits = true;
    }
    if (const toml::node* n = s.get("max_steps")) {
      o.max_steps =
          r.integer_in(*n, s.key("max_steps"), 1, std::numeric_limits<std::int64_t>::max(),
                       "the step budget of one run");
    }
    if (const toml::node* n = s.get("min_step")) {
      o.min_step = r.number_in(*n, s.key("min_step"), kNonNegative,
                               "the smallest step [s] before a run is an integrator_failure (0: "
                               "1e-12 t_final)");
      if (o.min_step >= o.t_final)
        r.fail(*n, s.key("min_step"),
               fmt::format("min_step = {:g} s is not below the horizon t_final = {:g} s: every "
                           "step would be below it, so every run would end as an "
                           "integrator_failure; lower it (0 means 1e-12 t_final)",
                           o.min_step, o.t_final));
    }
    if (const toml::node* n = s.get("max_step")) {
      o.max_step = r.number_in(*n, s.key("max_step"), kPositive, "the largest step [s]", true);
      if (o.min_step > o.max_step) {
        r.fail(*n, s.key("max_step"),
               fmt::format("max_step = {:g} is below min_step = {:g}; raise max_step or lower "
                           "min_step",
                           o.max_step, o.min_step));
      }
    }
    if (const toml::node* n = s.get("fixed_step")) {
      if (o.method != Method::rk4) {
        r.fail(*n, s.key("fixed_step"),
               fmt::format("fixed_step applies only to method = \"rk4\", but the method is \"{}\"; "
                           "remove it or set method = \"rk4\"",
                           method_name(o.method)));
      }
      o.fixed_step = r.number_in(*n, s.key("fixed_step"), kPositive, "the rk4 step [s]");
    }
    if (const toml::node* n = s.get("max_wall_seconds")) {
      o.max_wall_seconds = r.number_in(*n, s.key("max_wall_seconds"), kPositive,
                                       "the wall-clock limit of one run [s]", true);
    }
  }

  // The [convergence] table.
  void parse_convergence() {
    const Section s = r.section(root, "convergence", kConvergenceKeys);
    ConvergenceOptions& c = cfg.convergence;
    if (const toml::node* n = s.get("angle_tol_deg")) {
      c.angle_tol = r.number_in(*n, s.key("angle_tol_deg"), Range{0.0, 180.0, true, true},
                                "the angle tolerance on err_n and err_m [deg], e.g. 0.1") /
                    kDegPerRad;
    }
    if (const toml::node* n = s.get("rate_tol")) {
      c.rate_tol = r.number_in(*n, s.key("rate_tol"), kPositive,
                               "the rate below which a run is at rest [rad/s], e.g. 1e-4");
    }
    if (const toml::node* n = s.get("dwell")) {
      c.dwell =
          r.number_in(*n, s.key("dwell"), kNonNegative, "how long [s] a run must stay at rest");
    }
    if (const toml::node* n = s.get("window")) {
      c.window = r.number_in(*n, s.key("window"), kPositive,
                             "the final window [s] over which pointing is measured (default one "
                             "orbit, 2*pi/omega0)");
    }
    if (const toml::node* n = s.get("rule"))
      c.rule = r.keyword<ConvergenceRule>(*n, s.key("rule"), "convergence rule");
    if (const toml::node* n = s.get("pointing_quantile")) {
      c.pointing_quantile = r.number_in(
          *n, s.key("pointing_quantile"), Range{0.5, 1.0, true, false},
          "the fraction of the final window that the error must spend inside the tolerance, "
          "e.g. 0.95");
    }
    if (const toml::node* n = s.get("drift_fraction")) {
      c.drift_fraction = r.number_in(*n, s.key("drift_fraction"), Range{0.0, 10.0, true, false},
                                     "the largest trend of the error over the window, as a "
                                     "fraction of angle_tol, that is no drift, e.g. 0.5");
    }
    if (const toml::node* n = s.get("equilibrium_margin_deg")) {
      c.equilibrium_margin =
          r.number_in(*n, s.key("equilibrium_margin_deg"), Range{0.0, 90.0, true, false},
                      "how near [deg] a run must rest to an equilibrium of its loop, e.g. 1") /
          kDegPerRad;
    }
    if (const toml::node* n = s.get("rate_bound")) {
      c.rate_bound = r.number_in(*n, s.key("rate_bound"), kPositive,
                                 "above this rate [rad/s] a run is diverged", true);
    }
    if (const toml::node* n = s.get("momentum_bound")) {
      c.momentum_bound = r.number_in(*n, s.key("momentum_bound"), kPositive,
                                     "above this wheel momentum [N*m*s] a run is diverged", true);
    }
    if (const toml::node* n = s.get("early_stop")) {
      c.stop_on_certificate = c.stop_on_dwell = r.boolean(*n, s.key("early_stop"));
    }
  }

  // The perturbations' sections, each with the keys its PerturbationKind declares.
  void parse_perturbations() {
    for (const PerturbationKind* kind : perturbation_kinds()) {
      const std::vector<ParamDecl> decls = kind->params();
      // The section's keys: a fixed section's (checked by its own parser too) and those of
      // every perturbation that lives in it.
      Keys allowed;
      for (const auto& [name, keys] : kSections)
        if (name == kind->section()) allowed = *keys;
      allowed = with_perturbation_keys(kind->section(), allowed);
      const Section s = r.section(root, kind->section(), allowed);
      for (const ParamDecl& d : decls) {
        const toml::node* n = param_node(s, decls, d.key);
        if (n == nullptr) continue;
        PerturbationParam p;
        p.key = s.key(d.key);
        p.is_vector = d.is_vector;
        if (d.is_vector) {
          p.value = r.vector_param(*n, p.key);
        } else {
          p.value.comp[0] = r.scalar_param(*n, p.key);
        }
        cfg.perturbation_params.push_back(std::move(p));
      }
    }
  }

  // The node of a declared parameter: the section's key, or for a dotted key the key of the
  // inline table it belongs to (`torque_periodic = { amplitude = [...], phase_deg = [...] }`),
  // whose own keys are checked against the declarations.
  const toml::node* param_node(const Section& s, const std::vector<ParamDecl>& decls,
                               std::string_view key) const {
    const std::string_view head = key_head(key);
    if (head.size() == key.size()) return s.get(std::string(key));
    const toml::node* t = s.get(std::string(head));
    if (t == nullptr) return nullptr;
    const std::string table_key = s.key(std::string(head));
    Keys tails;
    for (const ParamDecl& d : decls)
      if (key_head(d.key) == head)
        tails.emplace_back(std::string_view(d.key).substr(head.size() + 1));
    const toml::table* table = t->as_table();
    if (table == nullptr)
      r.fail(*t, table_key,
             fmt::format("expected a table {{ {} = ... }}, got {}", join(tails),
                         type_phrase(t->type())));
    r.check_keys(*table, table_key, tails, fmt::format("the {} table", table_key));
    return table->get(key.substr(head.size() + 1));
  }

  // The [sweep] table; after [control] and [integrator], whose values it replaces or depends on.
  void parse_sweep() {
    const Section s = r.section(root, "sweep", kSweepKeys);
    if (s.table != nullptr) {
      r.note(*s.table, "sweep");  // where validate()'s issues about the sweep's rows point
      SweepSpec sw;
      const toml::node* pn = s.get("parameter");
      if (pn == nullptr) {
        r.fail(*s.table, s.key("parameter"),
               fmt::format("a sweep needs `parameter`; add parameter = one of {}",
                           quoted_list(words_of<SweepParameter>())));
      }
      // One of the fixed sweep parameters, or a perturbation's scalar parameter.
      // (The keys are kept in a static: Keys holds views.)
      static const std::vector<std::string> perturbation_keys = [] {
        std::vector<std::string> k;
        for (const PerturbationKind* kind : perturbation_kinds())
          for (const ParamDecl& d : kind->params()) {
            if (!d.is_vector) {
              k.push_back(kind->key(d.key));
            } else {
              for (const char* c : {".x", ".y", ".z"}) k.push_back(kind->key(d.key) + c);
            }
          }
        return k;
      }();
      Keys words = words_of<SweepParameter>();
      for (const std::string& k : perturbation_keys) words.emplace_back(k);
      const std::string word = r.one_of(*pn, s.key("parameter"), words, "sweep parameter");
      std::optional<ParamDecl> swept_decl;
      if (const auto fixed = parse_keyword<SweepParameter>(word)) {
        sw.parameter = *fixed;
      } else {
        sw.parameter = SweepParameter::perturbation;
        sw.perturbation_key = word;
        const std::string target = sw.perturbation_target().first;
        for (const PerturbationKind* kind : perturbation_kinds())
          for (const ParamDecl& d : kind->params())
            if (kind->key(d.key) == target) swept_decl = d;
      }
      if (sw.parameter == SweepParameter::omega0 && horizon_in_orbits) {
        r.fail(*pn, s.key("parameter"),
               "sweeping orbit.omega0 with [integrator] orbits would change the horizon with "
               "every value; give t_final in seconds instead");
      }
      const toml::node* vn = s.get("values");
      const toml::node* rn = s.get("range");
      if (vn != nullptr && rn != nullptr) {
        const toml::node& second = later_of(*vn, *rn);
        r.fail(second, s.key(&second == vn ? "values" : "range"),
               "give either values or range, not both; remove one");
      }
      if (vn == nullptr && rn == nullptr) {
        r.fail(*s.table, s.key("values"),
               "a sweep needs `values = [...]` or `range = { from = ..., to = ..., count = ... }`; "
               "add one");
      }
      // Each swept value must be valid for its parameter, as the literal would be.
      const Range allowed =
          swept_decl ? Range{swept_decl->min, swept_decl->max, swept_decl->min_open, false}
          : sw.parameter == SweepParameter::eccentricity ? kEccentricity
          : (sw.parameter == SweepParameter::kd || sw.parameter == SweepParameter::omega0)
              ? kNonNegative
              : kPositive;
      const std::string why =
          fmt::format("every value of {} must be {}", sw.parameter_name(), allowed.describe());
      if (vn != nullptr) {
        const toml::array* a = vn->as_array();
        if (a == nullptr) {
          r.fail(*vn, s.key("values"),
                 fmt::format("expected an array of numbers, got {}; write values = [1.0, 2.0]",
                             type_phrase(vn->type())));
        }
        if (a->empty()) {
          r.fail(*vn, s.key("values"),
                 "a sweep needs at least one value; list them, e.g. values = [0.5, 1.0, 2.0]");
        }
        for (std::size_t i = 0; i < a->size(); ++i) {
          sw.values.push_back(
              r.number_in((*a)[i], fmt::format("{}[{}]", s.key("values"), i), allowed, why));
        }
      } else {
        const std::string key = s.key("range");
        const toml::table* t = rn->as_table();
        if (t == nullptr) {
          r.fail(*rn, key,
                 fmt::format("expected a table, got {}; write range = {{ from = 0.5, to = 2.5, "
                             "count = 5 }}",
                             type_phrase(rn->type())));
        }
        r.check_keys(*t, key, {"from", "to", "count"}, "a sweep range");
        for (const char* f : {"from", "to", "count"}) {
          if (t->get(f) == nullptr) {
            r.fail(*rn, key, fmt::format("a sweep range needs `{}`; give from, to and count", f));
          }
        }
        const double from = r.number_in(*t->get("from"), key + ".from", allowed, why);
        const double to = r.number_in(*t->get("to"), key + ".to", allowed, why);
        const std::int64_t count = r.integer_in(*t->get("count"), key + ".count", 2, 1000000,
                                                "a range has at least its two end points");
        if (from == to) {
          r.fail(*t->get("to"), key + ".to",
                 "from and to are equal, which would repeat one value; use values = [x] for a "
                 "single value");
        }
        // Linear and inclusive of both ends; the last value is set exactly to `to` so that it
        // does not carry the rounding of the step.
        for (std::int64_t i = 0; i < count; ++i) {
          sw.values.push_back(from + (to - from) * static_cast<double>(i) /
                                         static_cast<double>(count - 1));
        }
        sw.values.back() = to;
      }
      // A swept gain replaces the study's own gain, of either kind (the example of
      // docs/MODEL.md#study-config sets K = 13 and sweeps control.K_rel): the base configuration
      // then states the swept quantity at its first value and exactly one gain is set.
      if (sw.parameter == SweepParameter::K_rel) {
        cfg.K.reset();
        cfg.K_rel = Distribution::literal_of(sw.values.front());
      } else if (sw.parameter == SweepParameter::K) {
        cfg.K_rel.reset();
        cfg.K = Distribution::literal_of(sw.values.front());
      } else if (sw.parameter == SweepParameter::perturbation) {
        // A swept perturbation parameter is set by the sweep, which switches it on.
        // (One component of a 3-vector parameter: the others stay as the study sets them, or 0.)
        const auto [key, component] = sw.perturbation_target();
        PerturbationParam* have = nullptr;
        for (PerturbationParam& p : cfg.perturbation_params)
          if (p.key == key) have = &p;
        if (have == nullptr) {
          have = &cfg.perturbation_params.emplace_back();
          have->key = key;
          have->is_vector = swept_decl && swept_decl->is_vector;
          have->value = VectorParam::literal_of(Vec3::Zero());
        }
        have->value.comp[component] = Distribution::literal_of(sw.values.front());
      }
      cfg.sweep = std::move(sw);
    }
  }

  // The [requirements] table.
  void parse_requirements() {
    const Section s = r.section(root, "requirements", kRequirementsKeys);
    RequirementsSpec& q = cfg.requirements;
    if (const toml::node* n = s.get("p_converged_min")) {
      q.p_converged_min = r.number_in(*n, s.key("p_converged_min"), kClosedUnit,
                                      "the least acceptable probability of convergence");
    }
    if (const toml::node* n = s.get("confidence")) {
      q.confidence = r.number_in(*n, s.key("confidence"), kOpenUnit,
                                 "the confidence of the requirement check, e.g. 0.95");
    }
    const toml::node* qn = s.get("t_settle_quantile");
    const toml::node* mn = s.get("t_settle_max");
    if (qn != nullptr) {
      q.t_settle_quantile = r.number_in(*qn, s.key("t_settle_quantile"), kOpenUnit,
                                        "the quantile of the settling time, e.g. 0.95");
    }
    if (mn != nullptr) {
      q.t_settle_max = r.number_in(*mn, s.key("t_settle_max"), kPositive,
                                   "the largest acceptable settling time [s]");
    }
    // A settling-time requirement reads "quantile q of t_settle <= t_settle_max"; one half of
    // it means nothing.
    if ((qn == nullptr) != (mn == nullptr)) {
      const bool has_q = qn != nullptr;
      r.fail(has_q ? *qn : *mn, s.key(has_q ? "t_settle_quantile" : "t_settle_max"),
             fmt::format("needs {} as well (the requirement is: quantile t_settle_quantile of the "
                         "settling time <= t_settle_max); add it",
                         has_q ? "t_settle_max" : "t_settle_quantile"));
    }
  }

  // The [falsify] table (study/falsify.hpp): the claim and the search budget.
  void parse_falsify() {
    const Section s = r.section(root, "falsify", kFalsifyKeys);
    FalsifySpec& f = cfg.falsify;
    const toml::node* claim = s.get("claim");
    const toml::node* p = s.get("p");
    if (claim != nullptr) f.claim = r.keyword<FalsifyClaim>(*claim, s.key("claim"), "claim");
    if (p != nullptr) {
      if (f.claim != FalsifyClaim::p_converged)
        r.fail(*p, s.key("p"),
               "p is the probability of the claim \"p_converged\" (P(converged) >= p); set "
               "claim = \"p_converged\" or remove it");
      f.p = r.number_in(*p, s.key("p"), kOpenUnit,
                        "the claimed least probability of convergence, e.g. 0.99");
    }
    const auto count = [&](const char* key, std::uint64_t& out, std::int64_t lo, const char* hint) {
      if (const toml::node* n = s.get(key))
        out = static_cast<std::uint64_t>(
            r.integer_in(*n, s.key(key), lo, std::int64_t{1} << 40, hint));
    };
    count("configs", f.configs, 1, "the number of designs to sample, e.g. 200");
    count("runs_per_config", f.runs_per_config, 1, "Monte Carlo runs per design, e.g. 100");
    count("refine", f.refine, 0, "Nelder-Mead iterations per refined design (0: no refinement)");
    count("refine_designs", f.refine_designs, 0, "how many of the worst designs to refine");
    count("fresh_runs", f.fresh_runs, 1, "runs of the unbiased re-estimate of the worst design");
    if (const toml::node* n = s.get("seed")) {
      f.seed = static_cast<std::uint64_t>(r.integer_in(*n, s.key("seed"), 0,
                                                       std::numeric_limits<std::int64_t>::max(),
                                                       "the seed is a non-negative integer"));
    }
  }

  // The [[basin_map]] array of tables.
  void parse_basin_maps() {
    if (const toml::node* bn = root.get("basin_map")) {
      const toml::array* maps = bn->as_array();
      if (maps == nullptr || !maps->is_array_of_tables()) {
        r.fail(*bn, "basin_map",
               fmt::format("expected an array of tables, got {}; write each map under its own "
                           "[[basin_map]] header",
                           maps ? "an array of other values" : type_phrase(bn->type())));
      }
      std::map<std::string, const toml::node*> seen;
      for (std::size_t i = 0; i < maps->size(); ++i) {
        const toml::table& t = *maps->get(i)->as_table();
        const std::string prefix = fmt::format("basin_map[{}]", i);
        r.check_keys(t, prefix, {"name", "x", "x_range", "x_bins", "y", "y_range", "y_bins"},
                     "a [[basin_map]]");
        auto need = [&](std::string_view f) -> const toml::node& {
          const toml::node* x = t.get(f);
          if (x == nullptr) {
            r.fail(t, dotted(prefix, f),
                   fmt::format("a basin map needs `{}`; give name, x and x_range", f));
          }
          return *x;
        };
        BasinMapSpec m;
        const toml::node& name_node = need("name");
        m.name = r.string(name_node, prefix + ".name");
        if (!is_plain_name(m.name)) {
          r.fail(name_node, prefix + ".name",
                 fmt::format("\"{}\" is not a plain name; use only letters, digits, '_', '.' and "
                             "'-'",
                             m.name));
        }
        if (auto it = seen.find(m.name); it != seen.end()) {
          r.fail(name_node, prefix + ".name",
                 fmt::format("duplicate basin map name \"{}\" (first used at line {}); give each "
                             "map its own name",
                             m.name, position_of(*it->second).line));
        }
        seen.emplace(m.name, &name_node);
        m.x = r.keyword<MapVariable>(need("x"), prefix + ".x", "basin map variable");
        std::tie(m.x_low, m.x_high) = r.interval(need("x_range"), prefix + ".x_range");
        if (const toml::node* n = t.get("x_bins")) {
          m.x_bins = static_cast<int>(
              r.integer_in(*n, prefix + ".x_bins", 1, 1000, "the number of bins along x"));
        }
        if (const toml::node* yn = t.get("y")) {
          m.y = r.keyword<MapVariable>(*yn, prefix + ".y", "basin map variable");
          if (m.y == m.x) {
            r.fail(*yn, prefix + ".y",
                   fmt::format("y is the same variable as x (\"{}\"); choose another variable or "
                               "remove y for a 1-D map",
                               name_of(m.x)));
          }
          const toml::node* yr = t.get("y_range");
          if (yr == nullptr) {
            r.fail(*yn, prefix + ".y_range", "a 2-D basin map needs y_range = [lo, hi]; add it");
          }
          std::tie(m.y_low, m.y_high) = r.interval(*yr, prefix + ".y_range");
          if (const toml::node* n = t.get("y_bins")) {
            m.y_bins = static_cast<int>(
                r.integer_in(*n, prefix + ".y_bins", 1, 1000, "the number of bins along y"));
          }
        } else {
          for (const char* f : {"y_range", "y_bins"}) {
            if (const toml::node* n = t.get(f)) {
              r.fail(*n, dotted(prefix, f),
                     fmt::format("{} is given without y; add y = one of {} or remove it", f,
                                 quoted_list(kMapVariables)));
            }
          }
        }
        cfg.basin_maps.push_back(std::move(m));
      }
    }
  }

  const toml::table& root;
  const Reader& r;
  StudyConfig cfg;
  bool horizon_in_orbits = false;
};

}  // namespace

namespace {

// What a config given by the user (a file) must have beyond what the reader checks key by key;
// configs stored in results files are read without it, so that files written before these
// rules still replay and compare.
// The defaults of the time-scale keys are tuned for omega0 = 1 (orbital time units: one orbit
// is 2 pi). A real orbit is much slower (every orbit around the Earth has omega0 below
// 1.25e-3 rad/s); with omega0 below kSlowOrbit basin does not apply those defaults, it names
// the keys to set, with the default scaled to the orbit as a suggestion (docs/MODEL.md#units).
constexpr double kSlowOrbit = 0.01;  // rad/s

struct TimeScaleKey {
  const char* section;
  const char* key;
  const char* alt;         // another key that sets the same thing (t_final or orbits), or nullptr
  const char* suggestion;  // with {0} = omega0
};

void check_time_scale_defaults(const toml::table& root, const StudyConfig& cfg,
                               const std::string& source_path) {
  double w = cfg.omega0;
  if (cfg.sweep && cfg.sweep->parameter == SweepParameter::omega0)
    w = *std::min_element(cfg.sweep->values.begin(), cfg.sweep->values.end());
  if (!(w > 0.0) || w >= kSlowOrbit) return;
  static const TimeScaleKey keys[] = {
      {"convergence", "rate_tol", nullptr, "rate_tol = {:.3g}   # rad/s, 1e-4 omega0"},
      // (`window` is where a study with sensor noise states its time at rest instead.)
      {"convergence", "dwell", "window", "dwell = {:.4g}   # s, 10/omega0 (1.6 orbits)"},
      {"integrator", "t_final", "orbits", "orbits = 32   # or t_final = {:.4g} s, 200/omega0"},
      {"initial", "omega_rel", nullptr,
       "omega_rel = {{ dist = \"normal\", mean = 0.0, sigma = {:.3g} }}   # rad/s, 0.1 omega0"},
      {"control", "kd", nullptr,
       "kd = ...   # N*m*s; the default 1 suits J ~ 5 kg*m^2 at omega0 = 1; about "
       "2*sqrt(K*omega0^2*J) damps the target critically"},
  };
  std::string missing, suggest;
  for (const TimeScaleKey& k : keys) {
    const toml::node* sec = root.get(k.section);
    const toml::table* t = sec != nullptr ? sec->as_table() : nullptr;
    if (t != nullptr && (t->get(k.key) != nullptr || (k.alt && t->get(k.alt) != nullptr))) continue;
    if (cfg.sweep && cfg.sweep->parameter == SweepParameter::kd && std::string_view(k.key) == "kd")
      continue;  // a kd sweep sets kd
    // With sensor noise the dwell is replaced by the final window, whose default is one orbit.
    if (std::string_view(k.key) == "dwell" && root.get("sensor") != nullptr) continue;
    missing += fmt::format("{}{}.{}", missing.empty() ? "" : ", ", k.section, k.key);
    const std::string_view key = k.key;
    const double v = key == "rate_tol"    ? 1e-4 * w
                     : key == "dwell"     ? 10.0 / w
                     : key == "t_final"   ? 200.0 / w
                     : key == "omega_rel" ? 0.1 * w
                                          : 0.0;
    suggest += fmt::format("\n  [{}] ", k.section) + fmt::format(fmt::runtime(k.suggestion), v);
  }
  if (missing.empty()) return;
  const toml::node* orbit = root.get("orbit");
  const toml::table* ot = orbit != nullptr ? orbit->as_table() : nullptr;
  const toml::node* wn = ot != nullptr ? ot->get("omega0") : nullptr;
  const toml::source_position pos =
      wn != nullptr && wn->source().begin ? wn->source().begin : toml::source_position{1, 1};
  throw ConfigError(fmt::format(
      "{}:{}:{}: key `orbit.omega0`: {:g} rad/s is the rate of a real orbit (SI units), but the "
      "defaults of {} are tuned for omega0 = 1 (orbital time units) and would misclassify the "
      "runs; set them for this orbit, for instance:{}",
      source_path, pos.line, pos.column, w, missing, suggest));
}

void check_user_config(const toml::table& root, const std::string& source_path) {
  if (root.empty()) {
    throw ConfigError(fmt::format(
        "{}:1:1: the study config holds no settings (it is empty or only comments); a study "
        "needs at least its target, [control] n and m (see studies/quickstart.toml)",
        source_path));
  }
  // The target is the point of a study: it is never guessed (control.target names a sampler).
  const toml::node* control = root.get("control");
  const toml::table* ct = control != nullptr ? control->as_table() : nullptr;
  for (const char* axis : {"n", "m"}) {
    if (ct != nullptr && (ct->get(axis) != nullptr || ct->get("target") != nullptr)) continue;
    const toml::source_position pos =
        ct != nullptr && ct->source().begin ? ct->source().begin : toml::source_position{1, 1};
    throw ConfigError(fmt::format(
        "{}:{}:{}: key `control.{}`: is required: the target body axes n (to point along the "
        "radius vector) and m (along the orbit normal) are what a study is about, so basin "
        "does not guess them; set both, e.g. n = [0.0, 0.0, 1.0] and m = [0.0, 1.0, 0.0] for "
        "the principal target e3/e2",
        source_path, pos.line, pos.column, axis));
  }
}

[[noreturn]] void too_large(const std::string& source_path) {
  throw ConfigError(fmt::format(
      "{}: the study config is larger than {} MiB, the most basin reads; a study config is a "
      "few kilobytes: is this the right file?",
      source_path, kMaxConfigBytes >> 20));
}

// Reads at most kMaxConfigBytes (one byte more shows that there is more), so that /dev/zero or
// an endless pipe is refused without reading it all.
std::string read_bounded(std::istream& in, const std::string& source_path) {
  std::string text;
  std::vector<char> buf(std::size_t{1} << 16);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    text.append(buf.data(), static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxConfigBytes) too_large(source_path);
  }
  if (in.bad())
    throw ConfigError(fmt::format("{}: cannot read the study config; check the file", source_path));
  return text;
}

StudyConfig parse_config(std::string_view toml_text, const std::string& source_path,
                         bool user_file) {
  if (toml_text.size() > kMaxConfigBytes) too_large(source_path);
  toml::table root;
  try {
    root = toml::parse(toml_text, std::string_view(source_path));
  } catch (const toml::parse_error& e) {
    const toml::source_position p =
        e.source().begin ? e.source().begin : toml::source_position{1, 1};
    throw ConfigError(fmt::format("{}:{}:{}: invalid TOML: {}; fix the syntax there", source_path,
                                  p.line, p.column, e.description()));
  }
  const Reader reader(source_path, home_of);
  StudyConfig cfg = StudyParser(root, reader).parse();
  // Checked last, so that a config with another error reports that one first.
  if (user_file) {
    check_user_config(root, source_path);
    check_time_scale_defaults(root, cfg, source_path);
  }
  cfg.source_path = source_path;
  cfg.source_text = std::string(toml_text);
  return cfg;
}

}  // namespace

StudyConfig parse_study_config(std::string_view toml_text, const std::string& source_path) {
  return parse_config(toml_text, source_path, false);
}

StudyConfig parse_user_study_config(std::string_view toml_text, const std::string& source_path) {
  return parse_config(toml_text, source_path, true);
}

StudyConfig read_study_config(const std::string& path) {
  // `-` is the config on stdin (docs/MODEL.md#command-line), e.g. generated by a script.
  if (path == "-") return parse_config(read_bounded(std::cin, "<stdin>"), "<stdin>", true);
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw ConfigError(
        fmt::format("{}: is a directory, not a study config; give the path of a .toml file", path));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw ConfigError(fmt::format("{}: cannot open the study config ({}); check the path", path,
                                  std::strerror(errno)));
  }
  return parse_config(read_bounded(in, path), path, true);
}

bool is_study_name(const std::string& name) {
  return is_plain_name(name) && name.size() <= kMaxNameLength && name != "." && name != "..";
}

std::vector<std::string> config_reader_keys() {
  std::vector<std::string> out;
  for (const auto& [section, keys] : kSections) {
    for (std::string_view k : *keys) out.push_back(fmt::format("{}.{}", section, k));
  }
  for (const PerturbationKind* kind : perturbation_kinds()) {
    for (const ParamDecl& d : kind->params()) out.push_back(kind->key(d.key));
  }
  out.emplace_back("basin_map");
  return out;
}

std::string describe_study(const StudyConfig& cfg) {
  std::string out;
  auto line = [&](std::string_view label, const std::string& text) {
    out += fmt::format("{:<13}{}\n", label, text);
  };
  line("study", fmt::format("{} (from {})", cfg.name, cfg.source_path));
  line("samples", fmt::format("{} per sweep row, seed {}, confidence {:g}", cfg.samples, cfg.seed,
                              cfg.confidence));
  const std::string swept = cfg.sweep ? cfg.sweep->parameter_name() : std::string();
  if (swept == "orbit.omega0") {
    line("orbit", "omega0 swept (see below)");
  } else {
    line("orbit",
         fmt::format("omega0 = {:g} rad/s{}", cfg.omega0,
                     cfg.omega0 > 0.0 ? fmt::format(" (one orbit = {:g} s)", 2.0 * kPi / cfg.omega0)
                                      : std::string(" (torque-free: no orbital motion)")));
  }
  if (swept == "orbit.eccentricity" || cfg.eccentricity > 0.0)
    line("", swept == "orbit.eccentricity"
                 ? std::string("eccentricity swept (see below)")
                 : fmt::format("eccentricity {:g}, true anomaly at t = 0 {:g} deg (omega0 is the "
                               "mean motion; the law uses omega0)",
                               cfg.eccentricity, cfg.true_anomaly0 * 180.0 / kPi));
  line("plant", fmt::format("{}, principal moments {} kg*m^2{}",
                            cfg.gyrostat ? "gyrostat" : "rigid", cfg.inertia.describe(),
                            swept == "plant.inertia_scale" ? ", times the swept scale" : ""));
  if (cfg.inertia_misalignment_deg) {
    line("", fmt::format("principal-axis misalignment {} deg about a random axis",
                         cfg.inertia_misalignment_deg->describe()));
  }
  if (cfg.gyrostat) {
    line("", fmt::format("wheel inertia {} kg*m^2, initial wheel momentum {} N*m*s",
                         cfg.wheel_inertia.describe(), cfg.wheel_momentum0.describe()));
  }
  auto value_or_swept = [&](const char* parameter, const Distribution& d) {
    return swept == parameter ? std::string("swept (see below)") : d.describe();
  };
  const std::string gain = cfg.K ? fmt::format("K = {}", value_or_swept("control.K", *cfg.K))
                                 : fmt::format("K_rel = {} (K = K_rel * max principal moment)",
                                               value_or_swept("control.K_rel", *cfg.K_rel));
  line("control", sampled_target(cfg)
                      ? fmt::format("law {}, target {} (n, m drawn per sample{})",
                                    law_name(cfg.law), name_of(cfg.target),
                                    cfg.target == TargetKind::principal
                                        ? ": signed principal axes of the sampled inertia"
                                        : ": two columns of a Haar-uniform rotation")
                      : fmt::format("law {}, n = {}, m = {}", law_name(cfg.law), fmt_vec(cfg.n),
                                    fmt_vec(cfg.m)));
  line("",
       fmt::format("{}, lambda = K omega0^2, kd = {}", gain, value_or_swept("control.kd", cfg.kd)));
  if (cfg.law == Law::quaternion_pd)
    line("", fmt::format("kp = {}", cfg.kp ? value_or_swept("control.kp", *cfg.kp)
                                           : std::string("lambda (the default)")));
  switch (cfg.model_inertia.kind) {
    case ModelInertiaSpec::Kind::exact:
      line("", "model inertia: exact (the plant's)");
      break;
    case ModelInertiaSpec::Kind::nominal:
      line("", "model inertia: the nominal plant");
      break;
    case ModelInertiaSpec::Kind::given:
      line("", fmt::format("model inertia: principal moments {} kg*m^2",
                           cfg.model_inertia.principal.describe()));
      break;
  }
  line("initial", cfg.attitude.kind == AttitudeSpec::Kind::uniform
                      ? std::string("attitude uniform on SO(3)")
                      : fmt::format("attitude within {:g} deg of the target",
                                    cfg.attitude.max_angle * kDegPerRad));
  line("", fmt::format("omega_rel {} rad/s", cfg.omega_rel.describe()));
  const IntegratorOptions& o = cfg.integrator;
  line("integrator", fmt::format("{}, rtol {:g}, atol {:g}, t_final {:g} s, max_steps {}",
                                 method_name(o.method), o.rtol, o.atol, o.t_final, o.max_steps));
  if (o.method == Method::rk4) {
    line("", fmt::format("fixed step {}", o.fixed_step > 0.0 ? fmt::format("{:g} s", o.fixed_step)
                                                             : std::string("default")));
  }
  if (o.min_step > 0.0 || std::isfinite(o.max_step) || std::isfinite(o.max_wall_seconds)) {
    line("", fmt::format("min_step {:g} s, max_step {:g} s, max_wall_seconds {:g}", o.min_step,
                         o.max_step, o.max_wall_seconds));
  }
  const ConvergenceOptions& c = cfg.convergence;
  line("convergence", fmt::format("rule {}, angle_tol {:g} deg, rate_tol {:g} rad/s, dwell {:g} s",
                                  name_of(c.rule), c.angle_tol * kDegPerRad, c.rate_tol, c.dwell));
  line("", fmt::format("window {}, pointing_quantile {:g}, drift_fraction {:g}, "
                       "equilibrium_margin {:g} deg",
                       c.window > 0.0 ? fmt::format("{:g} s", c.window) : std::string("one orbit"),
                       c.pointing_quantile, c.drift_fraction, c.equilibrium_margin * kDegPerRad));
  line("",
       fmt::format("rate_bound {:g} rad/s, momentum_bound {:g} N*m*s, early stop {}", c.rate_bound,
                   c.momentum_bound, c.stop_on_certificate || c.stop_on_dwell ? "on" : "off"));
  for (const PerturbationKind* kind : perturbation_kinds()) {
    if (!kind->active(cfg)) continue;
    for (const ParamDecl& d : kind->params()) {
      const PerturbationParam* p = cfg.find_param(kind->key(d.key));
      if (p == nullptr) continue;
      line(kind->section(),
           fmt::format("{} = {} {}", d.key,
                       p->is_vector ? p->value.describe() : p->value.comp[0].describe(), d.units));
    }
  }
  std::size_t rows = 1;
  if (cfg.sweep) {
    rows = cfg.sweep->values.size();
    std::string vals;
    for (std::size_t i = 0; i < rows; ++i)
      vals += (i > 0 ? ", " : "") + fmt_num(cfg.sweep->values[i]);
    line("sweep", fmt::format("{} over {} values: {}", cfg.sweep->parameter_name(), rows, vals));
  }
  const RequirementsSpec& q = cfg.requirements;
  if (q.p_converged_min || q.t_settle_max) {
    std::string text;
    if (q.p_converged_min) text += fmt::format("P(converged) >= {:g}", *q.p_converged_min);
    if (q.t_settle_max) {
      text += fmt::format("{}t_settle quantile {:g} <= {:g} s", text.empty() ? "" : ", ",
                          *q.t_settle_quantile, *q.t_settle_max);
    }
    line("requirements", fmt::format("{} at confidence {:g}", text, q.confidence));
  }
  for (const BasinMapSpec& m : cfg.basin_maps) {
    std::string text = fmt::format("{}: {} in [{:g}, {:g}] ({} bins)", m.name, name_of(m.x),
                                   m.x_low, m.x_high, m.x_bins);
    if (m.y) {
      text += fmt::format(" x {} in [{:g}, {:g}] ({} bins)", name_of(*m.y), m.y_low, m.y_high,
                          m.y_bins);
    }
    line("basin map", text);
  }
  line("would run", fmt::format("{} run(s) = {} sweep row(s) x {} samples",
                                static_cast<std::uint64_t>(rows) * cfg.samples, rows, cfg.samples));
  return out;
}

}  // namespace basin
