#include "cli/signals.hpp"

#include <signal.h>

#include <csignal>

#include "io/output_file.hpp"

namespace basin::cli {

namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};
std::atomic<pid_t> g_child{0};
std::atomic<bool> g_installed{false};

extern "C" void on_stop_signal(int sig) {
  const pid_t child = g_child.load();
  if (child > 0) ::kill(child, sig);
  if (g_stop.exchange(true)) {
    // The second signal: end now, the way the default action would, leaving no temporary.
    remove_uncommitted_temporaries();
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal.store(sig);
}

}  // namespace

void stop_on_signals() {
  if (g_installed.exchange(true)) return;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking call returns EINTR and its loop looks at the flag
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

std::atomic<bool>& stop_flag() {
  return g_stop;
}

int stop_signal() {
  return g_signal.load();
}

int interrupted_exit_code() {
  const int sig = g_signal.load();
  return 128 + (sig != 0 ? sig : SIGINT);
}

void forward_signals_to(pid_t child) {
  g_child.store(child);
}

}  // namespace basin::cli
