// A case table ([cases] file, docs/MODEL.md#case-tables): one row per run of a study, one column
// per dotted key, each cell the value that key takes in that run. Read once per study
// (io/case_table.hpp reads the file, io/config_reader.cpp checks it against the study) and kept
// in memory as rows × columns doubles; draw_sample (study/sample.cpp) takes the fixed keys of
// sample i from row i and draws everything else as usual.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace basin {

struct CaseTable {
  std::string path;                  // the file as read (resolved against the study file)
  std::string sha256;                // of the file's bytes, lower-case hex
  std::vector<std::string> columns;  // dotted keys, e.g. "plant.inertia.x", "control.K"
  std::size_t rows = 0;
  std::vector<double> cells;  // row-major, rows × columns.size()

  double at(std::size_t row, std::size_t col) const { return cells[row * columns.size() + col]; }
  std::optional<std::size_t> column(std::string_view key) const {
    for (std::size_t c = 0; c < columns.size(); ++c)
      if (columns[c] == key) return c;
    return std::nullopt;
  }
};

// The drawn keys of a sample a table may fix, in the order of study/sample.hpp's DrawnKey (a
// static_assert there keeps the two in step): the dotted key and whether it is a 3-vector (its
// columns are KEY.x, KEY.y, KEY.z).
struct CaseDrawnKey {
  const char* key;
  bool is_vector;
};
inline constexpr std::array<CaseDrawnKey, 11> kCaseDrawnKeys = {{
    {"plant.inertia", true},
    {"plant.inertia_misalignment_deg", false},
    {"plant.wheel_inertia", true},
    {"plant.wheel_momentum0", true},
    {"control.model_inertia", true},
    {"control.K", false},
    {"control.K_rel", false},
    {"control.kd", false},
    {"control.kp", false},
    {"initial.omega_rel", true},
    {"plant.inertia_products", true},
}};

// The initial attitude as a unit quaternion q = (w, x, y, z) (model/so3.hpp), in four columns.
inline constexpr std::array<const char*, 4> kCaseAttitudeColumns = {
    "initial.attitude.q0", "initial.attitude.q1", "initial.attitude.q2", "initial.attitude.q3"};

}  // namespace basin
