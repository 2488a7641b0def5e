// `basin estimate` against brute force on the engine (docs/STATISTICS.md#rare-failures): the
// designed study studies/rare_saturation.toml with the failure "t_settle > 40 s", whose
// probability, near 1e-4, brute force measured once over 10^6 runs
// (tests/data/rare_saturation_brute_force.toml, with the command that produced it).
//
// Each estimator is repeated 20 times with independent seeds at 1000 points per level
// (subset simulation: about 4 000 runs; cross-entropy IS: about 6 000), and the test requires
// (a) the brute-force value inside at least 18 of the 20 95 % intervals and (b) the mean
// reported c.o.v. within 30 % of the spread of the 20 estimates. For calibrated intervals (a)
// fails with probability P(Bin(20, 0.95) <= 17) = 0.075 and (b) with about 0.05 (the spread
// of 20 values is itself uncertain by about 16 %); the brute-force value's own c.o.v. (about
// 0.1) widens neither. The seeds are fixed, so the test is deterministic. About 2 minutes on
// 2 cores.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <numeric>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "study/estimate.hpp"

using namespace basin;

namespace {

const std::string kStudy = std::string(BASIN_SOURCE_DIR) + "/studies/rare_saturation.toml";

// p = ... of the committed brute-force result.
double brute_force_p() {
  std::ifstream in(std::string(BASIN_TEST_DATA) + "/rare_saturation_brute_force.toml");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::smatch m;
  REQUIRE(std::regex_search(text, m, std::regex(R"(\np = ([0-9.eE+-]+))")));
  return std::stod(m[1].str());
}

void check_method(bool subset) {
  const StudyConfig cfg = read_study_config(kStudy);
  const FailureCondition f = parse_failure("t_settle > 40 s", cfg);
  const double exact = brute_force_p();
  std::vector<double> p, cov;
  int covered = 0;
  std::uint64_t runs = 0;
  for (std::uint64_t rep = 0; rep < 20; ++rep) {
    EstimateOptions opt;
    opt.subset = subset;
    opt.cross_entropy = !subset;
    opt.samples_per_level = 1000;
    opt.seed = 5000 + rep;
    const EstimateReport r = estimate_failure(cfg, f, opt);
    const RareEstimate& e = r.estimates.at(0);
    p.push_back(e.p);
    cov.push_back(e.cov);
    covered += e.ci_low <= exact && exact <= e.ci_high ? 1 : 0;
    runs = std::max(runs, r.runs.at(0));
  }
  const double mean = std::accumulate(p.begin(), p.end(), 0.0) / 20.0;
  double var = 0.0;
  for (double x : p) var += (x - mean) * (x - mean);
  const double spread = std::sqrt(var / 19.0) / mean;
  const double reported = std::accumulate(cov.begin(), cov.end(), 0.0) / 20.0;
  INFO((subset ? "subset" : "cross-entropy")
       << ": brute force " << exact << ", mean estimate " << mean << ", intervals covering "
       << covered << "/20, reported c.o.v. " << reported << ", spread " << spread
       << ", runs at most " << runs);
  CHECK(covered >= 18);
  CHECK(std::abs(reported - spread) <= 0.3 * spread);
  CHECK(runs <= 10000);
  WARN((subset ? "subset" : "cross-entropy")
       << ": brute force " << exact << ", mean estimate " << mean << ", covering " << covered
       << "/20, reported c.o.v. " << reported << ", spread " << spread << ", runs <= " << runs);
}

}  // namespace

TEST_CASE("subset simulation agrees with brute force on a saturated design near 1e-4",
          "[statistical][estimate]") {
  check_method(true);
}

TEST_CASE("cross-entropy IS agrees with brute force on a saturated design near 1e-4",
          "[statistical][estimate]") {
  check_method(false);
}
