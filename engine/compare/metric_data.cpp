#include "compare/metric_data.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "io/results_file.hpp"

namespace basin {

std::vector<MetricColumn> read_metric_columns(const ResultsReader& r, std::size_t rows) {
  std::vector<MetricColumn> out;
  for (const MetricDecl& d : metric_decls()) {
    const std::string ds = std::string("/samples/") + d.field;
    if (!r.exists(ds)) continue;
    const std::vector<double> raw = r.read_f64(ds);
    const std::size_t width = d.component < 0 ? 1 : 3;
    if (raw.size() != rows * width)
      throw std::runtime_error(
          fmt::format("{}: {} has {} values, expected {} ({} rows x {}); the "
                      "file is damaged",
                      r.path(), ds, raw.size(), rows * width, rows, width));
    MetricColumn c;
    c.decl = &d;
    c.values.resize(rows);
    for (std::size_t i = 0; i < rows; ++i) {
      if (d.component < 0) {
        c.values[i] = raw[i];
      } else if (d.component == kMaxOverAxes) {
        c.values[i] = std::max({raw[3 * i], raw[3 * i + 1], raw[3 * i + 2]});
      } else {
        c.values[i] = raw[3 * i + static_cast<std::size_t>(d.component)];
      }
    }
    out.push_back(std::move(c));
  }
  return out;
}

const MetricColumn* find_column(const std::vector<MetricColumn>& columns, const std::string& name) {
  for (const MetricColumn& c : columns)
    if (name == c.decl->name) return &c;
  return nullptr;
}

double orbit_period(const StudyConfig& cfg, std::size_t sweep_index) {
  double omega0 = cfg.omega0;
  if (cfg.sweep && cfg.sweep->parameter == SweepParameter::omega0 &&
      sweep_index < cfg.sweep->values.size())
    omega0 = cfg.sweep->values[sweep_index];
  return kTwoPi / omega0;
}

std::vector<double> row_values(const MetricColumn& column,
                               const std::vector<std::int64_t>& sweep_index, std::size_t row) {
  std::vector<double> out;
  for (std::size_t i = 0; i < column.values.size(); ++i)
    if (static_cast<std::size_t>(sweep_index[i]) == row) out.push_back(column.values[i]);
  return out;
}

}  // namespace basin
