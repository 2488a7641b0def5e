#include "io/config_writer.hpp"

#include <fmt/format.h>

#include <map>
#include <string>
#include <vector>

#include "io/config_schema.hpp"

namespace basin {

namespace {

// Sections in the order of a study file; a section's lines in the order of its keys.
struct Writer {
  std::vector<std::pair<std::string, std::vector<std::string>>> sections;
  std::vector<std::string>& section(const std::string& name) {
    for (auto& [n, lines] : sections)
      if (n == name) return lines;
    return sections.emplace_back(name, std::vector<std::string>{}).second;
  }
};

}  // namespace

std::string resolved_config_toml(const StudyConfig& c) {
  Writer w;
  std::string after;  // the array of tables [[basin_map]], after every section
  // A dotted key (torque_periodic.amplitude) goes into an inline table of its head, written
  // where its first key would be.
  std::map<std::string, std::string> inline_tables;  // "section.head" → "k = v, ..."
  std::map<std::string, std::size_t> inline_line;    // where in its section it goes
  for (const KeyDecl& d : config_schema()) {
    const std::optional<std::string> value = d.write ? d.write(c) : std::nullopt;
    if (d.section.empty()) {
      after += value ? *value : d.unset ? "\n# " + d.unset(c) + "\n" : std::string();
      continue;
    }
    std::vector<std::string>& lines = w.section(d.section);
    if (!value) {
      if (d.unset) lines.push_back("# " + d.unset(c));
      continue;
    }
    const std::size_t dot = d.key.find('.');
    if (dot == std::string::npos) {
      lines.push_back(d.key + " = " + *value);
      continue;
    }
    const std::string head = d.section + "." + d.key.substr(0, dot);
    std::string& t = inline_tables[head];
    if (t.empty()) {
      inline_line[head] = lines.size();
      lines.push_back(d.key.substr(0, dot));
    }
    t += (t.empty() ? "" : ", ") + d.key.substr(dot + 1) + " = " + *value;
  }
  for (const auto& [head, body] : inline_tables) {
    const std::string section = head.substr(0, head.find('.'));
    std::string& line = w.section(section)[inline_line[head]];
    line += " = { " + body + " }";
  }
  std::string out = fmt::format(
      "# The resolved config of study \"{}\": every key with the value the run used, defaults "
      "included.\n",
      c.name);
  for (const auto& [name, lines] : w.sections) {
    if (lines.empty()) continue;
    out += "\n[" + name + "]\n";
    for (const std::string& l : lines) out += l + "\n";
  }
  return out + after;
}

}  // namespace basin
