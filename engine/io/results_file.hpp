// The HDF5 results file (docs/MODEL.md#results-file). write_results_file turns a complete
// journal plus the analysis tables into one self-describing file; ResultsReader reads it back
// for `inspect`, `replay`, `compare` and the tests. The layout is documented for users in
// docs/RESULTS.md.
//
// The per-sample fields live in ONE table (sample_fields()) that both the writer and the
// reader walk, so that a field added to RunRecord is stored and read back by adding one row.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "io/journal.hpp"
#include "model/config.hpp"
#include "model/record.hpp"
#include "model/table.hpp"
#include "perturb/registry.hpp"

namespace basin {

// 2: outcome 6 (settled_off_target), the final-window pointing and the actuator statistics.
// 3: /samples/outcome an HDF5 enum of the outcome names; dimension scales run, xyz, xyz_col
//    (/samples) and sweep, outcome (/sweep); root attributes config_resolved and overrides;
//    per-sweep-row basin maps (n_rows, converged_rows); the per-sample target n, m of a sampled
//    control.target.
// 4: outcomes 7 (drifting) and 8 (settled_on_forced_orbit), so /sweep/counts has nine columns;
//    /forced_orbit; the root attribute `warnings`.
inline constexpr int kFormatVersion = 4;
inline constexpr std::size_t kWriteBlockRows = 8192;  // rows read from the journal at a time
inline constexpr std::size_t kChunkRows = 4096;       // chunk length along the sample axis
inline constexpr int kDeflateLevel = 1;  // deflate level of every chunked dataset, after shuffle:
// level 1 writes a study about 12 % faster than level 4 on one thread, for a file 0.9 % larger
// (20 000 rows of the benchmark case; the doubles of /samples hardly compress beyond that).
// The chunks of /samples and /diagnostics go through h5::filter_chunk, which stores the byte
// planes that look random instead of deflating them.

// One per-sample field of /samples (or /diagnostics): where it lives in a RunRecord, how it is
// stored, and what it means.
struct SampleField {
  enum class MemType : std::uint8_t { f64, i32, i64, u64 };  // the RunRecord member's type
  // The dataset's dtype; e8 is an int8 enum of the outcome names (format 3; format 1 and 2
  // files store the same codes as plain int8, which the reader accepts too).
  enum class FileType : std::uint8_t { f64, i8, i32, i64, e8 };
  enum class When : std::uint8_t { always, gyrostat, sweep, target };  // target: sampled
  const char* group;                                                   // "samples" or "diagnostics"
  const char* name;                                                    // dataset name
  std::size_t offset;  // offsetof(RunRecord, member)
  MemType mem;
  FileType file;
  std::size_t width;  // elements per row: 1, 3 or 9
  const char* units;  // "" → none
  const char* description;
  When when;
  int since = 1;  // the results format that added it: older files do not have it
  // A perturbation's recorded field: the perturbation's section (its dataset's attribute
  // `perturbation`), nullptr for the fixed fields.
  const char* perturbation = nullptr;
};

// What a /samples field is (the dataset attribute `role`, results format 4): "identity" (index,
// sweep_index), "input" (a sample's draws, the perturbations' included), "output" (what the
// run computed), or "diagnostic" (/diagnostics). Readers group fields by it, not by name.
const char* field_role(const SampleField& f);
// Every stored RunRecord field, in file order. RunRecord::pad_ and RunRecord::perturbation are
// the only members not listed: the perturbation slots are stored by the fields below.
const std::vector<SampleField>& sample_fields();

// The per-run metrics a selection of kept trajectories ranks by ([output] trajectories): the
// /samples outputs of type f64 with one value per run, and the per-axis peaks (torque_peak,
// wheel_momentum_peak), ranked by their largest axis. nullptr for any other name.
const SampleField* ranking_field(std::string_view name);
std::vector<std::string> ranking_metric_names();
// The value of a ranking field in `rec` (NaN when the run has none, e.g. t_settle of a run that
// did not converge).
double ranking_value(const SampleField& f, const RunRecord& rec);

// The dimension scales of /samples (format 3: `run`, `xyz`, `xyz_col`; docs/RESULTS.md), which
// sit beside the fields: a reader that lists /samples skips them with this.
bool is_samples_scale(const std::string& name);

// The /samples fields the active perturbations of `cfg` record (perturb/registry.hpp), each
// at its place in RunRecord::perturbation.
std::vector<SampleField> perturbation_fields(const StudyConfig& cfg);
// The same from the slots the study's perturbations record (perturb/registry.hpp).
std::vector<SampleField> perturbation_fields(const std::vector<RecordedSlot>& slots);

// Whether a results file of a study with these properties stores field f (its `when`).
inline bool field_stored(const SampleField& f, bool gyrostat, bool sweep, bool target) {
  switch (f.when) {
    case SampleField::When::always:
      return true;
    case SampleField::When::gyrostat:
      return gyrostat;
    case SampleField::When::sweep:
      return sweep;
    case SampleField::When::target:
      return target;
  }
  return true;
}

// The /samples fields a file of a study with these properties stores, in file order (not the
// /diagnostics ones): what a part file's record digests cover.
std::vector<SampleField> stored_sample_fields(bool gyrostat, bool sweep, bool target,
                                              const std::vector<SampleField>& perturbation);
// The keyed digest (io/journal.hpp, record_digest) of the bytes of `rec`'s `fields`, one after
// the other, at study row `row`: the value /part/record_digest stores for each row of a part
// file, which `basin merge` checks, so that a part whose /samples were edited (or whose rows
// were swapped) after it was written is refused.
std::uint64_t stored_record_digest(const RecordKey& key, std::uint64_t row, const RunRecord& rec,
                                   const std::vector<SampleField>& fields);

// The command line of this process as a POSIX shell would take it back: the arguments of
// /proc/self/cmdline, each one single-quoted when it holds anything but letters, digits and
// _@%+=:,./-, separated by spaces; "" where the system does not say (no /proc).
std::string process_command_line();

// What a results file records of a study that ran under a stopping rule (`basin run --until`;
// the root attributes `stopping_*`, docs/RESULTS.md#root-attributes). A file that has them was
// looked at after every block, so `basin check` and `basin compare` judge it by anytime-valid
// confidence sequences (docs/STATISTICS.md#studies-that-stop-when-decided).
struct StoppingAttributes {
  std::string rules;              // every rule the study ran under, oldest first, "; "-separated
  bool met = false;               // the last invocation stopped because its rule held
  std::uint64_t block = 0;        // rows per look
  std::uint64_t blocks = 0;       // looks: ceil(rows / block)
  std::uint64_t samples_max = 0;  // the most rows the study may run (its samples)
  double confidence = 0.95;
  double p_low = 0.0, p_high = 1.0;  // P(converged)'s sequence at the end
};

struct ResultsMeta {
  std::string config_text;       // the study file as the user wrote it (root attribute config)
  std::string config_resolved;   // every key with its value (io/config_writer.hpp)
  std::string overrides;         // command-line overrides of the config, e.g. "--samples 100"
  std::string warnings;          // what `basin validate` warns about, one per line (format 4)
  std::string command_line;      // the command that wrote the file (process_command_line)
  std::string convergence_rule;  // the rule that judged the runs: "window" or "instantaneous"
  std::uint64_t seed = 0;
  std::uint64_t n_samples = 0;
  std::string engine_version;
  bool gyrostat = false;  // store wheel_inertia, wheel_momentum0, wheel_momentum_final
  bool sweep = false;     // store sweep_index
  bool target = false;    // store n, m (a sampled control.target)
  // The fields the study's active perturbations record (perturbation_fields below).
  std::vector<SampleField> perturbation_fields;
  // For a study with integrator.method = "auto": the stepper the runs used (root attribute
  // integrator_method_resolved); empty for a study that names its method.
  std::string method_resolved;
  // A study with a case table ([cases] file): the table's absolute path and the SHA-256 of its
  // bytes (root attributes cases_file, cases_sha256); empty without one.
  std::string cases_file;
  std::string cases_sha256;
  // A part file (docs/RESULTS.md#part-files): the study rows of the journal's rows, as blocks
  // [begin, end) in journal order; non-empty makes the writer store /part/record_digest, each
  // row's stored_record_digest keyed with record_key(config_text, seed) at its study row.
  std::vector<std::pair<std::uint64_t, std::uint64_t>> part_blocks;
  std::optional<StoppingAttributes> stopping;  // a study run with --until
};

// Writes a complete results file at PATH (overwrites PATH, which the caller names as a
// temporary): root attrs format="basin-results", format_version, engine_version, created_utc
// (ISO 8601 Z), config, config_resolved, overrides, command_line, seed, n_samples, complete=0;
// /samples/* from the journal's rows in row order, read and written in blocks of at most
// kWriteBlockRows rows (memory stays flat for 10^6 rows); every table; /diagnostics/wall_seconds;
// then sets complete=1, flushes, closes and fsyncs the file. Throws std::runtime_error naming PATH
// on any HDF5 or I/O error. With `exclusive`, PATH must not exist (H5F_ACC_EXCL: O_CREAT | O_EXCL,
// so a symbolic link at PATH, even a dangling one, is never followed) — how the runner creates its
// temporary. With `stop`, a block of rows is written only while it is unset: once set, PATH is
// removed and Interrupted (io/output_file.hpp) thrown.
void write_results_file(const std::string& path, const ResultsMeta& meta,
                        const ResultsJournal& journal, const std::vector<Table>& tables,
                        bool exclusive = false, const std::atomic<bool>* stop = nullptr);

// Runs job(0) … job(n − 1), in any order, possibly at once on several threads (the caller's
// pool: this layer starts no threads of its own).
using ParallelFor = std::function<void(std::size_t n, const std::function<void(std::size_t)>& job)>;

// The same file, for a caller that builds the tables while /samples is written: `tables` is
// called once, after /samples and /diagnostics are written and before the tables are, from this
// thread. With `parallel`, each block's chunks are compressed through it (h5::filter_chunk) and
// written as they are; the file reads the same, byte for byte in every dataset.
void write_results_file(const std::string& path, const ResultsMeta& meta,
                        const ResultsJournal& journal,
                        const std::function<std::vector<Table>()>& tables, bool exclusive,
                        const std::atomic<bool>* stop, const ParallelFor* parallel);

// Runs job(0) … job(n − 1), in any order, possibly at once on several threads (the caller's
// pool: this layer starts no threads of its own).
using ParallelFor = std::function<void(std::size_t n, const std::function<void(std::size_t)>& job)>;

// The same file, for a caller that builds the tables while /samples is written: `tables` is
// called once, after /samples and /diagnostics are written and before the tables are, from this
// thread. With `parallel`, each block's chunks are compressed through it (h5::filter_chunk) and
// written as they are; the file reads the same.
void write_results_file(const std::string& path, const ResultsMeta& meta,
                        const ResultsJournal& journal,
                        const std::function<std::vector<Table>()>& tables, bool exclusive,
                        const ParallelFor* parallel);

// Writes `tables` (and root attributes format, format_version, engine_version, created_utc,
// plus `root_attrs`) to a new HDF5 file at PATH (overwritten): the output of commands that
// produce tables but no /samples, such as `basin falsify -o` (/falsify). Throws
// std::runtime_error naming PATH on any HDF5 or I/O error. With `exclusive`, as above.
void write_tables_file(const std::string& path, const std::vector<Attr>& root_attrs,
                       const std::vector<Table>& tables, bool exclusive = false);

// Reads a results file. Use a reader from one thread at a time; Debian's HDF5 is built
// thread-safe, so separate readers on separate threads are safe but serialised by its lock.
class ResultsReader {
 public:
  // Throws std::runtime_error naming the file if it cannot be opened, is not a basin results
  // file, or has a newer format_version than this build understands, and naming the damaged
  // part if its structure is not what the writer writes: a root attribute missing or of the
  // wrong kind; a /samples or /diagnostics dataset missing (of the always-stored fields), of
  // another dtype or shape, or with another row count than n_samples; the columns of /sweep,
  // /equilibria or /attractors of unequal lengths.
  explicit ResultsReader(const std::string& path);
  ~ResultsReader();
  ResultsReader(ResultsReader&&) noexcept;
  ResultsReader& operator=(ResultsReader&&) noexcept;
  ResultsReader(const ResultsReader&) = delete;
  ResultsReader& operator=(const ResultsReader&) = delete;

  const std::string& path() const;
  bool complete() const;  // root attribute complete == 1

  // obj is a group or dataset path, "/" for root. Throw std::runtime_error if the attribute
  // is missing or of another kind (attr_double accepts integer attributes).
  std::string attr_string(const std::string& obj, const std::string& name) const;
  std::int64_t attr_int(const std::string& obj, const std::string& name) const;
  double attr_double(const std::string& obj, const std::string& name) const;
  bool has_attr(const std::string& obj, const std::string& name) const;
  std::vector<std::string> list_attrs(const std::string& obj) const;

  bool exists(const std::string& path) const;                     // group or dataset
  std::vector<std::string> list(const std::string& group) const;  // member names, sorted
  std::vector<std::size_t> shape(const std::string& dataset) const;
  // Whole dataset, flattened row-major. read_f64 converts integer datasets; read_i64 throws
  // for a floating-point dataset.
  std::vector<double> read_f64(const std::string& dataset) const;
  std::vector<std::int64_t> read_i64(const std::string& dataset) const;
  // Rows [first, first + n) of a dataset, flattened row-major: for streaming 10^6-row files.
  std::vector<double> read_rows_f64(const std::string& dataset, std::uint64_t first,
                                    std::size_t n) const;
  std::vector<std::int64_t> read_rows_i64(const std::string& dataset, std::uint64_t first,
                                          std::size_t n) const;
  // The same for an unsigned 64-bit dataset (the record digests of a part file).
  std::vector<std::uint64_t> read_rows_u64(const std::string& dataset, std::uint64_t first,
                                           std::size_t n) const;

  std::uint64_t n_rows() const;  // rows in /samples
  // Throws std::runtime_error naming the dataset unless every field a study with these
  // properties stores is present with its dtype and shape (the constructor has checked the
  // always-stored ones): the wheel fields for a gyrostat, sweep_index with a sweep, and the
  // given perturbation fields.
  // With `target`, also the per-sample target n, m of a sampled control.target.
  void check_sample_fields(bool gyrostat, bool sweep, const std::vector<SampleField>& perturbation,
                           bool target = false) const;
  // One row of /samples (and /diagnostics) back into a RunRecord, bit-exact, by hyperslab
  // reads; fields the file does not store stay default. Throws std::out_of_range past n_rows().
  // `perturbation` names the study's perturbation fields (perturbation_fields(config)), which
  // live in RunRecord::perturbation; without it they stay zero.
  RunRecord read_record(std::uint64_t row, const std::vector<SampleField>& perturbation = {}) const;
  // Rows [first, first + n) into out[0..n).
  void read_records(std::uint64_t first, std::size_t n, RunRecord* out,
                    const std::vector<SampleField>& perturbation = {}) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The case table of a stored study ([cases] file) attached to `cfg`, from where the study read
// it (the root attribute cases_file) and only with the content it had (cases_sha256): a
// replay's inputs are the table's row. Nothing for a study without a table. Throws
// std::runtime_error when the file records no table, ConfigError when it changed.
void attach_stored_cases(const ResultsReader& r, StudyConfig& cfg);

}  // namespace basin
