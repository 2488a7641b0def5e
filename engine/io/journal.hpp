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
//   12      4     bytes per stored record, sizeof(RunRecord) + 8, so that a journal written
//                 by a build with another record layout is rejected instead of misread
//   16      8     seed
//   24      8     rows_total (rewritten in place by set_rows_total)
//   32      8     byte length of config_text
//   40      8     byte length of engine_version
//   48      ...   config_text, engine_version, zero padding to a multiple of 8
//   data    ...   stored records in append order, each the RunRecord's raw bytes followed by
//                 an 8-byte checksum, the record's keyed digest (record_digest below): of the
//                 row number and those bytes, keyed by the study (its config text as the
//                 header stores it, and the seed)
//
// Row r of the journal is row r of /samples: the study layer appends in row order. The
// checksum covers the row number, so a record copied to another place, appended twice or
// damaged by a single flipped bit fails it; and it is keyed by the study, so a record whose
// plain FNV-1a checksum was recomputed after an edit (what format 3 stored), or a record of
// another study, fails it too. open_existing keeps the records before the first that fails (or
// that the caller's identity check refuses) and cuts off the rest, which the study runs again.
// Version 1 had no checksums, version 2 summed byte by byte, version 3 was plain FNV-1a 64 over
// words; they are refused, saying why.
//
// What the key is and is not: it is derived from the config text and the seed, which the
// journal's header holds, so anyone with basin's source can recompute a digest. It detects
// accidents (bit flips, torn or misplaced records, files of another study) and edits made by
// tools that do not know basin's digest; it is no cryptographic protection against a forger
// who reads this file. The identity check (each record's own sample index and sweep row match
// its row, study/runner.cpp) catches a moved record even with its digest recomputed.
//
// One writer per output: OutputLock (io/output_file.hpp), an flock(2) on `<output>.lock` held
// for the whole of `basin run`, keeps a second process from appending to, resuming or deleting
// the journal.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "model/record.hpp"

namespace basin {

inline constexpr std::uint32_t kJournalVersion = 4;
static_assert(sizeof(RunRecord) % 8 == 0, "the journal checksum sums 64-bit words");
inline constexpr std::size_t kJournalChecksumBytes = 8;

// The key of a study's record digests: two 64-bit words derived from its identity (the config
// text a journal's header stores, or a results file's `config` attribute, and the seed).
struct RecordKey {
  std::uint64_t k0 = 0, k1 = 0;
};
RecordKey record_key(std::string_view identity, std::uint64_t seed);

// The keyed digest of `bytes` at row `row`: FNV-1a 64 over 64-bit little-endian words (the row,
// then the bytes, zero-padded to a whole word) from the offset basis k0 instead of FNV's, then
// xor k1 and the murmur3 64-bit finaliser. Each FNV step h <- (h xor w) * prime is a bijection
// of h, so two inputs that differ in one word or in the row always differ before the
// finaliser, which is a bijection too. The journal's checksum, and the part files' digests
// (/part/record_digest, io/results_file.hpp).
std::uint64_t record_digest(const RecordKey& key, std::uint64_t row, const void* bytes,
                            std::size_t n);

// Refuses a record that passes its checksum but is not the record of its row (the study
// layer's check of its sample index and sweep row): it and every record after it are dropped.
using RecordCheck = std::function<bool(std::uint64_t row, const RunRecord& rec)>;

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
  // mid-write) by truncating the file to whole records; verifies every record's checksum, and
  // with `check` its identity: rows() counts the records before the first that fails, and
  // notice() says what was found. Those damaged records are cut from the file only by repair() (or
  // the first append/truncate), so a journal opened only to be refused keeps them; they are run
  // again. Fills `h`. Throws std::runtime_error naming the path if it is not a journal or was
  // written with another record layout.
  static ResultsJournal open_existing(const std::string& path, JournalHeader& h,
                                      const RecordCheck& check = nullptr);

  ResultsJournal(ResultsJournal&& other) noexcept;
  ResultsJournal& operator=(ResultsJournal&& other) noexcept;
  ResultsJournal(const ResultsJournal&) = delete;
  ResultsJournal& operator=(const ResultsJournal&) = delete;
  ~ResultsJournal();  // closes the file descriptor

  std::uint64_t rows() const { return rows_; }  // whole records stored
  // Appends n records with write(2) directly (no user-space buffering), so a SIGKILL loses
  // nothing already appended. Throws std::runtime_error naming the path on an I/O error.
  void append(const RunRecord* recs, std::size_t n);
  // Reads records [first, first + n) with pread and verifies their checksums. Throws
  // std::out_of_range past rows(), std::runtime_error for a record that fails its checksum.
  void read(std::uint64_t first, std::size_t n, RunRecord* out) const;
  // Rewrites rows_total in the header: a resume with a larger --samples.
  void set_rows_total(std::uint64_t n);
  std::uint64_t rows_total() const { return rows_total_; }
  // Truncates the file to the rows() verified records (no-op if nothing was cut).
  void repair();
  // Cuts the journal to its first n rows (n <= rows()).
  void truncate(std::uint64_t n);
  // What open_existing found wrong and dropped ("" if nothing).
  const std::string& notice() const { return notice_; }
  // fsync(2): makes appended records survive a power loss too (a SIGKILL needs no sync).
  void sync();
  const std::string& path() const { return path_; }

 private:
  ResultsJournal(std::string path, int fd, RecordKey key, std::uint64_t data_offset,
                 std::uint64_t rows, std::uint64_t rows_total);

  std::string path_;
  int fd_ = -1;
  RecordKey key_;                  // of the checksums (record_key of the header)
  std::uint64_t data_offset_ = 0;  // byte offset of record 0
  std::uint64_t rows_ = 0;
  std::uint64_t rows_total_ = 0;
  std::string notice_;
  bool needs_repair_ = false;  // the file has bytes past the verified records
};

// Reads the journal in blocks of 8192 records and calls f(row, record) for each row in order:
// one block is all the memory it needs, whatever the number of rows.
template <class F>
void for_each_journal_row(const ResultsJournal& j, F&& f) {
  constexpr std::size_t kBlock = 8192;
  std::vector<RunRecord> buf(static_cast<std::size_t>(std::min<std::uint64_t>(kBlock, j.rows())));
  for (std::uint64_t first = 0; first < j.rows(); first += kBlock) {
    const std::size_t n =
        static_cast<std::size_t>(std::min<std::uint64_t>(kBlock, j.rows() - first));
    j.read(first, n, buf.data());
    for (std::size_t i = 0; i < n; ++i) f(first + i, static_cast<const RunRecord&>(buf[i]));
  }
}

}  // namespace basin
