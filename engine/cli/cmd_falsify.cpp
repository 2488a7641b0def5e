// `basin falsify STUDY.toml [--configs N] [--runs-per-config M] [--json] [--write-study FILE]
// [-o OUT.h5] [--threads T] [--seed S] [--quiet]`: search the study's design space for
// counterexamples to a claim (study/falsify.hpp, docs/MODEL.md#falsify). The work is
// study/falsify.cpp; this file reads the options, prints and writes.
#include <fmt/core.h>
#include <fmt/format.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <system_error>

#include "cli/commands.hpp"
#include "cli/options.hpp"
#include "cli/signals.hpp"
#include "io/config_reader.hpp"
#include "io/json.hpp"
#include "io/output_file.hpp"
#include "io/results_file.hpp"
#include "study/falsify.hpp"
#include "study/falsify_output.hpp"
#include "study/mpi_runner.hpp"

namespace basin::cli {

namespace {

constexpr auto jnum = &json::number;

std::string jvec(const Vec3& v) {
  return fmt::format("[{},{},{}]", jnum(v[0]), jnum(v[1]), jnum(v[2]));
}

std::string jinertia(const Vec3& d) {
  return fmt::format("[[{},0,0],[0,{},0],[0,0,{}]]", jnum(d[0]), jnum(d[1]), jnum(d[2]));
}

std::string fvec(const Vec3& v) {
  return fmt::format("[{:.4f}, {:.4f}, {:.4f}]", v[0], v[1], v[2]);
}

std::string design_json(const DesignResult& r, double omega0) {
  const Design& d = r.design;
  std::string s = fmt::format(
      "{{\"sample\":{},\"refined\":{},\"inertia\":{},\"moments\":{},\"n\":{},\"m\":{},\"K\":{},"
      "\"K_rel\":{},\"kd\":{},\"lambda\":{},\"n_equilibria\":{},\"n_minima\":{},"
      "\"target_stable\":{},\"morse_ok\":{},\"violates_census\":{},\"stable_spurious\":[",
      r.sample, r.refined ? "true" : "false", jinertia(d.moments), jvec(d.moments), jvec(d.n),
      jvec(d.m), jnum(d.K), jnum(d.K / d.moments.maxCoeff()), jnum(d.kd),
      jnum(d.K * omega0 * omega0), r.n_equilibria, r.n_minima, r.target_stable ? "true" : "false",
      r.morse_ok ? "true" : "false", r.violates_census ? "true" : "false");
  for (std::size_t k = 0; k < r.stable_spurious.size(); ++k) {
    const StableEquilibrium& e = r.stable_spurious[k];
    s += fmt::format("{}{{\"alpha\":{},\"beta\":{},\"U\":{}}}", k ? "," : "", jvec(e.alpha),
                     jvec(e.beta), jnum(e.U));
  }
  s += fmt::format(
      "],\"runs\":{},\"converged\":{},\"spurious\":{},\"p_converged\":{},\"p_low\":{},"
      "\"p_high\":{},\"spurious_fraction\":{},\"ci_low\":{},\"ci_high\":{},\"severity\":{},"
      "\"counterexample\":{}}}",
      r.runs, r.converged, r.spurious, jnum(r.p_converged), jnum(r.p_low), jnum(r.p_high),
      jnum(r.spurious_fraction), jnum(r.ci_low), jnum(r.ci_high),
      r.runs ? jnum(r.severity) : "null", r.counterexample ? "true" : "false");
  return s;
}

void print_json(const FalsifyReport& rep, const StudyConfig& cfg) {
  std::string s = fmt::format(
      "{{\"claim\":{},\"p\":{},\"seed\":{},\"fresh_seed\":{},\"configs\":{},"
      "\"runs_per_config\":{},\"violating\":{},\"measured\":{},\"counterexamples\":{},"
      "\"confidence\":{},\"designs\":[",
      json::string(name_of(rep.claim)),
      rep.claim == FalsifyClaim::p_converged ? jnum(rep.p) : "null", rep.seed, rep.fresh_seed,
      rep.configs, rep.runs_per_config, rep.violating, rep.measured, rep.counterexamples,
      jnum(cfg.confidence));
  for (std::size_t i = 0; i < rep.designs.size(); ++i)
    s += (i ? "," : "") + design_json(rep.designs[i], cfg.omega0);
  s += "],\"worst\":";
  s += rep.has_worst ? design_json(rep.worst, cfg.omega0) : "null";
  s += ",\"worst_fresh\":";
  s += rep.has_worst ? design_json(rep.worst_fresh, cfg.omega0) : "null";
  s += "}";
  fmt::print("{}\n", s);
}

std::string interval(double p, double lo, double hi) {
  if (std::isnan(p)) return "-";
  return fmt::format("{:.4f} [{:.4f}, {:.4f}]", p, lo, hi);
}

void print_text(const FalsifyReport& rep, std::size_t top) {
  const bool um = rep.claim == FalsifyClaim::unique_minimum;
  fmt::print(
      "claim {}{}: {} designs, {} violate unique_minimum by the census, {} measured ({} "
      "runs each), {} counterexamples; {:.1f} s\n",
      name_of(rep.claim), um ? "" : fmt::format(" (P(converged) >= {:g})", rep.p), rep.configs,
      rep.violating, rep.measured, rep.runs_per_config, rep.counterexamples, rep.seconds);
  fmt::print("\n{:>4} {:>7} {:>28} {:>9} {:>24} {:>24} {:>3} {:>3} {:>26} {:>26}\n", "rank",
             "sample", "moments", "K_rel", "n", "m", "eq", "min", "spurious fraction [CI]",
             "P(converged) [CI]");
  std::size_t shown = 0;
  for (std::size_t i = 0; i < rep.designs.size() && shown < top; ++i) {
    const DesignResult& r = rep.designs[i];
    if (r.runs == 0 && um) continue;
    ++shown;
    const Design& d = r.design;
    fmt::print(
        "{:>4} {:>6}{} {:>28} {:>9.4f} {:>24} {:>24} {:>3} {:>3} {:>26} {:>26}{}\n", shown,
        r.sample, r.refined ? "r" : " ", fvec(d.moments), d.K / d.moments.maxCoeff(), fvec(d.n),
        fvec(d.m), r.n_equilibria, r.n_minima, interval(r.spurious_fraction, r.ci_low, r.ci_high),
        interval(r.p_converged, r.p_low, r.p_high), r.counterexample ? "  COUNTEREXAMPLE" : "");
  }
  if (shown == 0) fmt::print("  (no design measured: the census found no violation)\n");
  if (rep.has_worst) {
    fmt::print("\nworst design (sample {}{}): moments {}, n {}, m {}, K {:.6g} (K_rel {:.4f})\n",
               rep.worst.sample, rep.worst.refined ? ", refined" : "",
               fvec(rep.worst.design.moments), fvec(rep.worst.design.n), fvec(rep.worst.design.m),
               rep.worst.design.K, rep.worst.design.K / rep.worst.design.moments.maxCoeff());
    fmt::print("  on the {} runs it was selected with (seed {}): spurious {} , P(converged) {}\n",
               rep.worst.runs, rep.seed,
               interval(rep.worst.spurious_fraction, rep.worst.ci_low, rep.worst.ci_high),
               interval(rep.worst.p_converged, rep.worst.p_low, rep.worst.p_high));
    fmt::print(
        "  on {} fresh runs (seed {}, unbiased):  spurious {} , P(converged) {}\n",
        rep.worst_fresh.runs, rep.fresh_seed,
        interval(rep.worst_fresh.spurious_fraction, rep.worst_fresh.ci_low,
                 rep.worst_fresh.ci_high),
        interval(rep.worst_fresh.p_converged, rep.worst_fresh.p_low, rep.worst_fresh.p_high));
    for (const StableEquilibrium& e : rep.worst.stable_spurious)
      fmt::print("  stable spurious equilibrium: alpha {}, beta {}, U {:.6g} J\n", fvec(e.alpha),
                 fvec(e.beta), e.U);
  }
}

// The command line of `basin falsify`.
struct FalsifyArgs {
  std::string study;
  std::optional<std::uint64_t> configs, runs, refine, refine_designs, fresh_runs, seed;
  std::optional<std::string> claim, refine_method;
  std::optional<double> p;
  bool json = false, quiet = false, overwrite = false;
  std::string write_study, output;
  int threads = 0;
  std::size_t top = 20;
};

// The options of the subcommand, into `args`.
void add_falsify_options(CLI::App* cmd, FalsifyArgs& args) {
  cmd->add_option("study", args.study, kStudyArgHelp)->required();
  const std::uint64_t budget = std::uint64_t{1} << 40;  // the [falsify] keys' range
  cmd->add_option("--configs", args.configs, "designs to sample (default [falsify] configs)")
      ->check(integer_in(1, budget));
  cmd->add_option("--runs-per-config", args.runs, "Monte Carlo runs per measured design")
      ->check(integer_in(1, budget));
  cmd->add_option("--refine", args.refine,
                  "Nelder-Mead iterations (0: no refinement; NLopt: dim + 1 + 2 refine "
                  "evaluations)")
      ->check(integer_in(0, budget));
  cmd->add_option("--refine-method", args.refine_method,
                  "nelder_mead (default [falsify] refine_method), or NLopt's bobyqa, sbplx, crs2")
      ->check(CLI::IsMember(keyword_names<RefineMethod>()));
  cmd->add_option("--refine-designs", args.refine_designs, "how many worst designs to refine")
      ->check(integer_in(0, budget));
  cmd->add_option("--fresh-runs", args.fresh_runs, "runs of the fresh re-estimate")
      ->check(integer_in(1, budget));
  cmd->add_option("--claim", args.claim, "unique_minimum or p_converged")
      ->check(CLI::IsMember(keyword_names<FalsifyClaim>()));
  cmd->add_option("--p", args.p, "the claimed least P(converged) (claim p_converged)")
      ->check(number_in(0.0, 1.0, /*open=*/true));
  // As [study] seed and [falsify] seed: below 2^63.
  cmd->add_option("--seed", args.seed,
                  "seed of the Monte Carlo runs (default [falsify] seed, "
                  "else the study's)")
      ->check(integer_in(0, (std::uint64_t{1} << 63) - 1));
  add_threads_option(cmd, args.threads);
  cmd->add_option("--top", args.top, "rows of the ranked table (text output)")
      ->check(integer_in(0, budget));
  cmd->add_flag("--json", args.json, "JSON on stdout: the designs sorted by severity");
  cmd->add_option("--write-study", args.write_study,
                  "write the worst design as a ready study file (basin run reproduces the fresh "
                  "estimate)")
      ->check(not_empty());
  cmd->add_option("-o,--output", args.output, "write /falsify to this HDF5 file")
      ->check(not_empty());
  cmd->add_flag("--overwrite", args.overwrite, "let -o and --write-study replace existing files");
  add_quiet_flag(cmd, args.quiet);
}

// The files the command writes, claimed before the search (io/output_file.hpp): one that
// cannot be written is refused at once, not after hours of work.
struct FalsifyOutputs {
  OutputFile table;        // -o: the /falsify table
  OutputFile study;        // --write-study: the worst design as a study
  std::string study_name;  // the name of that study, its file's stem
};

FalsifyOutputs claim_falsify_outputs(const FalsifyArgs& args) {
  FalsifyOutputs out;
  if (!args.output.empty())
    out.table =
        claim_output_file(args.output, "/falsify table", "-o", args.overwrite, {args.study});
  if (!args.write_study.empty()) {
    std::error_code ec;
    if (!args.output.empty() && (args.write_study == args.output ||
                                 std::filesystem::equivalent(args.write_study, args.output, ec)))
      throw UsageError(
          fmt::format("{}: -o and --write-study name the same file; give two", args.write_study));
    // The written study is named after its file: that must be a study name.
    out.study_name = std::filesystem::path(args.write_study).stem().string();
    if (!is_study_name(out.study_name))
      throw UsageError(fmt::format(
          "--write-study {}: the study is named after its file, and \"{}\" is not a study "
          "name (1 to 200 letters, digits, '_', '.' and '-'); give another file name",
          args.write_study,
          out.study_name.size() > 60 ? out.study_name.substr(0, 60) + "..." : out.study_name));
    out.study = claim_output_file(args.write_study, "study file", "--write-study", args.overwrite,
                                  {args.study});
  }
  return out;
}

// Writes the worst design as a study file that reads back as a valid study, with the command
// that reproduces it.
void write_worst_design_study(const FalsifyReport& rep, const StudyConfig& cfg,
                              const FalsifyArgs& args, const FalsifyOptions& opt,
                              FalsifyOutputs& out) {
  if (!rep.has_worst)
    throw RuntimeFailure(fmt::format(
        "{}: no design was measured (the census found no violation), so there is no worst "
        "design to write",
        args.write_study));
  const std::string command = fmt::format(
      "basin falsify {} --configs {} --runs-per-config {} --refine {} --refine-method {} --seed {}",
      args.study, opt.spec.configs, opt.spec.runs_per_config, opt.spec.refine,
      name_of(opt.spec.refine_method), rep.seed);
  const std::string text = worst_design_study(rep, cfg, out.study_name, command);
  // The text must read back as a valid study before it is written.
  (void)parse_study_config(text, args.write_study);
  out.study.open();
  out.study.write(text);
  out.study.commit();
}

// The command itself: checks the options against the study, claims the outputs, searches,
// prints and writes.
void run_falsify(const FalsifyArgs& args) {
  // Under an MPI launcher every process would run the whole search: refused on every rank.
  const MpiLaunch launch = detect_mpi_launch();
  if (launch.launched && (launch.size > 1 || launch.rank > 0))
    throw UsageError(
        "basin falsify runs in one process (its threads: --threads), but an MPI launcher "
        "started several, each of which would run the whole search; run it without mpirun "
        "(or with one process)");
  const StudyConfig cfg = read_study_config(args.study);  // ConfigError → exit 2
  if (cfg.cases)
    throw ConfigError(fmt::format(
        "{}: the study fixes its runs by a case table ([cases] file = \"{}\"), but basin "
        "falsify samples designs and runs of its own; remove [cases] for the search, or run the "
        "table with basin run",
        args.study, cfg.cases_file));
  FalsifyOptions opt;
  if (args.p && args.claim.value_or(name_of(cfg.falsify.claim)) != "p_converged")
    throw UsageError(
        "--p is the probability of the claim p_converged; add --claim "
        "p_converged");
  opt.spec =
      falsify_spec(cfg, {args.configs, args.runs, args.refine, args.refine_designs, args.fresh_runs,
                         args.seed, args.claim, args.p, args.refine_method});
  check_falsify_space(cfg);
  FalsifyOutputs out = claim_falsify_outputs(args);
  stop_on_signals();
  opt.threads = args.threads;
  opt.quiet = args.quiet;
  opt.stop = &stop_flag();
  const FalsifyReport rep = falsify(cfg, opt);  // Interrupted by a signal → exit 130 / 143
  if (args.json)
    print_json(rep, cfg);
  else
    print_text(rep, args.top);
  if (out.table.claimed()) {
    write_tables_file(out.table.reserve(), {{"config", cfg.source_text}}, {falsify_table(rep, cfg)},
                      /*exclusive=*/true);
    out.table.commit();
  }
  if (out.study.claimed()) write_worst_design_study(rep, cfg, args, opt, out);
}

}  // namespace

void add_falsify_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<FalsifyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "falsify",
      "Search the study's design space (its distributions over inertia, target and gains) for "
      "counterexamples to a claim: an equilibrium census of every design, Monte Carlo on the "
      "violating ones, a derivative-free refinement of the worst, and a fresh re-estimate.");
  add_falsify_options(cmd, *args);
  cmd->callback([args, &exit_code] {
    run_falsify(*args);
    exit_code = 0;
  });
}

}  // namespace basin::cli
