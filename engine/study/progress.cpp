#include "study/progress.hpp"

#include <fmt/core.h>
#include <unistd.h>

#include <cstdio>

namespace basin {

namespace {
std::string format_duration(double s) {
  if (!(s >= 0.0) || s > 1e7) return "--:--";
  const auto t = static_cast<long>(s + 0.5);
  if (t >= 3600) return fmt::format("{}:{:02}:{:02}", t / 3600, (t / 60) % 60, t % 60);
  return fmt::format("{:02}:{:02}", t / 60, t % 60);
}
}  // namespace

Progress::Progress(std::string label, std::uint64_t total, std::uint64_t already_done, bool enabled)
    : label_(std::move(label)),
      total_(total),
      start_done_(already_done),
      enabled_(enabled),
      tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

void Progress::update(std::uint64_t done) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.2 : 5.0)) return;
  last_ = now;
  print(done, false);
}

void Progress::finish(std::uint64_t done) {
  if (enabled_) print(done, true);
}

void Progress::print(std::uint64_t done, bool final_line) {
  const double el =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = el > 0.0 ? static_cast<double>(done - start_done_) / el : 0.0;
  const double eta = rate > 0.0 ? static_cast<double>(total_ - done) / rate : -1.0;
  const double frac = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
  if (tty_) {
    constexpr int width = 30;
    const int filled = static_cast<int>(frac * width);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(width, '.');
    fmt::print(stderr, "\r{} [{}] {}/{} {:5.1f}%  {:.0f} runs/s  ETA {}   ", label_, bar, done,
               total_, 100.0 * frac, rate, format_duration(eta));
    if (final_line) fmt::print(stderr, "\n");
  } else {
    fmt::print(stderr, "{}: {}/{} ({:.1f}%), {:.0f} runs/s, elapsed {}, ETA {}\n", label_, done,
               total_, 100.0 * frac, rate, format_duration(el), format_duration(eta));
  }
  std::fflush(stderr);
}

}  // namespace basin
