// A table of a results file: a group of columns (datasets, first dimension = row) and
// attributes. The study layer builds them from records, io/ writes and reads them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace basin {

using AttrValue = std::variant<std::int64_t, double, std::string>;
struct Attr {
  std::string name;
  AttrValue value;
};

// One dataset of a table; exactly one of f64 / i64 is used (i64 when it is non-empty; a
// column with no rows is stored as f64 unless `integer` is set).
struct Column {
  std::string name;
  std::vector<double> f64;
  std::vector<std::int64_t> i64;
  std::vector<std::size_t> shape;  // full shape, first dim = rows; empty → {size}
  std::string units;               // "" → no units attribute
  std::string description;         // "" → no description attribute
  bool integer = false;            // dtype of an empty column
  std::vector<Attr> attrs;         // further attributes of the dataset

  bool is_integer() const { return integer || !i64.empty(); }
};

// A group of columns and/or attributes, e.g. "/equilibria", "/summary" (attrs only),
// "/basin_maps/err_n0" (intermediate groups are created).
struct Table {
  std::string group;
  std::vector<Column> columns;
  std::vector<Attr> attrs;
};

}  // namespace basin
