// Conventions shared by every `basin` subcommand (docs/MODEL.md#command-line), in one place so
// that a new subcommand follows them by calling these:
//   -j, --threads N     worker threads            (add_threads_option)
//   -q, --quiet         no progress on stderr     (add_quiet_flag)
//   --version           on the app and on every subcommand (add_version_flags, from main.cpp)
//   --junit FILE.xml    verdicts as JUnit XML     (add_junit_option, write_junit)
//   `-` as a study      the config read from stdin (read_study_config handles it)
//   a results file that does not exist is bad input, exit 2 (require_results_file), like a
//   missing config; one that exists but cannot be read is an I/O error, exit 3.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "io/output_file.hpp"
#include "io/results_file.hpp"

namespace basin::cli {

CLI::Option* add_threads_option(CLI::App* cmd, int& threads);
CLI::Option* add_quiet_flag(CLI::App* cmd, bool& quiet);
// --junit FILE and --overwrite (which lets FILE replace an existing one).
CLI::Option* add_junit_option(CLI::App* cmd, std::string& path, bool& overwrite);
// `--version` on `app` and on each of its subcommands (call after adding them all).
void add_version_flags(CLI::App& app, const std::string& version);

// Validators of option values, checked on the text before CLI11 converts it, so that nothing
// wraps around or slips through as NaN:
// a decimal integer in [lo, hi]: no sign, no fraction, no hex, at most hi (`-1` and 2^64 are
// usage errors, not 2^64 - 1);
CLI::Validator integer_in(std::uint64_t lo, std::uint64_t hi);
// a finite number in [lo, hi], or (lo, hi) with `open`: NaN and infinities are usage errors;
CLI::Validator number_in(double lo, double hi, bool open = false);
// a value that is not empty (`-o ""` is an error, not the default).
CLI::Validator not_empty();

// The help text of a study-config positional argument ("study config (TOML), - for stdin").
inline const char* kStudyArgHelp = "study config (TOML); - reads it from stdin";

// Throws UsageError (exit 2) naming the file when `path` does not exist or is a directory.
void require_results_file(const std::string& path);
// require_results_file, then opens it; a file that exists but does not read is a
// RuntimeFailure (exit 3) with the reader's message.
ResultsReader open_results_file(const std::string& path);

// One test case of a JUnit report: a requirement of `check` or a test of `compare`.
struct JUnitCase {
  std::string classname;               // e.g. "basin.check.quickstart"
  std::string name;                    // e.g. "p_converged >= 0.99 [K_rel = 1.5]"
  std::optional<std::string> failure;  // the failure message; none → passed
  std::string detail;                  // the body of <failure>, or <system-out> when passed
  bool skipped = false;                // not run (no data); `failure` unused
};
// Claims `path` as an output of this command before its work (io/output_file.hpp: refused when
// it is one of `inputs`, no regular file, or exists without `overwrite`), commits refusing once
// a signal asked the command to stop, and installs the signal handlers (cli/signals.hpp). `what`
// and `option` name the output in messages.
OutputFile claim_output_file(const std::string& path, const std::string& what,
                             const std::string& option, bool overwrite,
                             const std::vector<std::string>& inputs, bool allow_stdout = false);
// The --junit file claimed before the work (io/output_file.hpp), so that one the command could
// not write, or that is one of its `inputs`, is refused up front; unclaimed when `path` is "".
OutputFile claim_junit(const std::string& path, bool overwrite,
                       const std::vector<std::string>& inputs);
// Writes `cases` as one <testsuite> in a <testsuites> document, the form Jenkins (JUnit
// plugin) and GitLab (artifacts:reports:junit) read, into `out` and commits it. Throws
// RuntimeFailure on an I/O error.
void write_junit(OutputFile& out, const std::string& suite, const std::vector<JUnitCase>& cases);
// `text` with the five XML special characters escaped, and control characters other than
// tab and newline (not allowed in XML 1.0) replaced by '?'.
std::string xml_escape(const std::string& text);

}  // namespace basin::cli
