// Progress on stderr for long work: a bar with done/total, rate and ETA on a terminal; a plain
// line every few seconds otherwise (logs, CI).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace basin {

class Progress {
 public:
  Progress(std::string label, std::uint64_t total, std::uint64_t already_done, bool enabled);
  void update(std::uint64_t done);  // cheap; prints at most every 0.2 s (tty) or 5 s (plain)
  void finish(std::uint64_t done);

 private:
  void print(std::uint64_t done, bool final_line);
  std::string label_;
  std::uint64_t total_, start_done_;
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace basin
