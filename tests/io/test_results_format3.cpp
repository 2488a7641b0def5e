// Results format 3 (docs/RESULTS.md): the outcome enum reads as the same integer codes as the
// int8 of the formats before it, through every read path of ResultsReader; the older files
// still read.
#include <catch2/catch.hpp>
#include <filesystem>
#include <string>

#include "io/results_file.hpp"

namespace {

std::string source(const std::string& rel) {
  return (std::filesystem::path(BASIN_SOURCE_DIR) / rel).string();
}

void outcomes_agree(const basin::ResultsReader& r) {
  const std::vector<std::int64_t> i = r.read_i64("/samples/outcome");
  const std::vector<double> f = r.read_f64("/samples/outcome");
  const std::vector<std::int64_t> rows = r.read_rows_i64("/samples/outcome", 1, 3);
  REQUIRE(i.size() == r.n_rows());
  REQUIRE(f.size() == i.size());
  std::vector<basin::RunRecord> recs(i.size());
  r.read_records(0, recs.size(), recs.data());
  for (std::size_t k = 0; k < i.size(); ++k) {
    INFO("row " << k);
    CHECK(i[k] >= 0);
    CHECK(i[k] < basin::kOutcomeCount);
    CHECK(f[k] == static_cast<double>(i[k]));
    CHECK(static_cast<std::int64_t>(recs[k].out.outcome) == i[k]);
  }
  CHECK(rows == std::vector<std::int64_t>(i.begin() + 1, i.begin() + 4));
}

}  // namespace

TEST_CASE("results format 3: the outcome enum reads as its codes", "[results]") {
  const basin::ResultsReader r(source("data/reference/ref_sweep_rk4.h5"));
  CHECK(r.attr_int("/", "format_version") >= 3);  // format 4 keeps what format 3 added
  CHECK(r.exists("/samples/run"));
  CHECK(r.exists("/sweep/sweep"));
  CHECK(r.read_f64("/sweep/sweep") == r.read_f64("/sweep/values"));
  CHECK(r.has_attr("/", "config_resolved"));
  CHECK(r.attr_string("/", "overrides").empty());
  outcomes_agree(r);
}

TEST_CASE("results format 3: files of format 1 (int8 outcome) still read", "[results]") {
  const basin::ResultsReader r(source("data/quickstart.h5"));
  CHECK(r.attr_int("/", "format_version") == 1);
  outcomes_agree(r);
}
