// What a study is, worked out once from its config and the command line (docs/ARCHITECTURE.md,
// "The path of a study"): the effective config, the rows this invocation runs, the nominal
// design of every sweep row, where the output goes and what the results file says of the
// study. The executors (the TBB pipeline, the MPI ranks), the tables, the writer, `basin merge`,
// `basin validate` and falsify's Monte Carlo take a plan; none of them works the config out again.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "io/results_file.hpp"
#include "model/config.hpp"
#include "run/run.hpp"
#include "study/shard.hpp"

namespace basin {

// What the command line changes about a study.
struct PlanRequest {
  std::string output;                    // "" → results/<name>.h5 (a shard: its part's name)
  std::optional<std::uint64_t> samples;  // overrides [study] samples
  std::optional<ShardSpec> shard;        // run only this shard, into a part file
  // false: a plan only to run rows (an MPI worker, falsify's Monte Carlo of a design), without
  // the results file's metadata (StudyPlan::meta stays empty; its warnings are not searched).
  bool results_file = true;
};

struct StudyPlan {
  // The effective config: the study's, with the overrides applied (its source text kept).
  StudyConfig config;
  // `config` without its sweep values and source text: what each sweep row specialises
  // (row_config), so that memory does not grow with the product of sweep values and rows.
  StudyConfig base;
  std::string overrides;  // the root attribute `overrides`: "--samples N" or ""
  std::optional<ShardSpec> shard;
  RowPlan rows;                 // the rows this invocation runs: a shard's, or all
  std::size_t n_sweep = 1;      // sweep rows (1 without a sweep)
  std::string output;           // the results file (a part file for a shard)
  std::string partial;          // its journal, output + ".partial"
  bool default_output = false;  // output was not given: results/ may be created
  ResultsMeta meta;             // the results file's root attributes and field layout

  std::uint64_t samples() const { return config.samples; }  // per sweep row
  std::size_t sweep_rows() const { return n_sweep; }
  std::uint64_t study_rows() const { return samples() * sweep_rows(); }
  // The configuration of sweep row s (the study itself without a sweep).
  StudyConfig row_config(std::size_t s) const;
  // The nominal design of sweep row s (nominal_input of row_config(s)): what the equilibria,
  // the sampled-data stability, the forced orbit, the warnings and the resolved method of that
  // row are computed from. Made on each call (microseconds), not stored: a sweep of 10^6 values
  // keeps memory flat.
  RunInput nominal(std::size_t s) const;
};

// Builds the plan. Throws ConfigError for a shard that cannot exist (more shards than samples).
StudyPlan plan_study(const StudyConfig& cfg, const PlanRequest& req = {});

std::string default_output_path(const StudyConfig& cfg);  // results/<name>.h5
// results/<name>.part-K-of-N.h5
std::string default_part_path(const StudyConfig& cfg, const ShardSpec& shard);

// The `overrides` attribute for a run of `samples` per sweep value of a config that says
// `config_samples`: "--samples N" when they differ, else "".
std::string samples_override(std::uint64_t config_samples, std::uint64_t samples);

}  // namespace basin
