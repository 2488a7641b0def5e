// h5::filter_chunk: the chunks the results writer compresses itself. Each must be a zlib stream
// that inflates to exactly the shuffled rows (so every HDF5 reader reads the rows back), with
// the byte planes that look random stored rather than deflated, and those that do not deflated.
#include <hdf5.h>
#include <zlib.h>

#include <catch2/catch.hpp>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "io/h5.hpp"
#include "support/scratch.hpp"

using namespace basin;

namespace {

constexpr std::size_t kRows = 4096;

h5::ChunkLayout layout_of(std::size_t type_size, std::size_t width = 1) {
  h5::ChunkLayout c;
  c.direct = true;
  c.chunk_rows = kRows;
  c.type_size = type_size;
  c.row_bytes = type_size * width;
  c.deflate_level = 1;
  return c;
}

// The rows' bytes shuffled as HDF5's shuffle filter does (the padding of a partial chunk zero).
std::vector<unsigned char> shuffled(const h5::ChunkLayout& c, const void* rows, std::size_t n) {
  const std::size_t bytes = c.chunk_rows * c.row_bytes, s = c.type_size, elems = bytes / s;
  std::vector<unsigned char> out(bytes, 0);
  const auto* in = static_cast<const unsigned char*>(rows);
  for (std::size_t i = 0; i < n * c.row_bytes / s; ++i)
    for (std::size_t b = 0; b < s; ++b) out[b * elems + i] = in[i * s + b];
  return out;
}

std::vector<unsigned char> inflated(const std::vector<unsigned char>& z, std::size_t bytes) {
  std::vector<unsigned char> out(bytes + 1);
  uLongf n = static_cast<uLongf>(out.size());
  REQUIRE(uncompress(out.data(), &n, z.data(), static_cast<uLong>(z.size())) == Z_OK);
  out.resize(n);
  return out;
}

std::vector<double> uniform_doubles(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> v(n);
  for (double& x : v) x = u(gen);
  return v;
}

}  // namespace

TEST_CASE("filter_chunk: random doubles are stored but for their exponents, and inflate exactly") {
  const h5::ChunkLayout c = layout_of(sizeof(double), 3);
  const std::vector<double> v = uniform_doubles(3 * kRows, 7);
  const std::vector<unsigned char> z =
      h5::filter_chunk(c, reinterpret_cast<const unsigned char*>(v.data()), kRows);
  const std::size_t bytes = kRows * c.row_bytes;
  CHECK(inflated(z, bytes) == shuffled(c, v.data(), kRows));
  // Six of the eight planes are uniform random bytes: stored, they cost 6/8 of the chunk and a
  // few header bytes; the sign-and-exponent planes deflate. Deflating everything would gain
  // almost nothing over that.
  CHECK(z.size() < bytes * 15 / 16);
  CHECK(z.size() > bytes * 6 / 8);
  std::vector<unsigned char> all(compressBound(static_cast<uLong>(bytes)));
  uLongf all_n = static_cast<uLongf>(all.size());
  const std::vector<unsigned char> sh = shuffled(c, v.data(), kRows);
  REQUIRE(compress2(all.data(), &all_n, sh.data(), static_cast<uLong>(bytes), 1) == Z_OK);
  CHECK(static_cast<double>(z.size()) < 1.02 * static_cast<double>(all_n));
  // A pure function of the rows.
  CHECK(h5::filter_chunk(c, reinterpret_cast<const unsigned char*>(v.data()), kRows) == z);
}

TEST_CASE("filter_chunk: constant, counting and partial chunks deflate and inflate exactly") {
  SECTION("a constant column of doubles") {
    const h5::ChunkLayout c = layout_of(sizeof(double), 9);
    const std::vector<double> v(9 * kRows, 4.5);
    const auto z = h5::filter_chunk(c, reinterpret_cast<const unsigned char*>(v.data()), kRows);
    CHECK(inflated(z, kRows * c.row_bytes) == shuffled(c, v.data(), kRows));
    CHECK(z.size() < kRows * c.row_bytes / 100);
  }
  SECTION("row numbers, int64") {
    const h5::ChunkLayout c = layout_of(sizeof(std::int64_t));
    std::vector<std::int64_t> v(kRows);
    for (std::size_t i = 0; i < kRows; ++i) v[i] = static_cast<std::int64_t>(8192 + i);
    const auto z = h5::filter_chunk(c, reinterpret_cast<const unsigned char*>(v.data()), kRows);
    CHECK(inflated(z, kRows * c.row_bytes) == shuffled(c, v.data(), kRows));
    CHECK(z.size() < kRows * c.row_bytes / 4);  // only the low byte's plane is stored
  }
  SECTION("a partial last chunk, padded with zeros") {
    const h5::ChunkLayout c = layout_of(sizeof(double));
    const std::vector<double> v = uniform_doubles(1000, 11);
    const auto z = h5::filter_chunk(c, reinterpret_cast<const unsigned char*>(v.data()), 1000);
    CHECK(inflated(z, kRows * c.row_bytes) == shuffled(c, v.data(), 1000));
  }
}

TEST_CASE("filter_chunk: HDF5 reads the chunks written as they are as the rows given") {
  test::Scratch s("h5_filter");
  h5::Handle file = h5::create_file(s.file("chunks.h5"));
  const std::size_t rows = 2 * kRows + 100;  // two whole chunks and a partial one
  const std::vector<double> v = uniform_doubles(3 * rows, 13);
  h5::Handle d = h5::create_dataset(file.get(), "x", H5T_IEEE_F64LE, {rows, 3}, {kRows, 1});
  const h5::ChunkLayout c = h5::chunk_layout(d.get(), H5T_NATIVE_DOUBLE);
  REQUIRE(c.direct);
  REQUIRE(c.chunk_rows == kRows);
  const auto* bytes = reinterpret_cast<const unsigned char*>(v.data());
  for (std::size_t first = 0; first < rows; first += kRows)
    h5::write_filtered_chunk(
        d.get(), first,
        h5::filter_chunk(c, bytes + first * c.row_bytes, std::min(kRows, rows - first)));
  std::vector<double> back(v.size());
  h5::read_rows(d.get(), H5T_NATIVE_DOUBLE, 0, rows, back.data());
  CHECK(std::memcmp(back.data(), v.data(), v.size() * sizeof(double)) == 0);
}
