// The study-config reader (docs/MODEL.md#study-config): TOML text → a validated StudyConfig.
// This is the edge where user input is checked once; everything inside trusts its result.
// Syntax, types and each value's own range are checked here as the text is read, one parser
// per section; what needs more than one value or the sampler is io/validate.hpp's.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "model/config.hpp"

namespace basin {

// The largest config text basin reads (16 MiB): a study config is a few kilobytes, and a
// bound keeps /dev/zero or an endless pipe from filling the memory.
inline constexpr std::size_t kMaxConfigBytes = std::size_t{16} << 20;

// Parses and validates a study. Throws ConfigError (model/config.hpp) whose what() is
// "FILE:LINE:COLUMN: key `a.b`: what is wrong; what to do". This is the reader of the configs
// stored in results files, which still read when written before a later rule (the required
// target, the units check of an SI orbit's defaults).
StudyConfig parse_study_config(std::string_view toml_text, const std::string& source_path);
// The same with every rule of a study file a user gives: what read_study_config applies, for
// other entry points of user configs (the Python package's basin.simulate).
StudyConfig parse_user_study_config(std::string_view toml_text, const std::string& source_path);

// Reads the file (at most kMaxConfigBytes) and parses it with the rules of a user's study file;
// an I/O error is a ConfigError naming the file. The path "-" reads the config from stdin
// (named "<stdin>" in messages).
StudyConfig read_study_config(const std::string& path);

// Reads the case table at PATH ([cases] file of a stored config, resolved by the caller) into
// cfg.cases and checks it against the study, as the reader of a study file does
// (docs/MODEL.md#case-tables); with `expected_sha256`, refuses a table whose content hash
// differs (a table changed since the study ran). Throws ConfigError naming the file, row and
// column.
void load_case_table(StudyConfig& cfg, const std::string& path,
                     const std::string& expected_sha256 = "");

// Every dotted key the reader accepts ("study.name", ..., the perturbations' keys, and
// "basin_map" for the array of map tables); io/config_fields.hpp must have a row for each.
std::vector<std::string> config_reader_keys();

// Whether `name` may be a [study] name (1 to 200 letters, digits, '_', '.', '-'; not "." or
// ".."): it names the study's output file.
bool is_study_name(const std::string& name);

// A human-readable multi-line summary of what the study would run, for `basin validate`.
std::string describe_study(const StudyConfig& cfg);

// Whether the final window judges the study's runs (run/run.hpp, uses_window_rule: the rule
// says so, or under "auto" the loop is noisy or periodically forced), judged on sample 0 of the
// study without its sweep, the lowest eccentricity of an eccentricity sweep. The dwell then
// plays no part in a verdict, and describe_study does not show it.
bool judged_by_window(const StudyConfig& cfg);

}  // namespace basin
