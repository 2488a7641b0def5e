#include "study/runner.hpp"

#include <fmt/core.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_pipeline.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <optional>
#include <vector>

#include "io/config_writer.hpp"
#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "run/lanes.hpp"
#include "study/progress.hpp"
#include "study/sample.hpp"
#include "study/tables.hpp"
#include "study/warnings.hpp"

namespace basin {

namespace fs = std::filesystem;

std::string default_output_path(const StudyConfig& cfg) {
  return "results/" + cfg.name + ".h5";
}

std::string default_part_path(const StudyConfig& cfg, const ShardSpec& shard) {
  return fmt::format("results/{}.part-{}-of-{}.h5", cfg.name, shard.k, shard.n);
}

namespace {

// Journal notices go to stderr even with --quiet: they report damage the user must know of.
void tell(const std::string& partial, const std::string& what) {
  fmt::print(stderr, "basin: warning: {}: {}\n", partial, what);
}

// Whether `output` is the complete results file (or part file, with --shard) this invocation
// would write: the same config text, seed, rows, --samples, shard and basin version. A
// resubmitted job array (docs/CLUSTER.md) then finds its finished tasks done.
bool is_complete_output_of(const std::string& output, const StudyConfig& cfg,
                           const RunnerOptions& opt, std::uint64_t rows,
                           const std::string& overrides) {
  try {
    const ResultsReader r(output);
    if (!r.complete() || r.attr_string("/", "config") != cfg.source_text ||
        r.attr_int("/", "seed") != static_cast<std::int64_t>(cfg.seed) || r.n_rows() != rows ||
        r.attr_string("/", "engine_version") != BASIN_VERSION ||
        r.exists("/part") != opt.shard.has_value())
      return false;
    if (!opt.shard) return r.attr_string("/", "overrides") == overrides;
    return r.attr_int("/part", "shard_k") == static_cast<std::int64_t>(opt.shard->k) &&
           r.attr_int("/part", "shard_n") == static_cast<std::int64_t>(opt.shard->n) &&
           r.attr_int("/part", "samples_per_sweep") == static_cast<std::int64_t>(cfg.samples);
  } catch (const std::exception&) {
    return false;  // not a readable results file: not this study's
  }
}

// The config text a journal is identified by: the study's own, and for a shard a last comment
// line naming the shard and the samples per sweep value, so that the journal of one shard is
// never resumed as another's (docs/CLUSTER.md).
std::string shard_line(const RunnerOptions& opt, const StudyConfig& cfg) {
  if (!opt.shard) return "";
  return fmt::format("\n# basin: shard {} of {} samples per sweep value\n", to_string(*opt.shard),
                     cfg.samples);
}

// "shard 1/2 of 1000 samples per sweep value" from a shard line, or "the whole study".
std::string describe_run(const std::string& line) {
  const std::string tag = "# basin: ";
  const auto at = line.find(tag);
  if (at == std::string::npos) return "the whole study";
  std::string d = line.substr(at + tag.size());
  while (!d.empty() && d.back() == '\n') d.pop_back();
  return d;
}

// Opens the journal to append to, applying the rules of docs/MODEL.md#failure-behaviour: never
// overwrite without --overwrite, resume only a journal of the same study.
ResultsJournal open_journal(const StudyConfig& cfg, const RunnerOptions& opt,
                            const std::string& partial, const RowPlan& plan) {
  const std::uint64_t rows_total = plan.size();
  JournalHeader want;
  want.config_text = cfg.source_text + shard_line(opt, cfg);
  want.seed = cfg.seed;
  want.rows_total = rows_total;
  want.engine_version = BASIN_VERSION;
  if (fs::exists(partial)) {
    if (opt.resume) {
      JournalHeader have;
      // Each record must be its row's: the sample index and sweep row of the row's place in
      // the plan. (A record moved to another row with its checksum recomputed, by hand or by a
      // forger who knows the key, fails here.)
      const std::uint64_t samples = cfg.samples;
      const RecordCheck own_row = [&plan, samples](std::uint64_t row, const RunRecord& rec) {
        if (row >= plan.size()) return true;  // past the study's end: cut off below
        const std::uint64_t g = plan.global(row, 1).begin;
        return rec.index == index_of_row(g, samples) && rec.sweep_index >= 0 &&
               static_cast<std::size_t>(rec.sweep_index) == sweep_of_row(g, samples);
      };
      ResultsJournal j = ResultsJournal::open_existing(partial, have, own_row);
      if (have.engine_version != want.engine_version)
        throw ConfigError(fmt::format(
            "{}: this unfinished run was written by basin {}, this is basin {}; finish it with "
            "that version, or pass --overwrite to start over",
            partial, have.engine_version, want.engine_version));
      if (have.seed == want.seed && have.config_text != want.config_text &&
          have.config_text.compare(0, cfg.source_text.size(), cfg.source_text) == 0 &&
          (opt.shard || have.config_text.size() > cfg.source_text.size()))
        throw ConfigError(fmt::format(
            "{}: this unfinished run was started as {}, this invocation is {}; resume it with "
            "the same --shard and --samples, or pass --overwrite to start over",
            partial, describe_run(have.config_text.substr(cfg.source_text.size())),
            describe_run(shard_line(opt, cfg))));
      if (have.config_text != want.config_text || have.seed != want.seed)
        throw ConfigError(fmt::format(
            "{}: this unfinished run was started from a different config or seed than {}; "
            "resume it with the original config, or pass --overwrite to start over",
            partial, cfg.source_path));
      if (have.rows_total != rows_total) {
        // Rows are sweep-major, so only a study without a sweep can grow in place (a shard's
        // rows are named with its samples in the identity line, so they never get here).
        if (cfg.sweep || rows_total < j.rows())
          throw ConfigError(fmt::format(
              "{}: the unfinished run has {} rows, this invocation asks for {}; resume with "
              "the original --samples{}",
              partial, have.rows_total, rows_total, cfg.sweep ? " (the study has a sweep)" : ""));
        j.set_rows_total(rows_total);
      }
      // It is this study's journal: drop what failed verification, and say so.
      if (!j.notice().empty()) tell(partial, j.notice());
      j.repair();
      if (j.rows() > rows_total) {
        // Records past the study's end cannot have been written by basin: cut them off.
        tell(partial, fmt::format("holds {} records but the study has {} rows; dropping the {} "
                                  "extra records",
                                  j.rows(), rows_total, j.rows() - rows_total));
        j.truncate(rows_total);
      }
      return j;
    }
    if (!opt.overwrite)
      throw ConfigError(
          fmt::format("{}: an unfinished run of this output exists; pass --resume to finish it or "
                      "--overwrite to start over",
                      partial));
    fs::remove(partial);
  }
  if (opt.resume && !opt.quiet)
    fmt::print(stderr, "basin: nothing to resume at {}; starting the study from the beginning\n",
               partial);
  return ResultsJournal::create(partial, want);
}

}  // namespace

Batch run_range(const StudyConfig& cfg, const StudyConfig& base, RowRange rows,
                const std::atomic<bool>* stop) {
  const std::uint64_t samples = cfg.samples;
  const auto start = std::chrono::steady_clock::now();
  Batch b;
  const std::size_t n = rows.end - rows.begin;
  b.records.resize(n);
  // Draw every run of the range, then integrate them together: the runs of the lane kernels
  // W at a time (run/lanes.hpp), the others one by one. Each record is the same as
  // run_sample's for its row, whatever the range.
  std::vector<RunInput> inputs(n);
  std::optional<StudyConfig> row_cfg;
  std::size_t row_s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint64_t row = rows.begin + i;
    const std::size_t s = sweep_of_row(row, samples);
    if (!row_cfg || s != row_s) {
      row_cfg = config_for_sweep(base, cfg.sweep, s);
      row_s = s;
    }
    RunRecord& rec = b.records[i];
    rec.sweep_index = static_cast<std::int32_t>(s);
    inputs[i] = draw_sample(*row_cfg, index_of_row(row, samples), &rec);
    inputs[i].stop = stop;
  }
  std::vector<RunResult> results(n);
  integrate_runs(inputs, results);
  const double share =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() /
      static_cast<double>(std::max<std::size_t>(n, 1));
  for (std::size_t i = 0; i < n; ++i) {
    if (results[i].interrupted) {
      // The journal is contiguous: this run and the rest of the range run again on resume.
      b.records.resize(i);
      b.interrupted = true;
      break;
    }
    b.records[i].out = results[i];
    b.records[i].wall_seconds =
        std::isnan(results[i].wall_seconds) ? share : results[i].wall_seconds;
  }
  return b;
}

namespace {

// The single-process executor: a TBB pipeline over the plan's rows.
bool run_pipeline(const RunContext& c) {
  const RunnerOptions& opt = c.opt;
  const std::uint64_t chunk = opt.chunk ? opt.chunk : kDefaultChunk;
  const std::uint64_t rows_total = c.plan.size();
  std::uint64_t next = c.journal.rows();
  bool halted = false;  // written by the serial journal stage only
  // Three stages: hand out row ranges in order; run them on any thread; append the finished
  // ranges to the journal strictly in row order. The token count bounds the rows in flight,
  // so memory stays flat however many samples the study has.
  oneapi::tbb::parallel_pipeline(
      static_cast<std::size_t>(4 * c.threads),
      oneapi::tbb::make_filter<void, RowRange>(
          oneapi::tbb::filter_mode::serial_in_order,
          [&](oneapi::tbb::flow_control& fc) -> RowRange {
            if (next >= rows_total || (opt.stop && opt.stop->load())) {
              fc.stop();
              return {};
            }
            const RowRange r = c.plan.global(next, chunk);  // global rows
            next += r.size();
            return r;
          }) &
          oneapi::tbb::make_filter<RowRange, Batch>(
              oneapi::tbb::filter_mode::parallel,
              [&](RowRange r) { return run_range(c.cfg, c.base, r, opt.stop); }) &
          oneapi::tbb::make_filter<Batch, void>(
              oneapi::tbb::filter_mode::serial_in_order, [&](const Batch& b) {
                // The journal is contiguous in row order: after a range with an interrupted
                // run, nothing more is appended (those rows run again on resume).
                if (halted) return;
                c.journal.append(b.records.data(), b.records.size());
                if (b.interrupted) halted = true;
                c.progress.update(c.journal.rows());
              }));
  return halted;
}

}  // namespace

std::string samples_override(std::uint64_t config_samples, std::uint64_t samples) {
  return samples != config_samples ? fmt::format("--samples {}", samples) : std::string();
}

namespace {

ResultsMeta study_meta(const StudyConfig& cfg, std::uint64_t rows, const std::string& overrides) {
  ResultsMeta meta;
  meta.config_text = cfg.source_text;
  meta.config_resolved = resolved_config_toml(cfg);  // with the overrides applied
  meta.overrides = overrides;
  for (const std::string& w : study_warnings(cfg)) meta.warnings += w + "\n";
  meta.seed = cfg.seed;
  meta.n_samples = rows;
  meta.engine_version = BASIN_VERSION;
  meta.gyrostat = cfg.gyrostat;
  meta.sweep = cfg.sweep.has_value();
  meta.target = sampled_target(cfg);
  meta.perturbation_fields = perturbation_fields(cfg);
  if (cfg.integrator.method == Method::auto_)  // the stepper auto chose (run/steppers.hpp)
    meta.method_resolved = method_name(resolved_method(nominal_input(cfg)));
  return meta;
}

// Writes `tables` and the journal's rows into the output's temporary, commits it, then removes
// the journal. Returns false when a signal stopped the write (the journal is kept).
bool write_via_temporary(const ResultsMeta& meta, const ResultsJournal& journal,
                         const std::vector<Table>& tables, OutputFile& output,
                         const std::atomic<bool>* stop) {
  try {
    write_results_file(output.reserve(), meta, journal, tables, /*exclusive=*/true, stop);
    output.commit();
  } catch (const Interrupted&) {
    output.discard();
    return false;
  }
  fs::remove(journal.path());
  return true;
}

}  // namespace

OutputRules results_output_rules(const StudyConfig& cfg, bool overwrite, bool default_output,
                                 const std::atomic<bool>* stop) {
  OutputRules r;
  r.what = "results file";
  r.overwrite = overwrite;
  r.create_parent = default_output;  // results/ of results/<name>.h5
  r.inputs = {cfg.source_path};
  r.beside = {".partial"};
  r.stop = stop;
  return r;
}

bool write_study_results(const StudyConfig& cfg, const ResultsJournal& journal, OutputFile& output,
                         bool quiet, const std::atomic<bool>* stop, const std::string& overrides) {
  // Complete: derive the tables from the journal, write the HDF5 file beside the output and
  // rename it into place, so that the output name only ever holds a complete file.
  const std::uint64_t rows_total = cfg.samples * sweep_count(cfg);
  std::vector<Table> tables;
  try {
    tables = build_tables(cfg, journal, quiet, stop);
  } catch (const TablesInterrupted&) {
    return false;  // every row is journaled; a resume only builds the tables and writes the file
  }
  if (journal.rows() != rows_total)
    throw std::runtime_error(fmt::format("{}: holds {} rows, the study has {}; not writing {}",
                                         journal.path(), journal.rows(), rows_total,
                                         output.path()));
  return write_via_temporary(study_meta(cfg, rows_total, overrides), journal, tables, output, stop);
}

RunnerReport run_study(const StudyConfig& cfg, const RunnerOptions& opt) {
  return run_study(cfg, opt, run_pipeline);
}

RunnerReport run_study(const StudyConfig& cfg_in, const RunnerOptions& opt,
                       const RowExecutor& execute) {
  const auto t0 = std::chrono::steady_clock::now();
  StudyConfig cfg = cfg_in;
  if (opt.samples) cfg.samples = *opt.samples;
  const std::string overrides = samples_override(cfg_in.samples, cfg.samples);
  const std::uint64_t samples = cfg.samples;
  const std::size_t n_sweep = sweep_count(cfg);
  const RowPlan plan =
      opt.shard ? RowPlan::shard(*opt.shard, samples, n_sweep) : RowPlan::whole(samples, n_sweep);
  const std::uint64_t rows_total = plan.size();

  RunnerReport rep;
  rep.output = !opt.output.empty() ? opt.output
               : opt.shard         ? default_part_path(cfg, *opt.shard)
                                   : default_output_path(cfg);
  rep.partial = rep.output + ".partial";
  rep.rows_total = rows_total;
  // --resume may find the output complete: then it must be this study's (below).
  OutputFile output = OutputFile::claim(
      rep.output,
      results_output_rules(cfg, opt.overwrite || opt.resume, opt.output.empty(), opt.stop));
  if (!opt.overwrite && fs::exists(fs::symlink_status(rep.output))) {
    if (opt.resume && is_complete_output_of(rep.output, cfg, opt, rows_total, overrides)) {
      rep.rows_done = rows_total;
      rep.already_complete = true;
      rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return rep;
    }
    throw ConfigError(fmt::format(
        "{}: output file exists{}; pass --overwrite to replace it, or -o to write elsewhere",
        rep.output,
        opt.resume ? " and is not a complete results file of this study (config, seed, "
                     "--samples, --shard and basin version), so there is nothing to resume"
                   : ""));
  }

  ResultsJournal journal = open_journal(cfg, opt, rep.partial, plan);
  const std::uint64_t first_row = journal.rows();

  // One configuration without the sweep's values; each task specialises it to its sweep row
  // (config_for_sweep(base, sweep, s)), so memory does not grow with the number of values.
  const StudyConfig base = sweep_base(cfg);
  const int threads =
      opt.threads > 0 ? opt.threads : static_cast<int>(oneapi::tbb::info::default_concurrency());
  oneapi::tbb::global_control gc(oneapi::tbb::global_control::max_allowed_parallelism,
                                 static_cast<std::size_t>(threads));

  Progress progress(opt.shard ? cfg.name + " " + to_string(*opt.shard) : cfg.name, rows_total,
                    first_row, !opt.quiet);
  const bool halted = execute(RunContext{cfg, base, plan, journal, progress, opt, threads});
  progress.finish(journal.rows());

  rep.rows_done = journal.rows();
  rep.rows_run_now = rep.rows_done - first_row;
  const auto done = [&](bool interrupted) {
    rep.interrupted = interrupted;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return rep;
  };
  if (rep.rows_done < rows_total || halted || (opt.stop && opt.stop->load())) return done(true);

  if (opt.shard) {
    // A part file: this shard's rows and where they belong, no tables; `basin merge` builds
    // those from all the parts (docs/CLUSTER.md).
    if (journal.rows() != rows_total)
      throw std::runtime_error(fmt::format("{}: holds {} rows, the shard has {}; not writing {}",
                                           rep.partial, journal.rows(), rows_total, rep.output));
    ResultsMeta meta = study_meta(cfg, rows_total, overrides);
    for (const RowRange& b : plan.blocks()) meta.part_blocks.emplace_back(b.begin, b.end);
    const bool written =
        write_via_temporary(meta, journal, {part_table(cfg, *opt.shard, plan)}, output, opt.stop);
    return done(!written);
  }
  if (!write_study_results(cfg, journal, output, opt.quiet, opt.stop, overrides)) return done(true);
  return done(false);
}

}  // namespace basin
