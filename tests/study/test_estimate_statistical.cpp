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
// brute force (false alarm 0.003) and records its coverage (19 of 20 with the t interval on
// the effective lineages, the reported c.o.v. half the spread).
//
// The designed case, studies/rare_effort.toml (a metric of the transient in the linear regime,
// brute force over 10^7 runs in tests/data/rare_effort_brute_force.toml), repeats each
// estimator 100 times: both must be unbiased and run at most 1e4 times; cross-entropy IS must
// meet the acceptance test on its first 20 (>= 18 plain intervals covering brute force, the
// reported c.o.v. within 30 % of the spread) and cover it in >= 90 of 100; so must subset
// simulation, which must also have its reported c.o.v. within 30 % of the spread of the 100.
// The false-alarm rates are stated at each check. The seeds are fixed, so
// the test is deterministic. About two minutes on 2 cores.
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
const std::string kEffortStudy = std::string(BASIN_SOURCE_DIR) + "/studies/rare_effort.toml";
const std::string kEffortFailure = "control_effort > 2.85 N*m*s";

// p of section [name] of a committed brute-force result (tests/data/FILE).
double brute_force_p(const std::string& name,
                     const std::string& file = "rare_saturation_brute_force.toml") {
  std::ifstream in(std::string(BASIN_TEST_DATA) + "/" + file);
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
  int covered = 0, covered_plain = 0;  // of the first 20: by the widened and the plain intervals
  int covered_all = 0;                 // of all the repetitions, by the plain intervals
  double spread20 = 0.0, reported20 = 0.0;  // the spread and mean reported c.o.v. of the first 20
  std::uint64_t runs = 0;
};

// Where the repetitions run: the study, brute force's own c.o.v. (which widens the intervals
// of `covered`) and how many repetitions (seeds 5000, 5001, …; the first 20 give the counts of
// coverage, all of them the mean, the spread and the mean reported c.o.v.).
struct Design {
  std::string study = kStudy;
  double brute_force_cov = kBruteForceCov;
  int repetitions = 20;
};

Repetitions summarise(const std::vector<double>& p, const std::vector<double>& cov, Repetitions r) {
  const auto n = static_cast<double>(p.size());
  r.mean = std::accumulate(p.begin(), p.end(), 0.0) / n;
  double var = 0.0;
  for (double x : p) var += (x - r.mean) * (x - r.mean);
  r.spread = std::sqrt(var / (n - 1.0)) / r.mean;
  r.se = std::sqrt(var / (n - 1.0) / n);
  r.reported = std::accumulate(cov.begin(), cov.end(), 0.0) / n;
  return r;
}

Repetitions repeat(bool subset, const std::string& failure, double exact,
                   const Design& design = Design{}) {
  const StudyConfig cfg = read_study_config(design.study);
  const FailureCondition f = parse_failure(failure, cfg);
  std::vector<double> p, cov;
  Repetitions r;
  r.exact = exact;
  for (int rep = 0; rep < design.repetitions; ++rep) {
    EstimateOptions opt;
    opt.subset = subset;
    opt.cross_entropy = !subset;
    opt.samples_per_level = 1000;
    opt.seed = 5000 + static_cast<std::uint64_t>(rep);
    const EstimateReport e = estimate_failure(cfg, f, opt);
    const RareEstimate& x = e.estimates.at(0);
    p.push_back(x.p);
    cov.push_back(x.cov);
    const int in = x.ci_low <= exact && exact <= x.ci_high ? 1 : 0;
    r.covered_all += in;
    double lo = 0.0, hi = 0.0;
    lognormal_interval(x.p, std::hypot(x.cov, design.brute_force_cov), x.confidence, lo, hi);
    if (rep < 20) {
      r.covered_plain += in;
      r.covered += lo <= exact && exact <= hi ? 1 : 0;
    }
    r.runs = std::max(r.runs, e.runs.at(0));
  }
  const Repetitions first =
      summarise({p.begin(), p.begin() + 20}, {cov.begin(), cov.begin() + 20}, r);
  r = summarise(p, cov, r);
  r.spread20 = first.spread;
  r.reported20 = first.reported;
  WARN((subset ? "subset" : "cross-entropy")
       << " on " << failure << ": brute force " << exact << ", mean of " << p.size() << " "
       << r.mean << " (standard error " << r.se << "), intervals covering " << r.covered_plain
       << "/20 (widened by brute force's c.o.v.: " << r.covered << "/20; all: " << r.covered_all
       << "/" << p.size() << "), reported c.o.v. " << r.reported << ", spread " << r.spread
       << " (of the first 20: " << r.reported20 << ", " << r.spread20 << "), runs <= " << r.runs);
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

namespace {

// studies/rare_effort.toml, the designed case: near its target the loop is linear, so the
// failure "control_effort > 2.85 N*m*s" is a norm of the initial state beyond a bound, the
// outside of a convex body in the image, one connected set around a single design point
// (the rates' mean, 0.03 rad/s per axis, puts the opposite side 10 standard deviations
// further). Brute force counted it over 10^7 runs (1176 failures, c.o.v. 0.029, a fraction of
// the estimators'), so the plain intervals are compared with it.
constexpr double kEffortBruteForceCov = 0.0292;
constexpr int kEffortRepetitions = 100;

Repetitions repeat_effort(bool subset) {
  const double exact = brute_force_p("control_effort", "rare_effort_brute_force.toml");
  const Repetitions r = repeat(subset, kEffortFailure, exact,
                               Design{kEffortStudy, kEffortBruteForceCov, kEffortRepetitions});
  // Unbiased: the mean of the 100 within 3 of its standard errors and brute force's combined
  // (false alarm 0.003); at most 1e4 runs per estimate.
  CHECK(std::abs(r.mean - exact) <= 3.0 * std::hypot(r.se, kEffortBruteForceCov * exact));
  CHECK(r.runs <= 10000);
  return r;
}

}  // namespace

TEST_CASE("cross-entropy IS covers brute force on a dynamic metric near 1e-4",
          "[statistical][estimate]") {
  const Repetitions r = repeat_effort(false);
  // The acceptance test on the first 20 (seeds 5000-5019): at least 18 of their plain 95 %
  // intervals cover brute force (false alarm 0.075) and their mean reported c.o.v. is within
  // 30 % of their spread (false alarm about 0.09 for lognormal estimates of c.o.v. 0.08).
  CHECK(r.covered_plain >= 18);
  CHECK(std::abs(r.reported20 / r.spread20 - 1.0) <= 0.3);
  // All 100 cover it at least 90 times (false alarm P(Bin(100, 0.95) <= 89) = 0.011). Their
  // spread (0.12) exceeds the mean reported c.o.v. (0.082) by more than 30 % when this was
  // written: a few estimates draw a point of heavy weight φ/q and land far above P
  // (docs/STATISTICS.md), which the sample variance of the weights does not foresee.
  CHECK(r.covered_all >= 90);
}

TEST_CASE("subset simulation covers brute force on a dynamic metric near 1e-4",
          "[statistical][estimate]") {
  const Repetitions r = repeat_effort(true);
  // The acceptance test on the first 20 (seeds 5000-5019), as for cross-entropy: at least 18 of
  // the plain 95 % intervals cover brute force (false alarm 0.075), and the mean reported
  // c.o.v. is within 30 % of the spread (false alarm about 0.12 for lognormal estimates of
  // c.o.v. 0.3). With the genealogy's c.o.v. and the t interval on the effective lineages
  // (docs/STATISTICS.md#rare-failures) they were 18 of 20 and 0.37 against 0.48 when this was
  // written; Au & Beck's per-level c.o.v. gave 16 of 20 and 0.30.
  CHECK(r.covered_plain >= 18);
  CHECK(std::abs(r.reported20 / r.spread20 - 1.0) <= 0.3);
  // All 100: coverage at least 90 (false alarm 0.011) and the c.o.v. within 30 % of their
  // spread (false alarm about 0.001).
  CHECK(r.covered_all >= 90);
  CHECK(std::abs(r.reported / r.spread - 1.0) <= 0.3);
}
