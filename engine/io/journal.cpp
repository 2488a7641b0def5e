#include "io/journal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>
#include <vector>

namespace basin {
namespace {

constexpr char kMagic[8] = {'B', 'A', 'S', 'I', 'N', 'J', 'N', 'L'};
constexpr std::size_t kFixedHeaderBytes = 48;
constexpr off_t kRowsTotalOffset = 24;
constexpr std::uint64_t kRecordBytes = sizeof(RunRecord);
constexpr std::uint64_t kStride = kRecordBytes + kJournalChecksumBytes;  // bytes per stored record
constexpr std::size_t kReadPieceRows = 64;  // records per pread of read()
// Records verified per pread when a journal is opened.
constexpr std::uint64_t kScanBlock = 1024;

// A string longer than this in the header is taken as corruption rather than allocated.
constexpr std::uint64_t kMaxHeaderString = std::uint64_t{1} << 30;

[[noreturn]] void fail(const std::string& path, const std::string& what, int err) {
  throw std::runtime_error("results journal " + path + ": " + what +
                           (err != 0 ? std::string(": ") + std::strerror(err) : std::string()));
}

// write(2) until every byte is written; a short write (a full disk, a signal) is retried.
void write_all(int fd, const void* buf, std::size_t n, const std::string& path) {
  const char* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      fail(path, "write failed", errno);
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

void pwrite_all(int fd, const void* buf, std::size_t n, off_t off, const std::string& path) {
  const char* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t w = ::pwrite(fd, p, n, off);
    if (w < 0) {
      if (errno == EINTR) continue;
      fail(path, "write failed", errno);
    }
    p += w;
    off += static_cast<off_t>(w);
    n -= static_cast<std::size_t>(w);
  }
}

// Reads exactly n bytes at off; returns false at end of file before n bytes.
bool pread_all(int fd, void* buf, std::size_t n, off_t off, const std::string& path) {
  char* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, n, off);
    if (r < 0) {
      if (errno == EINTR) continue;
      fail(path, "read failed", errno);
    }
    if (r == 0) return false;
    p += r;
    off += static_cast<off_t>(r);
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

void put_u32(unsigned char* p, std::uint32_t v) {
  std::memcpy(p, &v, sizeof v);
}
void put_u64(unsigned char* p, std::uint64_t v) {
  std::memcpy(p, &v, sizeof v);
}
std::uint32_t get_u32(const unsigned char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
std::uint64_t get_u64(const unsigned char* p) {
  std::uint64_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::uint64_t padded8(std::uint64_t n) {
  return (n + 7) / 8 * 8;
}

}  // namespace

namespace {

constexpr std::uint64_t kFnvOffset = 14695981039346656037ull;  // FNV-1a 64 offset basis
constexpr std::uint64_t kFnvPrime = 1099511628211ull;

// murmur3's 64-bit finaliser: a bijection that spreads every input bit over the output.
std::uint64_t fmix64(std::uint64_t h) {
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdull;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ull;
  h ^= h >> 33;
  return h;
}

std::uint64_t fnv1a_bytes(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * kFnvPrime;
  return h;
}

}  // namespace

RecordKey record_key(std::string_view identity, std::uint64_t seed) {
  static constexpr char kDomain[] = "basin record digest 1";
  std::uint64_t h = fnv1a_bytes(kFnvOffset, kDomain, sizeof kDomain);
  h = fnv1a_bytes(h, identity.data(), identity.size());
  unsigned char s[8];
  put_u64(s, seed);
  h = fnv1a_bytes(h, s, sizeof s);
  RecordKey k;
  k.k0 = fmix64(h);
  k.k1 = fmix64(h ^ 0x9e3779b97f4a7c15ull);
  return k;
}

std::uint64_t record_digest(const RecordKey& key, std::uint64_t row, const void* bytes,
                            std::size_t n) {
  std::uint64_t h = key.k0;
  h = (h ^ row) * kFnvPrime;
  const auto* p = static_cast<const unsigned char*>(bytes);
  for (std::size_t i = 0; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    h = (h ^ w) * kFnvPrime;
  }
  if (n % 8 != 0) {  // never for a RunRecord (static_assert in journal.hpp)
    std::uint64_t w = 0;
    std::memcpy(&w, p + n / 8 * 8, n % 8);
    h = (h ^ w) * kFnvPrime;
  }
  return fmix64(h ^ key.k1);
}

ResultsJournal::ResultsJournal(std::string path, int fd, RecordKey key, std::uint64_t data_offset,
                               std::uint64_t rows, std::uint64_t rows_total)
    : path_(std::move(path)),
      fd_(fd),
      key_(key),
      data_offset_(data_offset),
      rows_(rows),
      rows_total_(rows_total) {}

ResultsJournal::ResultsJournal(ResultsJournal&& o) noexcept
    : path_(std::move(o.path_)),
      fd_(std::exchange(o.fd_, -1)),
      key_(o.key_),
      data_offset_(o.data_offset_),
      rows_(o.rows_),
      rows_total_(o.rows_total_),
      notice_(std::move(o.notice_)),
      needs_repair_(o.needs_repair_) {}

ResultsJournal& ResultsJournal::operator=(ResultsJournal&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(o.path_);
    fd_ = std::exchange(o.fd_, -1);
    key_ = o.key_;
    data_offset_ = o.data_offset_;
    rows_ = o.rows_;
    rows_total_ = o.rows_total_;
    notice_ = std::move(o.notice_);
    needs_repair_ = o.needs_repair_;
  }
  return *this;
}

ResultsJournal::~ResultsJournal() {
  if (fd_ >= 0) ::close(fd_);
}

ResultsJournal ResultsJournal::create(const std::string& path, const JournalHeader& h) {
  // O_EXCL makes "the file must not exist" atomic: two studies racing for one output cannot
  // both succeed. O_APPEND makes every write(2) land at the end of the file whatever the
  // descriptor's offset, so append() needs no seek.
  const int fd =
      ::open(path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_APPEND | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    if (errno == EEXIST) {
      fail(path, "already exists (use --resume to continue it or --overwrite to start over)", 0);
    }
    fail(path, "cannot create", errno);
  }
  const std::uint64_t nc = h.config_text.size(), nv = h.engine_version.size();
  const std::uint64_t data_offset = padded8(kFixedHeaderBytes + nc + nv);
  std::vector<unsigned char> buf(static_cast<std::size_t>(data_offset), 0);
  std::memcpy(buf.data(), kMagic, sizeof kMagic);
  put_u32(buf.data() + 8, kJournalVersion);
  put_u32(buf.data() + 12, static_cast<std::uint32_t>(kStride));
  put_u64(buf.data() + 16, h.seed);
  put_u64(buf.data() + 24, h.rows_total);
  put_u64(buf.data() + 32, nc);
  put_u64(buf.data() + 40, nv);
  std::memcpy(buf.data() + kFixedHeaderBytes, h.config_text.data(), nc);
  std::memcpy(buf.data() + kFixedHeaderBytes + nc, h.engine_version.data(), nv);
  try {
    write_all(fd, buf.data(), buf.size(), path);
    // The header is written once; syncing it now means a journal that exists after a crash
    // always has a readable header.
    if (::fsync(fd) != 0) fail(path, "fsync failed", errno);
  } catch (...) {
    ::close(fd);
    ::unlink(path.c_str());
    throw;
  }
  return ResultsJournal(path, fd, record_key(h.config_text, h.seed), data_offset, 0, h.rows_total);
}

namespace {

// Reads and checks the header of the journal open at fd into h: its magic, format version and
// record size, the seed, the row count and the two strings. Returns the offset of the first
// record.
std::uint64_t read_journal_header(int fd, const std::string& path, JournalHeader& h) {
  unsigned char fixed[kFixedHeaderBytes];
  if (!pread_all(fd, fixed, sizeof fixed, 0, path) ||
      std::memcmp(fixed, kMagic, sizeof kMagic) != 0) {
    fail(path, "not a basin results journal (bad or truncated header)", 0);
  }
  const std::uint32_t version = get_u32(fixed + 8);
  if (version != kJournalVersion) {
    fail(path,
         "journal format version " + std::to_string(version) + " is not " +
             std::to_string(kJournalVersion) +
             (version < kJournalVersion
                  ? " (format 4 keys each record's checksum to its study, which an older "
                    "journal's checksums cannot be verified against); finish it with the "
                    "basin that started it, or rerun the study with --overwrite"
                  : "; rerun the study with --overwrite"),
         0);
  }
  const std::uint32_t rec = get_u32(fixed + 12);
  if (rec != kStride) {
    // The record's layout is RunRecord's (model/record.hpp): its outputs and its
    // kPerturbationSlots perturbation slots; a build that changed either cannot read it.
    fail(path,
         "written by a build with " + std::to_string(rec) + "-byte records, this build has " +
             std::to_string(kStride) + " (" + std::to_string(kPerturbationSlots) +
             " perturbation slots and the outputs of model/record.hpp): the record layout "
             "changed between the two builds, so its runs cannot be read back; finish it with "
             "the basin that started it, or rerun the study with --overwrite",
         0);
  }
  h.seed = get_u64(fixed + 16);
  h.rows_total = get_u64(fixed + 24);
  const std::uint64_t nc = get_u64(fixed + 32), nv = get_u64(fixed + 40);
  if (nc > kMaxHeaderString || nv > kMaxHeaderString) fail(path, "corrupt header", 0);
  h.config_text.assign(static_cast<std::size_t>(nc), '\0');
  h.engine_version.assign(static_cast<std::size_t>(nv), '\0');
  if (!pread_all(fd, h.config_text.data(), h.config_text.size(),
                 static_cast<off_t>(kFixedHeaderBytes), path) ||
      !pread_all(fd, h.engine_version.data(), h.engine_version.size(),
                 static_cast<off_t>(kFixedHeaderBytes + nc), path)) {
    fail(path, "truncated header", 0);
  }
  return padded8(kFixedHeaderBytes + nc + nv);
}

// The records of a journal from the first on that pass their checksum and `check`.
struct VerifiedRecords {
  std::uint64_t rows = 0;  // how many: the records before the first bad one
  bool misplaced = false;  // the first bad record passes its checksum but not `check`
  RunRecord held;          // the record `check` refused
};

// Verifies the `on_disk` whole records of the journal open at fd, from data_offset on, in
// blocks of kScanBlock, up to the first that fails.
VerifiedRecords verify_records(int fd, const std::string& path, std::uint64_t data_offset,
                               std::uint64_t on_disk, const RecordKey& key,
                               const RecordCheck& check) {
  VerifiedRecords v;
  std::vector<unsigned char> buf(static_cast<std::size_t>(kScanBlock * kStride));
  bool bad = false;
  while (v.rows < on_disk && !bad) {
    const std::uint64_t n = std::min(kScanBlock, on_disk - v.rows);
    if (!pread_all(fd, buf.data(), static_cast<std::size_t>(n * kStride),
                   static_cast<off_t>(data_offset + v.rows * kStride), path)) {
      fail(path, "shorter than its size while reading (is another process truncating it?)", 0);
    }
    for (std::uint64_t i = 0; i < n; ++i, ++v.rows) {
      const unsigned char* p = buf.data() + i * kStride;
      if (get_u64(p + kRecordBytes) != record_digest(key, v.rows, p, kRecordBytes)) {
        bad = true;
        break;
      }
      if (check) {
        std::memcpy(&v.held, p, kRecordBytes);
        if (!check(v.rows, v.held)) {
          bad = v.misplaced = true;
          break;
        }
      }
    }
  }
  return v;
}

// What opening the journal found wrong, for the user: the first bad record and what happens to
// it and the ones after it, or a torn last record; "" when nothing.
std::string damage_notice(const VerifiedRecords& v, std::uint64_t on_disk, std::uint64_t torn) {
  if (v.rows < on_disk) {
    return "record " + std::to_string(v.rows) + " of " + std::to_string(on_disk) +
           (v.misplaced ? " passes its checksum but holds sample " + std::to_string(v.held.index) +
                              " of sweep row " + std::to_string(v.held.sweep_index) +
                              ", not its row's (a record was moved or copied)"
                        : std::string(" fails its checksum (the file was damaged or edited)")) +
           "; keeping the " + std::to_string(v.rows) + " records before it and running the other " +
           std::to_string(on_disk - v.rows) + " again";
  }
  if (torn != 0) return "dropped a torn last record (" + std::to_string(torn) + " bytes)";
  return std::string();
}

}  // namespace

ResultsJournal ResultsJournal::open_existing(const std::string& path, JournalHeader& h,
                                             const RecordCheck& check) {
  const int fd = ::open(path.c_str(), O_RDWR | O_APPEND | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) fail(path, "cannot open", errno);
  try {
    const std::uint64_t data_offset = read_journal_header(fd, path, h);
    struct stat st {};
    if (::fstat(fd, &st) != 0) fail(path, "fstat failed", errno);
    const auto size = static_cast<std::uint64_t>(st.st_size);
    if (size < data_offset) fail(path, "truncated header", 0);
    // A SIGKILL in the middle of append() can leave part of a record at the end. Its bytes are
    // not a record, so they are cut off; the sample is simply run again on resume. Every whole
    // record is verified; the first that fails its checksum and all after it are cut off too.
    const std::uint64_t on_disk = (size - data_offset) / kStride;
    const std::uint64_t torn = (size - data_offset) % kStride;
    const RecordKey key = record_key(h.config_text, h.seed);
    const VerifiedRecords verified = verify_records(fd, path, data_offset, on_disk, key, check);
    std::string notice = damage_notice(verified, on_disk, torn);
    // A torn tail is cut at once (it is what a SIGKILL leaves, in any journal); damaged records
    // only by repair(), once the caller knows the journal is the one it wants to continue.
    const std::uint64_t whole = data_offset + on_disk * kStride;
    if (torn != 0 && ::ftruncate(fd, static_cast<off_t>(whole)) != 0) {
      fail(path, "cannot truncate the torn last record", errno);
    }
    ResultsJournal j(path, fd, key, data_offset, verified.rows, h.rows_total);
    j.notice_ = std::move(notice);
    j.needs_repair_ = verified.rows != on_disk;
    return j;
  } catch (...) {
    ::close(fd);
    throw;
  }
}

void ResultsJournal::append(const RunRecord* recs, std::size_t n) {
  if (n == 0) return;
  repair();  // O_APPEND writes at the end of the file: cut the unverified tail first
  std::vector<unsigned char> buf(n * static_cast<std::size_t>(kStride));
  for (std::size_t i = 0; i < n; ++i) {
    unsigned char* p = buf.data() + i * kStride;
    std::memcpy(p, &recs[i], kRecordBytes);
    put_u64(p + kRecordBytes, record_digest(key_, rows_ + i, p, kRecordBytes));
  }
  write_all(fd_, buf.data(), buf.size(), path_);
  rows_ += n;
}

void ResultsJournal::read(std::uint64_t first, std::size_t n, RunRecord* out) const {
  if (first > rows_ || n > rows_ - first) {
    throw std::out_of_range("results journal " + path_ + ": rows [" + std::to_string(first) + ", " +
                            std::to_string(first + n) + ") past its " + std::to_string(rows_) +
                            " rows");
  }
  // Read in pieces of kReadPieceRows through one small buffer: a buffer for a whole block of a
  // writer (8192 records, 7 MB) would be fresh memory, page-faulted in, on every call.
  std::vector<unsigned char> buf(std::min<std::size_t>(n, kReadPieceRows) *
                                 static_cast<std::size_t>(kStride));
  for (std::size_t done = 0; done < n;) {
    const std::size_t m = std::min<std::size_t>(n - done, kReadPieceRows);
    const std::uint64_t row = first + done;
    const auto off = static_cast<off_t>(data_offset_ + row * kStride);
    if (!pread_all(fd_, buf.data(), m * kStride, off, path_)) {
      fail(path_, "shorter than its row count (was it truncated by another process?)", 0);
    }
    for (std::size_t i = 0; i < m; ++i) {
      const unsigned char* p = buf.data() + i * kStride;
      if (get_u64(p + kRecordBytes) != record_digest(key_, row + i, p, kRecordBytes)) {
        fail(path_,
             "record " + std::to_string(row + i) +
                 " fails its checksum (the file was damaged after it was opened); run the study "
                 "again with --resume",
             0);
      }
      std::memcpy(&out[done + i], p, kRecordBytes);
    }
    done += m;
  }
}

void ResultsJournal::repair() {
  if (!needs_repair_) return;
  if (::ftruncate(fd_, static_cast<off_t>(data_offset_ + rows_ * kStride)) != 0) {
    fail(path_, "cannot truncate the damaged or torn records", errno);
  }
  needs_repair_ = false;
}

void ResultsJournal::truncate(std::uint64_t n) {
  repair();
  if (n >= rows_) return;
  if (::ftruncate(fd_, static_cast<off_t>(data_offset_ + n * kStride)) != 0) {
    fail(path_, "cannot truncate", errno);
  }
  rows_ = n;
}

void ResultsJournal::set_rows_total(std::uint64_t n) {
  unsigned char b[8];
  put_u64(b, n);
  // On Linux a pwrite through an O_APPEND descriptor appends whatever the offset (pwrite(2),
  // BUGS), so the header is rewritten through a second descriptor opened without O_APPEND.
  const int fd = ::open(path_.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) fail(path_, "cannot open to update the header", errno);
  try {
    pwrite_all(fd, b, sizeof b, kRowsTotalOffset, path_);
    if (::fsync(fd) != 0) fail(path_, "fsync failed", errno);
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  rows_total_ = n;
}

void ResultsJournal::sync() {
  if (::fsync(fd_) != 0) fail(path_, "fsync failed", errno);
}

}  // namespace basin
