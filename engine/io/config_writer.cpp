#include "io/config_writer.hpp"

#include <fmt/format.h>

#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "perturb/registry.hpp"

namespace basin {

namespace {

// A number as TOML: the shortest decimal that reads back to the same double ("{}" of fmt),
// or inf / -inf. An integral value prints without a decimal point, which TOML reads as an
// integer; the reader takes integers wherever it takes numbers.
std::string num(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{}", v);
}

// A value the reader converts from degrees (`to_rad`): the shortest decimal d with
// to_rad(d) == rad exactly, so that the round trip is bit-exact even where rad * 180/pi does
// not divide back to rad.
std::string degrees(double rad, const std::function<double(double)>& to_rad) {
  const double d0 = rad * kDegPerRad;
  double up = d0, down = d0;
  for (int i = 0; i < 64; ++i) {
    if (to_rad(up) == rad) return num(up);
    if (to_rad(down) == rad) return num(down);
    up = std::nextafter(up, kInf);
    down = std::nextafter(down, -kInf);
  }
  return num(d0);
}

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string num_list(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  return s + "]";
}

std::string dist(const Distribution& d) {
  switch (d.kind) {
    case DistKind::literal:
      return num(d.value);
    case DistKind::uniform:
      return fmt::format("{{ dist = \"uniform\", low = {}, high = {} }}", num(d.low), num(d.high));
    case DistKind::normal:
      return fmt::format("{{ dist = \"normal\", mean = {}, sigma = {}, low = {}, high = {} }}",
                         num(d.mean), num(d.sigma), num(d.low), num(d.high));
    case DistKind::lognormal:
      return fmt::format("{{ dist = \"lognormal\", median = {}, sigma_log = {} }}", num(d.median),
                         num(d.sigma_log));
    case DistKind::choice:
      return fmt::format("{{ dist = \"choice\", values = {} }}", num_list(d.values));
  }
  return num(d.value);
}

std::string vec(const VectorParam& p) {
  return fmt::format("[{}, {}, {}]", dist(p.comp[0]), dist(p.comp[1]), dist(p.comp[2]));
}

std::string vec3(const Vec3& v) {
  return fmt::format("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]));
}

// Sections in the order of a study file; the perturbations' keys join their section.
struct Writer {
  std::vector<std::pair<std::string, std::vector<std::string>>> sections;
  std::vector<std::string>& section(const std::string& name) {
    for (auto& [n, lines] : sections)
      if (n == name) return lines;
    return sections.emplace_back(name, std::vector<std::string>{}).second;
  }
  void put(const std::string& sec, const std::string& key, const std::string& value) {
    section(sec).push_back(key + " = " + value);
  }
  void comment(const std::string& sec, const std::string& text) {
    section(sec).push_back("# " + text);
  }
};

}  // namespace

std::string resolved_config_toml(const StudyConfig& c) {
  Writer w;
  w.put("study", "name", quoted(c.name));
  w.put("study", "samples", fmt::format("{}", c.samples));
  w.put("study", "seed", fmt::format("{}", c.seed));
  w.put("study", "confidence", num(c.confidence));

  w.put("orbit", "omega0", num(c.omega0));
  w.put("orbit", "eccentricity", num(c.eccentricity));
  w.put("orbit", "true_anomaly0_deg",
        degrees(c.true_anomaly0, [](double d) { return d * kPi / 180.0; }));

  w.put("plant", "model", quoted(c.gyrostat ? "gyrostat" : "rigid"));
  w.put("plant", "inertia", vec(c.inertia));
  if (c.inertia_misalignment_deg)
    w.put("plant", "inertia_misalignment_deg", dist(*c.inertia_misalignment_deg));
  else
    w.comment("plant", "inertia_misalignment_deg: none (principal axes on the body axes)");
  if (c.gyrostat) {
    w.put("plant", "wheel_inertia", vec(c.wheel_inertia));
    w.put("plant", "wheel_momentum0", vec(c.wheel_momentum0));
  }

  w.put("control", "law", quoted(law_name(c.law)));
  if (sampled_target(c)) {
    w.put("control", "target", quoted(name_of(c.target)));  // n, m drawn per sample
  } else {
    w.put("control", "n", vec3(c.n));
    w.put("control", "m", vec3(c.m));
  }
  if (c.K_rel)
    w.put("control", "K_rel", dist(*c.K_rel));
  else if (c.K)
    w.put("control", "K", dist(*c.K));
  w.put("control", "kd", dist(c.kd));
  if (c.kp)
    w.put("control", "kp", dist(*c.kp));
  else
    w.comment("control", "kp: lambda = K omega0^2 (quaternion_pd only)");
  if (c.model_inertia.kind == ModelInertiaSpec::Kind::given)
    w.put("control", "model_inertia", vec(c.model_inertia.principal));
  else
    w.put("control", "model_inertia", quoted(name_of(c.model_inertia.kind)));

  if (c.attitude.kind == AttitudeSpec::Kind::ball)
    w.put("initial", "attitude",
          fmt::format("{{ dist = \"ball\", max_angle_deg = {} }}",
                      degrees(c.attitude.max_angle, [](double d) { return d / kDegPerRad; })));
  else
    w.put("initial", "attitude", quoted("uniform"));
  w.put("initial", "omega_rel", vec(c.omega_rel));

  const IntegratorOptions& o = c.integrator;
  w.put("integrator", "method", quoted(method_name(o.method)));
  w.put("integrator", "rtol", num(o.rtol));
  w.put("integrator", "atol", num(o.atol));
  w.put("integrator", "t_final", num(o.t_final));
  w.put("integrator", "max_steps", fmt::format("{}", o.max_steps));
  w.put("integrator", "min_step", num(o.min_step));
  w.put("integrator", "max_step", num(o.max_step));
  if (o.fixed_step > 0.0)
    w.put("integrator", "fixed_step", num(o.fixed_step));
  else
    w.comment("integrator", o.method == Method::rk4 ? "fixed_step: 0.01 s (the rk4 default)"
                                                    : "fixed_step: rk4 only");
  w.put("integrator", "max_wall_seconds", num(o.max_wall_seconds));

  const ConvergenceOptions& v = c.convergence;
  w.put("convergence", "angle_tol_deg",
        degrees(v.angle_tol, [](double d) { return d / kDegPerRad; }));
  w.put("convergence", "rate_tol", num(v.rate_tol));
  w.put("convergence", "dwell", num(v.dwell));
  if (v.window > 0.0)
    w.put("convergence", "window", num(v.window));
  else
    w.comment("convergence", "window: one orbit, 2 pi / omega0");
  w.put("convergence", "rule", quoted(name_of(v.rule)));
  w.put("convergence", "pointing_quantile", num(v.pointing_quantile));
  w.put("convergence", "drift_fraction", num(v.drift_fraction));
  w.put("convergence", "equilibrium_margin_deg", num(v.equilibrium_margin * kDegPerRad));
  w.put("convergence", "rate_bound", num(v.rate_bound));
  w.put("convergence", "momentum_bound", num(v.momentum_bound));
  w.put("convergence", "early_stop", v.stop_on_certificate ? "true" : "false");

  if (c.sweep) {
    w.put("sweep", "parameter", quoted(c.sweep->parameter_name()));
    w.put("sweep", "values", num_list(c.sweep->values));
  }

  const RequirementsSpec& q = c.requirements;
  if (q.p_converged_min)
    w.put("requirements", "p_converged_min", num(*q.p_converged_min));
  else
    w.comment("requirements", "p_converged_min: none");
  w.put("requirements", "confidence", num(q.confidence));
  if (q.t_settle_quantile) {
    w.put("requirements", "t_settle_quantile", num(*q.t_settle_quantile));
    w.put("requirements", "t_settle_max", num(*q.t_settle_max));
  } else {
    w.comment("requirements", "t_settle_quantile, t_settle_max: none");
  }

  const FalsifySpec& f = c.falsify;
  w.put("falsify", "claim", quoted(name_of(f.claim)));
  if (f.claim == FalsifyClaim::p_converged) w.put("falsify", "p", num(f.p));
  w.put("falsify", "configs", fmt::format("{}", f.configs));
  w.put("falsify", "runs_per_config", fmt::format("{}", f.runs_per_config));
  w.put("falsify", "refine", fmt::format("{}", f.refine));
  w.put("falsify", "refine_designs", fmt::format("{}", f.refine_designs));
  w.put("falsify", "fresh_runs", fmt::format("{}", f.fresh_runs));
  if (f.seed)
    w.put("falsify", "seed", fmt::format("{}", *f.seed));
  else
    w.comment("falsify", "seed: the study's seed");

  // Perturbation parameters, in the registry's order; a dotted key (torque_periodic.amplitude)
  // goes into an inline table of its head.
  for (const PerturbationKind* kind : perturbation_kinds()) {
    std::map<std::string, std::string> inline_tables;
    std::vector<std::string> order;
    for (const ParamDecl& d : kind->params()) {
      const PerturbationParam* p = c.find_param(kind->key(d.key));
      if (p == nullptr) continue;
      const std::string value = p->is_vector ? vec(p->value) : dist(p->value.comp[0]);
      const std::string key = d.key;
      const std::size_t dot = key.find('.');
      if (dot == std::string::npos) {
        w.put(kind->section(), key, value);
        continue;
      }
      const std::string head = key.substr(0, dot);
      std::string& t = inline_tables[head];
      if (t.empty()) order.push_back(head);
      t += (t.empty() ? "" : ", ") + key.substr(dot + 1) + " = " + value;
    }
    for (const std::string& head : order)
      w.put(kind->section(), head, "{ " + inline_tables[head] + " }");
  }

  std::string out = fmt::format(
      "# The resolved config of study \"{}\": every key with the value the run used, defaults "
      "included.\n",
      c.name);
  for (const auto& [name, lines] : w.sections) {
    out += "\n[" + name + "]\n";
    for (const std::string& l : lines) out += l + "\n";
  }
  if (c.basin_maps.empty()) {
    out += "\n# basin_map: none given, so the default maps (chosen from the data) were made\n";
  }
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

}  // namespace basin
