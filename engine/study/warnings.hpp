// What `basin validate` warns about (docs/MODEL.md#units, #outcomes): criteria that are legal but
// implausible for the orbit, and criteria that the loop's own time scales defeat — a slowest
// linear mode at the target that outlasts the horizon or the final window, a window shorter than
// the loop's forcing period. `basin run` stores them in the results file (root attribute
// `warnings`), and `inspect --json` and the report show them.
#pragma once

#include <string>
#include <vector>

#include "study/plan.hpp"

namespace basin {

// Every warning for the study, one complete sentence each (without the file name). plan_study
// stores them in the plan's results metadata (StudyPlan::meta.warnings, one per line).
std::vector<std::string> study_warnings(const StudyPlan& plan);

}  // namespace basin
