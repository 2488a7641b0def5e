// The per-run metrics of a results file (model/metrics.hpp) as columns, one value per sample
// in SI units, and the per-row orbit period the unit "orbit" of a bound stands for.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/metrics.hpp"

namespace basin {

class ResultsReader;

struct MetricColumn {
  const MetricDecl* decl = nullptr;
  std::vector<double> values;  // per /samples row [SI]; NaN where the metric is not defined
};

// Every metric of metric_decls() the file stores, in that order (a file of an older format,
// or of a plant without wheels, lacks some: they are left out). Throws std::runtime_error
// naming the dataset when a column is shorter than /samples.
std::vector<MetricColumn> read_metric_columns(const ResultsReader& r, std::size_t rows);

// The column of that metric, or nullptr.
const MetricColumn* find_column(const std::vector<MetricColumn>& columns, const std::string& name);

// One orbit, 2π/ω0 [s], of sweep row `sweep_index` (the swept value when the sweep is over
// orbit.omega0).
double orbit_period(const StudyConfig& cfg, std::size_t sweep_index);

// The values of `column` in the rows whose sweep_index is `row`.
std::vector<double> row_values(const MetricColumn& column,
                               const std::vector<std::int64_t>& sweep_index, std::size_t row);

}  // namespace basin
