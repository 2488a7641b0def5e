// The study-config reader (docs/MODEL.md#study-config): one parser per section of a study file,
// over the typed TOML reads of io/toml_reader.hpp, then validate() (io/validate.hpp) for what
// needs more than one value. Each error names the file, the line and column of the offending
// key or value, the full dotted key, what is wrong and what to do.
#include "io/config_reader.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <tuple>
#include <utility>
#include <vector>

#include "dynamics/laws.hpp"
#include "io/case_table.hpp"
#include "io/config_schema.hpp"
#include "io/toml_reader.hpp"
#include "io/validate.hpp"
#include "io/value_checks.hpp"
#include "model/record.hpp"
#include "perturb/registry.hpp"
#include "sampling/distributions.hpp"
#include "sampling/rng.hpp"

namespace basin {
namespace {

using namespace checks;
using namespace toml_read;

// A dotted parameter key ("torque_periodic.amplitude") is a key of an inline table: its head
// is the section's key.
std::string_view key_head(std::string_view key) {
  return key.substr(0, key.find('.'));
}

// The keys of each [section] (io/config_schema.hpp), kept for the life of the program because
// Keys holds views.
const Keys& keys_of(std::string_view section) {
  static const std::map<std::string, std::pair<std::vector<std::string>, Keys>, std::less<>> all =
      [] {
        std::map<std::string, std::pair<std::vector<std::string>, Keys>, std::less<>> m;
        for (const std::string& sec : config_sections()) m[sec].first = section_keys(sec);
        for (auto& [sec, kv] : m)
          for (const std::string& k : kv.first) kv.second.emplace_back(k);
        return m;
      }();
  static const Keys none;
  const auto it = all.find(section);
  return it == all.end() ? none : it->second.second;
}

// " it belongs in [x];" when `word` is a key of another section than `prefix`, else "".
std::string home_of(std::string_view word, const std::string& prefix) {
  std::string homes;
  for (const std::string& name : config_sections()) {
    if (name == prefix) continue;
    const Keys& keys = keys_of(name);
    if (std::find(keys.begin(), keys.end(), word) == keys.end()) continue;
    homes += fmt::format("{}[{}]", homes.empty() ? "" : " or ", name);
  }
  return homes.empty() ? homes : fmt::format(" it belongs in {};", homes);
}

// The top-level tables: every section, and the array of tables [[basin_map]].
const Keys kTopLevel = [] {
  Keys k;
  for (const std::string& s : config_sections()) k.emplace_back(s);
  k.emplace_back("basin_map");
  return k;
}();
const Keys kMapVariables = words_of<MapVariable>();
const Keys kSweepKeys = {"parameter", "values", "range"};

// The perturbations' parameters a sweep may name: each scalar one, and each component of a
// 3-vector one. (The keys are kept in a static: Keys holds views.)
const std::vector<std::string>& sweepable_perturbation_keys() {
  static const std::vector<std::string> keys = [] {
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
  return keys;
}

// ---- [cases]: the case table checked against the study (docs/MODEL.md#case-tables) ---------

// Every column a case table may name: each drawn key (a 3-vector's components KEY.x, .y, .z),
// the attitude quaternion and each perturbation parameter (a scalar, or one component).
const std::vector<std::string>& case_column_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    for (const CaseDrawnKey& d : kCaseDrawnKeys) {
      if (!d.is_vector) {
        k.emplace_back(d.key);
      } else {
        for (const char* c : {".x", ".y", ".z"}) k.push_back(std::string(d.key) + c);
      }
    }
    for (const char* q : kCaseAttitudeColumns) k.emplace_back(q);
    for (const std::string& p : sweepable_perturbation_keys()) k.push_back(p);
    return k;
  }();
  return keys;
}

// The key a column belongs to and its component: "plant.inertia.y" → ("plant.inertia", 1).
std::pair<std::string, std::size_t> column_base(const std::string& column, bool is_vector) {
  if (!is_vector) return {column, 0};
  return {column.substr(0, column.size() - 2), static_cast<std::size_t>(column.back() - 'x')};
}

[[noreturn]] void case_fail(const CaseTable& t, const std::string& what) {
  throw ConfigError(fmt::format("{}: {}", t.path, what));
}

// Why the study does not draw the key `base` of a column ("" if it does): a table fixes values
// the study draws, it does not switch parts of the model on.
std::string not_drawn(const std::string& base, const StudyConfig& cfg) {
  if (base.rfind("plant.wheel_", 0) == 0 && !cfg.gyrostat)
    return "the plant is rigid (it has no wheels); use a gyrostat plant or remove the column";
  if (base == "control.model_inertia" && cfg.model_inertia.kind != ModelInertiaSpec::Kind::given)
    return "control.model_inertia is not given as principal moments; set it, e.g. to [4, 5, 6], "
           "or remove the column";
  if (base == "control.K" && cfg.K_rel)
    return "the study sets control.K_rel, not control.K; name the column control.K_rel or set K";
  if ((base == "control.K_rel" && !cfg.K_rel) || (base == "control.kp" && !cfg.kp) ||
      (base == "plant.inertia_misalignment_deg" && !cfg.inertia_misalignment_deg) ||
      (base == "plant.inertia_products" && !cfg.inertia_products))
    return fmt::format(
        "the study does not set {}; set it in the study file (the table then "
        "fixes its value per row) or remove the column",
        base);
  const bool drawn_key = std::any_of(kCaseDrawnKeys.begin(), kCaseDrawnKeys.end(),
                                     [&](const CaseDrawnKey& d) { return base == d.key; }) ||
                         base == "initial.attitude";
  if (!drawn_key && cfg.find_param(base) == nullptr)
    return fmt::format(
        "the study does not set the perturbation parameter {}; set it in the "
        "study file (the table then fixes its value per row) or remove the column",
        base);
  return "";
}

// The columns' own rules: known keys, drawn by the study, the quaternion whole, not swept.
void check_case_columns(const CaseTable& t, const StudyConfig& cfg) {
  Keys allowed;
  for (const std::string& k : case_column_keys()) allowed.emplace_back(k);
  std::size_t quaternion = 0;
  for (const std::string& col : t.columns) {
    if (std::find(allowed.begin(), allowed.end(), col) == allowed.end()) {
      const std::string hint = suggestion(col, allowed);
      case_fail(t, fmt::format("header row, column {}: unknown key;{} a column names a "
                               "drawn key (plant.inertia.x, control.K, initial.omega_rel.y, "
                               "initial.attitude.q0 to q3) or a perturbation parameter "
                               "(actuator.torque_max, disturbance.torque_body.y); see "
                               "docs/MODEL.md#case-tables",
                               col, hint.empty() ? "" : hint));
    }
    const bool vec = col.size() > 2 && col[col.size() - 2] == '.' &&
                     (col.back() == 'x' || col.back() == 'y' || col.back() == 'z');
    const std::string base = col.rfind("initial.attitude.", 0) == 0
                                 ? std::string("initial.attitude")
                                 : column_base(col, vec).first;
    if (base == "initial.attitude") ++quaternion;
    if (const std::string why = not_drawn(base, cfg); !why.empty())
      case_fail(t, fmt::format("column {}: {}", col, why));
    if (cfg.sweep) {
      const std::string swept = cfg.sweep->parameter_name();
      if (col == swept || base == swept ||
          (cfg.sweep->parameter == SweepParameter::inertia_scale && base == "plant.inertia"))
        case_fail(t, fmt::format("column {}: the study sweeps {}, which this column would "
                                 "override in every sweep row; sweep another key or remove the "
                                 "column",
                                 col, swept));
    }
  }
  if (quaternion != 0 && quaternion != 4)
    case_fail(t,
              "the initial attitude needs all four columns initial.attitude.q0 to q3 (the "
              "unit quaternion (w, x, y, z)); add the missing ones");
}

// What is wrong with the value `v` of the key `decl` ("" if nothing): the reader's own checks
// of the key (its KeyDecl's read, on the value as a literal, every component of a vector at
// it), then validate()'s checks of the key on the study with that literal (the magnitudes).
std::string case_value_issue(double v, const KeyDecl& decl, bool vec, const Reader& r,
                             StudyConfig& scratch, bool with_validate) {
  try {
    if (vec) {
      const toml::array a{v, v, v};
      decl.read(KeyRead{r, a, decl.dotted()}, scratch);
    } else {
      const toml::value<double> x(v);
      decl.read(KeyRead{r, x, decl.dotted()}, scratch);
    }
  } catch (const ConfigError& e) {
    // "FILE:1:1: key `k`: what is wrong; what to do" → "what is wrong; what to do".
    const std::string m = e.what();
    const std::size_t at = m.find("`: ");
    return at == std::string::npos ? m : m.substr(at + 3);
  }
  // A column of the products is no tensor alone: check_case_tensors checks the rows' tensors.
  if (!with_validate || decl.dotted() == "plant.inertia_products") return "";
  for (const ConfigIssue& issue : validate(scratch))
    if (issue.key == decl.dotted() || issue.key.rfind(decl.dotted() + ".", 0) == 0)
      return issue.message;
  return "";
}

// A column of a key of the fixed sections: every cell through the key's read, and the study
// with the column's least and greatest value through validate(); the first row that fails
// either is named.
void check_case_column(const CaseTable& t, std::size_t col, const KeyDecl& decl, bool vec,
                       const Reader& r, const StudyConfig& cfg) {
  StudyConfig scratch = cfg;
  scratch.cases.reset();
  double lo = kInf, hi = -kInf;
  for (std::size_t row = 0; row < t.rows; ++row) {
    const double v = t.at(row, col);
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    if (const std::string why = case_value_issue(v, decl, vec, r, scratch, false); !why.empty())
      case_fail(t, fmt::format("row {}, column {}: {:.17g} is out of range: {}", row,
                               t.columns[col], v, why));
  }
  bool extreme_fails = false;
  for (const double v : {lo, hi}) {
    scratch = cfg;
    extreme_fails = extreme_fails || !case_value_issue(v, decl, vec, r, scratch, true).empty();
  }
  if (!extreme_fails) return;
  for (std::size_t row = 0; row < t.rows; ++row) {
    scratch = cfg;
    const double v = t.at(row, col);
    if (const std::string why = case_value_issue(v, decl, vec, r, scratch, true); !why.empty())
      case_fail(t, fmt::format("row {}, column {}: {:.17g} is out of range: {}", row,
                               t.columns[col], v, why));
  }
}

// The declaration of the perturbation parameter `key` ("actuator.torque_max"), if it is one.
std::optional<ParamDecl> perturbation_decl(const std::string& key) {
  for (const PerturbationKind* kind : perturbation_kinds())
    for (const ParamDecl& d : kind->params())
      if (kind->key(d.key) == key) return d;
  return std::nullopt;
}

// A perturbation parameter's cells against its declared range (what the reader checks of every
// value it can draw and every swept value).
void check_param_cells(const CaseTable& t, std::size_t col, const ParamDecl& p) {
  const Range allowed{p.min, p.max, p.min_open, false};
  for (std::size_t row = 0; row < t.rows; ++row) {
    const double v = t.at(row, col);
    if (!allowed.contains(v))
      case_fail(t, fmt::format("row {}, column {}: {:.17g} is out of range: must be {} ({} [{}])",
                               row, t.columns[col], v, allowed.describe(), p.meaning, p.units));
  }
}

// Rows of a study with products of inertia: the tensor the row's plant.inertia and
// plant.inertia_products cells make with the study's other elements must be physical: exactly
// when the cells and the study's literals give all six, else in validate's pilot of draws of
// the others (pilot_physical_draws, io/validate.hpp), or the sampler's redraw could never end.
void check_case_tensors(const CaseTable& t, const StudyConfig& cfg) {
  if (!cfg.inertia_products) return;
  std::array<std::optional<std::size_t>, 6> col;
  std::array<const Distribution*, 6> dist{};
  for (std::size_t c = 0; c < 3; ++c) {
    col[c] = t.column(fmt::format("plant.inertia.{}", "xyz"[c]));
    col[c + 3] = t.column(fmt::format("plant.inertia_products.{}", "xyz"[c]));
    dist[c] = &cfg.inertia.comp[c];
    dist[c + 3] = &cfg.inertia_products->comp[c];
  }
  if (std::none_of(col.begin(), col.end(), [](const auto& c) { return c.has_value(); })) return;
  bool fixed = true;
  for (std::size_t e = 0; e < 6; ++e) fixed = fixed && (col[e] || dist[e]->is_literal());
  for (std::size_t row = 0; row < t.rows; ++row) {
    const auto physical = [&](Rng& rng) {
      double v[6];
      for (std::size_t e = 0; e < 6; ++e) v[e] = col[e] ? t.at(row, *col[e]) : draw(*dist[e], rng);
      return physical_inertia_tensor(
          inertia_tensor(Vec3(v[0], v[1], v[2]), Vec3(v[3], v[4], v[5])));
    };
    Rng no_draws(0, row, 0);  // a fixed tensor: every element a cell or a literal
    if (fixed && physical(no_draws)) continue;
    const int accepted = fixed ? 0 : pilot_physical_draws(physical, row);
    if (!fixed && accepted >= kPilotAccepted) continue;
    case_fail(t, fixed ? fmt::format("row {}: the inertia tensor its plant.inertia and "
                                     "plant.inertia_products cells make with the study's values "
                                     "is no rigid body's (its principal moments must be positive "
                                     "and obey the triangle inequality); fix the row",
                                     row)
                       : fmt::format("row {}: its plant.inertia and plant.inertia_products cells "
                                     "almost never make a rigid body's inertia tensor with the "
                                     "study's other elements (only {} of {} draws of them); fix "
                                     "the row or narrow the study's distributions",
                                     row, accepted, kPilotDraws));
  }
}

// Each row's values: in their keys' ranges, principal moments physical, a unit quaternion.
void check_case_values(const CaseTable& t, const StudyConfig& cfg, const Reader& r) {
  for (std::size_t col = 0; col < t.columns.size(); ++col) {
    const std::string& name = t.columns[col];
    if (name.rfind("initial.attitude.", 0) == 0) continue;
    const bool vec = name.size() > 2 && name[name.size() - 2] == '.' &&
                     std::string_view("xyz").find(name.back()) != std::string_view::npos;
    const std::string base = column_base(name, vec).first;
    if (const std::optional<ParamDecl> p = perturbation_decl(base)) {
      check_param_cells(t, col, *p);
      continue;
    }
    const auto decl = std::find_if(config_schema().begin(), config_schema().end(),
                                   [&](const KeyDecl& d) { return d.dotted() == base; });
    if (decl != config_schema().end() && decl->read) check_case_column(t, col, *decl, vec, r, cfg);
  }
  for (const char* key : {"plant.inertia", "control.model_inertia"}) {
    const auto x = t.column(std::string(key) + ".x"), y = t.column(std::string(key) + ".y"),
               z = t.column(std::string(key) + ".z");
    if (!x || !y || !z) continue;
    for (std::size_t row = 0; row < t.rows; ++row) {
      const Vec3 p(t.at(row, *x), t.at(row, *y), t.at(row, *z));
      if (!physical_principal_moments(p))
        case_fail(t, fmt::format("row {}, columns {}.x, .y, .z: {} are no principal moments of "
                                 "a rigid body (each positive and at most the sum of the other "
                                 "two); fix the row",
                                 row, key, fmt_vec(p)));
    }
  }
  check_case_tensors(t, cfg);
  if (const auto q0 = t.column(kCaseAttitudeColumns[0])) {
    for (std::size_t row = 0; row < t.rows; ++row) {
      double n2 = 0.0;
      for (const char* c : kCaseAttitudeColumns)
        n2 += t.at(row, *t.column(c)) * t.at(row, *t.column(c));
      if (std::abs(std::sqrt(n2) - 1.0) > 1e-6)
        case_fail(t, fmt::format("row {}, columns initial.attitude.q0 to q3: |q| = {:.17g}, but "
                                 "the attitude is a unit quaternion (w, x, y, z); normalise the "
                                 "row",
                                 row, std::sqrt(n2)));
    }
  }
}

// The table at `path` checked against `cfg` (its columns, then every value); `samples_given`:
// the study file sets study.samples, which must then equal the rows, else it becomes them.
void attach_cases(StudyConfig& cfg, const std::string& path, bool samples_given, const Reader& r) {
  auto table = std::make_shared<CaseTable>(read_case_table(path));
  check_case_columns(*table, cfg);
  if (samples_given && cfg.samples != table->rows)
    case_fail(*table, fmt::format("has {} rows, but study.samples = {}; a case table gives one row "
                                  "per run: remove samples (it defaults to the rows) or make "
                                  "them equal",
                                  table->rows, cfg.samples));
  cfg.samples = table->rows;
  check_case_values(*table, cfg, r);
  cfg.cases = std::move(table);
}

// [cases] file resolved against the directory of the study file (the working directory for a
// config read from stdin).
std::string resolve_case_path(const std::string& file, const std::string& source_path) {
  const std::filesystem::path p(file);
  if (p.is_absolute() || source_path == "<stdin>") return file;
  return (std::filesystem::path(source_path).parent_path() / p).lexically_normal().string();
}

// The parse itself: the keys of each section read by their declarations (io/config_schema.hpp)
// in the order of a study file, around each section's rules, the checks that tie several keys
// together. Sections that depend on others (control on plant, sweep on control and integrator)
// come after them.
class StudyParser {
 public:
  // `load_cases`: read and check the [cases] table (a user's study file; a stored config names
  // it only, and load_case_table attaches it).
  StudyParser(const toml::table& document, const Reader& reader, std::string source_path,
              bool load_cases)
      : root(document), r(reader), source(std::move(source_path)), cases(load_cases) {}

  StudyConfig parse() {
    r.check_keys(root, "", kTopLevel, "the top level");
    plant_and_law();
    for (const char* s :
         {"study", "orbit", "plant", "control", "initial", "integrator", "convergence"})
      parse_section(s);
    parse_perturbations();
    parse_sweep();
    parse_section("correlation");
    parse_section("requirements");
    parse_section("output");
    parse_basin_maps();
    parse_section("falsify");
    parse_section("cases");
    if (cases && !cfg.cases_file.empty()) parse_cases();
    // The checks that need more than one value, or the sampler: io/validate.cpp.
    if (const std::vector<ConfigIssue> issues = validate(cfg); !issues.empty())
      r.fail(issues.front());
    return std::move(cfg);
  }

 private:
  // One section: its rules before its keys, each declared key that is present, then the rules
  // after them.
  void parse_section(std::string_view name) {
    const Section s = r.section(root, name, keys_of(name));
    rules_before(name, s);
    for (const KeyDecl& d : config_schema()) {
      if (d.section != name || !d.read || d.perturbation) continue;
      if (const toml::node* n = s.get(d.key)) d.read(KeyRead{r, *n, s.key(d.key)}, cfg);
    }
    rules_after(name, s);
  }

  // Of two keys that say the same thing in two ways, the later one is refused.
  void one_of(const Section& s, const char* a, const char* b, std::string_view why) const {
    const toml::node* na = s.get(a);
    const toml::node* nb = s.get(b);
    if (na == nullptr || nb == nullptr) return;
    const toml::node& second = later_of(*na, *nb);
    r.fail(second, s.key(&second == na ? a : b), why);
  }

  void rules_before(std::string_view name, const Section& s) {
    if (name == "control") {
      if (const toml::node* t = s.get("target")) {
        const toml::node* n_node = s.get("n");
        const toml::node* m_node = s.get("m");
        if (n_node != nullptr || m_node != nullptr) {
          const toml::node& fixed = n_node != nullptr ? *n_node : *m_node;
          const toml::node& second = later_of(*t, fixed);
          r.fail(second, s.key(&second == t ? "target" : (n_node ? "n" : "m")),
                 "control.target draws n and m per sample; give either target or the fixed "
                 "n and m, not both; remove one");
        }
      }
      one_of(s, "K", "K_rel",
             "give either K or K_rel, not both (K_rel = K / max principal moment of the model "
             "inertia); remove one");
    } else if (name == "integrator") {
      one_of(s, "t_final", "orbits", "give either t_final [s] or orbits, not both; remove one");
    }
  }

  void rules_after(std::string_view name, const Section& s) {
    if (name == "control" && !cfg.K && !cfg.K_rel) {
      cfg.K = Distribution::literal_of(kDefaultGainK);
    } else if (name == "correlation") {
      // A copula needs both its keys and its matrix.
      const toml::node* kn = s.get("keys");
      const toml::node* mn = s.get("matrix");
      if ((kn == nullptr) != (mn == nullptr))
        r.fail(kn != nullptr ? *kn : *mn, s.key(kn != nullptr ? "keys" : "matrix"),
               fmt::format("[correlation] needs both `keys` and `matrix`; add `{}` (or remove "
                           "the section)",
                           kn != nullptr ? "matrix" : "keys"));
    } else if (name == "requirements") {
      // A settling-time requirement reads "quantile q of t_settle <= t_settle_max"; one half of
      // it means nothing.
      const toml::node* qn = s.get("t_settle_quantile");
      const toml::node* mn = s.get("t_settle_max");
      if ((qn == nullptr) != (mn == nullptr)) {
        const bool has_q = qn != nullptr;
        r.fail(has_q ? *qn : *mn, s.key(has_q ? "t_settle_quantile" : "t_settle_max"),
               fmt::format("needs {} as well (the requirement is: quantile t_settle_quantile of "
                           "the settling time <= t_settle_max); add it",
                           has_q ? "t_settle_max" : "t_settle_quantile"));
      }
    }
  }

  // plant.model and control.law first: the gyrostat law of seed §2 needs the wheels, and a
  // gyrostat plant is controlled by that law or by another that drives its wheels
  // (quaternion_pd); when only one of the two is given the other follows from it (a gyrostat
  // plant alone takes the gyrostat law). (Whether they fit each other is validate()'s to say.)
  void plant_and_law() {
    const Section plant = r.section(root, "plant", keys_of("plant"));
    const Section control = r.section(root, "control", keys_of("control"));
    const toml::node* model_node = plant.get("model");
    if (model_node != nullptr) {
      cfg.gyrostat = r.keyword<PlantModel>(*model_node, plant.key("model"), "plant model") ==
                     PlantModel::gyrostat;
    }
    const toml::node* law_node = control.get("law");
    if (law_node != nullptr) cfg.law = r.keyword<Law>(*law_node, control.key("law"), "control law");
    if (model_node == nullptr && law_node != nullptr)
      cfg.gyrostat = law_traits(cfg.law).needs_wheels;
    if (law_node == nullptr && model_node != nullptr && cfg.gyrostat) cfg.law = Law::gyrostat;
  }

  // The perturbations' parameters, in the registry's order (StudyConfig::perturbation_params).
  void parse_perturbations() {
    for (const PerturbationKind* kind : perturbation_kinds()) {
      const Section s = r.section(root, kind->section(), keys_of(kind->section()));
      const std::vector<ParamDecl> decls = kind->params();
      for (const KeyDecl& d : config_schema()) {
        if (!d.perturbation || d.section != kind->section()) continue;
        if (std::none_of(decls.begin(), decls.end(),
                         [&](const ParamDecl& p) { return d.key == p.key; }))
          continue;  // another perturbation of the same section
        if (const toml::node* n = param_node(s, decls, d.key))
          d.read(KeyRead{r, *n, s.key(d.key)}, cfg);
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
    if (s.table == nullptr) return;
    r.note(*s.table, "sweep");  // where validate()'s issues about the sweep's rows point
    SweepSpec sw;
    const std::optional<ParamDecl> swept_decl = sweep_parameter(s, sw);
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
    sw.values = vn != nullptr ? sweep_values(*vn, s.key("values"), allowed, why)
                              : sweep_range(*rn, s.key("range"), allowed, why);
    set_first_sweep_value(sw, swept_decl);
    cfg.sweep = std::move(sw);
  }

  // The sweep's `parameter` into sw: one of the fixed sweep parameters, or a perturbation's
  // scalar parameter, whose declaration is returned then.
  std::optional<ParamDecl> sweep_parameter(const Section& s, SweepSpec& sw) const {
    const toml::node* pn = s.get("parameter");
    if (pn == nullptr) {
      r.fail(*s.table, s.key("parameter"),
             fmt::format("a sweep needs `parameter`; add parameter = one of {}",
                         quoted_list(words_of<SweepParameter>())));
    }
    Keys words = words_of<SweepParameter>();
    for (const std::string& k : sweepable_perturbation_keys()) words.emplace_back(k);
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
    const toml::node* integrator = root.get("integrator");
    const bool horizon_in_orbits = integrator != nullptr && integrator->as_table() != nullptr &&
                                   integrator->as_table()->get("orbits") != nullptr;
    if (sw.parameter == SweepParameter::omega0 && horizon_in_orbits) {
      r.fail(*pn, s.key("parameter"),
             "sweeping orbit.omega0 with [integrator] orbits would change the horizon with "
             "every value; give t_final in seconds instead");
    }
    return swept_decl;
  }

  // The swept values of `values = [...]` (node vn, key `key`), each in `allowed`.
  std::vector<double> sweep_values(const toml::node& vn, const std::string& key,
                                   const Range& allowed, const std::string& why) const {
    const toml::array* a = vn.as_array();
    if (a == nullptr) {
      r.fail(vn, key,
             fmt::format("expected an array of numbers, got {}; write values = [1.0, 2.0]",
                         type_phrase(vn.type())));
    }
    if (a->empty()) {
      r.fail(vn, key, "a sweep needs at least one value; list them, e.g. values = [0.5, 1.0, 2.0]");
    }
    std::vector<double> values;
    for (std::size_t i = 0; i < a->size(); ++i)
      values.push_back(r.number_in((*a)[i], fmt::format("{}[{}]", key, i), allowed, why));
    return values;
  }

  // The swept values of `range = { from, to, count }` (node rn, key `key`), both ends in
  // `allowed`: linear and inclusive of both ends.
  std::vector<double> sweep_range(const toml::node& rn, const std::string& key,
                                  const Range& allowed, const std::string& why) const {
    const toml::table* t = rn.as_table();
    if (t == nullptr) {
      r.fail(rn, key,
             fmt::format("expected a table, got {}; write range = {{ from = 0.5, to = 2.5, "
                         "count = 5 }}",
                         type_phrase(rn.type())));
    }
    r.check_keys(*t, key, {"from", "to", "count"}, "a sweep range");
    for (const char* f : {"from", "to", "count"}) {
      if (t->get(f) == nullptr) {
        r.fail(rn, key, fmt::format("a sweep range needs `{}`; give from, to and count", f));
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
    // The last value is set exactly to `to` so that it does not carry the rounding of the step.
    std::vector<double> values;
    for (std::int64_t i = 0; i < count; ++i) {
      values.push_back(from +
                       (to - from) * static_cast<double>(i) / static_cast<double>(count - 1));
    }
    values.back() = to;
    return values;
  }

  // A swept gain replaces the study's own gain, of either kind (the example of
  // docs/MODEL.md#study-config sets K = 13 and sweeps control.K_rel): the base configuration
  // then states the swept quantity at its first value and exactly one gain is set.
  void set_first_sweep_value(const SweepSpec& sw, const std::optional<ParamDecl>& swept_decl) {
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

  // The case table of [cases] file: read once, checked against the study, samples = its rows.
  void parse_cases() {
    const toml::node* study = root.get("study");
    const bool samples_given =
        study != nullptr && study->as_table() != nullptr && study->as_table()->get("samples");
    attach_cases(cfg, resolve_case_path(cfg.cases_file, source), samples_given, r);
  }

  const toml::table& root;
  const Reader& r;
  std::string source;
  bool cases = false;
  StudyConfig cfg;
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
      // (`window` is where a study judged by the window rule states its time at rest instead.)
      {"convergence", "dwell", "window", "dwell = {:.4g}   # s, 10/omega0 (1.6 orbits)"},
      {"integrator", "t_final", "orbits", "orbits = 32   # or t_final = {:.4g} s, 200/omega0"},
      {"initial", "omega_rel", nullptr,
       "omega_rel = {{ dist = \"normal\", mean = 0.0, sigma = {:.3g} }}   # rad/s, 0.1 omega0"},
      {"control", "kd", nullptr,
       "kd = ...   # N*m*s; the default 1 suits J ~ 5 kg*m^2 at omega0 = 1; about "
       "2*sqrt(K*omega0^2*J) damps the target critically"},
  };
  const bool window_rule = judged_by_window(cfg);
  std::string missing, suggest;
  for (const TimeScaleKey& k : keys) {
    const toml::node* sec = root.get(k.section);
    const toml::table* t = sec != nullptr ? sec->as_table() : nullptr;
    if (t != nullptr && (t->get(k.key) != nullptr || (k.alt && t->get(k.alt) != nullptr))) continue;
    if (cfg.sweep && cfg.sweep->parameter == SweepParameter::kd && std::string_view(k.key) == "kd")
      continue;  // a kd sweep sets kd
    // Under the window rule the dwell is replaced by the final window, whose default is one
    // orbit.
    if (std::string_view(k.key) == "dwell" && window_rule) continue;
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
  StudyConfig cfg = StudyParser(root, reader, source_path, user_file).parse();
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

void load_case_table(StudyConfig& cfg, const std::string& path,
                     const std::string& expected_sha256) {
  const Reader reader(path, home_of);
  attach_cases(cfg, path, false, reader);
  if (!expected_sha256.empty() && cfg.cases->sha256 != expected_sha256) {
    const std::string have = cfg.cases->sha256;
    cfg.cases.reset();
    throw ConfigError(fmt::format(
        "{}: the case table has changed since the study ran (sha256 {}, the study's {}); "
        "restore the table the study ran with",
        path, have, expected_sha256));
  }
}

bool is_study_name(const std::string& name) {
  return is_plain_name(name) && name.size() <= kMaxNameLength && name != "." && name != "..";
}

std::vector<std::string> config_reader_keys() {
  std::vector<std::string> out;
  for (const KeyDecl& d : config_schema()) out.push_back(d.dotted());
  return out;
}

namespace {

// A swept key is shown as swept: its value is the sweep row's.
std::optional<std::string> swept_value(const KeyDecl& d, const StudyConfig& cfg,
                                       const std::optional<std::string>& shown) {
  if (!cfg.sweep) return shown;
  const SweepSpec& sw = *cfg.sweep;
  const std::string key = d.dotted();
  if (sw.parameter == SweepParameter::perturbation) {
    const auto [target, component] = sw.perturbation_target();
    if (key != target) return shown;
    if (target == sw.perturbation_key) return std::string("swept (see below)");
    return (shown ? *shown : std::string()) +
           fmt::format(" (component {} swept, see below)", "xyz"[component]);
  }
  if (sw.parameter == SweepParameter::inertia_scale && key == "plant.inertia")
    return (shown ? *shown : std::string()) + ", times the swept scale (see below)";
  if (key == sw.parameter_name()) return std::string("swept (see below)");
  return shown;
}

}  // namespace

std::string describe_study(const StudyConfig& cfg) {
  // One block per section, in the order of a study file (a perturbation's keys join theirs).
  std::vector<std::pair<std::string, std::vector<std::string>>> blocks;
  for (const KeyDecl& d : config_schema()) {
    if (!d.shown) continue;
    std::optional<std::string> v = swept_value(d, cfg, d.shown(cfg));
    if (!v) continue;
    if (d.dotted() == "study.name") *v += fmt::format(" (from {})", cfg.source_path);
    if (d.dotted() == "orbit.omega0" && cfg.omega0 > 0.0 && v->find("swept") == std::string::npos)
      *v += fmt::format(" (one orbit = {:g} s)", kTwoPi / cfg.omega0);
    const std::string label = d.section.empty() ? "basin maps" : d.section;
    auto it =
        std::find_if(blocks.begin(), blocks.end(), [&](const auto& b) { return b.first == label; });
    if (it == blocks.end()) it = blocks.insert(blocks.end(), {label, {}});
    it->second.push_back(fmt::format("{} = {}", d.key, *v));
  }
  std::string out;
  for (const auto& [label, lines] : blocks)
    for (std::size_t i = 0; i < lines.size(); ++i)
      out += fmt::format("{:<13}{}\n", i == 0 ? label : std::string(), lines[i]);
  const std::size_t rows = cfg.sweep ? cfg.sweep->values.size() : 1;
  out += fmt::format("{:<13}{} run(s) = {} sweep row(s) x {} samples\n", "would run",
                     static_cast<std::uint64_t>(rows) * cfg.samples, rows, cfg.samples);
  return out;
}

bool judged_by_window(const StudyConfig& cfg) {
  if (cfg.convergence.rule != ConvergenceRule::auto_)
    return cfg.convergence.rule == ConvergenceRule::window;
  double e = cfg.eccentricity;
  if (cfg.sweep && cfg.sweep->parameter == SweepParameter::eccentricity)
    e = *std::min_element(cfg.sweep->values.begin(), cfg.sweep->values.end());
  if (e > 0.0) return true;
  double slots[kPerturbationSlots] = {};
  const PerturbationSet p = make_perturbations(cfg, 0, slots);
  return p.stochastic() || p.forcing_period() > 0.0;
}

}  // namespace basin
