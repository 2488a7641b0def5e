// A thin RAII layer over the HDF5 C API: one owning handle type, checked calls that throw
// std::runtime_error, and the few helpers the results file needs. Everything else is the C
// API itself (`#include <hdf5.h>`), so its documentation applies unchanged.
//
// HDF5 prints an error stack to stderr on every failed call by default; basin reports errors
// itself, with the file name, so every public entry point of the results file holds an
// ErrorSilencer, which turns that printing off for its scope.
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace basin::h5 {

// Owns one hid_t and closes it with the matching H5?close (chosen by H5Iget_type).
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();                         // closes, ignoring errors (destructors must not throw)
  void close(const std::string& what);  // closes, throwing on error (a file's final flush)

 private:
  hid_t id_ = H5I_INVALID_HID;
};

// Turns HDF5's automatic error printing off for its lifetime and restores it afterwards.
class ErrorSilencer {
 public:
  ErrorSilencer();
  ~ErrorSilencer();
  ErrorSilencer(const ErrorSilencer&) = delete;
  ErrorSilencer& operator=(const ErrorSilencer&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// Throw std::runtime_error("<what>: <innermost HDF5 message>") when the id or status is
// negative; else return it. (herr_t and the int counts some calls return take the second.)
hid_t check(hid_t id, const std::string& what);
int check(int status, const std::string& what);
// The innermost message of HDF5's current error stack ("" if none).
std::string last_error();

// Files, groups, datasets.
Handle create_file(const std::string& path, bool exclusive = false);  // TRUNC or EXCL
Handle open_file_readonly(const std::string& path);
Handle create_group(hid_t loc, const std::string& path);  // creates intermediate groups
Handle open_group(hid_t loc, const std::string& path);
Handle open_dataset(hid_t loc, const std::string& path);
Handle open_object(hid_t loc, const std::string& path);  // group or dataset
bool link_exists(hid_t loc, const std::string& path);    // every component of the path

struct DatasetOptions {
  std::size_t chunk_rows = 0;  // 0 → contiguous layout (and no filters)
  int deflate_level = 4;       // with shuffle; < 0 → no compression
};
// Creates a dataset of file type `ftype` and `shape` (first dim = rows); with
// chunk_rows > 0 it is chunked as {min(chunk_rows, rows), rest of shape}.
Handle create_dataset(hid_t loc, const std::string& name, hid_t ftype,
                      const std::vector<hsize_t>& shape, const DatasetOptions& opt);
std::vector<hsize_t> dataset_shape(hid_t dset);
// Writes / reads rows [first, first + n) of a dataset whose trailing dims are whole, with
// memory type `mtype` (HDF5 converts between memory and file types).
void write_rows(hid_t dset, hid_t mtype, hsize_t first, hsize_t n, const void* buf);
void read_rows(hid_t dset, hid_t mtype, hsize_t first, hsize_t n, void* buf);

// Chunks filtered by the caller and written as they are (H5Dwrite_chunk), for a writer that
// compresses the chunks of its datasets itself, on several threads (results_file.cpp). A dataset
// allows it when it is chunked along its rows into whole-row chunks with exactly the filters
// create_dataset gives it (shuffle, then deflate) and is written from memory of its own file
// type; the file then reads exactly as if H5Dwrite had filtered the same rows (the compressed
// bytes differ: see filter_chunk).
struct ChunkLayout {
  bool direct = false;        // the dataset allows it
  hsize_t chunk_rows = 0;     // rows per chunk
  std::size_t row_bytes = 0;  // bytes of one row
  std::size_t type_size = 0;  // bytes of one element (the shuffle's unit)
  int deflate_level = 0;
};
ChunkLayout chunk_layout(hid_t dset, hid_t mtype);
// The filtered bytes of one chunk from its first `n_rows` rows at `rows` (a partial last chunk
// is padded with zeros): shuffled as HDF5's filter does, then one zlib stream, as HDF5's deflate
// filter reads it, in which each byte plane is deflated at the layout's level or, when its
// bytes look random (the low bytes of the mantissas of drawn inputs and computed outputs),
// stored: about as small as deflating every plane and several times faster. A pure function of
// the rows. No HDF5 call: safe on any thread.
std::vector<unsigned char> filter_chunk(const ChunkLayout& layout, const unsigned char* rows,
                                        std::size_t n_rows);
// Writes the filtered bytes of the chunk whose first row is `first`.
void write_filtered_chunk(hid_t dset, hsize_t first, const std::vector<unsigned char>& bytes);

// Scalar attributes. Strings are variable-length UTF-8, which h5py reads as `str`.
void write_attr(hid_t obj, const std::string& name, std::int64_t v);
void write_attr(hid_t obj, const std::string& name, double v);
void write_attr(hid_t obj, const std::string& name, const std::string& v);
void write_attr_u64(hid_t obj, const std::string& name, std::uint64_t v);
bool attr_exists(hid_t obj, const std::string& name);
H5T_class_t attr_class(hid_t obj, const std::string& name);
std::int64_t read_attr_int(hid_t obj, const std::string& name);
double read_attr_double(hid_t obj, const std::string& name);
std::string read_attr_string(hid_t obj, const std::string& name);
std::vector<std::string> attr_names(hid_t obj);
std::vector<std::string> member_names(hid_t group);

// Enumerated types. An enum of integer type `base` with the given (name, value) members.
Handle enum_type(hid_t base, const std::vector<std::pair<std::string, std::int64_t>>& members);
// The members of an enum type, values converted to int64.
std::vector<std::pair<std::string, std::int64_t>> enum_members(hid_t enum_type);
// An enum with the members of `enum_type` over another integer type `base`: the memory type to
// read an enum dataset into integers of that type (HDF5 converts enums by member name).
Handle enum_as(hid_t enum_type, hid_t base);
// The dataset's dtype class (H5T_INTEGER, H5T_FLOAT, H5T_ENUM, ...).
H5T_class_t dataset_class(hid_t dset);

// Dimension scales (the HDF5 high-level library, H5DS): what netCDF and xarray read as named
// dimensions. `scale` becomes the dimension scale `name`; attach_scale labels dimension `dim`
// of `dset` with it.
void set_scale(hid_t scale, const std::string& name);
void attach_scale(hid_t dset, hid_t scale, unsigned dim);
bool is_scale(hid_t dset);
// A one-dimensional dataset of variable-length UTF-8 strings (the labels of a scale).
Handle write_string_dataset(hid_t loc, const std::string& name,
                            const std::vector<std::string>& values);

}  // namespace basin::h5
