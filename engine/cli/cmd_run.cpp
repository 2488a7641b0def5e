// `basin run` and `basin validate`.
#include <fmt/core.h>
#include <fmt/ranges.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/inspect.hpp"
#include "cli/options.hpp"
#include "cli/signals.hpp"
#include "io/config_reader.hpp"
#include "io/config_schema.hpp"
#include "study/audit.hpp"
#include "study/mpi_runner.hpp"
#include "study/runner.hpp"
#include "study/sample.hpp"
#include "study/warnings.hpp"

namespace basin::cli {

namespace {

struct RunArgs {
  std::string study, output, shard, until;
  int threads = 0;
  std::uint64_t samples = 0;
  bool resume = false, overwrite = false, quiet = false;
};

// What `basin run` prints once its study is complete (or stopped by its rule).
void report_run(const RunArgs& args, const RunnerOptions& opt, const RunnerReport& rep) {
  if (rep.already_complete && !args.quiet)
    fmt::print(stderr,
               "basin: {} is already complete (the same study: config, seed, --samples{}); "
               "nothing to resume\n",
               rep.output, opt.shard ? ", --shard" : "");
  else if (!args.quiet)
    fmt::print(stderr, "basin: {} runs ({} now) in {:.1f} s → {}\n", rep.rows_done,
               rep.rows_run_now, rep.seconds, rep.output);
  if (opt.until && !rep.already_complete)
    fmt::print(stderr, "basin: {} \"{}\" after {} of at most {} runs: {}{}\n",
               rep.until_met ? "stopped: the rule held:" : "the rule did not hold:",
               opt.until->text, rep.rows_done, rep.rows_total, rep.until_state,
               rep.until_met && rep.rows_done < rep.rows_total
                   ? fmt::format(". {} keeps the runs for --resume under another rule", rep.partial)
                   : std::string());
  if (opt.shard)
    fmt::print("part {}: {} runs → {}{}\n", to_string(*opt.shard), rep.rows_total, rep.output,
               rep.already_complete ? " (already complete)" : "");
  else
    print_inspect(rep.output, false, /*metrics=*/false);  // the table is `basin inspect`'s
}

}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Run a study: samples initial conditions and parameters, integrates every closed loop on a "
      "thread pool and writes results/<name>.h5 (or -o). Progress with rate and ETA goes to "
      "stderr; the summary to stdout. Ctrl-C stops cleanly; `--resume` finishes the run later.");
  cmd->add_option("study", args->study, kStudyArgHelp)->required();
  cmd->add_option("-o,--output", args->output, "results file (default results/<name>.h5)")
      ->check(not_empty());
  add_threads_option(cmd, args->threads);
  cmd->add_option("--samples", args->samples, "override [study] samples")
      ->check(integer_in(1, std::uint64_t{1} << 40));
  cmd->add_flag("--resume", args->resume, "finish an interrupted run of the same study");
  cmd->add_flag("--overwrite", args->overwrite, "replace an existing results file");
  add_quiet_flag(cmd, args->quiet);
  cmd->add_option("--shard", args->shard,
                  "run only shard K of N (K/N) and write a part file for `basin merge` "
                  "(docs/CLUSTER.md)")
      ->check(not_empty());
  cmd->add_option("--until", args->until,
                  "stop at the first block of 100 runs where the rule holds, judged by "
                  "anytime-valid confidence sequences: \"p_converged.halfwidth <= X\" or "
                  "\"decided\" (every [requirements] entry passes or fails); [study] samples "
                  "(or --samples) is the most it runs. --resume continues under a new rule "
                  "(docs/STATISTICS.md)")
      ->check(not_empty());
  cmd->callback([args, &exit_code] {
    RunnerOptions opt;
    if (!args->until.empty()) {
      std::string error;
      opt.until = parse_stopping_rule(args->until, error);
      if (!opt.until) throw UsageError(error);
    }
    if (!args->shard.empty()) opt.shard = parse_shard(args->shard);
    opt.output = args->output;
    opt.threads = args->threads;
    if (args->samples) opt.samples = args->samples;
    opt.resume = args->resume;
    opt.overwrite = args->overwrite;
    opt.quiet = args->quiet;
    opt.stop = &stop_flag();
    // Under mpirun/srun with several processes: one study over all of them (docs/CLUSTER.md).
    const MpiLaunch launch = detect_mpi_launch();
    const bool use_mpi = launch.launched && launch.size != 1 && mpi_built();
    if (use_mpi && opt.until)
      throw UsageError(
          "run: --until runs in one process (its stop row is decided in row order); "
          "start it without mpirun/srun");
    if (launch.launched && launch.size > 1 && !mpi_built())
      throw ConfigError(fmt::format(
          "this basin was built without MPI (CMake found no MPI, or BASIN_MPI=OFF), but an MPI "
          "launcher started it as {} processes, each of which would run the whole study; "
          "rebuild with MPI (libopenmpi-dev, scripts/setup.sh), or run the processes as shards "
          "with `basin run {} --shard K/{}` and `basin merge` (docs/CLUSTER.md)",
          launch.size, args->study, launch.size));
    if (launch.launched && launch.size < 0 && !mpi_built())
      fmt::print(stderr,
                 "basin: warning: started by an MPI launcher, but this basin was built without "
                 "MPI: running as a single process\n");
    // A signal stops the study (the journal stays resumable); a second one ends the process
    // at once, the journal still holding every row that was appended.
    stop_on_signals();
    RunnerReport rep;
#if BASIN_HAVE_MPI
    if (use_mpi) {
      const MpiRunResult res = run_study_mpi(args->study, opt);
      if (!res.root) {  // a worker rank: rank 0 reports
        exit_code = 0;
        return;
      }
      rep = res.report;
    }
#endif
    if (!use_mpi) {
      const StudyConfig cfg = read_study_config(args->study);
      rep = run_study(cfg, opt);
    }
    if (rep.interrupted) {
      fmt::print(stderr,
                 "basin: interrupted after {} of {} runs; {} holds them. Finish with:\n"
                 "  basin run {}{}{}{} --resume{}\n",
                 rep.rows_done, rep.rows_total, rep.partial, args->study,
                 args->shard.empty() ? std::string() : fmt::format(" --shard {}", args->shard),
                 args->samples ? fmt::format(" --samples {}", args->samples) : std::string(),
                 args->until.empty() ? std::string() : fmt::format(" --until \"{}\"", args->until),
                 args->output.empty() ? std::string() : fmt::format(" -o {}", args->output));
      exit_code = interrupted_exit_code();  // 130 SIGINT, 143 SIGTERM
      return;
    }
    report_run(*args, opt, rep);
    exit_code = 0;
  });
}

namespace {

struct ValidateArgs {
  std::string study;
  bool keys = false, audit = false;
  double audit_horizon = kDefaultAuditHorizon;
};

// `validate --audit`: the dispersion audit of the study's first row (study/audit.hpp); exit 1
// naming the keys that never reach the model.
int print_audit(const StudyPlan& plan, double horizon) {
  const StudyConfig cfg = audit_config(plan.row_config(0), horizon);
  const AuditReport report = run_audit(cfg, audit_keys(cfg));
  fmt::print("{}", describe_audit(report));
  const std::vector<std::string> dead = report.dead(), unmoved = report.unmoved();
  if (!dead.empty())
    fmt::print(stderr,
               "basin: {}: dispersed key{} that never reach{} the model (no move changed the "
               "run's outputs): {}\n",
               plan.config.source_path, dead.size() == 1 ? "" : "s", dead.size() == 1 ? "es" : "",
               fmt::join(dead, ", "));
  if (!unmoved.empty())
    fmt::print(stderr,
               "basin: {}: dispersed key{} the audit could not move (every move left the "
               "value unchanged or the inertia unphysical): {}\n",
               plan.config.source_path, unmoved.size() == 1 ? "" : "s", fmt::join(unmoved, ", "));
  return report.passed() ? 0 : 1;
}

}  // namespace

void add_validate_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "validate", "Check a study config and print what it would run; exit 2 if invalid.");
  cmd->add_option("study", args->study, kStudyArgHelp);
  cmd->add_flag("--keys", args->keys,
                "print the table of every config key (README.md's, from the config schema) and "
                "exit");
  CLI::Option* audit = cmd->add_flag(
      "--audit", args->audit,
      "also run the dispersion audit: sample 0 against the same sample with one "
      "dispersed key (or case-table column) moved, for each key; exit 1 naming the keys "
      "that never reach the model");
  cmd->add_option("--audit-horizon", args->audit_horizon,
                  "horizon of the audit's runs in seconds (the study's t_final when shorter; "
                  "default 50)")
      ->check(number_in(0.0, 1e300, /*open=*/true))
      ->needs(audit);
  cmd->callback([args, &exit_code] {
    if (args->keys) {
      if (!args->study.empty()) throw UsageError("validate --keys takes no study");
      fmt::print("{}", key_table_markdown());
      exit_code = 0;
      return;
    }
    if (args->study.empty()) throw UsageError("validate needs a study config (or --keys)");
    const StudyPlan plan = plan_study(read_study_config(args->study));
    const StudyConfig& cfg = plan.config;
    fmt::print("{}", describe_study(cfg));
    const std::size_t s = plan.sweep_rows();
    fmt::print("runs: {} ({} samples × {} sweep value{})\noutput: {}\n", plan.study_rows(),
               cfg.samples, s, s == 1 ? "" : "s", plan.output);
    const RunInput nom = plan.nominal(0);
    const ClosedLoop loop(nom.plant, nom.control, nom.perturbations);
    const double level = certificate_level(loop, cfg.convergence);
    fmt::print("certified early stop: {}\n",
               level > 0.0 ? fmt::format("yes at the nominal configuration (V < {:.3g} J)", level)
                           : std::string("no (needs a law with a certificate (full_state or "
                                         "gyrostat), an exact model, no perturbation that "
                                         "breaks V' <= 0, and K > max principal moment)"));
    // The rule of the runs themselves: the nominal input has no sensor noise (sample 0 does).
    const RunInput first = draw_sample(plan.row_config(0), 0);
    const bool window = uses_window_rule(first);
    const double forcing = forcing_period(nom);
    fmt::print("convergence rule: {}\n",
               window ? fmt::format("window statistics over the final {:g} s ({})",
                                    nom.convergence.window > 0.0 ? nom.convergence.window
                                                                 : kTwoPi / nom.plant.omega0,
                                    cfg.convergence.rule == ConvergenceRule::window
                                        ? "convergence.rule = \"window\""
                                    : first.perturbations.stochastic()
                                        ? "the sensors are noisy"
                                        : fmt::format("the loop is forced with period {:.6g} s; "
                                                      "runs are judged against its forced orbit",
                                                      forcing))
                      : fmt::format("instantaneous: at rest and inside the tolerance for the "
                                    "dwell of {:g} s, or certified",
                                    cfg.convergence.dwell));
    for (const std::string& w : study_warnings(plan))
      fmt::print(stderr, "basin: warning: {}: {}\n", cfg.source_path, w);
    fmt::print("valid\n");
    exit_code = args->audit ? print_audit(plan, args->audit_horizon) : 0;
  });
}

}  // namespace basin::cli
