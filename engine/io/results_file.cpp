#include "io/results_file.hpp"

#include <fcntl.h>
#include <fmt/core.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <functional>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "io/config_reader.hpp"
#include "io/h5.hpp"
#include "io/output_file.hpp"
#include "perturb/registry.hpp"

namespace basin {
namespace {

using MemType = SampleField::MemType;
using FileType = SampleField::FileType;
using When = SampleField::When;

constexpr const char* kFormat = "basin-results";

hid_t mem_h5type(MemType t) {
  switch (t) {
    case MemType::f64:
      return H5T_NATIVE_DOUBLE;
    case MemType::i32:
      return H5T_NATIVE_INT32;
    case MemType::i64:
      return H5T_NATIVE_INT64;
    case MemType::u64:
      return H5T_NATIVE_UINT64;
  }
  return H5T_NATIVE_DOUBLE;
}

std::size_t mem_size(MemType t) {
  return t == MemType::i32 ? 4 : 8;
}

// The file types are fixed little-endian types rather than NATIVE ones, so that a file has
// the same layout whichever machine wrote it.
hid_t file_h5type(FileType t) {
  switch (t) {
    case FileType::f64:
      return H5T_IEEE_F64LE;
    case FileType::i8:
      return H5T_STD_I8LE;
    case FileType::i32:
      return H5T_STD_I32LE;
    case FileType::i64:
      return H5T_STD_I64LE;
    case FileType::e8:
      return H5T_STD_I8LE;  // the base of the enum (outcome_enum)
  }
  return H5T_IEEE_F64LE;
}

// The outcome codes as an HDF5 enum over `base`, from the one Outcome table (model/keywords.hpp):
// h5py reads it as int8 with the names in its dtype, netCDF and xarray as an enum type.
h5::Handle outcome_enum(hid_t base) {
  std::vector<std::pair<std::string, std::int64_t>> members;
  for (const auto& k : keywords<Outcome>()) members.emplace_back(k.name, static_cast<int>(k.value));
  return h5::enum_type(base, members);
}

// The names of the dimension scales (docs/RESULTS.md#dimensions).
constexpr const char* kRunScale = "run";
constexpr const char* kXyzScale = "xyz";
constexpr const char* kXyzColScale = "xyz_col";
constexpr const char* kSweepScale = "sweep";
constexpr const char* kOutcomeScale = "outcome";
constexpr const char* kOutcomeType = "outcome_t";  // the committed enum type of the outcomes

bool stored(const SampleField& f, const ResultsMeta& meta) {
  return field_stored(f, meta.gyrostat, meta.sweep, meta.target);
}

std::string dataset_path(const SampleField& f) {
  return std::string("/") + f.group + "/" + f.name;
}

// The dataset shape of a field over `rows` rows: a 9-wide field is a 3×3 matrix per row.
std::vector<hsize_t> field_shape(const SampleField& f, std::uint64_t rows) {
  if (f.width == 1) return {rows};
  if (f.width == 9) return {rows, 3, 3};
  return {rows, static_cast<hsize_t>(f.width)};
}

std::string utc_now_iso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void write_attr_value(hid_t obj, const Attr& a) {
  std::visit([&](const auto& v) { h5::write_attr(obj, a.name, v); }, a.value);
}

void write_column(hid_t group, const std::string& table, const Column& c) {
  const bool integer = c.is_integer();
  if (!c.i64.empty() && !c.f64.empty()) {
    throw std::invalid_argument("table " + table + " column " + c.name +
                                " has both f64 and i64 data");
  }
  const std::size_t size = integer ? c.i64.size() : c.f64.size();
  std::vector<hsize_t> shape(c.shape.begin(), c.shape.end());
  if (shape.empty()) shape = {size};
  const hsize_t product =
      std::accumulate(shape.begin(), shape.end(), hsize_t{1}, std::multiplies<hsize_t>());
  if (product != size) {
    throw std::invalid_argument("table " + table + " column " + c.name + " has " +
                                std::to_string(size) + " values but its shape holds " +
                                std::to_string(product));
  }
  h5::Handle d = h5::create_dataset(group, c.name, integer ? H5T_STD_I64LE : H5T_IEEE_F64LE, shape,
                                    {kChunkRows, kDeflateLevel});
  if (size > 0) {
    const void* data = integer ? static_cast<const void*>(c.i64.data()) : c.f64.data();
    h5::check(H5Dwrite(d.get(), integer ? H5T_NATIVE_INT64 : H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL,
                       H5P_DEFAULT, data),
              "cannot write " + table + "/" + c.name);
  }
  if (!c.units.empty()) h5::write_attr(d.get(), "units", c.units);
  if (!c.description.empty()) h5::write_attr(d.get(), "description", c.description);
  for (const Attr& a : c.attrs) write_attr_value(d.get(), a);
}

// The dimension scales of /sweep: `sweep` (a copy of `values`, the swept parameter's values)
// on the first dimension of every column, `outcome` (the outcome names) on the second of
// `counts`.
void label_sweep_table(hid_t group, const Table& t) {
  const Column* values = nullptr;
  for (const Column& c : t.columns)
    if (c.name == "values") values = &c;
  if (values == nullptr) throw std::invalid_argument("table /sweep has no values column");
  Column copy = *values;
  copy.name = kSweepScale;
  copy.description = "the swept parameter's values (dimension scale; equal to values)";
  write_column(group, "/sweep", copy);
  h5::Handle sweep = h5::open_dataset(group, kSweepScale);
  h5::set_scale(sweep.get(), kSweepScale);
  std::vector<std::string> names;
  for (const auto& k : keywords<Outcome>()) names.emplace_back(k.name);
  h5::Handle outcome = h5::write_string_dataset(group, kOutcomeScale, names);
  h5::set_scale(outcome.get(), kOutcomeScale);
  h5::write_attr(outcome.get(), "description",
                 std::string("outcome name, by code (dimension scale of counts)"));
  for (const Column& c : t.columns) {
    h5::Handle d = h5::open_dataset(group, c.name);
    h5::attach_scale(d.get(), sweep.get(), 0);
    const std::vector<hsize_t> shape = h5::dataset_shape(d.get());
    if (c.name == "counts" && shape.size() == 2 && shape[1] == names.size())
      h5::attach_scale(d.get(), outcome.get(), 1);
  }
}

void fsync_path(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    throw std::runtime_error(std::string("cannot reopen to sync: ") + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw std::runtime_error(std::string("fsync failed: ") + std::strerror(err));
}

}  // namespace

static_assert(std::is_standard_layout_v<RunRecord>, "sample_fields() relies on offsetof");

std::vector<SampleField> stored_sample_fields(bool gyrostat, bool sweep, bool target,
                                              const std::vector<SampleField>& perturbation) {
  std::vector<SampleField> all = sample_fields();
  all.insert(all.end(), perturbation.begin(), perturbation.end());
  std::vector<SampleField> out;
  for (const SampleField& f : all)
    if (std::strcmp(f.group, "samples") == 0 && field_stored(f, gyrostat, sweep, target))
      out.push_back(f);
  return out;
}

std::uint64_t stored_record_digest(const RecordKey& key, std::uint64_t row, const RunRecord& rec,
                                   const std::vector<SampleField>& fields) {
  // The fields' bytes one after the other, each padded to whole 64-bit words.
  std::array<unsigned char, sizeof(RunRecord) + 8 * 64> buf{};
  std::size_t n = 0;
  const auto* base = reinterpret_cast<const unsigned char*>(&rec);
  for (const SampleField& f : fields) {
    const std::size_t bytes = f.width * mem_size(f.mem);
    if (n + bytes + 8 > buf.size()) throw std::logic_error("stored_record_digest: too many fields");
    std::memcpy(buf.data() + n, base + f.offset, bytes);
    n += (bytes + 7) / 8 * 8;
  }
  return record_digest(key, row, buf.data(), n);
}

namespace {
// Whether a file of `version` must have field f: a field is required only of the files of the
// format that added it and later, so that older files (the regression baselines among them)
// still read.
bool required(const SampleField& f, std::int64_t version, bool gyrostat, bool sweep,
              bool target = false) {
  return version >= f.since && field_stored(f, gyrostat, sweep, target);
}

// "outcome code: 0 converged, 1 spurious_equilibrium, ...", from the one Outcome table.
const char* outcome_codes_description() {
  static const std::string text = [] {
    std::string s = "outcome code:";
    for (const auto& k : keywords<Outcome>())
      s += fmt::format("{} {} {}", s.back() == ':' ? "" : ",", static_cast<int>(k.value), k.name);
    return s;
  }();
  return text.c_str();
}
}  // namespace

bool is_samples_scale(const std::string& name) {
  return name == kRunScale || name == kXyzScale || name == kXyzColScale;
}

namespace {
// The rows of sample_fields(), in four groups by role (field_role). The macros say which
// RunRecord member goes to which dataset; offsetof is valid because RunRecord is
// standard-layout plain data (record.hpp).
#define BASIN_FIELD_SINCE(since, group, member, mem, file, width, units, desc, when)               \
  SampleField {                                                                                    \
    group, #member, offsetof(RunRecord, member), MemType::mem, FileType::file, width, units, desc, \
        When::when, since                                                                          \
  }
// An output: a member of RunRecord::out, stored under the member's own name.
#define BASIN_OUT_SINCE(since, group, member, mem, file, width, units, desc, when)               \
  SampleField {                                                                                  \
    group, #member, offsetof(RunRecord, out.member), MemType::mem, FileType::file, width, units, \
        desc, When::when, since                                                                  \
  }
// Fields of results format 1; later ones say which format added them.
#define BASIN_FIELD(...) BASIN_FIELD_SINCE(1, __VA_ARGS__)
#define BASIN_OUT(...) BASIN_OUT_SINCE(1, __VA_ARGS__)
// Which sample a row is: the keys of its draws.
std::vector<SampleField> identity_fields() {
  return {
      BASIN_FIELD("samples", index, u64, i64, 1, "",
                  "sample index within its sweep row; (config, seed, sweep_index, index) "
                  "determine the sample",
                  always),
      BASIN_FIELD("samples", sweep_index, i32, i32, 1, "", "row of /sweep this sample belongs to",
                  sweep),
  };
}

// A sample's draws: its initial state, plant and wheels, gains and target axes.
std::vector<SampleField> input_fields() {
  return {
      BASIN_FIELD("samples", alpha0, f64, f64, 3, "",
                  "initial alpha: unit vector of the orbital z axis (radius line), body frame",
                  always),
      BASIN_FIELD("samples", beta0, f64, f64, 3, "",
                  "initial beta: unit vector of the orbital y axis (orbit normal), body frame",
                  always),
      BASIN_FIELD("samples", omega_rel0, f64, f64, 3, "rad/s",
                  "initial angular velocity relative to the orbital frame, body frame", always),
      BASIN_FIELD("samples", inertia, f64, f64, 9, "kg*m^2",
                  "plant inertia tensor Theta (total Theta* for a gyrostat), body frame", always),
      BASIN_FIELD("samples", model_inertia, f64, f64, 9, "kg*m^2",
                  "the controller's model of the inertia tensor, body frame", always),
      BASIN_FIELD("samples", K, f64, f64, 1, "kg*m^2", "gain K, lambda = K omega0^2", always),
      BASIN_FIELD("samples", kd, f64, f64, 1, "N*m*s", "damping gain kd", always),
      BASIN_FIELD_SINCE(2, "samples", kp, f64, f64, 1, "N*m",
                        "attitude gain kp of the quaternion_pd law; 0 for the seed's laws", always),
      BASIN_FIELD("samples", wheel_inertia, f64, f64, 3, "kg*m^2",
                  "axial inertias of the three wheels on the body axes", gyrostat),
      BASIN_FIELD_SINCE(3, "samples", n, f64, f64, 3, "",
                        "target axis n of the run (drawn by control.target), body frame", target),
      BASIN_FIELD_SINCE(3, "samples", m, f64, f64, 3, "",
                        "target axis m of the run (drawn by control.target), body frame", target),
      BASIN_FIELD("samples", wheel_momentum0, f64, f64, 3, "N*m*s",
                  "initial wheel angular momentum H relative to the body", gyrostat),
  };
}

// What the run computed.
std::vector<SampleField> output_fields() {
  return {
      BASIN_OUT("samples", outcome, i32, e8, 1, "", outcome_codes_description(), always),
      BASIN_OUT("samples", certified, i32, i8, 1, "",
                "1 when convergence was decided by the Lyapunov-level certificate", always),
      BASIN_OUT("samples", t_settle, f64, f64, 1, "s",
                "last time max(err_n, err_m) >= the angle tolerance; NaN unless converged", always),
      BASIN_OUT("samples", t_end, f64, f64, 1, "s", "time at which the run stopped", always),
      BASIN_OUT("samples", err_n_final, f64, f64, 1, "rad",
                "final angle between alpha and n, atan2(|alpha x n|, alpha . n)", always),
      BASIN_OUT("samples", err_m_final, f64, f64, 1, "rad",
                "final angle between beta and m, atan2(|beta x m|, beta . m)", always),
      BASIN_OUT("samples", V0, f64, f64, 1, "J", "Lyapunov function V at t = 0", always),
      BASIN_OUT("samples", V_final, f64, f64, 1, "J", "Lyapunov function V at t_end", always),
      BASIN_OUT("samples", invariant_drift, f64, f64, 1, "",
                "max over the run of ||alpha|-1|, ||beta|-1|, |alpha . beta|", always),
      BASIN_OUT("samples", alpha_final, f64, f64, 3, "", "alpha at t_end, body frame", always),
      BASIN_OUT("samples", beta_final, f64, f64, 3, "", "beta at t_end, body frame", always),
      BASIN_OUT("samples", omega_rel_final, f64, f64, 3, "rad/s",
                "angular velocity relative to the orbital frame at t_end, body frame", always),
      BASIN_OUT("samples", wheel_momentum_final, f64, f64, 3, "N*m*s",
                "wheel angular momentum H relative to the body at t_end", gyrostat),
      BASIN_OUT("samples", wheel_momentum_max, f64, f64, 1, "N*m*s",
                "max over the accepted steps of |H|, the wheel momentum the run needed", gyrostat),
      BASIN_OUT("samples", omega_rel_max, f64, f64, 1, "rad/s",
                "max over the accepted steps of |omega_rel|", always),
      BASIN_OUT_SINCE(2, "samples", window_start, f64, f64, 1, "s",
                      "start of the final window, max(0, t_end - convergence.window)", always),
      BASIN_OUT_SINCE(2, "samples", err_n_rms_window, f64, f64, 1, "rad",
                      "time-weighted RMS of err_n over the final window", always),
      BASIN_OUT_SINCE(2, "samples", err_m_rms_window, f64, f64, 1, "rad",
                      "time-weighted RMS of err_m over the final window", always),
      BASIN_OUT_SINCE(2, "samples", err_n_max_window, f64, f64, 1, "rad",
                      "max of err_n over the final window", always),
      BASIN_OUT_SINCE(2, "samples", err_m_max_window, f64, f64, 1, "rad",
                      "max of err_m over the final window", always),
      BASIN_OUT_SINCE(
          2, "samples", torque_peak, f64, f64, 3, "N*m",
          "max over the accepted steps of |M_i|, the applied actuator torque per body axis",
          always),
      BASIN_OUT_SINCE(2, "samples", torque_rms, f64, f64, 1, "N*m",
                      "RMS of |M| over [0, t_end], sqrt(integral |M|^2 dt / t_end)", always),
      BASIN_OUT_SINCE(2, "samples", control_effort, f64, f64, 1, "N*m*s",
                      "integral of |M| dt over [0, t_end]", always),
      BASIN_OUT_SINCE(2, "samples", saturated_fraction, f64, f64, 1, "",
                      "fraction of [0, t_end] with an actuator limit acting", always),
      BASIN_OUT_SINCE(2, "samples", wheel_momentum_peak, f64, f64, 3, "N*m*s",
                      "max over the accepted steps of |H_i| per wheel", gyrostat),
      BASIN_OUT_SINCE(2, "samples", momentum_limit_time, f64, f64, 1, "s",
                      "time with a wheel at actuator.wheel_momentum_max", gyrostat),
      BASIN_OUT("samples", n_steps, i64, i64, 1, "", "accepted integrator steps", always),
      BASIN_OUT("samples", n_rhs, i64, i64, 1, "", "right-hand side evaluations", always),
  };
}

// Not reproducible, hence kept out of /samples.
std::vector<SampleField> diagnostic_fields() {
  return {
      BASIN_FIELD("diagnostics", wall_seconds, f64, f64, 1, "s", "wall-clock time of the run",
                  always),
  };
}
#undef BASIN_FIELD
#undef BASIN_OUT
#undef BASIN_FIELD_SINCE
#undef BASIN_OUT_SINCE
}  // namespace

const std::vector<SampleField>& sample_fields() {
  // The groups above one after the other: every field, in file order.
  static const std::vector<SampleField> fields = [] {
    std::vector<SampleField> all;
    for (const auto& group :
         {identity_fields(), input_fields(), output_fields(), diagnostic_fields()})
      all.insert(all.end(), group.begin(), group.end());
    return all;
  }();
  return fields;
}

namespace {

// The HDF5 objects of a results file being written that outlive the writing steps, so that the
// error path (discard_failed_file) can release the disk space before they are closed.
struct ResultsFileHandles {
  struct OpenField {
    const SampleField* field;
    h5::Handle dset;
    hid_t mtype;  // memory type of the writes
  };
  h5::Handle file, samples, diagnostics, part_group, digest_set;
  std::vector<OpenField> open;
};

// The dimension scales of /samples (docs/RESULTS.md#dimensions).
struct SampleScales {
  h5::Handle run, xyz, xyz_col;
};

void write_stopping_attributes(hid_t root, const StoppingAttributes& a) {
  h5::write_attr(root, "stopping_rules", a.rules);
  h5::write_attr(root, "stopping_met", std::int64_t{a.met ? 1 : 0});
  h5::write_attr_u64(root, "stopping_block", a.block);
  h5::write_attr_u64(root, "stopping_blocks", a.blocks);
  h5::write_attr_u64(root, "stopping_samples_max", a.samples_max);
  h5::write_attr(root, "stopping_confidence", a.confidence);
  h5::write_attr(root, "stopping_p_converged_low", a.p_low);
  h5::write_attr(root, "stopping_p_converged_high", a.p_high);
}

// The root's attributes: what the file is, the study that made it, and complete = 0.
void write_root_attributes(hid_t root, const ResultsMeta& meta) {
  // complete = 0 goes in first: a reader that finds a file cut short (the process killed
  // while writing) sees an incomplete file, never a plausible short one.
  h5::write_attr(root, "format", std::string(kFormat));
  h5::write_attr(root, "format_version", std::int64_t{kFormatVersion});
  h5::write_attr(root, "engine_version", meta.engine_version);
  h5::write_attr(root, "created_utc", utc_now_iso8601());
  h5::write_attr(root, "config", meta.config_text);
  h5::write_attr(root, "config_resolved", meta.config_resolved);
  h5::write_attr(root, "overrides", meta.overrides);
  h5::write_attr(root, "warnings", meta.warnings);
  h5::write_attr(root, "command_line", meta.command_line);
  h5::write_attr(root, "convergence_rule", meta.convergence_rule);
  h5::write_attr_u64(root, "seed", meta.seed);
  h5::write_attr_u64(root, "n_samples", meta.n_samples);
  if (!meta.method_resolved.empty())
    h5::write_attr(root, "integrator_method_resolved", meta.method_resolved);
  if (meta.stopping) write_stopping_attributes(root, *meta.stopping);
  if (!meta.cases_sha256.empty()) {
    h5::write_attr(root, "cases_file", meta.cases_file);
    h5::write_attr(root, "cases_sha256", meta.cases_sha256);
  }
  h5::write_attr(root, "complete", std::int64_t{0});
}

}  // namespace

std::string process_command_line() {
  std::FILE* f = std::fopen("/proc/self/cmdline", "rb");
  if (f == nullptr) return {};
  std::string raw;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) raw.append(buf, n);
  std::fclose(f);
  std::string out;
  std::size_t start = 0;
  while (start < raw.size()) {
    std::size_t end = raw.find('\0', start);
    if (end == std::string::npos) end = raw.size();
    const std::string arg = raw.substr(start, end - start);
    const bool plain = !arg.empty() && arg.find_first_not_of(
                                           "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                           "0123456789_@%+=:,./-") == std::string::npos;
    if (!out.empty()) out += ' ';
    if (plain) {
      out += arg;
    } else {  // 'it'\''s': a single quote closes, is escaped, and reopens
      out += '\'';
      for (char c : arg) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
      out += '\'';
    }
    start = end + 1;
  }
  return out;
}

namespace {

// The groups of the per-run fields, /samples and /diagnostics.
void create_field_groups(ResultsFileHandles& h) {
  h.samples = h5::create_group(h.file.get(), "/samples");
  h5::write_attr(h.samples.get(), "description",
                 std::string("one dataset per field of a run, first dimension = row"));
  h.diagnostics = h5::create_group(h.file.get(), "/diagnostics");
  h5::write_attr(h.diagnostics.get(), "description",
                 std::string("per-run values that are not reproducible (timings)"));
}

// The dimension scales of /samples: `run` (the row number), `xyz` and `xyz_col` (the
// components of vectors and of the rows and columns of 3x3 matrices), so that netCDF
// readers and xarray see named dimensions instead of phony ones.
SampleScales create_sample_scales(hid_t samples, std::uint64_t rows) {
  SampleScales s;
  s.run =
      h5::create_dataset(samples, kRunScale, H5T_STD_I64LE, {rows}, {kChunkRows, kDeflateLevel});
  h5::set_scale(s.run.get(), kRunScale);
  h5::write_attr(s.run.get(), "description",
                 std::string("row number of /samples (dimension scale)"));
  s.xyz = h5::write_string_dataset(samples, kXyzScale, {"x", "y", "z"});
  h5::set_scale(s.xyz.get(), kXyzScale);
  h5::write_attr(s.xyz.get(), "description",
                 std::string("component of a vector, or row of a 3x3 matrix, body frame"));
  s.xyz_col = h5::write_string_dataset(samples, kXyzColScale, {"x", "y", "z"});
  h5::set_scale(s.xyz_col.get(), kXyzColScale);
  h5::write_attr(s.xyz_col.get(), "description", std::string("column of a 3x3 matrix, body frame"));
  return s;
}

// The empty dataset of field f over `rows` rows, with its attributes and, in /samples, its
// dimension scales; the outcome is stored as the enum `outcome_file`, written from
// `outcome_mem`.
ResultsFileHandles::OpenField create_field_dataset(const ResultsFileHandles& h,
                                                   const SampleField& f, std::uint64_t rows,
                                                   const SampleScales& scales, hid_t outcome_file,
                                                   hid_t outcome_mem) {
  const bool in_samples = std::strcmp(f.group, "samples") == 0;
  const hid_t group = in_samples ? h.samples.get() : h.diagnostics.get();
  const bool is_enum = f.file == FileType::e8;
  h5::Handle d = h5::create_dataset(group, f.name, is_enum ? outcome_file : file_h5type(f.file),
                                    field_shape(f, rows), {kChunkRows, kDeflateLevel});
  if (f.units[0] != '\0') h5::write_attr(d.get(), "units", std::string(f.units));
  h5::write_attr(d.get(), "description", std::string(f.description));
  h5::write_attr(d.get(), "role", std::string(field_role(f)));
  if (f.perturbation != nullptr)
    h5::write_attr(d.get(), "perturbation", std::string(f.perturbation));
  if (in_samples) {
    h5::attach_scale(d.get(), scales.run.get(), 0);
    if (f.width > 1) h5::attach_scale(d.get(), scales.xyz.get(), 1);
    if (f.width == 9) h5::attach_scale(d.get(), scales.xyz_col.get(), 2);
  }
  return {&f, std::move(d), is_enum ? outcome_mem : mem_h5type(f.mem)};
}

// A part file's record digests (ResultsMeta::part_blocks), beside its /part table: the keyed
// digest of each row's stored fields and its study row, which the part blocks give.
class PartDigests {
 public:
  // Creates /part/record_digest when `meta` is a part file's; else the digests are off.
  PartDigests(ResultsFileHandles& h, const ResultsMeta& meta, std::uint64_t rows)
      : blocks_(meta.part_blocks) {
    if (blocks_.empty()) return;
    h.part_group = h5::create_group(h.file.get(), "/part");
    h.digest_set = h5::create_dataset(h.part_group.get(), "record_digest", H5T_STD_U64LE, {rows},
                                      {kChunkRows, kDeflateLevel});
    h5::write_attr(h.digest_set.get(), "description",
                   std::string("keyed digest of each row's /samples fields and its study row "
                               "(docs/RESULTS.md#part-files), checked by basin merge"));
    fields_ =
        stored_sample_fields(meta.gyrostat, meta.sweep, meta.target, meta.perturbation_fields);
    key_ = record_key(meta.config_text, meta.seed);
  }

  // Writes to `dset` the digests of the n records from file row `first` on, the rows that
  // follow the ones written before.
  void write(hid_t dset, std::uint64_t first, std::size_t n, const RunRecord* recs) {
    digests_.resize(n);
    for (std::size_t r = 0; r < n; ++r) {
      while (row_in_block_ >= blocks_.at(block_of_row_).second - blocks_.at(block_of_row_).first) {
        ++block_of_row_;
        row_in_block_ = 0;
      }
      const std::uint64_t study_row = blocks_[block_of_row_].first + row_in_block_++;
      digests_[r] = stored_record_digest(key_, study_row, recs[r], fields_);
    }
    h5::write_rows(dset, H5T_NATIVE_UINT64, first, n, digests_.data());
  }

 private:
  const std::vector<std::pair<std::uint64_t, std::uint64_t>>& blocks_;
  std::vector<SampleField> fields_;
  RecordKey key_;
  std::size_t block_of_row_ = 0;    // the part block of the next row
  std::uint64_t row_in_block_ = 0;  // its place in that block
  std::vector<std::uint64_t> digests_;
};

// Field f's column of the n records recs into `column` (n rows of its bytes); returns the
// bytes of one row.
std::size_t copy_column(const SampleField& f, const RunRecord* recs, std::size_t n,
                        unsigned char* column) {
  const std::size_t bytes = f.width * mem_size(f.mem);
  for (std::size_t r = 0; r < n; ++r)
    std::memcpy(column + r * bytes, reinterpret_cast<const unsigned char*>(&recs[r]) + f.offset,
                bytes);
  return bytes;
}

// Each open field's column of the n records recs, written at file row `first`: the chunks of
// each dataset filtered (shuffle, deflate: h5::filter_chunk) on `parallel`'s threads and written
// as they are; a dataset that does not allow it, or a block that does not start on its chunks,
// through H5Dwrite.
void write_field_columns(const std::vector<ResultsFileHandles::OpenField>& open,
                         const RunRecord* recs, std::uint64_t first, std::size_t n,
                         const ParallelFor& parallel) {
  struct Job {
    std::size_t field;
    std::uint64_t row;  // the chunk's first row, relative to the block
    std::size_t rows;
    std::vector<unsigned char> out;
  };
  std::vector<std::vector<unsigned char>> columns(open.size());
  std::vector<h5::ChunkLayout> layouts(open.size());
  std::vector<Job> jobs;
  for (std::size_t k = 0; k < open.size(); ++k) {
    const SampleField& f = *open[k].field;
    columns[k].resize(n * f.width * mem_size(f.mem));
    const std::size_t bytes = copy_column(f, recs, n, columns[k].data());
    layouts[k] = h5::chunk_layout(open[k].dset.get(), open[k].mtype);
    const h5::ChunkLayout& c = layouts[k];
    if (!c.direct || c.row_bytes != bytes || first % c.chunk_rows != 0) {
      layouts[k].direct = false;
      continue;
    }
    for (std::uint64_t r = 0; r < n; r += c.chunk_rows)
      jobs.push_back(
          {k, r, static_cast<std::size_t>(std::min<std::uint64_t>(c.chunk_rows, n - r)), {}});
  }
  parallel(jobs.size(), [&](std::size_t i) {
    Job& j = jobs[i];
    const h5::ChunkLayout& c = layouts[j.field];
    j.out = h5::filter_chunk(c, columns[j.field].data() + j.row * c.row_bytes, j.rows);
  });
  for (const Job& j : jobs)
    h5::write_filtered_chunk(open[j.field].dset.get(), first + j.row, j.out);
  for (std::size_t k = 0; k < open.size(); ++k)
    if (!layouts[k].direct)
      h5::write_rows(open[k].dset.get(), open[k].mtype, first, n, columns[k].data());
}

// Streams the journal through in blocks into the fields' datasets, the run scale and the part
// digests: one block of records and its columns are all the memory this needs, whatever the
// number of rows.
void write_journal_rows(const ResultsFileHandles& h, const SampleScales& scales,
                        PartDigests& digests, const ResultsJournal& journal,
                        const std::string& path, const std::atomic<bool>* stop,
                        const ParallelFor* parallel) {
  const std::uint64_t rows = journal.rows();
  const std::size_t block =
      static_cast<std::size_t>(std::min<std::uint64_t>(kWriteBlockRows, rows));
  std::vector<RunRecord> recs(block);
  const ParallelFor serial = [](std::size_t count, const std::function<void(std::size_t)>& job) {
    for (std::size_t i = 0; i < count; ++i) job(i);
  };
  for (std::uint64_t first = 0; first < rows; first += block) {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, rows - first));
    if (stop != nullptr && stop->load()) throw Interrupted(path + ": interrupted");
    journal.read(first, n, recs.data());
    write_field_columns(h.open, recs.data(), first, n, parallel != nullptr ? *parallel : serial);
    std::vector<std::int64_t> run(n);
    std::iota(run.begin(), run.end(), static_cast<std::int64_t>(first));
    h5::write_rows(scales.run.get(), H5T_NATIVE_INT64, first, n, run.data());
    if (h.digest_set.valid()) digests.write(h.digest_set.get(), first, n, recs.data());
  }
}

// The tables (/summary, /sweep, ...), each a group of its own outside /samples and
// /diagnostics.
void write_tables(hid_t root, const std::vector<Table>& tables) {
  for (const Table& t : tables) {
    if (t.group.empty() || t.group[0] != '/' || t.group == "/" || t.group == "/samples" ||
        t.group == "/diagnostics") {
      throw std::invalid_argument("table group '" + t.group +
                                  "' must be an absolute path outside /samples, /diagnostics");
    }
    h5::Handle g = h5::create_group(root, t.group);
    for (const Attr& a : t.attrs) write_attr_value(g.get(), a);
    for (const Column& c : t.columns) write_column(g.get(), t.group, c);
    if (t.group == "/sweep") label_sweep_table(g.get(), t);
  }
}

// Marks the file complete, flushes and closes it, and syncs it to disk.
void close_complete_file(ResultsFileHandles& h, const std::string& path) {
  h5::write_attr(h.file.get(), "complete", std::int64_t{1});
  h5::check(H5Fflush(h.file.get(), H5F_SCOPE_GLOBAL), "H5Fflush");
  h.samples.reset();
  h.diagnostics.reset();
  h.file.close("closing the file");
  // The caller renames the temporary into place; syncing first means that after a power
  // loss the final name holds either the old file or the whole new one.
  fsync_path(path);
}

// Everything in the created file h.file: attributes, the fields' datasets filled from the
// journal, the part digests, the tables; then it is closed.
void write_results_contents(ResultsFileHandles& h, const std::string& path, const ResultsMeta& meta,
                            const ResultsJournal& journal,
                            const std::function<std::vector<Table>()>& tables_of,
                            const std::atomic<bool>* stop, const ParallelFor* parallel) {
  const std::uint64_t rows = journal.rows();
  write_root_attributes(h.file.get(), meta);
  create_field_groups(h);
  SampleScales scales = create_sample_scales(h.samples.get(), rows);

  // Committed (a named type, /outcome_t): netCDF reads only named user-defined types.
  const h5::Handle outcome_file = outcome_enum(H5T_STD_I8LE);
  h5::check(H5Tcommit2(h.file.get(), kOutcomeType, outcome_file.get(), H5P_DEFAULT, H5P_DEFAULT,
                       H5P_DEFAULT),
            "cannot commit the outcome type");
  const h5::Handle outcome_mem = outcome_enum(H5T_NATIVE_INT32);
  std::vector<SampleField> fields = sample_fields();
  fields.insert(fields.end(), meta.perturbation_fields.begin(), meta.perturbation_fields.end());
  for (const SampleField& f : fields) {
    if (!stored(f, meta)) continue;
    h.open.push_back(
        create_field_dataset(h, f, rows, scales, outcome_file.get(), outcome_mem.get()));
  }

  PartDigests digests(h, meta, rows);
  write_journal_rows(h, scales, digests, journal, path, stop, parallel);
  h.digest_set.reset();
  h.part_group.reset();
  h.open.clear();
  scales.run.reset();
  scales.xyz.reset();
  scales.xyz_col.reset();

  write_tables(h.file.get(), tables_of());
  close_complete_file(h, path);
}

// After a failed write (a full disk), frees the file's space, closes it and removes it.
void discard_failed_file(ResultsFileHandles& h, const std::string& path) {
  // A failed write leaves HDF5 with data it cannot flush: its close then fails, the file
  // stays open inside the library, and HDF5's own clean-up at exit crashes on it.
  // Truncating the file first frees its space, so that the closes below can write their few
  // metadata blocks and succeed; the file is useless and removed. Through HDF5's own
  // descriptor, so that it is the file HDF5 wrote, whatever the path names now.
  void* handle = nullptr;
  if (h.file.valid() && H5Fget_vfd_handle(h.file.get(), H5P_DEFAULT, &handle) >= 0 &&
      handle != nullptr) {
    if (::ftruncate(*static_cast<int*>(handle), 0) != 0) { /* the closes may still work */
    }
  }
  h.open.clear();
  h.digest_set.reset();
  h.part_group.reset();
  h.samples.reset();
  h.diagnostics.reset();
  h.file.reset();
  ::unlink(path.c_str());
}

}  // namespace

void write_results_file(const std::string& path, const ResultsMeta& meta,
                        const ResultsJournal& journal, const std::vector<Table>& tables,
                        bool exclusive, const std::atomic<bool>* stop) {
  write_results_file(
      path, meta, journal, [&tables] { return tables; }, exclusive, stop, nullptr);
}

void write_results_file(const std::string& path, const ResultsMeta& meta,
                        const ResultsJournal& journal,
                        const std::function<std::vector<Table>()>& tables, bool exclusive,
                        const std::atomic<bool>* stop, const ParallelFor* parallel) {
  h5::ErrorSilencer quiet;
  ResultsFileHandles h;
  bool created = false;
  try {
    h.file = h5::create_file(path, exclusive);
    created = true;
    write_results_contents(h, path, meta, journal, tables, stop, parallel);
  } catch (const std::exception& e) {
    if (created) discard_failed_file(h, path);
    if (dynamic_cast<const Interrupted*>(&e) != nullptr) throw;
    throw std::runtime_error("cannot write results file " + path + ": " + e.what());
  }
}

// ---------------------------------------------------------------------------------------------

struct ResultsReader::Impl {
  std::string path;
  h5::Handle file;

  // Runs fn, prefixing any runtime error with the file's name; range errors pass unchanged.
  template <class Fn>
  auto guard(const std::string& what, Fn&& fn) const {
    h5::ErrorSilencer quiet;
    try {
      return fn();
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("results file " + path + ": " + what + ": " + e.what());
    }
  }

  h5::Handle open_obj(const std::string& obj) const {
    if (!h5::link_exists(file.get(), obj)) throw std::runtime_error("no such object");
    return h5::open_object(file.get(), obj);
  }

  h5::Handle open_dset(const std::string& ds) const {
    if (!h5::link_exists(file.get(), ds)) throw std::runtime_error("no such dataset");
    return h5::open_dataset(file.get(), ds);
  }

  static std::size_t elements(const std::vector<hsize_t>& shape) {
    return static_cast<std::size_t>(
        std::accumulate(shape.begin(), shape.end(), hsize_t{1}, std::multiplies<hsize_t>()));
  }

  // The dataset of field f must exist (when `required`) with the writer's dtype and shape.
  void check_field(const SampleField& f, std::uint64_t rows, bool required) const {
    const std::string ds = dataset_path(f);
    if (!h5::link_exists(file.get(), ds)) {
      if (required) throw std::runtime_error(ds + " is missing");
      return;
    }
    h5::Handle d = open_dataset_or_fail(ds);
    h5::Handle t(h5::check(H5Dget_type(d.get()), ds + ": H5Dget_type"));
    const bool want_float = f.file == FileType::f64;
    const std::size_t want_size = f.file == FileType::i8 || f.file == FileType::e8 ? 1
                                  : f.file == FileType::i32                        ? 4
                                                                                   : 8;
    const H5T_class_t c = H5Tget_class(t.get());
    // The outcome enum of format 3, or the plain int8 codes of the formats before it.
    const bool class_ok = want_float               ? c == H5T_FLOAT
                          : f.file == FileType::e8 ? c == H5T_INTEGER || c == H5T_ENUM
                                                   : c == H5T_INTEGER;
    if (!class_ok || H5Tget_size(t.get()) != want_size) {
      throw std::runtime_error(
          ds + " has the wrong dtype (expected " +
          (want_float ? std::string("float64") : "int" + std::to_string(8 * want_size)) + ")");
    }
    const std::vector<hsize_t> have = h5::dataset_shape(d.get()), want = field_shape(f, rows);
    if (have != want) {
      throw std::runtime_error(ds + " has shape " + shape_text(have) + ", expected " +
                               shape_text(want) + " (n_samples = " + std::to_string(rows) + ")");
    }
  }

  h5::Handle open_dataset_or_fail(const std::string& ds) const {
    h5::Handle o = h5::open_object(file.get(), ds);
    if (H5Iget_type(o.get()) != H5I_DATASET) throw std::runtime_error(ds + " is not a dataset");
    return o;
  }

  static std::string shape_text(const std::vector<hsize_t>& s) {
    std::string out = "(";
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (i > 0) out += ", ";
      out += std::to_string(s[i]);
    }
    out += s.size() == 1 ? ",)" : ")";
    return out;
  }

  // What the constructor verifies (see results_file.hpp).
  void check_structure() const {
    const hid_t root = file.get();
    std::vector<const char*> strings = {"engine_version", "created_utc", "config"};
    if (h5::read_attr_int(root, "format_version") >= 3) {
      strings.push_back("config_resolved");
      strings.push_back("overrides");
    }
    if (h5::read_attr_int(root, "format_version") >= 4) strings.push_back("warnings");
    for (const char* a : strings) {
      if (!h5::attr_exists(root, a) || h5::attr_class(root, a) != H5T_STRING)
        throw std::runtime_error(std::string("root attribute ") + a +
                                 " is missing or not a string");
    }
    for (const char* a : {"seed", "n_samples", "complete"}) {
      if (!h5::attr_exists(root, a) || h5::attr_class(root, a) != H5T_INTEGER)
        throw std::runtime_error(std::string("root attribute ") + a +
                                 " is missing or not an integer");
    }
    const std::int64_t n = h5::read_attr_int(root, "n_samples");
    if (n < 0) throw std::runtime_error("root attribute n_samples is negative");
    const auto rows = static_cast<std::uint64_t>(n);
    for (const char* g : {"/samples", "/diagnostics"}) {
      if (!h5::link_exists(root, g)) throw std::runtime_error(std::string(g) + " is missing");
      h5::Handle o = h5::open_object(root, g);
      if (H5Iget_type(o.get()) != H5I_GROUP)
        throw std::runtime_error(std::string(g) + " is not a group");
    }
    // A file with /sweep has sweep_index; a file with any wheel field has all of them.
    const bool sweep = h5::link_exists(root, "/sweep");
    bool gyrostat = false, target = false;
    for (const SampleField& f : sample_fields()) {
      gyrostat = gyrostat || (f.when == When::gyrostat && h5::link_exists(root, dataset_path(f)));
      target = target || (f.when == When::target && h5::link_exists(root, dataset_path(f)));
    }
    const std::int64_t version = h5::read_attr_int(root, "format_version");
    for (const SampleField& f : sample_fields())
      check_field(f, rows, required(f, version, gyrostat, sweep, target));
    // Format 3 labels its dimensions (docs/RESULTS.md#dimensions).
    if (version >= 3) {
      std::vector<std::string> scales = {std::string("/samples/") + kRunScale,
                                         std::string("/samples/") + kXyzScale,
                                         std::string("/samples/") + kXyzColScale};
      if (sweep) {
        scales.push_back(std::string("/sweep/") + kSweepScale);
        scales.push_back(std::string("/sweep/") + kOutcomeScale);
      }
      for (const std::string& ds : scales) {
        if (!h5::link_exists(root, ds)) throw std::runtime_error(ds + " is missing");
        h5::Handle d = open_dataset_or_fail(ds);
        if (!h5::is_scale(d.get())) throw std::runtime_error(ds + " is not a dimension scale");
      }
    }
    // Every other dataset of /samples (the perturbations' fields): float64, n_samples rows.
    h5::Handle samples = h5::open_group(root, "/samples");
    for (const std::string& name : h5::member_names(samples.get())) {
      const std::string ds = "/samples/" + name;
      h5::Handle d = open_dataset_or_fail(ds);
      if (h5::is_scale(d.get()) && name != kRunScale) continue;  // xyz, xyz_col
      const std::vector<hsize_t> shape = h5::dataset_shape(d.get());
      if (shape.empty() || shape[0] != rows)
        throw std::runtime_error(ds + " has shape " + shape_text(shape) + ", not " +
                                 std::to_string(rows) + " rows (n_samples)");
    }
    // Tables with one row per entry: every column has the same number of rows.
    for (const char* g : {"/sweep", "/equilibria", "/attractors"}) {
      if (!h5::link_exists(root, g)) continue;
      h5::Handle grp = h5::open_object(root, g);
      if (H5Iget_type(grp.get()) != H5I_GROUP)
        throw std::runtime_error(std::string(g) + " is not a group");
      std::optional<hsize_t> k;
      std::string first;
      for (const std::string& name : h5::member_names(grp.get())) {
        const std::string ds = std::string(g) + "/" + name;
        h5::Handle d = open_dataset_or_fail(ds);
        if (name == kOutcomeScale && h5::is_scale(d.get())) continue;  // labels of /sweep/counts
        const std::vector<hsize_t> shape = h5::dataset_shape(d.get());
        if (shape.empty()) throw std::runtime_error(ds + " is a scalar, not a column");
        if (!k) {
          k = shape[0];
          first = ds;
        } else if (shape[0] != *k) {
          throw std::runtime_error(ds + " has " + std::to_string(shape[0]) + " rows but " + first +
                                   " has " + std::to_string(*k));
        }
      }
    }
  }

  // Integers and enums (the outcome codes of format 3) read as integers.
  static bool is_integer(hid_t dset) {
    const H5T_class_t c = h5::dataset_class(dset);
    return c == H5T_INTEGER || c == H5T_ENUM;
  }

  // The codes an enum dataset stores (the outcomes of format 3), as int64, whatever their
  // names: read through the file's own type, which needs no conversion, then widened. (HDF5
  // converts an enum to another enum by member name and gives -1 for a code without a name,
  // such as an outcome of a newer basin; read this way, it comes back as itself.) `read` reads
  // the selected elements given a memory type.
  template <class Read>
  static std::vector<std::int64_t> enum_codes(hid_t dset, std::size_t count, Read&& read) {
    const h5::Handle ft(h5::check(H5Dget_type(dset), "H5Dget_type"));
    const h5::Handle nt(h5::check(H5Tget_native_type(ft.get(), H5T_DIR_ASCEND), "native type"));
    const h5::Handle base(h5::check(H5Tget_super(nt.get()), "H5Tget_super"));
    const std::size_t size = H5Tget_size(nt.get());
    const bool is_signed = H5Tget_sign(base.get()) == H5T_SGN_2;
    if (size != 1 && size != 2 && size != 4 && size != 8)
      throw std::runtime_error("an enum of " + std::to_string(size) + "-byte codes");
    std::vector<unsigned char> raw(count * size);
    if (count > 0) read(nt.get(), raw.data());
    std::vector<std::int64_t> out(count);
    for (std::size_t i = 0; i < count; ++i) {
      const unsigned char* p = raw.data() + i * size;
      std::uint64_t u = 0;
      std::memcpy(&u, p, size);  // little-endian native: the low bytes
      if (is_signed && size < 8 && (u >> (8 * size - 1)) != 0) u |= ~std::uint64_t{0} << (8 * size);
      out[i] = static_cast<std::int64_t>(u);
    }
    return out;
  }

  // Reads `count` elements with `read` (given the memory type) into out: an enum dataset's
  // codes as they are stored (enum_codes), anything else converted by HDF5 to `mtype`.
  template <class T, class Read>
  static void read_into(hid_t dset, hid_t mtype, std::vector<T>& out, Read&& read) {
    if (h5::dataset_class(dset) == H5T_ENUM) {
      const std::vector<std::int64_t> codes = enum_codes(dset, out.size(), read);
      std::transform(codes.begin(), codes.end(), out.begin(),
                     [](std::int64_t v) { return static_cast<T>(v); });
      return;
    }
    read(mtype, out.data());
  }

  template <class T>
  std::vector<T> read_all(const std::string& ds, hid_t mtype, bool need_integer) const {
    h5::Handle d = open_dset(ds);
    if (need_integer && !is_integer(d.get())) throw std::runtime_error("not an integer dataset");
    std::vector<T> out(elements(h5::dataset_shape(d.get())));
    if (!out.empty()) {
      read_into(d.get(), mtype, out, [&](hid_t t, void* buf) {
        h5::check(H5Dread(d.get(), t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf), "H5Dread");
      });
    }
    return out;
  }

  template <class T>
  std::vector<T> read_rows(const std::string& ds, hid_t mtype, bool need_integer,
                           std::uint64_t first, std::size_t n) const {
    h5::Handle d = open_dset(ds);
    if (need_integer && !is_integer(d.get())) throw std::runtime_error("not an integer dataset");
    std::vector<hsize_t> shape = h5::dataset_shape(d.get());
    if (shape.empty()) throw std::runtime_error("scalar dataset has no rows");
    if (first > shape[0] || n > shape[0] - first) {
      throw std::out_of_range("results file " + path + ": " + ds + " rows [" +
                              std::to_string(first) + ", " + std::to_string(first + n) +
                              ") past its " + std::to_string(shape[0]) + " rows");
    }
    shape[0] = n;
    std::vector<T> out(elements(shape));
    read_into(d.get(), mtype, out,
              [&](hid_t t, void* buf) { h5::read_rows(d.get(), t, first, n, buf); });
    return out;
  }
};

void write_tables_file(const std::string& path, const std::vector<Attr>& root_attrs,
                       const std::vector<Table>& tables, bool exclusive) {
  try {
    h5::ErrorSilencer quiet;
    h5::Handle file = h5::create_file(path, exclusive);
    const hid_t root = file.get();
    h5::write_attr(root, "format", std::string(kFormat));
    h5::write_attr(root, "format_version", std::int64_t{kFormatVersion});
    h5::write_attr(root, "engine_version", std::string(BASIN_VERSION));
    h5::write_attr(root, "created_utc", utc_now_iso8601());
    for (const Attr& a : root_attrs) write_attr_value(root, a);
    for (const Table& t : tables) {
      h5::Handle g = h5::create_group(root, t.group);
      for (const Attr& a : t.attrs) write_attr_value(g.get(), a);
      for (const Column& c : t.columns) write_column(g.get(), t.group, c);
    }
    h5::check(H5Fflush(root, H5F_SCOPE_GLOBAL), "H5Fflush");
    file.close("closing the file");
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write: " + e.what());
  }
}

ResultsReader::ResultsReader(const std::string& path) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->guard("cannot read", [&] {
    if (::access(path.c_str(), R_OK) != 0) {
      throw std::runtime_error(std::strerror(errno));
    }
    if (H5Fis_hdf5(path.c_str()) <= 0) throw std::runtime_error("not an HDF5 file");
    impl_->file = h5::open_file_readonly(path);
    const hid_t root = impl_->file.get();
    if (!h5::attr_exists(root, "format") || h5::attr_class(root, "format") != H5T_STRING ||
        h5::read_attr_string(root, "format") != kFormat) {
      throw std::runtime_error("not a basin results file (no root attribute format = \"" +
                               std::string(kFormat) + "\")");
    }
    const std::int64_t v = h5::read_attr_int(root, "format_version");
    if (v > kFormatVersion) {
      throw std::runtime_error("written in results format " + std::to_string(v) +
                               ", newer than this basin understands (" +
                               std::to_string(kFormatVersion) + "); upgrade basin");
    }
    try {
      impl_->check_structure();
    } catch (const std::out_of_range& e) {
      throw std::runtime_error(std::string("the file is damaged: ") + e.what());
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(std::string("the file is damaged: ") + e.what());
    }
    return 0;
  });
}

ResultsReader::~ResultsReader() {
  if (impl_) {
    h5::ErrorSilencer quiet;
    impl_->file.reset();
  }
}
ResultsReader::ResultsReader(ResultsReader&&) noexcept = default;
ResultsReader& ResultsReader::operator=(ResultsReader&&) noexcept = default;

const std::string& ResultsReader::path() const {
  return impl_->path;
}

bool ResultsReader::complete() const {
  return impl_->guard("attribute complete", [&] {
    return h5::attr_exists(impl_->file.get(), "complete") &&
           h5::read_attr_int(impl_->file.get(), "complete") == 1;
  });
}

std::string ResultsReader::attr_string(const std::string& obj, const std::string& name) const {
  return impl_->guard(obj + " attribute " + name, [&] {
    h5::Handle o = impl_->open_obj(obj);
    return h5::read_attr_string(o.get(), name);
  });
}

std::int64_t ResultsReader::attr_int(const std::string& obj, const std::string& name) const {
  return impl_->guard(obj + " attribute " + name, [&] {
    h5::Handle o = impl_->open_obj(obj);
    return h5::read_attr_int(o.get(), name);
  });
}

double ResultsReader::attr_double(const std::string& obj, const std::string& name) const {
  return impl_->guard(obj + " attribute " + name, [&] {
    h5::Handle o = impl_->open_obj(obj);
    return h5::read_attr_double(o.get(), name);
  });
}

bool ResultsReader::has_attr(const std::string& obj, const std::string& name) const {
  return impl_->guard(obj + " attribute " + name, [&] {
    if (!h5::link_exists(impl_->file.get(), obj)) return false;
    h5::Handle o = impl_->open_obj(obj);
    return h5::attr_exists(o.get(), name);
  });
}

std::vector<std::string> ResultsReader::list_attrs(const std::string& obj) const {
  return impl_->guard(obj + " attributes", [&] {
    h5::Handle o = impl_->open_obj(obj);
    return h5::attr_names(o.get());
  });
}

bool ResultsReader::exists(const std::string& p) const {
  return impl_->guard(p, [&] { return h5::link_exists(impl_->file.get(), p); });
}

std::vector<std::string> ResultsReader::list(const std::string& group) const {
  return impl_->guard(group, [&] {
    if (!h5::link_exists(impl_->file.get(), group)) throw std::runtime_error("no such group");
    h5::Handle g = h5::open_group(impl_->file.get(), group);
    return h5::member_names(g.get());
  });
}

std::vector<std::size_t> ResultsReader::shape(const std::string& dataset) const {
  return impl_->guard(dataset, [&] {
    h5::Handle d = impl_->open_dset(dataset);
    const std::vector<hsize_t> s = h5::dataset_shape(d.get());
    return std::vector<std::size_t>(s.begin(), s.end());
  });
}

std::vector<double> ResultsReader::read_f64(const std::string& dataset) const {
  return impl_->guard(dataset,
                      [&] { return impl_->read_all<double>(dataset, H5T_NATIVE_DOUBLE, false); });
}

std::vector<std::int64_t> ResultsReader::read_i64(const std::string& dataset) const {
  return impl_->guard(
      dataset, [&] { return impl_->read_all<std::int64_t>(dataset, H5T_NATIVE_INT64, true); });
}

std::vector<double> ResultsReader::read_rows_f64(const std::string& dataset, std::uint64_t first,
                                                 std::size_t n) const {
  return impl_->guard(dataset, [&] {
    return impl_->read_rows<double>(dataset, H5T_NATIVE_DOUBLE, false, first, n);
  });
}

std::vector<std::int64_t> ResultsReader::read_rows_i64(const std::string& dataset,
                                                       std::uint64_t first, std::size_t n) const {
  return impl_->guard(dataset, [&] {
    return impl_->read_rows<std::int64_t>(dataset, H5T_NATIVE_INT64, true, first, n);
  });
}

std::vector<std::uint64_t> ResultsReader::read_rows_u64(const std::string& dataset,
                                                        std::uint64_t first, std::size_t n) const {
  return impl_->guard(dataset, [&] {
    return impl_->read_rows<std::uint64_t>(dataset, H5T_NATIVE_UINT64, true, first, n);
  });
}

std::uint64_t ResultsReader::n_rows() const {
  return impl_->guard("/samples/index", [&] {
    h5::Handle d = impl_->open_dset("/samples/index");
    const std::vector<hsize_t> s = h5::dataset_shape(d.get());
    if (s.size() != 1) throw std::runtime_error("is not one-dimensional");
    return static_cast<std::uint64_t>(s[0]);
  });
}

void ResultsReader::check_sample_fields(bool gyrostat, bool sweep,
                                        const std::vector<SampleField>& perturbation,
                                        bool target) const {
  impl_->guard("the file is damaged", [&] {
    const std::uint64_t rows = n_rows();
    const std::int64_t version = h5::read_attr_int(impl_->file.get(), "format_version");
    for (const SampleField& f : sample_fields())
      impl_->check_field(f, rows, required(f, version, gyrostat, sweep, target));
    for (const SampleField& f : perturbation) impl_->check_field(f, rows, true);
    return 0;
  });
}

RunRecord ResultsReader::read_record(std::uint64_t row,
                                     const std::vector<SampleField>& perturbation) const {
  RunRecord r{};
  read_records(row, 1, &r, perturbation);
  return r;
}

namespace {
bool is_ranking_field(const SampleField& f) {
  if (std::strcmp(field_role(f), "output") != 0 || f.mem != SampleField::MemType::f64) return false;
  const std::string_view name = f.name;
  return f.width == 1 || (f.width == 3 && name.size() > 5 && name.ends_with("_peak"));
}
}  // namespace

const SampleField* ranking_field(std::string_view name) {
  for (const SampleField& f : sample_fields())
    if (name == f.name && is_ranking_field(f)) return &f;
  return nullptr;
}

std::vector<std::string> ranking_metric_names() {
  std::vector<std::string> out;
  for (const SampleField& f : sample_fields())
    if (is_ranking_field(f)) out.emplace_back(f.name);
  return out;
}

double ranking_value(const SampleField& f, const RunRecord& rec) {
  double v[3];
  std::memcpy(v, reinterpret_cast<const char*>(&rec) + f.offset, f.width * sizeof(double));
  if (f.width == 1) return v[0];
  return std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])});
}

const char* field_role(const SampleField& f) {
  if (std::strcmp(f.group, "samples") != 0) return "diagnostic";
  if (f.offset >= offsetof(RunRecord, out)) return "output";
  if (f.offset < offsetof(RunRecord, alpha0)) return "identity";
  return "input";
}

std::vector<SampleField> perturbation_fields(const StudyConfig& cfg) {
  return perturbation_fields(recorded_slots(cfg));
}

std::vector<SampleField> perturbation_fields(const std::vector<RecordedSlot>& slots) {
  std::vector<SampleField> out;
  for (const RecordedSlot& s : slots) {
    out.push_back({"samples", s.field.name,
                   offsetof(RunRecord, perturbation) + s.offset * sizeof(double),
                   SampleField::MemType::f64, SampleField::FileType::f64, s.field.width,
                   s.field.units, s.field.description, SampleField::When::always, 1, s.section});
  }
  return out;
}

void ResultsReader::read_records(std::uint64_t first, std::size_t n, RunRecord* out,
                                 const std::vector<SampleField>& perturbation) const {
  const std::uint64_t rows = n_rows();
  if (first > rows || n > rows - first) {
    throw std::out_of_range("results file " + impl_->path + ": rows [" + std::to_string(first) +
                            ", " + std::to_string(first + n) + ") past its " +
                            std::to_string(rows) + " rows");
  }
  for (std::size_t i = 0; i < n; ++i) out[i] = RunRecord{};
  if (n == 0) return;
  impl_->guard("reading records", [&] {
    std::vector<unsigned char> column;
    std::vector<SampleField> fields = sample_fields();
    fields.insert(fields.end(), perturbation.begin(), perturbation.end());
    for (const SampleField& f : fields) {
      const std::string ds = dataset_path(f);
      if (!h5::link_exists(impl_->file.get(), ds)) continue;
      h5::Handle d = h5::open_dataset(impl_->file.get(), ds);
      const std::size_t bytes = f.width * mem_size(f.mem);
      column.resize(n * bytes);
      // HDF5 converts the file type to the member's type (e.g. int8 outcome → int32); the
      // outcome enum's codes are read as stored (Impl::enum_codes); doubles are read without
      // conversion, so they come back bit for bit.
      const auto read = [&](hid_t t, void* buf) { h5::read_rows(d.get(), t, first, n, buf); };
      if (h5::dataset_class(d.get()) == H5T_ENUM) {
        if (f.mem != SampleField::MemType::i32)
          throw std::logic_error(ds + ": an enum read into a member that is not int32");
        const std::vector<std::int64_t> codes = Impl::enum_codes(d.get(), n * f.width, read);
        for (std::size_t i = 0; i < codes.size(); ++i) {
          const auto v = static_cast<std::int32_t>(codes[i]);  // the only enum field: i32
          std::memcpy(column.data() + i * sizeof v, &v, sizeof v);
        }
      } else {
        read(mem_h5type(f.mem), column.data());
      }
      for (std::size_t i = 0; i < n; ++i) {
        std::memcpy(reinterpret_cast<unsigned char*>(&out[i]) + f.offset, column.data() + i * bytes,
                    bytes);
      }
    }
    return 0;
  });
}

void attach_stored_cases(const ResultsReader& r, StudyConfig& cfg) {
  if (cfg.cases_file.empty()) return;
  if (!r.has_attr("/", "cases_file") || !r.has_attr("/", "cases_sha256"))
    throw std::runtime_error(fmt::format(
        "{}: the study names a case table ([cases] file = \"{}\") but the file records no "
        "cases_file and cases_sha256; the file is damaged",
        r.path(), cfg.cases_file));
  load_case_table(cfg, r.attr_string("/", "cases_file"), r.attr_string("/", "cases_sha256"));
}

}  // namespace basin
