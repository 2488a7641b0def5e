// `basin equilibria STUDY.toml [--json] [--starts N] [--seed S] [--sweep-row I]`: all relative
// equilibria of the nominal configuration with Morse index and linearised stability
// (docs/MODEL.md#command-line).
// The work is engine/dynamics/equilibria.hpp; this file only reads the study and prints.
#include <fmt/core.h>
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <complex>
#include <memory>
#include <optional>
#include <string>

#include "cli/commands.hpp"
#include "cli/options.hpp"
#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "io/json.hpp"
#include "run/forced_orbit.hpp"
#include "run/sampled_stability.hpp"
#include "study/sample.hpp"

namespace basin::cli {

namespace {

struct SampledReport {
  ControlTiming timing;
  SampledStability rho;
  double critical_period = kNaN;
};

constexpr auto jnum = &json::number;
constexpr auto jstr = &json::string;

// A 3-vector as a JSON array; NaN and infinities become null (json::number).
std::string jvec3(const Vec3& v) {
  return fmt::format("[{},{},{}]", jnum(v[0]), jnum(v[1]), jnum(v[2]));
}

std::string vec3_text(const Vec3& v) {
  // Rounding noise like −1e-17 would print as "-0.00000"; print it as zero.
  auto c = [](double x) { return std::abs(x) < 5e-13 ? 0.0 : x; };
  return fmt::format("[{:8.5f},{:8.5f},{:8.5f}]", c(v[0]), c(v[1]), c(v[2]));
}

std::string eigen_text(const std::complex<double>& z) {
  if (z.imag() == 0.0) return fmt::format("{:.4f}", z.real());
  return fmt::format("{:.4f}{:+.4f}i", z.real(), z.imag());
}

// The forced orbit as JSON, null for an unforced loop.
std::string forced_orbit_json(const RunInput& in, const ForcedOrbit& o) {
  if (!(forcing_period(in) > 0.0)) return "null";
  std::string mu = "[";
  for (std::size_t k = 0; k < o.multipliers.size() && o.converged; ++k)
    mu += fmt::format("{}[{},{}]", k ? "," : "", jnum(o.multipliers[k].real()),
                      jnum(o.multipliers[k].imag()));
  mu += "]";
  return fmt::format(
      "{{\"period\":{},\"converged\":{},\"message\":{},\"alpha0\":{},\"beta0\":{},"
      "\"omega_rel0\":{},\"err_n_max_deg\":{},\"err_m_max_deg\":{},\"multipliers\":{},"
      "\"multiplier_max\":{},\"stable\":{},\"iterations\":{},\"residual\":{}}}",
      jnum(o.period), o.converged ? "true" : "false", jstr(o.message), jvec3(alpha_of(o.x0)),
      jvec3(beta_of(o.x0)), jvec3(omega_rel_of(o.x0)), jnum(o.err_n_max * kDegPerRad),
      jnum(o.err_m_max * kDegPerRad), mu, jnum(o.converged ? o.multiplier_max : kNaN),
      o.stable ? "true" : "false", o.iterations, jnum(o.residual));
}

void print_forced_orbit(const RunInput& in, const ForcedOrbit& o) {
  if (!(forcing_period(in) > 0.0)) return;
  fmt::print("\nforced periodic orbit (period {:.6g} s, the forcing's; from the target at t = 0): ",
             o.period);
  if (!o.converged) {
    fmt::print("not found ({})\n", o.message);
    return;
  }
  fmt::print("found in {} Newton iterations (residual {:.2g})\n", o.iterations, o.residual);
  fmt::print("  at t = 0: alpha {}  beta {}  omega_rel {}\n", vec3_text(alpha_of(o.x0)),
             vec3_text(beta_of(o.x0)), vec3_text(omega_rel_of(o.x0)));
  fmt::print("  largest errors over the orbit: err_n {:.6g} deg, err_m {:.6g} deg\n",
             o.err_n_max * kDegPerRad, o.err_m_max * kDegPerRad);
  std::string mu;
  for (const auto& z : o.multipliers) mu += "  " + eigen_text(z);
  fmt::print("  Floquet multipliers:{}\n  largest |multiplier| {:.6f}: {}\n", mu, o.multiplier_max,
             o.stable ? "stable" : "UNSTABLE: runs leave the orbit");
}

void print_json(const EquilibriaReport& r, const SampledReport& sampled,
                const std::string& forced) {
  std::string s = "{\"equilibria\":[";
  for (std::size_t i = 0; i < r.equilibria.size(); ++i) {
    const Equilibrium& e = r.equilibria[i];
    std::string ev = "[";
    for (std::size_t k = 0; k < e.eigenvalues.size(); ++k) {
      ev += fmt::format("{}[{},{}]", k ? "," : "", jnum(e.eigenvalues[k].real()),
                        jnum(e.eigenvalues[k].imag()));
    }
    ev += "]";
    s += fmt::format(
        "{}{{\"alpha\":{},\"beta\":{},\"U\":{},\"morse_index\":{},\"n_unstable\":{},"
        "\"n_stable\":{},\"n_neutral\":{},\"eigenvalues\":{},\"is_target\":{},\"residual\":{},"
        "\"degenerate\":{}}}",
        i ? "," : "", jvec3(e.alpha), jvec3(e.beta), jnum(e.U), e.morse_index, e.n_unstable,
        e.n_stable, e.n_neutral, ev, e.is_target ? "true" : "false", jnum(e.residual),
        e.degenerate ? "true" : "false");
  }
  const auto& c = r.index_counts;
  s += fmt::format(
      "],\"index_counts\":[{},{},{},{}],\"morse_ok\":{},\"morse_message\":{},\"c_star\":{},"
      "\"exact_model\":{},\"potential\":{},\"eccentricity\":{},\"sampled\":{},"
      "\"forced_orbit\":{}}}\n",
      c[0], c[1], c[2], c[3], r.morse_ok ? "true" : "false", jstr(r.morse_message), jnum(r.c_star),
      r.exact_model ? "true" : "false", r.potential ? "true" : "false", jnum(r.eccentricity),
      sampled.timing.sampled()
          ? fmt::format("{{\"period\":{},\"delay\":{},\"spectral_radius\":{},"
                        "\"critical_period\":{}}}",
                        jnum(sampled.timing.period), jnum(sampled.timing.delay),
                        jnum(sampled.rho.spectral_radius), jnum(sampled.critical_period))
          : std::string("null"),
      forced);
  fmt::print("{}", s);
}

void print_sampled(const SampledReport& s) {
  if (!s.timing.sampled()) return;
  fmt::print("\nsampled-data control, period {:.6g} s, delay {:.6g} s: ", s.timing.period,
             s.timing.delay);
  if (std::isnan(s.rho.spectral_radius)) {
    fmt::print("spectral radius at the target not computed ({})\n", s.rho.why_not);
    return;
  }
  fmt::print("spectral radius of the one-period map at the target {:.6f} ({})\n",
             s.rho.spectral_radius,
             s.rho.spectral_radius < 1.0 ? "stable" : "UNSTABLE: the target is not held");
  if (std::isfinite(s.critical_period))
    fmt::print("critical period (spectral radius 1, same delay/period ratio): {:.6g} s\n",
               s.critical_period);
  else
    fmt::print("critical period: none found up to 64 times this period\n");
}

void print_table(const RunInput& in, const EquilibriaReport& r, int starts, double seconds) {
  const Controller& c = in.control;
  fmt::print("law {}  lambda {:.6g}  kd {:.6g}  omega0 {:.6g}  plant {}  model {}\n",
             law_name(c.law), c.lambda, c.kd, in.plant.omega0,
             in.plant.has_wheels ? "gyrostat" : "rigid",
             r.exact_model ? "exact (Theta_hat = Theta)" : "inexact (Theta_hat != Theta)");
  fmt::print("{} equilibria from {} Newton starts ({} converged) in {:.3f} s\n\n",
             r.equilibria.size(), 24 + starts, r.newton_converged, seconds);
  fmt::print("{:>3}  {:<28} {:<28} {:>12} {:>5}  {:>3} {:>3} {:>3}  {:<6}  eigenvalues\n", "#",
             "alpha", "beta", "U [J]", "Morse", "st", "un", "ne", "target");
  for (std::size_t i = 0; i < r.equilibria.size(); ++i) {
    const Equilibrium& e = r.equilibria[i];
    std::string ev;
    for (std::size_t k = 0; k < e.eigenvalues.size(); ++k) {
      ev += (k ? "  " : "") + eigen_text(e.eigenvalues[k]);
    }
    fmt::print("{:>3}  {:<28} {:<28} {:>12.6g} {:>5}{} {:>3} {:>3} {:>3}  {:<6}  {}\n", i,
               vec3_text(e.alpha), vec3_text(e.beta), std::abs(e.U) < 5e-13 ? 0.0 : e.U,
               e.morse_index, e.degenerate ? "*" : " ", e.n_stable, e.n_unstable, e.n_neutral,
               e.is_target ? "yes" : "", ev);
  }
  const auto& k = r.index_counts;
  fmt::print("\nMorse index counts c0..c3: {} {} {} {}   c0-c1+c2-c3 = {}   check: {}\n", k[0],
             k[1], k[2], k[3], k[0] - k[1] + k[2] - k[3], r.morse_ok ? "ok" : "FAILED");
  if (std::isfinite(r.c_star)) {
    fmt::print("c* = min U over the other equilibria = {:.6g} J\n", r.c_star);
  } else {
    fmt::print("c* = inf (no other equilibrium found)\n");
  }
  if (r.eccentricity > 0.0)
    fmt::print(
        "note: the orbit is eccentric (e = {:g}): nothing rests in the orbital frame and the "
        "target is forced into a libration, the forced periodic orbit below (a run's "
        "err_n_max_window over its last orbit measures it); the equilibria above are those of "
        "the circular orbit of the same mean motion\n",
        r.eccentricity);
  if (in.control.law == Law::quaternion_pd)
    fmt::print(
        "note: law quaternion_pd has no potential of the seed's kind (and is discontinuous at "
        "180-degree errors); U and c* above are the seed's U evaluated there, and the "
        "stability is the linearisation's\n");
  if (!r.potential) {
    fmt::print(
        "note: {} the rest points are not critical points of U (U and c* above are the seed's "
        "potential evaluated there); Morse index = number of Re<0 eigenvalues of the stiffness "
        "S = d(torque)/d(theta)\n",
        !r.exact_model                                     ? "with an inexact model"
        : !law_traits(in.control.law).potential_equilibria ? "for this law,"
                                                           : "with a perturbation active,");
  }
}

}  // namespace

void add_equilibria_command(CLI::App& app, int& exit_code) {
  struct Args {
    std::string study;
    bool json = false;
    int starts = EquilibriaOptions{}.starts;
    std::uint64_t seed = EquilibriaOptions{}.seed;
    std::optional<std::size_t> sweep_row;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd =
      app.add_subcommand("equilibria",
                         "List all relative equilibria of the nominal configuration, with their "
                         "Morse index, linearised eigenvalues and stability, and check them "
                         "against the Morse inequalities of SO(3).");
  cmd->add_option("study", args->study, kStudyArgHelp)->required();
  cmd->add_flag("--json", args->json, "stable JSON on stdout");
  cmd->add_option("--starts", args->starts, "random Newton starts besides the 24 axis rotations")
      ->check(integer_in(0, 100000000));
  cmd->add_option("--seed", args->seed, "seed of the random starts")
      ->check(integer_in(0, ~std::uint64_t{0}));
  cmd->add_option("--sweep-row", args->sweep_row,
                  "analyse this row of the study's [sweep] instead of the study itself")
      ->check(integer_in(0, std::uint64_t{1} << 40));
  cmd->callback([args, &exit_code] {
    StudyConfig cfg = read_study_config(args->study);  // ConfigError → exit 2
    if (args->sweep_row) {
      const std::size_t rows = sweep_count(cfg);
      if (!cfg.sweep || *args->sweep_row >= rows) {
        throw UsageError(fmt::format("{}: --sweep-row {} is out of range: the study has {} {}",
                                     args->study, *args->sweep_row, rows,
                                     cfg.sweep ? "sweep rows" : "row (no [sweep])"));
      }
      cfg = config_for_sweep(cfg, *args->sweep_row);
    }
    if (sampled_target(cfg) && !args->json)
      fmt::print(stderr,
                 "note: control.target = \"{}\" draws the target per sample; this is the nominal "
                 "design with the default target n = e3, m = e2 (basin falsify analyses each "
                 "sampled design)\n",
                 name_of(cfg.target));
    const RunInput in = nominal_input(cfg);
    EquilibriaOptions opt;
    opt.starts = args->starts;
    opt.seed = args->seed;
    const auto t0 = std::chrono::steady_clock::now();
    const EquilibriaReport r = find_equilibria(in.plant, in.control, opt, in.perturbations);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // A sampled-data loop has the continuous loop's rest points, but its own stability.
    SampledReport sampled;
    sampled.timing = in.perturbations.timing();
    if (sampled.timing.sampled()) {
      const ClosedLoop loop(in.plant, in.control, in.perturbations);
      sampled.rho = sampled_stability(loop, sampled.timing);
      if (!std::isnan(sampled.rho.spectral_radius))
        sampled.critical_period = critical_period(loop, sampled.timing);
    }
    // A periodically forced loop (an eccentric orbit, a torque at orbital rate) has no rest
    // point near the target: its reference motion is the forced orbit.
    const ForcedOrbit orbit = design_forced_orbit(in);
    if (args->json) {
      print_json(r, sampled, forced_orbit_json(in, orbit));
    } else {
      print_table(in, r, opt.starts, seconds);
      print_sampled(sampled);
      print_forced_orbit(in, orbit);
    }
    if (!r.morse_ok)
      fmt::print(stderr, "basin: WARNING: Morse check failed: {}\n", r.morse_message);
    exit_code = 0;
  });
}

}  // namespace basin::cli
