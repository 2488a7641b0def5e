// A study is a map of run_sample over its rows, on a TBB pool, streaming records in row order
// to a crash-safe journal (the `.partial` file), then written as HDF5 (docs/RESULTS.md). The
// engine's parallel code lives in the study layer: here, the MPI runner (mpi_runner.hpp) and
// falsify's parallel census and Monte Carlo (falsify.cpp) (docs/ARCHITECTURE.md).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "io/output_file.hpp"
#include "model/config.hpp"
#include "model/record.hpp"
#include "run/run.hpp"
#include "study/plan.hpp"
#include "study/shard.hpp"
#include "study/stopping.hpp"

namespace basin {

// Rows per task of the runner when RunnerOptions::chunk is 0: enough runs to keep the SIMD lanes
// of one task full (run/lanes.hpp) and few enough to balance two or more threads.
inline constexpr std::size_t kDefaultChunk = 64;

struct RunnerOptions {
  std::string output;                    // "" → results/<name>.h5
  int threads = 0;                       // 0 → all cores
  std::optional<std::uint64_t> samples;  // overrides [study] samples
  bool resume = false;
  bool overwrite = false;
  bool quiet = false;     // no progress on stderr
  std::size_t chunk = 0;  // rows per task; 0 → kDefaultChunk (at most 4 tasks per thread in flight)
  // Set from a signal handler (SIGINT/SIGTERM): no new rows start, in-flight rows finish and
  // are journaled, and the partial file stays resumable.
  std::atomic<bool>* stop = nullptr;
  // Run only this shard of the rows and write a part file for `basin merge` (docs/CLUSTER.md).
  std::optional<ShardSpec> shard;
  // Stop at the first block boundary where the rule holds (study/stopping.hpp): the results
  // file then holds the rows run, and the journal stays for a --resume under another rule.
  std::optional<StoppingRule> until;
};

struct RunnerReport {
  std::string output;   // final results file (empty when interrupted)
  std::string partial;  // journal path
  std::uint64_t rows_total = 0;
  std::uint64_t rows_done = 0;
  std::uint64_t rows_run_now = 0;  // rows this invocation integrated
  double seconds = 0.0;
  bool interrupted = false;
  // --resume found the output complete, of the same study: nothing was run or written.
  bool already_complete = false;
  // With --until: whether the rule held (the study stopped at rows_done < rows_total, or at
  // its end), and the monitor's last state for people (StoppingMonitor::state_text).
  bool until_met = false;
  std::string until_state;
};

// Row r of a study is sample r % samples of sweep row r / samples.
inline std::size_t sweep_of_row(std::uint64_t row, std::uint64_t samples) {
  return static_cast<std::size_t>(row / samples);
}
inline std::uint64_t index_of_row(std::uint64_t row, std::uint64_t samples) {
  return row % samples;
}

// The plan of the study that `opt` asks for (its output, --samples and --shard).
StudyPlan plan_study(const StudyConfig& cfg, const RunnerOptions& opt);

// Runs (or resumes) the study of `plan` (plan_study(cfg, opt)). Throws ConfigError for user
// errors discovered before any work (existing output without --overwrite, mismatching journal
// on --resume) and std::runtime_error for I/O errors.
RunnerReport run_study(const StudyPlan& plan, const RunnerOptions& opt);
// The same, planning the study first.
RunnerReport run_study(const StudyConfig& cfg, const RunnerOptions& opt);

// ---- Building blocks shared by run_study, the MPI runner and `basin merge` -----------------

// The records of a range of rows, up to the first interrupted run.
struct Batch {
  std::vector<RunRecord> records;  // the rows of the range up to the first interrupted one
  bool interrupted = false;        // a run of the range was stopped: the rows after it are missing
};

// The per-range work of every runner: global rows [rows.begin, rows.end) of the study, each
// the same record as run_sample's on the configuration of its sweep row
// (StudyPlan::row_config). Serial; callers run ranges in parallel.
// With `observe`, each run is integrated alone (integrate_run: the same result as in the lanes)
// with the observer it makes of the run's input: how the kept trajectories are re-run.
using ObserverFactory = std::function<StepObserver(const RunInput&)>;
Batch run_range(const StudyPlan& plan, RowRange rows, const std::atomic<bool>* stop,
                const ObserverFactory* observe = nullptr);

class ResultsJournal;
class Progress;

// What a runner's executor is given: the journal holds plan rows [0, journal.rows()); the
// executor runs the rest and appends them strictly in plan order, calling
// progress.update(rows finished) as it goes. `threads` is the TBB pool's size (set).
struct RunContext {
  const StudyPlan& plan;  // plan.rows: the rows to run, in journal order
  ResultsJournal& journal;
  Progress& progress;
  const RunnerOptions& opt;
  int threads;
  // With --until: the executor appends in pieces that end at block boundaries and stops once
  // the monitor's rule holds there (append_monitored). Only the single-process executor has one.
  StoppingMonitor* monitor = nullptr;
};

// Appends `n` records to the journal in pieces that end at the monitor's block boundaries
// (multiples of kStoppingBlock of the journal's rows), feeding each to the monitor and asking
// after each whole block; returns true, having appended nothing more, once the rule holds.
bool append_monitored(ResultsJournal& journal, StoppingMonitor& monitor, const RunRecord* recs,
                      std::size_t n);
// Returns true when it halted on an interrupted run (nothing after it is appended).
using RowExecutor = std::function<bool(const RunContext&)>;

// run_study with another executor (the MPI coordinator): the same output checks, lock,
// journal and resume rules, tables and results file.
RunnerReport run_study(const StudyPlan& plan, const RunnerOptions& opt, const RowExecutor& execute);

// The rules of a study's results file (io/output_file.hpp): the config is an input, the
// journal `<output>.partial` is written beside it, and a default output (results/<name>.h5)
// may create its directory. OutputFile::claim with them refuses, before any work, what can
// only fail or destroy something and takes the lock `<output>.lock`, which the caller keeps
// until the output is written.
OutputRules results_output_rules(const StudyPlan& plan, bool overwrite,
                                 const std::atomic<bool>* stop);

// Writes the results file of a complete journal of the whole study: tables by build_tables,
// the HDF5 file (root attributes from plan.meta) into the temporary of `output` (claimed,
// above), committed into place, then the journal file is removed. Returns false (nothing
// written, the journal kept) when `stop` interrupted the tables or the write.
// With `keep_journal` (a study stopped by --until) the journal stays for a later --resume.
bool write_study_results(const StudyPlan& plan, const ResultsJournal& journal, OutputFile& output,
                         bool quiet, const std::atomic<bool>* stop, bool keep_journal = false);

}  // namespace basin
