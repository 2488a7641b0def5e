#include "cli/options.hpp"

#include <fmt/core.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "cli/commands.hpp"

namespace basin::cli {

CLI::Option* add_threads_option(CLI::App* cmd, int& threads) {
  return cmd->add_option("-j,--threads", threads, "worker threads (default: all cores)")
      ->check(CLI::Range(1, 4096));
}

CLI::Option* add_quiet_flag(CLI::App* cmd, bool& quiet) {
  return cmd->add_flag("-q,--quiet", quiet, "no progress output on stderr");
}

CLI::Option* add_junit_option(CLI::App* cmd, std::string& path) {
  return cmd->add_option("--junit", path,
                         "also write the verdicts as JUnit XML to FILE (for Jenkins, GitLab CI)");
}

void add_version_flags(CLI::App& app, const std::string& version) {
  app.set_version_flag("--version", version);
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    sub->set_version_flag("--version", version);
}

void require_results_file(const std::string& path) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(st))
    throw UsageError(
        fmt::format("{}: no such results file; check the path (a results file is "
                    "what `basin run` writes, results/<name>.h5 by default)",
                    path));
  if (std::filesystem::is_directory(st))
    throw UsageError(
        fmt::format("{}: is a directory, not a results file; give the path of a .h5 file", path));
}

ResultsReader open_results_file(const std::string& path) {
  require_results_file(path);
  try {
    return ResultsReader(path);
  } catch (const std::exception& e) {
    throw RuntimeFailure(e.what());
  }
}

std::string xml_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += (static_cast<unsigned char>(c) < 0x20 && c != '\n' && c != '\t') ? '?' : c;
    }
  }
  return out;
}

void write_junit(const std::string& path, const std::string& suite,
                 const std::vector<JUnitCase>& cases) {
  std::size_t failures = 0, skipped = 0;
  for (const JUnitCase& c : cases) {
    failures += !c.skipped && c.failure.has_value();
    skipped += c.skipped;
  }
  std::string x = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x += fmt::format("<testsuites name=\"basin\" tests=\"{}\" failures=\"{}\" skipped=\"{}\">\n",
                   cases.size(), failures, skipped);
  x += fmt::format(
      "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"{}\">\n",
      xml_escape(suite), cases.size(), failures, skipped);
  for (const JUnitCase& c : cases) {
    x += fmt::format("    <testcase classname=\"{}\" name=\"{}\">\n", xml_escape(c.classname),
                     xml_escape(c.name));
    if (c.skipped) {
      x += fmt::format("      <skipped message=\"{}\"/>\n", xml_escape(c.detail));
    } else if (c.failure) {
      x += fmt::format("      <failure message=\"{}\" type=\"failure\">{}</failure>\n",
                       xml_escape(*c.failure), xml_escape(c.detail));
    } else if (!c.detail.empty()) {
      x += fmt::format("      <system-out>{}</system-out>\n", xml_escape(c.detail));
    }
    x += "    </testcase>\n";
  }
  x += "  </testsuite>\n</testsuites>\n";
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr)
    throw RuntimeFailure(
        fmt::format("{}: cannot write the JUnit report: {}", path, std::strerror(errno)));
  const bool wrote = std::fwrite(x.data(), 1, x.size(), f) == x.size();
  const int err = errno;
  const bool closed = std::fclose(f) == 0;
  if (!wrote || !closed)
    throw RuntimeFailure(fmt::format("{}: cannot write the JUnit report: {}", path,
                                     std::strerror(wrote ? errno : err)));
}

}  // namespace basin::cli
