// The `basin` subcommands. Each `add_*` registers one subcommand on the CLI11 app; when the
// user selects it, its callback does the work and stores the process exit code
// (docs/MODEL.md#exit-codes: 0 success, 1 a check failed, 2 bad usage or invalid input,
// 3 runtime or I/O error).
// Invalid input is reported by throwing basin::ConfigError (exit 2); other failures by
// throwing basin::cli::RuntimeFailure (exit 3). main.cpp turns them into messages.
#pragma once

#include <CLI/CLI.hpp>
#include <stdexcept>

namespace basin::cli {

struct UsageError : std::runtime_error {  // exit 2
  using std::runtime_error::runtime_error;
};
struct RuntimeFailure : std::runtime_error {  // exit 3
  using std::runtime_error::runtime_error;
};

void add_run_command(CLI::App& app, int& exit_code);
void add_validate_command(CLI::App& app, int& exit_code);
void add_inspect_command(CLI::App& app, int& exit_code);
void add_replay_command(CLI::App& app, int& exit_code);
void add_equilibria_command(CLI::App& app, int& exit_code);
void add_compare_command(CLI::App& app, int& exit_code);
void add_check_command(CLI::App& app, int& exit_code);
void add_plan_command(CLI::App& app, int& exit_code);
void add_report_command(CLI::App& app, int& exit_code);       // cmd_report.cpp
void add_sensitivity_command(CLI::App& app, int& exit_code);  // cmd_sensitivity.cpp
void add_merge_command(CLI::App& app, int& exit_code);        // cmd_merge.cpp
void add_falsify_command(CLI::App& app, int& exit_code);
void add_estimate_command(CLI::App& app, int& exit_code);  // cmd_estimate.cpp

}  // namespace basin::cli
