// The runner's stopping rules (study/stopping.hpp) on simulated studies: the monitor the runner
// asks after every block of 100 runs, fed records whose outcome is a Bernoulli draw.
//
// False alarms: "--until decided" on P(converged) >= 0.9 with a true P of exactly 0.9 (the
// requirement holds, at its edge: the case most prone to a wrong FAIL) over 2000 simulated
// studies of at most 5000 runs. At the nominal α = 0.05 the count of wrong verdicts would
// exceed 125 with probability 0.007 (binomial), so a valid monitor fails the check with
// probability below 0.007; the measured count is far below. A design with P = 0.99 stops early;
// the mean runs saved are printed. The sequential p-value of `compare --sequential` on two
// equal streams, looked at after every block, stays above α except at the rate its sequence
// allows. Seeds fixed.
#include <catch2/catch.hpp>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "io/config_reader.hpp"
#include "stats/sequential.hpp"
#include "study/stopping.hpp"

using namespace basin;

namespace {

constexpr int kStudies = 2000;
constexpr std::uint64_t kMaxRuns = 5000;

MonitoredStudy monitored(const StudyConfig& cfg) {
  return {cfg.source_path, cfg.requirements, kTwoPi / cfg.omega0, cfg.gyrostat,
          cfg.sweep.has_value()};
}

MonitoredStudy requirement_study(double p_min) {
  return monitored(parse_study_config(
      "[study]\nname = \"sim\"\nsamples = 5000\n[requirements]\np_converged_min = " +
          std::to_string(p_min) + "\nconfidence = 0.95\n",
      "sim.toml"));
}

struct SimResult {
  std::uint64_t runs = 0;
  stats::SequentialVerdict verdict = stats::SequentialVerdict::undecided;
};

// One simulated study under `--until decided`: blocks of kStoppingBlock runs of P(converged)
// = p, stopped when the monitor's rule holds.
SimResult simulate(const MonitoredStudy& cfg, double p, std::mt19937_64& gen) {
  StoppingMonitor m(StoppingRule{StoppingRule::Kind::decided, 0.0, "decided"}, cfg);
  std::bernoulli_distribution converged(p);
  RunRecord rec;
  while (m.rows() < kMaxRuns) {
    for (std::uint64_t i = 0; i < kStoppingBlock; ++i) {
      rec.out.outcome = converged(gen) ? Outcome::converged : Outcome::not_settled;
      m.add(rec);
    }
    if (m.met()) break;
  }
  return {m.rows(), m.requirements()[0].verdict};
}

}  // namespace

TEST_CASE("until decided: wrong verdicts at most at alpha, early stops on a clear design",
          "[statistical][stopping]") {
  const MonitoredStudy cfg = requirement_study(0.9);
  std::mt19937_64 gen(20261224);
  int wrong = 0;
  for (int s = 0; s < kStudies; ++s)
    wrong += simulate(cfg, 0.9, gen).verdict == stats::SequentialVerdict::fail ? 1 : 0;
  WARN("P = 0.9 against p_converged_min = 0.9: " << wrong << " wrong FAILs of " << kStudies);
  CHECK(wrong <= 125);

  double runs = 0.0;
  int passed = 0;
  for (int s = 0; s < kStudies; ++s) {
    const SimResult o = simulate(cfg, 0.99, gen);
    runs += static_cast<double>(o.runs);
    passed += o.verdict == stats::SequentialVerdict::pass ? 1 : 0;
  }
  runs /= kStudies;
  WARN("P = 0.99 against 0.9: decided after " << runs << " runs on average (of at most " << kMaxRuns
                                              << "; " << kMaxRuns - runs << " saved), passed in "
                                              << passed << " of " << kStudies);
  CHECK(passed == kStudies);
  CHECK(runs < 0.1 * kMaxRuns);
}

TEST_CASE("compare --sequential: the anytime p-value of equal streams, looked at every block",
          "[statistical][stopping]") {
  std::mt19937_64 gen(99);
  std::bernoulli_distribution run(0.8);
  int alarms = 0;
  for (int s = 0; s < kStudies; ++s) {
    std::uint64_t ka = 0, kb = 0, n = 0;
    bool alarm = false;
    while (n < 2000 && !alarm) {
      for (std::uint64_t i = 0; i < kStoppingBlock; ++i) {
        ka += run(gen);
        kb += run(gen);
      }
      n += kStoppingBlock;
      const stats::Interval c = stats::difference_confidence_sequence(ka, n, kb, n, 0.05);
      alarm = c.low > 0.0 || c.high < 0.0;
    }
    alarms += alarm;
  }
  WARN(alarms << " false alarms of " << kStudies
              << " (looked at every block of 100, up to 2000 runs)");
  CHECK(alarms <= 125);
}

TEST_CASE("the anytime quantile bound decides as the indicator's sequence does", "[stopping]") {
  std::mt19937_64 gen(5);
  std::exponential_distribution<double> x(1.0);
  for (const std::size_t n : {50u, 400u, 3000u}) {
    std::vector<double> v(n);
    for (double& e : v) e = x(gen);
    v[0] = std::numeric_limits<double>::quiet_NaN();  // counts as +inf
    for (const double q : {0.5, 0.9, 0.99}) {
      const stats::SequentialQuantileBound b = stats::sequential_quantile_bound(v, q, 0.05);
      for (const double limit : {0.5, 1.0, 2.0, 3.0, 5.0, 8.0}) {
        std::uint64_t below = 0;
        for (double e : v) below += e <= limit;
        const bool pass =
            stats::sequential_verdict(below, n, q, 0.05) == stats::SequentialVerdict::pass;
        INFO("n " << n << " q " << q << " limit " << limit << " bound " << b.bound);
        CHECK(pass == (b.bound <= limit));
      }
    }
  }
}

TEST_CASE("stopping rules: the grammar and what a study cannot follow", "[stopping]") {
  std::string error;
  const auto r = parse_stopping_rule(" p_converged.halfwidth<=0.005 ", error);
  REQUIRE(r);
  CHECK(r->kind == StoppingRule::Kind::halfwidth);
  CHECK(r->halfwidth == 0.005);
  CHECK(parse_stopping_rule("decided", error)->kind == StoppingRule::Kind::decided);
  for (const char* bad :
       {"p_converged.halfwidth < 0.1", "halfwidth <= 0.1", "p_converged.halfwidth <= 0.5",
        "p_converged.halfwidth <= x", "p_converged.halfwidth <= 0", "decide"}) {
    INFO(bad);
    CHECK_FALSE(parse_stopping_rule(bad, error));
    CHECK(error.find("p_converged.halfwidth <= X") != std::string::npos);
  }
  const StoppingRule decided{StoppingRule::Kind::decided, 0.0, "decided"};
  const StudyConfig none = parse_study_config("[study]\nname = \"x\"\n", "x.toml");
  CHECK_THROWS_AS(StoppingMonitor(decided, monitored(none)), ConfigError);
  const StudyConfig max_bound = parse_study_config(
      "[study]\nname = \"x\"\n[requirements]\nmetrics = [\"omega_rel_max.max <= 1 rad/s\"]\n",
      "x.toml");
  CHECK_THROWS_AS(StoppingMonitor(decided, monitored(max_bound)), ConfigError);
  const StudyConfig sweep = parse_study_config(
      "[study]\nname = \"x\"\n[sweep]\nparameter = \"control.K_rel\"\nvalues = [1.5, 2]\n",
      "x.toml");
  CHECK_THROWS_AS(StoppingMonitor(StoppingRule{}, monitored(sweep)), ConfigError);
}
