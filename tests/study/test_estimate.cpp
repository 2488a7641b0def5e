// `basin estimate` on the engine (study/estimate.hpp, docs/MODEL.md#estimate): 1 and 2 threads
// give the same estimate bit for bit; through the executable, the -o file's failure rows
// replay bit for bit (`basin replay FILE ROW --estimate` exits 0, and 1 for a tampered row),
// an existing output is never replaced without --overwrite, and bad input is exit 2 before
// any work.
#include <hdf5.h>
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "study/estimate.hpp"
#include "support/scratch.hpp"

using namespace basin;

namespace {

const std::string kStudy = std::string(BASIN_SOURCE_DIR) + "/studies/rare_saturation.toml";
const char* kFailure = "t_settle > 33 s";  // P near 2e-2: two or three levels

int shell(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

EstimateReport estimate(int threads) {
  const StudyConfig cfg = read_study_config(kStudy);
  EstimateOptions opt;
  opt.samples_per_level = 100;
  opt.seed = 11;
  opt.threads = threads;
  return estimate_failure(cfg, parse_failure(kFailure, cfg), opt);
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

// Adds `delta` to /estimate/failures/score[0] of `path`.
void tamper(const std::string& path, double delta) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t d = H5Dopen2(f, "/estimate/failures/score", H5P_DEFAULT);
  const hid_t s = H5Dget_space(d);
  std::vector<double> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(s)));
  REQUIRE(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0);
  v[0] += delta;
  REQUIRE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0);
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
}

}  // namespace

TEST_CASE("basin estimate: 1 and 2 threads give the same estimate", "[estimate]") {
  const EstimateReport a = estimate(1), b = estimate(2);
  REQUIRE(a.estimates.size() == 2);
  REQUIRE(b.estimates.size() == 2);
  for (std::size_t m = 0; m < 2; ++m) {
    const RareEstimate &x = a.estimates[m], &y = b.estimates[m];
    CHECK(same_bits(x.p, y.p));
    CHECK(same_bits(x.cov, y.cov));
    CHECK(x.thresholds == y.thresholds);
    CHECK(x.evaluations == y.evaluations);
    CHECK(a.runs[m] == b.runs[m]);
    CHECK(x.p > 0.0);
    CHECK(x.p < 0.2);
  }
  REQUIRE(a.failures.size() == b.failures.size());
  REQUIRE_FALSE(a.failures.empty());
  for (std::size_t i = 0; i < a.failures.size(); ++i) {
    CHECK(a.failures[i].u == b.failures[i].u);
    CHECK(same_bits(a.failures[i].metric, b.failures[i].metric));
    CHECK(a.failures[i].score >= 0.0);
    CHECK(a.failures[i].metric > 33.0);
  }
}

TEST_CASE("basin estimate -o: failure rows replay bit for bit", "[estimate][cli]") {
  const test::Scratch dir("basin_estimate");
  const std::string out = dir.file("e.h5"), json = dir.file("e.json");
  const std::string base = std::string(BASIN_EXE) + " estimate " + kStudy + " --failure '" +
                           kFailure + "' --samples-per-level 100 --seed 11";
  REQUIRE(shell(base + " -j 2 --json -o " + out + " > " + json) == 0);
  const std::string text = slurp(json);
  CHECK_THAT(text, Catch::Contains("\"method\":\"subset_simulation\""));
  CHECK_THAT(text, Catch::Contains("\"method\":\"cross_entropy_is\""));
  CHECK_THAT(text, Catch::Contains("\"coordinates\":[\"initial.attitude.q0\""));
  // The same on one thread, as text: the same numbers.
  REQUIRE(shell(base + " -j 1 --json > " + dir.file("e1.json")) == 0);
  CHECK(slurp(dir.file("e1.json")) == text);
  const std::string replay = std::string(BASIN_EXE) + " replay " + out;
  CHECK(shell(replay + " 0 --estimate > /dev/null") == 0);
  CHECK(shell(replay + " 1 --estimate > /dev/null") == 0);
  CHECK(shell(replay + " 100000 --estimate > /dev/null 2>&1") == 2);
  // An existing output is kept without --overwrite (exit 2 before any work).
  const auto size = std::filesystem::file_size(out);
  CHECK(shell(base + " -o " + out + " > /dev/null 2>&1") == 2);
  CHECK(std::filesystem::file_size(out) == size);
  tamper(out, 1e-9);
  CHECK(shell(replay + " 0 --estimate > /dev/null 2>&1") == 1);
  CHECK(shell(replay + " 1 --estimate > /dev/null") == 0);
}

TEST_CASE("basin estimate: bad input is exit 2 naming it", "[estimate][cli]") {
  const test::Scratch dir("basin_estimate_bad");
  const std::string exe = std::string(BASIN_EXE) + " estimate ";
  const std::string err = dir.file("err.txt");
  CHECK(shell(exe + kStudy + " --failure 't_settle > 3 deg' 2> " + err) == 2);
  CHECK_THAT(slurp(err), Catch::Contains("deg"));
  CHECK(shell(exe + kStudy + " --failure 'torque > 3 N*m' 2> " + err) == 2);
  CHECK_THAT(slurp(err), Catch::Contains("torque_peak"));
  CHECK(shell(exe + kStudy + " --failure 't_settle > 3 s' --samples-per-level 1000 --p0 0.3 2> " +
              err) == 2);
  const std::string sweep = std::string(BASIN_SOURCE_DIR) + "/studies/hw_saturation_sweep.toml";
  CHECK(shell(exe + sweep + " --failure 't_settle > 3 s' 2> " + err) == 2);
  CHECK_THAT(slurp(err), Catch::Contains("[sweep]"));
}
