#include "study/runner.hpp"

#include <fmt/core.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_pipeline.h>
#include <oneapi/tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <functional>
#include <optional>
#include <vector>

#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "run/lanes.hpp"
#include "stats/stats.hpp"
#include "study/kept_trajectories.hpp"
#include "study/progress.hpp"
#include "study/sample.hpp"
#include "study/tables.hpp"

namespace basin {

namespace fs = std::filesystem;

namespace {

// Journal notices go to stderr even with --quiet: they report damage the user must know of.
void tell(const std::string& partial, const std::string& what) {
  fmt::print(stderr, "basin: warning: {}: {}\n", partial, what);
}

// Whether `output` is the complete results file (or part file, with --shard) this invocation
// would write: the same config text, seed, rows, --samples, shard and basin version. A
// resubmitted job array (docs/CLUSTER.md) then finds its finished tasks done.
bool is_complete_output_of(const StudyPlan& plan) {
  const StudyConfig& cfg = plan.config;
  try {
    const ResultsReader r(plan.output);
    if (!r.complete() || r.attr_string("/", "config") != cfg.source_text ||
        r.attr_int("/", "seed") != static_cast<std::int64_t>(cfg.seed) ||
        r.n_rows() != plan.rows.size() || r.attr_string("/", "engine_version") != BASIN_VERSION ||
        r.exists("/part") != plan.shard.has_value())
      return false;
    if (cfg.cases && (!r.has_attr("/", "cases_sha256") ||
                      r.attr_string("/", "cases_sha256") != cfg.cases->sha256))
      return false;
    if (!plan.shard) return r.attr_string("/", "overrides") == plan.overrides;
    return r.attr_int("/part", "shard_k") == static_cast<std::int64_t>(plan.shard->k) &&
           r.attr_int("/part", "shard_n") == static_cast<std::int64_t>(plan.shard->n) &&
           r.attr_int("/part", "samples_per_sweep") == static_cast<std::int64_t>(cfg.samples);
  } catch (const std::exception&) {
    return false;  // not a readable results file: not this study's
  }
}

// The config text a journal is identified by: the study's own, and for a shard a last comment
// line naming the shard and the samples per sweep value, so that the journal of one shard is
// never resumed as another's (docs/CLUSTER.md).
std::string shard_line(const StudyPlan& plan) {
  if (!plan.shard) return "";
  return fmt::format("\n# basin: shard {} of {} samples per sweep value\n", to_string(*plan.shard),
                     plan.samples());
}

// For a study with a case table, a comment line with the table's content hash: a journal is
// never resumed with a changed table (docs/MODEL.md#failure-behaviour).
std::string cases_line(const StudyConfig& cfg) {
  if (!cfg.cases) return "";
  return fmt::format("\n# basin: cases sha256 {}\n", cfg.cases->sha256);
}

// The hash a journal's cases line names, or "" for none.
std::string journal_cases_hash(const std::string& config_text) {
  const std::string tag = "\n# basin: cases sha256 ";
  const auto at = config_text.find(tag);
  if (at == std::string::npos) return "";
  return config_text.substr(at + tag.size(), 64);
}

// Refuses to resume a journal of the same study file started with another case table.
void check_journal_cases(const std::string& partial, const JournalHeader& have,
                         const StudyConfig& cfg) {
  const std::string had = journal_cases_hash(have.config_text);
  const std::string now = cfg.cases ? cfg.cases->sha256 : std::string();
  if (had == now || have.config_text.compare(0, cfg.source_text.size(), cfg.source_text) != 0)
    return;
  throw ConfigError(fmt::format(
      "{}: this unfinished run was started with {}, but the case table {} now has {}; the table "
      "has changed, so its rows are not the journal's: restore the table, or pass --overwrite to "
      "start over",
      partial, had.empty() ? "no case table" : "a case table of sha256 " + had,
      cfg.cases ? cfg.cases->path : cfg.cases_file, now.empty() ? "none" : "sha256 " + now));
}

// "shard 1/2 of 1000 samples per sweep value" from a shard line, or "the whole study".
std::string describe_run(const std::string& line) {
  const std::string tag = "# basin: shard";
  const auto at = line.find(tag);
  if (at == std::string::npos) return "the whole study";
  std::string d = line.substr(at + tag.size() - 5);
  while (!d.empty() && d.back() == '\n') d.pop_back();
  return d;
}

// Opens the journal to append to, applying the rules of docs/MODEL.md#failure-behaviour: never
// overwrite without --overwrite, resume only a journal of the same study.
ResultsJournal open_journal(const StudyPlan& p, const RunnerOptions& opt) {
  const StudyConfig& cfg = p.config;
  const RowPlan& plan = p.rows;
  const std::string& partial = p.partial;
  const std::uint64_t rows_total = plan.size();
  JournalHeader want;
  want.config_text = cfg.source_text + cases_line(cfg) + shard_line(p);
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
      check_journal_cases(partial, have, cfg);
      if (have.seed == want.seed && have.config_text != want.config_text &&
          have.config_text.compare(0, cfg.source_text.size(), cfg.source_text) == 0 &&
          (p.shard || have.config_text.size() > cfg.source_text.size()))
        throw ConfigError(fmt::format(
            "{}: this unfinished run was started as {}, this invocation is {}; resume it with "
            "the same --shard and --samples, or pass --overwrite to start over",
            partial,
            describe_run(have.config_text.substr(cfg.source_text.size() + cases_line(cfg).size())),
            describe_run(shard_line(p))));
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

// The rules a stopped study's results file records (docs/RESULTS.md#root-attributes) when `output`
// is that file, of this study, with its journal beside it: what a --resume continues. Else none.
std::optional<std::string> stopped_rules_of(const StudyPlan& plan) {
  if (!fs::exists(plan.partial)) return std::nullopt;
  try {
    const ResultsReader r(plan.output);
    if (!r.complete() || !r.has_attr("/", "stopping_rules") ||
        r.attr_string("/", "config") != plan.config.source_text ||
        r.attr_int("/", "seed") != static_cast<std::int64_t>(plan.config.seed) ||
        r.attr_string("/", "engine_version") != BASIN_VERSION)
      return std::nullopt;
    return r.attr_string("/", "stopping_rules");
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// The `overrides` a run under `until` writes: the plan's and the rule.
std::string until_overrides(const StudyPlan& plan, const std::optional<StoppingRule>& until) {
  if (!until) return plan.overrides;
  const std::string rule = fmt::format("--until \"{}\"", until->text);
  return plan.overrides.empty() ? rule : plan.overrides + " " + rule;
}

}  // namespace

bool append_monitored(ResultsJournal& journal, StoppingMonitor& monitor, const RunRecord* recs,
                      std::size_t n) {
  std::size_t i = 0;
  while (i < n) {
    const std::uint64_t to_boundary = kStoppingBlock - journal.rows() % kStoppingBlock;
    const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(n - i, to_boundary));
    journal.append(recs + i, take);
    for (std::size_t k = 0; k < take; ++k) monitor.add(recs[i + k]);
    i += take;
    if (journal.rows() % kStoppingBlock == 0 && monitor.met()) return true;
  }
  return false;
}

Batch run_range(const StudyPlan& plan, RowRange rows, const std::atomic<bool>* stop,
                const ObserverFactory* observe) {
  const std::uint64_t samples = plan.samples();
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
      row_cfg = plan.row_config(s);
      row_s = s;
    }
    RunRecord& rec = b.records[i];
    rec.sweep_index = static_cast<std::int32_t>(s);
    inputs[i] = draw_sample(*row_cfg, index_of_row(row, samples), &rec);
    inputs[i].stop = stop;
  }
  std::vector<RunResult> results(n);
  if (observe != nullptr) {
    for (std::size_t i = 0; i < n; ++i)
      results[i] = integrate_run(inputs[i], (*observe)(inputs[i]));
  } else {
    integrate_runs(inputs, results);
  }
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
  const std::uint64_t rows_total = c.plan.rows.size();
  std::uint64_t next = c.journal.rows();
  bool halted = false;               // written by the serial journal stage only
  std::atomic<bool> decided{false};  // the monitor's rule held: the input stage stops too
  // Three stages: hand out row ranges in order; run them on any thread; append the finished
  // ranges to the journal strictly in row order. The token count bounds the rows in flight,
  // so memory stays flat however many samples the study has.
  oneapi::tbb::parallel_pipeline(
      static_cast<std::size_t>(4 * c.threads),
      oneapi::tbb::make_filter<void, RowRange>(
          oneapi::tbb::filter_mode::serial_in_order,
          [&](oneapi::tbb::flow_control& fc) -> RowRange {
            if (next >= rows_total || decided.load() || (opt.stop && opt.stop->load())) {
              fc.stop();
              return {};
            }
            const RowRange r = c.plan.rows.global(next, chunk);  // global rows
            next += r.size();
            return r;
          }) &
          oneapi::tbb::make_filter<RowRange, Batch>(
              oneapi::tbb::filter_mode::parallel,
              [&](RowRange r) { return run_range(c.plan, r, opt.stop); }) &
          oneapi::tbb::make_filter<Batch, void>(
              oneapi::tbb::filter_mode::serial_in_order, [&](const Batch& b) {
                // The journal is contiguous in row order: after a range with an interrupted
                // run, nothing more is appended (those rows run again on resume).
                if (halted || decided.load()) return;
                if (c.monitor == nullptr)
                  c.journal.append(b.records.data(), b.records.size());
                else if (append_monitored(c.journal, *c.monitor, b.records.data(),
                                          b.records.size()))
                  decided = true;  // the rows after the boundary are dropped
                if (b.interrupted && !decided.load()) halted = true;
                c.progress.update(c.journal.rows());
              }));
  return halted;
}

// The /trajectories tables of the plan's study ([output] trajectories;
// study/kept_trajectories.hpp): the rows its selection picks from the journal, each re-run by
// run_range with a trajectory observer, on any thread into its own slot (the same tables on 1 and N
// threads). Throws TablesInterrupted when `stop` interrupts a run.
std::vector<Table> kept_trajectory_tables(const StudyPlan& plan, const ResultsJournal& journal,
                                          const std::atomic<bool>* stop) {
  const std::optional<TrajectoryKeep>& keep = plan.config.trajectories;
  if (!keep) return {};
  const KeptRows kept = select_kept_rows(*keep, journal);
  std::vector<RunRecord> recs(kept.rows.size());
  for (std::size_t i = 0; i < recs.size(); ++i) journal.read(kept.rows[i], 1, &recs[i]);
  std::vector<Table> tables(1 + recs.size());
  tables[0] = kept_head_table(*keep, kept);
  oneapi::tbb::parallel_for(std::size_t{0}, recs.size(), [&](std::size_t i) {
    PointKeeper keeper(!keep->dt);
    std::optional<RunInput> input;
    const ObserverFactory observe = [&](const RunInput& in) {
      input = in;
      return trajectory_observer(in, [&keeper](const TrajectoryPoint& p) { keeper.add(p); });
    };
    const Batch b = run_range(plan, plan.rows.global(kept.rows[i], 1), stop, &observe);
    if (b.interrupted || b.records.size() != 1) throw TablesInterrupted{};
    std::vector<TrajectoryPoint> pts = keeper.finish();
    if (keep->dt) pts = resample_uniform(*input, pts, *keep->dt, kMaxKeptPoints);
    tables[1 + i] = kept_series_table(kept.rows[i], recs[i], b.records[0], pts, keeper.stride(),
                                      *keep, plan.config.gyrostat);
  });
  return tables;
}

// build_tables and the kept trajectories.
std::vector<Table> study_tables(const StudyPlan& plan, const ResultsJournal& journal, bool quiet,
                                const std::atomic<bool>* stop) {
  std::vector<Table> tables = build_tables(plan, journal, quiet, stop);
  for (Table& t : kept_trajectory_tables(plan, journal, stop)) tables.push_back(std::move(t));
  return tables;
}

// Writes the journal's rows and the tables `tables_of` gives (called once, after /samples)
// into the output's temporary, commits it, then removes the journal; with `parallel`, the
// chunks of /samples are compressed through it. Returns false when a signal stopped the write
// (the journal is kept: a resume writes the file).
bool write_via_temporary(const ResultsMeta& meta, const ResultsJournal& journal,
                         const std::function<std::vector<Table>()>& tables_of, OutputFile& output,
                         const std::atomic<bool>* stop, const ParallelFor* parallel = nullptr,
                         bool keep_journal = false) {
  try {
    write_results_file(output.reserve(), meta, journal, tables_of, /*exclusive=*/true, stop,
                       parallel);
    output.commit();
  } catch (const Interrupted&) {
    output.discard();
    return false;
  }
  if (!keep_journal) fs::remove(journal.path());
  return true;
}

bool write_via_temporary(const ResultsMeta& meta, const ResultsJournal& journal,
                         const std::vector<Table>& tables, OutputFile& output,
                         const std::atomic<bool>* stop, bool keep_journal = false) {
  return write_via_temporary(
      meta, journal, [&tables] { return tables; }, output, stop, nullptr, keep_journal);
}

// The same on this process's threads (the TBB arena the runner set up): the tables are built on
// one while the file's /samples are written, and the chunks of /samples are compressed on all.
// The study's last serial part, which set how far a study scaled on two threads
// (docs/PERFORMANCE.md). Returns false, writing nothing, when the stop flag interrupts the
// tables or the rows.
bool write_via_temporary_parallel(const StudyPlan& plan, const ResultsJournal& journal,
                                  OutputFile& output, bool quiet, const std::atomic<bool>* stop,
                                  bool keep_journal) {
  std::vector<Table> tables;
  bool interrupted = false;
  std::exception_ptr failed;
  oneapi::tbb::task_group building;
  building.run([&] {
    try {
      tables = study_tables(plan, journal, quiet, stop);
    } catch (const TablesInterrupted&) {
      interrupted = true;
    } catch (...) {
      failed = std::current_exception();
    }
  });
  // The task refers to this frame: however the write ends, it is waited for first.
  struct WaitFor {
    oneapi::tbb::task_group& g;
    ~WaitFor() { g.wait(); }
  } wait_for_building{building};
  const ParallelFor parallel = [](std::size_t n, const std::function<void(std::size_t)>& job) {
    oneapi::tbb::parallel_for(std::size_t{0}, n, job);
  };
  const auto built = [&]() -> std::vector<Table> {
    building.wait();
    if (failed) std::rethrow_exception(failed);
    if (interrupted) throw Interrupted(output.path() + ": interrupted while building the tables");
    return std::move(tables);
  };
  return write_via_temporary(plan.meta, journal, built, output, stop, &parallel, keep_journal);
}

}  // namespace

OutputRules results_output_rules(const StudyPlan& plan, bool overwrite,
                                 const std::atomic<bool>* stop) {
  OutputRules r;
  r.what = "results file";
  r.overwrite = overwrite;
  r.create_parent = plan.default_output;  // results/ of results/<name>.h5
  r.inputs = {plan.config.source_path};
  r.beside = {".partial"};
  r.stop = stop;
  return r;
}

bool write_study_results(const StudyPlan& plan, const ResultsJournal& journal, OutputFile& output,
                         bool quiet, const std::atomic<bool>* stop, bool keep_journal) {
  // Complete: derive the tables from the journal, write the HDF5 file beside the output and
  // rename it into place, so that the output name only ever holds a complete file.
  if (journal.rows() != plan.study_rows())
    throw std::runtime_error(fmt::format("{}: holds {} rows, the study has {}; not writing {}",
                                         journal.path(), journal.rows(), plan.study_rows(),
                                         output.path()));
  // With more than one thread, the tables and the compression of /samples run at once; one
  // thread keeps the serial path (the same file).
  if (oneapi::tbb::global_control::active_value(
          oneapi::tbb::global_control::max_allowed_parallelism) > 1)
    return write_via_temporary_parallel(plan, journal, output, quiet, stop, keep_journal);
  std::vector<Table> tables;
  try {
    tables = study_tables(plan, journal, quiet, stop);
  } catch (const TablesInterrupted&) {
    return false;  // every row is journaled; a resume only builds the tables and writes the file
  }
  return write_via_temporary(plan.meta, journal, tables, output, stop, keep_journal);
}

StudyPlan plan_study(const StudyConfig& cfg, const RunnerOptions& opt) {
  return plan_study(cfg, PlanRequest{opt.output, opt.samples, opt.shard});
}

RunnerReport run_study(const StudyConfig& cfg, const RunnerOptions& opt) {
  return run_study(plan_study(cfg, opt), opt, run_pipeline);
}

RunnerReport run_study(const StudyPlan& plan, const RunnerOptions& opt) {
  return run_study(plan, opt, run_pipeline);
}

namespace {

MonitoredStudy monitored_study(const StudyConfig& cfg) {
  return {cfg.source_path, cfg.requirements, kTwoPi / cfg.omega0, cfg.gyrostat,
          cfg.sweep.has_value()};
}

// The monitor of a run under --until, fed the rows the journal already holds (a resume), or
// none. Throws ConfigError for a rule the study cannot follow.
std::optional<StoppingMonitor> make_monitor(const StudyPlan& plan, const RunnerOptions& opt) {
  if (!opt.until) return std::nullopt;
  if (plan.shard)
    throw ConfigError(fmt::format(
        "{}: --until does not apply to --shard: a shard's rows are not the study's first rows, "
        "so where to stop is not decided by them; run the study whole with --until",
        plan.config.source_path));
  if (plan.config.cases)
    throw ConfigError(fmt::format(
        "{}: --until does not apply to a study with a [cases] table: its rows are the study, "
        "all of them; run the table whole, or a table of fewer rows",
        plan.config.source_path));
  return StoppingMonitor(*opt.until, monitored_study(plan.config));
}

// What the results file of a run under a rule records (docs/RESULTS.md#root-attributes).
StoppingAttributes stopping_attributes(const StoppingMonitor& m, const std::string& prior_rules,
                                       std::uint64_t rows, std::uint64_t samples_max, bool met) {
  StoppingAttributes a;
  a.rules = prior_rules.empty() ? m.rule().text : prior_rules + "; " + m.rule().text;
  a.met = met;
  a.block = kStoppingBlock;
  a.blocks = (rows + kStoppingBlock - 1) / kStoppingBlock;
  a.samples_max = samples_max;
  a.confidence = 1.0 - m.alpha();
  const stats::Interval c = m.p_converged();
  a.p_low = c.low;
  a.p_high = c.high;
  return a;
}

// The plan whose results file a run under a rule writes: the rows run (all of them, or those up
// to the stop), the overrides with the rule, and the stopping attributes. A resume without a
// rule of a stopped study keeps its rules: the file was still looked at.
StudyPlan monitored_plan(const StudyPlan& plan, const RunnerOptions& opt,
                         const StoppingMonitor& monitor, const std::string& prior_rules,
                         std::uint64_t rows, bool met) {
  RunnerOptions rows_run;  // the same plan of `rows` samples (this file's plan_study)
  rows_run.output = plan.output;
  rows_run.samples = rows;
  StudyPlan p = rows == plan.study_rows() ? plan : plan_study(plan.config, rows_run);
  p.overrides = p.meta.overrides = until_overrides(plan, opt.until);
  p.meta.stopping = stopping_attributes(monitor, prior_rules, rows, plan.study_rows(), met);
  return p;
}

}  // namespace

RunnerReport run_study(const StudyPlan& plan, const RunnerOptions& opt,
                       const RowExecutor& execute) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t rows_total = plan.rows.size();
  std::optional<StoppingMonitor> monitor = make_monitor(plan, opt);
  RunnerReport rep;
  rep.output = plan.output;
  rep.partial = plan.partial;
  rep.rows_total = rows_total;
  // --resume may find the output complete: then it must be this study's (below).
  OutputFile output = OutputFile::claim(
      rep.output, results_output_rules(plan, opt.overwrite || opt.resume, opt.stop));
  std::string prior_rules;  // of a stopped study's file that this resume replaces
  if (!opt.overwrite && fs::exists(fs::symlink_status(rep.output))) {
    StudyPlan want = plan;
    want.overrides = until_overrides(plan, opt.until);
    if (opt.resume && is_complete_output_of(want)) {
      rep.rows_done = rows_total;
      rep.already_complete = true;
      rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return rep;
    }
    const std::optional<std::string> stopped = opt.resume ? stopped_rules_of(plan) : std::nullopt;
    if (!stopped)
      throw ConfigError(fmt::format(
          "{}: output file exists{}; pass --overwrite to replace it, or -o to write elsewhere",
          rep.output,
          opt.resume ? " and is not a complete results file of this study (config, seed, "
                       "--samples, --shard and basin version), so there is nothing to resume"
                     : ""));
    prior_rules = *stopped;
  }

  ResultsJournal journal = open_journal(plan, opt);
  const std::uint64_t first_row = journal.rows();
  bool met = false;
  if (monitor) {
    for_each_journal_row(journal, [&](std::uint64_t, const RunRecord& rec) { monitor->add(rec); });
    met = first_row > 0 && first_row % kStoppingBlock == 0 && monitor->met();
  }
  const int threads =
      opt.threads > 0 ? opt.threads : static_cast<int>(oneapi::tbb::info::default_concurrency());
  oneapi::tbb::global_control gc(oneapi::tbb::global_control::max_allowed_parallelism,
                                 static_cast<std::size_t>(threads));

  const StudyConfig& cfg = plan.config;
  Progress progress(plan.shard ? cfg.name + " " + to_string(*plan.shard) : cfg.name, rows_total,
                    first_row, !opt.quiet);
  bool halted = false;
  if (!met) {
    halted =
        execute(RunContext{plan, journal, progress, opt, threads, monitor ? &*monitor : nullptr});
    met = monitor && journal.rows() < rows_total && journal.rows() % kStoppingBlock == 0 &&
          monitor->met();
  }
  progress.finish(journal.rows());

  rep.rows_done = journal.rows();
  rep.rows_run_now = rep.rows_done - first_row;
  const auto done = [&](bool interrupted) {
    rep.interrupted = interrupted;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return rep;
  };
  if (monitor) {
    rep.until_met = met || (rep.rows_done == rows_total && monitor->met());
    rep.until_state = monitor->state_text();
  }
  if (!met && (rep.rows_done < rows_total || halted || (opt.stop && opt.stop->load())))
    return done(true);

  if (plan.shard) {
    // A part file: this shard's rows and where they belong, no tables; `basin merge` builds
    // those from all the parts (docs/CLUSTER.md).
    const bool written = write_via_temporary(
        plan.meta, journal, {part_table(cfg, *plan.shard, plan.rows)}, output, opt.stop);
    return done(!written);
  }
  if (!monitor && prior_rules.empty())
    return done(!write_study_results(plan, journal, output, opt.quiet, opt.stop));
  if (!monitor) {
    // A resume without a rule of a stopped study runs to the end, but the file was looked at:
    // it keeps its rules, and its sequence.
    monitor.emplace(StoppingRule{StoppingRule::Kind::halfwidth, 0.0, "(none: to the end)"},
                    monitored_study(cfg));
    for_each_journal_row(journal, [&](std::uint64_t, const RunRecord& rec) { monitor->add(rec); });
  }
  const StudyPlan stopped =
      monitored_plan(plan, opt, *monitor, prior_rules, rep.rows_done, rep.until_met);
  // Stopped before the end: the journal stays, so that --resume continues under a new rule.
  return done(!write_study_results(stopped, journal, output, opt.quiet, opt.stop,
                                   /*keep_journal=*/rep.rows_done < rows_total));
}

}  // namespace basin
