// The shard rule (engine/study/shard.hpp, docs/CLUSTER.md): the shards of N cover every row of
// a study exactly once, each holds a sample range of every sweep value, shard_of_sample
// inverts the rule, and a plan maps journal rows to global rows block by block.
#include <catch2/catch.hpp>
#include <vector>

#include "model/config.hpp"
#include "study/shard.hpp"

using namespace basin;

TEST_CASE("parse_shard accepts K/N with 1 <= K <= N and nothing else", "[shard]") {
  const ShardSpec s = parse_shard("3/100");
  CHECK(s.k == 3);
  CHECK(s.n == 100);
  for (const char* bad : {"0/3", "4/3", "3", "/3", "3/", "a/3", "1/0", "-1/3", "1/3x", ""})
    CHECK_THROWS_AS(parse_shard(bad), ConfigError);
}

TEST_CASE("the shards of N cover every row exactly once", "[shard]") {
  for (std::uint64_t samples : {1u, 7u, 100u, 1001u}) {
    for (std::size_t sweep : {1u, 3u}) {
      for (std::uint64_t n : {1u, 2u, 3u, 7u, 100u}) {
        if (n > samples) {
          CHECK_THROWS_AS(RowPlan::shard({1, n}, samples, sweep), ConfigError);
          continue;
        }
        std::vector<int> seen(samples * sweep, 0);
        std::uint64_t rows = 0, smallest = samples, largest = 0;
        for (std::uint64_t k = 1; k <= n; ++k) {
          const RowPlan p = RowPlan::shard({k, n}, samples, sweep);
          REQUIRE(p.blocks().size() == sweep);  // a range of every sweep value
          rows += p.size();
          smallest = std::min(smallest, p.size() / sweep);
          largest = std::max(largest, p.size() / sweep);
          for (const RowRange& b : p.blocks())
            for (std::uint64_t r = b.begin; r < b.end; ++r) {
              ++seen[r];
              CHECK(shard_of_sample(r % samples, n, samples) == k);
            }
        }
        CHECK(rows == samples * sweep);
        CHECK(largest - smallest <= 1);  // balanced to one sample per sweep value
        for (int c : seen) CHECK(c == 1);
      }
    }
  }
}

TEST_CASE("a plan maps journal rows to global rows, cut at block ends", "[shard]") {
  const RowPlan p = RowPlan::shard({2, 3}, 100, 2);  // samples [33, 66) of both sweep values
  REQUIRE(p.size() == 66);
  CHECK(p.global(0, 8).begin == 33);
  CHECK(p.global(0, 8).end == 41);
  CHECK(p.global(30, 8).begin == 63);
  CHECK(p.global(30, 8).end == 66);  // cut at the end of the first block
  CHECK(p.global(33, 8).begin == 133);
  CHECK(p.global(65, 8).end == 166);
  const RowPlan w = RowPlan::whole(100, 2);
  CHECK(w.size() == 200);
  CHECK(w.global(195, 8).begin == 195);
  CHECK(w.global(195, 8).end == 200);
}

TEST_CASE("the shard rule holds for 2^40 samples without overflow", "[shard]") {
  const std::uint64_t samples = std::uint64_t{1} << 40;
  const std::uint64_t n = 1000003;
  CHECK(shard_first_sample(n + 1, n, samples) == samples);
  const std::uint64_t k = 777777;
  CHECK(shard_of_sample(shard_first_sample(k, n, samples), n, samples) == k);
  CHECK(shard_of_sample(shard_first_sample(k + 1, n, samples) - 1, n, samples) == k);
}
