// Reads one failure row of the file `basin estimate -o` writes (docs/RESULTS.md#estimate), for
// `basin replay --estimate`. The file is no results file (no /samples): its root attribute
// `config` and its /estimate group are all it has.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace basin {

struct EstimateRow {
  std::string config;   // the study's TOML text (root attribute config)
  std::string failure;  // /estimate attribute failure
  std::uint64_t index = 0;
  std::uint64_t rows = 0;  // rows of /estimate/failures
  std::vector<double> u;   // the row's point
  double score = 0.0, metric = 0.0;
  std::int64_t outcome = 0;
};

// Throws std::out_of_range when `row` is not below the number of rows (rows is then set in
// the message), std::runtime_error naming the file when it is no estimate file or damaged.
EstimateRow read_estimate_row(const std::string& path, std::uint64_t row);

}  // namespace basin
