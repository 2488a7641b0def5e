// `basin sensitivity FILE.h5 [--json] [--plot FILE.svg] [--bins N] [--confidence C]
// [--metric NAME]`: which sampled inputs drive failure — per input, the AUC (Mann–Whitney)
// between converged and failed runs with DeLong's CI and binned P(converged), ranked; or, with
// --metric, the rank correlations of each input with a continuous metric. Implemented once, in the
// Python package (python/basin/sensitivity.py); this file hands over to it (run_python_module).
#include <fmt/core.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/options.hpp"
#include "cli/python_tool.hpp"
#include "cli/signals.hpp"
#include "io/output_file.hpp"
#include "model/metrics.hpp"

namespace basin::cli {

void add_sensitivity_command(CLI::App& app, int& exit_code) {
  struct Args {
    std::string file, plot, metric;
    bool json = false;
    int bins = 10;
    double confidence = 0.95;
    bool overwrite = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "sensitivity",
      "Rank the sampled inputs (initial errors, |omega1(0)|, inertia, K, kd, misalignment, "
      "perturbation draws, the swept value) by the AUC between converged and failed runs, with "
      "DeLong CIs and binned P(converged), as text, JSON or a figure (needs Python; "
      "docs/PYTHON.md).");
  cmd->add_option("file", args->file, "results file (HDF5) or .partial journal")->required();
  cmd->add_flag("--json", args->json, "JSON on stdout");
  cmd->add_option("--plot", args->plot, "write the figure (.svg, .pdf or .png)")
      ->check(not_empty());
  cmd->add_flag("--overwrite", args->overwrite, "let --plot replace an existing file");
  cmd->add_option("--bins", args->bins, "quantile bins per input")->check(integer_in(1, 1000000));
  cmd->add_option("--confidence", args->confidence, "confidence level of the intervals")
      ->check(number_in(0.5, 0.999999));
  cmd->add_option("--metric", args->metric,
                  "rank the inputs by their Spearman and partial rank correlation with this "
                  "continuous metric (err_n_rms_window, torque_peak, t_settle, ...), with "
                  "bootstrap CIs")
      ->check(not_empty());
  cmd->callback([args, &exit_code] {
    if (!args->metric.empty() && find_metric(args->metric) == nullptr) {
      std::string names;
      for (const MetricDecl& d : metric_decls())
        names += std::string(names.empty() ? "" : ", ") + d.name;
      throw UsageError(fmt::format("sensitivity: --metric {}: unknown metric; the metrics are {}",
                                   args->metric, names));
    }
    if (!args->metric.empty() && !args->plot.empty())
      throw UsageError("sensitivity: --plot draws the AUC ranking; it does not apply to --metric");
    require_results_file(args->file);  // exit 2, as for every command that reads results
    std::vector<std::string> a = {args->file, "--bins", std::to_string(args->bins), "--confidence",
                                  fmt::format("{}", args->confidence)};
    if (args->json) a.emplace_back("--json");
    if (!args->metric.empty()) a.insert(a.end(), {"--metric", args->metric});
    // The figure's file is claimed before Python starts; Python writes into its temporary and
    // only a complete figure is renamed into place (io/output_file.hpp).
    OutputFile plot;
    int fd = -1;
    if (!args->plot.empty()) {
      const std::string suffix = std::filesystem::path(args->plot).extension().string();
      if (!suffix.empty() && suffix != ".svg" && suffix != ".pdf" && suffix != ".png")
        throw UsageError(fmt::format(
            "--plot {}: the figure's format is its suffix: .svg, .pdf or .png (none: png)",
            args->plot));
      plot = claim_output_file(args->plot, "figure", "--plot", args->overwrite, {args->file});
      fd = plot.open();
      a.insert(a.end(), {"--plot", args->plot, "--plot-fd", std::to_string(fd)});
    }
    exit_code = run_python_module("basin.sensitivity", a, fd);
    if (exit_code == 0 && plot.claimed()) plot.commit();
  });
}

}  // namespace basin::cli
