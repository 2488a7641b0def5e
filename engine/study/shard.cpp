#include "study/shard.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cassert>
#include <charconv>

#include "model/config.hpp"

namespace basin {

namespace {

// 128-bit products: samples may be 2^40 and the shard count as large.
__extension__ typedef unsigned __int128 u128;

bool parse_u64(const std::string& s, std::uint64_t& v) {
  if (s.empty() || s.size() > 19) return false;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

}  // namespace

ShardSpec parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  ShardSpec s;
  if (slash == std::string::npos || !parse_u64(text.substr(0, slash), s.k) ||
      !parse_u64(text.substr(slash + 1), s.n) || s.n == 0 || s.k == 0 || s.k > s.n)
    throw ConfigError(fmt::format(
        "--shard {}: expected K/N with 1 <= K <= N (shard K of N, e.g. --shard 3/100)", text));
  return s;
}

std::string to_string(const ShardSpec& s) {
  return fmt::format("{}/{}", s.k, s.n);
}

std::uint64_t shard_first_sample(std::uint64_t k, std::uint64_t n, std::uint64_t samples) {
  return static_cast<std::uint64_t>(static_cast<u128>(k - 1) * samples / n);
}

std::uint64_t shard_of_sample(std::uint64_t index, std::uint64_t n, std::uint64_t samples) {
  // The largest k with shard_first_sample(k) <= index; start from the estimate and correct.
  std::uint64_t k = static_cast<std::uint64_t>(static_cast<u128>(index) * n / samples) + 1;
  k = std::clamp<std::uint64_t>(k, 1, n);
  while (k > 1 && shard_first_sample(k, n, samples) > index) --k;
  while (k < n && shard_first_sample(k + 1, n, samples) <= index) ++k;
  return k;
}

RowPlan RowPlan::whole(std::uint64_t samples, std::size_t n_sweep) {
  RowPlan p;
  p.size_ = samples * n_sweep;
  p.blocks_.push_back({0, p.size_});
  p.starts_.push_back(0);
  return p;
}

RowPlan RowPlan::shard(const ShardSpec& s, std::uint64_t samples, std::size_t n_sweep) {
  if (s.n > samples)
    throw ConfigError(fmt::format(
        "--shard {}: {} shards of {} samples per sweep value would leave shards empty; use at "
        "most {} shards",
        to_string(s), s.n, samples, samples));
  RowPlan p;
  p.whole_ = false;
  const std::uint64_t lo = shard_first_sample(s.k, s.n, samples);
  const std::uint64_t hi = shard_first_sample(s.k + 1, s.n, samples);
  for (std::size_t v = 0; v < n_sweep; ++v) {
    p.starts_.push_back(p.size_);
    p.blocks_.push_back({v * samples + lo, v * samples + hi});
    p.size_ += hi - lo;
  }
  return p;
}

RowRange RowPlan::global(std::uint64_t local, std::uint64_t n) const {
  assert(local < size_);
  const auto it = std::upper_bound(starts_.begin(), starts_.end(), local) - 1;
  const RowRange& b = blocks_[static_cast<std::size_t>(it - starts_.begin())];
  const std::uint64_t g = b.begin + (local - *it);
  return {g, std::min(b.end, g + n)};
}

Table part_table(const StudyConfig& cfg, const ShardSpec& shard, const RowPlan& plan) {
  Table t;
  t.group = "/part";
  const auto i64 = [](std::uint64_t v) { return static_cast<std::int64_t>(v); };
  t.attrs = {{"description", std::string("this file is one shard of a study: `basin merge` "
                                         "joins the parts into the study's results file")},
             {"shard", to_string(shard)},
             {"shard_k", i64(shard.k)},
             {"shard_n", i64(shard.n)},
             {"samples_per_sweep", i64(cfg.samples)},
             {"study_rows", i64(cfg.samples * plan.blocks().size())},
             {"rule", std::string(kShardRule)},
             {"config_path", cfg.source_path}};
  Column b{"row_begin", {}, {}, {}, "", "first global row of each block this part holds", true, {}};
  Column e{"row_end", {}, {}, {}, "", "one past the last global row of each block", true, {}};
  for (const RowRange& r : plan.blocks()) {
    b.i64.push_back(i64(r.begin));
    e.i64.push_back(i64(r.end));
  }
  t.columns = {std::move(b), std::move(e)};
  return t;
}

}  // namespace basin
