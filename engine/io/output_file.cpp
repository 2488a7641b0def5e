#include "io/output_file.hpp"

#include <fcntl.h>
#include <fmt/core.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <optional>
#include <system_error>
#include <utility>

#include "model/config.hpp"

namespace basin {

namespace fs = std::filesystem;

namespace {

std::string errno_text(int err) {
  return std::strerror(err);
}

// ---- The process's uncommitted temporaries, for a signal handler ---------------------------
// A fixed table, so that the handler needs no allocation and no lock: a slot is free (0), being
// filled (1) or live (2); the handler unlinks the live ones.
constexpr int kSlots = 16;
constexpr std::size_t kSlotPath = 4096;
struct Slot {
  std::atomic<int> state{0};
  char path[kSlotPath] = {};
};
Slot g_slots[kSlots];

int register_temporary(const std::string& path) {
  if (path.size() >= kSlotPath) return -1;  // too long to remember; removed by the destructor
  for (int i = 0; i < kSlots; ++i) {
    int free = 0;
    if (!g_slots[i].state.compare_exchange_strong(free, 1)) continue;
    std::memcpy(g_slots[i].path, path.c_str(), path.size() + 1);
    g_slots[i].state.store(2, std::memory_order_release);
    return i;
  }
  return -1;
}

void unregister_temporary(int slot) noexcept {
  if (slot >= 0) g_slots[slot].state.store(0, std::memory_order_release);
}

struct FileId {
  dev_t dev;
  ino_t ino;
};

std::optional<FileId> id_of(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return FileId{st.st_dev, st.st_ino};
}

// Removes a stale temporary (one left by a killed process: the caller holds the output's lock,
// so no live basin owns it). unlink(2) removes a symbolic link itself, never its target.
void remove_stale(const std::string& tmp) {
  struct stat st {};
  if (::lstat(tmp.c_str(), &st) != 0) return;
  if (S_ISDIR(st.st_mode))
    throw ConfigError(
        fmt::format("{}: is a directory; basin needs this name for its temporary file", tmp));
  if (::unlink(tmp.c_str()) != 0 && errno != ENOENT)
    throw std::runtime_error(
        fmt::format("{}: cannot remove the stale temporary file: {}", tmp, errno_text(errno)));
}

// The directory an output goes into must exist (a default output may make it).
void check_directory(const std::string& path, const OutputRules& rules) {
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  struct stat st {};
  if (::stat(dir.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode))
      throw ConfigError(fmt::format("{}: {} is not a directory; give another {}", path,
                                    dir.string(), rules.option));
    return;
  }
  if (!rules.create_parent)
    throw ConfigError(fmt::format(
        "{}: the directory {} does not exist; basin does not create directories for an output "
        "it is given: create it first, or give another {}",
        path, dir.string(), rules.option));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    throw std::runtime_error(
        fmt::format("{}: cannot create the directory {}: {}", path, dir.string(), ec.message()));
}

// One name the command will write: the output itself or a name beside it.
void check_name(const std::string& name, bool is_output, const std::vector<std::string>& inputs,
                const std::vector<FileId>& input_ids, const OutputRules& rules) {
  if (const std::optional<FileId> id = id_of(name)) {
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      if (id->dev != input_ids[i].dev || id->ino != input_ids[i].ino) continue;
      throw ConfigError(fmt::format(
          "{}: {} of this command{}; write the {} elsewhere with {}", name,
          inputs[i] == name ? "is an input"
                            : fmt::format("is the same file as {}, an input", inputs[i]),
          inputs[i] == name ? "" : " (through a link)", rules.what, rules.option));
    }
  }
  struct stat st {};
  if (::lstat(name.c_str(), &st) != 0) return;
  if (S_ISLNK(st.st_mode)) {
    // A link at a name beside the output is removed or refused by O_NOFOLLOW, never followed;
    // the output's own name may be a link (the rename replaces the link, not its target), but
    // not one to something that is no regular file, which the user more likely meant to write.
    struct stat target {};
    if (!is_output || ::stat(name.c_str(), &target) != 0 || S_ISREG(target.st_mode)) return;
    throw ConfigError(fmt::format(
        "{}: is a link to {}, not to a regular file; basin writes its {} only to regular files "
        "(give a file name with {})",
        name, file_kind(target.st_mode), rules.what, rules.option));
  }
  if (S_ISREG(st.st_mode)) return;
  if (is_output)
    throw ConfigError(fmt::format(
        "{}: is {}, not a regular file; basin writes its {} only to regular files, and never "
        "replaces anything else (give a file name with {}{})",
        name, file_kind(st.st_mode), rules.what, rules.option,
        rules.allow_stdout ? ", or - for stdout" : ""));
  throw ConfigError(fmt::format("{}: is {}; basin needs this name beside {} for its own file", name,
                                file_kind(st.st_mode), rules.what));
}

}  // namespace

std::string file_kind(unsigned mode) {
  if (S_ISREG(mode)) return "";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

void remove_uncommitted_temporaries() noexcept {
  for (Slot& s : g_slots)
    if (s.state.load(std::memory_order_acquire) == 2) ::unlink(s.path);
}

// ---- OutputLock --------------------------------------------------------------------------------

OutputLock OutputLock::acquire(const std::string& path) {
  // The holder unlinks the lock file when it is done, so the file locked here may have been
  // unlinked between open and flock; then the lock is on a dead inode and the path is tried
  // again, until the locked file is the one the path names.
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0)
      throw std::runtime_error(
          fmt::format("{}: cannot create the lock file: {}", path, errno_text(errno)));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      ::close(fd);
      if (err == EWOULDBLOCK)
        throw LockedError(path +
                          ": another basin process is writing this output (it holds the lock); "
                          "wait for it to finish or write elsewhere with -o");
      throw std::runtime_error(fmt::format("{}: cannot lock: {}", path, errno_text(err)));
    }
    struct stat held {};
    struct stat named {};
    if (::fstat(fd, &held) == 0 && ::lstat(path.c_str(), &named) == 0 &&
        held.st_dev == named.st_dev && held.st_ino == named.st_ino) {
      OutputLock l;
      l.path_ = path;
      l.fd_ = fd;
      return l;
    }
    ::close(fd);
  }
  throw std::runtime_error(path + ": cannot lock: the lock file keeps being replaced");
}

OutputLock::OutputLock(OutputLock&& o) noexcept
    : path_(std::move(o.path_)), fd_(std::exchange(o.fd_, -1)) {}

OutputLock& OutputLock::operator=(OutputLock&& o) noexcept {
  if (this != &o) {
    release();
    path_ = std::move(o.path_);
    fd_ = std::exchange(o.fd_, -1);
  }
  return *this;
}

OutputLock::~OutputLock() {
  release();
}

void OutputLock::release() noexcept {
  if (fd_ < 0) return;
  // Unlink while still holding the lock: a process that opened the file before the unlink
  // finds, after its flock, that the path no longer names it, and tries again.
  ::unlink(path_.c_str());
  ::close(fd_);
  fd_ = -1;
}

// ---- OutputFile --------------------------------------------------------------------------------

OutputFile OutputFile::claim(const std::string& path, const OutputRules& rules) {
  if (path.empty())
    throw ConfigError(fmt::format("{} \"\": an empty name names no file; give the {} a file name",
                                  rules.option, rules.what));
  OutputFile out;
  out.rules_ = rules;
  if (path == "-") {
    if (!rules.allow_stdout)
      throw ConfigError(fmt::format(
          "{} -: basin does not write the {} to stdout (`-`), which carries the command's own "
          "output; give a file name",
          rules.option, rules.what));
    out.path_ = path;
    out.stdout_ = true;
    return out;
  }
  if (path.back() == '/')
    throw ConfigError(fmt::format("{}: names a directory; give the {} a file name with {}", path,
                                  rules.what, rules.option));
  std::vector<FileId> input_ids;
  std::vector<std::string> inputs;
  for (const std::string& in : rules.inputs) {
    if (const std::optional<FileId> id = id_of(in)) {
      inputs.push_back(in);
      input_ids.push_back(*id);
    }
  }
  check_directory(path, rules);
  check_name(path, true, inputs, input_ids, rules);
  std::vector<std::string> beside = {".tmp", ".lock"};
  beside.insert(beside.end(), rules.beside.begin(), rules.beside.end());
  for (const std::string& suffix : beside)
    check_name(path + suffix, false, inputs, input_ids, rules);

  // One writer per output, from here to the end (docs/MODEL.md#failure-behaviour). Creating
  // the lock file also shows, before any work, that the directory is writable.
  try {
    out.lock_ = OutputLock::acquire(path + ".lock");
  } catch (const LockedError& e) {
    throw ConfigError(e.what());
  }
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0 && !rules.overwrite)
    throw ConfigError(fmt::format(
        "{}: output file exists; pass --overwrite to replace it, or write elsewhere with {}", path,
        rules.option));
  out.path_ = path;
  return out;
}

OutputFile::OutputFile(OutputFile&& o) noexcept
    : path_(std::move(o.path_)),
      rules_(std::move(o.rules_)),
      lock_(std::move(o.lock_)),
      fd_(std::exchange(o.fd_, -1)),
      stdout_(o.stdout_),
      has_temporary_(std::exchange(o.has_temporary_, false)),
      slot_(std::exchange(o.slot_, -1)) {
  o.path_.clear();
}

OutputFile& OutputFile::operator=(OutputFile&& o) noexcept {
  if (this != &o) {
    discard();
    path_ = std::move(o.path_);
    o.path_.clear();
    rules_ = std::move(o.rules_);
    lock_ = std::move(o.lock_);
    fd_ = std::exchange(o.fd_, -1);
    stdout_ = o.stdout_;
    has_temporary_ = std::exchange(o.has_temporary_, false);
    slot_ = std::exchange(o.slot_, -1);
  }
  return *this;
}

OutputFile::~OutputFile() {
  release_temporary();
}

void OutputFile::release_temporary() noexcept {
  if (fd_ >= 0 && !stdout_) ::close(fd_);
  fd_ = -1;
  if (has_temporary_) ::unlink(temporary().c_str());
  has_temporary_ = false;
  unregister_temporary(slot_);
  slot_ = -1;
}

void OutputFile::discard() noexcept {
  release_temporary();
}

std::string OutputFile::reserve() {
  const std::string tmp = temporary();
  remove_stale(tmp);
  has_temporary_ = true;
  slot_ = register_temporary(tmp);
  return tmp;
}

int OutputFile::open() {
  if (stdout_) return fd_ = 1;
  const std::string tmp = reserve();
  fd_ = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
  if (fd_ < 0) {
    const int err = errno;
    has_temporary_ = false;  // not ours: whatever is there now was put there by someone else
    release_temporary();
    throw std::runtime_error(
        fmt::format("{}: cannot create the temporary file: {}", tmp, errno_text(err)));
  }
  return fd_;
}

void OutputFile::write(std::string_view bytes) {
  const char* p = bytes.data();
  std::size_t n = bytes.size();
  while (n > 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(
          fmt::format("{}: cannot write the {}: {}", path_, rules_.what, errno_text(errno)));
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

void OutputFile::commit() {
  const auto fail = [&](const std::string& what) {
    release_temporary();
    throw std::runtime_error(fmt::format("{}: {}", path_, what));
  };
  if (rules_.stop != nullptr && rules_.stop->load()) {
    release_temporary();
    throw Interrupted(fmt::format("{}: not written", path_));
  }
  if (stdout_) return;
  const std::string tmp = temporary();
  if (fd_ >= 0) {
    if (::fsync(fd_) != 0)
      fail(fmt::format("cannot sync the {}: {}", rules_.what, errno_text(errno)));
    const int fd = std::exchange(fd_, -1);
    if (::close(fd) != 0)
      fail(fmt::format("cannot write the {}: {}", rules_.what, errno_text(errno)));
  } else {
    // Written by a library through its own descriptor: synced through a new one.
    const int fd = ::open(tmp.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) fail(fmt::format("cannot reopen {} to sync it: {}", tmp, errno_text(errno)));
    const int rc = ::fsync(fd);
    const int err = errno;
    ::close(fd);
    if (rc != 0) fail(fmt::format("cannot sync the {}: {}", rules_.what, errno_text(err)));
  }
  // The name may have changed while the command worked (by hand: no basin holds the lock).
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode) && !S_ISLNK(st.st_mode)) {
      release_temporary();
      throw ConfigError(fmt::format("{}: became {} while basin worked; not replaced", path_,
                                    file_kind(st.st_mode)));
    }
    if (!rules_.overwrite) {
      release_temporary();
      throw ConfigError(fmt::format(
          "{}: a file appeared there while basin worked; not replaced (pass --overwrite to "
          "replace it)",
          path_));
    }
  }
  if (::rename(tmp.c_str(), path_.c_str()) != 0)
    fail(fmt::format("cannot rename {} into place: {}", tmp, errno_text(errno)));
  has_temporary_ = false;
  unregister_temporary(slot_);
  slot_ = -1;
  // The rename is durable once the directory is synced (best effort: some filesystems do not
  // sync directories).
  fs::path dir = fs::path(path_).parent_path();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
}

}  // namespace basin
