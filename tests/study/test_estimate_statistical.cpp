// `basin estimate` against brute force on the engine (docs/STATISTICS.md#rare-failures): the
// designed study studies/rare_saturation.toml, whose failure probabilities near 1e-4 brute
// force measured once over 10^6 runs (tests/data/rare_saturation_brute_force.toml, with the
// command that produced it). The failure "V0 > 51.94 J" (p = 1.04e-4: attitudes within a few
// degrees of the highest equilibrium) is a smooth function of the attitude and the rates, so
// it checks the standard-normal image (brute force draws from the study's own streams) and
// the estimators on the engine's runs.
//
// Each estimator is repeated 20 times with independent seeds at 1000 points per level.
// Brute force's own c.o.v. (0.098 with 104 failures) exceeds cross-entropy's (0.07), so its
// value is compared with each estimate's interval widened by it (the lognormal interval of
// c.o.v. sqrt(cov² + 0.098²)): the plain 95 % intervals covered 14 of 20 when this was
// written, with the mean of the 20 estimates 0.9 brute-force standard deviations away.
// Cross-entropy IS (6 000 runs) must have (a) the brute-force value inside at least 18 of the
// 20 widened intervals and (b) the mean reported c.o.v. within 30 % of the spread of the 20
// estimates: for calibrated intervals (a) fails with probability P(Bin(20, 0.95) <= 17) = 0.075
// and (b) with about 0.05 (the spread of 20 values is itself uncertain by about 16 %).
// Subset simulation is unbiased here but its c.o.v. is underestimated (the failure set is two
// narrow antipodal cones in the attitude's 4 coordinates, which its chains explore slowly,
// docs/STATISTICS.md#rare-failures); the test requires its mean within 3 standard errors of
// brute force (false alarm 0.003) and records its coverage. The seeds are fixed, so the test is
// deterministic. About a minute on 2 cores.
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

// p of section [name] of the committed brute-force result.
double brute_force_p(const std::string& name) {
  std::ifstream in(std::string(BASIN_TEST_DATA) + "/rare_saturation_brute_force.toml");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::smatch m;
  REQUIRE(std::regex_search(text, m, std::regex("\\[" + name + "\\][^\\[]*\\np = ([0-9.eE+-]+)")));
  return std::stod(m[1].str());
}

constexpr double kBruteForceCov = 0.098;  // of "V0 > 51.94 J": sqrt((1 - p)/(p runs))

struct Repetitions {
  double exact = 0.0, mean = 0.0, spread = 0.0, reported = 0.0, se = 0.0;
  int covered = 0, covered_plain = 0;  // by the widened and the plain intervals
  std::uint64_t runs = 0;
};

Repetitions repeat(bool subset, const std::string& failure, double exact) {
  const StudyConfig cfg = read_study_config(kStudy);
  const FailureCondition f = parse_failure(failure, cfg);
  std::vector<double> p, cov;
  Repetitions r;
  r.exact = exact;
  for (std::uint64_t rep = 0; rep < 20; ++rep) {
    EstimateOptions opt;
    opt.subset = subset;
    opt.cross_entropy = !subset;
    opt.samples_per_level = 1000;
    opt.seed = 5000 + rep;
    const EstimateReport e = estimate_failure(cfg, f, opt);
    p.push_back(e.estimates.at(0).p);
    cov.push_back(e.estimates.at(0).cov);
    const RareEstimate& x = e.estimates[0];
    r.covered_plain += x.ci_low <= exact && exact <= x.ci_high ? 1 : 0;
    double lo = 0.0, hi = 0.0;
    lognormal_interval(x.p, std::hypot(x.cov, kBruteForceCov), x.confidence, lo, hi);
    r.covered += lo <= exact && exact <= hi ? 1 : 0;
    r.runs = std::max(r.runs, e.runs.at(0));
  }
  r.mean = std::accumulate(p.begin(), p.end(), 0.0) / 20.0;
  double var = 0.0;
  for (double x : p) var += (x - r.mean) * (x - r.mean);
  r.spread = std::sqrt(var / 19.0) / r.mean;
  r.se = std::sqrt(var / 19.0 / 20.0);
  r.reported = std::accumulate(cov.begin(), cov.end(), 0.0) / 20.0;
  WARN((subset ? "subset" : "cross-entropy")
       << " on " << failure << ": brute force " << exact << ", mean estimate " << r.mean
       << " (standard error " << r.se << "), intervals covering " << r.covered_plain
       << "/20 (widened by brute force's c.o.v.: " << r.covered << "/20), reported c.o.v. "
       << r.reported << ", spread " << r.spread << ", runs <= " << r.runs);
  return r;
}

}  // namespace

TEST_CASE("cross-entropy IS agrees with brute force on the engine near 1e-4",
          "[statistical][estimate]") {
  const Repetitions r = repeat(false, "V0 > 51.94 J", brute_force_p("V0"));
  CHECK(r.covered >= 18);
  CHECK(std::abs(r.reported - r.spread) <= 0.3 * r.spread);
  CHECK(r.runs <= 10000);
}

TEST_CASE("subset simulation is unbiased on the engine near 1e-4", "[statistical][estimate]") {
  const double exact = brute_force_p("V0");
  const Repetitions r = repeat(true, "V0 > 51.94 J", exact);
  // The standard error of the mean of 20 and brute force's own (c.o.v. 0.098), combined.
  const double se = std::hypot(r.se, kBruteForceCov * exact);
  CHECK(std::abs(r.mean - exact) <= 3.0 * se);
  CHECK(r.runs <= 10000);
}

TEST_CASE("cross-entropy IS estimates a failure near 1e-6 at c.o.v. <= 0.3 with <= 1e4 runs",
          "[statistical][estimate]") {
  // "V0 > 52.2 J": brute force saw 3 failures in 10^6 runs (Wilson [1.02e-6, 8.82e-6]). The
  // estimate's interval must meet that one (two calibrated 95 % intervals of one value miss
  // each other with probability below 0.01), at c.o.v. <= 0.3 and with at most 1e4 runs.
  const StudyConfig cfg = read_study_config(kStudy);
  EstimateOptions opt;
  opt.subset = false;
  opt.samples_per_level = 1000;
  opt.seed = 7000;
  const EstimateReport r = estimate_failure(cfg, parse_failure("V0 > 52.2 J", cfg), opt);
  const RareEstimate& e = r.estimates.at(0);
  INFO("p " << e.p << " [" << e.ci_low << ", " << e.ci_high << "], c.o.v. " << e.cov << ", runs "
            << r.runs[0]);
  CHECK(e.cov <= 0.3);
  CHECK(r.runs[0] <= 10000);
  CHECK(e.ci_high >= 1.02e-6);
  CHECK(e.ci_low <= 8.82e-6);
  CHECK(brute_force_p("V0_high") == 3.0e-6);
}
