// Reading a case table file (docs/MODEL.md#case-tables): CSV or HDF5 into a CaseTable
// (model/cases.hpp), with its content hash. This checks the file on its own: every cell a finite
// number, none missing, no column twice. What the columns mean and the range of each value are
// checked against the study by io/config_reader.cpp.
#pragma once

#include <string>
#include <string_view>

#include "model/cases.hpp"

namespace basin {

// SHA-256 of `bytes` as 64 lower-case hex digits (FIPS 180-4), what `sha256sum` prints.
std::string sha256_hex(std::string_view bytes);

// Reads PATH: a `.h5`/`.hdf5` file holds one one-dimensional numeric dataset per column in its
// root group, named by the column's key; any other file is CSV: a header line of keys, then one
// line of comma-separated numbers per row (blank lines and lines starting with '#' are skipped).
// Throws ConfigError naming the file and, for a bad cell, its row (0-based, the sample index;
// for CSV also the line) and column.
CaseTable read_case_table(const std::string& path);

}  // namespace basin
