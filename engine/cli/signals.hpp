// SIGINT and SIGTERM, handled the same way by every command that works for a while or writes a
// file (docs/MODEL.md#failure-behaviour): the first signal asks the command to stop (the stop
// flag, which runs poll and OutputFile::commit checks), and is passed on to a child process the
// command waits for (`basin report`'s Python); the command then ends with 128 + the signal,
// having written nothing under its output's name. A second signal ends the process at once,
// after removing its uncommitted temporaries (io/output_file.hpp). SIGXFSZ (a file-size limit,
// `ulimit -f`) is ignored for the whole process (main.cpp), so that a write past the limit
// fails with EFBIG and is reported instead of killing basin without a word.
#pragma once

#include <sys/types.h>

#include <atomic>

namespace basin::cli {

// Installs the handlers (idempotent); they stay for the rest of the process.
void stop_on_signals();
// Set by the first SIGINT or SIGTERM.
std::atomic<bool>& stop_flag();
// The signal that set the flag (SIGINT or SIGTERM), 0 before any.
int stop_signal();
// The exit code of a command a signal stopped: 130 for SIGINT, 143 for SIGTERM.
int interrupted_exit_code();
// The child that a signal is passed on to while the command waits for it (0: none).
void forward_signals_to(pid_t child);

}  // namespace basin::cli
