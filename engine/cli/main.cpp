// `basin`: the command line of docs/MODEL.md#command-line. Thin: each subcommand lives in its
// own file and calls the engine. This file maps failures to exit codes and messages
// (docs/MODEL.md#exit-codes).
#include <fmt/core.h>
#include <malloc.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "cli/commands.hpp"
#include "cli/options.hpp"
#include "cli/signals.hpp"
#include "io/output_file.hpp"
#include "model/config.hpp"

namespace {

// Ends the process after an error has been reported. HDF5 registers a clean-up at exit that
// closes every file still open inside the library; after a failed write (a full disk) a file
// can stay open there in a state its close cannot handle, and that clean-up crashes (exit 139
// after the right message). On an error, basin has closed every file it could (RAII,
// engine/io/h5.hpp) and has nothing left to flush but stdio, so it skips the exit handlers.
// A successful run exits normally, HDF5's clean-up included.
[[noreturn]] void fail_exit(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
  std::_Exit(code);
}

}  // namespace

int main(int argc, char** argv) {
  // The writers and readers take and give back buffers of a few MB many times over (a block of
  // records, a chunk's columns); glibc would hand the top of the heap back to the kernel after
  // each and fault it in, zeroed, on the next (a few % of a short `basin run`). Keep up to 64 MB.
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  // A file-size limit (`ulimit -f`) then makes a write fail with EFBIG, which is reported
  // ("File too large", exit 3), instead of killing basin without a word (cli/signals.hpp).
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{
      "basin — Monte Carlo robustness studies of the attitude control laws of Saakyan (1979).\n"
      "Runs a study config on all cores, stores per-run records and basin-of-attraction\n"
      "statistics in HDF5, and tests results statistically. See README.md."};
  app.require_subcommand(1);
  int exit_code = 0;
  basin::cli::add_run_command(app, exit_code);
  basin::cli::add_validate_command(app, exit_code);
  basin::cli::add_inspect_command(app, exit_code);
  basin::cli::add_replay_command(app, exit_code);
  basin::cli::add_equilibria_command(app, exit_code);
  basin::cli::add_compare_command(app, exit_code);
  basin::cli::add_check_command(app, exit_code);
  basin::cli::add_plan_command(app, exit_code);
  basin::cli::add_report_command(app, exit_code);
  basin::cli::add_sensitivity_command(app, exit_code);
  basin::cli::add_merge_command(app, exit_code);
  basin::cli::add_falsify_command(app, exit_code);
  basin::cli::add_estimate_command(app, exit_code);
  // After every add_*: `--version` on the app and on each subcommand (cli/options.hpp).
  basin::cli::add_version_flags(app, std::string("basin ") + BASIN_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;  // --help is success; any usage error is exit 2
  } catch (const basin::Interrupted& e) {
    // Stopped by SIGINT or SIGTERM before its output was committed (cli/signals.hpp).
    fmt::print(stderr, "basin: interrupted by {}: {}; nothing was written\n",
               basin::cli::stop_signal() == SIGTERM ? "SIGTERM" : "SIGINT", e.what());
    fail_exit(basin::cli::interrupted_exit_code());
  } catch (const basin::ConfigError& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    fail_exit(2);
  } catch (const basin::cli::UsageError& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    fail_exit(2);
  } catch (const basin::cli::RuntimeFailure& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    fail_exit(3);
  } catch (const std::exception& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    fail_exit(3);
  }
  return exit_code;
}
