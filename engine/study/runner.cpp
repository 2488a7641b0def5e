#include "study/runner.hpp"

#include <fmt/core.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_pipeline.h>
#include <oneapi/tbb/task_group.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <optional>
#include <system_error>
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

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  return !a.empty() && !b.empty() && fs::equivalent(a, b, ec) && !ec;
}

// Refuses, before any work, outputs that can only fail or destroy something: a directory, the
// study's own config, a path whose journal or temporary would be the config.
void check_output_path(const StudyConfig& cfg, const std::string& output) {
  std::error_code ec;
  if (output.empty() || output.back() == '/' || fs::is_directory(output, ec))
    throw ConfigError(
        fmt::format("{}: the output is a directory; give a file name such as {}/{}.h5 with -o",
                    output, output.empty() ? std::string(".") : output, cfg.name));
  for (const char* suffix : {"", ".partial", ".tmp", ".lock"}) {
    if (same_file(output + suffix, cfg.source_path))
      throw ConfigError(
          fmt::format("{}: this is the study config itself; write the results elsewhere with -o",
                      output + suffix));
  }
  for (const char* suffix : {".partial", ".tmp", ".lock"}) {
    if (fs::is_directory(output + suffix, ec))
      throw ConfigError(fmt::format("{}: is a directory; basin needs this name for its {} file",
                                    output + suffix, suffix + 1));
  }
}

// Removes a temporary left by a run that was killed while writing (the caller holds the
// output's lock, so no live process owns it). unlink(2) removes a symbolic link itself, never
// its target; the file is then created with O_EXCL (write_results_file), so a link planted
// after this cannot be followed either.
void remove_stale_temporary(const std::string& tmp) {
  struct stat st {};
  if (::lstat(tmp.c_str(), &st) != 0) return;
  if (S_ISDIR(st.st_mode))
    throw ConfigError(
        fmt::format("{}: is a directory; basin needs this name for its temporary "
                    "file",
                    tmp));
  if (::unlink(tmp.c_str()) != 0)
    throw std::runtime_error(
        fmt::format("{}: cannot remove the stale temporary file: {}", tmp, std::strerror(errno)));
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
                            const std::string& partial, std::uint64_t rows_total) {
  JournalHeader want;
  want.config_text = cfg.source_text + shard_line(opt, cfg);
  want.seed = cfg.seed;
  want.rows_total = rows_total;
  want.engine_version = BASIN_VERSION;
  if (fs::exists(partial)) {
    if (opt.resume) {
      JournalHeader have;
      ResultsJournal j = ResultsJournal::open_existing(partial, have);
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
  if (!partial.empty() && fs::path(partial).has_parent_path())
    fs::create_directories(fs::path(partial).parent_path());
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

// Writes `tables` and the journal's rows at output via output.tmp, then removes the journal.
void write_via_temporary(const ResultsMeta& meta, const ResultsJournal& journal,
                         const std::vector<Table>& tables, const std::string& output) {
  const std::string tmp = output + ".tmp";
  remove_stale_temporary(tmp);
  write_results_file(tmp, meta, journal, tables, /*exclusive=*/true);
  fs::rename(tmp, output);
  fs::remove(journal.path());
}

// The same on this process's threads (the TBB arena the runner set up): the tables are built on
// one while the file's /samples are written, and the chunks of /samples are compressed on all.
// The study's last serial part, which set how far a study scaled on two threads
// (docs/PERFORMANCE.md). Returns false, writing nothing, when the stop flag interrupts the
// tables.
bool write_via_temporary_parallel(const StudyConfig& cfg, const ResultsMeta& meta,
                                  const ResultsJournal& journal, const std::string& output,
                                  bool quiet, const std::atomic<bool>* stop) {
  std::vector<Table> tables;
  bool interrupted = false;
  std::exception_ptr failed;
  oneapi::tbb::task_group building;
  building.run([&] {
    try {
      tables = build_tables(cfg, journal, quiet, stop);
    } catch (const TablesInterrupted&) {
      interrupted = true;
    } catch (...) {
      failed = std::current_exception();
    }
  });
  const ParallelFor parallel = [](std::size_t n, const std::function<void(std::size_t)>& job) {
    oneapi::tbb::parallel_for(std::size_t{0}, n, job);
  };
  const auto built = [&]() -> std::vector<Table> {
    building.wait();
    if (failed) std::rethrow_exception(failed);
    if (interrupted) throw std::runtime_error("interrupted while building the tables");
    return std::move(tables);
  };
  const std::string tmp = output + ".tmp";
  try {
    remove_stale_temporary(tmp);
    write_results_file(tmp, meta, journal, built, /*exclusive=*/true, &parallel);
  } catch (...) {
    building.wait();
    if (interrupted) return false;  // every row is journaled; a resume writes the file
    throw;
  }
  fs::rename(tmp, output);
  fs::remove(journal.path());
  return true;
}

}  // namespace

OutputLock claim_output(const StudyConfig& cfg, const std::string& output, bool overwrite) {
  check_output_path(cfg, output);
  if (fs::path(output).has_parent_path()) fs::create_directories(fs::path(output).parent_path());
  // One writer per output, from here to the end (docs/MODEL.md#failure-behaviour).
  OutputLock lock;
  try {
    lock = OutputLock::acquire(output + ".lock");
  } catch (const LockedError& e) {
    throw ConfigError(e.what());
  }
  if (fs::exists(output) && !overwrite)
    throw ConfigError(fmt::format(
        "{}: output file exists; pass --overwrite to replace it, or -o to write elsewhere",
        output));
  return lock;
}

bool write_study_results(const StudyConfig& cfg, const ResultsJournal& journal,
                         const std::string& output, bool quiet, const std::atomic<bool>* stop,
                         const std::string& overrides) {
  // Complete: derive the tables from the journal, write the HDF5 file beside the output and
  // rename it into place, so that the output name only ever holds a complete file.
  const std::uint64_t rows_total = cfg.samples * sweep_count(cfg);
  if (oneapi::tbb::global_control::active_value(
          oneapi::tbb::global_control::max_allowed_parallelism) > 1) {
    if (journal.rows() != rows_total)
      throw std::runtime_error(fmt::format("{}: holds {} rows, the study has {}; not writing {}",
                                           journal.path(), journal.rows(), rows_total, output));
    return write_via_temporary_parallel(cfg, study_meta(cfg, rows_total, overrides), journal,
                                        output, quiet, stop);
  }
  std::vector<Table> tables;
  try {
    tables = build_tables(cfg, journal, quiet, stop);
  } catch (const TablesInterrupted&) {
    return false;  // every row is journaled; a resume only builds the tables and writes the file
  }
  if (journal.rows() != rows_total)
    throw std::runtime_error(fmt::format("{}: holds {} rows, the study has {}; not writing {}",
                                         journal.path(), journal.rows(), rows_total, output));
  write_via_temporary(study_meta(cfg, rows_total, overrides), journal, tables, output);
  return true;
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
  const OutputLock lock = claim_output(cfg, rep.output, opt.overwrite);

  ResultsJournal journal = open_journal(cfg, opt, rep.partial, rows_total);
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
    write_via_temporary(study_meta(cfg, rows_total, overrides), journal,
                        {part_table(cfg, *opt.shard, plan)}, rep.output);
    return done(false);
  }
  if (!write_study_results(cfg, journal, rep.output, opt.quiet, opt.stop, overrides))
    return done(true);
  return done(false);
}

}  // namespace basin
