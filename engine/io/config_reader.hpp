// The study-config reader (SPEC §3): TOML text → a validated StudyConfig. This is the edge
// where user input is checked once (STYLE principle 6); everything inside trusts its result.
#pragma once

#include <string>
#include <string_view>

#include "model/config.hpp"

namespace basin {

// Parses and validates a study. Throws ConfigError (engine/study/config.hpp) whose what() is
// "FILE:LINE:COLUMN: key `a.b`: what is wrong; what to do".
StudyConfig parse_study_config(std::string_view toml_text, const std::string& source_path);

// Reads the file and parses it; an I/O error is a ConfigError naming the file.
StudyConfig read_study_config(const std::string& path);

// A human-readable multi-line summary of what the study would run, for `basin validate`.
std::string describe_study(const StudyConfig& cfg);

}  // namespace basin
