// The MPI runner (study/mpi_runner.hpp). Compiled only when CMake found MPI (BASIN_MPI).
//
// Protocol, all on MPI_COMM_WORLD, rank 0 the coordinator:
//   worker → 0  kReady   u64 rows wanted
//   0 → worker  kWork    u64 journal row, u64 global begin, u64 global end
//   0 → worker  kStop    (empty): no more work
//   worker → 0  kResult  u64 journal row, u64 records, u64 interrupted, u64 rows wanted, then
//                        the records' raw bytes (all ranks run the same executable, so one
//                        RunRecord layout)
// Rank 0's main thread does all MPI calls (MPI_THREAD_FUNNELED) and polls without spinning; a
// second thread of rank 0 runs ranges too. Records that arrive ahead of a row still in flight
// wait in memory until the gap is filled; they are at most the ranges in flight.
#include "study/mpi_runner.hpp"

#include <fmt/core.h>
#include <mpi.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>

#include <chrono>
#include <cstring>
#include <exception>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "io/config_reader.hpp"
#include "io/journal.hpp"
#include "study/progress.hpp"
#include "study/sample.hpp"

namespace basin {

namespace {

enum Tag : int { kReady = 1, kWork = 2, kStop = 3, kResult = 4 };
constexpr auto kPoll = std::chrono::microseconds(500);

std::uint64_t rows_wanted(const RunnerOptions& opt, int threads) {
  // As many rows as the single-process pipeline keeps in flight: 4 tasks per thread.
  return (opt.chunk ? opt.chunk : kDefaultChunk) * 4 * static_cast<std::uint64_t>(threads);
}

// A range of global rows on this rank's TBB pool, in tasks of `chunk` rows; the records up to
// the first interrupted run.
Batch run_on_pool(const StudyPlan& plan, const RunnerOptions& opt, RowRange rows) {
  const std::uint64_t chunk = opt.chunk ? opt.chunk : kDefaultChunk;
  const std::size_t n_tasks = static_cast<std::size_t>((rows.size() + chunk - 1) / chunk);
  std::vector<Batch> parts(n_tasks);
  oneapi::tbb::parallel_for(std::size_t{0}, n_tasks, [&](std::size_t i) {
    const std::uint64_t b = rows.begin + i * chunk;
    parts[i] = run_range(plan, {b, std::min(b + chunk, rows.end)}, opt.stop);
  });
  Batch out;
  out.records.reserve(rows.size());
  for (Batch& p : parts) {
    out.records.insert(out.records.end(), p.records.begin(), p.records.end());
    if (p.interrupted) {
      out.interrupted = true;
      break;
    }
  }
  return out;
}

// A barrier that sleeps instead of spinning (MPI_Barrier polls a core at 100% in Open MPI,
// taking it from the rank that is still writing the results file).
void gentle_barrier() {
  MPI_Request req;
  MPI_Ibarrier(MPI_COMM_WORLD, &req);
  int done = 0;
  for (;;) {
    MPI_Test(&req, &done, MPI_STATUS_IGNORE);
    if (done) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

// Receive with sleeping polls, for the same reason.
std::vector<unsigned char> gentle_recv(int source, int& tag, int& from) {
  MPI_Status st;
  int flag = 0;
  for (;;) {
    MPI_Iprobe(source, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
    if (flag) break;
    std::this_thread::sleep_for(kPoll);
  }
  int bytes = 0;
  MPI_Get_count(&st, MPI_BYTE, &bytes);
  std::vector<unsigned char> buf(static_cast<std::size_t>(bytes));
  MPI_Recv(buf.data(), bytes, MPI_BYTE, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  tag = st.MPI_TAG;
  from = st.MPI_SOURCE;
  return buf;
}

void send_u64s(const std::vector<std::uint64_t>& v, int dest, int tag) {
  MPI_Send(v.data(), static_cast<int>(v.size() * sizeof(std::uint64_t)), MPI_BYTE, dest, tag,
           MPI_COMM_WORLD);
}

std::uint64_t u64_at(const std::vector<unsigned char>& buf, std::size_t i) {
  std::uint64_t v = 0;
  std::memcpy(&v, buf.data() + i * sizeof v, sizeof v);
  return v;
}

// Rank 0's executor: hands out ranges, gathers the records, journals them in order.
class Coordinator {
 public:
  explicit Coordinator(int ranks) : ranks_(ranks) {}
  bool started() const { return started_; }

  bool operator()(const RunContext& c) {
    started_ = true;
    next_ = c.journal.rows();
    // Rank 0's own share, on a second thread (only the main thread calls MPI).
    std::exception_ptr local_error;
    bool local_done = false;
    std::thread local([&] { run_own_share(c, local_error, local_done); });

    int active = ranks_ - 1;  // workers not yet sent kStop
    try {
      for (;;) {
        bool busy = serve_message(c, active);
        bool finished = false;
        {
          std::lock_guard<std::mutex> g(mu_);
          if (journal_in_row_order(c)) busy = true;
          update_progress(c);
          finished = local_done && active == 0;
        }
        if (finished) break;
        if (!busy) std::this_thread::sleep_for(kPoll);
      }
    } catch (...) {
      {
        std::lock_guard<std::mutex> g(mu_);
        halted_ = true;
      }
      local.join();
      throw;
    }
    local.join();
    if (local_error) std::rethrow_exception(local_error);
    return halted_;
  }

 private:
  using Job = std::pair<std::uint64_t, RowRange>;  // the journal row of a range, its rows

  // Whether to hand out no more ranges: the journal halted, a rank's runs were stopped, or a
  // stop was requested.
  bool stopping(const RunContext& c) const {
    return halted_ || !handing_out_ || (c.opt.stop && c.opt.stop->load());
  }

  // Takes the next range of at most `want` journal rows (caller holds mu_).
  std::optional<Job> take(const RunContext& c, std::uint64_t want) {
    if (stopping(c) || next_ >= c.plan.rows.size()) return std::nullopt;
    const RowRange g = c.plan.rows.global(next_, want);
    const std::uint64_t local = next_;
    next_ += g.size();
    return std::make_pair(local, g);
  }

  // Rank 0's own share, the body of its second thread: takes ranges and runs them on this
  // rank's pool until there are none; an exception is kept in `error` for the main thread.
  void run_own_share(const RunContext& c, std::exception_ptr& error, bool& done) {
    try {
      for (;;) {
        std::optional<Job> job;
        {
          std::lock_guard<std::mutex> g(mu_);
          job = take(c, rows_wanted(c.opt, c.threads));
        }
        if (!job) break;
        Batch b = run_on_pool(c.plan, c.opt, job->second);
        std::lock_guard<std::mutex> g(mu_);
        pending_.emplace(job->first, std::move(b));
      }
    } catch (...) {
      error = std::current_exception();
    }
    std::lock_guard<std::mutex> g(mu_);
    done = true;
  }

  // A worker's message with tag `tag` (caller holds mu_): keeps a result's records until the
  // journal reaches them; returns the rows the worker wants next.
  std::uint64_t accept_message(int tag, const std::vector<unsigned char>& buf) {
    std::uint64_t want = 0;
    if (tag == kReady) {
      want = u64_at(buf, 0);
    } else if (tag == kResult) {
      const std::uint64_t row = u64_at(buf, 0), n = u64_at(buf, 1);
      Batch b;
      b.interrupted = u64_at(buf, 2) != 0;
      // A rank whose runs were stopped (SIGTERM to it) ends the hand-out at once, even
      // while the journal still waits for rows before its range.
      if (b.interrupted) handing_out_ = false;
      want = u64_at(buf, 3);
      b.records.resize(static_cast<std::size_t>(n));
      std::memcpy(b.records.data(), buf.data() + 4 * sizeof(std::uint64_t),
                  static_cast<std::size_t>(n) * sizeof(RunRecord));
      pending_.emplace(row, std::move(b));
    }
    return want;
  }

  // Serves the next worker message, if one has arrived: accepts it and answers with another
  // range or kStop (counted off `active`). Returns whether there was one.
  bool serve_message(const RunContext& c, int& active) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
    if (!flag) return false;
    int bytes = 0;
    MPI_Get_count(&st, MPI_BYTE, &bytes);
    std::vector<unsigned char> buf(static_cast<std::size_t>(bytes));
    MPI_Recv(buf.data(), bytes, MPI_BYTE, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
    std::lock_guard<std::mutex> g(mu_);
    const std::uint64_t want = accept_message(st.MPI_TAG, buf);
    if (const auto job = take(c, want)) {
      send_u64s({job->first, job->second.begin, job->second.end}, st.MPI_SOURCE, kWork);
    } else {
      send_u64s({}, st.MPI_SOURCE, kStop);
      --active;
    }
    return true;
  }

  // Journals the pending records that continue the journal, strictly in row order; after an
  // interrupted run nothing more (caller holds mu_). Returns whether it journaled any.
  bool journal_in_row_order(const RunContext& c) {
    bool appended = false;
    while (!halted_ && !pending_.empty() && pending_.begin()->first == c.journal.rows()) {
      const Batch& b = pending_.begin()->second;
      c.journal.append(b.records.data(), b.records.size());
      if (b.interrupted) halted_ = true;
      pending_.erase(pending_.begin());
      appended = true;
    }
    return appended;
  }

  // The progress bar: the rows journaled and those waiting for the journal (caller holds mu_).
  void update_progress(const RunContext& c) {
    std::uint64_t done = c.journal.rows();
    for (const auto& [row, b] : pending_) done += b.records.size();
    c.progress.update(std::min(done, c.plan.rows.size()));
  }

  int ranks_;
  bool started_ = false;
  std::mutex mu_;
  std::uint64_t next_ = 0;
  bool halted_ = false;
  bool handing_out_ = true;
  std::map<std::uint64_t, Batch> pending_;  // journal row → records, ahead of the journal
};

// A worker rank: asks for ranges, runs them, sends the records back, until kStop.
void work(const StudyConfig& cfg, const RunnerOptions& opt) {
  PlanRequest req{opt.output, opt.samples, opt.shard};
  req.results_file = false;  // rank 0 writes the file
  const StudyPlan plan = plan_study(cfg, req);
  const int threads =
      opt.threads > 0 ? opt.threads : static_cast<int>(oneapi::tbb::info::default_concurrency());
  oneapi::tbb::global_control gc(oneapi::tbb::global_control::max_allowed_parallelism,
                                 static_cast<std::size_t>(threads));
  const std::uint64_t want = rows_wanted(opt, threads);
  send_u64s({want}, 0, kReady);
  std::vector<unsigned char> msg;
  for (;;) {
    int tag = 0, from = 0;
    const std::vector<unsigned char> buf = gentle_recv(0, tag, from);
    if (tag != kWork) return;
    const std::uint64_t local = u64_at(buf, 0);
    const Batch b = run_on_pool(plan, opt, {u64_at(buf, 1), u64_at(buf, 2)});
    const std::uint64_t head[4] = {local, b.records.size(), b.interrupted ? 1u : 0u, want};
    msg.resize(sizeof head + b.records.size() * sizeof(RunRecord));
    std::memcpy(msg.data(), head, sizeof head);
    std::memcpy(msg.data() + sizeof head, b.records.data(), b.records.size() * sizeof(RunRecord));
    MPI_Send(msg.data(), static_cast<int>(msg.size()), MPI_BYTE, 0, kResult, MPI_COMM_WORLD);
  }
}

[[noreturn]] void abort_job(int rank, const char* what, int code) {
  fmt::print(stderr, "basin: error: rank {}: {}\n", rank, what);
  std::fflush(stderr);
  MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);
}

}  // namespace

MpiRunResult run_study_mpi(const std::string& study_path, const RunnerOptions& opt) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  MpiRunResult res;
  res.root = rank == 0;
  res.ranks = size;
  if (size == 1) {  // `mpirun -n 1`: the single-process runner
    try {
      res.report = run_study(read_study_config(study_path), opt);
    } catch (...) {
      MPI_Finalize();
      throw;
    }
    MPI_Finalize();
    return res;
  }
  if (provided < MPI_THREAD_FUNNELED) {
    if (rank == 0)
      abort_job(rank, "the MPI library does not provide MPI_THREAD_FUNNELED; basin needs it", 3);
    gentle_barrier();
  }

  // The config: read by rank 0, its text broadcast (the other nodes need not see the file).
  std::optional<StudyConfig> cfg;
  std::exception_ptr setup_error;
  std::int64_t len = -1;
  std::string text;
  if (rank == 0) {
    try {
      cfg = read_study_config(study_path);
      text = cfg->source_text;
      len = static_cast<std::int64_t>(text.size());
    } catch (...) {
      setup_error = std::current_exception();
    }
  }
  MPI_Bcast(&len, 1, MPI_INT64_T, 0, MPI_COMM_WORLD);
  if (len < 0) {
    gentle_barrier();
    MPI_Finalize();
    if (setup_error) std::rethrow_exception(setup_error);
    return res;
  }
  text.resize(static_cast<std::size_t>(len));
  MPI_Bcast(text.data(), static_cast<int>(len), MPI_CHAR, 0, MPI_COMM_WORLD);

  if (rank != 0) {
    try {
      const StudyConfig wcfg = parse_study_config(text, study_path);
      work(wcfg, opt);
    } catch (const std::exception& e) {
      abort_job(rank, e.what(), 3);
    }
    gentle_barrier();
    MPI_Finalize();
    return res;
  }

  Coordinator coord(size);
  // Workers that never got work (the study was refused before any, or --resume found the
  // output already complete) are waiting for their first range: release them.
  const auto release_workers = [&] {
    for (int i = 1; i < size; ++i) {
      int tag = 0, from = 0;
      (void)gentle_recv(MPI_ANY_SOURCE, tag, from);
      send_u64s({}, from, kStop);
    }
  };
  try {
    res.report = run_study(plan_study(*cfg, opt), opt, std::ref(coord));
    if (!coord.started()) release_workers();
  } catch (const std::exception& e) {
    if (coord.started()) abort_job(rank, e.what(), dynamic_cast<const ConfigError*>(&e) ? 2 : 3);
    // Refused before any work (an existing output, a locked one, a journal of another study):
    // release the workers, then report it as the single-process runner does.
    setup_error = std::current_exception();
    release_workers();
  }
  gentle_barrier();
  MPI_Finalize();
  if (setup_error) std::rethrow_exception(setup_error);
  return res;
}

}  // namespace basin
