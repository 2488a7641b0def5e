// `basin inspect`: the summary of a results file, as text or stable JSON.
#pragma once

#include <string>

namespace basin::cli {

// Prints the summary of a results file to stdout. Throws RuntimeFailure if it cannot be read.
void print_inspect(const std::string& path, bool json);

}  // namespace basin::cli
