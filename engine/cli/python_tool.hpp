// Running a command of the Python package (python/basin/) from the basin executable: `basin
// report` and `basin sensitivity` are implemented once, in Python, and these subcommands find
// an interpreter and the package and hand over (engine/cli/cmd_report.cpp).
#pragma once

#include <string>
#include <vector>

namespace basin::cli {

// Runs `PYTHON -m MODULE ARGS...` with the package importable and BASIN_EXE set to this
// executable; returns the module's exit status (0, 1, 2 or 3; 3 when it died of a signal).
// `keep_fd` (when >= 0) stays open in the child: the temporary of an OutputFile the module
// writes into (io/output_file.hpp), which this process commits. A SIGINT or SIGTERM while the
// child runs is passed on to it (cli/signals.hpp); once the child has ended, Interrupted is
// thrown, so that the output is not committed and the command ends with 128 + the signal.
// The interpreter is BASIN_PYTHON when set, else /usr/bin/python3, else python3 on PATH: the
// first that imports numpy, h5py, matplotlib, pandas and the package (the source tree's python/
// of this build, BASIN_SOURCE_DIR, else an installed one). Throws RuntimeFailure (exit 3)
// naming what was tried and what to install when none is usable.
int run_python_module(const std::string& module, const std::vector<std::string>& args,
                      int keep_fd = -1);

}  // namespace basin::cli
