// `basin replay FILE ROW --estimate` (cmd_estimate.cpp): re-runs row ROW of the
// /estimate/failures table of a `basin estimate -o` file and checks that its score, metric and
// outcome are bit-identical. Returns the exit code (0 reproduced, 1 not).
#pragma once

#include <cstdint>
#include <string>

namespace basin::cli {

int replay_estimate_row(const std::string& file, std::uint64_t row);

}  // namespace basin::cli
