#include "io/case_table.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <system_error>
#include <vector>

#include "io/h5.hpp"
#include "model/config.hpp"

namespace basin {

namespace {

constexpr std::array<std::uint32_t, 64> kSha256K = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

std::uint32_t rotr(std::uint32_t x, int n) {
  return (x >> n) | (x << (32 - n));
}

// One 64-byte block into the state h (FIPS 180-4, 6.2.2).
void sha256_block(std::array<std::uint32_t, 8>& h, const unsigned char* p) {
  std::array<std::uint32_t, 64> w{};
  for (int t = 0; t < 16; ++t)
    w[t] = std::uint32_t{p[4 * t]} << 24 | std::uint32_t{p[4 * t + 1]} << 16 |
           std::uint32_t{p[4 * t + 2]} << 8 | std::uint32_t{p[4 * t + 3]};
  for (int t = 16; t < 64; ++t) {
    const std::uint32_t s0 = rotr(w[t - 15], 7) ^ rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
    const std::uint32_t s1 = rotr(w[t - 2], 17) ^ rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
    w[t] = w[t - 16] + s0 + w[t - 7] + s1;
  }
  std::array<std::uint32_t, 8> v = h;
  for (int t = 0; t < 64; ++t) {
    const std::uint32_t S1 = rotr(v[4], 6) ^ rotr(v[4], 11) ^ rotr(v[4], 25);
    const std::uint32_t ch = (v[4] & v[5]) ^ (~v[4] & v[6]);
    const std::uint32_t t1 = v[7] + S1 + ch + kSha256K[t] + w[t];
    const std::uint32_t S0 = rotr(v[0], 2) ^ rotr(v[0], 13) ^ rotr(v[0], 22);
    const std::uint32_t maj = (v[0] & v[1]) ^ (v[0] & v[2]) ^ (v[1] & v[2]);
    for (int i = 7; i > 0; --i) v[i] = v[i - 1];
    v[4] += t1;
    v[0] = t1 + S0 + maj;
  }
  for (int i = 0; i < 8; ++i) h[i] += v[i];
}

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw ConfigError(fmt::format("{}: {}", path, what));
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    fail(path, fmt::format("cannot open the case table ([cases] file): {}; check the path",
                           std::strerror(errno)));
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    out.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) return out;
    start = comma + 1;
  }
}

void add_columns(CaseTable& t, const std::vector<std::string_view>& names, std::size_t line) {
  for (std::string_view n : names) {
    const std::string where = line ? fmt::format("line {}: ", line) : std::string();
    if (n.empty())
      fail(t.path, fmt::format("{}a column has no name; name every column by its dotted key, "
                               "e.g. control.K",
                               where));
    if (t.column(n))
      fail(t.path, fmt::format("{}column {} appears twice; give each key one column", where, n));
    t.columns.emplace_back(n);
  }
}

// "row R (line L), column C": where a cell is.
std::string cell_at(std::size_t row, std::size_t line, const std::string& column) {
  return line ? fmt::format("row {} (line {}), column {}", row, line, column)
              : fmt::format("row {}, column {}", row, column);
}

double cell_value(const CaseTable& t, std::string_view cell, std::size_t row, std::size_t line,
                  std::size_t col) {
  const std::string& name = t.columns[col];
  if (cell.empty())
    fail(t.path, fmt::format("{}: missing cell; every row gives every column a value",
                             cell_at(row, line, name)));
  double v = 0.0;
  const char* end = cell.data() + cell.size();
  const char* first = cell.data() + (cell.front() == '+' ? 1 : 0);
  const auto [ptr, ec] = std::from_chars(first, end, v);
  if (ec != std::errc() || ptr != end)
    fail(t.path, fmt::format("{}: \"{}\" is not a number; write a decimal number such as 0.25",
                             cell_at(row, line, name), cell));
  if (!std::isfinite(v))
    fail(t.path, fmt::format("{}: {} is not a finite number; give a finite value",
                             cell_at(row, line, name), cell));
  return v;
}

void parse_csv(CaseTable& t, std::string_view text) {
  std::size_t line_no = 0;
  bool header = false;
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    const std::string_view line = trim(text.substr(0, nl));
    text = nl == std::string_view::npos ? std::string_view() : text.substr(nl + 1);
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> cells = split(line);
    if (!header) {
      add_columns(t, cells, line_no);
      header = true;
      continue;
    }
    const std::size_t row = t.rows;
    if (cells.size() > t.columns.size())
      fail(t.path, fmt::format("row {} (line {}): has {} cells, but the header names {} columns; "
                               "give one value per column",
                               row, line_no, cells.size(), t.columns.size()));
    for (std::size_t c = 0; c < t.columns.size(); ++c)
      t.cells.push_back(
          cell_value(t, c < cells.size() ? cells[c] : std::string_view(), row, line_no, c));
    ++t.rows;
  }
  if (!header) fail(t.path, "holds no header line; the first line names the columns' keys");
}

void parse_hdf5(CaseTable& t) {
  try {
    const h5::ErrorSilencer quiet;
    const h5::Handle file = h5::open_file_readonly(t.path);
    const h5::Handle root = h5::open_group(file.get(), "/");
    std::vector<std::vector<double>> cols;
    for (const std::string& name : h5::member_names(root.get())) {
      const h5::Handle d = h5::open_dataset(root.get(), name);
      const std::vector<hsize_t> shape = h5::dataset_shape(d.get());
      const H5T_class_t cls = h5::dataset_class(d.get());
      if (shape.size() != 1 || (cls != H5T_FLOAT && cls != H5T_INTEGER))
        fail(t.path, fmt::format("column {}: is not a one-dimensional numeric dataset; store one "
                                 "float64 value per row",
                                 name));
      add_columns(t, {name}, 0);
      cols.emplace_back(static_cast<std::size_t>(shape[0]));
      h5::read_rows(d.get(), H5T_NATIVE_DOUBLE, 0, shape[0], cols.back().data());
    }
    if (cols.empty()) fail(t.path, "holds no dataset; store one dataset per column");
    std::size_t rows = cols[0].size();
    for (const auto& c : cols) rows = std::max(rows, c.size());
    t.rows = rows;
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t c = 0; c < cols.size(); ++c) {
        if (r >= cols[c].size())
          fail(t.path, fmt::format("{}: missing cell (the column has {} rows, others {}); every "
                                   "column needs a value for every row",
                                   cell_at(r, 0, t.columns[c]), cols[c].size(), rows));
        if (!std::isfinite(cols[c][r]))
          fail(t.path, fmt::format("{}: {} is not a finite number; give a finite value",
                                   cell_at(r, 0, t.columns[c]), cols[c][r]));
        t.cells.push_back(cols[c][r]);
      }
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    fail(t.path, fmt::format("cannot read the case table as HDF5 ({}); write it with one "
                             "dataset per column, or as CSV",
                             e.what()));
  }
}

bool is_hdf5_name(const std::string& path) {
  for (const char* ext : {".h5", ".hdf5"}) {
    const std::size_t n = std::strlen(ext);
    if (path.size() > n && path.compare(path.size() - n, n, ext) == 0) return true;
  }
  return false;
}

}  // namespace

std::string sha256_hex(std::string_view bytes) {
  std::array<std::uint32_t, 8> h = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                    0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  std::string tail(bytes.substr(bytes.size() / 64 * 64));
  for (std::size_t i = 0; i + 64 <= bytes.size(); i += 64)
    sha256_block(h, reinterpret_cast<const unsigned char*>(bytes.data() + i));
  const std::uint64_t bits = static_cast<std::uint64_t>(bytes.size()) * 8;
  tail.push_back(static_cast<char>(0x80));
  while (tail.size() % 64 != 56) tail.push_back('\0');
  for (int i = 7; i >= 0; --i) tail.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
  for (std::size_t i = 0; i < tail.size(); i += 64)
    sha256_block(h, reinterpret_cast<const unsigned char*>(tail.data() + i));
  std::string out;
  for (std::uint32_t word : h) out += fmt::format("{:08x}", word);
  return out;
}

CaseTable read_case_table(const std::string& path) {
  CaseTable t;
  t.path = path;
  const std::string bytes = read_bytes(path);
  t.sha256 = sha256_hex(bytes);
  if (is_hdf5_name(path)) {
    parse_hdf5(t);
  } else {
    parse_csv(t, bytes);
  }
  if (t.rows == 0) fail(path, "holds no rows; give one row per run");
  return t;
}

}  // namespace basin
