// Tests of the results journal (engine/io/journal.hpp): round trip, reopen, the torn-record
// truncation a SIGKILL mid-append needs, and a real SIGKILL of a process that is appending.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "io/journal.hpp"
#include "io/output_file.hpp"

namespace fs = std::filesystem;
using basin::JournalHeader;
using basin::ResultsJournal;
using basin::RunRecord;

namespace {

// A fresh scratch directory per test case, removed afterwards.
struct Scratch {
  fs::path dir;
  Scratch() {
    dir = fs::temp_directory_path() /
          ("basin_journal_" + std::to_string(::getpid()) + "_" + std::to_string(counter()++));
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  std::string file(const std::string& name) const { return (dir / name).string(); }
  static int& counter() {
    static int c = 0;
    return c;
  }
};

// A record whose every field is a function of its row, so that any misplaced or torn byte
// shows up when the row is checked.
RunRecord make_record(std::uint64_t row) {
  RunRecord r;
  r.index = row;
  r.sweep_index = static_cast<std::int32_t>(row % 7);
  for (int k = 0; k < 3; ++k) {
    r.alpha0[k] = std::sin(static_cast<double>(row) + k);
    r.out.omega_rel_final[k] = static_cast<double>(row) * 1e-3 + k;
  }
  for (int k = 0; k < 9; ++k) r.inertia[k] = static_cast<double>(row + static_cast<unsigned>(k));
  r.out.outcome = static_cast<basin::Outcome>(row % 6);
  r.out.t_settle =
      r.out.outcome == basin::Outcome::converged ? 0.5 * static_cast<double>(row) : std::nan("");
  r.out.n_steps = static_cast<std::int64_t>(row) * 3 + 1;
  r.out.n_rhs = static_cast<std::int64_t>(row) * 13 + 7;
  r.wall_seconds = 1.0 / (1.0 + static_cast<double>(row));
  return r;
}

bool same_bytes(const RunRecord& a, const RunRecord& b) {
  return std::memcmp(&a, &b, sizeof(RunRecord)) == 0;
}

std::vector<RunRecord> rows(std::uint64_t first, std::size_t n) {
  std::vector<RunRecord> v;
  for (std::size_t i = 0; i < n; ++i) v.push_back(make_record(first + i));
  return v;
}

JournalHeader header() {
  JournalHeader h;
  h.config_text = "[study]\nname = \"j\"\nsamples = 100\n# ünïcode comment\n";
  h.seed = 1979;
  h.rows_total = 100;
  h.engine_version = "0.1.0-test";
  return h;
}

std::uintmax_t size_of(const std::string& p) {
  return fs::file_size(p);
}

}  // namespace

TEST_CASE("journal: create, append, read, reopen, append again") {
  Scratch s;
  const std::string p = s.file("a.partial");
  const JournalHeader h = header();
  {
    ResultsJournal j = ResultsJournal::create(p, h);
    CHECK(j.rows() == 0);
    CHECK(j.path() == p);
    CHECK(j.rows_total() == 100);
    const auto a = rows(0, 10), b = rows(10, 1), c = rows(11, 29);
    j.append(a.data(), a.size());
    j.append(b.data(), b.size());
    j.append(c.data(), 0);  // appending nothing is a no-op
    j.append(c.data(), c.size());
    CHECK(j.rows() == 40);
    std::vector<RunRecord> back(40);
    j.read(0, 40, back.data());
    for (std::uint64_t i = 0; i < 40; ++i) CHECK(same_bytes(back[i], make_record(i)));
    RunRecord one;
    j.read(17, 1, &one);
    CHECK(same_bytes(one, make_record(17)));
    CHECK_THROWS_AS(j.read(35, 6, back.data()), std::out_of_range);
    CHECK_THROWS_AS(j.read(41, 0, back.data()), std::out_of_range);
  }
  JournalHeader got;
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  CHECK(got.config_text == h.config_text);
  CHECK(got.seed == h.seed);
  CHECK(got.rows_total == h.rows_total);
  CHECK(got.engine_version == h.engine_version);
  REQUIRE(j.rows() == 40);
  const auto d = rows(40, 60);
  j.append(d.data(), d.size());
  CHECK(j.rows() == 100);
  std::vector<RunRecord> back(100);
  j.read(0, 100, back.data());
  for (std::uint64_t i = 0; i < 100; ++i) CHECK(same_bytes(back[i], make_record(i)));

  // A moved-from journal leaves the descriptor with the new owner.
  ResultsJournal moved = std::move(j);
  RunRecord last;
  moved.read(99, 1, &last);
  CHECK(same_bytes(last, make_record(99)));
}

TEST_CASE("journal: a torn trailing record is dropped on reopen") {
  Scratch s;
  const std::string p = s.file("torn.partial");
  std::uintmax_t whole_size = 0;
  {
    ResultsJournal j = ResultsJournal::create(p, header());
    const auto a = rows(0, 5);
    j.append(a.data(), a.size());
    whole_size = size_of(p);
  }
  // What a SIGKILL in the middle of write(2) leaves: the first bytes of record 5.
  const RunRecord r5 = make_record(5);
  {
    std::ofstream f(p, std::ios::binary | std::ios::app);
    f.write(reinterpret_cast<const char*>(&r5), sizeof(RunRecord) / 2 + 3);
  }
  REQUIRE(size_of(p) == whole_size + sizeof(RunRecord) / 2 + 3);

  JournalHeader got;
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  CHECK(j.rows() == 5);
  CHECK(size_of(p) == whole_size);  // the torn bytes are gone from the file itself
  // Appending after the truncation lands on a record boundary.
  const auto b = rows(5, 3);
  j.append(b.data(), b.size());
  std::vector<RunRecord> back(8);
  j.read(0, 8, back.data());
  for (std::uint64_t i = 0; i < 8; ++i) CHECK(same_bytes(back[i], make_record(i)));
}

TEST_CASE("journal: create refuses an existing file and names it") {
  Scratch s;
  const std::string p = s.file("exists.partial");
  { std::ofstream(p) << "precious"; }
  try {
    (void)ResultsJournal::create(p, header());
    FAIL("create on an existing file did not throw");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find(p) != std::string::npos);
  }
  // The existing file is untouched.
  std::ifstream f(p);
  std::string content;
  f >> content;
  CHECK(content == "precious");

  // A journal also refuses to be created over another journal.
  const std::string q = s.file("j.partial");
  { (void)ResultsJournal::create(q, header()); }
  CHECK_THROWS_AS(ResultsJournal::create(q, header()), std::runtime_error);
}

TEST_CASE("journal: open_existing rejects what is not a journal of this build") {
  Scratch s;
  JournalHeader got;
  const std::string missing = s.file("missing.partial");
  try {
    (void)ResultsJournal::open_existing(missing, got);
    FAIL("open_existing on a missing file did not throw");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find(missing) != std::string::npos);
  }

  const std::string text = s.file("text.partial");
  { std::ofstream(text) << "this is not a journal, but it is long enough to have a header......"; }
  CHECK_THROWS_AS(ResultsJournal::open_existing(text, got), std::runtime_error);

  const std::string shortfile = s.file("short.partial");
  { std::ofstream(shortfile) << "BASINJNL"; }  // a header cut short
  CHECK_THROWS_AS(ResultsJournal::open_existing(shortfile, got), std::runtime_error);

  // A journal whose record size differs (another build's RunRecord layout) must not be misread.
  const std::string other = s.file("other.partial");
  { (void)ResultsJournal::create(other, header()); }
  {
    const int fd = ::open(other.c_str(), O_WRONLY);
    REQUIRE(fd >= 0);
    // (Version 2 stores sizeof(RunRecord) + 8: each record is followed by its checksum.)
    const std::uint32_t wrong = sizeof(RunRecord) + 16;
    REQUIRE(::pwrite(fd, &wrong, sizeof wrong, 12) == static_cast<ssize_t>(sizeof wrong));
    ::close(fd);
  }
  try {
    (void)ResultsJournal::open_existing(other, got);
    FAIL("a journal with another record size was accepted");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find("record") != std::string::npos);
  }
}

TEST_CASE("journal: set_rows_total persists and leaves the records alone") {
  Scratch s;
  const std::string p = s.file("grow.partial");
  {
    ResultsJournal j = ResultsJournal::create(p, header());
    const auto a = rows(0, 12);
    j.append(a.data(), a.size());
    const auto before = size_of(p);
    j.set_rows_total(250);
    CHECK(j.rows_total() == 250);
    // The header is rewritten in place, not appended (pwrite on an O_APPEND descriptor would
    // append on Linux).
    CHECK(size_of(p) == before);
    const auto b = rows(12, 3);
    j.append(b.data(), b.size());
  }
  JournalHeader got;
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  CHECK(got.rows_total == 250);
  CHECK(got.seed == 1979);
  CHECK(got.config_text == header().config_text);
  REQUIRE(j.rows() == 15);
  std::vector<RunRecord> back(15);
  j.read(0, 15, back.data());
  for (std::uint64_t i = 0; i < 15; ++i) CHECK(same_bytes(back[i], make_record(i)));
}

TEST_CASE("journal: a process SIGKILLed while appending leaves only whole, correct records") {
  Scratch s;
  const std::string p = s.file("killed.partial");
  { (void)ResultsJournal::create(p, header()); }

  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    // The child appends blocks of varying size as fast as it can until it is killed.
    try {
      JournalHeader h;
      ResultsJournal j = ResultsJournal::open_existing(p, h);
      std::uint64_t next = 0;
      for (std::size_t n = 1;; n = n % 997 + 1) {
        const auto block = rows(next, n);
        j.append(block.data(), block.size());
        next += n;
      }
    } catch (...) {
    }
    ::_exit(3);
  }
  // Wait until the child has appended something, then kill it mid-stream.
  const auto data_start = size_of(p);
  for (int i = 0; i < 2000 && size_of(p) < data_start + 200 * sizeof(RunRecord); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  REQUIRE(::kill(child, SIGKILL) == 0);
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  REQUIRE(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGKILL);

  JournalHeader got;
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  REQUIRE(j.rows() >= 200);
  std::vector<RunRecord> back(static_cast<std::size_t>(j.rows()));
  j.read(0, back.size(), back.data());
  std::size_t bad = 0;
  for (std::uint64_t i = 0; i < back.size(); ++i)
    bad += same_bytes(back[i], make_record(i)) ? 0 : 1;
  CHECK(bad == 0);
  INFO("rows recovered after SIGKILL: " << j.rows());
}

TEST_CASE("journal: a record that fails its checksum and every record after it are not trusted") {
  Scratch s;
  const std::string p = s.file("damaged.partial");
  std::uintmax_t header_size = 0, full_size = 0;
  {
    ResultsJournal j = ResultsJournal::create(p, header());
    header_size = size_of(p);
    const auto a = rows(0, 10);
    j.append(a.data(), a.size());
    full_size = size_of(p);
  }
  const std::uintmax_t stride = (full_size - header_size) / 10;
  REQUIRE(stride == sizeof(RunRecord) + basin::kJournalChecksumBytes);
  // Flip one bit of record 3 (in its outcome, say): the checksum catches it.
  {
    const int fd = ::open(p.c_str(), O_RDWR);
    REQUIRE(fd >= 0);
    const auto off = static_cast<off_t>(header_size + 3 * stride + 17);
    unsigned char b = 0;
    REQUIRE(::pread(fd, &b, 1, off) == 1);
    b ^= 0x10;
    REQUIRE(::pwrite(fd, &b, 1, off) == 1);
    ::close(fd);
  }
  JournalHeader got;
  {
    ResultsJournal j = ResultsJournal::open_existing(p, got);
    CHECK(j.rows() == 3);
    CHECK(j.notice().find("record 3 of 10 fails its checksum") != std::string::npos);
    // Opening alone leaves the file as it was (a journal that is then refused keeps its bytes).
    CHECK(size_of(p) == full_size);
    j.repair();
    CHECK(size_of(p) == header_size + 3 * stride);
    // Appending continues at row 3 with valid records.
    const auto b = rows(3, 7);
    j.append(b.data(), b.size());
  }
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  CHECK(j.rows() == 10);
  CHECK(j.notice().empty());
  std::vector<RunRecord> back(10);
  j.read(0, 10, back.data());
  for (std::uint64_t i = 0; i < 10; ++i) CHECK(same_bytes(back[i], make_record(i)));
}

TEST_CASE("journal: a record copied to another row fails its checksum") {
  Scratch s;
  const std::string p = s.file("dup.partial");
  std::uintmax_t header_size = 0;
  {
    ResultsJournal j = ResultsJournal::create(p, header());
    header_size = size_of(p);
    const auto a = rows(0, 4);
    j.append(a.data(), a.size());
  }
  const std::uintmax_t stride = sizeof(RunRecord) + basin::kJournalChecksumBytes;
  // Append a byte-exact copy of record 1 (with its own checksum) as row 4.
  {
    std::vector<char> rec(stride);
    std::ifstream in(p, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(header_size + stride));
    in.read(rec.data(), static_cast<std::streamsize>(stride));
    std::ofstream out(p, std::ios::binary | std::ios::app);
    out.write(rec.data(), static_cast<std::streamsize>(stride));
  }
  JournalHeader got;
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  CHECK(j.rows() == 4);
  CHECK(!j.notice().empty());
}

TEST_CASE("journal: read verifies checksums of records damaged after opening") {
  Scratch s;
  const std::string p = s.file("late.partial");
  ResultsJournal j = ResultsJournal::create(p, header());
  const std::uintmax_t header_size = size_of(p);
  const auto a = rows(0, 5);
  j.append(a.data(), a.size());
  {
    const int fd = ::open(p.c_str(), O_RDWR);
    REQUIRE(fd >= 0);
    const unsigned char junk = 0xAB;
    REQUIRE(::pwrite(fd, &junk, 1,
                     static_cast<off_t>(header_size +
                                        2 * (sizeof(RunRecord) + basin::kJournalChecksumBytes) +
                                        40)) == 1);
    ::close(fd);
  }
  std::vector<RunRecord> back(5);
  CHECK_THROWS_WITH(j.read(0, 5, back.data()), Catch::Contains("record 2 fails its checksum"));
  CHECK_NOTHROW(j.read(0, 2, back.data()));
}

TEST_CASE("journal: OutputLock is exclusive and is released (and its file removed) at the end") {
  Scratch s;
  const std::string p = s.file("out.h5.lock");
  {
    basin::OutputLock a = basin::OutputLock::acquire(p);
    CHECK(a.held());
    CHECK(fs::exists(p));
    // flock(2) locks belong to the open file description, so even this process cannot take it
    // twice.
    CHECK_THROWS_AS(basin::OutputLock::acquire(p), basin::LockedError);
    // Another process cannot either.
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      try {
        (void)basin::OutputLock::acquire(p);
        ::_exit(0);
      } catch (const basin::LockedError&) {
        ::_exit(7);
      } catch (...) {
        ::_exit(8);
      }
    }
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 7));
  }
  CHECK(!fs::exists(p));
  basin::OutputLock b = basin::OutputLock::acquire(p);  // free again
  CHECK(b.held());
}

TEST_CASE("journal: the checksum is keyed by the study, so a plain FNV-1a one is no checksum") {
  // FNV-1a 64 over 64-bit words of the row and the record: what format 3 stored, and what an
  // editor who does not know basin's key would recompute.
  const auto plain = [](std::uint64_t row, const RunRecord& rec) {
    std::uint64_t h = 14695981039346656037ull;
    h = (h ^ row) * 1099511628211ull;
    const auto* p = reinterpret_cast<const unsigned char*>(&rec);
    for (std::size_t i = 0; i < sizeof rec; i += 8) {
      std::uint64_t w;
      std::memcpy(&w, p + i, 8);
      h = (h ^ w) * 1099511628211ull;
    }
    return h;
  };
  const JournalHeader h = header();
  const basin::RecordKey key = basin::record_key(h.config_text, h.seed);
  const RunRecord r = make_record(5);
  const std::uint64_t d = basin::record_digest(key, 5, &r, sizeof r);
  CHECK(d != plain(5, r));
  CHECK(d != basin::record_digest(key, 6, &r, sizeof r));  // the row is part of it
  CHECK(d != basin::record_digest(basin::record_key(h.config_text, h.seed + 1), 5, &r, sizeof r));
  CHECK(d != basin::record_digest(basin::record_key(h.config_text + " ", h.seed), 5, &r, sizeof r));
  RunRecord edited = r;
  edited.out.outcome = basin::Outcome::diverged;
  CHECK(d != basin::record_digest(key, 5, &edited, sizeof edited));

  // A record moved to another row with the plain checksum recomputed fails the keyed one.
  Scratch s;
  const std::string p = s.file("moved.partial");
  std::uintmax_t header_size = 0;
  {
    ResultsJournal j = ResultsJournal::create(p, h);
    header_size = size_of(p);
    const auto a = rows(0, 6);
    j.append(a.data(), a.size());
  }
  const std::uintmax_t stride = sizeof(RunRecord) + basin::kJournalChecksumBytes;
  {
    const RunRecord r4 = make_record(4);
    const std::uint64_t c = plain(3, r4);
    const int fd = ::open(p.c_str(), O_RDWR);
    REQUIRE(fd >= 0);
    const auto off = static_cast<off_t>(header_size + 3 * stride);
    REQUIRE(::pwrite(fd, &r4, sizeof r4, off) == static_cast<ssize_t>(sizeof r4));
    REQUIRE(::pwrite(fd, &c, sizeof c, off + static_cast<off_t>(sizeof r4)) == sizeof c);
    ::close(fd);
  }
  JournalHeader got;
  ResultsJournal j = ResultsJournal::open_existing(p, got);
  CHECK(j.rows() == 3);
  CHECK(j.notice().find("record 3 of 6 fails its checksum") != std::string::npos);
}

TEST_CASE("journal: the caller's identity check drops a record with a valid checksum") {
  Scratch s;
  const std::string p = s.file("ident.partial");
  {
    ResultsJournal j = ResultsJournal::create(p, header());
    auto a = rows(0, 8);
    a[5].index = 99;  // appended with a valid checksum, but not row 5's sample
    j.append(a.data(), a.size());
  }
  JournalHeader got;
  const basin::RecordCheck own_row = [](std::uint64_t row, const RunRecord& rec) {
    return rec.index == row;
  };
  ResultsJournal j = ResultsJournal::open_existing(p, got, own_row);
  CHECK(j.rows() == 5);
  CHECK(j.notice().find("record 5 of 8 passes its checksum but holds sample 99") !=
        std::string::npos);
  ResultsJournal plain = ResultsJournal::open_existing(p, got);  // no check: all 8 pass
  CHECK(plain.rows() == 8);
}

TEST_CASE("journal: a format-3 journal is refused, saying why") {
  Scratch s;
  const std::string p = s.file("v3.partial");
  { (void)ResultsJournal::create(p, header()); }
  {
    const int fd = ::open(p.c_str(), O_WRONLY);
    REQUIRE(fd >= 0);
    const std::uint32_t v3 = 3;
    REQUIRE(::pwrite(fd, &v3, sizeof v3, 8) == static_cast<ssize_t>(sizeof v3));
    ::close(fd);
  }
  JournalHeader got;
  try {
    (void)ResultsJournal::open_existing(p, got);
    FAIL("a format-3 journal was accepted");
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    CHECK(m.find("journal format version 3 is not 4") != std::string::npos);
    CHECK(m.find("keys each record's checksum to its study") != std::string::npos);
    CHECK(m.find("--overwrite") != std::string::npos);
  }
}
