#include "io/config_schema.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "io/config_reader.hpp"
#include "io/results_file.hpp"
#include "io/toml_reader.hpp"
#include "io/toml_text.hpp"
#include "perturb/registry.hpp"

namespace basin {

namespace {

using namespace toml_text;
using namespace toml_read;
constexpr std::int64_t kIntMax = std::numeric_limits<std::int64_t>::max();

std::string g(double v) {
  return fmt::format("{:g}", v);
}
std::string with_units(const std::string& value, const std::string& units) {
  return units.empty() ? value : value + " " + units;
}

// A key's declaration without its functions: the builders below add them.
KeyDecl key(std::string section, std::string name, std::string units, std::string meaning,
            std::string default_text, FieldRole role) {
  KeyDecl d;
  d.section = std::move(section);
  d.key = std::move(name);
  d.units = std::move(units);
  d.meaning = std::move(meaning);
  d.default_text = std::move(default_text);
  d.role = role;
  return d;
}

// The common shape of a key that is always written: `write` gives the TOML, `text` the exact
// compare text, `shown` the text for people.
template <class Write, class Text>
KeyDecl& written(KeyDecl& d, Write write, Text text) {
  d.write = [write](const StudyConfig& c) -> std::optional<std::string> { return write(c); };
  d.text = text;
  const std::string units = d.units;
  d.shown = [text, units](const StudyConfig& c) -> std::optional<std::string> {
    return with_units(text(c), units);
  };
  return d;
}

// A number (`get(c)` its member), checked against `range`, stored times `scale`.
template <class Get>
KeyDecl number(KeyDecl d, Get get, Range range, std::string hint, bool allow_inf = false) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.number_in(k.node, k.key, range, hint, allow_inf);
  };
  written(
      d, [get](const StudyConfig& c) { return num(get(c)); },
      [get](const StudyConfig& c) { return num(get(c)); });
  d.shown = [get, u = d.units](const StudyConfig& c) -> std::optional<std::string> {
    return with_units(g(get(c)), u);
  };
  return d;
}

// An angle given in degrees and stored in radians, written back exactly.
template <class Get>
KeyDecl degrees_key(KeyDecl d, Get get, Range range, std::string hint) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.number_in(k.node, k.key, range, hint) / kDegPerRad;
  };
  const auto to_rad = [](double deg) { return deg / kDegPerRad; };
  written(
      d, [get, to_rad](const StudyConfig& c) { return degrees(get(c), to_rad); },
      [get](const StudyConfig& c) { return num(get(c) * kDegPerRad); });
  d.shown = [get](const StudyConfig& c) -> std::optional<std::string> {
    return g(get(c) * kDegPerRad) + " deg";
  };
  return d;
}

template <class Get>
KeyDecl integer(KeyDecl d, Get get, std::int64_t lo, std::int64_t hi, std::string hint) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    using T = std::remove_reference_t<decltype(get(c))>;
    get(c) = static_cast<T>(k.r.integer_in(k.node, k.key, lo, hi, hint));
  };
  const auto text = [get](const StudyConfig& c) { return fmt::format("{}", get(c)); };
  return written(d, text, text);
}

template <class E, class Get>
KeyDecl word(KeyDecl d, Get get, std::string what) {
  d.read = [=](const KeyRead& k, StudyConfig& c) { get(c) = k.r.keyword<E>(k.node, k.key, what); };
  written(
      d, [get](const StudyConfig& c) { return quoted(name_of(get(c))); },
      [get](const StudyConfig& c) { return std::string(name_of(get(c))); });
  return d;
}

// A scalar parameter (a literal or a distribution); `must`: the set every draw lies in.
template <class Get>
KeyDecl scalar(KeyDecl d, Get get, std::optional<Range> must = std::nullopt,
               std::string hint = {}) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.scalar_param(k.node, k.key, must ? &*must : nullptr, hint);
  };
  written(
      d, [get](const StudyConfig& c) { return dist(get(c)); },
      [get](const StudyConfig& c) { return get(c).describe(true); });
  d.shown = [get, u = d.units](const StudyConfig& c) -> std::optional<std::string> {
    return with_units(get(c).describe(), u);
  };
  return d;
}

// The writer, the unset comment, the text and the shown value of an optional parameter
// (std::optional<Distribution> or std::optional<VectorParam>), `write` giving its TOML.
template <class Get, class Write>
KeyDecl optional_param(KeyDecl d, Get get, std::string unset, Write write) {
  d.write = [get, write](const StudyConfig& c) -> std::optional<std::string> {
    if (!get(c)) return std::nullopt;
    return write(*get(c));
  };
  if (!unset.empty()) d.unset = [unset, k = d.key](const StudyConfig&) { return k + ": " + unset; };
  d.text = [get](const StudyConfig& c) {
    return get(c) ? get(c)->describe(true) : std::string("(unset)");
  };
  d.shown = [get, u = d.units](const StudyConfig& c) -> std::optional<std::string> {
    if (!get(c)) return std::nullopt;
    return with_units(get(c)->describe(), u);
  };
  return d;
}

// An optional scalar parameter (std::optional<Distribution>); unset: the comment `unset`.
template <class Get>
KeyDecl optional_scalar(KeyDecl d, Get get, std::string unset, std::optional<Range> must = {},
                        std::string hint = {}) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.scalar_param(k.node, k.key, must ? &*must : nullptr, hint);
  };
  return optional_param(d, get, unset, [](const Distribution& x) { return dist(x); });
}

template <class Get>
KeyDecl vector(KeyDecl d, Get get, std::optional<Range> must = std::nullopt,
               std::string hint = {}) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.vector_param(k.node, k.key, must ? &*must : nullptr, hint);
  };
  written(
      d, [get](const StudyConfig& c) { return vec(get(c)); },
      [get](const StudyConfig& c) { return get(c).describe(true); });
  d.shown = [get, u = d.units](const StudyConfig& c) -> std::optional<std::string> {
    return with_units(get(c).describe(), u);
  };
  return d;
}

// An optional vector parameter (std::optional<VectorParam>); unset: the comment `unset`.
template <class Get>
KeyDecl optional_vector(KeyDecl d, Get get, std::string unset) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.vector_param(k.node, k.key, nullptr, {});
  };
  return optional_param(d, get, unset, [](const VectorParam& x) { return vec(x); });
}

// An optional number (std::optional<double>).
template <class Get>
KeyDecl optional_number(KeyDecl d, Get get, Range range, std::string hint, std::string unset) {
  d.read = [=](const KeyRead& k, StudyConfig& c) {
    get(c) = k.r.number_in(k.node, k.key, range, hint);
  };
  d.write = [get](const StudyConfig& c) -> std::optional<std::string> {
    if (!get(c)) return std::nullopt;
    return num(*get(c));
  };
  if (!unset.empty()) d.unset = [unset, k = d.key](const StudyConfig&) { return k + ": " + unset; };
  d.text = [get](const StudyConfig& c) { return get(c) ? num(*get(c)) : std::string("(unset)"); };
  d.shown = [get, u = d.units](const StudyConfig& c) -> std::optional<std::string> {
    if (!get(c)) return std::nullopt;
    return with_units(g(*get(c)), u);
  };
  return d;
}

// Shown only where `applies(c)` holds (kp of the quaternion PD law, the wheels of a gyrostat).
template <class Applies>
KeyDecl only_if(KeyDecl d, Applies applies) {
  auto shown = d.shown;
  d.shown = [shown, applies](const StudyConfig& c) -> std::optional<std::string> {
    return applies(c) ? shown(c) : std::nullopt;
  };
  return d;
}

// Shown only when its value differs from the default's ([falsify], read by `basin falsify`
// only, is part of every study).
KeyDecl unless_default(KeyDecl d) {
  return only_if(d, [text = d.text](const StudyConfig& c) {
    static const StudyConfig defaults;
    return text(c) != text(defaults);
  });
}

// A key its section's rules read (io/config_reader.cpp) or that another key's text covers.
KeyDecl read_by_rules(KeyDecl d) {
  d.read = nullptr;
  return d;
}

// ---- the sections ----------------------------------------------------------------------------

void study_keys(std::vector<KeyDecl>& s) {
  KeyDecl name = key("study", "name", "",
                     "output name (`results/<name>.h5`; 1–200 letters, digits, `_`, `.`, `-`)",
                     "`study`", FieldRole::computation);
  name.read = [](const KeyRead& k, StudyConfig& c) {
    c.name = k.r.string(k.node, k.key);
    if (!is_plain_name(c.name))
      k.r.fail(k.node, k.key,
               fmt::format("\"{}\" is not a plain name (it names the output file); use only "
                           "letters, digits, '_', '.' and '-'",
                           c.name));
    if (c.name.size() > kMaxNameLength || c.name == "." || c.name == "..")
      k.r.fail(k.node, k.key,
               fmt::format("is {} characters long{}, but it names the output file "
                           "(results/<name>.h5); use a name of 1 to {} characters other than "
                           "'.' and '..'",
                           c.name.size(), c.name.size() > 40 ? "" : " (\"" + c.name + "\")",
                           kMaxNameLength));
  };
  s.push_back(written(
      name, [](const StudyConfig& c) { return quoted(c.name); },
      [](const StudyConfig& c) { return c.name; }));
  s.push_back(integer(
      key("study", "samples", "", "runs per sweep value", "1000", FieldRole::computation),
      [](auto& c) -> auto& { return c.samples; }, 1, kIntMax, "a study needs at least one sample"));
  s.push_back(integer(
      key("study", "seed", "", "master seed", "1", FieldRole::computation),
      [](auto& c) -> auto& { return c.seed; }, 0, kIntMax, "the seed is a non-negative integer"));
  s.push_back(number(
      key("study", "confidence", "", "level of the summary's intervals", "0.95",
          FieldRole::computation),
      [](auto& c) -> auto& { return c.confidence; }, kOpenUnit, "a confidence level such as 0.95"));
}

void orbit_keys(std::vector<KeyDecl>& s) {
  s.push_back(number(
      key("orbit", "omega0", "rad/s",
          "orbital rate ω0 (the mean motion of an eccentric orbit); 1 works in orbital time units "
          "(one orbit = 2π); below 0.01 rad/s (a real orbit) the defaults marked † do not apply "
          "and the study must set those keys ([docs/MODEL.md](docs/MODEL.md#units)); at most 1e3",
          "1", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.omega0; }, kNonNegative,
      "the orbital rate [rad/s] is >= 0 (0 gives a torque-free case)"));
  s.push_back(number(
      key("orbit", "eccentricity", "", "eccentric orbit, 0 ≤ e < 1", "0", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.eccentricity; }, kEccentricity,
      "an elliptic orbit has 0 <= e < 1"));
  KeyDecl nu0 =
      key("orbit", "true_anomaly0_deg", "deg", "true anomaly at t = 0", "0", FieldRole::hypothesis);
  nu0.read = [](const KeyRead& k, StudyConfig& c) {
    c.true_anomaly0 =
        k.r.number_in(k.node, k.key, Range{}, "the true anomaly at t = 0 [deg]") * kPi / 180.0;
  };
  written(
      nu0,
      [](const StudyConfig& c) {
        return degrees(c.true_anomaly0, [](double d) { return d * kPi / 180.0; });
      },
      [](const StudyConfig& c) { return num(c.true_anomaly0); });
  s.push_back(nu0);
}

void plant_keys(std::vector<KeyDecl>& s) {
  KeyDecl model = key("plant", "model", "",
                      "`\"rigid\"` or `\"gyrostat\"` (wheels on the body axes, driven by law "
                      "`\"gyrostat\"` or `\"quaternion_pd\"`)",
                      "rigid (gyrostat for law = \"gyrostat\")", FieldRole::hypothesis);
  s.push_back(read_by_rules(written(
      model, [](const StudyConfig& c) { return quoted(c.gyrostat ? "gyrostat" : "rigid"); },
      [](const StudyConfig& c) { return std::string(c.gyrostat ? "gyrostat" : "rigid"); })));
  s.push_back(vector(
      key("plant", "inertia", "kg*m^2",
          "principal moments (for a gyrostat, Θ*, the total inertia); redrawn until physical "
          "(positive, triangle inequality); within [1e-12, 1e12]",
          "[4, 5, 6]", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.inertia; }));
  s.push_back(optional_scalar(
      key("plant", "inertia_misalignment_deg", "deg",
          "rotation of the principal axes about a random axis by this angle", "none",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.inertia_misalignment_deg; },
      "none (principal axes on the body axes)"));
  s.push_back(optional_vector(
      key("plant", "inertia_products", "kg*m^2",
          "off-diagonal elements [Θyz, Θxz, Θxy] of the inertia tensor (then `inertia` is its "
          "diagonal); moments and products redrawn together until the tensor is physical",
          "none", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.inertia_products; }, "none (a diagonal tensor)"));
  const auto gyrostat_only = [](const char* k, std::string hint, std::optional<Range> must) {
    return [k, hint, must](const KeyRead& kr, StudyConfig& c, VectorParam& into) {
      if (!c.gyrostat)
        kr.r.fail(kr.node, kr.key,
                  fmt::format("{} applies only to a gyrostat; set model = \"gyrostat\" (with "
                              "law = \"gyrostat\" or \"quaternion_pd\") or remove it",
                              k));
      into = kr.r.vector_param(kr.node, kr.key, must ? &*must : nullptr, hint);
    };
  };
  for (const char* k : {"wheel_inertia", "wheel_momentum0"}) {
    const bool inertia = std::string_view(k) == "wheel_inertia";
    KeyDecl d = vector(
        key("plant", k, inertia ? "kg*m^2" : "N*m*s",
            inertia ? "gyrostat only: wheel axial inertias I"
                    : "gyrostat only: initial wheel momentum H(0)",
            "[0, 0, 0]", FieldRole::hypothesis),
        [inertia](auto& c) -> auto& { return inertia ? c.wheel_inertia : c.wheel_momentum0; });
    const auto read = gyrostat_only(k, inertia ? "a wheel's axial inertia is >= 0 [kg*m^2]" : "",
                                    inertia ? std::optional<Range>(kNonNegative) : std::nullopt);
    d.read = [read, inertia](const KeyRead& kr, StudyConfig& c) {
      read(kr, c, inertia ? c.wheel_inertia : c.wheel_momentum0);
    };
    auto write = d.write;
    d.write = [write](const StudyConfig& c) -> std::optional<std::string> {
      return c.gyrostat ? write(c) : std::nullopt;
    };
    s.push_back(only_if(d, [](const StudyConfig& c) { return c.gyrostat; }));
  }
}

// control.law, and the target: the fixed axes n and m or the sampler `target`.
void law_and_target_keys(std::vector<KeyDecl>& s) {
  KeyDecl law = key("control", "law", "",
                    "`\"full_state\"` (1.4), `\"rate_free\"` (1.21), `\"gyrostat\"` (2.5), or the "
                    "textbook baseline `\"quaternion_pd\"` (a rigid or a gyrostat plant)",
                    "full_state (gyrostat for a gyrostat plant)", FieldRole::hypothesis);
  s.push_back(read_by_rules(written(
      law, [](const StudyConfig& c) { return quoted(law_name(c.law)); },
      [](const StudyConfig& c) { return std::string(law_name(c.law)); })));
  for (const char* axis : {"n", "m"}) {
    const bool is_n = axis[0] == 'n';
    KeyDecl d =
        key("control", axis, "",
            is_n ? "body axis to align with the radius vector; **required** (or `target`)"
                 : "body axis to align with the orbit normal, orthogonal to n; **required** "
                   "(or `target`)",
            "none: required", FieldRole::hypothesis);
    d.read = [is_n](const KeyRead& k, StudyConfig& c) {
      (is_n ? c.n : c.m) = k.r.literal_vec3(k.node, k.key);
    };
    d.write = [is_n](const StudyConfig& c) -> std::optional<std::string> {
      if (sampled_target(c)) return std::nullopt;  // drawn per sample: `target` is written
      return vec3(is_n ? c.n : c.m);
    };
    d.text = [is_n](const StudyConfig& c) {
      const Vec3& v = is_n ? c.n : c.m;
      return fmt::format("[{}, {}, {}]", v[0], v[1], v[2]);
    };
    d.shown = [is_n](const StudyConfig& c) -> std::optional<std::string> {
      if (sampled_target(c)) return std::nullopt;
      return fmt_vec(is_n ? c.n : c.m);
    };
    s.push_back(d);
  }
  KeyDecl target = key("control", "target", "",
                       "instead of n, m: `\"random\"` (Haar-uniform orthonormal pair per sample) "
                       "or `\"principal\"` (signed principal axes of the sampled inertia)",
                       "none (fixed n, m)", FieldRole::hypothesis);
  target.read = [](const KeyRead& k, StudyConfig& c) {
    c.target = k.r.keyword<TargetKind>(k.node, k.key, "target sampler");
  };
  target.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!sampled_target(c)) return std::nullopt;
    return quoted(name_of(c.target));
  };
  target.text = [](const StudyConfig& c) {
    return std::string(sampled_target(c) ? name_of(c.target) : "fixed");
  };
  target.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!sampled_target(c)) return std::nullopt;
    return std::string(name_of(c.target)) + (c.target == TargetKind::principal
                                                 ? " (signed principal axes of the sampled inertia)"
                                                 : " (two columns of a Haar-uniform rotation)");
  };
  s.push_back(target);
}

// The gains: K or K_rel, kd, and quaternion_pd's kp.
void gain_keys(std::vector<KeyDecl>& s) {
  // K and K_rel: one of the two (the section's rules); quaternion_pd uses K only without kp.
  const auto uses_K = [](const StudyConfig& c) { return c.law != Law::quaternion_pd || !c.kp; };
  KeyDecl K = optional_scalar(
      key("control", "K", "kg*m^2", "the gain: λ = K ω0²", "13", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.K; }, "", kPositive,
      "the gain K (lambda = K omega0^2) is positive");
  K.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (c.K_rel || !c.K) return std::nullopt;  // one gain is written: K_rel takes its place
    return dist(*c.K);
  };
  s.push_back(only_if(K, uses_K));
  KeyDecl Krel = optional_scalar(
      key("control", "K_rel", "",
          "instead of K: K / max principal moment of the controller's model; at most 1e6", "none",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.K_rel; }, "", kPositive,
      "the gain K_rel = K / max principal moment is positive");
  s.push_back(only_if(Krel, uses_K));
  s.push_back(scalar(
      key("control", "kd", "N*m*s", "damping gain", "1 †", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.kd; }, kNonNegative,
      "the damping gain kd is >= 0 (0 is undamped)"));
  KeyDecl kp = optional_scalar(
      key("control", "kp", "N*m", "`quaternion_pd` only: attitude stiffness [N·m/rad]", "λ = K ω0²",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.kp; }, "lambda = K omega0^2 (quaternion_pd only)", kPositive,
      "the attitude gain kp [N*m] is positive");
  auto read_kp = kp.read;
  kp.read = [read_kp](const KeyRead& k, StudyConfig& c) {
    if (c.law != Law::quaternion_pd)
      k.r.fail(k.node, k.key,
               fmt::format("kp is the attitude gain of the quaternion_pd law; law {} has none "
                           "(its stiffness is K)",
                           law_name(c.law)));
    read_kp(k, c);
  };
  kp.text = [](const StudyConfig& c) {
    return c.kp ? c.kp->describe(true) : std::string("lambda");
  };
  s.push_back(only_if(kp, [](const StudyConfig& c) { return c.law == Law::quaternion_pd; }));
}

// control.model_inertia, the controller's model of the inertia.
void model_inertia_key(std::vector<KeyDecl>& s) {
  KeyDecl model = key("control", "model_inertia", "kg*m^2",
                      "controller's model Θ̂: `\"exact\"` (= plant, per sample), `\"nominal\"` (the "
                      "nominal plant), or principal moments (literal or distribution)",
                      "exact", FieldRole::hypothesis);
  model.read = [](const KeyRead& k, StudyConfig& c) {
    if (k.node.is_string()) {
      c.model_inertia.kind = k.r.keyword<ModelInertiaKind>(k.node, k.key, "model_inertia");
    } else if (k.node.is_array() || k.node.is_table()) {
      c.model_inertia.kind = ModelInertiaSpec::Kind::given;
      c.model_inertia.principal = k.r.vector_param(k.node, k.key);
    } else {
      k.r.fail(k.node, k.key,
               fmt::format("expected \"exact\", \"nominal\", principal moments [A, B, C] or a "
                           "distribution table, got {}; write e.g. model_inertia = \"exact\"",
                           type_phrase(k.node.type())));
    }
  };
  written(
      model,
      [](const StudyConfig& c) {
        return c.model_inertia.kind == ModelInertiaSpec::Kind::given
                   ? vec(c.model_inertia.principal)
                   : quoted(name_of(c.model_inertia.kind));
      },
      [](const StudyConfig& c) {
        return c.model_inertia.kind == ModelInertiaSpec::Kind::given
                   ? c.model_inertia.principal.describe(true)
                   : std::string(name_of(c.model_inertia.kind));
      });
  model.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    switch (c.model_inertia.kind) {
      case ModelInertiaSpec::Kind::exact:
        return std::string("exact (the plant's)");
      case ModelInertiaSpec::Kind::nominal:
        return std::string("the nominal plant");
      case ModelInertiaSpec::Kind::given:
        break;
    }
    return "principal moments " + c.model_inertia.principal.describe() + " kg*m^2";
  };
  s.push_back(model);
}

void control_keys(std::vector<KeyDecl>& s) {
  law_and_target_keys(s);
  gain_keys(s);
  model_inertia_key(s);
}

void initial_keys(std::vector<KeyDecl>& s) {
  KeyDecl att = key("initial", "attitude", "",
                    "`\"uniform\"` (Haar measure on SO(3)) or `{ dist = \"ball\", max_angle_deg = "
                    "X }` (uniform in the geodesic ball around the target)",
                    "uniform", FieldRole::hypothesis);
  att.read = [](const KeyRead& k, StudyConfig& c) {
    if (k.node.is_string()) {
      k.r.one_of(k.node, k.key, {name_of(AttitudeKind::uniform)}, "attitude distribution");
      c.attitude.kind = AttitudeSpec::Kind::uniform;
      return;
    }
    const toml::table* t = k.node.as_table();
    if (t == nullptr)
      k.r.fail(k.node, k.key,
               fmt::format("expected \"uniform\" or {{ dist = \"ball\", max_angle_deg = ... }}, "
                           "got {}",
                           type_phrase(k.node.type())));
    const toml::node* dn = t->get("dist");
    if (dn == nullptr)
      k.r.fail(k.node, k.key,
               "an attitude table needs dist = \"ball\"; write { dist = \"ball\", "
               "max_angle_deg = 30 }");
    k.r.one_of(*dn, k.key + ".dist", {name_of(AttitudeKind::ball)}, "attitude distribution");
    k.r.check_keys(*t, k.key, {"dist", "max_angle_deg"}, "a ball attitude distribution");
    const toml::node* an = t->get("max_angle_deg");
    if (an == nullptr)
      k.r.fail(k.node, k.key,
               "a ball attitude distribution needs `max_angle_deg`; add e.g. max_angle_deg = 30");
    c.attitude.kind = AttitudeSpec::Kind::ball;
    c.attitude.max_angle =
        k.r.number_in(*an, k.key + ".max_angle_deg", Range{0.0, 180.0, true, false},
                      "it is the largest rotation angle from the target [deg]; 180 covers all "
                      "attitudes") /
        kDegPerRad;
  };
  written(
      att,
      [](const StudyConfig& c) {
        if (c.attitude.kind != AttitudeSpec::Kind::ball) return quoted("uniform");
        return fmt::format("{{ dist = \"ball\", max_angle_deg = {} }}",
                           degrees(c.attitude.max_angle, [](double d) { return d / kDegPerRad; }));
      },
      [](const StudyConfig& c) {
        if (c.attitude.kind == AttitudeSpec::Kind::uniform) return std::string("uniform");
        return fmt::format("ball(max_angle_deg = {})", c.attitude.max_angle * kDegPerRad);
      });
  att.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (c.attitude.kind == AttitudeSpec::Kind::uniform) return std::string("uniform on SO(3)");
    return fmt::format("within {:g} deg of the target", c.attitude.max_angle * kDegPerRad);
  };
  s.push_back(att);
  s.push_back(vector(
      key("initial", "omega_rel", "rad/s", "initial ω1 per component", "normal, σ = 0.1 †",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.omega_rel; }));
}

// The method and its error tolerances.
void method_keys(std::vector<KeyDecl>& s) {
  s.push_back(word<Method>(
      key("integrator", "method", "",
          "`\"auto\"` (the fastest measured stepper for the tolerance, "
          "[docs/PERFORMANCE.md](docs/PERFORMANCE.md)), `\"dopri5\"`, `\"rkf78\"`, "
          "`\"cash_karp54\"`, `\"dop853\"` (adaptive) or `\"rk4\"` (fixed `fixed_step`)",
          "auto", FieldRole::computation),
      [](auto& c) -> auto& { return c.integrator.method; }, "integration method"));
  for (const char* tol : {"rtol", "atol"}) {
    const bool rel = tol[0] == 'r';
    KeyDecl d = number(
        key("integrator", tol, "",
            rel ? "relative error tolerance, below 1" : "absolute error tolerance, below 1",
            rel ? "1e-9" : "1e-12", FieldRole::computation),
        [rel](auto& c) -> auto& { return rel ? c.integrator.rtol : c.integrator.atol; }, kPositive,
        rel ? "a relative tolerance such as 1e-9" : "an absolute tolerance such as 1e-12");
    auto read = d.read;
    d.read = [read, rel](const KeyRead& k, StudyConfig& c) {
      read(k, c);
      const double v = rel ? c.integrator.rtol : c.integrator.atol;
      // A tolerance of 1 or more makes every step acceptable, so no run would mean anything.
      if (v >= 1.0)
        k.r.fail(k.node, k.key,
                 fmt::format("must be below 1, got {:g}: {}; use e.g. 1e-9", v,
                             rel ? "a relative tolerance of 1 or more accepts any step"
                                 : "alpha and beta are unit vectors: a tolerance of 1 or more "
                                   "accepts any error in them"));
    };
    s.push_back(d);
  }
}

// The horizon, in seconds or orbits, and the step budget.
void horizon_keys(std::vector<KeyDecl>& s) {
  KeyDecl tf = number(
      key("integrator", "t_final", "s",
          "horizon (or `orbits`: t_final = orbits·2π/ω0; give one of the two)", "200 †",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.integrator.t_final; }, kPositive, "the horizon in seconds");
  tf.covers = {"integrator.orbits"};
  s.push_back(tf);
  KeyDecl orbits = key("integrator", "orbits", "", "the horizon in orbits, instead of t_final",
                       "none", FieldRole::hypothesis);
  orbits.read = [](const KeyRead& k, StudyConfig& c) {
    const double n = k.r.number_in(k.node, k.key, kPositive, "the horizon in orbits");
    if (!(c.omega0 > 0.0))
      k.r.fail(k.node, k.key,
               "an orbit has no duration when [orbit] omega0 = 0; give t_final in seconds");
    c.integrator.t_final = n * 2.0 * kPi / c.omega0;  // one orbit lasts 2π/ω0
  };
  s.push_back(orbits);  // written, compared and shown as t_final
  s.push_back(integer(
      key("integrator", "max_steps", "", "step budget (attempted steps) of a run", "2e6",
          FieldRole::computation),
      [](auto& c) -> auto& { return c.integrator.max_steps; }, 1, kIntMax,
      "the step budget of one run"));
}

// The bounds of the adaptive step and the rk4 step.
void step_size_keys(std::vector<KeyDecl>& s) {
  KeyDecl min_step = number(
      key("integrator", "min_step", "s",
          "smallest step before `integrator_failure`; 0 means 1e-12·max(1, t_final); below t_final",
          "0", FieldRole::computation),
      [](auto& c) -> auto& { return c.integrator.min_step; }, kNonNegative,
      "the smallest step [s] before a run is an integrator_failure (0: 1e-12 t_final)");
  auto read_min = min_step.read;
  min_step.read = [read_min](const KeyRead& k, StudyConfig& c) {
    read_min(k, c);
    const IntegratorOptions& o = c.integrator;
    if (o.min_step >= o.t_final)
      k.r.fail(k.node, k.key,
               fmt::format("min_step = {:g} s is not below the horizon t_final = {:g} s: every "
                           "step would be below it, so every run would end as an "
                           "integrator_failure; lower it (0 means 1e-12 t_final)",
                           o.min_step, o.t_final));
  };
  s.push_back(min_step);
  KeyDecl max_step = number(
      key("integrator", "max_step", "s", "largest step", "inf", FieldRole::computation),
      [](auto& c) -> auto& { return c.integrator.max_step; }, kPositive, "the largest step [s]",
      true);
  auto read_max = max_step.read;
  max_step.read = [read_max](const KeyRead& k, StudyConfig& c) {
    read_max(k, c);
    const IntegratorOptions& o = c.integrator;
    if (o.min_step > o.max_step)
      k.r.fail(k.node, k.key,
               fmt::format("max_step = {:g} is below min_step = {:g}; raise max_step or lower "
                           "min_step",
                           o.max_step, o.min_step));
  };
  s.push_back(max_step);
  KeyDecl fixed = number(
      key("integrator", "fixed_step", "s", "the rk4 step", "0.01", FieldRole::computation),
      [](auto& c) -> auto& { return c.integrator.fixed_step; }, kPositive, "the rk4 step [s]");
  auto read_fixed = fixed.read;
  fixed.read = [read_fixed](const KeyRead& k, StudyConfig& c) {
    if (c.integrator.method != Method::rk4)
      k.r.fail(k.node, k.key,
               fmt::format("fixed_step applies only to method = \"rk4\", but the method is "
                           "\"{}\"; remove it or set method = \"rk4\"",
                           method_name(c.integrator.method)));
    read_fixed(k, c);
  };
  auto write_fixed = fixed.write;
  fixed.write = [write_fixed](const StudyConfig& c) -> std::optional<std::string> {
    if (!(c.integrator.fixed_step > 0.0)) return std::nullopt;
    return write_fixed(c);
  };
  fixed.unset = [](const StudyConfig& c) {
    return std::string(c.integrator.method == Method::rk4 ? "fixed_step: 0.01 s (the rk4 default)"
                                                          : "fixed_step: rk4 only");
  };
  s.push_back(
      only_if(fixed, [](const StudyConfig& c) { return c.integrator.method == Method::rk4; }));
}

void integrator_keys(std::vector<KeyDecl>& s) {
  method_keys(s);
  horizon_keys(s);
  step_size_keys(s);
  s.push_back(number(
      key("integrator", "max_wall_seconds", "s", "per-run wall-clock limit → `timeout`", "60",
          FieldRole::computation),
      [](auto& c) -> auto& { return c.integrator.max_wall_seconds; }, kPositive,
      "the wall-clock limit of one run [s]", true));
}

// The tolerances of a converged run and the final window.
void convergence_tolerance_keys(std::vector<KeyDecl>& s) {
  s.push_back(degrees_key(
      key("convergence", "angle_tol_deg", "deg", "target tolerance on err_n, err_m", "0.1",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.angle_tol; }, Range{0.0, 180.0, true, true},
      "the angle tolerance on err_n and err_m [deg], e.g. 0.1"));
  s.push_back(number(
      key("convergence", "rate_tol", "rad/s", "rest tolerance on \\|ω1\\|", "1e-4 †",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.rate_tol; }, kPositive,
      "the rate below which a run is at rest [rad/s], e.g. 1e-4"));
  s.push_back(only_if(
      number(
          key("convergence", "dwell", "s", "instantaneous rule: how long a run must stay at rest",
              "10 †", FieldRole::hypothesis),
          [](auto& c) -> auto& { return c.convergence.dwell; }, kNonNegative,
          "how long [s] a run must stay at rest"),
      // Under the window rule (also "auto" with noise or forcing) the dwell decides nothing.
      [](const StudyConfig& c) { return !judged_by_window(c); }));
  KeyDecl window = number(
      key("convergence", "window", "s",
          "final window for the pointing statistics and the window rule", "one orbit, 2π/ω0",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.window; }, kPositive,
      "the final window [s] over which pointing is measured (default one "
      "orbit, 2*pi/omega0)");
  window.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!(c.convergence.window > 0.0)) return std::nullopt;
    return num(c.convergence.window);
  };
  window.unset = [](const StudyConfig&) { return std::string("window: one orbit, 2 pi / omega0"); };
  window.text = [](const StudyConfig& c) {
    return c.convergence.window > 0.0 ? num(c.convergence.window) : std::string("one orbit");
  };
  window.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (c.convergence.window > 0.0) return g(c.convergence.window) + " s";
    return c.omega0 > 0.0 ? fmt::format("one orbit ({:g} s)", kTwoPi / c.omega0)
                          : std::string("one orbit");
  };
  s.push_back(window);
}

// The rule that decides convergence and the window rule's parameters.
void convergence_rule_keys(std::vector<KeyDecl>& s) {
  s.push_back(word<ConvergenceRule>(
      key("convergence", "rule", "",
          "`\"auto\"` (the window rule for a noisy or periodically forced loop, else "
          "instantaneous), `\"instantaneous\"`, `\"window\"`",
          "auto", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.rule; }, "convergence rule"));
  s.push_back(number(
      key("convergence", "pointing_quantile", "",
          "window rule: the fraction of the window inside the tolerance", "0.95",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.pointing_quantile; },
      Range{0.5, 1.0, true, false},
      "the fraction of the final window that the error must spend inside the "
      "tolerance, e.g. 0.95"));
  s.push_back(number(
      key("convergence", "drift_fraction", "",
          "the largest trend of the error over the window or a dwell, as a "
          "fraction of the tolerance",
          "0.5", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.drift_fraction; }, Range{0.0, 10.0, true, false},
      "the largest trend of the error over the window, as a fraction of "
      "angle_tol, that is no drift, e.g. 0.5"));
  s.push_back(degrees_key(
      key("convergence", "equilibrium_margin_deg", "deg",
          "at-rest outcomes: how near a rest point (or forced orbit) of the "
          "run's own loop a run must rest",
          "1", FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.equilibrium_margin; },
      Range{0.0, 90.0, true, false},
      "how near [deg] a run must rest to an equilibrium of its loop, e.g. 1"));
}

void convergence_keys(std::vector<KeyDecl>& s) {
  convergence_tolerance_keys(s);
  convergence_rule_keys(s);
  s.push_back(number(
      key("convergence", "rate_bound", "rad/s", "\\|ω1\\| above it → `diverged`", "1e3",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.rate_bound; }, kPositive,
      "above this rate [rad/s] a run is diverged", true));
  s.push_back(number(
      key("convergence", "momentum_bound", "N*m*s", "\\|H\\| above it → `diverged`", "inf",
          FieldRole::hypothesis),
      [](auto& c) -> auto& { return c.convergence.momentum_bound; }, kPositive,
      "above this wheel momentum [N*m*s] a run is diverged", true));
  KeyDecl early = key("convergence", "early_stop", "", "stop a run once its outcome is certain",
                      "true", FieldRole::computation);
  early.read = [](const KeyRead& k, StudyConfig& c) {
    c.convergence.stop_on_certificate = c.convergence.stop_on_dwell = k.r.boolean(k.node, k.key);
  };
  written(
      early,
      [](const StudyConfig& c) {
        return std::string(c.convergence.stop_on_certificate ? "true" : "false");
      },
      [](const StudyConfig& c) {
        return fmt::format("certificate {}, dwell {}", c.convergence.stop_on_certificate,
                           c.convergence.stop_on_dwell);
      });
  early.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    return std::string(c.convergence.stop_on_certificate || c.convergence.stop_on_dwell ? "on"
                                                                                        : "off");
  };
  s.push_back(early);
}

void sweep_keys(std::vector<KeyDecl>& s) {
  // The sweep's three keys are read together by the section's rules (values or range, checked
  // against the swept parameter's range).
  KeyDecl p = key("sweep", "parameter", "",
                  "repeat the study at each value of `control.K`, `control.K_rel`, `control.kd`, "
                  "`control.kp`, `plant.inertia_scale`, `orbit.omega0`, `orbit.eccentricity`, or "
                  "any perturbation key (one component of a vector one, e.g. "
                  "`disturbance.torque_body.y`)",
                  "none", FieldRole::hypothesis);
  p.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.sweep) return std::nullopt;
    return quoted(c.sweep->parameter_name());
  };
  p.text = [](const StudyConfig& c) {
    return c.sweep ? std::string(c.sweep->parameter_name()) : std::string("(none)");
  };
  p.shown = [](const StudyConfig&) -> std::optional<std::string> {
    return std::nullopt;  // shown with the values
  };
  s.push_back(p);
  KeyDecl v =
      key("sweep", "values", "", "the swept values (or `range`)", "", FieldRole::hypothesis);
  v.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.sweep) return std::nullopt;
    return num_list(c.sweep->values);
  };
  v.text = [](const StudyConfig& c) {
    if (!c.sweep) return std::string("(none)");
    std::string t = "[";
    for (std::size_t i = 0; i < c.sweep->values.size(); ++i)
      t += fmt::format("{}{}", i ? ", " : "", c.sweep->values[i]);
    return t + "]";
  };
  v.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.sweep) return std::nullopt;
    std::string t;
    for (std::size_t i = 0; i < c.sweep->values.size(); ++i)
      t += (i ? ", " : "") + g(c.sweep->values[i]);
    return fmt::format("{} over {} values: {}", c.sweep->parameter_name(), c.sweep->values.size(),
                       t);
  };
  v.covers = {"sweep.range"};
  s.push_back(v);
  s.push_back(key("sweep", "range", "", "instead of values: `{ from, to, count }`, linear", "",
                  FieldRole::hypothesis));
}

// [correlation]: the keys and the matrix of a Gaussian copula over dispersed keys
// (docs/MODEL.md#correlated-dispersions). Each item is noted under its own key
// ("correlation.keys[1]", "correlation.matrix[0][1]"), so that validate()'s issues about the
// names and the entries point at them.
std::vector<std::string> correlation_names(const KeyRead& k) {
  const toml::array* a = k.node.as_array();
  if (a == nullptr)
    k.r.fail(k.node, k.key,
             fmt::format("expected an array of key names, got {}; write e.g. keys = "
                         "[\"plant.inertia.x\", \"control.K\"]",
                         type_phrase(k.node.type())));
  k.r.note(k.node, k.key);
  std::vector<std::string> names;
  for (std::size_t i = 0; i < a->size(); ++i)
    names.push_back(k.r.string((*a)[i], fmt::format("{}[{}]", k.key, i)));
  return names;
}

std::vector<std::vector<double>> correlation_rows(const KeyRead& k) {
  const char* example = "write e.g. matrix = [[1.0, 0.5], [0.5, 1.0]]";
  const toml::array* a = k.node.as_array();
  if (a == nullptr)
    k.r.fail(
        k.node, k.key,
        fmt::format("expected an array of rows, got {}; {}", type_phrase(k.node.type()), example));
  k.r.note(k.node, k.key);
  std::vector<std::vector<double>> rows;
  for (std::size_t i = 0; i < a->size(); ++i) {
    const std::string row_key = fmt::format("{}[{}]", k.key, i);
    const toml::array* row = (*a)[i].as_array();
    if (row == nullptr)
      k.r.fail((*a)[i], row_key,
               fmt::format("a row must be an array of numbers, got {}; {}",
                           type_phrase((*a)[i].type()), example));
    k.r.note((*a)[i], row_key);
    rows.emplace_back();
    for (std::size_t j = 0; j < row->size(); ++j)
      rows.back().push_back(k.r.number((*row)[j], fmt::format("{}[{}]", row_key, j)));
  }
  return rows;
}

std::string correlation_keys_toml(const CorrelationSpec& c) {
  std::vector<std::string> items;
  for (const std::string& k : c.keys) items.push_back(quoted(k));
  return "[" + fmt::format("{}", fmt::join(items, ", ")) + "]";
}

std::string correlation_matrix_toml(const CorrelationSpec& c) {
  std::vector<std::string> rows;
  for (const std::vector<double>& row : c.matrix) rows.push_back(num_list(row));
  return "[" + fmt::format("{}", fmt::join(rows, ", ")) + "]";
}

// One of the two keys: `get` its TOML text, `read` its value into the spec.
template <class Text, class Read>
KeyDecl correlation_key(KeyDecl d, Text text, Read read) {
  d.read = [read](const KeyRead& k, StudyConfig& c) {
    if (!c.correlation) c.correlation.emplace();
    read(k, *c.correlation);
  };
  d.write = [text](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.correlation) return std::nullopt;
    return text(*c.correlation);
  };
  d.text = [text](const StudyConfig& c) {
    return c.correlation ? text(*c.correlation) : std::string("(none)");
  };
  d.shown = [text](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.correlation) return std::nullopt;
    return text(*c.correlation);
  };
  return d;
}

void correlation_keys(std::vector<KeyDecl>& s) {
  KeyDecl k = correlation_key(
      key("correlation", "keys", "",
          "dispersed keys drawn together through a Gaussian copula, one component each, e.g. "
          "`[\"plant.inertia.x\", \"control.K\", \"initial.omega_rel.z\"]`; each keeps its "
          "declared marginal",
          "none", FieldRole::hypothesis),
      correlation_keys_toml,
      [](const KeyRead& r, CorrelationSpec& c) { c.keys = correlation_names(r); });
  k.unset = [](const StudyConfig&) {
    return std::string("correlation: none (dispersed keys are drawn independently)");
  };
  s.push_back(k);
  s.push_back(correlation_key(
      key("correlation", "matrix", "",
          "their correlation matrix (of the copula's normals), rows in the order of `keys`: "
          "symmetric, unit diagonal, positive definite",
          "", FieldRole::hypothesis),
      correlation_matrix_toml,
      [](const KeyRead& r, CorrelationSpec& c) { c.matrix = correlation_rows(r); }));
}

// [requirements] metrics: bounds on quantiles of any per-run metric (model/metrics.hpp), one
// string each, e.g. ["err_n_rms_window.p99.73 <= 0.05 deg", "torque_peak.max <= 0.05 N*m"].
KeyDecl metric_bounds_key() {
  KeyDecl d = key("requirements", "metrics", "",
                  "`basin check`: bounds on metric quantiles, e.g. `[\"err_n_rms_window.p99.73 "
                  "<= 0.05 deg\"]`",
                  "none", FieldRole::computation);
  d.read = [](const KeyRead& k, StudyConfig& c) {
    const toml::array* a = k.node.as_array();
    if (a == nullptr)
      k.r.fail(k.node, k.key,
               "expected an array of strings, e.g. [\"err_n_rms_window.p99.73 <= 0.05 deg\"]");
    c.requirements.metrics.clear();
    for (std::size_t i = 0; i < a->size(); ++i) {
      const std::string item_key = fmt::format("{}[{}]", k.key, i);
      const std::string text = k.r.string((*a)[i], item_key);
      std::string error;
      const std::optional<MetricBound> b = parse_metric_bound(text, error);
      if (!b) k.r.fail((*a)[i], item_key, error);
      c.requirements.metrics.push_back(*b);
    }
  };
  const auto text = [](const StudyConfig& c) {
    std::vector<std::string> items;
    for (const MetricBound& b : c.requirements.metrics) items.push_back(quoted(b.text));
    return "[" + fmt::format("{}", fmt::join(items, ", ")) + "]";
  };
  d.write = [text](const StudyConfig& c) -> std::optional<std::string> {
    if (c.requirements.metrics.empty()) return std::nullopt;
    return text(c);
  };
  d.text = text;
  d.shown = [text](const StudyConfig& c) -> std::optional<std::string> {
    if (c.requirements.metrics.empty()) return std::nullopt;
    return text(c);
  };
  return d;
}

void requirements_keys(std::vector<KeyDecl>& s) {
  s.push_back(optional_number(
      key("requirements", "p_converged_min", "", "`basin check`: the least P(converged)", "none",
          FieldRole::computation),
      [](auto& c) -> auto& { return c.requirements.p_converged_min; }, kClosedUnit,
      "the least acceptable probability of convergence", "none"));
  s.push_back(only_if(
      number(
          key("requirements", "confidence", "", "`basin check`: the confidence of the bounds",
              "0.95", FieldRole::computation),
          [](auto& c) -> auto& { return c.requirements.confidence; }, kOpenUnit,
          "the confidence of the requirement check, e.g. 0.95"),
      [](const StudyConfig& c) { return c.requirements.any(); }));
  s.push_back(optional_number(
      key("requirements", "t_settle_quantile", "",
          "`basin check`: the quantile of the settling time (with t_settle_max)", "none",
          FieldRole::computation),
      [](auto& c) -> auto& { return c.requirements.t_settle_quantile; }, kOpenUnit,
      "the quantile of the settling time, e.g. 0.95", ""));
  s.push_back(optional_number(
      key("requirements", "t_settle_max", "s",
          "`basin check`: the largest acceptable settling time at that quantile", "none",
          FieldRole::computation),
      [](auto& c) -> auto& { return c.requirements.t_settle_max; }, kPositive,
      "the largest acceptable settling time [s]", ""));
  // One comment names the pair.
  s[s.size() - 2].unset = [](const StudyConfig&) {
    return std::string("t_settle_quantile, t_settle_max: none");
  };
  s.push_back(metric_bounds_key());
}

// ---- [output] trajectories ------------------------------------------------------------------

// The words of a `select`, split at blanks.
std::vector<std::string> words(const std::string& text) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && text[i] == ' ') ++i;
    const std::size_t j = std::min(text.find(' ', i), text.size());
    if (j > i) out.push_back(text.substr(i, j - i));
    i = j;
  }
  return out;
}

// "rows 3,17,42" (blanks after the commas allowed): ascending, distinct.
std::vector<std::uint64_t> parse_rows(const KeyRead& k, const std::string& list) {
  std::vector<std::uint64_t> rows;
  std::size_t i = 0;
  while (i <= list.size()) {
    const std::size_t j = std::min(list.find(',', i), list.size());
    std::string item = list.substr(i, j - i);
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    const bool digits = !item.empty() && item.size() <= 18 &&
                        item.find_first_not_of("0123456789") == std::string::npos;
    if (!digits)
      k.r.fail(
          k.node, k.key,
          fmt::format("\"{}\" in the row list is not a row number; write e.g. \"rows 3,17,42\"",
                      item));
    rows.push_back(std::stoull(item));
    i = j + 1;
  }
  std::sort(rows.begin(), rows.end());
  rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
  if (rows.size() > kMaxKeptRuns)
    k.r.fail(k.node, k.key,
             fmt::format("names {} rows; a study keeps at most {} trajectories", rows.size(),
                         kMaxKeptRuns));
  return rows;
}

// "worst 20 by err_n_rms_window", "best 5 by t_settle".
void parse_ranked(const KeyRead& k, const std::vector<std::string>& w, TrajectoryKeep& keep) {
  const std::string usage = "write e.g. \"worst 20 by err_n_rms_window\"";
  if (w.size() != 4 || w[2] != "by")
    k.r.fail(k.node, k.key, fmt::format("\"{}\" is not a ranking; {}", keep.select, usage));
  const bool digits = w[1].size() <= 6 && w[1].find_first_not_of("0123456789") == std::string::npos;
  const std::uint64_t n = digits ? std::stoull(w[1]) : 0;
  if (n < 1 || n > kMaxKeptRuns)
    k.r.fail(
        k.node, k.key,
        fmt::format("\"{}\" is not a count of runs from 1 to {}; {}", w[1], kMaxKeptRuns, usage));
  if (ranking_field(w[3]) == nullptr) {
    const std::vector<std::string> names = ranking_metric_names();
    std::string list;
    for (const std::string& m : names) {
      if (!list.empty()) list += ", ";
      list += m;
    }
    k.r.fail(k.node, k.key,
             fmt::format("\"{}\" is no per-run metric;{} the metrics are {}", w[3],
                         suggestion(w[3], Keys(names.begin(), names.end())), list));
  }
  keep.by = w[0] == "worst" ? TrajectoryKeep::By::worst : TrajectoryKeep::By::best;
  keep.count = n;
  keep.metric = w[3];
}

// The `select` of [output] trajectories (docs/RESULTS.md#trajectories).
void parse_select(const KeyRead& k, TrajectoryKeep& keep) {
  const std::vector<std::string> w = words(keep.select);
  if (w.empty())
    k.r.fail(k.node, k.key, "select is empty; write e.g. \"failed\" or \"worst 20 by t_settle\"");
  if (w[0] == "worst" || w[0] == "best") return parse_ranked(k, w, keep);
  if (w[0] == "rows") {
    keep.by = TrajectoryKeep::By::rows;
    keep.rows = parse_rows(k, keep.select.substr(keep.select.find("rows") + 4));
    return;
  }
  if (w.size() == 1 && w[0] == "failed") {
    keep.by = TrajectoryKeep::By::failed;
    return;
  }
  Keys choices = {"failed", "worst", "best", "rows"};
  for (const auto& kw : keywords<Outcome>()) {
    choices.emplace_back(kw.name);
    if (w.size() == 1 && w[0] == kw.name) {
      keep.by = TrajectoryKeep::By::outcome;
      keep.outcome = kw.value;
      return;
    }
  }
  k.r.fail(
      k.node, k.key,
      fmt::format("\"{}\" selects nothing;{} write \"failed\", an outcome name (\"converged\", "
                  "\"diverged\", ...), \"worst N by METRIC\", \"best N by METRIC\" or "
                  "\"rows 3,17,42\"",
                  keep.select, suggestion(w[0], choices)));
}

std::string trajectories_toml(const TrajectoryKeep& t) {
  if (!t.dt) return fmt::format("{{ select = {} }}", quoted(t.select));
  return fmt::format("{{ select = {}, dt = {} }}", quoted(t.select), num(*t.dt));
}

void output_keys(std::vector<KeyDecl>& s) {
  KeyDecl d = key("output", "trajectories", "",
                  "`{ select = \"...\", dt = X }`: the time series kept in `/trajectories` of "
                  "the runs selected by `\"failed\"`, an outcome name, `\"worst N by METRIC\"`, "
                  "`\"best N by METRIC\"` or `\"rows 3,17,42\"` (at most 100 runs), "
                  "re-simulated after the study; `dt` [s] a uniform grid (at most 100 000 "
                  "points), absent: the accepted steps",
                  "none", FieldRole::computation);
  d.read = [](const KeyRead& k, StudyConfig& c) {
    const toml::table* t = k.node.as_table();
    if (t == nullptr)
      k.r.fail(k.node, k.key,
               fmt::format("expected {{ select = \"...\", dt = ... }}, got {}",
                           type_phrase(k.node.type())));
    k.r.check_keys(*t, k.key, {"select", "dt"}, "the kept trajectories");
    const toml::node* sel = t->get("select");
    if (sel == nullptr)
      k.r.fail(k.node, k.key, "needs `select`; write e.g. { select = \"worst 20 by t_settle\" }");
    TrajectoryKeep keep;
    keep.select = k.r.string(*sel, k.key + ".select");
    parse_select(KeyRead{k.r, *sel, k.key + ".select"}, keep);
    if (const toml::node* dt = t->get("dt")) {
      keep.dt = k.r.number_in(*dt, k.key + ".dt", kPositive,
                              "the step [s] of the uniform time grid of the kept series");
      const double points = std::floor(c.integrator.t_final / *keep.dt) + 1.0;
      if (points > static_cast<double>(kMaxKeptPoints))
        k.r.fail(*dt, k.key + ".dt",
                 fmt::format("gives {:.0f} points over integrator.t_final = {:g} s; a kept series "
                             "has at most {}: choose dt >= {:g} s",
                             points, c.integrator.t_final, kMaxKeptPoints,
                             c.integrator.t_final / static_cast<double>(kMaxKeptPoints - 1)));
    }
    c.trajectories = std::move(keep);
  };
  d.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.trajectories) return std::nullopt;
    return trajectories_toml(*c.trajectories);
  };
  d.unset = [](const StudyConfig&) { return std::string("trajectories: none kept"); };
  d.text = [](const StudyConfig& c) {
    return c.trajectories ? trajectories_toml(*c.trajectories) : std::string("(unset)");
  };
  d.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.trajectories) return std::nullopt;
    const TrajectoryKeep& t = *c.trajectories;
    return fmt::format("{}, {}", t.select,
                       t.dt ? fmt::format("every {:g} s", *t.dt) : std::string("accepted steps"));
  };
  s.push_back(d);
}

// [cases] file: a table of one row per run (docs/MODEL.md#case-tables). The reader of a user's
// study file reads and checks the table itself (io/config_reader.cpp, parse_cases).
void cases_keys(std::vector<KeyDecl>& s) {
  KeyDecl d = key("cases", "file", "",
                  "case table (CSV, or HDF5 `.h5`), relative to the study file: one row per run, "
                  "one column per dotted key (`plant.inertia.x`, `control.K`, "
                  "`initial.attitude.q0`..`q3`, `actuator.torque_max`, ...) that the row fixes "
                  "for that run; `study.samples` defaults to its rows "
                  "([docs/MODEL.md](docs/MODEL.md#case-tables))",
                  "none", FieldRole::hypothesis);
  d.read = [](const KeyRead& k, StudyConfig& c) {
    c.cases_file = k.r.string(k.node, k.key);
    if (c.cases_file.empty())
      k.r.fail(k.node, k.key, "is empty; give the path of the case table, e.g. \"cases.csv\"");
  };
  d.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (c.cases_file.empty()) return std::nullopt;
    return quoted(c.cases_file);
  };
  d.text = [](const StudyConfig& c) {
    if (c.cases_file.empty()) return std::string("(unset)");
    const std::string& sha = c.cases ? c.cases->sha256 : c.cases_recorded_sha256;
    return sha.empty() ? c.cases_file : c.cases_file + " sha256 " + sha;
  };
  d.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.cases) return c.cases_file.empty() ? std::nullopt : std::optional(c.cases_file);
    return fmt::format("{} ({} rows, {} columns)", c.cases_file, c.cases->rows,
                       c.cases->columns.size());
  };
  s.push_back(d);
}

void falsify_keys(std::vector<KeyDecl>& s) {
  s.push_back(word<FalsifyClaim>(
      key("falsify", "claim", "", "`basin falsify`: `\"unique_minimum\"` or `\"p_converged\"`",
          "unique_minimum", FieldRole::computation),
      [](auto& c) -> auto& { return c.falsify.claim; }, "claim"));
  KeyDecl p = number(
      key("falsify", "p", "", "`basin falsify`: the claimed least P(converged) (claim p_converged)",
          "0.99", FieldRole::computation),
      [](auto& c) -> auto& { return c.falsify.p; }, kOpenUnit,
      "the claimed least probability of convergence, e.g. 0.99");
  auto read_p = p.read;
  p.read = [read_p](const KeyRead& k, StudyConfig& c) {
    if (c.falsify.claim != FalsifyClaim::p_converged)
      k.r.fail(k.node, k.key,
               "p is the probability of the claim \"p_converged\" (P(converged) >= p); set "
               "claim = \"p_converged\" or remove it");
    read_p(k, c);
  };
  auto write_p = p.write;
  p.write = [write_p](const StudyConfig& c) -> std::optional<std::string> {
    if (c.falsify.claim != FalsifyClaim::p_converged) return std::nullopt;
    return write_p(c);
  };
  s.push_back(p);
  struct Count {
    const char* name;
    std::uint64_t FalsifySpec::*member;
    std::int64_t lo;
    const char* hint;
    const char* meaning;
    const char* default_text;
  };
  for (const Count& n :
       {Count{"configs", &FalsifySpec::configs, 1, "the number of designs to sample, e.g. 200",
              "designs to sample", "200"},
        Count{"runs_per_config", &FalsifySpec::runs_per_config, 1,
              "Monte Carlo runs per design, e.g. 100", "runs per design", "100"},
        Count{"refine", &FalsifySpec::refine, 0,
              "Nelder-Mead iterations per refined design (0: no refinement)",
              "refinement iterations per refined design", "30"},
        Count{"refine_designs", &FalsifySpec::refine_designs, 0,
              "how many of the worst designs to refine",
              "how many of the worst designs are refined", "3"},
        Count{"fresh_runs", &FalsifySpec::fresh_runs, 1,
              "runs of the unbiased re-estimate of the worst design",
              "runs of the fresh estimate of the worst design", "1000"}}) {
    const auto member = n.member;
    s.push_back(integer(
        key("falsify", n.name, "", std::string("`basin falsify`: ") + n.meaning, n.default_text,
            FieldRole::computation),
        [member](auto& c) -> auto& { return c.falsify.*member; }, n.lo, std::int64_t{1} << 40,
        n.hint));
  }
  s.push_back(word<RefineMethod>(
      key("falsify", "refine_method", "",
          "`basin falsify`: `\"nelder_mead\"`, or NLopt's `\"bobyqa\"`, `\"sbplx\"`, "
          "`\"crs2\"` (budget: dim + 1 + 2 refine evaluations)",
          "nelder_mead", FieldRole::computation),
      [](auto& c) -> auto& { return c.falsify.refine_method; }, "refinement method"));
  KeyDecl seed = key("falsify", "seed", "", "`basin falsify`: its seed", "the study's seed",
                     FieldRole::computation);
  seed.read = [](const KeyRead& k, StudyConfig& c) {
    c.falsify.seed = static_cast<std::uint64_t>(
        k.r.integer_in(k.node, k.key, 0, kIntMax, "the seed is a non-negative integer"));
  };
  seed.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (!c.falsify.seed) return std::nullopt;
    return fmt::format("{}", *c.falsify.seed);
  };
  seed.unset = [](const StudyConfig&) { return std::string("seed: the study's seed"); };
  seed.text = [](const StudyConfig& c) {
    return c.falsify.seed ? fmt::format("{}", *c.falsify.seed) : std::string("study");
  };
  seed.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    return c.falsify.seed ? fmt::format("{}", *c.falsify.seed) : std::string("the study's");
  };
  s.push_back(seed);
  // [falsify] belongs to `basin falsify`: a study shows it only where it departs from its defaults.
  for (KeyDecl& d : s)
    if (d.section == "falsify") d = unless_default(d);
}

// A perturbation's parameter (perturb/perturbation_kind.hpp, ParamDecl): a literal or a
// distribution per component, stored in StudyConfig::perturbation_params in registry order.
void perturbation_keys(std::vector<KeyDecl>& s) {
  for (const PerturbationKind* kind : perturbation_kinds()) {
    for (const ParamDecl& p : kind->params()) {
      const std::string full = kind->key(p.key);
      const bool is_vector = p.is_vector;
      KeyDecl d =
          key(kind->section(), p.key, p.units, p.meaning, "none (off)", FieldRole::hypothesis);
      d.perturbation = true;
      d.read = [full, is_vector](const KeyRead& k, StudyConfig& c) {
        PerturbationParam param;
        param.key = full;
        param.is_vector = is_vector;
        if (is_vector)
          param.value = k.r.vector_param(k.node, k.key);
        else
          param.value.comp[0] = k.r.scalar_param(k.node, k.key);
        c.perturbation_params.push_back(std::move(param));
      };
      d.write = [full](const StudyConfig& c) -> std::optional<std::string> {
        const PerturbationParam* q = c.find_param(full);
        if (q == nullptr) return std::nullopt;
        return q->is_vector ? vec(q->value) : dist(q->value.comp[0]);
      };
      d.text = [full](const StudyConfig& c) {
        const PerturbationParam* q = c.find_param(full);
        if (q == nullptr) return std::string("(unset)");
        return q->is_vector ? q->value.describe(true) : q->value.comp[0].describe(true);
      };
      d.shown = [full,
                 u = std::string(p.units)](const StudyConfig& c) -> std::optional<std::string> {
        const PerturbationParam* q = c.find_param(full);
        if (q == nullptr) return std::nullopt;
        return with_units(q->is_vector ? q->value.describe() : q->value.comp[0].describe(), u);
      };
      s.push_back(d);
    }
  }
}

std::string basin_maps_toml(const StudyConfig& c) {
  std::string out;
  for (const BasinMapSpec& m : c.basin_maps) {
    out += "\n[[basin_map]]\n";
    out += "name = " + quoted(m.name) + "\n";
    out += "x = " + quoted(name_of(m.x)) + "\n";
    out += fmt::format("x_range = [{}, {}]\nx_bins = {}\n", num(m.x_low), num(m.x_high), m.x_bins);
    if (m.y) {
      out += "y = " + quoted(name_of(*m.y)) + "\n";
      out +=
          fmt::format("y_range = [{}, {}]\ny_bins = {}\n", num(m.y_low), num(m.y_high), m.y_bins);
    }
  }
  return out;
}

void basin_map_keys(std::vector<KeyDecl>& s) {
  // The array of tables [[basin_map]], read by its own rules (io/config_reader.cpp).
  KeyDecl d = key("", "basin_map", "",
                  "`[[basin_map]]` `name`, `x`, `x_range`, `x_bins`, `y`, `y_range`, `y_bins`: "
                  "converged fraction binned over `err_n0`, `err_m0`, `angle0` [deg], "
                  "`omega0_norm` [rad/s] or `K_rel`; without any, a default set is made",
                  "a default set", FieldRole::computation);
  d.write = [](const StudyConfig& c) -> std::optional<std::string> {
    if (c.basin_maps.empty()) return std::nullopt;
    return basin_maps_toml(c);
  };
  d.unset = [](const StudyConfig&) {
    return std::string(
        "basin_map: none given, so the default maps (chosen from the data) were "
        "made");
  };
  d.text = [](const StudyConfig& c) { return fmt::format("{} maps", c.basin_maps.size()); };
  d.shown = [](const StudyConfig& c) -> std::optional<std::string> {
    if (c.basin_maps.empty()) return std::nullopt;
    std::string t;
    for (const BasinMapSpec& m : c.basin_maps) {
      t += fmt::format("{}{}: {} in [{:g}, {:g}] ({} bins)", t.empty() ? "" : "; ", m.name,
                       name_of(m.x), m.x_low, m.x_high, m.x_bins);
      if (m.y)
        t += fmt::format(" x {} in [{:g}, {:g}] ({} bins)", name_of(*m.y), m.y_low, m.y_high,
                         m.y_bins);
    }
    return t;
  };
  s.push_back(d);
}

std::vector<KeyDecl> build_schema() {
  std::vector<KeyDecl> s;
  study_keys(s);
  orbit_keys(s);
  plant_keys(s);
  control_keys(s);
  initial_keys(s);
  integrator_keys(s);
  convergence_keys(s);
  sweep_keys(s);
  correlation_keys(s);
  requirements_keys(s);
  output_keys(s);
  cases_keys(s);
  falsify_keys(s);
  perturbation_keys(s);
  basin_map_keys(s);
  return s;
}

}  // namespace

const std::vector<KeyDecl>& config_schema() {
  static const std::vector<KeyDecl> schema = build_schema();
  return schema;
}

const std::vector<std::string>& config_sections() {
  static const std::vector<std::string> sections = [] {
    std::vector<std::string> out;
    for (const KeyDecl& d : config_schema())
      if (!d.section.empty() && std::find(out.begin(), out.end(), d.section) == out.end())
        out.push_back(d.section);
    return out;
  }();
  return sections;
}

std::vector<std::string> section_keys(std::string_view section) {
  std::vector<std::string> out;
  for (const KeyDecl& d : config_schema()) {
    if (d.section != section) continue;
    const std::string head = d.key.substr(0, d.key.find('.'));
    if (std::find(out.begin(), out.end(), head) == out.end()) out.push_back(head);
  }
  return out;
}

std::string key_table_markdown() {
  std::string out = "| key | meaning | units | default |\n| --- | --- | --- | --- |\n";
  for (const KeyDecl& d : config_schema()) {
    const std::string name = d.section.empty() ? "`[[" + d.key + "]]`" : "`" + d.dotted() + "`";
    out += fmt::format("| {} | {} | {} | {} |\n", name, d.meaning, d.units, d.default_text);
  }
  return out;
}

}  // namespace basin
