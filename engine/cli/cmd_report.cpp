// `basin report FILE.h5 [-o report.html] [--format png|svg] [--static]`: the self-contained
// HTML study report, written by the Python package (python/basin/report.py); this file finds a
// Python with numpy, h5py, matplotlib, pandas and the package and runs it (run_python_module).
#include <fcntl.h>
#include <fmt/core.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/options.hpp"
#include "cli/python_tool.hpp"
#include "cli/signals.hpp"
#include "io/output_file.hpp"

namespace basin::cli {

namespace {

namespace fs = std::filesystem;

// This executable's path, for BASIN_EXE (the report's requirements verdict runs `basin check`).
std::string self_exe() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

bool is_executable(const std::string& p) {
  return !p.empty() && ::access(p.c_str(), X_OK) == 0;
}

std::string find_on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return {};
  std::string s = path;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t end = s.find(':', start);
    const std::string dir =
        s.substr(start, end == std::string::npos ? std::string::npos : end - start);
    const std::string cand = (dir.empty() ? std::string(".") : dir) + "/" + name;
    if (is_executable(cand)) return cand;
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return {};
}

// Runs argv with `pythonpath` prepended to PYTHONPATH and BASIN_EXE set; quiet silences the
// child's stdout and stderr; `keep_fd` stays open in the child. Returns the exit status,
// 128 + signal, or -1 if it did not start. Signals are passed on to the child while it runs.
int spawn(const std::vector<std::string>& argv, const std::string& pythonpath, bool quiet,
          int keep_fd = -1) {
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    if (!pythonpath.empty()) {
      const char* old = std::getenv("PYTHONPATH");
      const std::string v = old && *old ? pythonpath + ":" + old : pythonpath;
      ::setenv("PYTHONPATH", v.c_str(), 1);
    }
    const std::string exe = self_exe();
    if (!exe.empty() && std::getenv("BASIN_EXE") == nullptr) ::setenv("BASIN_EXE", exe.c_str(), 1);
    if (keep_fd > 2) ::fcntl(keep_fd, F_SETFD, 0);  // no close-on-exec for the output
    if (quiet) {
      std::FILE* null = std::fopen("/dev/null", "w");
      if (null != nullptr) {
        ::dup2(fileno(null), 1);
        ::dup2(fileno(null), 2);
      }
    }
    std::vector<char*> a;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    ::_exit(127);
  }
  // The child gets the signals this process gets (it may also get them from the terminal: the
  // same process group), and this process waits for it: no child outlives basin.
  forward_signals_to(pid);
  if (stop_flag().load()) ::kill(pid, stop_signal() != 0 ? stop_signal() : SIGINT);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      forward_signals_to(0);
      return -1;
    }
  }
  forward_signals_to(0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

}  // namespace

int run_python_module(const std::string& module, const std::vector<std::string>& args,
                      int keep_fd) {
  stop_on_signals();
  // The package: this build's source tree (and its compiled extension), else an installed one.
  std::string pythonpath;
  const fs::path src = fs::path(BASIN_SOURCE_DIR) / "python";
  std::error_code ec;
  if (fs::is_regular_file(src / "basin" / "__init__.py", ec)) pythonpath = src.string();
#ifdef BASIN_PYTHON_BUILD_DIR
  // The build's python/ holds basin._core (for .partial journals); it goes first so that its
  // package (links to the same sources) brings the extension along.
  if (fs::is_directory(BASIN_PYTHON_BUILD_DIR, ec))
    pythonpath = std::string(BASIN_PYTHON_BUILD_DIR) + (pythonpath.empty() ? "" : ":" + pythonpath);
#endif
  std::vector<std::string> tried;
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("BASIN_PYTHON"); env != nullptr && *env) {
    candidates.emplace_back(env);
  } else {
    candidates.emplace_back("/usr/bin/python3");
    candidates.push_back(find_on_path("python3"));
  }
  for (const std::string& py : candidates) {
    if (!is_executable(py)) {
      if (!py.empty()) tried.push_back(py + " (not executable)");
      continue;
    }
    const int probe =
        spawn({py, "-c", "import numpy, h5py, matplotlib, pandas, basin.report"}, pythonpath, true);
    if (stop_flag().load()) throw Interrupted(fmt::format("{} stopped", module));
    if (probe != 0) {
      tried.push_back(py + " (cannot import numpy, h5py, matplotlib, pandas or basin)");
      continue;
    }
    std::vector<std::string> argv = {py, "-m", module};
    argv.insert(argv.end(), args.begin(), args.end());
    const int rc = spawn(argv, pythonpath, false, keep_fd);
    if (stop_flag().load()) throw Interrupted(fmt::format("{} stopped", module));
    if (rc < 0) throw RuntimeFailure(fmt::format("cannot start {}", py));
    return rc > 3 ? 3 : rc;
  }
  std::string list;
  for (const auto& t : tried) list += "\n  " + t;
  throw RuntimeFailure(fmt::format(
      "no usable Python for `{}`; tried:{}\ninstall the packages (Debian: apt-get install "
      "python3-numpy python3-h5py python3-matplotlib python3-pandas), or set BASIN_PYTHON to an "
      "interpreter that has them and the basin package (pip install ./python)",
      module, list.empty() ? std::string("\n  (none found)") : list));
}

// FILE with the suffix .html, report's default output (as python/basin/report.py names it).
std::string default_report_path(const std::string& file) {
  return fs::path(file).replace_extension(".html").string();
}

void add_report_command(CLI::App& app, int& exit_code) {
  struct Args {
    std::string file, output, format = "png";
    bool overwrite = false, static_figures = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "report",
      "Write one self-contained HTML report of a results file: every parameter the study set, "
      "outcomes with CIs, sweep curves with CI bands and thresholds, basin maps, census, the "
      "CDFs of pointing, torque, saturation and settle time with the requirements, the "
      "requirements verdict, what drives failure, provenance (needs Python with numpy, h5py, "
      "matplotlib, pandas; interactive figures with plotly; docs/PYTHON.md).");
  cmd->add_option("file", args->file, "results file (HDF5) or .partial journal")->required();
  cmd->add_option("-o,--output", args->output,
                  "HTML file (default: FILE with suffix .html); - writes it to stdout")
      ->check(not_empty());
  cmd->add_option("--format", args->format, "static figures embedded as png or svg")
      ->check(CLI::IsMember({"png", "svg"}));
  cmd->add_flag("--static", args->static_figures,
                "static figures only (matplotlib), even when plotly is installed");
  cmd->add_flag("--overwrite", args->overwrite, "replace an existing HTML file");
  cmd->callback([args, &exit_code] {
    require_results_file(args->file);  // exit 2, as for every command that reads results
    // The HTML file is claimed here, before Python starts, and Python writes into its
    // temporary; only a complete report is renamed into place (io/output_file.hpp).
    const std::string out = args->output.empty() ? default_report_path(args->file) : args->output;
    OutputFile html = claim_output_file(
        out, "HTML report",
        args->output.empty() ? "-o (the default is FILE with suffix .html)" : "-o", args->overwrite,
        {args->file}, /*allow_stdout=*/true);
    const int fd = html.open();
    std::vector<std::string> argv = {args->file, "--format", args->format, "-o", out};
    argv.insert(argv.end(), {"--output-fd", std::to_string(fd)});
    if (args->static_figures) argv.emplace_back("--static");
    exit_code = run_python_module("basin.report", argv, fd);
    if (exit_code != 0) return;  // the temporary is removed with `html`
    html.commit();
    if (!html.to_stdout()) fmt::print("{}\n", out);
  });
}

}  // namespace basin::cli
