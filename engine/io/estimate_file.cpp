#include "io/estimate_file.hpp"

#include <stdexcept>

#include "io/h5.hpp"

namespace basin {

namespace {

template <class T>
T read_one(hid_t file, const std::string& name, hid_t mtype, std::uint64_t row) {
  const h5::Handle d = h5::open_dataset(file, "/estimate/failures/" + name);
  T v{};
  h5::read_rows(d.get(), mtype, row, 1, &v);
  return v;
}

}  // namespace

EstimateRow read_estimate_row(const std::string& path, std::uint64_t row) {
  const h5::Handle f = h5::open_file_readonly(path);
  if (!h5::link_exists(f.get(), "/estimate/failures"))
    throw std::runtime_error(path +
                             ": no /estimate/failures; --estimate replays a row of the "
                             "file basin estimate -o writes");
  EstimateRow r;
  r.config = h5::read_attr_string(f.get(), "config");
  const h5::Handle g = h5::open_group(f.get(), "/estimate");
  r.failure = h5::read_attr_string(g.get(), "failure");
  r.index = static_cast<std::uint64_t>(h5::read_attr_int(g.get(), "index"));
  const h5::Handle u = h5::open_dataset(f.get(), "/estimate/failures/u");
  const std::vector<hsize_t> shape = h5::dataset_shape(u.get());
  if (shape.size() != 2) throw std::runtime_error(path + ": /estimate/failures/u is not 2-d");
  r.rows = shape[0];
  if (row >= r.rows)
    throw std::out_of_range(path + ": row " + std::to_string(row) +
                            " out of range: /estimate/failures has " + std::to_string(r.rows) +
                            " rows");
  r.u.resize(shape[1]);
  if (shape[1] > 0) h5::read_rows(u.get(), H5T_NATIVE_DOUBLE, row, 1, r.u.data());
  r.score = read_one<double>(f.get(), "score", H5T_NATIVE_DOUBLE, row);
  r.metric = read_one<double>(f.get(), "metric", H5T_NATIVE_DOUBLE, row);
  r.outcome = read_one<std::int64_t>(f.get(), "outcome", H5T_NATIVE_INT64, row);
  return r;
}

}  // namespace basin
