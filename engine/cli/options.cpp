#include "cli/options.hpp"

#include <fmt/core.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>

#include "cli/commands.hpp"
#include "cli/signals.hpp"

namespace basin::cli {

CLI::Option* add_threads_option(CLI::App* cmd, int& threads) {
  return cmd->add_option("-j,--threads", threads, "worker threads (default: all cores)")
      ->check(integer_in(1, 4096));
}

CLI::Validator integer_in(std::uint64_t lo, std::uint64_t hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        std::uint64_t v = 0;
        const char* b = text.data();
        const char* e = b + text.size();
        const auto [p, ec] = std::from_chars(b, e, v);
        const bool digits = !text.empty() && text[0] >= '0' && text[0] <= '9';
        if (!digits || ec != std::errc() || p != e || v < lo || v > hi)
          return fmt::format("'{}' is not an integer in [{}, {}]",
                             text.size() > 40 ? text.substr(0, 40) + "..." : text, lo, hi);
        return "";
      },
      fmt::format("INT in [{}, {}]", lo, hi));
}

CLI::Validator number_in(double lo, double hi, bool open) {
  return CLI::Validator(
      [lo, hi, open](std::string& text) -> std::string {
        double v = 0.0;
        const char* b = text.data();
        const char* e = b + text.size();
        const auto [p, ec] = std::from_chars(b, e, v);
        const bool inside = open ? (v > lo && v < hi) : (v >= lo && v <= hi);
        if (text.empty() || ec != std::errc() || p != e || !std::isfinite(v) || !inside)
          return fmt::format("'{}' is not a number in {}{:g}, {:g}{}",
                             text.size() > 40 ? text.substr(0, 40) + "..." : text, open ? "(" : "[",
                             lo, hi, open ? ")" : "]");
        return "";
      },
      fmt::format("NUMBER in {}{:g}, {:g}{}", open ? "(" : "[", lo, hi, open ? ")" : "]"));
}

CLI::Validator not_empty() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        return text.empty() ? std::string("an empty value names nothing; give one") : "";
      },
      "NOT EMPTY");
}

CLI::Option* add_quiet_flag(CLI::App* cmd, bool& quiet) {
  return cmd->add_flag("-q,--quiet", quiet, "no progress output on stderr");
}

CLI::Option* add_junit_option(CLI::App* cmd, std::string& path, bool& overwrite) {
  cmd->add_flag("--overwrite", overwrite, "let --junit replace an existing file");
  return cmd
      ->add_option("--junit", path,
                   "also write the verdicts as JUnit XML to FILE (for Jenkins, GitLab CI)")
      ->check(not_empty());
}

OutputFile claim_output_file(const std::string& path, const std::string& what,
                             const std::string& option, bool overwrite,
                             const std::vector<std::string>& inputs, bool allow_stdout) {
  stop_on_signals();
  OutputRules rules;
  rules.what = what;
  rules.option = option;
  rules.overwrite = overwrite;
  rules.allow_stdout = allow_stdout;
  rules.inputs = inputs;
  rules.stop = &stop_flag();
  return OutputFile::claim(path, rules);
}

OutputFile claim_junit(const std::string& path, bool overwrite,
                       const std::vector<std::string>& inputs) {
  if (path.empty()) return {};
  return claim_output_file(path, "JUnit report", "--junit", overwrite, inputs);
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

void write_junit(OutputFile& out, const std::string& suite, const std::vector<JUnitCase>& cases) {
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
  out.open();
  out.write(x);
  out.commit();
}

}  // namespace basin::cli
