// The stop flag of a study (docs/MODEL.md#failure-behaviour): set while long runs are in flight,
// it ends the study within a second, at 1 and at 2 threads; an interrupted run is never
// journaled, nor anything after it, so the journal is a contiguous prefix of the rows; and the
// resumed study has the /samples of an uninterrupted one, bit for bit.
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "io/config_reader.hpp"
#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "study/runner.hpp"
#include "support/scratch.hpp"

namespace fs = std::filesystem;
using namespace basin;

namespace {

struct Scratch : test::Scratch {
  Scratch() : test::Scratch("basin_interrupt") {}
};

RunnerReport run(const StudyConfig& cfg, const std::string& out, int threads, bool resume,
                 std::atomic<bool>* stop) {
  RunnerOptions opt;
  opt.output = out;
  opt.threads = threads;
  opt.quiet = true;
  opt.resume = resume;
  opt.stop = stop;
  return run_study(cfg, opt);
}

std::vector<std::string> sample_bytes(const std::string& path) {
  const ResultsReader r(path);
  std::vector<std::string> out;
  for (const std::string& name : r.list("/samples")) {
    if (is_samples_scale(name)) continue;  // run, xyz, xyz_col: labels, not fields
    const std::vector<double> v = r.read_f64("/samples/" + name);
    std::string b(v.size() * sizeof(double), '\0');
    if (!v.empty()) std::memcpy(b.data(), v.data(), b.size());
    out.push_back(name + ":" + b);
  }
  return out;
}

}  // namespace

TEST_CASE("a stop request ends a study of long runs within a second, and it resumes exactly",
          "[study][interrupt]") {
  const StudyConfig cfg =
      read_study_config(std::string(BASIN_TEST_DATA) + "/studies/slow_runs.toml");
  Scratch s;
  const std::string ref = s.file("ref.h5");
  REQUIRE_FALSE(run(cfg, ref, 2, false, nullptr).interrupted);
  const std::vector<std::string> want = sample_bytes(ref);

  for (const int threads : {1, 2}) {
    INFO(threads << " threads");
    const std::string out = s.file("out" + std::to_string(threads) + ".h5");
    std::atomic<bool> stop{false};
    std::chrono::steady_clock::time_point asked;
    std::thread stopper([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      asked = std::chrono::steady_clock::now();
      stop.store(true);
    });
    const RunnerReport rep = run(cfg, out, threads, false, &stop);
    const auto ended = std::chrono::steady_clock::now();
    stopper.join();
    const double latency = std::chrono::duration<double>(ended - asked).count();
    INFO("stopped " << latency << " s after the request");
    CHECK(rep.interrupted);
    CHECK(latency < 1.0);
    // Every run takes about a second, so at 0.3 s none has finished: nothing is journaled.
    CHECK(rep.rows_done == 0);
    JournalHeader h;
    CHECK(ResultsJournal::open_existing(out + ".partial", h).rows() == 0);
    CHECK_FALSE(fs::exists(out));

    const RunnerReport done = run(cfg, out, threads, true, nullptr);
    REQUIRE_FALSE(done.interrupted);
    CHECK(done.rows_run_now == done.rows_total);
    CHECK(sample_bytes(out) == want);
  }
}
