// The one way basin writes a file (docs/MODEL.md#failure-behaviour). Every command that writes
// (run, merge, replay --trajectory, falsify -o and --write-study, estimate -o, report, check
// and compare --junit, sensitivity --plot) claims its output with OutputFile::claim before its work
// starts, writes the content into a temporary beside it and commits it:
//
//   claim    refuses, before any work, an output that is one of the command's inputs (by device
//            and inode, so through symbolic and hard links too), a directory, a device, a FIFO
//            or a socket (through a link too), an empty name, `-` unless the command writes
//            to stdout, a path whose directory does not exist (a default output may create
//            its results/ directory), and an existing file without --overwrite; then takes the
//            output's lock `<output>.lock` (one writer per output), which also proves that the
//            directory is writable.
//   open     creates the temporary `<output>.tmp` with O_CREAT | O_EXCL | O_NOFOLLOW, after
//            removing a stale one with unlink(2) (which removes a symbolic link, never its
//            target): a link planted at that name is never followed. Or, for a library that
//            creates its file itself with O_EXCL (HDF5's H5F_ACC_EXCL), reserve() names it.
//   commit   fsyncs the temporary, checks the output's name once more, renames the temporary
//            onto it and fsyncs the directory: the output's name holds either what it held
//            before or the whole new file, also after a power loss.
//
// Until commit, the output's name is untouched. A failure anywhere (a full disk, a file-size
// limit, an exception, a signal that stops the command) leaves no temporary: the destructor
// removes it, and remove_uncommitted_temporaries() does so from a signal handler that ends the
// process at once.
//
// python/basin/output.py is the same discipline for the Python package's own command-line
// writers; `basin report` and `basin sensitivity` claim and commit here and let Python write
// into the temporary's descriptor.
#pragma once

#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace basin {

// An exclusive, non-blocking flock(2) on PATH (created if missing, never through a symbolic
// link), held until destruction. Throws LockedError naming PATH if another process holds it,
// std::runtime_error if it cannot be created. The lock file is removed by the holder when it
// is released; a stale one (after SIGKILL) is unlocked and reused.
class OutputLock {
 public:
  OutputLock() = default;
  static OutputLock acquire(const std::string& path);
  OutputLock(OutputLock&& o) noexcept;
  OutputLock& operator=(OutputLock&& o) noexcept;
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  ~OutputLock();
  bool held() const { return fd_ >= 0; }

 private:
  void release() noexcept;  // unlinks the lock file and unlocks (no-op when not held)
  std::string path_;
  int fd_ = -1;
};

// Thrown when another process holds an output's lock.
struct LockedError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Thrown by OutputFile::commit when the command was asked to stop (SIGINT, SIGTERM) before its
// output was committed: nothing was written. The command line ends with 128 + the signal.
struct Interrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// What a command's output must not be, and how the command names it in messages.
struct OutputRules {
  std::string what = "output";      // "results file", "JUnit report", ... (messages)
  std::string option = "-o";        // the option that names it (messages)
  bool overwrite = false;           // --overwrite: an existing regular file may be replaced
  bool allow_stdout = false;        // `-` is stdout (only where nothing else goes to stdout)
  bool create_parent = false;       // a missing directory is made (the default results/<name>.h5)
  std::vector<std::string> inputs;  // files the command reads: never its output, by inode
  std::vector<std::string> beside;  // suffixes of more names the command writes ("" excluded)
  const std::atomic<bool>* stop = nullptr;  // once set, commit() throws Interrupted
};

class OutputFile {
 public:
  OutputFile() = default;
  // The checks above and the lock. Throws ConfigError (exit 2) for an output that can only
  // fail or destroy something, std::runtime_error (exit 3) when the directory is not writable.
  static OutputFile claim(const std::string& path, const OutputRules& rules);
  OutputFile(OutputFile&& o) noexcept;
  OutputFile& operator=(OutputFile&& o) noexcept;
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  ~OutputFile();  // removes an uncommitted temporary

  bool claimed() const { return !path_.empty(); }
  bool to_stdout() const { return stdout_; }
  const std::string& path() const { return path_; }
  std::string temporary() const { return path_ + ".tmp"; }

  // Creates the temporary exclusively and returns its descriptor (owned here; stdout's is 1).
  int open();
  // The temporary's name, free (a stale one removed), for a library that creates the file
  // itself exclusively; the name is removed again by discard() or the destructor.
  std::string reserve();
  // Writes every byte to the temporary (EINTR retried); throws std::runtime_error naming the
  // output and the system's reason ("No space left on device", "File too large").
  void write(std::string_view bytes);
  // Syncs and renames the temporary into place (see above). Throws Interrupted when the
  // command was asked to stop, std::runtime_error on an I/O error; the temporary is gone
  // either way.
  void commit();
  // Removes the temporary (if any) and gives up the output, which stays as it was.
  void discard() noexcept;

 private:
  void release_temporary() noexcept;
  std::string path_;
  OutputRules rules_;
  OutputLock lock_;
  int fd_ = -1;
  bool stdout_ = false;
  bool has_temporary_ = false;  // the temporary exists (or is reserved) and is ours
  int slot_ = -1;               // its entry in the process's list of temporaries
};

// Removes the temporaries of every OutputFile of this process that has not committed: only
// unlink(2), so it may be called from a signal handler that then ends the process.
void remove_uncommitted_temporaries() noexcept;

// "a directory", "a character device", "a FIFO", ... for st_mode, or "" for a regular file.
std::string file_kind(unsigned mode);

}  // namespace basin
