// `basin estimate` (docs/MODEL.md#estimate): a small failure probability of a study by subset
// simulation and cross-entropy importance sampling in its standard-normal image; and
// `basin replay --estimate`, which re-runs one failure row of its -o file bit for bit.
#include <fmt/core.h>
#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/estimate.hpp"
#include "cli/options.hpp"
#include "cli/signals.hpp"
#include "io/config_reader.hpp"
#include "io/estimate_file.hpp"
#include "io/json.hpp"
#include "io/results_file.hpp"  // write_tables_file
#include "study/estimate.hpp"

namespace basin::cli {

namespace {

constexpr auto jnum = &json::number;

struct EstimateArgs {
  std::string study, failure, method = "both", output;
  std::uint64_t samples_per_level = 1000, index = 0;
  std::optional<std::uint64_t> seed;
  double p0 = 0.1;
  int threads = 0;
  bool json = false, overwrite = false;
};

void add_estimate_options(CLI::App* cmd, EstimateArgs& a) {
  cmd->add_option("study", a.study, kStudyArgHelp)->required();
  cmd->add_option("--failure", a.failure,
                  "the failure condition, e.g. \"t_settle > 300 s\", \"err_n_max_window > 0.1 "
                  "deg\", \"outcome != converged\"")
      ->required()
      ->check(not_empty());
  cmd->add_option("--method", a.method, "subset, ce or both")
      ->check(CLI::IsMember({"subset", "ce", "both"}));
  cmd->add_option("--samples-per-level", a.samples_per_level,
                  "points per level N (cross-entropy: 2N in its final estimate)")
      ->check(integer_in(10, std::uint64_t{1} << 32));
  cmd->add_option("--p0", a.p0, "conditional probability of a level (cross-entropy: rho)")
      ->check(number_in(0.0, 0.5, /*open=*/true));
  cmd->add_option("--seed", a.seed, "seed of the estimators (default the study's)")
      ->check(integer_in(0, (std::uint64_t{1} << 63) - 1));
  cmd->add_option("--index", a.index,
                  "the sample whose other inputs (target, perturbations) every run takes")
      ->check(integer_in(0, (std::uint64_t{1} << 63) - 1));
  add_threads_option(cmd, a.threads);
  cmd->add_flag("--json", a.json, "JSON on stdout (docs/JSON.md#estimate)");
  cmd->add_option("-o,--output", a.output, "write the /estimate group to this HDF5 file")
      ->check(not_empty());
  cmd->add_flag("--overwrite", a.overwrite, "let -o replace an existing file");
}

std::string vec_json(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + jnum(v[i]);
  return s + "]";
}

std::string estimate_json(const RareEstimate& e, std::uint64_t runs, std::size_t failures) {
  return fmt::format(
      "{{\"method\":{},\"p\":{},\"cov\":{},\"ci_low\":{},\"ci_high\":{},\"runs\":{},"
      "\"points\":{},\"levels\":{},\"reached\":{},\"thresholds\":{},\"conditional\":{},"
      "\"level_cov\":{},\"cov_levels\":{},\"lineages\":{},\"failures\":{}}}",
      json::string(e.method), jnum(e.p), jnum(e.cov), jnum(e.ci_low), jnum(e.ci_high), runs,
      e.evaluations, e.thresholds.size(), e.reached ? "true" : "false", vec_json(e.thresholds),
      vec_json(e.conditional), vec_json(e.level_cov), jnum(e.cov_levels), jnum(e.lineages),
      failures);
}

std::size_t failures_of(const EstimateReport& rep, const std::string& method) {
  std::size_t n = 0;
  for (const FailurePoint& p : rep.failures) n += p.method == method ? 1 : 0;
  return n;
}

void print_json(const EstimateReport& rep, const EstimateOptions& opt) {
  std::string coords = "[";
  for (std::size_t i = 0; i < rep.image.names.size(); ++i)
    coords += (i ? "," : "") + json::string(rep.image.names[i]);
  std::string s = fmt::format(
      "{{\"failure\":{},\"seed\":{},\"index\":{},\"samples_per_level\":{},\"p0\":{},"
      "\"confidence\":{},\"dimension\":{},\"coordinates\":{}],\"physical\":{},"
      "\"physical_cov\":{},\"estimates\":[",
      json::string(rep.failure.text), opt.seed, opt.index, opt.samples_per_level, jnum(opt.p0),
      jnum(rep.confidence), rep.image.dimension(), coords, jnum(rep.physical),
      jnum(rep.physical_cov));
  for (std::size_t i = 0; i < rep.estimates.size(); ++i)
    s += (i ? "," : "") +
         estimate_json(rep.estimates[i], rep.runs[i], failures_of(rep, rep.estimates[i].method));
  fmt::print("{}]}}\n", s);
}

void print_text(const EstimateReport& rep, const EstimateOptions& opt) {
  fmt::print("failure \"{}\": {} coordinates in the standard-normal image, seed {}, index {}\n",
             rep.failure.text, rep.image.dimension(), opt.seed, opt.index);
  if (rep.physical < 1.0)
    fmt::print("P_u(physical moments) = {:.6g} (c.o.v. {:.2g}); the estimates are divided by it\n",
               rep.physical, rep.physical_cov);
  fmt::print("\n{:<18} {:>12} {:>7} {:>27} {:>7} {:>6} {:>8}\n", "method", "P(fail)", "c.o.v.",
             fmt::format("{:g}% interval", 100 * rep.confidence), "runs", "levels", "failures");
  for (std::size_t i = 0; i < rep.estimates.size(); ++i) {
    const RareEstimate& e = rep.estimates[i];
    fmt::print("{:<18} {:>12.4e} {:>7.3f} {:>27} {:>7} {:>6} {:>8}{}\n", e.method, e.p, e.cov,
               fmt::format("[{:.3e}, {:.3e}]", e.ci_low, e.ci_high), rep.runs[i],
               e.thresholds.size(), failures_of(rep, e.method),
               e.reached ? "" : "  (level limit: not reached)");
  }
  for (const RareEstimate& e : rep.estimates) {
    if (e.lineages > 0.0)
      fmt::print(
          "\n{}: c.o.v. from the genealogy, {:.1f} effective level-0 lineages (t interval "
          "on {:.1f} degrees of freedom); Au & Beck's per-level c.o.v. {:.3f}\n",
          e.method, e.lineages, interval_dof(e), e.cov_levels);
    fmt::print("\n{} levels (threshold of the score, conditional probability):\n", e.method);
    for (std::size_t l = 0; l < e.thresholds.size(); ++l)
      fmt::print("  {:>2} {:>12.5g} {:>10.4g}\n", l, e.thresholds[l], e.conditional[l]);
  }
}

void run_estimate(const EstimateArgs& a) {
  const StudyConfig cfg = read_study_config(a.study);  // ConfigError → exit 2
  if (cfg.cases)
    throw ConfigError(fmt::format(
        "{}: the study fixes its runs by a case table ([cases] file = \"{}\"), but basin "
        "estimate draws its own inputs through the standard-normal image; remove [cases] for "
        "the estimate, or run the table with basin run",
        a.study, cfg.cases_file));
  const FailureCondition failure = parse_failure(a.failure, cfg);
  (void)normal_image(cfg);  // an unmappable study is refused before any work
  OutputFile out;
  if (!a.output.empty())
    out = claim_output_file(a.output, "/estimate file", "-o", a.overwrite, {a.study});
  stop_on_signals();
  EstimateOptions opt;
  opt.subset = a.method != "ce";
  opt.cross_entropy = a.method != "subset";
  opt.samples_per_level = a.samples_per_level;
  opt.p0 = a.p0;
  opt.seed = a.seed.value_or(cfg.seed);
  opt.index = a.index;
  opt.threads = a.threads;
  opt.stop = &stop_flag();
  if (std::llround(opt.p0 * static_cast<double>(opt.samples_per_level)) < 1 ||
      opt.samples_per_level % static_cast<std::uint64_t>(std::llround(
                                  opt.p0 * static_cast<double>(opt.samples_per_level))) !=
          0)
    throw UsageError(
        fmt::format("--samples-per-level {} and --p0 {}: N·p0 must be a whole divisor "
                    "of N (e.g. N = 1000, p0 = 0.1)",
                    opt.samples_per_level, opt.p0));
  const EstimateReport rep = estimate_failure(cfg, failure, opt);
  if (a.json)
    print_json(rep, opt);
  else
    print_text(rep, opt);
  if (out.claimed()) {
    write_tables_file(out.reserve(), {{"config", cfg.source_text}}, estimate_tables(rep, opt),
                      /*exclusive=*/true);
    out.commit();
  }
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

// The stored row, read as input: a missing file or row is exit 2, an unreadable file exit 3.
EstimateRow stored_row(const std::string& file, std::uint64_t row) {
  require_results_file(file);
  try {
    return read_estimate_row(file, row);
  } catch (const std::out_of_range& e) {
    throw UsageError(e.what());
  } catch (const std::exception& e) {
    throw RuntimeFailure(fmt::format("{}: cannot read: {}", file, e.what()));
  }
}

}  // namespace

int replay_estimate_row(const std::string& file, std::uint64_t row) {
  const EstimateRow stored = stored_row(file, row);
  const StudyConfig cfg = parse_study_config(stored.config, file + ":config");
  const FailureCondition failure = parse_failure(stored.failure, cfg);
  const NormalImage image = normal_image(cfg);
  if (stored.u.size() != static_cast<std::size_t>(image.dimension()))
    throw RuntimeFailure(fmt::format("{}: /estimate/failures/u has {} coordinates, the study {}",
                                     file, stored.u.size(), image.dimension()));
  double score = 0.0;
  const RunRecord rec = run_at_point(
      cfg, image, Eigen::Map<const Eigen::VectorXd>(stored.u.data(), image.dimension()),
      stored.index, failure, &score);
  const double metric = failure_metric(failure, rec.out);
  fmt::print("row {}: {} (score {:.17g}, metric {:.17g}, t_settle {} s)\n", row,
             outcome_name(rec.out.outcome), score, metric, rec.out.t_settle);
  if (same_bits(score, stored.score) && same_bits(metric, stored.metric) &&
      static_cast<std::int64_t>(rec.out.outcome) == stored.outcome) {
    fmt::print("reproduced: the score, the metric and the outcome are bit-identical\n");
    return 0;
  }
  fmt::print(stderr,
             "basin: replay of estimate row {} did NOT reproduce it: stored score {:.17g}, "
             "metric {:.17g}, outcome {}\n",
             row, stored.score, stored.metric, outcome_name(static_cast<int>(stored.outcome)));
  return 1;
}

void add_estimate_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<EstimateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "estimate",
      "Estimate a small failure probability of a study by subset simulation and cross-entropy "
      "importance sampling in its standard-normal image: P, its c.o.v., an interval, the runs, "
      "the levels and the failure samples. Checked against brute force near 1e-4 (a metric of "
      "the transient in the linear regime, an initial energy) and against closed-form limit "
      "states down to 1e-9 (subset simulation's c.o.v. from the points' genealogy, its interval a "
      "t on the effective lineages); "
      "where the failure set is a thin sheet (t_settle of a saturated design) the estimates "
      "are not reliable (docs/STATISTICS.md#rare-failures).");
  add_estimate_options(cmd, *args);
  cmd->callback([args, &exit_code] {
    run_estimate(*args);
    exit_code = 0;
  });
}

}  // namespace basin::cli
