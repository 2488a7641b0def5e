#include "study/runner.hpp"

#include <fmt/core.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_pipeline.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <system_error>
#include <vector>

#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "study/progress.hpp"
#include "study/sample.hpp"
#include "study/tables.hpp"

namespace basin {

namespace fs = std::filesystem;

std::string default_output_path(const StudyConfig& cfg) {
  return "results/" + cfg.name + ".h5";
}

namespace {

struct RowRange {
  std::uint64_t begin = 0, end = 0;
};
struct Batch {
  std::vector<RunRecord> records;  // the rows of the range up to the first interrupted one
  bool interrupted = false;        // a run of the range was stopped: the rows after it are missing
};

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

// Opens the journal to append to, applying the rules of docs/MODEL.md#failure-behaviour: never
// overwrite without --overwrite, resume only a journal of the same study.
ResultsJournal open_journal(const StudyConfig& cfg, const RunnerOptions& opt,
                            const std::string& partial, std::uint64_t rows_total) {
  JournalHeader want;
  want.config_text = cfg.source_text;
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
      if (have.config_text != want.config_text || have.seed != want.seed)
        throw ConfigError(fmt::format(
            "{}: this unfinished run was started from a different config or seed than {}; "
            "resume it with the original config, or pass --overwrite to start over",
            partial, cfg.source_path));
      if (have.rows_total != rows_total) {
        // Rows are sweep-major, so only a study without a sweep can grow in place.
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

RunnerReport run_study(const StudyConfig& cfg_in, const RunnerOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  StudyConfig cfg = cfg_in;
  if (opt.samples) cfg.samples = *opt.samples;
  const std::uint64_t samples = cfg.samples;
  const std::size_t n_sweep = sweep_count(cfg);
  const std::uint64_t rows_total = samples * n_sweep;

  RunnerReport rep;
  rep.output = opt.output.empty() ? default_output_path(cfg) : opt.output;
  rep.partial = rep.output + ".partial";
  rep.rows_total = rows_total;
  check_output_path(cfg, rep.output);
  if (fs::path(rep.output).has_parent_path())
    fs::create_directories(fs::path(rep.output).parent_path());
  // One writer per output, from here to the end (docs/MODEL.md#failure-behaviour).
  OutputLock lock;
  try {
    lock = OutputLock::acquire(rep.output + ".lock");
  } catch (const LockedError& e) {
    throw ConfigError(e.what());
  }
  if (fs::exists(rep.output) && !opt.overwrite)
    throw ConfigError(fmt::format(
        "{}: output file exists; pass --overwrite to replace it, or -o to write elsewhere",
        rep.output));

  ResultsJournal journal = open_journal(cfg, opt, rep.partial, rows_total);
  const std::uint64_t first_row = journal.rows();

  // One configuration without the sweep's values; each task specialises it to its sweep row
  // (config_for_sweep(base, sweep, s)), so memory does not grow with the number of values.
  const StudyConfig base = sweep_base(cfg);
  const int threads =
      opt.threads > 0 ? opt.threads : static_cast<int>(oneapi::tbb::info::default_concurrency());
  oneapi::tbb::global_control gc(oneapi::tbb::global_control::max_allowed_parallelism,
                                 static_cast<std::size_t>(threads));
  const std::uint64_t chunk = opt.chunk ? opt.chunk : 8;

  Progress progress(cfg.name, rows_total, first_row, !opt.quiet);
  std::uint64_t next = first_row;
  bool halted = false;  // written by the serial journal stage only
  // Three stages: hand out row ranges in order; run them on any thread; append the finished
  // ranges to the journal strictly in row order. The token count bounds the rows in flight,
  // so memory stays flat however many samples the study has.
  oneapi::tbb::parallel_pipeline(
      static_cast<std::size_t>(4 * threads),
      oneapi::tbb::make_filter<void, RowRange>(
          oneapi::tbb::filter_mode::serial_in_order,
          [&](oneapi::tbb::flow_control& fc) -> RowRange {
            if (next >= rows_total || (opt.stop && opt.stop->load())) {
              fc.stop();
              return {};
            }
            const RowRange r{next, std::min(next + chunk, rows_total)};
            next = r.end;
            return r;
          }) &
          oneapi::tbb::make_filter<RowRange, Batch>(
              oneapi::tbb::filter_mode::parallel,
              [&](RowRange r) {
                Batch b;
                b.records.reserve(r.end - r.begin);
                std::optional<StudyConfig> row_cfg;
                std::size_t row_s = 0;
                for (std::uint64_t row = r.begin; row < r.end; ++row) {
                  const std::size_t s = sweep_of_row(row, samples);
                  if (!row_cfg || s != row_s) {
                    row_cfg = config_for_sweep(base, cfg.sweep, s);
                    row_s = s;
                  }
                  bool interrupted = false;
                  b.records.push_back(run_sample(*row_cfg, s, index_of_row(row, samples), nullptr,
                                                 opt.stop, &interrupted));
                  if (interrupted) {
                    b.records.pop_back();
                    b.interrupted = true;
                    break;
                  }
                }
                return b;
              }) &
          oneapi::tbb::make_filter<Batch, void>(
              oneapi::tbb::filter_mode::serial_in_order, [&](const Batch& b) {
                // The journal is contiguous in row order: after a range with an interrupted
                // run, nothing more is appended (those rows run again on resume).
                if (halted) return;
                journal.append(b.records.data(), b.records.size());
                if (b.interrupted) halted = true;
                progress.update(journal.rows());
              }));
  progress.finish(journal.rows());

  rep.rows_done = journal.rows();
  rep.rows_run_now = rep.rows_done - first_row;
  if (rep.rows_done < rows_total || halted || (opt.stop && opt.stop->load())) {
    rep.interrupted = true;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return rep;
  }

  // Complete: derive the tables from the journal, write the HDF5 file beside the output and
  // rename it into place, so that the output name only ever holds a complete file.
  ResultsMeta meta;
  meta.config_text = cfg.source_text;
  meta.seed = cfg.seed;
  meta.n_samples = rows_total;
  meta.engine_version = BASIN_VERSION;
  meta.gyrostat = cfg.gyrostat;
  meta.sweep = cfg.sweep.has_value();
  meta.perturbation_fields = perturbation_fields(cfg);
  if (cfg.integrator.method == Method::auto_)  // the stepper auto chose (run/steppers.hpp)
    meta.method_resolved = method_name(resolved_method(nominal_input(cfg)));
  std::vector<Table> tables;
  try {
    tables = build_tables(cfg, journal, opt.quiet, opt.stop);
  } catch (const TablesInterrupted&) {
    // Every row is journaled; a resume only builds the tables and writes the file.
    rep.interrupted = true;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return rep;
  }
  if (journal.rows() != rows_total)
    throw std::runtime_error(fmt::format("{}: holds {} rows, the study has {}; not writing {}",
                                         rep.partial, journal.rows(), rows_total, rep.output));
  const std::string tmp = rep.output + ".tmp";
  remove_stale_temporary(tmp);
  write_results_file(tmp, meta, journal, tables, /*exclusive=*/true);
  fs::rename(tmp, rep.output);
  fs::remove(rep.partial);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace basin
