// What `basin falsify` writes (docs/MODEL.md#falsify): the /falsify table of its report, and
// its worst design as a ready study whose `basin run` makes exactly the fresh runs. In the study
// layer so that every entry point (the CLI, the Python package) writes the same.
#pragma once

#include <string>

#include "model/config.hpp"
#include "model/table.hpp"
#include "study/falsify.hpp"

namespace basin {

// /falsify: one row per design in report order, the worst design's fresh estimate as
// attributes (docs/RESULTS.md).
Table falsify_table(const FalsifyReport& rep, const StudyConfig& cfg);

// The study of the worst design: `cfg` with the design's fixed principal moments (no
// misalignment), its n, m, K and kd, the exact model, no [sweep] and default [falsify], and the
// fresh estimate's samples and seed, named `name`.
StudyConfig worst_design_config(const FalsifyReport& rep, const StudyConfig& cfg,
                                const std::string& name);

// That study as TOML: comments saying where it comes from (`command`) and what was found, then
// its resolved config (io/config_writer.hpp, every default written out).
std::string worst_design_study(const FalsifyReport& rep, const StudyConfig& cfg,
                               const std::string& name, const std::string& command);

}  // namespace basin
