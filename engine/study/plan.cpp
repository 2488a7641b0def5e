#include "study/plan.hpp"

#include <fmt/core.h>

#include <filesystem>

#include "io/config_writer.hpp"
#include "perturb/registry.hpp"
#include "study/sample.hpp"
#include "study/warnings.hpp"

namespace basin {

std::string default_output_path(const StudyConfig& cfg) {
  return "results/" + cfg.name + ".h5";
}

std::string default_part_path(const StudyConfig& cfg, const ShardSpec& shard) {
  return fmt::format("results/{}.part-{}-of-{}.h5", cfg.name, shard.k, shard.n);
}

std::string samples_override(std::uint64_t config_samples, std::uint64_t samples) {
  return samples != config_samples ? fmt::format("--samples {}", samples) : std::string();
}

StudyConfig StudyPlan::row_config(std::size_t s) const {
  return config_for_sweep(base, config.sweep, s);
}

RunInput StudyPlan::nominal(std::size_t s) const {
  return nominal_input(row_config(s));
}

namespace {

ResultsMeta study_meta(const StudyPlan& p) {
  const StudyConfig& cfg = p.config;
  ResultsMeta meta;
  meta.config_text = cfg.source_text;
  meta.config_resolved = resolved_config_toml(cfg);  // with the overrides applied
  meta.overrides = p.overrides;
  meta.command_line = process_command_line();
  // The rule sample 0 of the first row is judged by (run/run.hpp, uses_window_rule).
  meta.convergence_rule =
      uses_window_rule(draw_sample(p.row_config(0), 0)) ? "window" : "instantaneous";
  for (const std::string& w : study_warnings(p)) meta.warnings += w + "\n";
  meta.seed = cfg.seed;
  meta.n_samples = p.rows.size();
  meta.engine_version = BASIN_VERSION;
  meta.gyrostat = cfg.gyrostat;
  meta.sweep = cfg.sweep.has_value();
  meta.target = sampled_target(cfg);
  meta.perturbation_fields = perturbation_fields(recorded_slots(cfg));
  // The stepper auto chose (run/steppers.hpp); it does not depend on the swept parameters.
  if (cfg.integrator.method == Method::auto_)
    meta.method_resolved = method_name(resolved_method(p.nominal(0)));
  if (cfg.cases) {
    meta.cases_file = std::filesystem::absolute(cfg.cases->path).lexically_normal().string();
    meta.cases_sha256 = cfg.cases->sha256;
  }
  if (p.shard)
    for (const RowRange& b : p.rows.blocks()) meta.part_blocks.emplace_back(b.begin, b.end);
  return meta;
}

// The rows [output] trajectories names must be rows of the study (with its --samples).
void check_kept_rows(const StudyPlan& p) {
  const auto& keep = p.config.trajectories;
  if (!keep || keep->by != TrajectoryKeep::By::rows || keep->rows.back() < p.study_rows()) return;
  throw ConfigError(fmt::format(
      "{}: output.trajectories.select names row {}, but the study has {} rows (0 to {}); name "
      "rows of the study",
      p.config.source_path, keep->rows.back(), p.study_rows(), p.study_rows() - 1));
}

}  // namespace

StudyPlan plan_study(const StudyConfig& cfg, const PlanRequest& req) {
  StudyPlan p;
  p.config = cfg;
  if (req.samples) p.config.samples = *req.samples;
  if (cfg.cases && p.config.samples != cfg.cases->rows)
    throw ConfigError(fmt::format(
        "--samples {}: the study's case table {} has {} rows, one per run; run it without "
        "--samples (or with --samples {})",
        p.config.samples, cfg.cases->path, cfg.cases->rows, cfg.cases->rows));
  p.overrides = samples_override(cfg.samples, p.config.samples);
  p.shard = req.shard;
  p.base = sweep_base(p.config);
  p.n_sweep = sweep_count(p.config);
  p.rows = p.shard ? RowPlan::shard(*p.shard, p.config.samples, p.n_sweep)
                   : RowPlan::whole(p.config.samples, p.n_sweep);
  p.default_output = req.output.empty();
  p.output = !req.output.empty() ? req.output
             : p.shard           ? default_part_path(cfg, *p.shard)
                                 : default_output_path(cfg);
  p.partial = p.output + ".partial";
  check_kept_rows(p);
  if (req.results_file) p.meta = study_meta(p);
  return p;
}

}  // namespace basin
