// The resolved study config: a StudyConfig written back as TOML with every default spelled out,
// so that a results file says exactly what was run even when its raw config relied on
// defaults (root attribute `config_resolved`, docs/RESULTS.md). Parsing the text gives a
// config whose every run is bit-identical to the original's (tests/io/test_config_writer.cpp).
#pragma once

#include <string>

#include "model/config.hpp"

namespace basin {

// The TOML text of `cfg`: one section per table of a study file, every key the reader accepts
// with its value (defaults included), numbers in shortest round-trip form. Keys whose default
// is not a number are written as comments: convergence.window when it is one orbit, the
// default basin maps (chosen from the data when a study gives none).
std::string resolved_config_toml(const StudyConfig& cfg);

}  // namespace basin
