// Running a command of the Python package (python/basin/) from the basin executable: `basin
// report` and `basin sensitivity` are implemented once, in Python, and these subcommands find
// an interpreter and the package and hand over (engine/cli/cmd_report.cpp).
#pragma once

#include <string>
#include <vector>

namespace basin::cli {

// Runs `PYTHON -m MODULE ARGS...` with the package importable and BASIN_EXE set to this
// executable; returns the module's exit status (0, 1, 2 or 3; 3 when it died of a signal).
// The interpreter is BASIN_PYTHON when set, else /usr/bin/python3, else python3 on PATH: the
// first that imports numpy, h5py, matplotlib, pandas and the package (the source tree's python/
// of this build, BASIN_SOURCE_DIR, else an installed one). Throws RuntimeFailure (exit 3)
// naming what was tried and what to install when none is usable.
int run_python_module(const std::string& module, const std::vector<std::string>& args);

}  // namespace basin::cli
