// `basin inspect`: the summary of a results file, as text or stable JSON.
#pragma once

#include <string>

namespace basin::cli {

// Prints the summary of a results file to stdout. Throws RuntimeFailure if it cannot be read.
// Without `metrics`, the text leaves out the table of per-run metric distributions and names
// the command that prints it (what `basin run` and `basin merge` print at their end: the table
// reads and sorts every metric column, a few % of a short study).
void print_inspect(const std::string& path, bool json, bool metrics = true);

}  // namespace basin::cli
