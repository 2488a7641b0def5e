// The results journal: an append-only binary file of RunRecords, the crash-safe "partial"
// file of a study (docs/MODEL.md#failure-behaviour). A study appends each finished block of
// records with write(2), so a SIGKILL loses only the records still in flight, and
// `basin run --resume` reopens the journal, drops a torn trailing record, and continues. The
// HDF5 results file is written from the journal once the study is complete (results_file.hpp).
//
// File layout (little-endian, native to every platform basin builds on; the journal is a
// scratch file of one machine, never an exchange format):
//
//   offset  size  field
//   0       8     magic "BASINJNL"
//   8       4     journal format version (kJournalVersion)
//   12      4     sizeof(RunRecord), so that a journal written by a build with another
//                 record layout is rejected instead of misread
//   16      8     seed
//   24      8     rows_total (rewritten in place by set_rows_total)
//   32      8     byte length of config_text
//   40      8     byte length of engine_version
//   48      ...   config_text, engine_version, zero padding to a multiple of 8
//   data    ...   whole RunRecords, raw bytes, in append order
//
// Row r of the journal is row r of /samples: the study layer appends in row order.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "model/record.hpp"

namespace basin {

inline constexpr std::uint32_t kJournalVersion = 1;

struct JournalHeader {
  std::string config_text;  // the full TOML text of the study
  std::uint64_t seed = 0;
  std::uint64_t rows_total = 0;  // rows the study will have when complete
  std::string engine_version;
};

// Thread-safety: append() and set_rows_total() must be called from one thread at a time;
// read() and rows() may run concurrently with each other (pread does not move the offset),
// but rows() may lag an append() running on another thread.
class ResultsJournal {
 public:
  // Creates PATH (error if it exists) and writes the header. Throws std::runtime_error with a
  // message naming the path.
  static ResultsJournal create(const std::string& path, const JournalHeader& h);
  // Opens an existing journal for appending; drops a torn trailing partial record (a SIGKILL
  // mid-write) by truncating the file to whole records; fills `h`. Throws std::runtime_error
  // naming the path if it is not a journal or was written with another record layout.
  static ResultsJournal open_existing(const std::string& path, JournalHeader& h);

  ResultsJournal(ResultsJournal&& other) noexcept;
  ResultsJournal& operator=(ResultsJournal&& other) noexcept;
  ResultsJournal(const ResultsJournal&) = delete;
  ResultsJournal& operator=(const ResultsJournal&) = delete;
  ~ResultsJournal();  // closes the file descriptor

  std::uint64_t rows() const { return rows_; }  // whole records stored
  // Appends n records with write(2) directly (no user-space buffering), so a SIGKILL loses
  // nothing already appended. Throws std::runtime_error naming the path on an I/O error.
  void append(const RunRecord* recs, std::size_t n);
  // Reads records [first, first + n) with pread. Throws std::out_of_range past rows().
  void read(std::uint64_t first, std::size_t n, RunRecord* out) const;
  // Rewrites rows_total in the header: a resume with a larger --samples.
  void set_rows_total(std::uint64_t n);
  std::uint64_t rows_total() const { return rows_total_; }
  // fsync(2): makes appended records survive a power loss too (a SIGKILL needs no sync).
  void sync();
  const std::string& path() const { return path_; }

 private:
  ResultsJournal(std::string path, int fd, std::uint64_t data_offset, std::uint64_t rows,
                 std::uint64_t rows_total);

  std::string path_;
  int fd_ = -1;
  std::uint64_t data_offset_ = 0;  // byte offset of record 0
  std::uint64_t rows_ = 0;
  std::uint64_t rows_total_ = 0;
};

}  // namespace basin
