// `basin compare`, `basin check` and `basin plan`. Thin: the statistics live in stats/stats
// and compare/compare; this file parses arguments and maps verdicts to exit codes
// (docs/MODEL.md#exit-codes: 0 success, 1 a check failed, 2 bad usage or invalid input,
// 3 runtime or I/O error).
#include <fmt/core.h>
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <regex>
#include <stdexcept>
#include <string>
#include <system_error>

#include "cli/commands.hpp"
#include "cli/options.hpp"
#include "compare/compare.hpp"
#include "compare/paired.hpp"
#include "io/config_reader.hpp"
#include "stats/stats.hpp"

namespace basin::cli {

namespace {

// Reads a results file for compare/check. A stored config that no longer parses is invalid
// input (ConfigError, exit 2); anything else that goes wrong reading the file is an I/O error.
StudyData load_or_fail(const std::string& path) {
  require_results_file(path);  // a missing file is bad input, exit 2
  try {
    return load_study_data(path);
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    throw RuntimeFailure(e.what());
  }
}

struct CompareArgs {
  std::string new_path, base_path, junit;  // the new study under test, its baseline
  double alpha = 0.01;
  bool json = false, force = false, paired = false, overwrite = false, sequential = false;
  std::optional<std::size_t> list;  // --paired: discordant pairs to list
};

// The default number of discordant pairs `compare --paired` prints (the JSON lists all).
constexpr std::size_t kDefaultListed = 20;

// `compare --paired A B`: exit 0 no significant paired difference, 1 one, 2 not paired.
int run_paired(const CompareArgs& args) {
  PairedData a, b;
  PairingCheck pairing;
  require_results_file(args.new_path);
  require_results_file(args.base_path);
  try {
    a = load_paired_data(args.new_path);
    b = load_paired_data(args.base_path);
    pairing = check_pairing(a, b);
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    throw RuntimeFailure(e.what());
  }
  const PairedReport rep = compare_paired(a, b, args.alpha, pairing);
  fmt::print("{}", args.json ? paired_json(rep, args.list)
                             : format_paired(rep, args.list.value_or(kDefaultListed)));
  if (!rep.pairing.paired) {
    fmt::print(stderr,
               "basin: error: {} and {} are not paired: {}; run both studies with the same seed "
               "and the same samples and initial conditions\n",
               args.new_path, args.base_path, rep.pairing.mismatch);
    return 2;
  }
  return rep.significant_any ? 1 : 0;
}

struct CheckArgs {
  std::string file, junit;
  std::vector<std::string> require;
  bool json = false, overwrite = false;
};

// The grammar of `check --require` (docs/MODEL.md#requirements), one requirement per option:
//   p_converged >= P        P(converged) >= P              → p_converged_min = P
//   t_settle_pQ <= T        quantile Q % of t_settle <= T s → t_settle_quantile = Q/100,
//                                                             t_settle_max = T
//   confidence = C          the confidence of the bounds    → confidence = C
//   METRIC.STAT <= V UNIT   a bound on any metric           → an entry of metrics
//                           (model/metrics.hpp: "err_n_rms_window.p99.73 <= 0.05 deg")
// Spaces are optional. Each is turned into its [requirements] key and the whole set is read by
// the config reader's own [requirements] parser, so the ranges and messages are the same as in
// a study file; a metric bound is parsed by the reader's own parse_metric_bound.
RequirementsSpec parse_required(const std::vector<std::string>& items, double stored_confidence) {
  static const std::regex p_re(R"(^\s*p_converged\s*>=\s*(\S+)\s*$)");
  static const std::regex t_re(R"(^\s*t_settle_p([0-9]+(?:\.[0-9]+)?)\s*<=\s*(\S+)\s*$)");
  static const std::regex c_re(R"(^\s*confidence\s*=\s*(\S+)\s*$)");
  std::string toml = "[requirements]\n";
  std::vector<MetricBound> metrics;
  bool confidence = false;
  for (const std::string& item : items) {
    std::smatch m;
    if (std::regex_match(item, m, p_re)) {
      toml += fmt::format("p_converged_min = {}\n", m[1].str());
    } else if (std::regex_match(item, m, t_re)) {
      const double q = std::stod(m[1].str()) / 100.0;
      toml += fmt::format("t_settle_quantile = {}\nt_settle_max = {}\n", q, m[2].str());
    } else if (std::regex_match(item, m, c_re)) {
      toml += fmt::format("confidence = {}\n", m[1].str());
      confidence = true;
    } else if (item.find('.') != std::string::npos && item.find("<=") != std::string::npos) {
      std::string error;
      const std::optional<MetricBound> b = parse_metric_bound(item, error);
      if (!b) throw UsageError(fmt::format("check: --require {}", error));
      metrics.push_back(*b);
    } else {
      throw UsageError(
          fmt::format("check: --require \"{}\" is not a requirement; write \"p_converged>=0.99\", "
                      "\"t_settle_p95<=120\" (quantile 95% of the settling time <= 120 s), a "
                      "bound on a metric such as \"err_n_rms_window.p99.73 <= 0.05 deg\" or "
                      "\"torque_peak.max <= 0.05 N*m\", or \"confidence=0.95\"",
                      item));
    }
  }
  // The stored confidence applies unless the command line gives one.
  if (!confidence) toml += fmt::format("confidence = {}\n", stored_confidence);
  RequirementsSpec req =
      parse_study_config(toml, fmt::format("--require {}", fmt::join(items, " "))).requirements;
  req.metrics = std::move(metrics);
  return req;
}

std::string check_case_name(const CheckReport& rep, const RequirementVerdict& v) {
  std::string name = v.requirement == "metric" ? v.text
                     : v.requirement == "p_converged_min"
                         ? fmt::format("p_converged >= {}", v.required)
                         : fmt::format("t_settle quantile {} <= {} s", v.quantile_q, v.required);
  if (v.sweep_index >= 0)
    name += fmt::format(" [{}]", row_label(rep.sweep_parameter, v.sweep_index, v.sweep_value));
  return name;
}

// What decided a bound on a metric, for its JUnit testcase.
std::string metric_case_detail(const RequirementVerdict& v, double confidence) {
  const std::string u = v.units.empty() ? "" : " " + v.units;
  if (v.quantile_q >= 1.0)
    return fmt::format("{}: sample max {:.6g}{}, {} of {} runs above {}{} (no confidence)", v.text,
                       v.estimate, u, v.exceedances, v.n, v.required, u);
  return fmt::format(
      "{}: estimate {:.6g}{}, one-sided {:g}% upper bound {:.6g}{}; {} of {} runs above {}{}, "
      "at most {} may be (P(Binom(n, 1 - q) <= exceedances) = {:.4g})",
      v.text, v.estimate, u, 100 * confidence, v.bound, u, v.exceedances, v.n, v.required, u,
      v.any_allowed ? fmt::format("{}", v.allowed) : std::string("none"), v.p_value);
}

// One testcase per requirement and sweep row; a failed requirement is a <failure> whose
// message gives the estimate and the bound that decided it.
std::vector<JUnitCase> check_cases(const CheckReport& rep, const std::string& study) {
  // As format_check: a quantile that is not finite (too few runs settled) reads "inf".
  const auto seconds = [](double t) {
    return std::isfinite(t) ? fmt::format("{:.6g} s", t) : std::string("inf");
  };
  std::vector<JUnitCase> cases;
  for (const RequirementVerdict& v : rep.verdicts) {
    JUnitCase c;
    c.classname = fmt::format("basin.check.{}", study);
    c.name = check_case_name(rep, v);
    const std::string what =
        v.requirement == "metric" ? metric_case_detail(v, rep.confidence)
        : v.requirement == "p_converged_min"
            ? fmt::format(
                  "P(converged) estimate {:.6g} ({}/{}), one-sided {:g}% lower bound "
                  "{:.6g}, required >= {}",
                  v.estimate, v.k, v.n, 100 * rep.confidence, v.bound, v.required)
            : fmt::format(
                  "t_settle quantile {} estimate {}, one-sided {:g}% upper bound {}, required "
                  "<= {} s ({} runs; non-converged runs count as never settling)",
                  v.quantile_q, seconds(v.estimate), 100 * rep.confidence, seconds(v.bound),
                  v.required, v.n);
    if (!v.pass) c.failure = fmt::format("requirement not met: {}", what);
    c.detail = what;
    cases.push_back(std::move(c));
  }
  return cases;
}

// One testcase per test of the comparison (per metric and sweep row), failed when significant
// after Holm's correction; an untested one (no data) is skipped. Config differences are a
// testcase of their own: failed when they made the studies incomparable, passed with the list
// of overridden differences under --force.
std::vector<JUnitCase> compare_cases(const CompareReport& rep) {
  std::vector<JUnitCase> cases;
  JUnitCase compat;
  compat.classname = "basin.compare";
  compat.name = "configs comparable";
  std::string diffs;
  for (const Difference& d : rep.differences)
    if (d.fatal)
      diffs += fmt::format("{}: new {}, baseline {}\n", d.key, d.new_value, d.base_value);
  if (!rep.compatible)
    compat.failure = "the two files ran different studies; the comparison was refused";
  compat.detail =
      rep.forced ? fmt::format("forced (--force) over these differences:\n{}", diffs) : diffs;
  cases.push_back(compat);
  for (const CompareTest& t : rep.tests) {
    JUnitCase c;
    c.classname = fmt::format("basin.compare.{}", t.test);
    c.name = t.test;
    if (t.sweep_index >= 0)
      c.name += fmt::format(" [{}]", row_label(rep.sweep_parameter, t.sweep_index, t.sweep_value));
    const std::string what =
        fmt::format("{}: statistic {:.6g}, p = {:.6g}, Holm-adjusted p = {:.6g}, alpha {}{}",
                    t.method, t.statistic, t.p_value, t.p_adjusted, rep.alpha,
                    t.detail.empty() ? std::string() : fmt::format("; {}", t.detail));
    if (std::isnan(t.p_value)) {
      c.skipped = true;
      c.detail = fmt::format("not tested (no data): {}", t.detail);
    } else {
      if (t.significant) c.failure = fmt::format("significant difference: {}", what);
      c.detail = what;
    }
    cases.push_back(std::move(c));
  }
  return cases;
}

struct PlanArgs {
  double p = 0.0;
  double confidence = 0.95;
  std::uint64_t failures = 0;
  bool json = false;
};

}  // namespace

// The tests assume two independent samples. The same file, or two files of one seed, share
// their random draws sample for sample: legal, but the verdict means little.
void warn_unless_independent(const CompareArgs& args, const StudyData& new_study,
                             const StudyData& base) {
  std::error_code ec;
  if (std::filesystem::equivalent(args.new_path, args.base_path, ec) && !ec) {
    fmt::print(stderr,
               "basin: warning: {} and {} are the same file: its samples are compared with "
               "themselves, so the comparison cannot find anything; compare a new run with "
               "a baseline\n",
               args.new_path, args.base_path);
  } else if (new_study.config.seed == base.config.seed) {
    fmt::print(stderr,
               "basin: warning: {} and {} were run with the same seed ({}): their samples "
               "share random numbers and are not independent, so the tests' false-alarm "
               "rates do not hold; run one of them with another [study] seed\n",
               args.new_path, args.base_path, new_study.config.seed);
  }
}

void add_compare_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<CompareArgs>();
  CLI::App* cmd = app.add_subcommand(
      "compare",
      "Statistical regression test of NEW.h5 against BASELINE.h5: P(converged) (Fisher exact), "
      "the outcome distribution (chi-squared / Monte Carlo) and the settling time of converged "
      "runs (Kolmogorov-Smirnov), per sweep value, Holm-corrected. With --paired A B: two "
      "studies with the same seed and initial conditions, sample by sample: McNemar's exact test "
      "on converged / not and the Wilcoxon signed-rank test on the settling times, and the "
      "discordant samples. Exit 0 compatible, 1 a significant difference at --alpha, 2 "
      "incompatible or unpaired studies or bad usage, 3 I/O error. See docs/STATISTICS.md.");
  cmd->add_option("new", args->new_path, "results file under test (A with --paired)")->required();
  cmd->add_option("baseline", args->base_path, "baseline results file (B with --paired)")
      ->required();
  cmd->add_option("--alpha", args->alpha,
                  "family-wise significance level of the comparison (default 0.01)")
      ->check(number_in(0.0, 1.0, /*open=*/true));
  cmd->add_flag("--json", args->json, "print the report as JSON on stdout");
  add_junit_option(cmd, args->junit, args->overwrite);
  cmd->add_flag("--force", args->force,
                "compare even when the configs differ in law, distributions, gains, horizon or "
                "tolerances (then the test asks whether the two configurations behave "
                "differently)");
  cmd->add_flag("--sequential", args->sequential,
                "anytime-valid: P(converged) by confidence sequences, valid however often the "
                "studies were looked at (the default for a file stopped by `basin run --until`); "
                "the fixed-sample tests are skipped");
  cmd->add_flag("--paired", args->paired,
                "paired comparison of two studies run with the same seed (common random "
                "numbers): refused unless every sample has the same initial conditions in both");
  cmd->add_option("--list", args->list,
                  "--paired: list at most N discordant samples (default 20 in the text, all in "
                  "the JSON)")
      ->check(integer_in(0, std::uint64_t{1} << 40));
  cmd->callback([args, &exit_code] {
    if (!(args->alpha > 0.0 && args->alpha < 1.0)) {
      throw UsageError(
          fmt::format("compare: --alpha must be in (0, 1), got {}; e.g. 0.01", args->alpha));
    }
    if (args->paired) {
      if (!args->junit.empty()) throw UsageError("compare: --junit does not apply to --paired");
      if (args->sequential) throw UsageError("compare: --sequential does not apply to --paired");
      if (args->force) {
        throw UsageError(
            "compare: --force does not apply to --paired (the paired comparison refuses "
            "unpaired studies, and the configs may differ in what they test)");
      }
      exit_code = run_paired(*args);
      return;
    }
    if (args->list) throw UsageError("compare: --list applies only to --paired");
    require_results_file(args->new_path);
    require_results_file(args->base_path);
    OutputFile junit = claim_junit(args->junit, args->overwrite, {args->new_path, args->base_path});
    const StudyData new_study = load_or_fail(args->new_path);
    const StudyData base = load_or_fail(args->base_path);
    warn_unless_independent(*args, new_study, base);
    const CompareReport rep =
        compare_studies(new_study, base, args->alpha, args->force, args->sequential);
    if (args->json) {
      fmt::print("{}", report_json(rep));
      for (const Difference& d : rep.differences) {
        fmt::print(stderr, "basin: {}: config key `{}` differs: new {}, baseline {}\n",
                   d.fatal && !rep.compatible ? "error" : "warning", d.key, d.new_value,
                   d.base_value);
      }
    } else {
      fmt::print("{}", format_report(rep));
    }
    if (junit.claimed())
      write_junit(junit, fmt::format("basin compare {} {}", args->new_path, args->base_path),
                  compare_cases(rep));
    if (!rep.compatible) {
      bool structural = false;
      for (const Difference& d : rep.differences) structural = structural || d.structural;
      fmt::print(stderr,
                 "basin: error: {} and {} ran different studies (see the differences above); "
                 "rerun the baseline with the new config{}\n",
                 args->new_path, args->base_path,
                 args->force || structural
                     ? ""
                     : ", or pass --force to compare the configurations anyway");
      exit_code = 2;
      return;
    }
    exit_code = rep.significant_any ? 1 : 0;
  });
}

void add_check_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App* cmd = app.add_subcommand(
      "check",
      "Verify the [requirements] stored in a results file: P(converged) >= p_converged_min by "
      "the one-sided Clopper-Pearson lower bound, and quantile t_settle_quantile of the settling "
      "time <= t_settle_max by the order-statistic upper bound (runs that did not converge count "
      "as never settling), at `confidence`, per sweep value. --require states requirements on the "
      "command line instead. Exit 0 all pass, 1 any fails, 2 no requirements.");
  cmd->add_option("file", args->file, "results file")->required();
  cmd->add_flag("--json", args->json, "print the verdicts as JSON on stdout");
  add_junit_option(cmd, args->junit, args->overwrite);
  cmd->add_option(
      "--require", args->require,
      "a requirement instead of the stored [requirements] (repeatable): "
      "\"p_converged>=P\", \"t_settle_pQ<=T\" (quantile Q% of t_settle <= T s), "
      "\"METRIC.STAT<=V UNIT\" (e.g. \"err_n_rms_window.p99.73<=0.05 deg\"), \"confidence=C\"");
  cmd->callback([args, &exit_code] {
    require_results_file(args->file);
    OutputFile junit = claim_junit(args->junit, args->overwrite, {args->file});
    const StudyData data = load_or_fail(args->file);
    const RequirementsSpec req =
        args->require.empty() ? data.config.requirements
                              : parse_required(args->require, data.config.requirements.confidence);
    CheckReport rep;
    try {
      rep = check_requirements(data, req);
    } catch (const std::invalid_argument& e) {
      throw UsageError(fmt::format("check: {}", e.what()));
    }
    if (junit.claimed() && rep.has_requirements)
      write_junit(junit, fmt::format("basin check {}", args->file),
                  check_cases(rep, data.config.name));
    if (!rep.has_requirements) {
      if (args->json) fmt::print("{}", check_json(rep));
      fmt::print(stderr,
                 "basin: error: {}: its study states no [requirements]; add e.g.\n"
                 "  [requirements]\n  p_converged_min = 0.99\n  confidence = 0.95\n"
                 "to the study config and run it again\n",
                 args->file);
      exit_code = 2;
      return;
    }
    fmt::print("{}", args->json ? check_json(rep) : format_check(rep));
    exit_code = rep.pass_all ? 0 : 1;
  });
}

void add_plan_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<PlanArgs>();
  CLI::App* cmd = app.add_subcommand(
      "plan",
      "How many runs demonstrate P(converged) >= P at a confidence, when at most K of them may "
      "fail (one-sided Clopper-Pearson): 59 runs for 0.95/0.95, 299 for 0.99/0.95 with K = 0.");
  cmd->add_option("--p", args->p, "required success probability, in (0, 1)")->required();
  cmd->add_option("--confidence", args->confidence, "confidence, in (0, 1) (default 0.95)");
  // Checked on the text, so "-1" is refused instead of wrapping to 2^64-1.
  cmd->add_option("--failures", args->failures, "failures allowed among the runs (default 0)")
      ->check(integer_in(0, 1000000000));
  cmd->add_flag("--json", args->json, "print the result as JSON on stdout");
  cmd->callback([args, &exit_code] {
    if (!(args->p > 0.0 && args->p < 1.0)) {
      throw UsageError(fmt::format("plan: --p must be in (0, 1), got {}; e.g. --p 0.99", args->p));
    }
    if (!(args->confidence > 0.0 && args->confidence < 1.0)) {
      throw UsageError(
          fmt::format("plan: --confidence must be in (0, 1), got {}; e.g. --confidence 0.95",
                      args->confidence));
    }
    std::uint64_t n = 0;
    try {
      n = stats::plan_runs(args->p, args->confidence, args->failures);
    } catch (const std::invalid_argument& e) {
      throw UsageError(fmt::format("plan: {}", e.what()));
    }
    if (args->json) {
      fmt::print("{{\"p\":{},\"confidence\":{},\"failures\":{},\"runs\":{}}}\n", args->p,
                 args->confidence, args->failures, n);
    } else {
      fmt::print(
          "{} runs: if at most {} of them fail, P(converged) >= {} is demonstrated at "
          "confidence {} (one-sided Clopper-Pearson bound).\n",
          n, args->failures, args->p, args->confidence);
    }
    exit_code = 0;
  });
}

}  // namespace basin::cli
