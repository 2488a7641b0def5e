// A study is a map of run_sample over its rows, on a TBB pool, streaming records in row order
// to a crash-safe journal (the `.partial` file), then written as HDF5 (docs/RESULTS.md). The
// only parallel code of the engine (docs/ARCHITECTURE.md).
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>

#include "model/config.hpp"

namespace basin {

struct RunnerOptions {
  std::string output;                    // "" → results/<name>.h5
  int threads = 0;                       // 0 → all cores
  std::optional<std::uint64_t> samples;  // overrides [study] samples
  bool resume = false;
  bool overwrite = false;
  bool quiet = false;     // no progress on stderr
  std::size_t chunk = 0;  // rows per task; 0 → 8 (at most 4 tasks per thread in flight)
  // Set from a signal handler (SIGINT/SIGTERM): no new rows start, in-flight rows finish and
  // are journaled, and the partial file stays resumable.
  std::atomic<bool>* stop = nullptr;
};

struct RunnerReport {
  std::string output;   // final results file (empty when interrupted)
  std::string partial;  // journal path
  std::uint64_t rows_total = 0;
  std::uint64_t rows_done = 0;
  std::uint64_t rows_run_now = 0;  // rows this invocation integrated
  double seconds = 0.0;
  bool interrupted = false;
};

// Row r of a study is sample r % samples of sweep row r / samples.
inline std::size_t sweep_of_row(std::uint64_t row, std::uint64_t samples) {
  return static_cast<std::size_t>(row / samples);
}
inline std::uint64_t index_of_row(std::uint64_t row, std::uint64_t samples) {
  return row % samples;
}

std::string default_output_path(const StudyConfig& cfg);

// Runs (or resumes) the study. Throws ConfigError for user errors discovered before any work
// (existing output without --overwrite, mismatching journal on --resume) and
// std::runtime_error for I/O errors.
RunnerReport run_study(const StudyConfig& cfg, const RunnerOptions& opt);

}  // namespace basin
