// `basin`: the command line of docs/MODEL.md#command-line. Thin: each subcommand lives in its
// own file and calls the engine. This file maps failures to exit codes and messages
// (docs/MODEL.md#exit-codes).
#include <fmt/core.h>
#include <hdf5.h>

#include <CLI/CLI.hpp>
#include <exception>

#include "cli/commands.hpp"
#include "model/config.hpp"

int main(int argc, char** argv) {
  // HDF5 registers a clean-up at exit that closes every file still open inside the library.
  // After a failed write (a full disk) a file can stay open there in a state its close cannot
  // handle, and that clean-up crashes (exit 139 after the right message). basin closes every
  // file it opens itself (RAII, engine/io/h5.hpp), so the clean-up has nothing to do but that:
  // it is switched off. Must come before any other HDF5 call.
  H5dont_atexit();
  CLI::App app{
      "basin — Monte Carlo robustness studies of the attitude control laws of Saakyan (1979).\n"
      "Runs a study config on all cores, stores per-run records and basin-of-attraction\n"
      "statistics in HDF5, and tests results statistically. See README.md."};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("basin ") + BASIN_VERSION);
  int exit_code = 0;
  basin::cli::add_run_command(app, exit_code);
  basin::cli::add_validate_command(app, exit_code);
  basin::cli::add_inspect_command(app, exit_code);
  basin::cli::add_replay_command(app, exit_code);
  basin::cli::add_equilibria_command(app, exit_code);
  basin::cli::add_compare_command(app, exit_code);
  basin::cli::add_check_command(app, exit_code);
  basin::cli::add_plan_command(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;  // --help is success; any usage error is exit 2
  } catch (const basin::ConfigError& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    return 2;
  } catch (const basin::cli::UsageError& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    return 2;
  } catch (const basin::cli::RuntimeFailure& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    fmt::print(stderr, "basin: error: {}\n", e.what());
    return 3;
  }
  return exit_code;
}
