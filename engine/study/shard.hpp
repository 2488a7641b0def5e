// Which rows of a study one invocation computes (docs/CLUSTER.md): all of them, or the rows of
// one shard `--shard K/N` of a job array. A run journals its rows in the plan's order and the
// per-range work (run_range, runner.hpp) is given the rows' global numbers, so a shard's rows
// are drawn and integrated exactly as in the unsharded run: row r of the study depends only on
// (config, seed, r).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/table.hpp"

namespace basin {

struct StudyConfig;

// Rows [begin, end) of a study (global row numbers, sweep-major) or of a journal.
struct RowRange {
  std::uint64_t begin = 0, end = 0;
  std::uint64_t size() const { return end - begin; }
};

// Shard k of n, 1 <= k <= n: for every sweep value s, the samples
// [floor((k-1) S / n), floor(k S / n)) of that value (S = samples per sweep value), i.e. the
// global rows s S + those. Every sweep value is split the same way, so shards cost alike even
// when the sweep values do not.
struct ShardSpec {
  std::uint64_t k = 1, n = 1;
};

// Parses "K/N" (1 <= K <= N); throws ConfigError with a message naming `text`.
ShardSpec parse_shard(const std::string& text);
std::string to_string(const ShardSpec& s);
// First sample index (within a sweep value) of shard k of n: floor((k-1) S / n).
std::uint64_t shard_first_sample(std::uint64_t k, std::uint64_t n, std::uint64_t samples);
// The shard of n that holds sample `index` (within its sweep value).
std::uint64_t shard_of_sample(std::uint64_t index, std::uint64_t n, std::uint64_t samples);

// The rows a run computes, as a list of blocks of global rows; journal row i is the i-th row
// of the blocks laid end to end.
class RowPlan {
 public:
  static RowPlan whole(std::uint64_t samples, std::size_t n_sweep);
  // Throws ConfigError when n exceeds the samples per sweep value (a shard would be empty).
  static RowPlan shard(const ShardSpec& s, std::uint64_t samples, std::size_t n_sweep);

  std::uint64_t size() const { return size_; }  // rows in the plan
  bool is_whole() const { return whole_; }
  const std::vector<RowRange>& blocks() const { return blocks_; }
  // The global rows of journal rows [local, local + n), cut at the end of local's block (so
  // the result may be shorter than n). Requires local < size().
  RowRange global(std::uint64_t local, std::uint64_t n) const;

 private:
  std::vector<RowRange> blocks_;
  std::vector<std::uint64_t> starts_;  // journal row of each block's first row
  std::uint64_t size_ = 0;
  bool whole_ = true;
};

// The /part table of a part file (docs/RESULTS.md#part-files): the shard, the samples per
// sweep value, the study's row count, the config's path, and the global rows the part holds as
// columns row_begin, row_end (one block per sweep value); part row i is the i-th of those rows.
Table part_table(const StudyConfig& cfg, const ShardSpec& shard, const RowPlan& plan);
inline constexpr const char* kShardRule =
    "shard K of N holds, of every sweep value, the samples [floor((K-1) S / N), floor(K S / N))";

}  // namespace basin
