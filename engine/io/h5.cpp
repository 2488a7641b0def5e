#include "io/h5.hpp"

#include <hdf5_hl.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace basin::h5 {
namespace {

// The variable-length UTF-8 string type; the caller owns the returned handle.
Handle vlen_string_type() {
  Handle t(check(H5Tcopy(H5T_C_S1), "H5Tcopy"));
  check(H5Tset_size(t.get(), H5T_VARIABLE), "H5Tset_size");
  check(H5Tset_cset(t.get(), H5T_CSET_UTF8), "H5Tset_cset");
  return t;
}

Handle scalar_space() {
  return Handle(check(H5Screate(H5S_SCALAR), "H5Screate"));
}

// Opens attribute `name` of `obj`, throwing a message that names both.
Handle open_attr(hid_t obj, const std::string& name) {
  if (H5Aexists(obj, name.c_str()) <= 0) {
    throw std::runtime_error("attribute '" + name + "' is missing");
  }
  return Handle(check(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "cannot open attribute " + name));
}

// Replaces attribute `name` of `obj` (deleting any previous one, which may have another type)
// with a scalar of file type `ftype` holding *value in memory type `mtype`.
void replace_attr(hid_t obj, const std::string& name, hid_t ftype, hid_t mtype, const void* value) {
  if (H5Aexists(obj, name.c_str()) > 0) {
    check(H5Adelete(obj, name.c_str()), "cannot replace attribute " + name);
  }
  Handle space = scalar_space();
  Handle a(check(H5Acreate2(obj, name.c_str(), ftype, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                 "cannot create attribute " + name));
  check(H5Awrite(a.get(), mtype, value), "cannot write attribute " + name);
}

herr_t collect_attr_name(hid_t, const char* name, const H5A_info_t*, void* op) {
  static_cast<std::vector<std::string>*>(op)->emplace_back(name);
  return 0;
}

// Selects rows [first, first + n) of a dataset's file space and returns the matching memory
// space: both describe n * (product of trailing dims) elements.
std::pair<Handle, Handle> row_selection(hid_t dset, hsize_t first, hsize_t n) {
  Handle fspace(check(H5Dget_space(dset), "H5Dget_space"));
  const int nd = check(H5Sget_simple_extent_ndims(fspace.get()), "H5Sget_simple_extent_ndims");
  if (nd < 1) throw std::runtime_error("row access to a scalar dataset");
  std::vector<hsize_t> dims(static_cast<std::size_t>(nd));
  H5Sget_simple_extent_dims(fspace.get(), dims.data(), nullptr);
  if (first > dims[0] || n > dims[0] - first) {
    throw std::out_of_range("rows [" + std::to_string(first) + ", " + std::to_string(first + n) +
                            ") past the dataset's " + std::to_string(dims[0]) + " rows");
  }
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = first;
  count[0] = n;
  check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                            nullptr),
        "H5Sselect_hyperslab");
  Handle mspace(check(H5Screate_simple(nd, count.data(), nullptr), "H5Screate_simple"));
  return {std::move(fspace), std::move(mspace)};
}

}  // namespace

void Handle::reset() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE:
      H5Fclose(id_);
      break;
    case H5I_GROUP:
      H5Gclose(id_);
      break;
    case H5I_DATASET:
      H5Dclose(id_);
      break;
    case H5I_DATASPACE:
      H5Sclose(id_);
      break;
    case H5I_DATATYPE:
      H5Tclose(id_);
      break;
    case H5I_ATTR:
      H5Aclose(id_);
      break;
    case H5I_GENPROP_LST:
      H5Pclose(id_);
      break;
    default:
      H5Idec_ref(id_);
      break;
  }
  id_ = H5I_INVALID_HID;
}

void Handle::close(const std::string& what) {
  if (id_ < 0) return;
  const hid_t id = id_;
  herr_t s = 0;
  switch (H5Iget_type(id)) {
    case H5I_FILE:
      s = H5Fclose(id);
      break;
    case H5I_GROUP:
      s = H5Gclose(id);
      break;
    case H5I_DATASET:
      s = H5Dclose(id);
      break;
    default:
      s = H5Idec_ref(id) < 0 ? -1 : 0;
      break;
  }
  // A failed close keeps the id, so that the owner can free space and reset() it again: an
  // HDF5 file left open inside the library crashes HDF5's clean-up at exit.
  if (s >= 0 || H5Iis_valid(id) <= 0) id_ = H5I_INVALID_HID;
  check(s, what);
}

ErrorSilencer::ErrorSilencer() {
  H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}
ErrorSilencer::~ErrorSilencer() {
  H5Eset_auto2(H5E_DEFAULT, func_, data_);
}

std::string last_error() {
  std::string msg;
  // Walking upward visits the innermost error first: the one that says what went wrong
  // (e.g. "unable to open file: ... No such file or directory") rather than which API failed.
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* out) -> herr_t {
        if (n == 0 && e->desc != nullptr) *static_cast<std::string*>(out) = e->desc;
        return 0;
      },
      &msg);
  return msg;
}

hid_t check(hid_t id, const std::string& what) {
  if (id < 0) {
    const std::string e = last_error();
    throw std::runtime_error(e.empty() ? what : what + ": " + e);
  }
  return id;
}

int check(int status, const std::string& what) {
  if (status < 0) {
    const std::string e = last_error();
    throw std::runtime_error(e.empty() ? what : what + ": " + e);
  }
  return status;
}

Handle create_file(const std::string& path, bool exclusive) {
  return Handle(check(
      H5Fcreate(path.c_str(), exclusive ? H5F_ACC_EXCL : H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
      "cannot create HDF5 file"));
}

Handle open_file_readonly(const std::string& path) {
  return Handle(check(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "cannot open HDF5 file"));
}

Handle create_group(hid_t loc, const std::string& path) {
  if (link_exists(loc, path)) return open_group(loc, path);
  Handle lcpl(check(H5Pcreate(H5P_LINK_CREATE), "H5Pcreate"));
  check(H5Pset_create_intermediate_group(lcpl.get(), 1), "H5Pset_create_intermediate_group");
  return Handle(check(H5Gcreate2(loc, path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                      "cannot create group " + path));
}

Handle open_group(hid_t loc, const std::string& path) {
  return Handle(check(H5Gopen2(loc, path.c_str(), H5P_DEFAULT), "cannot open group " + path));
}

Handle open_dataset(hid_t loc, const std::string& path) {
  return Handle(check(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), "cannot open dataset " + path));
}

Handle open_object(hid_t loc, const std::string& path) {
  return Handle(check(H5Oopen(loc, path.c_str(), H5P_DEFAULT), "cannot open " + path));
}

bool link_exists(hid_t loc, const std::string& path) {
  // H5Lexists fails (rather than returning false) when an intermediate group is missing, so
  // every prefix is checked in turn.
  std::size_t pos = path.empty() || path[0] != '/' ? 0 : 1;
  if (path.size() <= pos) return true;  // "/" or ""
  while (true) {
    const std::size_t next = path.find('/', pos);
    const std::string prefix = path.substr(0, next);
    if (!prefix.empty() && prefix != "/" && H5Lexists(loc, prefix.c_str(), H5P_DEFAULT) <= 0) {
      return false;
    }
    if (next == std::string::npos) return true;
    pos = next + 1;
  }
}

Handle create_dataset(hid_t loc, const std::string& name, hid_t ftype,
                      const std::vector<hsize_t>& shape, const DatasetOptions& opt) {
  Handle space(check(H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr),
                     "H5Screate_simple"));
  Handle dcpl(check(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate"));
  // Every element is written, so filling the dataset first would only cost time. Object
  // modification times are left out so that two runs of one study give identical datasets.
  check(H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER), "H5Pset_fill_time");
  check(H5Pset_obj_track_times(dcpl.get(), 0), "H5Pset_obj_track_times");
  // A chunked dataset needs at least one row: chunk dims may not exceed fixed dims.
  if (opt.chunk_rows > 0 && !shape.empty() && shape[0] > 0) {
    std::vector<hsize_t> chunk = shape;
    chunk[0] = std::min<hsize_t>(opt.chunk_rows, shape[0]);
    for (std::size_t i = 1; i < chunk.size(); ++i) chunk[i] = std::max<hsize_t>(chunk[i], 1);
    check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk");
    if (opt.deflate_level >= 0) {
      // Shuffle first: grouping the bytes of each significance together lets deflate find
      // the runs in exponents and high bytes of similar doubles.
      check(H5Pset_shuffle(dcpl.get()), "H5Pset_shuffle");
      check(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(opt.deflate_level)), "H5Pset_deflate");
    }
  }
  // The writer writes whole chunks in order, so a chunk cache (1 MiB per open dataset by
  // default, about 28 MB for /samples) would only hold memory: with none, HDF5 filters and
  // writes each chunk straight from the caller's buffer.
  Handle dapl(check(H5Pcreate(H5P_DATASET_ACCESS), "H5Pcreate"));
  check(
      H5Pset_chunk_cache(dapl.get(), H5D_CHUNK_CACHE_NSLOTS_DEFAULT, 0, H5D_CHUNK_CACHE_W0_DEFAULT),
      "H5Pset_chunk_cache");
  return Handle(
      check(H5Dcreate2(loc, name.c_str(), ftype, space.get(), H5P_DEFAULT, dcpl.get(), dapl.get()),
            "cannot create dataset " + name));
}

std::vector<hsize_t> dataset_shape(hid_t dset) {
  Handle space(check(H5Dget_space(dset), "H5Dget_space"));
  const int nd = check(H5Sget_simple_extent_ndims(space.get()), "H5Sget_simple_extent_ndims");
  std::vector<hsize_t> dims(static_cast<std::size_t>(nd));
  if (nd > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

void write_rows(hid_t dset, hid_t mtype, hsize_t first, hsize_t n, const void* buf) {
  if (n == 0) return;
  auto [fspace, mspace] = row_selection(dset, first, n);
  check(H5Dwrite(dset, mtype, mspace.get(), fspace.get(), H5P_DEFAULT, buf), "H5Dwrite");
}

ChunkLayout chunk_layout(hid_t dset, hid_t mtype) {
  ChunkLayout c;
  Handle dcpl(check(H5Dget_create_plist(dset), "H5Dget_create_plist"));
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return c;
  const std::vector<hsize_t> shape = dataset_shape(dset);
  std::vector<hsize_t> chunk(shape.size());
  if (shape.empty() || H5Pget_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()) !=
                           static_cast<int>(shape.size()))
    return c;
  for (std::size_t i = 1; i < shape.size(); ++i)
    if (chunk[i] != shape[i]) return c;
  if (H5Pget_nfilters(dcpl.get()) != 2) return c;
  unsigned flags = 0, cd[4] = {};
  std::size_t n_cd = 4;
  char name[32];
  if (H5Pget_filter2(dcpl.get(), 0, &flags, &n_cd, cd, sizeof name, name, nullptr) !=
      H5Z_FILTER_SHUFFLE)
    return c;
  n_cd = 4;
  if (H5Pget_filter2(dcpl.get(), 1, &flags, &n_cd, cd, sizeof name, name, nullptr) !=
          H5Z_FILTER_DEFLATE ||
      n_cd < 1)
    return c;
  Handle ftype(check(H5Dget_type(dset), "H5Dget_type"));
  if (H5Tequal(ftype.get(), mtype) <= 0) return c;
  c.type_size = H5Tget_size(ftype.get());
  c.row_bytes = c.type_size;
  for (std::size_t i = 1; i < shape.size(); ++i) c.row_bytes *= shape[i];
  c.chunk_rows = chunk[0];
  c.deflate_level = static_cast<int>(cd[0]);
  c.direct = c.type_size > 0;
  return c;
}

namespace {

// Whether a shuffled byte plane is too close to uniform random bytes to be worth deflating:
// its collision count Σ c_v² (c_v = how often byte value v occurs) is below 1.25 times that of
// uniform bytes, n²/256. Then its Rényi entropy is above 8 − log2 1.25 = 7.68 bits per byte, so
// Huffman coding could save at most 4 % of it, and it is stored as it is. Integer arithmetic:
// the choice, and so the file, is the same on every machine.
bool looks_random(const unsigned char* plane, std::size_t n) {
  std::uint64_t count[256] = {};
  for (std::size_t i = 0; i < n; ++i) ++count[plane[i]];
  std::uint64_t collisions = 0;
  for (const std::uint64_t c : count) collisions += c * c;
  return collisions * 256 * 4 < static_cast<std::uint64_t>(n) * n * 5;
}

// Room for at least `need` more output bytes of the stream in `out`.
void make_room(z_stream& z, std::vector<unsigned char>& out, std::size_t need) {
  if (z.avail_out >= need) return;
  const std::size_t used = out.size() - z.avail_out;
  out.resize(std::max(2 * out.size(), used + need));
  z.next_out = out.data() + used;
  z.avail_out = static_cast<uInt>(out.size() - used);
}

// Feeds `n` bytes to the deflate stream (Z_NO_FLUSH), or finishes it (Z_FINISH), growing
// `out` whenever its room runs out.
void deflate_into(z_stream& z, std::vector<unsigned char>& out, const unsigned char* in,
                  std::size_t n, int flush) {
  z.next_in = const_cast<unsigned char*>(in);
  z.avail_in = static_cast<uInt>(n);
  int rc = Z_OK;
  do {
    make_room(z, out, 64);
    rc = deflate(&z, flush);
    if (rc == Z_STREAM_ERROR) throw std::runtime_error("deflate failed");
  } while (flush == Z_FINISH ? rc != Z_STREAM_END : z.avail_in > 0 || z.avail_out == 0);
}

// Switches the stream to `level`; zlib first deflates what it holds at the old level, and asks
// for more room if that does not fit.
void set_level(z_stream& z, std::vector<unsigned char>& out, int level) {
  for (std::size_t room = 1024;; room *= 2) {
    make_room(z, out, room);
    const int rc = deflateParams(&z, level, Z_DEFAULT_STRATEGY);
    if (rc == Z_OK) return;
    if (rc != Z_BUF_ERROR || room > out.size() + (std::size_t{1} << 24))
      throw std::runtime_error("deflate failed");
  }
}

}  // namespace

std::vector<unsigned char> filter_chunk(const ChunkLayout& layout, const unsigned char* rows,
                                        std::size_t n_rows) {
  const std::size_t bytes = static_cast<std::size_t>(layout.chunk_rows) * layout.row_bytes;
  const std::size_t s = layout.type_size, n = bytes / s;
  // Shuffle (H5Z_FILTER_SHUFFLE): byte b of element i goes to b·n + i; the padding is zero.
  std::vector<unsigned char> shuffled(bytes, 0);
  const std::size_t given = n_rows * layout.row_bytes / s;
  for (std::size_t i = 0; i < given; ++i)
    for (std::size_t b = 0; b < s; ++b) shuffled[b * n + i] = rows[i * s + b];
  // One zlib stream, as HDF5's deflate filter reads it; each byte plane deflated at the
  // dataset's level or, when its bytes look random (the low bytes of the mantissas), stored:
  // deflate would spend most of its time on them for next to nothing.
  z_stream z{};
  if (deflateInit(&z, layout.deflate_level) != Z_OK) throw std::runtime_error("deflate failed");
  std::vector<unsigned char> out(compressBound(static_cast<uLong>(bytes)) + 64 * s);
  z.next_out = out.data();
  z.avail_out = static_cast<uInt>(out.size());
  int level = layout.deflate_level;
  try {
    for (std::size_t b = 0; b < s; ++b) {
      const unsigned char* plane = shuffled.data() + b * n;
      const int want = looks_random(plane, n) ? 0 : layout.deflate_level;
      if (want != level) set_level(z, out, level = want);
      deflate_into(z, out, plane, n, Z_NO_FLUSH);
    }
    deflate_into(z, out, nullptr, 0, Z_FINISH);
  } catch (...) {
    deflateEnd(&z);
    throw;
  }
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

void write_filtered_chunk(hid_t dset, hsize_t first, const std::vector<unsigned char>& bytes) {
  std::vector<hsize_t> offset(dataset_shape(dset).size(), 0);
  offset[0] = first;
  check(H5Dwrite_chunk(dset, H5P_DEFAULT, 0, offset.data(), bytes.size(), bytes.data()),
        "H5Dwrite_chunk");
}

void read_rows(hid_t dset, hid_t mtype, hsize_t first, hsize_t n, void* buf) {
  if (n == 0) return;
  auto [fspace, mspace] = row_selection(dset, first, n);
  check(H5Dread(dset, mtype, mspace.get(), fspace.get(), H5P_DEFAULT, buf), "H5Dread");
}

void write_attr(hid_t obj, const std::string& name, std::int64_t v) {
  replace_attr(obj, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &v);
}

void write_attr(hid_t obj, const std::string& name, double v) {
  replace_attr(obj, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &v);
}

void write_attr_u64(hid_t obj, const std::string& name, std::uint64_t v) {
  replace_attr(obj, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, &v);
}

void write_attr(hid_t obj, const std::string& name, const std::string& v) {
  Handle t = vlen_string_type();
  const char* p = v.c_str();
  replace_attr(obj, name, t.get(), t.get(), &p);
}

bool attr_exists(hid_t obj, const std::string& name) {
  return H5Aexists(obj, name.c_str()) > 0;
}

H5T_class_t attr_class(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  Handle t(check(H5Aget_type(a.get()), "H5Aget_type"));
  return H5Tget_class(t.get());
}

std::int64_t read_attr_int(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  Handle t(check(H5Aget_type(a.get()), "H5Aget_type"));
  if (H5Tget_class(t.get()) != H5T_INTEGER) {
    throw std::runtime_error("attribute '" + name + "' is not an integer");
  }
  std::int64_t v = 0;
  check(H5Aread(a.get(), H5T_NATIVE_INT64, &v), "cannot read attribute " + name);
  return v;
}

double read_attr_double(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  Handle t(check(H5Aget_type(a.get()), "H5Aget_type"));
  const H5T_class_t c = H5Tget_class(t.get());
  if (c != H5T_FLOAT && c != H5T_INTEGER) {
    throw std::runtime_error("attribute '" + name + "' is not a number");
  }
  double v = 0.0;
  check(H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v), "cannot read attribute " + name);
  return v;
}

std::string read_attr_string(hid_t obj, const std::string& name) {
  Handle a = open_attr(obj, name);
  Handle t(check(H5Aget_type(a.get()), "H5Aget_type"));
  if (H5Tget_class(t.get()) != H5T_STRING) {
    throw std::runtime_error("attribute '" + name + "' is not a string");
  }
  if (H5Tis_variable_str(t.get()) > 0) {
    Handle mt = vlen_string_type();
    char* p = nullptr;
    check(H5Aread(a.get(), mt.get(), &p), "cannot read attribute " + name);
    std::string s = p != nullptr ? std::string(p) : std::string();
    H5free_memory(p);
    return s;
  }
  // Fixed-length strings (as other tools may write them) are read with their own size and cut
  // at the first NUL.
  const std::size_t n = H5Tget_size(t.get());
  std::string s(n, '\0');
  check(H5Aread(a.get(), t.get(), s.data()), "cannot read attribute " + name);
  const std::size_t nul = s.find('\0');
  if (nul != std::string::npos) s.resize(nul);
  return s;
}

std::vector<std::string> attr_names(hid_t obj) {
  std::vector<std::string> names;
  hsize_t idx = 0;
  check(H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_INC, &idx, collect_attr_name, &names),
        "H5Aiterate2");
  return names;
}

std::vector<std::string> member_names(hid_t group) {
  H5G_info_t info{};
  check(H5Gget_info(group, &info), "H5Gget_info");
  std::vector<std::string> names;
  names.reserve(static_cast<std::size_t>(info.nlinks));
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t len =
        H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (len < 0) check(-1, "H5Lget_name_by_idx");
    std::string s(static_cast<std::size_t>(len) + 1, '\0');
    H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, s.data(), s.size(), H5P_DEFAULT);
    s.resize(static_cast<std::size_t>(len));
    names.push_back(std::move(s));
  }
  return names;
}

Handle enum_type(hid_t base, const std::vector<std::pair<std::string, std::int64_t>>& members) {
  Handle t(check(H5Tenum_create(base), "H5Tenum_create"));
  std::vector<unsigned char> buf(H5Tget_size(base) + sizeof(std::int64_t));
  for (const auto& [name, value] : members) {
    // The value is given as int64 and converted to the base type in place.
    std::int64_t v = value;
    std::memcpy(buf.data(), &v, sizeof v);
    check(H5Tconvert(H5T_NATIVE_INT64, base, 1, buf.data(), nullptr, H5P_DEFAULT), "H5Tconvert");
    check(H5Tenum_insert(t.get(), name.c_str(), buf.data()), "H5Tenum_insert " + name);
  }
  return t;
}

std::vector<std::pair<std::string, std::int64_t>> enum_members(hid_t et) {
  const int n = check(H5Tget_nmembers(et), "H5Tget_nmembers");
  Handle base(check(H5Tget_super(et), "H5Tget_super"));
  std::vector<std::pair<std::string, std::int64_t>> out;
  std::vector<unsigned char> buf(std::max<std::size_t>(H5Tget_size(base.get()), 8) + 8);
  for (int i = 0; i < n; ++i) {
    char* name = H5Tget_member_name(et, static_cast<unsigned>(i));
    if (name == nullptr) check(-1, "H5Tget_member_name");
    std::string s(name);
    H5free_memory(name);
    std::fill(buf.begin(), buf.end(), 0);
    check(H5Tget_member_value(et, static_cast<unsigned>(i), buf.data()), "H5Tget_member_value");
    check(H5Tconvert(base.get(), H5T_NATIVE_INT64, 1, buf.data(), nullptr, H5P_DEFAULT),
          "H5Tconvert");
    std::int64_t v = 0;
    std::memcpy(&v, buf.data(), sizeof v);
    out.emplace_back(std::move(s), v);
  }
  return out;
}

Handle enum_as(hid_t et, hid_t base) {
  return enum_type(base, enum_members(et));
}

H5T_class_t dataset_class(hid_t dset) {
  Handle t(check(H5Dget_type(dset), "H5Dget_type"));
  return H5Tget_class(t.get());
}

void set_scale(hid_t scale, const std::string& name) {
  check(H5DSset_scale(scale, name.c_str()), "H5DSset_scale " + name);
}

void attach_scale(hid_t dset, hid_t scale, unsigned dim) {
  check(H5DSattach_scale(dset, scale, dim), "H5DSattach_scale");
}

bool is_scale(hid_t dset) {
  return H5DSis_scale(dset) > 0;
}

Handle write_string_dataset(hid_t loc, const std::string& name,
                            const std::vector<std::string>& values) {
  Handle t = vlen_string_type();
  const hsize_t n = values.size();
  Handle space(check(H5Screate_simple(1, &n, nullptr), "H5Screate_simple"));
  // (A variable-length type needs a fill value, so create_dataset's H5D_FILL_TIME_NEVER does
  // not apply; the times are left out as there.)
  Handle dcpl(check(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate"));
  check(H5Pset_obj_track_times(dcpl.get(), 0), "H5Pset_obj_track_times");
  Handle d(check(
      H5Dcreate2(loc, name.c_str(), t.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
      "cannot create dataset " + name));
  std::vector<const char*> p;
  for (const std::string& v : values) p.push_back(v.c_str());
  if (!p.empty())
    check(H5Dwrite(d.get(), t.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()),
          "cannot write " + name);
  return d;
}

}  // namespace basin::h5
